"""The container of froxwarp's files: a ZIP archive of ``.npy`` members and a ``manifest.json``.

:mod:`froxwarp.io.store` specifies the format (version, members, manifest keys) and what each file kind
holds; this module writes and reads the container: atomic writes, one array at a time streamed into its
member (numpy's ``.npy`` header, then the array's bytes without a copy), the manifest checks, and arrays
read with numpy's ``.npy`` functions after their header agrees with the manifest. Every problem with a file
raises :class:`FormatError` naming it.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import secrets
import zipfile
import zlib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .._version import __version__
from . import FormatError

__all__ = ["FORMAT_VERSION", "ArrayEntries", "atomic_write", "checked", "open_archive", "read_npy", "read_npy_rows",
           "write_archive"]

#: Format version this module writes; it reads every version up to this one.
FORMAT_VERSION = 1

_MANIFEST = "manifest.json"
_ZIP_MAGIC = b"PK\x03\x04"
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed member timestamps: saving the same data gives the same bytes
_CHUNK_BYTES = 1 << 20  # bytes per write: bounds the extra memory of streaming
#: The manifest's arrays: name -> (dtype, shape).
ArrayEntries = dict[str, tuple[np.dtype, tuple[int, ...]]]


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


def write_archive(
    path: str | os.PathLike,
    format_name: str,
    metadata: dict[str, Any],
    arrays: list[tuple[str, Callable[[], np.ndarray]]],
    *,
    compress: bool,
    info: dict[str, Any] | None = None,
) -> None:
    """Write the archive to ``path`` atomically: the arrays' members, then ``manifest.json``.

    Args:
        path: destination file.
        format_name: the manifest's ``format``.
        metadata: the manifest's ``metadata`` (strict JSON).
        arrays: (name, fetch) per array, in member order; each array is fetched only when its turn comes
            and dropped once written, so at most one array is held on top of the caller's data.
        compress: deflate the members instead of storing them.
        info: the manifest's ``info`` (field files), or None to leave it out.
    """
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
    """Write member ``<name>.npy``: numpy's version 1.0 header, then the array's bytes in chunks.

    ``np.lib.format.write_array`` would copy the data 16 MiB at a time (``tobytes``) into a stream that is not
    a real file, such as a ZIP member; a memoryview of a C-contiguous little-endian array copies nothing.
    """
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


@contextlib.contextmanager
def open_archive(
    path: str | os.PathLike, format_name: str, *, loaders: Mapping[str, str]
) -> Iterator[tuple[zipfile.ZipFile, dict[str, Any], ArrayEntries]]:
    """Open the archive, check magic, format name and version; yield (zip, manifest, {name: (dtype, shape)}).

    ``loaders`` maps other format names to the function that opens them (named in the error for those).
    """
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
            found = checked(manifest, "format", str, path, "manifest")
            if found != format_name:
                hint = f"; open it with {loaders[found]}" if found in loaders else ""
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


def _array_entries(manifest: dict[str, Any], path: str | os.PathLike) -> ArrayEntries:
    entries: ArrayEntries = {}
    for i, entry in enumerate(checked(manifest, "arrays", list, path, "manifest")):
        where = f"manifest arrays[{i}]"
        if not isinstance(entry, dict):
            raise FormatError(f"{path}: {where} must be an object")
        name = checked(entry, "name", str, path, where)
        if checked(entry, "member", str, path, where) != f"{name}.npy":
            raise FormatError(f"{path}: {where}: member {entry['member']!r} must be {name + '.npy'!r}")
        shape = checked(entry, "shape", list, path, where)
        if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise FormatError(f"{path}: {where}: shape {shape!r} must be a list of non-negative integers")
        try:
            dtype = np.dtype(checked(entry, "dtype", str, path, where))
        except (TypeError, ValueError):
            raise FormatError(f"{path}: {where}: dtype {entry['dtype']!r} is not a NumPy type string") from None
        if dtype.hasobject or dtype.byteorder == ">":
            raise FormatError(f"{path}: {where}: dtype {entry['dtype']!r} must be a little-endian plain type")
        entries[name] = (dtype, tuple(shape))
    return entries


def _member(zf: zipfile.ZipFile, name: str, path: str | os.PathLike) -> zipfile.ZipInfo:
    member = f"{name}.npy"
    try:
        info = zf.getinfo(member)
    except KeyError:
        raise FormatError(f"{path}: array {name!r} is missing (no member {member})") from None
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise FormatError(f"{path}: member {member} uses ZIP method {info.compress_type}; only stored (0) and "
                          "deflated (8) are allowed")
    return info


def _checked_header(fp, info: zipfile.ZipInfo, name: str, entry: tuple[np.dtype, tuple[int, ...]],
                    path: str | os.PathLike) -> int:
    """Read the member's ``.npy`` header, check it against the manifest entry and the member's size; return
    the offset of the data."""
    dtype, shape = entry
    version = np.lib.format.read_magic(fp)
    if version == (1, 0):
        header = np.lib.format.read_array_header_1_0(fp)
    elif version == (2, 0):
        header = np.lib.format.read_array_header_2_0(fp)
    else:
        raise FormatError(f"{path}: member {info.filename} has .npy version {version}; expected 1.0 or 2.0")
    if header != (shape, False, dtype):
        raise FormatError(
            f"{path}: array {name!r} is stored as {header[2].str} {header[0]}"
            f"{' (Fortran order)' if header[1] else ''} but the manifest says {dtype.str} {shape}"
        )
    data_offset = fp.tell()
    if info.file_size != data_offset + math.prod(shape) * dtype.itemsize:
        raise FormatError(f"{path}: member {info.filename} holds {info.file_size} bytes; its header needs "
                          f"{data_offset + math.prod(shape) * dtype.itemsize}")
    return data_offset


def read_npy(zf: zipfile.ZipFile, name: str, entry: tuple[np.dtype, tuple[int, ...]],
             path: str | os.PathLike) -> np.ndarray:
    """Read member ``<name>.npy`` with ``np.lib.format.read_array`` once its header (read with numpy's header
    functions) agrees with the manifest entry and the member's size: a damaged shape cannot exhaust memory."""
    info = _member(zf, name, path)
    try:
        with zf.open(info) as fp:
            _checked_header(fp, info, name, entry, path)
            fp.seek(0)  # read_array reads the header again (a few hundred bytes) and then the data in chunks
            array = np.lib.format.read_array(fp, allow_pickle=False)
            if fp.read(1):  # also reaches the end of the member, where zipfile verifies the CRC-32
                raise FormatError(f"{path}: array {name!r} has data beyond its shape")
    except FormatError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
        raise FormatError(f"{path}: array {name!r} is damaged ({exc})") from None
    return array


