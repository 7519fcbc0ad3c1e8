"""OpenEXR light fields: one file per camera and frame, and Blender-rendered views.

froxwarp layout (:func:`write_exr_lightfield` / :func:`read_exr_lightfield`): a folder of
``frame{t:04d}_cam{k:03d}.exr`` files, each a single-part scanline image with channels ``R, G, B``
(half or float), ``Z`` (float32 planar depth in metres, ``inf`` = background, NaN kept) and, when the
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

Rendered views (:func:`read_exr_passes`, :func:`read_exr_view`, :func:`lightfield_from_exr_views`) may be
single-part or multi-part files; every part is read. Blender 5 writes a multilayer EXR as one part per
pass (``ViewLayer.Combined`` with ``ViewLayer.Combined.{R,G,B,A}``, ``ViewLayer.Depth`` with
``ViewLayer.Depth.Z``, ``ViewLayer.Object Index`` with ``ViewLayer.Object Index.X``, …); Blender 4 one part
with all of them (object and material index as ``ViewLayer.IndexOB.X`` / ``ViewLayer.IndexMA.X``);
single-layer files have ``R, G, B[, A], Z``; compositor File Output sockets give e.g. ``Image.{R,G,B}`` and
``Depth.V``.

Channel names. In a multi-part file a channel whose name does not already start with its part's name is
known as ``<part name>.<channel>`` (so a part ``ViewLayer.Combined`` holding plain ``R, G, B`` reads like
Blender's qualified ``ViewLayer.Combined.R``, and a name repeated in several parts stays distinct); in a
single-part file names are used as stored. Explicit channel arguments take these names, or a stored name
that occurs in one part only.

Colour is returned as stored (scene-referred linear, 0–1 nominal, may exceed 1); depth is Blender's planar
Z in scene units (metres), with its huge background value mapped to ``inf``; labels (object or material
index, stored by Blender as float32 whole numbers) become int32.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import OpenEXR

from ..cameras import CameraArray
from ..lightfield import COLOR_ENCODINGS, LightField, check_color_encoding
from . import FormatError
from .pfm import background_to_inf

__all__ = [
    "ExrView",
    "write_exr_lightfield",
    "read_exr_lightfield",
    "read_exr_passes",
    "read_exr_view",
    "lightfield_from_exr_views",
    "BLENDER_BACKGROUND_DEPTH_M",
    "LABEL_PASSES",
]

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

#: Blender writes background depth as about 1e10; anything at or beyond this is taken as background.
BLENDER_BACKGROUND_DEPTH_M = 1e9

#: Integer label passes found automatically: the pass (layer) names Blender gives them (4.x, 5.x); their
#: channel is ``X`` (render passes) or ``V`` (a compositor File Output socket).
LABEL_PASSES = {"object_index": ("IndexOB", "Object Index"), "material_index": ("IndexMA", "Material Index")}

_INT32_MAX = np.iinfo(np.int32).max


def _view_name(frame: int, camera: int) -> str:
    return f"frame{frame:04d}_cam{camera:03d}.exr"


@dataclasses.dataclass(frozen=True)
class _Part:
    name: str  # "" for the part of a single-part file without a name attribute
    header: dict
    channels: dict  # stored channel name -> pixels (None when only the header was read)


class _Exr:
    """Every part of an EXR file, with its channels under the names described in the module docstring."""

    def __init__(self, path: Path, parts: list[_Part]):
        self.path = path
        self.parts = parts
        self.names: dict[str, tuple[int, str]] = {}  # channel name -> (part index, stored name)
        multi = len(parts) > 1
        for i, part in enumerate(parts):
            for stored in part.channels:
                name = stored
                if multi and part.name and not stored.startswith(part.name + "."):
                    name = f"{part.name}.{stored}"
                if name in self.names:
                    j = self.names[name][0]
                    raise FormatError(f"{path}: channel {name!r} occurs in part #{j} and part #{i}; {self.describe()}")
                self.names[name] = (i, stored)

    @property
    def header(self) -> dict:
        """The first part's header (froxwarp's own files are single-part)."""
        return self.parts[0].header

    def describe(self) -> str:
        """Every part with its stored channel names, on one line (for error messages)."""
        n = len(self.parts)
        listed = "; ".join(
            f"#{i}{f' {part.name!r}' if part.name else ''} {sorted(part.channels)}" for i, part in enumerate(self.parts)
        )
        return f"the file has {n} part{'s' if n != 1 else ''}: {listed}"

    def resolve(self, name: str, keyword: str) -> str:
        """The channel ``name`` names (its own name, or a stored name unique in the file); else FormatError."""
        if name in self.names:
            return name
        matches = sorted(q for q, (_, stored) in self.names.items() if stored == name)
        if len(matches) == 1:
            return matches[0]
        if matches:
            raise FormatError(f"{self.path}: channel {name!r} ({keyword}=) is in several parts {matches}; "
                              "name it with its part")
        raise FormatError(f"{self.path}: missing channel {name!r} ({keyword}=); {self.describe()}")

    def pixels(self, name: str) -> np.ndarray:
        i, stored = self.names[name]
        return self.parts[i].channels[stored]


def _read_exr(path: Path, *, header_only: bool = False) -> _Exr:
    """All parts of an EXR file (headers and channels copied out of the file object)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such EXR file")
    try:
        with OpenEXR.File(str(path), separate_channels=True, header_only=True) as f:
            parts = [_Part(part.name() or "", dict(part.header), {ch.name: None for ch in part.header["channels"]})
                     for part in f.parts]
        if not header_only:
            with OpenEXR.File(str(path), separate_channels=True) as f:
                # the file object empties its channel dicts on exit: copy the pixels out now
                read = {part.part_index: {name: np.array(ch.pixels) for name, ch in part.channels.items()}
                        for part in f.parts}
    except (RuntimeError, ValueError, KeyError) as exc:
        raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from None
    if not parts:
        raise FormatError(f"{path}: not a readable OpenEXR file (no parts)")
    if not header_only:
        lost = [i for i in range(len(parts)) if i not in read]  # OpenEXR drops a part it cannot read
        if lost:
            name = parts[lost[0]].name
            raise FormatError(f"{path}: not a readable OpenEXR file (the pixels of part #{lost[0]}"
                              f"{f' {name!r}' if name else ''} are damaged or truncated)")
        parts = [dataclasses.replace(part, channels=read[i]) for i, part in enumerate(parts)]
    return _Exr(path, parts)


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
            channels["Z"] = np.ascontiguousarray(depth, dtype=np.float32)
            if lf.labels is not None:  # EXR's UINT type; the int32 bit pattern keeps negative labels
                channels[_LABEL_CHANNEL] = np.ascontiguousarray(lf.labels[t, k], dtype=np.int32).view(np.uint32)
            header = dict(header_common, **{"froxwarp.camera": k, "froxwarp.frame": t})
            path = folder / _view_name(t, k)
            OpenEXR.File(header, channels).write(str(path))
            paths.append(path)
    return paths


