"""Colour encodings: the sRGB transfer function between linear radiance and display values.

Light fields record their encoding (:attr:`LightField.color_encoding`): ``"srgb"`` display values
(8-bit PNG, pyrender, HCI) or ``"linear"`` scene-referred radiance (EXR renders, may exceed 1). The
paper's classification thresholds are on the 8-bit sRGB display scale, so linear colour is encoded with
this curve first (in the classification kernels, :func:`froxwarp.kernels.classify.srgb_encode`; these
numpy versions serve file export and the tests' oracle). Above 1 the curve continues as its power law,
so HDR values keep their order instead of clipping.
"""

from __future__ import annotations

import numpy as np

__all__ = ["srgb_encode", "srgb_decode", "to_uint8"]


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Display values (0–1 for 0–1 input) of linear values ≥ 0 (IEC 61966-2-1), float64."""
    x = np.maximum(np.asarray(linear, dtype=np.float64), 0.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_decode(display: np.ndarray) -> np.ndarray:
    """Linear values of display values ≥ 0 (the inverse of :func:`srgb_encode`), float64."""
    y = np.maximum(np.asarray(display, dtype=np.float64), 0.0)
    return np.where(y <= 0.04045, y / 12.92, np.power((y + 0.055) / 1.055, 2.4))


def to_uint8(image: np.ndarray) -> np.ndarray:
    """Colour on 0–1 → uint8 0–255, rounded (half to even) and clipped, in the input's float precision;
    uint8 input is returned unchanged. No transfer function is applied."""
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image
    return np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)
