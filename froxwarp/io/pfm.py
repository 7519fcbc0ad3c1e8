"""Portable float maps (PFM): one- or three-channel float32 images, as the HCI benchmark stores depth.

File layout: the magic ``Pf`` (one channel) or ``PF`` (three channels), the width and height, and a scale
whose sign gives the byte order (negative = little-endian), each followed by whitespace (one byte after
the scale), then ``W · H · C`` float32 values with the rows stored **bottom to top**. The arrays this
module reads and writes have the usual top-to-bottom row order; the values themselves are untouched, so
any units (metres, pixels of disparity) pass through unchanged.
"""

from __future__ import annotations

import os
import re

import numpy as np

from . import FormatError

__all__ = ["read_pfm", "write_pfm", "background_to_inf"]

_HEADER = re.compile(rb"\A(P[Ff])\s+(\d+)\s+(\d+)\s+(\S+)\s")


def read_pfm(path: str | os.PathLike) -> np.ndarray:
    """Read a PFM file into a float32 array, top row first.

    Returns:
        ``(H, W)`` for a ``Pf`` file, ``(H, W, 3)`` for a ``PF`` file; native byte order, C-contiguous.

    Raises:
        FileNotFoundError: the file does not exist.
        FormatError: wrong magic, malformed header, zero size, invalid scale, or a pixel-data size that
            does not match the header (truncated or trailing bytes); the message names the file.
    """
    with open(path, "rb") as f:
        data = f.read()
    if data[:2] not in (b"PF", b"Pf"):
        raise FormatError(f"{path}: not a PFM file (magic {data[:2]!r}, expected b'PF' or b'Pf')")
    match = _HEADER.match(data)
    if match is None:
        raise FormatError(f"{path}: malformed PFM header {data[:40]!r} (expected 'Pf|PF <width> <height> <scale>')")
    magic, width, height, scale_text = match.groups()
    width, height = int(width), int(height)
    if width == 0 or height == 0:
        raise FormatError(f"{path}: PFM image size {width}x{height} is empty")
    try:
        scale = float(scale_text)
    except ValueError:
        raise FormatError(f"{path}: PFM scale {scale_text.decode('latin-1')!r} is not a number") from None
    if scale == 0.0 or not np.isfinite(scale):
        raise FormatError(f"{path}: PFM scale {scale} must be finite and non-zero (its sign gives the byte order)")
    channels = 3 if magic == b"PF" else 1
    expected = width * height * channels * 4
    got = len(data) - match.end()
    if got < expected:
        raise FormatError(
            f"{path}: truncated PFM: {got} bytes of pixel data, expected {expected} for {width}x{height}x{channels}"
        )
    if got > expected:
        raise FormatError(
            f"{path}: PFM size mismatch: {got - expected} bytes after the {width}x{height}x{channels} float32 pixels"
        )
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    values = np.frombuffer(data, dtype=dtype, count=width * height * channels, offset=match.end())
    shape = (height, width, 3) if channels == 3 else (height, width)
    return np.ascontiguousarray(values.reshape(shape)[::-1], dtype=np.float32)


def write_pfm(path: str | os.PathLike, array: np.ndarray, *, little_endian: bool = True) -> None:
    """Write ``array`` — ``(H, W)``, ``(H, W, 1)`` or ``(H, W, 3)``, top row first — as a float32 PFM file.

    Values are cast to float32 (float32 input round-trips bit-exactly, NaN and inf included); the scale is
    written as ``-1.0`` (little-endian) or ``1.0`` (big-endian).
    """
    arr = np.asarray(array)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"write_pfm({path}): array must be (H, W), (H, W, 1) or (H, W, 3), got {arr.shape}")
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"write_pfm({path}): array must be numeric, got dtype {arr.dtype}")
    magic = b"PF" if arr.ndim == 3 else b"Pf"
    height, width = arr.shape[:2]
    header = magic + b"\n%d %d\n" % (width, height) + (b"-1.0\n" if little_endian else b"1.0\n")
    body = np.ascontiguousarray(arr[::-1], dtype="<f4" if little_endian else ">f4").tobytes()
    with open(path, "wb") as f:
        f.write(header + body)


def background_to_inf(depth: np.ndarray, *, threshold: float) -> np.ndarray:
    """A float32 copy of ``depth`` with every value ``>= threshold`` replaced by ``+inf`` (background).

    Renderers store "no surface" as a huge finite depth (HCI: 1e11 m, Blender: about 1e10 m); froxwarp
    uses ``inf``. NaN and values ``<= 0`` are left as they are (invalid rays).
    """
    out = np.array(depth, dtype=np.float32, copy=True)
    out[out >= threshold] = np.inf
    return out
