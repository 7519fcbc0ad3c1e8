"""Depth-map scores as the HCI 4D light-field benchmark computes them (Honauer et al., ACCV 2016).

The benchmark scores **disparity in pixels between adjacent views**: for a planar array with camera pitch
``Δ`` (metres) and focal length ``f_px``, a planar depth ``z`` has disparity ``d = f_px · Δ · (1/z − 1/Z_f)``;
the focus-plane term ``1/Z_f`` of shifted sensors cancels in an error, so the error of an estimate is
``e = f_px · Δ · (1/z_est − 1/z_true)`` whatever the sensor shift. ``z = inf`` (background) is ``1/z = 0``.

* ``BadPix(t)``: percentage of evaluated pixels with ``|e| > t`` (the benchmark's t: 0.07, 0.03, 0.01).
* ``MSE × 100``: mean of ``e²`` over evaluated pixels, times 100.
* Evaluated pixels: the ground truth is valid (finite or ``inf`` depth, > 0) and the pixel lies at least
  ``boundary`` pixels inside the image (the toolkit leaves 15 px at 512²). A pixel whose estimate is
  missing (NaN: the estimator called it unreliable) counts as bad at every threshold and is left out of
  the MSE; ``coverage`` says how many were estimated, so a sparse map cannot look better than a dense one.

Checked against the toolkit (github.com/lightfield-analysis/evaluation-toolkit, ``source/toolkit/metrics/
general_metrics.py``: ``BadPix.get_score``, ``MSE.get_score``; ``scenes/base_scene.py``: ``get_boundary_mask``,
``depth2disp``): the same strict ``|algo − gt| > t``, the same denominator (all pixels of the mask), MSE over
the mask's finite values, a 15 px border. The one difference is deliberate: the toolkit expects dense
submissions and would count a NaN estimate as *good* in BadPix (``abs(NaN) > t`` is False); here it is bad.
On a dense map the scores equal the toolkit's (``tests/test_depth_metrics.py`` transcribes its formulas).
"""

from __future__ import annotations

import numpy as np

__all__ = ["BADPIX_THRESHOLDS", "BOUNDARY_PX", "adjacent_disparity_error", "disparity_scores"]

#: The benchmark's BadPix thresholds in pixels of adjacent-view disparity.
BADPIX_THRESHOLDS = (0.07, 0.03, 0.01)
#: Pixels left out along each image border (the HCI toolkit's evaluation mask at 512 × 512).
BOUNDARY_PX = 15


def adjacent_disparity_error(depth_est: np.ndarray, depth_true: np.ndarray, *, focal_px: float,
                             pitch_m: float) -> np.ndarray:
    """``f_px · Δ · (1/z_est − 1/z_true)`` in pixels (float64; NaN where either depth is invalid).

    Depths are planar metres (``inf`` = background, NaN / ``<= 0`` invalid); ``pitch_m`` is the distance of
    adjacent cameras, ``focal_px`` the focal length in pixels.
    """
    if not (np.isfinite(focal_px) and focal_px > 0):
        raise ValueError(f"focal_px must be a positive focal length in pixels, got {focal_px}")
    if not (np.isfinite(pitch_m) and pitch_m > 0):
        raise ValueError(f"pitch_m must be a positive camera pitch in metres, got {pitch_m}")
    est = np.asarray(depth_est, dtype=np.float64)
    true = np.asarray(depth_true, dtype=np.float64)
    if est.shape != true.shape:
        raise ValueError(f"estimated depth {est.shape} and true depth {true.shape} differ in shape")
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_est = np.where(est > 0, 1.0 / est, np.nan)
        inv_true = np.where(true > 0, 1.0 / true, np.nan)
    return focal_px * pitch_m * (inv_est - inv_true)


def disparity_scores(depth_est: np.ndarray, depth_true: np.ndarray, *, focal_px: float, pitch_m: float,
                     mask: np.ndarray | None = None, boundary: int = BOUNDARY_PX) -> dict:
    """BadPix(0.07 / 0.03 / 0.01) in percent, MSE × 100, coverage (percent) and the median |error| (px).

    ``depth_est`` and ``depth_true`` are planar metres of the same shape (``(H, W)`` or stacked views
    ``(..., H, W)``; the scores are then over all of them). ``mask``: optional boolean map of the pixels
    to score (a region: textured, edges, …), combined with the valid truth and the border.
    """
    err = adjacent_disparity_error(depth_est, depth_true, focal_px=focal_px, pitch_m=pitch_m)
    true = np.asarray(depth_true)
    keep = true > 0
    if boundary:
        h, w = err.shape[-2:]
        if 2 * boundary >= min(h, w):
            raise ValueError(f"boundary {boundary} px leaves nothing of a {w}x{h} image to score")
        border = np.zeros((h, w), dtype=bool)
        border[boundary:h - boundary, boundary:w - boundary] = True
        keep = keep & border
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        keep = keep & np.broadcast_to(mask, keep.shape)
    n = int(np.count_nonzero(keep))
    if n == 0:
        return {"pixels": 0, **{f"badpix_{t}": float("nan") for t in BADPIX_THRESHOLDS},
                "mse_x100": float("nan"), "coverage": float("nan"), "median_abs_error_px": float("nan")}
    e = err[keep]
    estimated = np.isfinite(e)
    abs_e = np.abs(np.where(estimated, e, np.inf))
    scores = {"pixels": n}
    for t in BADPIX_THRESHOLDS:
        scores[f"badpix_{t}"] = 100.0 * float(np.count_nonzero(abs_e > t)) / n
    scores["mse_x100"] = 100.0 * float(np.mean(e[estimated] ** 2)) if estimated.any() else float("nan")
    scores["coverage"] = 100.0 * float(np.count_nonzero(estimated)) / n
    scores["median_abs_error_px"] = float(np.median(abs_e))
    return scores
