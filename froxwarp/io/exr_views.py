"""Rendered views (Blender, NeRF or any renderer) in OpenEXR files, as light fields.

:func:`read_exr_passes`, :func:`read_exr_view` and :func:`lightfield_from_exr_views` read single-part or
multi-part files; every part is read (:mod:`froxwarp.io.exr_file`, which also names the channels of a
multi-part file). Blender 5 writes a multilayer EXR as one part per pass (``ViewLayer.Combined`` with ``ViewLayer.Combined.{R,G,B,A}``, ``ViewLayer.Depth`` with
``ViewLayer.Depth.Z``, ``ViewLayer.Object Index`` with ``ViewLayer.Object Index.X``, …); Blender 4 one part
with all of them (object and material index as ``ViewLayer.IndexOB.X`` / ``ViewLayer.IndexMA.X``);
single-layer files have ``R, G, B[, A], Z``; compositor File Output sockets give e.g. ``Image.{R,G,B}`` and
``Depth.V``.

Explicit channel arguments take the file's channel names, or a stored name that occurs in one part only.

Colour is returned as stored (scene-referred linear, 0–1 nominal, may exceed 1); depth is Blender's planar
Z in scene units (metres), with its huge background value mapped to ``inf``; labels (object or material
index, stored by Blender as float32 whole numbers) become int32.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ..cameras import CameraArray
from ..lightfield import LightField, check_color_encoding
from . import FormatError
from .exr_file import BLENDER_BACKGROUND_DEPTH_M, LABEL_PASSES, ExrFile, natural_key, read_exr_file
from .pfm import background_to_inf

__all__ = ["DEPTH_MODES", "ExrView", "read_exr_passes", "read_exr_view", "lightfield_from_exr_views", "select_frames",
           "BLENDER_BACKGROUND_DEPTH_M", "LABEL_PASSES"]

_INT32_MAX = np.iinfo(np.int32).max


@dataclasses.dataclass(frozen=True)
class ExrView:
    """The passes of one rendered view, as :func:`read_exr_passes` found them.

    Attributes:
        path: the file.
        color: ``(H, W, 3)`` float32 as stored — scene-referred linear, 0–1 nominal, may exceed 1.
        depth: ``(H, W)`` float32 planar depth in metres, ``inf`` = background, NaN / ≤ 0 invalid; ``None``
            when read without depth (``depth="auto"`` on a file that has none, or ``depth="none"``).
        labels: ``(H, W)`` int32 label image (object or material index), or ``None``.
        color_channels: the names of the red, green and blue channels read.
        depth_channel: the name of the depth channel read, or ``None``.
        label_channel: the name of the label channel read, or ``None``.
    """

    path: Path
    color: np.ndarray
    depth: np.ndarray | None
    labels: np.ndarray | None
    color_channels: tuple[str, str, str]
    depth_channel: str | None
    label_channel: str | None


def _pick(exr: ExrFile, kind: str, keyword: str, ranked: list[list]):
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


def _color_channels(exr: ExrFile) -> tuple[str, str, str]:
    names = exr.names
    prefixes = sorted({name[:-1] for name in names if name.endswith("R")})
    prefixes = [p for p in prefixes if (p == "" or p.endswith(".")) and p + "G" in names and p + "B" in names]
    prefix = _pick(
        exr, "colour", "color_channels",
        [[p for p in prefixes if p == ""], [p for p in prefixes if p.endswith("Combined.")], prefixes],
    )
    return prefix + "R", prefix + "G", prefix + "B"


def _depth_channel(exr: ExrFile, *, required: bool = True) -> str | None:
    """The planar-depth channel found automatically; ``None`` when there is none and it is not ``required``."""
    names = sorted(exr.names)
    split = [(n, *_pass_and_channel(n)) for n in names]
    ranked = [
        [n for n in names if n == "Z"],
        [n for n, pas, ch in split if pas.lower() == "depth" and ch == "Z"],
        [n for n, pas, ch in split if pas.lower() == "depth" and ch == "V"],
    ]
    if not required and not any(ranked):
        return None
    return _pick(exr, "depth", "depth_channel", ranked)


#: What the readers do about depth: ``"required"`` (a view without a depth channel is an error), ``"auto"``
#: (read it where the file has one; the first view of a light field decides for all), ``"none"`` (colour only).
DEPTH_MODES = ("required", "auto", "none")


def _label_channel(exr: ExrFile, labels: str) -> str | None:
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


def _to_labels(exr: ExrFile, name: str) -> np.ndarray:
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
    depth: Literal["required", "auto", "none"] = "required",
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
        depth: ``"required"`` (default: no depth channel is an error), ``"auto"`` (``view.depth`` is ``None``
            when the file has no depth channel and ``depth_channel`` is not given), ``"none"`` (colour only:
            depth is not read).

    Raises:
        FileNotFoundError: no such file.
        FormatError: unreadable file; no (or an ambiguous) colour, depth or requested label channel; a
            label that is not a whole number; channels of different sizes. The message names the file and
            lists every part with its channels.
    """
    if labels not in ("auto", "object_index", "material_index", None):
        raise ValueError(f"labels must be 'auto', 'object_index', 'material_index' or None, got {labels!r}")
    if depth not in DEPTH_MODES:
        raise ValueError(f"depth must be one of {list(DEPTH_MODES)}, got {depth!r}")
    path = Path(path)
    exr = read_exr_file(path)
    if color_channels is not None:
        if len(color_channels) != 3:
            raise ValueError(f"color_channels must name 3 channels (R, G, B), got {tuple(color_channels)}")
        names = tuple(exr.resolve(c, "color_channels") for c in color_channels)
    else:
        names = _color_channels(exr)
    if depth == "none":
        zname = None
    elif depth_channel is not None:
        zname = exr.resolve(depth_channel, "depth_channel")
    else:
        zname = _depth_channel(exr, required=depth == "required")
    if label_channel is not None:
        lname = exr.resolve(label_channel, "label_channel")
    else:
        lname = None if labels is None else _label_channel(exr, labels)
    color = np.stack([exr.pixels(c).astype(np.float32) for c in names], axis=-1)
    depth_image = None if zname is None else background_to_inf(exr.pixels(zname), threshold=background_depth)
    if depth_image is not None and color.shape[:2] != depth_image.shape:
        raise FormatError(f"{path}: colour is {color.shape[1::-1]} px but depth {zname} is "
                          f"{depth_image.shape[::-1]} px")
    label_image = None
    if lname is not None:
        label_image = _to_labels(exr, lname)
        if label_image.shape != color.shape[:2]:
            raise FormatError(f"{path}: labels {lname} are {label_image.shape[::-1]} px but colour {names[0]} is "
                              f"{color.shape[1::-1]} px")
    return ExrView(path, color, depth_image, label_image, names, zname, lname)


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
    return sorted((p for p in folder.iterdir() if p.suffix.lower() == ".exr"), key=natural_key)


