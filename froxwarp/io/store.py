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
    ``color_scale`` is 255, else ``linear``). Arrays:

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

``froxwarp.LightField``
    metadata: ``cameras`` (:meth:`CameraArray.to_dict`), ``num_frames``, ``frame_rate`` (or null),
    ``name``, ``color_encoding`` (as for fields; without it: ``srgb`` for ``|u1`` colour, else ``linear``).
    Arrays: ``color`` (T, N, H, W, 3) ``|u1`` (0–255), ``<f2`` or ``<f4`` (0–1 nominal), ``depth``
    (T, N, H, W) ``<f4``, planar metres (``inf`` = background; NaN, −inf, ≤ 0 = invalid ray), and
    ``labels`` (T, N, H, W) ``<i4``, present only for a light field with labels.

Saving streams one array at a time into the archive, so it needs at most one host copy of one array
(none for CPU fields and light fields) on top of the data itself.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import os
import secrets
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import warp as wp

from .._version import __version__
from .._device import resolve_device, to_device
from ..cameras import CameraArray
from ..field import FIELD_ARRAYS, OPTIONAL_ARRAYS, FroxelField, InvariantError
from ..grid import FroxelGrid
from ..lightfield import COLOR_ENCODINGS, LightField, default_color_encoding
from . import FormatError

__all__ = [
    "FormatError",
    "FORMAT_VERSION",
    "FIELD_FORMAT",
    "LIGHTFIELD_FORMAT",
    "save_field",
    "load_field",
    "save_lightfield",
    "load_lightfield",
    "atomic_write",
]

#: Format version this module writes; it reads every version up to this one.
FORMAT_VERSION = 1
#: ``format`` of a froxel-field file (suffix ``.froxel`` by convention).
FIELD_FORMAT = "froxwarp.FroxelField"
#: ``format`` of a light-field file (suffix ``.lightfield`` by convention).
LIGHTFIELD_FORMAT = "froxwarp.LightField"

_MANIFEST = "manifest.json"
_ZIP_MAGIC = b"PK\x03\x04"
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed member timestamps: saving the same data gives the same bytes
_CHUNK_BYTES = 1 << 20  # bytes per read or write: bounds the extra memory of streaming
_LOADERS = {FIELD_FORMAT: "load_field", LIGHTFIELD_FORMAT: "load_lightfield"}

# Field arrays: name -> (length symbol, {numpy dtype: Warp dtype}, trailing numpy shape).
_FIELD_SCHEMA: dict[str, tuple[str, dict[np.dtype, Any], tuple[int, ...]]] = {
    "keys": ("F", {np.dtype("<u8"): wp.uint64}, ()),
    "counts": ("F", {np.dtype("<i4"): wp.int32}, ()),
    "offsets": ("F+1", {np.dtype("<i4"): wp.int32}, ()),
    "camera_counts": ("F", {np.dtype("<i4"): wp.int32}, ()),
    "mean_color": ("F", {np.dtype("<f4"): wp.vec3f}, (3,)),
    "spread": ("F", {np.dtype("<f4"): wp.vec3f}, (3,)),
    "centroid_ref": ("F", {np.dtype("<f4"): wp.vec3f}, (3,)),
    "depth_range": ("F", {np.dtype("<f4"): wp.vec2f}, (2,)),
    "ray_color": ("R", {np.dtype("|u1"): wp.uint8, np.dtype("<f2"): wp.float16, np.dtype("<f4"): wp.float32}, (3,)),
    "ray_depth": ("R", {np.dtype("<f4"): wp.float32}, ()),
    "ray_camera": ("R", {np.dtype("<i4"): wp.int32}, ()),
    "ray_pixel": ("R", {np.dtype("<i4"): wp.vec2i}, (2,)),
    "classes": ("F", {np.dtype("<i4"): wp.int32}, ()),
    "majority_label": ("F", {np.dtype("<i4"): wp.int32}, ()),
    "label_purity": ("F", {np.dtype("<f4"): wp.float32}, ()),
}
_LIGHTFIELD_COLOR_DTYPES = (np.dtype("|u1"), np.dtype("<f2"), np.dtype("<f4"))
# The manifest's arrays: name -> (dtype, shape).
_ArrayEntries = dict[str, tuple[np.dtype, tuple[int, ...]]]


