"""froxwarp's own OpenEXR light fields: one file per camera and frame (lossless).

:func:`write_exr_lightfield` / :func:`read_exr_lightfield`: a folder of
``frame{t:04d}_cam{k:03d}.exr`` files, each a single-part scanline image with channels ``R, G, B``
(half or float), ``Z`` (float32 planar depth in metres, ``inf`` = background, NaN kept; absent for a light
field without depth, and then in every view) and, when the
light field has labels, ``label`` (UINT: the int32 label's bit pattern, so negative labels survive),
and these header attributes:

* ``froxwarp.cameras`` — the :class:`~froxwarp.cameras.CameraArray` as JSON (:meth:`CameraArray.to_dict`);
* ``froxwarp.camera``, ``froxwarp.frame``, ``froxwarp.numFrames`` — ints;
* ``froxwarp.frameRate`` — JSON number or ``null`` (a string, since EXR float attributes are 32-bit);
* ``froxwarp.colorDtype`` — the light field's colour dtype: ``uint8`` (stored as value/255, 0–1),
  ``float16`` or ``float32`` (stored as is, 0–1 nominal);
* ``froxwarp.colorEncoding`` — ``srgb`` or ``linear`` (files written before it existed: uint8 colour is
  read as ``srgb``, float colour as ``linear``);
* ``froxwarp.name`` — the light field's name.

The round trip is lossless with lossless compression (all those offered here): uint8 colour is stored as
``k/255`` and re-quantised on read, which is exact for half (error ≤ 2⁻¹² < 0.5/255) and float.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Literal

import numpy as np
import OpenEXR

from ..cameras import CameraArray
from ..lightfield import COLOR_ENCODINGS, LightField
from . import FormatError
from .exr_file import read_exr_file

__all__ = ["write_exr_lightfield", "read_exr_lightfield", "exr_frame_count"]

_COMPRESSION = {
    "none": OpenEXR.NO_COMPRESSION,
    "rle": OpenEXR.RLE_COMPRESSION,
    "zips": OpenEXR.ZIPS_COMPRESSION,
    "zip": OpenEXR.ZIP_COMPRESSION,
    "piz": OpenEXR.PIZ_COMPRESSION,
}
_VIEW_NAME = re.compile(r"frame(\d{4,})_cam(\d{3,})\.exr")
_COLOR_DTYPES = {"uint8": np.uint8, "float16": np.float16, "float32": np.float32}
_LABEL_CHANNEL = "label"


def _view_name(frame: int, camera: int) -> str:
    return f"frame{frame:04d}_cam{camera:03d}.exr"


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
        lf: the light field; colour uint8 (0–255), float16 or float32 (0–1), depth in metres; its colour
            encoding and labels (if any) are written too.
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
        "froxwarp.colorEncoding": lf.color_encoding,
        "froxwarp.name": lf.name,
    }
    paths = []
    for t in range(lf.num_frames):
        for k in range(lf.num_cameras):
            color, depth = lf.view(k, t)
            if color.dtype == np.uint8:
                color = color / 255.0  # float64, rounded once to the channel type below
            channels = {name: np.ascontiguousarray(color[:, :, c], dtype=channel_dtype) for c, name in enumerate("RGB")}
            if depth is not None:  # a light field without depth is written without Z
                channels["Z"] = np.ascontiguousarray(depth, dtype=np.float32)
            if lf.labels is not None:  # EXR's UINT type; the int32 bit pattern keeps negative labels
                channels[_LABEL_CHANNEL] = np.ascontiguousarray(lf.labels[t, k], dtype=np.int32).view(np.uint32)
            header = dict(header_common, **{"froxwarp.camera": k, "froxwarp.frame": t})
            path = folder / _view_name(t, k)
            OpenEXR.File(header, channels).write(str(path))
            paths.append(path)
    return paths


def _scan(folder: Path) -> dict[tuple[int, int], Path]:
    """The folder's ``frame*_cam*.exr`` files by (frame, camera); FileNotFoundError when there are none."""
    found = {}
    if folder.is_dir():
        for p in folder.iterdir():
            m = _VIEW_NAME.fullmatch(p.name)
            if m:
                found[(int(m.group(1)), int(m.group(2)))] = p
    if not found:
        raise FileNotFoundError(f"{folder}: no light-field views (frame0000_cam000.exr, ...) found")
    return found


def exr_frame_count(folder: str | os.PathLike) -> int:
    """Frames of the froxwarp EXR light field in ``folder`` (its first view's ``froxwarp.numFrames``)."""
    found = _scan(Path(folder))
    header = read_exr_file(found[min(found)], header_only=True).header
    if "froxwarp.numFrames" not in header:
        raise FormatError(f"{found[min(found)]}: not a froxwarp light-field view (header lacks froxwarp.numFrames)")
    return int(header["froxwarp.numFrames"])