def read_exr_lightfield(folder: str | os.PathLike) -> LightField:
    """Read a light field written by :func:`write_exr_lightfield` (colour back in its original dtype).

    The colour encoding comes from ``froxwarp.colorEncoding`` (files without it: ``srgb`` for uint8
    colour, ``linear`` for float); labels from the ``label`` channel, when the first view has one.

    Raises:
        FileNotFoundError: the folder has no ``frame*_cam*.exr`` files, or lacks one for some frame/camera.
        FormatError: a file is not readable, lacks the froxwarp header or an ``R, G, B, Z`` (or, when the
            first view has labels, ``label``) channel, has the wrong image size, disagrees with the other
            files' header, or lies outside the light field.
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
    first_exr = _read_exr(first_path, header_only=True)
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
    h, w = cameras.height, cameras.width
    wanted = ("R", "G", "B", "Z") + ((_LABEL_CHANNEL,) if _LABEL_CHANNEL in first_exr.names else ())
    color = np.empty((num_frames, n, h, w, 3), dtype=color_dtype)
    depth = np.empty((num_frames, n, h, w), dtype=np.float32)
    labels = np.empty((num_frames, n, h, w), dtype=np.int32) if _LABEL_CHANNEL in wanted else None
    for t in range(num_frames):
        for k in range(n):
            path = found.get((t, k))
            if path is None:
                raise FileNotFoundError(f"{folder / _view_name(t, k)}: missing view (frame {t}, camera {k})")
            exr = _read_exr(path)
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
            rgb = np.stack([exr.pixels(c) for c in "RGB"], axis=-1)
            if color_dtype == np.uint8:
                rgb = np.rint(np.clip(rgb.astype(np.float32) * np.float32(255.0), 0.0, 255.0))
            color[t, k] = rgb
            depth[t, k] = exr.pixels("Z")
            if labels is not None:
                stored = exr.pixels(_LABEL_CHANNEL)
                if stored.dtype != np.uint32:
                    raise FormatError(f"{path}: channel {_LABEL_CHANNEL} is {stored.dtype}, expected UINT (uint32)")
                labels[t, k] = stored.view(np.int32)
    return LightField(cameras, color, depth, labels=labels, color_encoding=encoding, frame_rate=frame_rate,
                      name=first["froxwarp.name"])


# -- rendered views (Blender and others) ----------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ExrView:
    """The passes of one rendered view, as :func:`read_exr_passes` found them.

    Attributes:
        path: the file.
        color: ``(H, W, 3)`` float32 as stored — scene-referred linear, 0–1 nominal, may exceed 1.
        depth: ``(H, W)`` float32 planar depth in metres, ``inf`` = background, NaN / ≤ 0 invalid.
        labels: ``(H, W)`` int32 label image (object or material index), or ``None``.
        color_channels: the names of the red, green and blue channels read.
        depth_channel: the name of the depth channel read.
        label_channel: the name of the label channel read, or ``None``.
    """

    path: Path
    color: np.ndarray
    depth: np.ndarray
    labels: np.ndarray | None
    color_channels: tuple[str, str, str]
    depth_channel: str
    label_channel: str | None


def _pick(exr: _Exr, kind: str, keyword: str, ranked: list[list]):
    """The single best candidate among ``ranked`` (best rank first); ambiguity or absence raises."""
    for candidates in ranked:
        if len(candidates) == 1:
            return candidates[0]
        if len(candidates) > 1:
            raise FormatError(f"{exr.path}: ambiguous {kind} channels {candidates}; choose one with {keyword}=")
    raise FormatError(f"{exr.path}: no {kind} channel found; {exr.describe()}")


def _pass_and_channel(name: str) -> tuple[str, str]:
    """(pass, channel) of ``[<layer>.]<pass>.<channel>``: the last two dot-separated fields."""
    fields = name.split(".")
    return (fields[-2] if len(fields) > 1 else ""), fields[-1]


def _color_channels(exr: _Exr) -> tuple[str, str, str]:
    names = exr.names
    prefixes = sorted({name[:-1] for name in names if name.endswith("R")})
    prefixes = [p for p in prefixes if (p == "" or p.endswith(".")) and p + "G" in names and p + "B" in names]
    prefix = _pick(
        exr, "colour", "color_channels",
        [[p for p in prefixes if p == ""], [p for p in prefixes if p.endswith("Combined.")], prefixes],
    )
    return prefix + "R", prefix + "G", prefix + "B"


def _depth_channel(exr: _Exr) -> str:
    names = sorted(exr.names)
    split = [(n, *_pass_and_channel(n)) for n in names]
    return _pick(
        exr, "depth", "depth_channel",
        [
            [n for n in names if n == "Z"],
            [n for n, pas, ch in split if pas.lower() == "depth" and ch == "Z"],
            [n for n, pas, ch in split if pas.lower() == "depth" and ch == "V"],
        ],
    )


def _label_channel(exr: _Exr, labels: str) -> str | None:
    """The channel of the label pass ``labels`` (``"auto"``: object index, else material index, else None)."""
    passes = list(LABEL_PASSES) if labels == "auto" else [labels]
    split = [(n, *_pass_and_channel(n)) for n in sorted(exr.names)]
    for which in passes:
        found = [n for n, pas, ch in split if pas in LABEL_PASSES[which] and ch in ("X", "V")]
        if len(found) > 1:
            raise FormatError(f"{exr.path}: ambiguous {which} channels {found}; choose one with label_channel= "
                              "(or pass labels=None)")
        if found:
            return found[0]
    if labels == "auto":
        return None
    raise FormatError(f"{exr.path}: no {labels} channel found (a pass named "
                      f"{' or '.join(LABEL_PASSES[labels])}); {exr.describe()}")


def _to_labels(exr: _Exr, name: str) -> np.ndarray:
    """A label channel as int32: UINT values up to 2³¹ − 1, or float/half whole numbers (Blender's indices)."""
    values = exr.pixels(name)
    if values.dtype == np.uint32:
        bad = values > _INT32_MAX
    else:
        wide = values.astype(np.float64)  # NaN and inf fail every comparison below
        bad = ~((wide == np.rint(wide)) & (np.abs(wide) <= _INT32_MAX))
    if bad.any():
        v, u = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(f"{exr.path}: label channel {name!r} holds {values[v, u]} at pixel (u={u}, v={v}); "
                          "labels must be whole numbers in the int32 range")
    return values.astype(np.int32)


def read_exr_passes(
    path: str | os.PathLike,
    *,
    color_channels: Sequence[str] | None = None,
    depth_channel: str | None = None,
    labels: Literal["auto", "object_index", "material_index"] | None = "auto",
    label_channel: str | None = None,
    background_depth: float = BLENDER_BACKGROUND_DEPTH_M,
) -> ExrView:
    """Colour, depth and an optional label image of one rendered view, from all parts of an EXR file.

    Channels are found automatically (names as in the module docstring): colour ``R, G, B`` with the
    prefix ``""``, else ``<layer>.Combined.``, else any single ``<prefix>.``; depth ``Z``, else
    ``[<layer>.]Depth.Z``, else ``[<layer>.]Depth.V`` (the pass name in any case); labels from a pass named
    as in :data:`LABEL_PASSES` with channel ``X`` or ``V``. Alpha and other passes (Normal, Vector,
    Denoising, Mist — which is radial, not planar) are ignored.

    Args:
        path: the EXR file.
        color_channels: explicit names of the red, green and blue channels.
        depth_channel: explicit name of the planar-depth channel (metres).
        labels: which label pass to read: ``"auto"`` (default) the object index if the file has one, else
            the material index, else none; ``"object_index"`` / ``"material_index"`` that pass (an error if
            absent); ``None`` no labels.
        label_channel: explicit name of the label channel (overrides ``labels``).
        background_depth: depths at or above this (metres) become ``inf`` (Blender's background ≈ 1e10).

    Raises:
        FileNotFoundError: no such file.
        FormatError: unreadable file; no (or an ambiguous) colour, depth or requested label channel; a
            label that is not a whole number; channels of different sizes. The message names the file and
            lists every part with its channels.
    """
    if labels not in ("auto", "object_index", "material_index", None):
        raise ValueError(f"labels must be 'auto', 'object_index', 'material_index' or None, got {labels!r}")
    path = Path(path)
    exr = _read_exr(path)
    if color_channels is not None:
        if len(color_channels) != 3:
            raise ValueError(f"color_channels must name 3 channels (R, G, B), got {tuple(color_channels)}")
        names = tuple(exr.resolve(c, "color_channels") for c in color_channels)
    else:
        names = _color_channels(exr)
    zname = exr.resolve(depth_channel, "depth_channel") if depth_channel is not None else _depth_channel(exr)
    if label_channel is not None:
        lname = exr.resolve(label_channel, "label_channel")
    else:
        lname = None if labels is None else _label_channel(exr, labels)
    color = np.stack([exr.pixels(c).astype(np.float32) for c in names], axis=-1)
    depth = background_to_inf(exr.pixels(zname), threshold=background_depth)
    if color.shape[:2] != depth.shape:
        raise FormatError(f"{path}: colour is {color.shape[1::-1]} px but depth {zname} is {depth.shape[::-1]} px")
    label_image = None
    if lname is not None:
        label_image = _to_labels(exr, lname)
        if label_image.shape != depth.shape:
            raise FormatError(f"{path}: labels {lname} are {label_image.shape[::-1]} px but depth {zname} is "
                              f"{depth.shape[::-1]} px")
    return ExrView(path, color, depth, label_image, names, zname, lname)


def read_exr_view(
    path: str | os.PathLike,
    *,
    color_channels: Sequence[str] | None = None,
    depth_channel: str | None = None,
    background_depth: float = BLENDER_BACKGROUND_DEPTH_M,
) -> tuple[np.ndarray, np.ndarray]:
    """Colour and depth of one rendered view: :func:`read_exr_passes` without labels, as a pair.

    Returns:
        ``(color (H, W, 3) float32 as stored — linear, 0–1 nominal; depth (H, W) float32 metres)``.
    """
    view = read_exr_passes(path, color_channels=color_channels, depth_channel=depth_channel, labels=None,
                           background_depth=background_depth)
    return view.color, view.depth


def _exr_files(folder: Path) -> list[Path]:
    return sorted((p for p in folder.iterdir() if p.suffix.lower() == ".exr"), key=_natural_key)


def lightfield_from_exr_views(
    views: str | os.PathLike | Sequence[str | os.PathLike] | Sequence[Sequence[str | os.PathLike]],
    cameras: CameraArray,
    *,
    frame_rate: float | None = None,
    name: str = "",
    color_channels: Sequence[str] | None = None,
    depth_channel: str | None = None,
    labels: Literal["auto", "object_index", "material_index"] | None = "auto",
    label_channel: str | None = None,
    background_depth: float = BLENDER_BACKGROUND_DEPTH_M,
    color_encoding: Literal["linear", "srgb"] = "linear",
) -> LightField:
    """Build a light field from per-camera EXR renders (e.g. Blender, or depth maps from a NeRF).

    Args:
        views: a folder holding exactly one ``.exr`` per camera, or subfolders (one per frame, in name
            order) of them (files sorted by name, numbers compared as numbers: ``cam2`` before ``cam10``,
            giving camera indices ``k = row·cols + col``); or a list of ``N`` files in camera order (one
            frame); or ``T`` lists of ``N`` files (a video).
        cameras: the camera array the views were rendered with (planar depth in metres is assumed).
        frame_rate, name: passed to :class:`~froxwarp.lightfield.LightField`.
        color_channels, depth_channel, labels, label_channel, background_depth: as for
            :func:`read_exr_passes`. With ``labels="auto"`` the first view decides: if it has a label pass,
            every view must have the same channel; if not, none is read.
        color_encoding: what the stored colour values are: ``"linear"`` (scene-referred, as renderers write
            EXR) or ``"srgb"`` (display values stored in an EXR).

    Returns:
        A light field with float32 colour (as stored), float32 depth (metres, inf background), int32
        labels or ``None``, and ``color_encoding`` set.

    Raises:
        FileNotFoundError: a file or folder is missing; FormatError: a file is broken, or the number of
        files or an image size does not fit ``cameras``.
    """
    check_color_encoding(color_encoding)
    n = len(cameras)
    if isinstance(views, (str, os.PathLike)):
        folder = Path(views)
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such folder of EXR views")
        direct = _exr_files(folder)
        if direct:
            frames = [direct]
        else:
            subdirs = sorted((d for d in folder.iterdir() if d.is_dir()), key=_natural_key)
            frames = [f for f in (_exr_files(d) for d in subdirs) if f]
            if not frames:
                raise FileNotFoundError(f"{folder}: holds no .exr files (nor subfolders of them, one per frame)")
        for frame in frames:
            if len(frame) != n:
                raise FormatError(f"{frame[0].parent}: holds {len(frame)} .exr files but the camera array has {n} "
                                  "cameras")
    elif len(views) > 0 and not isinstance(views[0], (str, os.PathLike)):
        frames = [list(frame) for frame in views]
    else:
        frames = [list(views)]
    for t, frame in enumerate(frames):
        if len(frame) != n:
            raise FormatError(f"frame {t} lists {len(frame)} EXR files but the camera array has {n} cameras")
    shape = (len(frames), n, cameras.height, cameras.width)
    color = np.empty((*shape, 3), dtype=np.float32)
    depth = np.empty(shape, dtype=np.float32)
    label_image = None
    for t, frame in enumerate(frames):
        for k, path in enumerate(frame):
            view = read_exr_passes(
                path, color_channels=color_channels, depth_channel=depth_channel, labels=labels,
                label_channel=label_channel, background_depth=background_depth,
            )
            if view.depth.shape != shape[2:]:
                raise FormatError(
                    f"{path}: image is {view.depth.shape[1]}x{view.depth.shape[0]} px but camera {k} expects "
                    f"{cameras.width}x{cameras.height}"
                )
            if t == 0 and k == 0:  # the first view fixes the channels of all views
                color_channels, depth_channel = view.color_channels, view.depth_channel
                label_channel, labels = view.label_channel, None
                if view.labels is not None:
                    label_image = np.empty(shape, dtype=np.int32)
            color[t, k], depth[t, k] = view.color, view.depth
            if label_image is not None:
                label_image[t, k] = view.labels
    return LightField(cameras, color, depth, labels=label_image, color_encoding=color_encoding,
                      frame_rate=frame_rate, name=name)