# -- atomic writes ----------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open ``path`` for writing so that it appears complete or not at all.

    Yields a binary file on a hidden temporary file in the same folder (``.<name>.<random>.tmp``, created
    with the usual umask permissions). When the block ends normally the data is flushed, fsynced and the
    temporary file renamed over ``path`` (``os.replace``, atomic), then the folder is fsynced. When the
    block raises — any exception, KeyboardInterrupt included — the temporary file is removed and
    ``path`` keeps its previous content (or stays absent).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    if os.name == "posix":  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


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
    sizes = {"F": field.num_froxels, "F+1": field.num_froxels + 1, "R": field.num_rays}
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
    }
    names = FIELD_ARRAYS + tuple(name for name in OPTIONAL_ARRAYS if getattr(field, name) is not None)

    def fetch(name: str) -> np.ndarray:
        array = field.numpy(name)
        _check_field_array(name, array.dtype, array.shape, sizes, f"save_field({path})")
        return array

    arrays = [(name, functools.partial(fetch, name)) for name in names] + [("invalid_rays", lambda: invalid)]
    _write_container(path, FIELD_FORMAT, metadata, arrays, compress=compress, info=info)


def save_lightfield(path: str | os.PathLike, lightfield: LightField, *, compress: bool = False) -> None:
    """Write ``lightfield`` to ``path`` (a ``.lightfield`` file, format in the module docstring), atomically.

    Colour stays in its source dtype and depth is float32 as stored (NaN and inf kept bit-exactly).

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
    }
    arrays = [("color", lambda: lightfield.color), ("depth", lambda: lightfield.depth)]
    if lightfield.labels is not None:
        arrays.append(("labels", lambda: lightfield.labels))
    _write_container(path, LIGHTFIELD_FORMAT, metadata, arrays, compress=compress)


def _write_container(
    path: str | os.PathLike,
    format_name: str,
    metadata: dict[str, Any],
    arrays: list[tuple[str, Callable[[], np.ndarray]]],
    *,
    compress: bool,
    info: dict[str, Any] | None = None,
) -> None:
    """Write the archive; each array is fetched only when its turn comes and dropped once written."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with atomic_write(path) as f, zipfile.ZipFile(f, "w") as zf:
        entries = [_write_npy(zf, name, fetch(), method) for name, fetch in arrays]
        manifest: dict[str, Any] = {
            "format": format_name,
            "version": FORMAT_VERSION,
            "froxwarp_version": __version__,
            "arrays": entries,
            "metadata": metadata,
        }
        if info is not None:
            manifest["info"] = info
        member = _member_info(_MANIFEST, method)
        zf.writestr(member, json.dumps(manifest, allow_nan=False).encode("utf-8"))


def _member_info(name: str, method: int) -> zipfile.ZipInfo:
    member = zipfile.ZipInfo(name, date_time=_ZIP_EPOCH)
    member.compress_type = method
    member.external_attr = 0o644 << 16
    return member


