"""Lossless, versioned files for froxel fields (``.froxel``) and light fields (``.lightfield``).

:func:`save_field` / :func:`load_field` and :func:`save_lightfield` / :func:`load_lightfield` round-trip
every array bit-exactly (uint64 keys, ray colours in their source dtype, NaN and inf depths, classes)
together with the metadata. Writes are atomic (:func:`atomic_write`): a crash or an exception never leaves
a partial file under the final name. Loading a damaged or foreign file raises :class:`FormatError`
(a ``ValueError``) naming the file and what is wrong; a missing file raises ``FileNotFoundError``.

File format, version 1
======================

A file is a ZIP archive (PKWARE APPNOTE 6.3; ZIP64 records where a member needs them). It starts with a
local file header (bytes ``PK\\x03\\x04``). Each member is stored (method 0, the default) or deflated
(method 8, ``compress=True``). Members:

``manifest.json``
    A UTF-8 JSON object (RFC 8259, so no NaN or Infinity; froxwarp writes it as the last member):

    * ``format``: ``"froxwarp.FroxelField"`` or ``"froxwarp.LightField"``;
    * ``version``: integer format version, ``1`` here; a reader rejects versions newer than its own;
    * ``froxwarp_version``: the froxwarp release that wrote the file (informative only);
    * ``arrays``: a list of ``{"name", "member", "dtype", "shape"}``, one per array member: ``dtype`` is a
      NumPy type string, always little-endian or single-byte (``"<u8"``, ``"<i8"``, ``"<i4"``, ``"<f4"``,
      ``"<f2"``, ``"|u1"``), ``shape`` a list of integers;
    * ``metadata``: an object, per format below;
    * ``info`` (field files only): the entries of :attr:`FroxelField.info` that JSON can hold (others are
      left out with a warning). They load back as their JSON image (tuples become lists).

``<name>.npy``, one per entry of ``arrays``
    A NumPy ``.npy`` file, format version 1.0 or 2.0 (magic ``\\x93NUMPY``, then a header dict with
    ``descr``, ``fortran_order: False`` and ``shape``), C order, whose dtype and shape equal the manifest
    entry. Since every array is a ``.npy`` member, ``numpy.load(path)`` opens the file as an ``.npz``.

Members the manifest does not name are ignored. In the shapes below ``F`` is the number of froxels,
``R`` of stored rays, ``T`` of frames, ``N`` of cameras and ``H × W`` the image size.

``froxwarp.FroxelField`` (see :mod:`froxwarp.field` for the meaning and units of each array)
    metadata: ``grid`` (:meth:`FroxelGrid.to_dict`: ``fx_ref, fy_ref, cx_ref, cy_ref`` pixels, ``x_ref,
    y_ref, baseline`` metres, ``lateral_scale, depth_scale``, ``time_subdivisions``), ``cameras``
    (:meth:`CameraArray.to_dict`), ``num_frames``, ``frame_rate`` (frames per second or null),
    ``color_scale`` (the stored ray colour value that means 1.0), ``input_rays``, ``reduction`` (null
    or the reduction mode), ``color_encoding`` (``"srgb"`` or ``"linear"``; files without it: ``srgb`` when
    ``color_scale`` is 255, else ``linear``), ``first_frame`` (the recording frame of the field's frame 0, for a
    window of a streamed video; files without it: 0). Arrays:

    ==============  ===============  ==============================================================
    name            dtype            shape
    ==============  ===============  ==============================================================
    keys            <u8              (F,)
    counts          <i4              (F,)
    offsets         <i4              (F + 1,)
    camera_counts   <i4              (F,)
    mean_color      <f4              (F, 3)
    spread          <f4              (F, 3)
    centroid_ref    <f4              (F, 3)
    depth_range     <f4              (F, 2)
    ray_color       |u1, <f2 or <f4  (R, 3)
    ray_depth       <f4              (R,)
    ray_camera      <i4              (R,)
    ray_pixel       <i4              (R, 2)
    invalid_rays    <i8              (T, N)
    classes         <i4              (F,), present only for a classified field
    majority_label  <i4              (F,), present only for a field of a light field with labels
    label_purity    <f4              (F,), present together with majority_label
    ==============  ===============  ==============================================================

    A reader checks Σ counts = offsets[F] = R, and for an unreduced field R = input_rays − Σ invalid_rays.
    Every row but ``invalid_rays`` is :data:`froxwarp.field.FIELD_SCHEMA`, which both writer and reader use.

``froxwarp.LightField``
    metadata: ``cameras`` (:meth:`CameraArray.to_dict`), ``num_frames``, ``frame_rate`` (or null),
    ``name``, ``color_encoding`` (as for fields; without it: ``srgb`` for ``|u1`` colour, else ``linear``),
    ``first_frame`` (as for fields).
    Arrays: ``color`` (T, N, H, W, 3) ``|u1`` (0–255), ``<f2`` or ``<f4`` (0–1 nominal), ``depth``
    (T, N, H, W) ``<f4``, planar metres (``inf`` = background; NaN, −inf, ≤ 0 = invalid ray), absent for a
    light field without depth (a colour-only capture; metadata ``has_depth: false``), and ``labels``
    (T, N, H, W) ``<i4``, present only for a light field with labels.

Saving streams one array at a time into the archive, so it needs at most one host copy of one array
(none for CPU fields and light fields) on top of the data itself. The container (atomic writes, ``.npy``
members, manifest checks) is :mod:`froxwarp.io.archive`.
"""