def select_frames(frames: list, frames_range: range | None) -> tuple[list, int]:
    """The frames (lists of views) of ``frames_range`` (None: all) and the recording index of the first."""
    if frames_range is None:
        return frames, 0
    if (not isinstance(frames_range, range) or frames_range.step != 1
            or not 0 <= frames_range.start < frames_range.stop <= len(frames)):
        raise IndexError(f"frames {frames_range} must be a non-empty step-1 range within the {len(frames)} "
                         "frame(s) of the views")
    return frames[frames_range.start:frames_range.stop], frames_range.start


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
    frames: range | None = None,
    depth: Literal["required", "auto", "none"] = "required",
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
        frames: read only these frames of ``views`` (a step-1 ``range``, default all) — a window of a video
            (:mod:`froxwarp.video`); the light field's ``first_frame`` is ``frames.start``.
        depth: ``"required"`` (default: every view needs a depth channel), ``"auto"`` (the first view
            decides: with a depth channel every view needs it, without one the light field has no depth),
            ``"none"`` (colour only; depth channels are not read).

    Returns:
        A light field with float32 colour (as stored), float32 depth (metres, inf background; ``None`` without
        depth), int32 labels or ``None``, and ``color_encoding`` set.

    Raises:
        FileNotFoundError: a file or folder is missing; FormatError: a file is broken, or the number of
        files or an image size does not fit ``cameras``.
    """
    check_color_encoding(color_encoding)
    if depth not in DEPTH_MODES:
        raise ValueError(f"depth must be one of {list(DEPTH_MODES)}, got {depth!r}")
    frames_range = frames
    n = len(cameras)
    if isinstance(views, (str, os.PathLike)):
        folder = Path(views)
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such folder of EXR views")
        direct = _exr_files(folder)
        if direct:
            frames = [direct]
        else:
            subdirs = sorted((d for d in folder.iterdir() if d.is_dir()), key=natural_key)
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
    frames, first_frame = select_frames(frames, frames_range)
    shape = (len(frames), n, cameras.height, cameras.width)
    color = depth_image = label_image = None  # allocated once the first view has the cameras' image size
    for t, frame in enumerate(frames):
        for k, path in enumerate(frame):
            view = read_exr_passes(
                path, color_channels=color_channels, depth_channel=depth_channel, labels=labels,
                label_channel=label_channel, background_depth=background_depth, depth=depth,
            )
            if view.color.shape[:2] != shape[2:]:
                raise FormatError(
                    f"{path}: image is {view.color.shape[1]}x{view.color.shape[0]} px but camera {k} expects "
                    f"{cameras.width}x{cameras.height}"
                )
            if t == 0 and k == 0:  # the first view fixes the channels of all views (and whether there is depth)
                color = np.empty((*shape, 3), dtype=np.float32)
                color_channels, depth_channel = view.color_channels, view.depth_channel
                label_channel, labels = view.label_channel, None
                if view.depth is not None:
                    depth_image, depth = np.empty(shape, dtype=np.float32), "required"
                else:
                    depth = "none"
                if view.labels is not None:
                    label_image = np.empty(shape, dtype=np.int32)
            color[t, k] = view.color
            if depth_image is not None:
                depth_image[t, k] = view.depth
            if label_image is not None:
                label_image[t, k] = view.labels
    return LightField(cameras, color, depth_image, labels=label_image, color_encoding=color_encoding,
                      frame_rate=frame_rate, first_frame=first_frame, name=name)