def _write_npy(zf: zipfile.ZipFile, name: str, array: np.ndarray, method: int) -> dict[str, Any]:
    """Stream ``array`` into member ``<name>.npy`` in chunks (no copy of a C-contiguous little-endian array)."""
    array = np.ascontiguousarray(array)
    array = array.astype(array.dtype.newbyteorder("<"), copy=False)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, np.lib.format.header_data_from_array_1_0(array))
    member = _member_info(f"{name}.npy", method)
    member.file_size = header.tell() + array.nbytes  # lets zipfile choose ZIP64 records up front
    data = memoryview(array.reshape(-1).view(np.uint8))
    with zf.open(member, "w") as out:
        out.write(header.getvalue())
        for start in range(0, len(data), _CHUNK_BYTES):
            out.write(data[start : start + _CHUNK_BYTES])
    return {"name": name, "member": member.filename, "dtype": array.dtype.str, "shape": list(array.shape)}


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
    with _open_container(path, FIELD_FORMAT) as (zf, manifest, entries):
        meta = _get(manifest, "metadata", dict, path, "manifest")
        grid = _from_dict(FroxelGrid.from_dict, meta, "grid", path)
        cameras = _from_dict(CameraArray.from_dict, meta, "cameras", path)
        num_frames = _get(meta, "num_frames", int, path, "metadata")
        frame_rate = _get(meta, "frame_rate", (float, int, type(None)), path, "metadata")
        color_scale = _get(meta, "color_scale", (float, int), path, "metadata")
        input_rays = _get(meta, "input_rays", int, path, "metadata")
        reduction = _get(meta, "reduction", (str, type(None)), path, "metadata")
        color_encoding = _encoding(meta, "srgb" if color_scale == 255 else "linear", path)
        info = _get(manifest, "info", dict, path, "manifest")

        for name in FIELD_ARRAYS + ("invalid_rays",):
            if name not in entries:
                raise FormatError(f"{path}: the manifest lists no array {name!r}")
        num_froxels, num_rays = (_length(entries, name, path) for name in ("keys", "ray_depth"))
        sizes = {"F": num_froxels, "F+1": num_froxels + 1, "R": num_rays}
        names = FIELD_ARRAYS + tuple(name for name in OPTIONAL_ARRAYS if name in entries)
        if ("majority_label" in entries) != ("label_purity" in entries):
            raise FormatError(f"{path}: arrays 'majority_label' and 'label_purity' must come together")
        for name in names:
            _check_field_array(name, *entries[name], sizes, str(path), error=FormatError)
        expected = (num_frames, cameras.num_cameras)
        if entries["invalid_rays"] != (np.dtype("<i8"), expected):
            dtype, shape = entries["invalid_rays"]
            raise FormatError(f"{path}: array 'invalid_rays' is {dtype.str} {shape}; expected <i8 {expected}")

        arrays = {}
        for name in names:
            warp_dtype = _FIELD_SCHEMA[name][1][entries[name][0]]
            arrays[name] = to_device(_read_npy(zf, name, entries[name], path), warp_dtype, device)
        invalid = _read_npy(zf, "invalid_rays", entries["invalid_rays"], path)

    field = FroxelField(
        grid=grid, cameras=cameras, num_frames=num_frames,
        frame_rate=None if frame_rate is None else float(frame_rate), color_scale=float(color_scale),
        input_rays=input_rays, invalid_rays=invalid, reduction=reduction, color_encoding=color_encoding, info=info,
        **arrays,
    )
    try:
        field.check_invariants(full=True)
    except InvariantError as exc:
        raise FormatError(f"{path}: inconsistent froxel field: {exc}") from None
    return field


def load_lightfield(path: str | os.PathLike) -> LightField:
    """Read a light field written by :func:`save_lightfield` (arrays bit-exact, colour in its source dtype).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        FormatError: naming the file and the problem (see :func:`load_field`), or stored values a
            :class:`LightField` rejects (e.g. negative colours).
    """
    with _open_container(path, LIGHTFIELD_FORMAT) as (zf, manifest, entries):
        meta = _get(manifest, "metadata", dict, path, "manifest")
        cameras = _from_dict(CameraArray.from_dict, meta, "cameras", path)
        num_frames = _get(meta, "num_frames", int, path, "metadata")
        frame_rate = _get(meta, "frame_rate", (float, int, type(None)), path, "metadata")
        name = _get(meta, "name", str, path, "metadata")
        for array_name in ("color", "depth"):
            if array_name not in entries:
                raise FormatError(f"{path}: the manifest lists no array {array_name!r}")
        views = (num_frames, cameras.num_cameras, cameras.height, cameras.width)
        color_dtype, color_shape = entries["color"]
        if color_dtype not in _LIGHTFIELD_COLOR_DTYPES or color_shape != views + (3,):
            raise FormatError(f"{path}: array 'color' is {color_dtype.str} {color_shape}; expected |u1, <f2 or "
                              f"<f4 {views + (3,)}")
        if entries["depth"] != (np.dtype("<f4"), views):
            raise FormatError(f"{path}: array 'depth' is {entries['depth'][0].str} {entries['depth'][1]}; "
                              f"expected <f4 {views}")
        color_encoding = _encoding(meta, default_color_encoding(color_dtype), path)
        if "labels" in entries and entries["labels"] != (np.dtype("<i4"), views):
            raise FormatError(f"{path}: array 'labels' is {entries['labels'][0].str} {entries['labels'][1]}; "
                              f"expected <i4 {views}")
        color = _read_npy(zf, "color", entries["color"], path)
        depth = _read_npy(zf, "depth", entries["depth"], path)
        labels = _read_npy(zf, "labels", entries["labels"], path) if "labels" in entries else None
    try:
        return LightField(cameras, color, depth, labels=labels, color_encoding=color_encoding, frame_rate=frame_rate,
                          name=name)
    except ValueError as exc:
        raise FormatError(f"{path}: the stored light field is invalid: {exc}") from None


