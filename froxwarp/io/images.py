"""Image files: PNG (8-bit sRGB display values) and EXR (float colour, planar depth, coverage)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..color import to_uint8
from .store import atomic_write

__all__ = ["save_exr_image", "save_png"]


def save_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB (or grey) image (uint8, or float 0–1) as PNG atomically; returns the path."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        Image.fromarray(np.ascontiguousarray(to_uint8(image))).save(f, format="PNG", optimize=True)
    return path


def save_exr_image(path: str | os.PathLike, color: np.ndarray, depth: np.ndarray | None = None,
                   mask: np.ndarray | None = None) -> Path:
    """Write colour (float32 R, G, B on 0–1), planar depth ``Z`` (metres, inf = none) and coverage ``A``
    (1 where ``mask`` > 0) as one EXR; returns the path."""
    import OpenEXR

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c = np.asarray(color, dtype=np.float32)
    channels = {name: np.ascontiguousarray(c[:, :, i]) for i, name in enumerate("RGB")}
    if depth is not None:
        channels["Z"] = np.ascontiguousarray(depth, dtype=np.float32)
    if mask is not None:
        channels["A"] = np.ascontiguousarray((np.asarray(mask) > 0).astype(np.float32))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))
    return path