def read_npy_rows(zf: zipfile.ZipFile, name: str, entry: tuple[np.dtype, tuple[int, ...]],
                  path: str | os.PathLike, rows: range) -> np.ndarray:
    """Rows ``rows`` (a step-1 range along the first axis) of member ``<name>.npy``, read by seeking: the
    memory needed is that of the rows (a stored member seeks directly; a deflated one decompresses up to them).
    The member's CRC-32 is not verified (only a read to its end does that)."""
    info = _member(zf, name, path)
    dtype, shape = entry
    if rows.step != 1 or not 0 <= rows.start <= rows.stop <= shape[0]:
        raise ValueError(f"{path}: rows {rows.start}..{rows.stop} of array {name!r} outside 0..{shape[0]}")
    row_shape = shape[1:]
    row_bytes = math.prod(row_shape) * dtype.itemsize
    try:
        with zf.open(info) as fp:
            data_offset = _checked_header(fp, info, name, entry, path)
            fp.seek(data_offset + rows.start * row_bytes)
            out = np.empty((len(rows),) + row_shape, dtype=dtype)
            got = fp.readinto(memoryview(out.reshape(-1).view(np.uint8)))
    except FormatError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
        raise FormatError(f"{path}: array {name!r} is damaged ({exc})") from None
    if got != out.nbytes:
        raise FormatError(f"{path}: array {name!r} ends before row {rows.stop}")
    return out


def checked(obj: dict[str, Any], key: str, kind: type | tuple[type, ...], path: str | os.PathLike, where: str) -> Any:
    """``obj[key]`` checked against ``kind`` (JSON booleans are not integers); FormatError otherwise."""
    if key not in obj:
        raise FormatError(f"{path}: {where} has no {key!r}")
    value = obj[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise FormatError(f"{path}: {where}.{key} must be {names}, got {value!r}"[:300])
    return value