from __future__ import annotations

import functools
import json
import math
import os
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import warp as wp

from .._device import resolve_device, to_device
from ..cameras import CameraArray
from ..field import FIELD_ARRAYS, FIELD_SCHEMA, FroxelField, InvariantError
from ..grid import FroxelGrid
from ..lightfield import COLOR_ENCODINGS, LightField, default_color_encoding
from . import FormatError
from .archive import (FORMAT_VERSION, ArrayEntries, atomic_write, checked, open_archive, read_npy, read_npy_rows,
                      write_archive)

__all__ = [
    "FormatError",
    "FORMAT_VERSION",
    "FIELD_FORMAT",
    "LIGHTFIELD_FORMAT",
    "save_field",
    "load_field",
    "save_lightfield",
    "load_lightfield",
    "lightfield_frame_count",
    "atomic_write",
]

#: ``format`` of a froxel-field file (suffix ``.froxel`` by convention).
FIELD_FORMAT = "froxwarp.FroxelField"
#: ``format`` of a light-field file (suffix ``.lightfield`` by convention).
LIGHTFIELD_FORMAT = "froxwarp.LightField"

_LOADERS = {FIELD_FORMAT: "load_field", LIGHTFIELD_FORMAT: "load_lightfield"}

_LIGHTFIELD_COLOR_DTYPES = (np.dtype("|u1"), np.dtype("<f2"), np.dtype("<f4"))


# -- writing --------------------------------------------------------------------------------------
def save_field(path: str | os.PathLike, field: FroxelField, *, compress: bool = False) -> None:
    """Write ``field`` to ``path`` (a ``.froxel`` file, format in the module docstring), atomically.

    Args:
        path: destination file; an existing file is replaced only once the new one is complete.
        field: the froxel field, on any device (CUDA arrays are copied to the host one at a time).
        compress: deflate the members (smaller, slower) instead of storing them.

    Raises:
        TypeError: ``field`` is not a :class:`FroxelField`.
        InvariantError: the field's ray counts are inconsistent (it could not be loaded back).
        ValueError: an array has a dtype or shape the format does not hold.
    """
    if not isinstance(field, FroxelField):
        raise TypeError(f"save_field({path}): expected a FroxelField, got {type(field).__name__}")
    field.check_invariants(full=False)
    invalid = np.asarray(field.invalid_rays)
    expected = (field.num_frames, field.cameras.num_cameras)
    if invalid.dtype != np.int64 or invalid.shape != expected:
        raise ValueError(f"save_field({path}): invalid_rays must be int64 {expected}, got {invalid.dtype} "
                         f"{invalid.shape}")
    info = _json_info(field.info, path)
    metadata = {
        "grid": field.grid.to_dict(),
        "cameras": field.cameras.to_dict(),
        "num_frames": int(field.num_frames),
        "frame_rate": field.frame_rate,
        "color_scale": float(field.color_scale),
        "input_rays": int(field.input_rays),
        "reduction": field.reduction,
        "color_encoding": field.color_encoding,
        "first_frame": int(field.first_frame),
    }
    lengths = field.lengths

    def fetch(name: str) -> np.ndarray:
        array = field.numpy(name)
        FIELD_SCHEMA[name].check(array.dtype, array.shape, lengths, f"save_field({path})")
        return array

    arrays = [(name, functools.partial(fetch, name)) for name in field.arrays()] + [("invalid_rays", lambda: invalid)]
    write_archive(path, FIELD_FORMAT, metadata, arrays, compress=compress, info=info)


