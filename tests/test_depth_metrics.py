"""The HCI 4D benchmark's depth scores (froxwarp.depth_metrics) on hand-computed cases.

The toolkit (github.com/lightfield-analysis/evaluation-toolkit, ``toolkit/metrics/general_metrics.py``)
scores disparity ``d = B·f_px·(1/Z − 1/Z_focus)`` in pixels between adjacent views: BadPix(t) =
100 · #(|algo − gt| > t) / #mask, MSE × 100 = 100 · mean((gt − algo)²) over the mask and finite values, the
mask leaving out ``boundary_offset`` = 15 px along each border. The cases below are worked out by hand in
disparity and then turned into depth, so the conversion and the scores are checked together.
"""

from __future__ import annotations

import numpy as np
import pytest

from froxwarp.depth_metrics import BADPIX_THRESHOLDS, BOUNDARY_PX, adjacent_disparity_error, disparity_scores

F, PITCH = 500.0, 0.02   # f_px · Δ = 10 px·m: disparity 10 / z
SCALE = F * PITCH


def depth_of(disp):
    """Planar depth of an adjacent-view disparity (unshifted sensors: d = f·Δ / z; d = 0 → inf)."""
    disp = np.asarray(disp, np.float64)
    with np.errstate(divide="ignore"):
        return np.where(disp == 0, np.inf, SCALE / disp)


def test_error_is_disparity_difference_in_pixels():
    true = np.array([[2.0, 5.0, np.inf]])
    est = np.array([[2.5, 5.0, 10.0]])
    # 10/2.5 − 10/2 = −1 px; 0; 10/10 − 0 = 1 px (an estimate in front of a background at infinity)
    np.testing.assert_allclose(adjacent_disparity_error(est, true, focal_px=F, pitch_m=PITCH), [[-1.0, 0.0, 1.0]])
    # invalid depths (NaN, 0, negative) give NaN, inf estimates of inf truth give 0
    e = adjacent_disparity_error(np.array([np.nan, 0.0, -1.0, np.inf]), np.array([1.0, 1.0, 1.0, np.inf]),
                                 focal_px=F, pitch_m=PITCH)
    assert np.isnan(e[:3]).all() and e[3] == 0.0


def test_focus_plane_shift_cancels():
    """HCI's shifted sensors add −f·Δ/Z_focus to every disparity: the error does not depend on it."""
    z_true, z_est, z_focus = 1.7, 1.9, 3.5
    d_true = SCALE * (1 / z_true - 1 / z_focus)
    d_est = SCALE * (1 / z_est - 1 / z_focus)
    e = adjacent_disparity_error(np.array([z_est]), np.array([z_true]), focal_px=F, pitch_m=PITCH)
    assert e[0] == pytest.approx(d_est - d_true, rel=1e-12)


def test_badpix_mse_hand_computed():
    """A 40×40 map, boundary 15 → the inner 10×10 = 100 pixels are scored.

    Errors in the inner block: 50 pixels 0, 20 pixels 0.02, 20 pixels 0.05, 10 pixels 0.5 (signs mixed).
    BadPix(0.07) = 10 %, BadPix(0.03) = 30 %, BadPix(0.01) = 50 %;
    MSE = (20·0.0004 + 20·0.0025 + 10·0.25) / 100 = 0.02558 → MSE×100 = 2.558; median |e| = 0.01.
    The border pixels carry a huge error that must not count.
    """
    n = 40
    d_true = np.full((n, n), 4.0)
    err = np.full((n, n), 3.0)          # border: 3 px off, must be left out
    inner = np.array([0.0] * 50 + [0.02] * 10 + [-0.02] * 10 + [0.05] * 10 + [-0.05] * 10 + [0.5] * 5 + [-0.5] * 5)
    err[15:25, 15:25] = inner.reshape(10, 10)
    s = disparity_scores(depth_of(d_true + err), depth_of(d_true), focal_px=F, pitch_m=PITCH, boundary=15)
    assert s["pixels"] == 100
    assert s["badpix_0.07"] == pytest.approx(10.0)
    assert s["badpix_0.03"] == pytest.approx(30.0)
    assert s["badpix_0.01"] == pytest.approx(50.0)
    assert s["mse_x100"] == pytest.approx(2.558, rel=1e-9)
    assert s["coverage"] == pytest.approx(100.0)
    assert s["median_abs_error_px"] == pytest.approx(0.01, rel=1e-9)
    # without the boundary, the 1500 border pixels (3 px off) are bad at every threshold
    s0 = disparity_scores(depth_of(d_true + err), depth_of(d_true), focal_px=F, pitch_m=PITCH, boundary=0)
    assert s0["pixels"] == 1600 and s0["badpix_0.07"] == pytest.approx(100.0 * 1510 / 1600)


def test_each_threshold_separates():
    """Errors of 0.0625 px are bad at 0.03 and 0.01 but not at 0.07; 0.02 px only at 0.01."""
    d_true = np.full((4, 4), 0.5)
    err = np.zeros((4, 4))
    err[0, :2] = 0.0625
    err[1, 0] = -0.0625
    err[3, :] = 0.02
    s = disparity_scores(depth_of(d_true + err), depth_of(d_true), focal_px=F, pitch_m=PITCH, boundary=0)
    assert s["badpix_0.07"] == 0.0
    assert s["badpix_0.03"] == pytest.approx(100 * 3 / 16)
    assert s["badpix_0.01"] == pytest.approx(100 * 7 / 16)


