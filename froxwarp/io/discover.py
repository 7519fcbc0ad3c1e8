"""Input discovery: read whatever light field or froxel field a path holds, sniffing its format.

A path may be a ``.lightfield`` / ``.froxel`` store file, a froxwarp EXR folder (``frame*_cam*.exr``), an HCI
benchmark folder (``parameters.cfg``), a capture folder (EXR or PNG / JPEG views + ``cameras.json`` sidecar,
``docs/CAPTURE_FORMAT.md``) or its sidecar, or, with a camera-array JSON, a folder of foreign EXR views.
Errors are :class:`froxwarp.io.FormatError` or ``FileNotFoundError``, each naming the path.

Depth is optional in every layout: an HCI folder without its depth / disparity maps, PNG / JPEG capture views,
EXR views without a depth channel and a ``.lightfield`` saved without depth read as a light field without depth
(``lf.has_depth`` False; :func:`froxwarp.estimate_depth` makes it).
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

from . import FormatError
from .capture import SIDECAR_NAME, capture_frame_count, read_cameras_json, read_capture
from .exr import exr_frame_count, read_exr_lightfield
from .exr_views import BLENDER_BACKGROUND_DEPTH_M, lightfield_from_exr_views
from .hci import read_hci
from .store import FIELD_FORMAT, LIGHTFIELD_FORMAT, lightfield_frame_count, load_field, load_lightfield

__all__ = ["is_field_file", "lightfield_frame_count_any", "load_field_any", "load_lightfield_any", "store_format"]


def store_format(path: str | os.PathLike) -> str | None:
    """The ``format`` of a froxwarp store file (``froxwarp.FroxelField`` / ``froxwarp.LightField``), else None."""
    try:
        with zipfile.ZipFile(path) as zf:
            manifest = json.loads(zf.read("manifest.json").decode("utf-8"))
        return manifest.get("format") if isinstance(manifest, dict) else None
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError):
        return None


def is_field_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is to be read as a ``.froxel`` file: a file that is no light-field store file and no
    JSON sidecar (unrecognised files count as fields, so that a corrupted ``.froxel`` is reported as one)."""
    path = Path(path)
    return path.is_file() and path.suffix.lower() != ".json" and store_format(path) in (FIELD_FORMAT, None)


def load_lightfield_any(
    path: str | os.PathLike,
    *,
    cameras: str | os.PathLike | None = None,
    frame_rate: float | None = None,
    depth_channel: str | None = None,
    background_depth: float | None = None,
    frames: range | None = None,
):
    """Read the light field at ``path``, whatever of the layouts above it is.

    With ``cameras`` (a camera-array JSON file, :func:`froxwarp.io.read_cameras_json`), ``path`` is a folder
    of foreign EXR views (Blender renders, NeRF depth maps: colour linear 0–1, planar depth in metres, or no
    depth channel: then the light field has none): one ``.exr`` per camera, or one subfolder of them per frame. ``frame_rate`` (frames per second),
    ``depth_channel`` and ``background_depth`` (metres) override a sidecar's values. ``frames`` (a step-1
    ``range``) reads only those frames of a video, in their memory alone (:mod:`froxwarp.video`).
    """
    read, _ = _reader(path, cameras=cameras, frame_rate=frame_rate, depth_channel=depth_channel,
                      background_depth=background_depth)
    return read(frames)


def lightfield_frame_count_any(path: str | os.PathLike, *, cameras: str | os.PathLike | None = None) -> int:
    """Frames of the light field at ``path`` (any layout of :func:`load_lightfield_any`), reading as little as the
    layout allows (a manifest, a sidecar, one EXR header; foreign EXR views and HCI folders: a folder listing)."""
    return _reader(path, cameras=cameras)[1]()


def _reader(path: str | os.PathLike, *, cameras=None, frame_rate=None, depth_channel=None, background_depth=None):
    """``(read(frames) -> LightField, frame_count() -> int)`` for the layout at ``path``."""
    path = Path(path)
    if cameras is not None:
        if not path.is_dir():
            raise FileNotFoundError(f"{path}: no such folder of EXR views")

        def read_views(frames):
            return lightfield_from_exr_views(
                path, read_cameras_json(cameras), frame_rate=frame_rate, name=path.name, depth_channel=depth_channel,
                background_depth=BLENDER_BACKGROUND_DEPTH_M if background_depth is None else background_depth,
                frames=frames, depth="auto" if depth_channel is None else "required")

        def count_views():
            direct = any(p.suffix.lower() == ".exr" for p in path.iterdir() if p.is_file())
            return 1 if direct else sum(1 for d in path.iterdir() if d.is_dir() and any(d.glob("*.exr")))

        return read_views, count_views
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    capture: dict[str, Any] = dict(frame_rate=frame_rate, depth_channel=depth_channel,
                                   background_depth=background_depth)
    if path.is_dir():
        if (path / "parameters.cfg").is_file():
            return _still(lambda: read_hci(path, frame_rate=frame_rate), path)
        if (path / SIDECAR_NAME).is_file():
            return (lambda frames: read_capture(path, frames=frames, **capture)), lambda: capture_frame_count(path)
        if any(p.name.startswith("frame") and p.suffix == ".exr" for p in path.iterdir()):
            return (lambda frames: read_exr_lightfield(path, frames=frames)), lambda: exr_frame_count(path)
        if any(p.suffix.lower() == ".exr" for p in path.iterdir()):
            raise FormatError(f"{path}: EXR views without froxwarp headers or a {SIDECAR_NAME} capture sidecar; "
                              f"read them with a camera-array JSON (froxwarp froxelize --exr-folder {path} "
                              "--cameras CAMERAS.json)")
        raise FormatError(f"{path}: not a light-field folder (no parameters.cfg, no {SIDECAR_NAME}, no "
                          "frame*_cam*.exr views)")
    if path.suffix.lower() == ".json":
        return (lambda frames: read_capture(path, frames=frames, **capture)), lambda: capture_frame_count(path)
    fmt = store_format(path)
    if fmt is not None and fmt != LIGHTFIELD_FORMAT:
        raise FormatError(f"{path}: is a {fmt!r} file, not a light field")
    return (lambda frames: load_lightfield(path, frames=frames)), lambda: lightfield_frame_count(path)


def _still(read, path: Path):
    """The reader pair of a layout that holds one frame (an HCI folder)."""

    def read_frames(frames):
        if frames is not None and frames != range(0, 1):
            raise IndexError(f"{path}: frames {frames}: an HCI folder holds one frame")
        return read()

    return read_frames, lambda: 1


def load_field_any(path: str | os.PathLike, *, device=None, grid=None):
    """A froxel field from a ``.froxel`` file, or froxelized from any light-field input (``grid``: a
    :class:`froxwarp.FroxelGrid`, default the native raster); returns ``(field, light field or None)``."""
    from ..transform import froxelize

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if is_field_file(path):
        return load_field(path, device=device), None
    lf = load_lightfield_any(path)
    return froxelize(lf, grid, device=device), lf