def save_lightfield(path: str | os.PathLike, lightfield: LightField, *, compress: bool = False) -> None:
    """Write ``lightfield`` to ``path`` (a ``.lightfield`` file, format in the module docstring), atomically.

    Colour stays in its source dtype and depth is float32 as stored (NaN and inf kept bit-exactly); a light
    field without depth is saved without its ``depth`` array and loads back without depth.

    Args:
        path: destination file; an existing file is replaced only once the new one is complete.
        lightfield: the light field (4D or 5D).
        compress: deflate the members (smaller, slower) instead of storing them.
    """
    if not isinstance(lightfield, LightField):
        raise TypeError(f"save_lightfield({path}): expected a LightField, got {type(lightfield).__name__}")
    metadata = {
        "cameras": lightfield.cameras.to_dict(),
        "num_frames": int(lightfield.num_frames),
        "frame_rate": lightfield.frame_rate,
        "name": lightfield.name,
        "color_encoding": lightfield.color_encoding,
        "first_frame": int(lightfield.first_frame),
        "has_depth": lightfield.has_depth,
    }
    arrays = [("color", lambda: lightfield.color)]
    if lightfield.has_depth:
        arrays.append(("depth", lambda: lightfield.depth))
    if lightfield.labels is not None:
        arrays.append(("labels", lambda: lightfield.labels))
    write_archive(path, LIGHTFIELD_FORMAT, metadata, arrays, compress=compress)


def _json_info(info: dict[str, Any], path: str | os.PathLike) -> dict[str, Any]:
    """The entries of ``info`` that strict JSON holds; warns naming the ones left out."""
    kept, dropped = {}, []
    for key, value in info.items():
        try:
            if not isinstance(key, str):
                raise TypeError("key is not a string")
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError):
            dropped.append(key)
        else:
            kept[key] = value
    if dropped:
        warnings.warn(f"save_field({path}): info entries {dropped} are not JSON-serialisable and are not saved",
                      stacklevel=3)
    return kept