def read_exr_lightfield(folder: str | os.PathLike, *, frames: range | None = None) -> LightField:
    """Read a light field written by :func:`write_exr_lightfield` (colour back in its original dtype).

    The colour encoding comes from ``froxwarp.colorEncoding`` (files without it: ``srgb`` for uint8
    colour, ``linear`` for float); labels from the ``label`` channel, when the first view has one.
    ``frames`` (a step-1 ``range``, default all) reads only those frames' files — a window of a video
    (:mod:`froxwarp.video`); the light field's ``first_frame`` is ``frames.start``.

    Raises:
        FileNotFoundError: the folder has no ``frame*_cam*.exr`` files, or lacks one for some frame/camera.
        IndexError: ``frames`` reaches outside the recorded frames.
        FormatError: a file is not readable, lacks the froxwarp header or an ``R, G, B`` (when the first view
            has them: ``Z``, ``label``) channel, has the wrong image size, disagrees with the other
            files' header, or lies outside the light field.
    """
    folder = Path(folder)
    found = _scan(folder)
    first_path = found[min(found)]
    first_exr = read_exr_file(first_path, header_only=True)
    first = first_exr.header
    meta_keys = ("froxwarp.cameras", "froxwarp.numFrames", "froxwarp.frameRate", "froxwarp.colorDtype", "froxwarp.name")
    missing = [key for key in meta_keys if key not in first]
    if missing:
        raise FormatError(
            f"{first_path}: not a froxwarp light-field view (header lacks {', '.join(missing)}); "
            "for Blender renders use lightfield_from_exr_views with a CameraArray"
        )
    if "froxwarp.colorEncoding" in first:
        meta_keys += ("froxwarp.colorEncoding",)
    try:
        cameras = CameraArray.from_dict(json.loads(first["froxwarp.cameras"]))
        frame_rate = json.loads(first["froxwarp.frameRate"])
    except (ValueError, TypeError, KeyError) as exc:
        raise FormatError(f"{first_path}: invalid froxwarp.cameras or froxwarp.frameRate attribute ({exc})") from None
    color_dtype = _COLOR_DTYPES.get(first["froxwarp.colorDtype"])
    if color_dtype is None:
        raise FormatError(f"{first_path}: unknown froxwarp.colorDtype {first['froxwarp.colorDtype']!r}")
    encoding = first.get("froxwarp.colorEncoding", "srgb" if color_dtype == np.uint8 else "linear")
    if encoding not in COLOR_ENCODINGS:
        raise FormatError(f"{first_path}: froxwarp.colorEncoding {encoding!r} is not one of {list(COLOR_ENCODINGS)}")
    num_frames, n = int(first["froxwarp.numFrames"]), len(cameras)
    outside = sorted(key for key in found if not (key[0] < num_frames and key[1] < n))
    if outside:
        raise FormatError(
            f"{found[outside[0]]}: lies outside the light field of {num_frames} frame(s) x {n} cameras "
            f"declared by {first_path.name}"
        )
    if frames is None:
        frames = range(num_frames)
    elif not isinstance(frames, range) or frames.step != 1 or not 0 <= frames.start < frames.stop <= num_frames:
        raise IndexError(f"{folder}: frames {frames} must be a non-empty step-1 range within the {num_frames} "
                         "recorded frame(s)")
    h, w = cameras.height, cameras.width
    has_depth = "Z" in first_exr.names  # the first view decides: views without Z are a light field without depth
    wanted = ("R", "G", "B") + (("Z",) if has_depth else ()) + ((_LABEL_CHANNEL,) if _LABEL_CHANNEL in first_exr.names
                                                              else ())
    for t in frames:  # every file is there before the arrays are allocated
        for k in range(n):
            if (t, k) not in found:
                raise FileNotFoundError(f"{folder / _view_name(t, k)}: missing view (frame {t}, camera {k})")
    color = depth = labels = None  # allocated once the first view has the header's image size
    for local, t in enumerate(frames):
        for k in range(n):
            path = found[(t, k)]
            exr = read_exr_file(path)
            header = exr.header
            for key in meta_keys:
                if header.get(key) != first[key]:
                    raise FormatError(f"{path}: header {key} differs from {first_path.name}'s")
            if (header.get("froxwarp.frame"), header.get("froxwarp.camera")) != (t, k):
                raise FormatError(
                    f"{path}: header says frame {header.get('froxwarp.frame')}, camera {header.get('froxwarp.camera')}"
                )
            absent = [c for c in wanted if c not in exr.names]
            if absent:
                raise FormatError(f"{path}: missing channel(s) {', '.join(absent)}; {exr.describe()}")
            for c in wanted:
                if exr.pixels(c).shape != (h, w):
                    ch, cw = exr.pixels(c).shape
                    raise FormatError(f"{path}: channel {c} is {cw}x{ch} px but the cameras are {w}x{h}")
            if color is None:
                color = np.empty((len(frames), n, h, w, 3), dtype=color_dtype)
                depth = np.empty((len(frames), n, h, w), dtype=np.float32) if has_depth else None
                labels = np.empty((len(frames), n, h, w), dtype=np.int32) if _LABEL_CHANNEL in wanted else None
            rgb = np.stack([exr.pixels(c) for c in "RGB"], axis=-1)
            if color_dtype == np.uint8:
                rgb = np.rint(np.clip(rgb.astype(np.float32) * np.float32(255.0), 0.0, 255.0))
            color[local, k] = rgb
            if depth is not None:
                depth[local, k] = exr.pixels("Z")
            if labels is not None:
                stored = exr.pixels(_LABEL_CHANNEL)
                if stored.dtype != np.uint32:
                    raise FormatError(f"{path}: channel {_LABEL_CHANNEL} is {stored.dtype}, expected UINT (uint32)")
                labels[local, k] = stored.view(np.int32)
    return LightField(cameras, color, depth, labels=labels, color_encoding=encoding, frame_rate=frame_rate,
                      first_frame=frames.start, name=first["froxwarp.name"])

