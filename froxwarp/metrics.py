"""Image quality: PSNR and SSIM, identical to scikit-image's reference definitions, with validity masks.

* :func:`psnr` = ``skimage.metrics.peak_signal_noise_ratio``: ``10 · log10(R² / MSE)`` dB.
* :func:`ssim` = ``skimage.metrics.structural_similarity(..., channel_axis=-1)`` with its defaults:
  7×7 uniform window (``scipy.ndimage.uniform_filter``'s, mode ``reflect``), sample covariance
  (N/(N−1)), K1 = 0.01, K2 = 0.03, the mean of the SSIM map after cropping ``(win − 1)/2`` pixels at
  each border, averaged over channels.

Both are computed in float64 whatever the input dtype (scikit-image computes float32 inputs in float32,
which differs from the float64 value by ~1e-7). ``data_range`` is the value range of the images: 1.0 for
0–1 colour (the default for float images), 255 for 8-bit (the default for uint8 images).

Masks: ground truth without a valid depth (a ray the capture did not measure) should not count. With
``mask`` (True = valid pixel, shape (H, W)), PSNR averages the squared error over valid pixels only, and
SSIM averages the SSIM map over valid pixels inside the cropped region (the windows themselves still
read every pixel). With every pixel valid both equal the unmasked values.

SSIM runs in the Warp kernels of :mod:`froxwarp.kernels.ssim`: :func:`ssim` and :func:`ssim_map` copy
numpy images to a Warp device (``device``; default CUDA when present, else the CPU, where the "copy" is a
zero-copy view); :class:`WarpSSIM` scores images that already live on a device (a GPU scores a 1920×1200
render in milliseconds) with the same kernels. PSNR is numpy.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from ._device import resolve_device, to_device
from .kernels import ssim as ssim_kernels

__all__ = ["psnr", "ssim", "ssim_map", "valid_depth_mask", "mse", "WarpSSIM", "ImageScore"]

_K1, _K2 = 0.01, 0.03  # scikit-image's (and Wang et al.'s) SSIM constants


def valid_depth_mask(depth: np.ndarray) -> np.ndarray:
    """True where a depth map holds a measured ray: depth > 0, including ``inf`` (background); False for
    NaN, −inf and ≤ 0 (the light field's invalid rays)."""
    d = np.asarray(depth)
    return d > 0


def _prepare(reference, image, data_range) -> tuple[np.ndarray, np.ndarray, float]:
    """Both images as float64 of one (H, W) or (H, W, C) shape, and the checked data range."""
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


def _check_mask(mask, shape) -> np.ndarray | None:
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


def _psnr_db(mse_value: float, data_range: float) -> float:
    return float("inf") if mse_value == 0.0 else float(10.0 * np.log10(data_range * data_range / mse_value))


def mse(reference, image, *, mask=None) -> float:
    """Mean squared error in float64 (over valid pixels with ``mask``; all channels)."""
    a, b, _ = _prepare(reference, image, 1.0)
    return _mse(a, b, mask)


def psnr(reference, image, *, data_range: float | None = None, mask=None) -> float:
    """Peak signal-to-noise ratio in dB; ``inf`` for identical images."""
    a, b, r = _prepare(reference, image, data_range)
    return _psnr_db(_mse(a, b, mask), r)


@dataclasses.dataclass(frozen=True)
class ImageScore:
    """What :meth:`WarpSSIM.score` measures of one image pair.

    Attributes:
        ssim: mean SSIM over the valid pixels inside the crop, averaged over channels (NaN without any).
        mse: mean squared error over the valid pixels and all channels, in squared image units (NaN without any).
        psnr: ``10 · log10(data_range² / mse)`` in dB (``inf`` for identical images).
        ssim_pixels: valid pixels inside the crop; pixels: valid pixels.
    """

    ssim: float
    mse: float
    psnr: float
    ssim_pixels: int
    pixels: int


class WarpSSIM:
    """SSIM (and squared error) of ``(H, W, C)`` float64 Warp images of one shape on one device.

    The scratch arrays (window sums, the SSIM map, per-column sums) are allocated once and reused by
    every call, so scoring many renders allocates nothing.

    Args:
        shape: (H, W, C) of the images; H and W at least ``win_size``.
        device: the Warp device the images live on.
        data_range: the images' value range (1.0 for 0–1 colour, 255 for 8-bit values).
        win_size: side of the uniform window in pixels, odd and ≥ 3.
    """

    def __init__(self, shape: tuple[int, int, int], *, device: str | wp.context.Device, data_range: float,
                 win_size: int = 7):
        if win_size % 2 != 1 or win_size < 3:
            raise ValueError(f"win_size must be odd and >= 3, got {win_size}")
        h, w, c = (int(n) for n in shape)
        if min(h, w) < win_size:
            raise ValueError(f"images of {(h, w)} are smaller than the {win_size}x{win_size} window")
        self.shape = (h, w, c)
        self.device = wp.get_device(device)
        self.data_range = float(data_range)
        self.win_size = win_size
        self.radius = (win_size - 1) // 2
        n = win_size * win_size
        self._constants = (n / (n - 1.0), (_K1 * self.data_range) ** 2, (_K2 * self.data_range) ** 2)
        self._sums = wp.empty(self.shape, dtype=ssim_kernels.moments, device=self.device)
        self._map = wp.empty(self.shape, dtype=wp.float64, device=self.device)
        self._columns = (wp.empty((w, c), dtype=wp.float64, device=self.device),
                         wp.empty(w, dtype=wp.float64, device=self.device),
                         wp.empty((w, c), dtype=wp.float64, device=self.device),
                         wp.empty(w, dtype=wp.float64, device=self.device))
        self._all_valid = wp.full((h, w), wp.uint8(1), dtype=wp.uint8, device=self.device)

    def _check(self, array: wp.array, what: str) -> None:
        if array.dtype is not wp.float64 or tuple(array.shape) != self.shape:
            raise ValueError(f"WarpSSIM: {what} must be a float64 array of shape {self.shape}, got "
                             f"{wp.types.type_repr(array.dtype)} {tuple(array.shape)}")

    def map(self, x: wp.array, y: wp.array) -> wp.array:
        """The SSIM map of ``x`` and ``y`` (H, W, C) float64, a scratch array overwritten by the next call."""
        self._check(x, "x")
        self._check(y, "y")
        wp.launch(ssim_kernels.window_rows, dim=self.shape, inputs=[x, y, self.radius], outputs=[self._sums],
                  device=self.device)
        wp.launch(ssim_kernels.ssim_map, dim=self.shape, inputs=[self._sums, self.radius, *self._constants],
                  outputs=[self._map], device=self.device)
        return self._map

    def score(self, x: wp.array, y: wp.array, *, mask: wp.array | None = None) -> ImageScore:
        """SSIM, MSE and PSNR of ``x`` against ``y``; ``mask`` (H, W) uint8 on the device, 0 = left out."""
        if mask is not None and (mask.dtype is not wp.uint8 or tuple(mask.shape) != self.shape[:2]):
            raise ValueError(f"WarpSSIM: mask must be a uint8 array of shape {self.shape[:2]}, got "
                             f"{wp.types.type_repr(mask.dtype)} {tuple(mask.shape)}")
        ssim_values = self.map(x, y)
        wp.launch(ssim_kernels.column_sums, dim=self.shape[1],
                  inputs=[ssim_values, x, y, self._all_valid if mask is None else mask, self.radius],
                  outputs=list(self._columns), device=self.device)
        s_cols, n_cols, q_cols, nq_cols = (a.numpy() for a in self._columns)
        n, nq = int(n_cols.sum()), int(nq_cols.sum())
        mean_ssim = float(np.mean(s_cols.sum(axis=0) / n)) if n else math.nan
        mean_sq = float(q_cols.sum()) / (self.shape[2] * nq) if nq else math.nan
        return ImageScore(ssim=mean_ssim, mse=mean_sq, psnr=_psnr_db(mean_sq, self.data_range) if nq else math.nan,
                          ssim_pixels=n, pixels=nq)


def _on_device(a: np.ndarray, b: np.ndarray, data_range: float, win_size: int, device
               ) -> tuple[WarpSSIM, wp.array, wp.array]:
    """A :class:`WarpSSIM` for prepared (H, W[, C]) images and Warp copies of them as (H, W, C) (zero-copy on
    the CPU)."""
    hwc = a.shape if a.ndim == 3 else a.shape + (1,)
    quality = WarpSSIM(hwc, device=resolve_device(device), data_range=data_range, win_size=win_size)
    x, y = (to_device(v.reshape(hwc), wp.float64, quality.device) for v in (a, b))
    return quality, x, y


def ssim_map(reference, image, *, data_range: float | None = None, win_size: int = 7,
             device: str | wp.context.Device | None = None) -> np.ndarray:
    """The SSIM map, (H, W) or (H, W, C), float64 (scikit-image's formula, uniform window).

    ``device``: the Warp device that computes it (default CUDA when present, else the CPU).
    """
    a, b, r = _prepare(reference, image, data_range)
    quality, x, y = _on_device(a, b, r, win_size, device)
    return quality.map(x, y).numpy().reshape(a.shape)


def ssim(reference, image, *, data_range: float | None = None, mask=None, win_size: int = 7,
         device: str | wp.context.Device | None = None) -> float:
    """Mean structural similarity (see the module docstring); colour images average their channels.

    ``device``: the Warp device that computes it (default CUDA when present, else the CPU).
    """
    a, b, r = _prepare(reference, image, data_range)
    m = _check_mask(mask, a.shape)
    quality, x, y = _on_device(a, b, r, win_size, device)
    valid = None if m is None else to_device(m.astype(np.uint8), wp.uint8, quality.device)
    score = quality.score(x, y, mask=valid)
    if score.ssim_pixels == 0:
        raise ValueError("mask selects no pixel inside the SSIM crop")
    return score.ssim
