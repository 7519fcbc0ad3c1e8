"""Image quality: PSNR and SSIM, identical to scikit-image's reference definitions, with validity masks.

* :func:`psnr` = ``skimage.metrics.peak_signal_noise_ratio``: ``10 · log10(R² / MSE)``.
* :func:`ssim` = ``skimage.metrics.structural_similarity(..., channel_axis=-1)`` with its defaults:
  7×7 uniform window (``scipy.ndimage.uniform_filter``, mode ``reflect``), sample covariance
  (N/(N−1)), K1 = 0.01, K2 = 0.03, the mean of the SSIM map after cropping ``(win − 1)/2`` pixels at
  each border, averaged over channels.

Both are computed in float64 whatever the input dtype (scikit-image computes float32 inputs in float32,
which differs from the float64 value by ~1e-7). ``data_range`` is the value range of the images: 1.0 for
0–1 colour (the default for float images), 255 for 8-bit (the default for uint8 images).

Masks: ground truth without a valid depth (a ray the capture did not measure) should not count. With
``mask`` (True = valid pixel, shape (H, W)), PSNR averages the squared error over valid pixels only, and
SSIM averages the SSIM map over valid pixels inside the cropped region (the windows themselves still
read every pixel). With every pixel valid both equal the unmasked values. Metrics are evaluation code,
not a product hot path: they run in numpy/scipy on the host.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter

__all__ = ["psnr", "ssim", "ssim_map", "valid_depth_mask", "mse"]


def valid_depth_mask(depth: np.ndarray) -> np.ndarray:
    """True where a depth map holds a measured ray: depth > 0, including ``inf`` (background); False for
    NaN, −inf and ≤ 0 (the light field's invalid rays)."""
    d = np.asarray(depth)
    return d > 0


def _prepare(reference, image, data_range):
    a = np.asarray(reference)
    b = np.asarray(image)
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}")
    if a.ndim not in (2, 3):
        raise ValueError(f"images must be (H, W) or (H, W, C), got shape {a.shape}")
    if data_range is None:
        if a.dtype == np.uint8 and b.dtype == np.uint8:
            data_range = 255.0
        elif np.issubdtype(a.dtype, np.integer) or np.issubdtype(b.dtype, np.integer):
            raise ValueError("pass data_range explicitly for integer images other than uint8")
        else:
            data_range = 1.0
    data_range = float(data_range)
    if not (np.isfinite(data_range) and data_range > 0):
        raise ValueError(f"data_range must be positive, got {data_range}")
    return a.astype(np.float64), b.astype(np.float64), data_range


def _check_mask(mask, shape):
    if mask is None:
        return None
    m = np.asarray(mask, dtype=bool)
    if m.shape != shape[:2]:
        raise ValueError(f"mask must have shape {shape[:2]}, got {m.shape}")
    return m


def _mse(a: np.ndarray, b: np.ndarray, mask) -> float:
    """Mean squared error of prepared images (over the valid pixels of ``mask``, when given)."""
    m = _check_mask(mask, a.shape)
    err = (a - b) ** 2
    if m is not None:
        if not m.any():
            raise ValueError("mask selects no pixel")
        err = err[m]
    return float(err.mean(dtype=np.float64))


def mse(reference, image, *, mask=None) -> float:
    """Mean squared error in float64 (over valid pixels with ``mask``; all channels)."""
    a, b, _ = _prepare(reference, image, 1.0)
    return _mse(a, b, mask)


def psnr(reference, image, *, data_range: float | None = None, mask=None) -> float:
    """Peak signal-to-noise ratio in dB; ``inf`` for identical images."""
    a, b, r = _prepare(reference, image, data_range)
    e = _mse(a, b, mask)
    if e == 0.0:
        return float("inf")
    return float(10.0 * np.log10(r * r / e))


def ssim_map(reference, image, *, data_range: float | None = None, win_size: int = 7) -> np.ndarray:
    """The SSIM map, (H, W) or (H, W, C), float64 (scikit-image's formula, uniform window)."""
    a, b, r = _prepare(reference, image, data_range)
    if win_size % 2 != 1 or win_size < 3:
        raise ValueError(f"win_size must be odd and >= 3, got {win_size}")
    if min(a.shape[0], a.shape[1]) < win_size:
        raise ValueError(f"images of {a.shape[:2]} are smaller than the {win_size}x{win_size} window")
    if a.ndim == 2:
        return _ssim_channel(a, b, r, win_size)
    return np.stack([_ssim_channel(a[..., c], b[..., c], r, win_size) for c in range(a.shape[2])], axis=-1)


def _ssim_channel(x: np.ndarray, y: np.ndarray, data_range: float, win: int) -> np.ndarray:
    np_ = win * win
    cov_norm = np_ / (np_ - 1.0)
    ux = uniform_filter(x, size=win)
    uy = uniform_filter(y, size=win)
    uxx = uniform_filter(x * x, size=win)
    uyy = uniform_filter(y * y, size=win)
    uxy = uniform_filter(x * y, size=win)
    vx = cov_norm * (uxx - ux * ux)
    vy = cov_norm * (uyy - uy * uy)
    vxy = cov_norm * (uxy - ux * uy)
    c1 = (0.01 * data_range) ** 2
    c2 = (0.03 * data_range) ** 2
    a1 = 2.0 * ux * uy + c1
    a2 = 2.0 * vxy + c2
    b1 = ux * ux + uy * uy + c1
    b2 = vx + vy + c2
    return (a1 * a2) / (b1 * b2)


def ssim(reference, image, *, data_range: float | None = None, mask=None, win_size: int = 7) -> float:
    """Mean structural similarity (see the module docstring); colour images average their channels."""
    a, b, r = _prepare(reference, image, data_range)
    m = _check_mask(mask, a.shape)
    s = ssim_map(a, b, data_range=r, win_size=win_size)
    pad = (win_size - 1) // 2
    crop = (slice(pad, s.shape[0] - pad), slice(pad, s.shape[1] - pad))
    s = s[crop]
    if s.ndim == 2:
        s = s[..., None]
    if m is None:
        return float(np.mean([s[..., c].mean(dtype=np.float64) for c in range(s.shape[2])]))
    mc = m[crop]
    if not mc.any():
        raise ValueError("mask selects no pixel inside the SSIM crop")
    return float(np.mean([s[..., c][mc].mean(dtype=np.float64) for c in range(s.shape[2])]))