def test_missing_estimates_are_bad_and_out_of_mse():
    """NaN = "unreliable": bad at every threshold, not in the MSE; coverage says how many were estimated."""
    d_true = np.full((5, 4), 2.0)
    est = depth_of(d_true + 0.02)
    est[0, :] = np.nan                  # 4 of 20 missing
    s = disparity_scores(est, depth_of(d_true), focal_px=F, pitch_m=PITCH, boundary=0)
    assert s["coverage"] == pytest.approx(80.0)
    assert s["badpix_0.07"] == pytest.approx(20.0)
    assert s["badpix_0.01"] == pytest.approx(100.0)
    assert s["mse_x100"] == pytest.approx(100 * 0.02**2, rel=1e-6)


def test_invalid_truth_and_mask_are_left_out():
    d_true = np.full((6, 6), 1.0)
    true = depth_of(d_true)
    true[0, 0] = np.nan                 # invalid truth: not scored
    true[0, 1] = 0.0
    est = depth_of(d_true + 0.1)        # every pixel 0.1 px off (bad at 0.07)
    est[2:, :] = depth_of(d_true[2:, :])  # rows 2.. exact
    s = disparity_scores(est, true, focal_px=F, pitch_m=PITCH, boundary=0)
    assert s["pixels"] == 34 and s["badpix_0.07"] == pytest.approx(100 * 10 / 34)
    mask = np.zeros((6, 6), bool)
    mask[:2] = True                     # a region: the first two rows only
    s = disparity_scores(est, true, focal_px=F, pitch_m=PITCH, boundary=0, mask=mask)
    assert s["pixels"] == 10 and s["badpix_0.07"] == pytest.approx(100.0)
    empty = disparity_scores(est, true, focal_px=F, pitch_m=PITCH, boundary=0, mask=np.zeros((6, 6), bool))
    assert empty["pixels"] == 0 and np.isnan(empty["badpix_0.07"])


def test_stacked_views_score_all_pixels_and_background():
    """(N, H, W): one score over all views; an estimate in front of an infinite background is an error."""
    true = np.stack([depth_of(np.full((3, 3), 1.0)), np.full((3, 3), np.inf)])
    est = true.copy()
    est[1, 0, 0] = SCALE / 0.05         # 0.05 px in front of infinity: bad at 0.03, good at 0.07
    s = disparity_scores(est, true, focal_px=F, pitch_m=PITCH, boundary=0)
    assert s["pixels"] == 18
    assert s["badpix_0.07"] == 0.0 and s["badpix_0.03"] == pytest.approx(100 / 18)


def _toolkit_scores(algo_disp, gt_disp, boundary):
    """A transcription of the toolkit's BadPix.get_score and MSE.get_score (dense maps)."""
    h, w = gt_disp.shape
    mask = np.zeros((h, w), bool)
    mask[boundary:h - boundary, boundary:w - boundary] = True
    out = {}
    for t in BADPIX_THRESHOLDS:
        bad = np.abs(algo_disp - gt_disp) > t
        out[f"badpix_{t}"] = 100 * np.sum(bad[mask]) / float(np.sum(mask))
    valid = mask & np.isfinite(algo_disp) & np.isfinite(gt_disp)
    out["mse_x100"] = np.average(np.square(gt_disp - algo_disp)[valid]) * 100
    return out


def test_matches_the_toolkit_on_a_dense_map_with_shifted_sensors():
    rng = np.random.default_rng(3)
    h = w = 64
    z_focus = 2.0
    gt_disp = rng.uniform(-1.5, 1.5, (h, w))
    algo_disp = gt_disp + rng.normal(0, 0.04, (h, w)) + (rng.random((h, w)) < 0.05) * rng.normal(0, 1, (h, w))
    to_depth = lambda d: 1.0 / (d / SCALE + 1.0 / z_focus)  # noqa: E731  (toolkit's disp2depth)
    ours = disparity_scores(to_depth(algo_disp), to_depth(gt_disp), focal_px=F, pitch_m=PITCH)
    ref = _toolkit_scores(algo_disp, gt_disp, BOUNDARY_PX)
    for key, value in ref.items():
        assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key


def test_a_wrong_scale_fails():
    """The score must use the adjacent pitch, not the array's span: 8 × the pitch gives other numbers."""
    d_true = np.full((4, 4), 1.0)
    est = depth_of(d_true + 0.05)
    good = disparity_scores(est, depth_of(d_true), focal_px=F, pitch_m=PITCH, boundary=0)
    wrong = disparity_scores(est, depth_of(d_true), focal_px=F, pitch_m=8 * PITCH, boundary=0)
    assert good["badpix_0.07"] == 0.0 and wrong["badpix_0.07"] == 100.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="focal_px"):
        adjacent_disparity_error(np.ones(2), np.ones(2), focal_px=0.0, pitch_m=0.1)
    with pytest.raises(ValueError, match="pitch_m"):
        adjacent_disparity_error(np.ones(2), np.ones(2), focal_px=10.0, pitch_m=-0.1)
    with pytest.raises(ValueError, match="shape"):
        adjacent_disparity_error(np.ones(2), np.ones(3), focal_px=10.0, pitch_m=0.1)
    with pytest.raises(ValueError, match="boundary"):
        disparity_scores(np.ones((20, 20)), np.ones((20, 20)), focal_px=10.0, pitch_m=0.1, boundary=10)