@contextlib.contextmanager
def _open_container(
    path: str | os.PathLike, format_name: str
) -> Iterator[tuple[zipfile.ZipFile, dict[str, Any], _ArrayEntries]]:
    """Open the archive, check magic, format name and version; yield (zip, manifest, {name: (dtype, shape)})."""
    with open(path, "rb") as f:
        magic = f.read(len(_ZIP_MAGIC))
        if magic != _ZIP_MAGIC:
            raise FormatError(f"{path}: not a froxwarp file (starts with {magic!r}, expected a ZIP archive "
                              f"{_ZIP_MAGIC!r})")
        try:
            zf = zipfile.ZipFile(f)
        except (zipfile.BadZipFile, EOFError, ValueError) as exc:
            raise FormatError(f"{path}: damaged or truncated froxwarp file: its ZIP directory is unreadable ({exc})"
                              ) from None
        with zf:
            manifest = _read_manifest(zf, path)
            found = _get(manifest, "format", str, path, "manifest")
            if found != format_name:
                hint = f"; open it with {_LOADERS[found]}" if found in _LOADERS else ""
                raise FormatError(f"{path}: is a {found!r} file, not a {format_name!r} file{hint}")
            version = manifest.get("version")
            if not isinstance(version, int) or isinstance(version, bool) or version < 1:
                raise FormatError(f"{path}: manifest version {version!r} is not a positive integer")
            if version > FORMAT_VERSION:
                raise FormatError(
                    f"{path}: written with format version {version} (froxwarp "
                    f"{manifest.get('froxwarp_version', '?')}); this froxwarp {__version__} reads versions up to "
                    f"{FORMAT_VERSION}: upgrade froxwarp"
                )
            yield zf, manifest, _array_entries(manifest, path)


def _read_manifest(zf: zipfile.ZipFile, path: str | os.PathLike) -> dict[str, Any]:
    try:
        raw = zf.read(_MANIFEST)
    except KeyError:
        raise FormatError(f"{path}: not a froxwarp file (the archive has no {_MANIFEST})") from None
    except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise FormatError(f"{path}: {_MANIFEST} is damaged ({exc})") from None
    try:
        manifest = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: {_MANIFEST} is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise FormatError(f"{path}: {_MANIFEST} must hold a JSON object, got {type(manifest).__name__}")
    return manifest


def _array_entries(manifest: dict[str, Any], path: str | os.PathLike) -> _ArrayEntries:
    entries: _ArrayEntries = {}
    for i, entry in enumerate(_get(manifest, "arrays", list, path, "manifest")):
        where = f"manifest arrays[{i}]"
        if not isinstance(entry, dict):
            raise FormatError(f"{path}: {where} must be an object")
        name = _get(entry, "name", str, path, where)
        if _get(entry, "member", str, path, where) != f"{name}.npy":
            raise FormatError(f"{path}: {where}: member {entry['member']!r} must be {name + '.npy'!r}")
        shape = _get(entry, "shape", list, path, where)
        if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise FormatError(f"{path}: {where}: shape {shape!r} must be a list of non-negative integers")
        try:
            dtype = np.dtype(_get(entry, "dtype", str, path, where))
        except (TypeError, ValueError):
            raise FormatError(f"{path}: {where}: dtype {entry['dtype']!r} is not a NumPy type string") from None
        if dtype.hasobject or dtype.byteorder == ">":
            raise FormatError(f"{path}: {where}: dtype {entry['dtype']!r} must be a little-endian plain type")
        entries[name] = (dtype, tuple(shape))
    return entries