# -- reading --------------------------------------------------------------------------------------
def load_field(path: str | os.PathLike, *, device: str | wp.context.Device | None = None) -> FroxelField:
    """Read a froxel field written by :func:`save_field`.

    Args:
        path: a ``.froxel`` file.
        device: Warp device for the arrays; default CUDA when present, else the CPU (where the arrays
            wrap the loaded buffers without a further copy).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        FormatError: naming the file and the problem: not a froxwarp file, another format (e.g. a light
            field), a newer version, a missing or damaged array, a dtype or shape that disagrees with the
            manifest or the format, or inconsistent ray counts.
    """
    device = resolve_device(device)
    with open_archive(path, FIELD_FORMAT, loaders=_LOADERS) as (zf, manifest, entries):
        meta = checked(manifest, "metadata", dict, path, "manifest")
        grid = _from_dict(FroxelGrid.from_dict, meta, "grid", path)
        cameras = _from_dict(CameraArray.from_dict, meta, "cameras", path)
        num_frames = checked(meta, "num_frames", int, path, "metadata")
        frame_rate = checked(meta, "frame_rate", (float, int, type(None)), path, "metadata")
        color_scale = checked(meta, "color_scale", (float, int), path, "metadata")
        if not (math.isfinite(color_scale) and color_scale > 0):
            raise FormatError(f"{path}: metadata color_scale = {color_scale!r} must be a positive number (255 for uint8 "
                              "ray colours, 1 for float)")
        if frame_rate is not None and not (math.isfinite(frame_rate) and frame_rate > 0):
            raise FormatError(f"{path}: metadata frame_rate = {frame_rate!r} must be positive frames per second or null")
        input_rays = checked(meta, "input_rays", int, path, "metadata")
        reduction = checked(meta, "reduction", (str, type(None)), path, "metadata")
        color_encoding = _encoding(meta, "srgb" if color_scale == 255 else "linear", path)
        first_frame = _first_frame(meta, path)
        info = checked(manifest, "info", dict, path, "manifest")

        for name in FIELD_ARRAYS + ("invalid_rays",):
            if name not in entries:
                raise FormatError(f"{path}: the manifest lists no array {name!r}")
        num_froxels, num_rays = (_length(entries, name, path) for name in ("keys", "ray_depth"))
        lengths = {"F": num_froxels, "F+1": num_froxels + 1, "R": num_rays}
        names = [name for name, spec in FIELD_SCHEMA.items() if not spec.optional or name in entries]
        if ("majority_label" in entries) != ("label_purity" in entries):
            raise FormatError(f"{path}: arrays 'majority_label' and 'label_purity' must come together")
        for name in names:
            FIELD_SCHEMA[name].check(*entries[name], lengths, str(path), error=FormatError)
        expected = (num_frames, cameras.num_cameras)
        if entries["invalid_rays"] != (np.dtype("<i8"), expected):
            dtype, shape = entries["invalid_rays"]
            raise FormatError(f"{path}: array 'invalid_rays' is {dtype.str} {shape}; expected <i8 {expected}")

        arrays = {}
        for name in names:
            warp_dtype = FIELD_SCHEMA[name].dtypes[entries[name][0]]
            arrays[name] = to_device(read_npy(zf, name, entries[name], path), warp_dtype, device)
        invalid = read_npy(zf, "invalid_rays", entries["invalid_rays"], path)

    field = FroxelField(
        grid=grid, cameras=cameras, num_frames=num_frames,
        frame_rate=None if frame_rate is None else float(frame_rate), color_scale=float(color_scale),
        input_rays=input_rays, invalid_rays=invalid, reduction=reduction, color_encoding=color_encoding,
        first_frame=first_frame, info=info, **arrays,
    )
    try:
        field.check_invariants(full=True)
    except InvariantError as exc:
        raise FormatError(f"{path}: inconsistent froxel field: {exc}") from None
    return field


