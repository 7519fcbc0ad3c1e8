"""OpenEXR light fields: one file per camera and frame, and Blender-rendered views.

froxwarp layout (:func:`write_exr_lightfield` / :func:`read_exr_lightfield`): a folder of
``frame{t:04d}_cam{k:03d}.exr`` files, each a single-part scanline image with channels ``R, G, B``
(half or float) and ``Z`` (float32 planar depth in metres, ``inf`` = background, NaN kept), and these
header attributes:

* ``froxwarp.cameras`` — the :class:`~froxwarp.cameras.CameraArray` as JSON (:meth:`CameraArray.to_dict`);
* ``froxwarp.camera``, ``froxwarp.frame``, ``froxwarp.numFrames`` — ints;
* ``froxwarp.frameRate`` — JSON number or ``null`` (a string, since EXR float attributes are 32-bit);
* ``froxwarp.colorDtype`` — the light field's colour dtype: ``uint8`` (stored as value/255, 0–1),
  ``float16`` or ``float32`` (stored as is, 0–1 nominal);
* ``froxwarp.name`` — the light field's name.

The round trip is lossless with lossless compression (all those offered here): uint8 colour is stored as
``k/255`` and re-quantised on read, which is exact for half (error ≤ 2⁻¹² < 0.5/255) and float.

Blender layouts (:func:`read_exr_view`): single-layer ``R, G, B[, A], Z``; multilayer
``ViewLayer.Combined.{R,G,B,A}`` with ``ViewLayer.Depth.Z``; compositor File Output sockets such as
``Image.{R,G,B}`` and ``Depth.V``. Colour is returned as stored (linear, 0–1 nominal); depth is Blender's
planar Z in scene units (metres), with its huge background value mapped to ``inf``.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import OpenEXR

from ..cameras import CameraArray
from ..lightfield import LightField
from . import FormatError
from .pfm import background_to_inf

__all__ = ["write_exr_lightfield", "read_exr_lightfield", "read_exr_view", "lightfield_from_exr_views"]

_COMPRESSION = {
    "none": OpenEXR.NO_COMPRESSION,
    "rle": OpenEXR.RLE_COMPRESSION,
    "zips": OpenEXR.ZIPS_COMPRESSION,
    "zip": OpenEXR.ZIP_COMPRESSION,
    "piz": OpenEXR.PIZ_COMPRESSION,
}
_VIEW_NAME = re.compile(r"frame(\d{4,})_cam(\d{3,})\.exr")
_COLOR_DTYPES = {"uint8": np.uint8, "float16": np.float16, "float32": np.float32}

#: Blender writes background depth as about 1e10; anything at or beyond this is taken as background.
BLENDER_BACKGROUND_DEPTH_M = 1e9


def _view_name(frame: int, camera: int) -> str:
    return f"frame{frame:04d}_cam{camera:03d}.exr"


def _read_exr(path: Path, *, header_only: bool = False) -> tuple[dict, dict[str, np.ndarray]]:
    """(header, {channel name: pixels}) of the first part of an EXR file, copied out of the file object."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such EXR file")
    try:
        with OpenEXR.File(str(path), separate_channels=True, header_only=header_only) as f:
            header = dict(f.header())
            channels = {} if header_only else {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    except (RuntimeError, ValueError) as exc:
        raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from None
    return header, channels


def _natural_key(path: Path) -> list:
    """Sort key comparing the digit runs of a file name as numbers (``cam2`` before ``cam10``)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


# -- froxwarp layout ------------------------------------------------------------------------------


def write_exr_lightfield(
    folder: str | os.PathLike,
    lf: LightField,
    *,
    precision: Literal["auto", "half", "float"] = "auto",
    compression: Literal["none", "rle", "zips", "zip", "piz"] = "zip",
    overwrite: bool = False,
) -> list[Path]:
    """Write ``lf`` as one EXR per frame and camera (``frame0000_cam000.exr`` …) into ``folder``.

    Args:
        folder: output folder (created if needed).
        lf: the light field; colour uint8 (0–255), float16 or float32 (0–1), depth in metres.
        precision: colour channel type. ``"auto"`` is lossless: half for uint8 and float16 colour, float
            for float32. ``"half"`` for float32 colour rounds it to half precision.
        compression: a lossless EXR compression.
        overwrite: replace the ``frame*_cam*.exr`` files already in ``folder`` (they are removed first, so
            none is left over from a larger light field); without it such files raise ``FileExistsError``.

    Returns:
        The written paths, frame-major (``paths[t * N + k]``).
    """
    if precision not in ("auto", "half", "float"):
        raise ValueError(f"precision must be 'auto', 'half' or 'float', got {precision!r}")
    if compression not in _COMPRESSION:
        raise ValueError(f"compression must be one of the lossless {sorted(_COMPRESSION)}, got {compression!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    existing = sorted(p for p in folder.iterdir() if _VIEW_NAME.fullmatch(p.name))
    if existing and not overwrite:
        raise FileExistsError(
            f"{folder} already holds light-field views ({existing[0].name}, ...); pass overwrite=True"
        )
    for p in existing:
        p.unlink()
    if precision == "auto":
        precision = "float" if lf.color.dtype == np.float32 else "half"
    channel_dtype = np.float16 if precision == "half" else np.float32
    header_common = {
        "compression": _COMPRESSION[compression],
        "type": OpenEXR.scanlineimage,
        "froxwarp.cameras": json.dumps(lf.cameras.to_dict()),
        "froxwarp.numFrames": lf.num_frames,
        "froxwarp.frameRate": json.dumps(lf.frame_rate),
        "froxwarp.colorDtype": lf.color.dtype.name,
        "froxwarp.name": lf.name,
    }
    paths = []
    for t in range(lf.num_frames):
        for k in range(lf.num_cameras):
            color, depth = lf.view(k, t)
            if color.dtype == np.uint8:
                color = color / 255.0  # float64, rounded once to the channel type below
            channels = {name: np.ascontiguousarray(color[:, :, c], dtype=channel_dtype) for c, name in enumerate("RGB")}
            channels["Z"] = np.ascontiguousarray(depth, dtype=np.float32)
            header = dict(header_common, **{"froxwarp.camera": k, "froxwarp.frame": t})
            path = folder / _view_name(t, k)
            OpenEXR.File(header, channels).write(str(path))
            paths.append(path)
    return paths


def read_exr_lightfield(folder: str | os.PathLike) -> LightField:
    """Read a light field written by :func:`write_exr_lightfield` (colour back in its original dtype).

    Raises:
        FileNotFoundError: the folder has no ``frame*_cam*.exr`` files, or lacks one for some frame/camera.
        FormatError: a file is not readable, lacks the froxwarp header or an ``R, G, B, Z`` channel, has the
            wrong image size, disagrees with the other files' header, or lies outside the light field.
    """
    folder = Path(folder)
    found = {}
    if folder.is_dir():
        for p in folder.iterdir():
            m = _VIEW_NAME.fullmatch(p.name)
            if m:
                found[(int(m.group(1)), int(m.group(2)))] = p
    if not found:
        raise FileNotFoundError(f"{folder}: no light-field views (frame0000_cam000.exr, ...) found")
    first_path = found[min(found)]
    first, _ = _read_exr(first_path, header_only=True)
    meta_keys = ("froxwarp.cameras", "froxwarp.numFrames", "froxwarp.frameRate", "froxwarp.colorDtype", "froxwarp.name")
    missing = [key for key in meta_keys if key not in first]
    if missing:
        raise FormatError(
            f"{first_path}: not a froxwarp light-field view (header lacks {', '.join(missing)}); "
            "for Blender renders use lightfield_from_exr_views with a CameraArray"
        )
    try:
        cameras = CameraArray.from_dict(json.loads(first["froxwarp.cameras"]))
        frame_rate = json.loads(first["froxwarp.frameRate"])
    except (ValueError, TypeError, KeyError) as exc:
        raise FormatError(f"{first_path}: invalid froxwarp.cameras or froxwarp.frameRate attribute ({exc})") from None
    color_dtype = _COLOR_DTYPES.get(first["froxwarp.colorDtype"])
    if color_dtype is None:
        raise FormatError(f"{first_path}: unknown froxwarp.colorDtype {first['froxwarp.colorDtype']!r}")
    num_frames, n = int(first["froxwarp.numFrames"]), len(cameras)
    outside = sorted(key for key in found if not (key[0] < num_frames and key[1] < n))
    if outside:
        raise FormatError(
            f"{found[outside[0]]}: lies outside the light field of {num_frames} frame(s) x {n} cameras "
            f"declared by {first_path.name}"
        )
    h, w = cameras.height, cameras.width
    color = np.empty((num_frames, n, h, w, 3), dtype=color_dtype)
    depth = np.empty((num_frames, n, h, w), dtype=np.float32)
    for t in range(num_frames):
        for k in range(n):
            path = found.get((t, k))
            if path is None:
                raise FileNotFoundError(f"{folder / _view_name(t, k)}: missing view (frame {t}, camera {k})")
            header, channels = _read_exr(path)
            for key in meta_keys:
                if header.get(key) != first[key]:
                    raise FormatError(f"{path}: header {key} differs from {first_path.name}'s")
            if (header.get("froxwarp.frame"), header.get("froxwarp.camera")) != (t, k):
                raise FormatError(
                    f"{path}: header says frame {header.get('froxwarp.frame')}, camera {header.get('froxwarp.camera')}"
                )
            absent = [c for c in "RGBZ" if c not in channels]
            if absent:
                raise FormatError(f"{path}: missing channel(s) {', '.join(absent)}; it has {sorted(channels)}")
            for c in "RGBZ":
                if channels[c].shape != (h, w):
                    ch, cw = channels[c].shape
                    raise FormatError(f"{path}: channel {c} is {cw}x{ch} px but the cameras are {w}x{h}")
            rgb = np.stack([channels[c] for c in "RGB"], axis=-1)
            if color_dtype == np.uint8:
                rgb = np.rint(np.clip(rgb.astype(np.float32) * np.float32(255.0), 0.0, 255.0))
            color[t, k] = rgb
            depth[t, k] = channels["Z"]
    return LightField(cameras, color, depth, frame_rate=frame_rate, name=first["froxwarp.name"])


# -- Blender views --------------------------------------------------------------------------------


def _pick(path: Path, channels: dict, kind: str, keyword: str, ranked: list[list]):
    """The single best candidate among ``ranked`` (best rank first); ambiguity or absence raises."""
    for candidates in ranked:
        if len(candidates) == 1:
            return candidates[0]
        if len(candidates) > 1:
            raise FormatError(f"{path}: ambiguous {kind} channels {candidates}; choose one with {keyword}=")
    raise FormatError(f"{path}: no {kind} channel found; the file has channels {sorted(channels)}")


def _color_channels(path: Path, channels: dict) -> tuple[str, str, str]:
    prefixes = sorted({name[:-1] for name in channels if name.endswith("R")})
    prefixes = [p for p in prefixes if (p == "" or p.endswith(".")) and p + "G" in channels and p + "B" in channels]
    prefix = _pick(
        path, channels, "colour", "color_channels",
        [[p for p in prefixes if p == ""], [p for p in prefixes if p.endswith("Combined.")], prefixes],
    )
    return prefix + "R", prefix + "G", prefix + "B"


def _depth_channel(path: Path, channels: dict) -> str:
    names = sorted(channels)
    return _pick(
        path, channels, "depth", "depth_channel",
        [
            [n for n in names if n == "Z"],
            [n for n in names if n == "Depth.Z" or n.endswith(".Depth.Z")],
            [n for n in names if n == "Depth.V" or n.endswith(".Depth.V")],
        ],
    )


def read_exr_view(
    path: str | os.PathLike,
    *,
    color_channels: Sequence[str] | None = None,
    depth_channel: str | None = None,
    background_depth: float = BLENDER_BACKGROUND_DEPTH_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Colour and depth of one rendered view (Blender layouts, or any EXR with named channels).

    Channels are found automatically in the first part of the file: colour ``R, G, B`` with the prefix
    ``""``, else ``<layer>.Combined.``, else any single ``<prefix>.``; depth ``Z``, else ``[<layer>.]Depth.Z``,
    else ``[<layer>.]Depth.V``. Alpha and other passes (e.g. Mist, which is radial) are ignored.

    Args:
        path: the EXR file.
        color_channels: explicit names of the red, green and blue channels.
        depth_channel: explicit name of the planar-depth channel (metres).
        background_depth: depths at or above this (metres) become ``inf`` (Blender's background ≈ 1e10).

    Returns:
        ``(color (H, W, 3) float32 as stored — linear, 0–1 nominal; depth (H, W) float32 metres)``.

    Raises:
        FileNotFoundError: no such file.
        FormatError: unreadable file, or no (or an ambiguous) colour or depth channel; the message names
            the file and the channels it has.
    """
    path = Path(path)
    _, channels = _read_exr(path)
    names = tuple(color_channels) if color_channels is not None else _color_channels(path, channels)
    if len(names) != 3:
        raise ValueError(f"color_channels must name 3 channels (R, G, B), got {names}")
    zname = depth_channel if depth_channel is not None else _depth_channel(path, channels)
    absent = [c for c in (*names, zname) if c not in channels]
    if absent:
        raise FormatError(f"{path}: missing channel(s) {', '.join(absent)}; the file has channels {sorted(channels)}")
    color = np.stack([channels[c].astype(np.float32) for c in names], axis=-1)
    depth = background_to_inf(channels[zname], threshold=background_depth)
    if color.shape[:2] != depth.shape:
        raise FormatError(f"{path}: colour is {color.shape[1::-1]} px but depth {zname} is {depth.shape[::-1]} px")
    return color, depth


def lightfield_from_exr_views(
    views: str | os.PathLike | Sequence[str | os.PathLike] | Sequence[Sequence[str | os.PathLike]],
    cameras: CameraArray,
    *,
    frame_rate: float | None = None,
    name: str = "",
    color_channels: Sequence[str] | None = None,
    depth_channel: str | None = None,
    background_depth: float = BLENDER_BACKGROUND_DEPTH_M,
) -> LightField:
    """Build a light field from per-camera EXR renders (e.g. Blender, or depth maps from a NeRF).

    Args:
        views: a folder holding exactly one ``.exr`` per camera (sorted by name, numbers compared as
            numbers: ``cam2`` before ``cam10``, giving camera indices ``k = row·cols + col``); or a list of
            ``N`` files in camera order (one frame); or ``T`` lists of ``N`` files (a video).
        cameras: the camera array the views were rendered with (planar depth in metres is assumed).
        frame_rate, name: passed to :class:`~froxwarp.lightfield.LightField`.
        color_channels, depth_channel, background_depth: as for :func:`read_exr_view`.

    Returns:
        A light field with float32 colour (as stored, linear 0–1) and float32 depth (metres, inf background).

    Raises:
        FileNotFoundError: a file is missing; FormatError: a file is broken, or the number of files or an
        image size does not fit ``cameras``.
    """
    n = len(cameras)
    if isinstance(views, (str, os.PathLike)):
        folder = Path(views)
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such folder of EXR views")
        frames = [sorted((p for p in folder.iterdir() if p.suffix.lower() == ".exr"), key=_natural_key)]
        if len(frames[0]) != n:
            raise FormatError(f"{folder}: holds {len(frames[0])} .exr files but the camera array has {n} cameras")
    elif len(views) > 0 and not isinstance(views[0], (str, os.PathLike)):
        frames = [list(frame) for frame in views]
    else:
        frames = [list(views)]
    for t, frame in enumerate(frames):
        if len(frame) != n:
            raise FormatError(f"frame {t} lists {len(frame)} EXR files but the camera array has {n} cameras")
    color = np.empty((len(frames), n, cameras.height, cameras.width, 3), dtype=np.float32)
    depth = np.empty((len(frames), n, cameras.height, cameras.width), dtype=np.float32)
    for t, frame in enumerate(frames):
        for k, path in enumerate(frame):
            c, d = read_exr_view(
                path, color_channels=color_channels, depth_channel=depth_channel, background_depth=background_depth
            )
            if d.shape != (cameras.height, cameras.width):
                raise FormatError(
                    f"{path}: image is {d.shape[1]}x{d.shape[0]} px but camera {k} expects "
                    f"{cameras.width}x{cameras.height}"
                )
            color[t, k], depth[t, k] = c, d
    return LightField(cameras, color, depth, frame_rate=frame_rate, name=name)