def _read_npy(zf: zipfile.ZipFile, name: str, entry: tuple[np.dtype, tuple[int, ...]],
              path: str | os.PathLike) -> np.ndarray:
    """Read member ``<name>.npy`` into a new array after checking its header against the manifest entry."""
    member = f"{name}.npy"
    try:
        info = zf.getinfo(member)
    except KeyError:
        raise FormatError(f"{path}: array {name!r} is missing (no member {member})") from None
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise FormatError(f"{path}: member {member} uses ZIP method {info.compress_type}; only stored (0) and "
                          "deflated (8) are allowed")
    dtype, shape = entry
    try:
        with zf.open(info) as fp:
            version = np.lib.format.read_magic(fp)
            if version == (1, 0):
                header = np.lib.format.read_array_header_1_0(fp)
            elif version == (2, 0):
                header = np.lib.format.read_array_header_2_0(fp)
            else:
                raise FormatError(f"{path}: member {member} has .npy version {version}; expected 1.0 or 2.0")
            if header != (shape, False, dtype):
                raise FormatError(
                    f"{path}: array {name!r} is stored as {header[2].str} {header[0]}"
                    f"{' (Fortran order)' if header[1] else ''} but the manifest says {dtype.str} {shape}"
                )
            expected = fp.tell() + math.prod(shape) * dtype.itemsize
            if info.file_size != expected:  # checked before allocating: a damaged shape cannot exhaust memory
                raise FormatError(f"{path}: member {member} holds {info.file_size} bytes; its header needs "
                                  f"{expected}")
            array = np.empty(shape, dtype)
            data = memoryview(array.reshape(-1).view(np.uint8))
            at = 0
            while at < len(data):
                got = fp.readinto(data[at : at + _CHUNK_BYTES])
                if not got:
                    raise FormatError(f"{path}: array {name!r} is truncated ({at} of {len(data)} bytes)")
                at += got
            if fp.read(1):  # also reaches the end of the member, where zipfile verifies the CRC-32
                raise FormatError(f"{path}: array {name!r} has data beyond its shape")
    except FormatError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
        raise FormatError(f"{path}: array {name!r} is damaged ({exc})") from None
    return array


def _check_field_array(name: str, dtype: np.dtype, shape: tuple[int, ...], sizes: dict[str, int], where: str,
                       *, error: type[Exception] = ValueError) -> None:
    """Raise ``error`` unless a field array has a dtype and shape the format holds."""
    length, dtypes, tail = _FIELD_SCHEMA[name]
    expected = (sizes[length],) + tail
    if np.dtype(dtype).newbyteorder("<") not in dtypes or tuple(shape) != expected:
        names = " or ".join(d.str for d in dtypes)
        raise error(f"{where}: array {name!r} is {np.dtype(dtype).str} {tuple(shape)}; expected {names} {expected} "
                    f"(F = {sizes['F']} froxels, R = {sizes['R']} rays)")


def _length(entries: _ArrayEntries, name: str, path: str | os.PathLike) -> int:
    shape = entries[name][1]
    if len(shape) != 1:
        raise FormatError(f"{path}: array {name!r} has shape {shape}; expected one dimension")
    return shape[0]


def _get(obj: dict[str, Any], key: str, kind: type | tuple[type, ...], path: str | os.PathLike, where: str) -> Any:
    """``obj[key]`` checked against ``kind`` (JSON booleans are not integers); FormatError otherwise."""
    if key not in obj:
        raise FormatError(f"{path}: {where} has no {key!r}")
    value = obj[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise FormatError(f"{path}: {where}.{key} must be {names}, got {value!r}"[:300])
    return value


def _encoding(meta: dict[str, Any], default: str, path: str | os.PathLike) -> str:
    """The metadata's ``color_encoding`` (``default`` for files written before it existed)."""
    encoding = meta.get("color_encoding", default)
    if encoding not in COLOR_ENCODINGS:
        raise FormatError(f"{path}: metadata color_encoding = {encoding!r}; expected one of {COLOR_ENCODINGS}")
    return encoding


def _from_dict(build: Callable[[dict], Any], meta: dict[str, Any], key: str, path: str | os.PathLike) -> Any:
    """``build(meta[key])`` (a ``from_dict``); FormatError naming the key when the description is invalid."""
    data = _get(meta, key, dict, path, "metadata")
    try:
        return build(data)
    except (TypeError, ValueError, KeyError) as exc:
        raise FormatError(f"{path}: metadata.{key} is invalid: {exc!r}") from None