def load_lightfield(path: str | os.PathLike, *, frames: range | None = None) -> LightField:
    """Read a light field written by :func:`save_lightfield` (arrays bit-exact, colour in its source dtype).

    Args:
        path: a ``.lightfield`` file.
        frames: read only these frames (a step-1 ``range`` of the file's frame indices; default all) — a window
            of a video, read by seeking, in the memory of those frames alone (:mod:`froxwarp.video`). The
            light field's ``first_frame`` is the file's plus ``frames.start``.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        FormatError: naming the file and the problem (see :func:`load_field`), or stored values a
            :class:`LightField` rejects (e.g. negative colours).
        IndexError: ``frames`` reaches outside the file's frames.
    """
    with open_archive(path, LIGHTFIELD_FORMAT, loaders=_LOADERS) as (zf, manifest, entries):
        meta = checked(manifest, "metadata", dict, path, "manifest")
        cameras = _from_dict(CameraArray.from_dict, meta, "cameras", path)
        num_frames = checked(meta, "num_frames", int, path, "metadata")
        frame_rate = checked(meta, "frame_rate", (float, int, type(None)), path, "metadata")
        name = checked(meta, "name", str, path, "metadata")
        first_frame = _first_frame(meta, path)
        has_depth = checked(meta, "has_depth", bool, path, "metadata") if "has_depth" in meta else True
        for array_name in ("color", "depth") if has_depth else ("color",):
            if array_name not in entries:
                raise FormatError(f"{path}: the manifest lists no array {array_name!r}")
        if not has_depth and "depth" in entries:
            raise FormatError(f"{path}: metadata has_depth is false but the manifest lists an array 'depth'")
        views = (num_frames, cameras.num_cameras, cameras.height, cameras.width)
        color_dtype, color_shape = entries["color"]
        if color_dtype not in _LIGHTFIELD_COLOR_DTYPES or color_shape != views + (3,):
            raise FormatError(f"{path}: array 'color' is {color_dtype.str} {color_shape}; expected |u1, <f2 or "
                              f"<f4 {views + (3,)}")
        if has_depth and entries["depth"] != (np.dtype("<f4"), views):
            raise FormatError(f"{path}: array 'depth' is {entries['depth'][0].str} {entries['depth'][1]}; "
                              f"expected <f4 {views}")
        color_encoding = _encoding(meta, default_color_encoding(color_dtype), path)
        if "labels" in entries and entries["labels"] != (np.dtype("<i4"), views):
            raise FormatError(f"{path}: array 'labels' is {entries['labels'][0].str} {entries['labels'][1]}; "
                              f"expected <i4 {views}")
        names = ("color", "depth") + (("labels",) if "labels" in entries else ())
        if not has_depth:
            names = tuple(n for n in names if n != "depth")
        if frames is None:
            arrays = {n: read_npy(zf, n, entries[n], path) for n in names}
        else:
            if not isinstance(frames, range) or frames.step != 1 or not 0 <= frames.start < frames.stop <= num_frames:
                raise IndexError(f"{path}: frames {frames} must be a non-empty step-1 range within the file's "
                                 f"{num_frames} frame(s)")
            arrays = {n: read_npy_rows(zf, n, entries[n], path, frames) for n in names}
            first_frame += frames.start
    try:
        return LightField(cameras, arrays["color"], arrays.get("depth"), labels=arrays.get("labels"),
                          color_encoding=color_encoding,
                          frame_rate=frame_rate, first_frame=first_frame, name=name)
    except ValueError as exc:
        raise FormatError(f"{path}: the stored light field is invalid: {exc}") from None


def lightfield_frame_count(path: str | os.PathLike) -> int:
    """Frames of the ``.lightfield`` file ``path`` (reads only its manifest)."""
    with open_archive(path, LIGHTFIELD_FORMAT, loaders=_LOADERS) as (_, manifest, _entries):
        return checked(checked(manifest, "metadata", dict, path, "manifest"), "num_frames", int, path, "metadata")


def _first_frame(meta: dict[str, Any], path: str | os.PathLike) -> int:
    value = meta.get("first_frame", 0)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise FormatError(f"{path}: metadata 'first_frame' = {json.dumps(value)} must be an integer >= 0")
    return value


def _length(entries: ArrayEntries, name: str, path: str | os.PathLike) -> int:
    shape = entries[name][1]
    if len(shape) != 1:
        raise FormatError(f"{path}: array {name!r} has shape {shape}; expected one dimension")
    return shape[0]


def _encoding(meta: dict[str, Any], default: str, path: str | os.PathLike) -> str:
    """The metadata's ``color_encoding`` (``default`` for files written before it existed)."""
    encoding = meta.get("color_encoding", default)
    if encoding not in COLOR_ENCODINGS:
        raise FormatError(f"{path}: metadata color_encoding = {encoding!r}; expected one of {COLOR_ENCODINGS}")
    return encoding


def _from_dict(build: Callable[[dict], Any], meta: dict[str, Any], key: str, path: str | os.PathLike) -> Any:
    """``build(meta[key])`` (a ``from_dict``); FormatError naming the key when the description is invalid."""
    data = checked(meta, key, dict, path, "metadata")
    try:
        return build(data)
    except (TypeError, ValueError, KeyError) as exc:
        raise FormatError(f"{path}: metadata.{key} is invalid: {exc!r}") from None
