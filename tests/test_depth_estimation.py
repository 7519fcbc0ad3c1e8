"""estimate_depth (issue 24): the plain sweep against a numpy oracle, accuracy on analytic scenes (a slanted
textured plane, an occluding bar, a sky at infinity), the parts each doing their job (occlusion handling,
exposure gains, refinement), bad input and extremes, video reuse, determinism.

The scenes are drawn analytically, not rendered: every camera pixel's ray is intersected with the layers
(textured planes, nearest wins) and coloured by a sum of sinusoids of the world point, so the true depth is
exact and the colour has no renderer bias. Thresholds are measured values (see each test) with a margin.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import froxwarp as fw
from froxwarp.cameras import CameraArray
from froxwarp.depth_estimation import DepthEstimationWarning, DepthOptions, estimate_depth, matching_views
from froxwarp.depth_metrics import adjacent_disparity_error, disparity_scores
from froxwarp.lightfield import NoDepthError

from devices import DEVICES, each_device

PITCH = 0.07


def _texture(seed: int, freq: float, n: int = 16):
    rng = np.random.default_rng(seed)
    k = rng.normal(size=(n, 2)) * freq
    phase = rng.uniform(0, 2 * np.pi, (n, 3))

    def colour(x, y):
        out = np.zeros(x.shape + (3,))
        for i in range(n):
            out += np.sin(k[i, 0] * x[..., None] + k[i, 1] * y[..., None] + phase[i])
        return np.clip(128 + 55 * out / math.sqrt(n), 0, 255)

    return colour


def analytic_scene(rows=3, cols=3, width=64, height=40, *, slant=0.5, bar=None, sky=False, noise=0.0, seed=0,
                   positions=None, gains=None):
    """(light field without depth, true depth (N, H, W)) of a slanted textured plane ``z = 1.5 + slant · X``,
    optionally a fronto-parallel bar ``(z, x_lo, x_hi)`` in front of it and, with ``sky``, the plane only
    below the image centre line (above it: a texture of the ray direction alone = background at infinity)."""
    fx = width / 2 / math.tan(math.radians(30))
    cams = CameraArray(rows, cols, spacing=PITCH, width=width, height=height, fx=fx, positions=positions)
    cx, cy = float(np.ravel(cams.cx)[0]), float(np.ravel(cams.cy)[0])
    wall, front, far = _texture(seed, 40.0), _texture(seed + 1, 60.0), _texture(seed + 2, 25.0)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    dx, dy = (u - cx) / fx, (v - cy) / fx
    color = np.zeros((cams.num_cameras, height, width, 3))
    depth = np.zeros((cams.num_cameras, height, width), np.float32)
    for i in range(cams.num_cameras):
        px, py = cams.positions[i, :2]
        z = (1.5 + slant * px) / (1 - slant * dx)
        c = wall(px + dx * z, py + dy * z)
        if sky:
            above = v < cy
            c[above] = far(dx * 10, dy * 10)[above]
            z = np.where(above, np.inf, z)
        if bar is not None:
            zb, lo, hi = bar
            xb = px + dx * zb
            hit = (xb >= lo) & (xb <= hi) & (zb < z)
            c[hit] = front(xb, py + dy * zb)[hit]
            z = np.where(hit, zb, z)
        if gains is not None:
            c = c * gains[i]
        color[i], depth[i] = c, z
    if noise:
        color = color + np.random.default_rng(seed + 7).normal(0, noise, color.shape)
    color = np.clip(np.round(color), 0, 255).astype(np.uint8)
    return fw.LightField(cams, color, None), depth


def scores(est, truth, camera=None, mask=None, boundary=4):
    lf = est.lightfield
    c = lf.num_cameras // 2 if camera is None else camera
    return disparity_scores(est.depth[0, c], truth[c], focal_px=float(np.ravel(lf.cameras.fx)[0]), pitch_m=PITCH,
                            mask=mask, boundary=boundary)


# -- the plain sweep against a numpy oracle ------------------------------------------------------------------

def plain_sweep_oracle(lf: fw.LightField, w0: float, dw: float, k: int, far_bound: bool) -> np.ndarray:
    """Planar depth of every camera by the plain one-pixel sweep, in float64 numpy: for each slice the mean
    over the other views (inside their image at the nearest pixel) of the mean |ΔRGB| on 0–1 (1 where no
    view saw it); the winner-take-all slice; NaN where it is the nearest slice or, with ``far_bound`` (a
    sweep that stops short of infinity), the farthest one: bounds, not estimates."""
    cams = lf.cameras
    n, h, w = lf.num_cameras, lf.height, lf.width
    rgb = lf.color[0].astype(np.float64) / 255.0
    fx, fy, cx, cy = (np.ravel(a).astype(np.float64) * np.ones(n) for a in (cams.fx, cams.fy, cams.cx, cams.cy))
    pos = cams.positions[:, :2]
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    out = np.empty((n, h, w))
    for r in range(n):
        cost = np.empty((k, h, w))
        for d in range(k):
            wd = np.float32(w0) + np.float32(d) * np.float32(dw)
            total = np.zeros((h, w))
            count = np.zeros((h, w))
            for c in range(n):
                if c == r:
                    continue
                ub = fx[c] / fx[r] * (u - cx[r]) + cx[c] + fx[c] * (pos[r, 0] - pos[c, 0]) * wd
                vb = fy[c] / fy[r] * (v - cy[r]) + cy[c] + fy[c] * (pos[r, 1] - pos[c, 1]) * wd
                xi, yi = np.floor(ub + 0.5).astype(int), np.floor(vb + 0.5).astype(int)
                inside = (xi >= 0) & (yi >= 0) & (xi < w) & (yi < h)
                diff = np.abs(rgb[c][yi.clip(0, h - 1), xi.clip(0, w - 1)] - rgb[r]).mean(-1)
                total += np.where(inside, diff, 0.0)
                count += inside
            cost[d] = np.where(count > 0, total / np.maximum(count, 1), 1.0)
        best = np.argmin(cost, axis=0)
        wd = w0 + best * dw
        depth = np.where(wd > 0.5 * dw if w0 <= 0 else True, 1.0 / np.maximum(wd, 1e-30), np.inf)
        out[r] = np.where((best == k - 1) | ((best == 0) & far_bound), np.nan, depth)
    return out


@each_device
def test_plain_sweep_matches_the_numpy_oracle(device):
    lf, truth = analytic_scene(3, 3, 40, 24, bar=(1.0, -0.05, 0.05))
    opts = DepthOptions.plain(depth_range=(0.8, 4.0))
    with pytest.warns(DepthEstimationWarning, match="end slice"):  # the bar's edges and the plane's far side
        est = estimate_depth(lf, device=device, options=opts)
    sw = est.info["sweep"]
    # the sweep is the froxel raster's depth axis: one pixel of disparity across the array's largest baseline
    grid = fw.FroxelGrid.from_cameras(lf.cameras)
    assert sw["dw"] == pytest.approx(1.0 / (grid.fx_ref * grid.baseline), rel=1e-9)
    assert sw["w0"] == pytest.approx(0.25)
    ref = plain_sweep_oracle(lf, sw["w0"], sw["dw"], sw["num_slices"], sw["far_bound"])
    got = est.depth[0].astype(np.float64)
    # the same winning slice (or the same NaN) everywhere but a few float32-vs-float64 ties
    same = (np.isnan(got) & np.isnan(ref)) | np.isclose(got, ref, rtol=1e-5)
    assert same.mean() > 0.995, f"{(~same).sum()} of {same.size} pixels differ from the oracle"
    # and the plain sweep is a real estimate of the scene (one slice = 1/2 px of adjacent-view disparity here)
    e = adjacent_disparity_error(got, truth, focal_px=float(lf.cameras.fx[0]), pitch_m=PITCH)
    assert np.nanmedian(np.abs(e)) < 0.3


def cost_oracle(est, sweep, ref: int) -> np.ndarray:
    """The full matching cost (bilinear views, gains, gradient term, truncation, half-arrays with the
    occlusion margin, min_seen) of camera ``ref`` as (H, W, K), in numpy from the estimator's prepared views."""
    n, h, w = est.n, est.h, est.w
    rgb = est.rgb.numpy().reshape(n, h, w, 3).astype(np.float64)
    grad = est.grad.numpy().reshape(n, h, w, 2).astype(np.float64)
    gain = est.gains.astype(np.float64)
    intr = est.intr.numpy().astype(np.float64)
    xy = est.xy.numpy().astype(np.float64)
    start, cams, halves = matching_views(est.lf.cameras, sweep.opts.views, exclude=est.excluded)
    members = cams[start[ref]:start[ref + 1]]
    masks = halves[start[ref]:start[ref + 1]]
    o = sweep.opts
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    ref_rgb, ref_grad = rgb[ref] * gain[ref], grad[ref] * gain[ref]
    out = np.empty((h, w, sweep.k))

    def sample(img, x, y):
        x0 = np.minimum(np.floor(x).astype(int), w - 1)
        y0 = np.minimum(np.floor(y).astype(int), h - 1)
        x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
        fx, fy = (x - x0)[..., None], (y - y0)[..., None]
        top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
        bottom = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
        return top * (1 - fy) + bottom * fy

    for d in range(sweep.k):
        wd = np.float32(sweep.w0) + np.float32(d) * np.float32(sweep.dw)
        total, count = np.zeros((h, w)), np.zeros((h, w))
        hs, hc = np.zeros((4, h, w)), np.zeros((4, h, w))
        for c, mask in zip(members, masks):
            fa, fb = intr[ref], intr[c]
            x = fb[0] / fa[0] * (u - fa[2]) + fb[2] + fb[0] * (xy[ref, 0] - xy[c, 0]) * wd
            y = fb[1] / fa[1] * (v - fa[3]) + fb[3] + fb[1] * (xy[ref, 1] - xy[c, 1]) * wd
            inside = (x >= 0) & (y >= 0) & (x <= w - 1) & (y <= h - 1)
            xs, ys = np.clip(x, 0, w - 1), np.clip(y, 0, h - 1)
            ad = np.abs(sample(rgb[c], xs, ys) * gain[c] - ref_rgb).sum(-1) / 3
            gd = np.abs(sample(grad[c], xs, ys) * gain[c] - ref_grad).sum(-1)
            vc = (1 - o.alpha) * np.minimum(ad, o.tau_color) / o.tau_color + o.alpha * np.minimum(gd, o.tau_grad) / o.tau_grad
            total += np.where(inside, vc, 0)
            count += inside
            for k in range(4):
                if (mask >> k) & 1:
                    hs[k] += np.where(inside, vc, 0)
                    hc[k] += inside
        value = np.ones((h, w))
        ok = (count > 0) & (count >= o.min_seen * len(members))
        value[ok] = total[ok] / count[ok]
        if o.occlusion:
            for k in range(4):
                size = sum(1 for mask in masks if (mask >> k) & 1)
                ok = (hc[k] > 0) & (hc[k] >= o.min_seen * size)
                value[ok] = np.minimum(value[ok], hs[k][ok] / hc[k][ok] + o.occlusion_margin)
        out[:, :, d] = value
    return out


@each_device
def test_matching_cost_matches_the_numpy_oracle(device):
    """The cost volume itself (no aggregation), against :func:`cost_oracle`, with exposure differences and an
    occluder so that gains, halves and the margin all matter."""
    from types import SimpleNamespace

    import warp as wp

    from froxwarp.depth_estimation import _Estimator
    from froxwarp.kernels import stereo_cost as ks

    gains = np.random.default_rng(3).uniform(0.8, 1.2, 9)
    lf, _ = analytic_scene(3, 3, 32, 20, bar=(0.9, -0.06, 0.04), gains=gains)
    opts = DepthOptions(aggregation="none", refine=False, consistency=False, smooth_sigma=0.0)
    est = _Estimator(lf, opts, wp.get_device(device))
    est.prepare(0)
    assert not np.allclose(est.gains, 1.0)
    cams = est.cameras_struct(opts.views, gains=True)
    sweep = SimpleNamespace(opts=opts, w0=0.2, dw=est.native_dw, k=12)
    s = est.sweep_struct(opts, w0=sweep.w0, dw=sweep.dw, num_slices=sweep.k, prior=False, centred=False)
    assert (s.occlusion, s.nearest) == (1, 0)
    for ref in (4, 0):
        cost = wp.empty(est.plane * sweep.k, dtype=wp.float32, device=device)
        none = wp.full(est.plane, -1.0, dtype=wp.float32, device=device)
        wp.launch(ks.sweep_cost, dim=(1, est.h, est.w),
                  inputs=[s, cams, wp.array([ref], dtype=wp.int32, device=device), est.rgb, est.grad, none,
                          est.frame_slice], outputs=[cost], device=device)
        got = cost.numpy().reshape(est.h, est.w, sweep.k)
        want = cost_oracle(est, sweep, ref)
        np.testing.assert_allclose(got, want, atol=2e-5, err_msg=f"camera {ref}")


def sgm_oracle(cost: np.ndarray, lum: np.ndarray, p1: float, p2: float, edge: float) -> np.ndarray:
    """Semi-global aggregation (Hirschmüller 2008) over the four row / column paths of one (H, W, K) volume,
    with the edge-aware P2 of :mod:`froxwarp.kernels.stereo_aggregate`, in float64 numpy."""
    h, w, k = cost.shape
    total = np.zeros_like(cost, dtype=np.float64)
    for axis, flip in ((1, False), (1, True), (0, False), (0, True)):
        c, l = (cost, lum) if axis == 1 else (cost.transpose(1, 0, 2), lum.T)
        if flip:
            c, l = c[:, ::-1], l[:, ::-1]
        out = np.empty_like(c, dtype=np.float64)
        out[:, 0] = c[:, 0]
        for x in range(1, c.shape[1]):
            prev = out[:, x - 1]
            pmin = prev.min(axis=1, keepdims=True)
            pen2 = np.maximum(p1, p2 / (1 + np.abs(l[:, x] - l[:, x - 1]) / edge))[:, None]
            best = prev.copy()
            best[:, 1:] = np.minimum(best[:, 1:], prev[:, :-1] + p1)
            best[:, :-1] = np.minimum(best[:, :-1], prev[:, 1:] + p1)
            best = np.minimum(best, pmin + pen2)
            out[:, x] = c[:, x] + best - pmin
        if flip:
            out = out[:, ::-1]
        total += out if axis == 1 else out.transpose(1, 0, 2)
    return total


@each_device
def test_sgm_matches_the_numpy_oracle(device):
    import warp as wp

    from froxwarp.kernels import stereo_aggregate as ka

    h, w, k = 9, 13, 40  # more slices than the 32 CUDA lanes
    rng = np.random.default_rng(4)
    cost = rng.uniform(0, 1, (h, w, k)).astype(np.float32)
    rgb = rng.uniform(0, 1, (h * w, 3)).astype(np.float32)
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    vol = ka.Volume()
    vol.batch, vol.width, vol.height, vol.num_slices = 1, w, h, k
    c = wp.array(cost.reshape(-1), dtype=wp.float32, device=device)
    total = wp.empty(h * w * k, dtype=wp.float32, device=device)
    scratch = wp.empty(max(w, h) * 2 * k, dtype=wp.float32, device=device)
    refs = wp.array([0], dtype=wp.int32, device=device)
    colours = wp.array(rgb, dtype=wp.vec3, device=device)
    lanes = 32 if wp.get_device(device).is_cuda else 1
    for direction in range(4):
        wp.launch_tiled(ka.sgm_path, dim=(1, max(w, h)),
                        inputs=[vol, direction, 0.03, 0.4, 0.05, refs, colours, c, scratch, int(direction == 0), lanes],
                        outputs=[total], block_dim=lanes, device=device)
    want = sgm_oracle(cost, lum.reshape(h, w), 0.03, 0.4, 0.05)
    np.testing.assert_allclose(total.numpy().reshape(h, w, k), want, rtol=1e-5, atol=1e-5)


@each_device
def test_coarse_parabola_without_the_fine_sweep(device):
    # refine="parabola": the parabola through the aggregated cost of the winner's neighbours; whole slices
    # (refine="none") are off by a uniform quarter slice at the median (0.125 px here, 1 slice = 1/2 px)
    lf, truth = analytic_scene(3, 3, 96, 60)
    s = scores(estimate_depth(lf, device=device, refine="parabola"), truth)
    whole = scores(estimate_depth(lf, device=device, refine="none"), truth)
    assert whole["median_abs_error_px"] > 0.1 and s["median_abs_error_px"] < 0.6 * whole["median_abs_error_px"], (s, whole)


def test_plain_options_turn_every_part_off():
    p = DepthOptions.plain()
    assert (p.aggregation, p.refine, p.consistency, p.occlusion, p.exposure, p.nearest, p.alpha) == \
        ("none", "none", False, False, False, True, 0.0)
    assert p.smooth_sigma == 0.0 and p.min_seen == 0.0


# -- accuracy of the full method -----------------------------------------------------------------------------

@each_device
def test_slanted_plane_sub_pixel(device):
    # measured (CPU, this commit): median |e| 0.005 px, BadPix(0.07) 0 %, BadPix(0.03) 0.0 % at 4x4x192x120;
    # at 3x3x96x60 median 0.010 px, BadPix(0.07) 0.9 %
    lf, truth = analytic_scene(3, 3, 96, 60)
    est = estimate_depth(lf, device=device)
    s = scores(est, truth)
    assert s["median_abs_error_px"] < 0.03, s
    assert s["badpix_0.07"] < 5.0, s
    assert s["coverage"] > 97.0, s
    # the refinement is what brings the error below a slice: without it the error is several times larger
    coarse = scores(estimate_depth(lf, device=device, refine=False), truth)
    assert coarse["median_abs_error_px"] > 2 * s["median_abs_error_px"], (coarse, s)
    # every camera gets a depth map, not just the centre one
    corner = scores(est, truth, camera=0)
    assert corner["median_abs_error_px"] < 0.05, corner


@each_device
def test_sensor_noise_is_filtered(device):
    # noise sigma 5 on the 8-bit scale: Immerkaer's estimate sees it and the views are pre-filtered;
    # measured at 3x3x96x60: BadPix(0.07) 7.6 % filtered, 33 % unfiltered
    lf, truth = analytic_scene(3, 3, 96, 60, noise=5.0)
    est = estimate_depth(lf, device=device)
    frame = est.info["frames"][0]
    assert 3.5 < frame["noise_level"] < 7.0 and frame["smooth_sigma"] == 1.0
    raw = estimate_depth(lf, device=device, smooth_sigma=0.0)
    s, r = scores(est, truth), scores(raw, truth)
    assert s["badpix_0.07"] < 15.0 and r["badpix_0.07"] > 1.5 * s["badpix_0.07"], (s, r)
    clean, _ = analytic_scene(3, 3, 96, 60)
    assert estimate_depth(clean, device=device).info["frames"][0]["smooth_sigma"] == 0.0


@each_device
def test_occlusion_handling_near_an_occluder(device):
    # a bar at 0.9 m hides a band of the wall (1.7 px per camera pitch) from part of the array; the band's
    # pixels are scored against the half of the array that sees them. Measured (CPU, 3x3x96x60), the 4 px
    # beside the bar: BadPix(0.03) 10.6 % with occlusion handling, 45.9 % without
    lf, truth = analytic_scene(3, 3, 96, 60, slant=0.0, bar=(0.9, -0.06, 0.04))
    c = lf.num_cameras // 2
    wall = np.isfinite(truth[c]) & (truth[c] > 1.0)
    bar = truth[c] < 1.0
    near = np.zeros_like(wall)
    cols = np.flatnonzero(bar.any(axis=0))
    near[:, max(0, cols[0] - 4):cols[0]] = True
    near[:, cols[-1] + 1:cols[-1] + 5] = True
    near &= wall
    full = estimate_depth(lf, device=device)
    blind = estimate_depth(lf, device=device, occlusion=False)
    a, b = scores(full, truth, mask=near), scores(blind, truth, mask=near)
    assert a["badpix_0.03"] + 15 < b["badpix_0.03"], (a, b)
    bar_score = scores(full, truth, mask=bar)
    assert bar_score["median_abs_error_px"] < 0.05, bar_score


@each_device
def test_background_at_infinity(device):
    lf, truth = analytic_scene(3, 3, 96, 60, sky=True)
    est = estimate_depth(lf, device=device)
    c = lf.num_cameras // 2
    sky = np.isinf(truth[c])
    sky[:4], sky[-4:], sky[:, :4], sky[:, -4:] = False, False, False, False
    assert est.info["sweep"]["w0"] == 0.0  # the coarse sweep found the background
    assert np.mean(np.isinf(est.depth[0, c][sky])) > 0.9
    ground = np.isfinite(truth[c]) & ~np.isnan(est.depth[0, c])
    assert scores(est, truth, mask=ground)["median_abs_error_px"] < 0.05


@each_device
def test_exposure_differences(device):
    # every camera at its own exposure (gain 0.7-1.3); measured (CPU, 3x3x96x60): BadPix(0.03) 12.3 %
    # compensated, 31.3 % not; the compensated gains agree to 0.4 %
    gains = np.random.default_rng(3).uniform(0.7, 1.3, 9)
    lf, truth = analytic_scene(3, 3, 96, 60, gains=gains)
    est = estimate_depth(lf, device=device)
    applied = np.asarray(est.info["frames"][0]["gains"]) * gains
    assert applied.max() / applied.min() < 1.02
    off = estimate_depth(lf, device=device, exposure=False)
    a, b = scores(est, truth), scores(off, truth)
    assert a["badpix_0.03"] + 10 < b["badpix_0.03"] and a["badpix_0.07"] < 2.0, (a, b)


def test_view_sets():
    cams = CameraArray(5, 5, spacing=PITCH, width=32, height=20, fx=30.0)
    for views, count in (("all", 24), ("cross", 8), ("sub3", 8), ("sub5", 24)):
        start, _, _ = matching_views(cams, views)
        assert np.diff(start)[12] == count, views
    start, members, halves = matching_views(cams, "cross")
    centre = members[start[12]:start[13]]
    assert 12 not in centre and set(centre) == {2, 7, 17, 22, 10, 11, 13, 14}
    # a subset (leave-one-out's 1 x 24 array without camera 12) keeps the neighbourhoods of the grid
    sub = cams.subset([k for k in range(25) if k != 12])
    start, members, _ = matching_views(sub, "sub3")
    assert sorted(members[start[6]:start[7]]) == [0, 1, 2, 5, 7, 10, 11]  # camera 6 of the 5 x 5 array
    start, members, _ = matching_views(sub, "cross")
    assert np.diff(start)[0] == 8
    lf, truth = analytic_scene(3, 3, 64, 40)
    est = estimate_depth(lf, device=DEVICES[0], views="cross")
    assert est.info["views_per_camera"][4] == 4 and est.info["views_per_camera"][0] == 4
    assert scores(est, truth)["median_abs_error_px"] < 0.05


# -- what comes out --------------------------------------------------------------------------------------

def test_result_feeds_the_pipeline_and_is_deterministic():
    lf, truth = analytic_scene(3, 3, 48, 30, sky=True)
    with pytest.raises(NoDepthError, match="estimate"):
        fw.froxelize(lf, device=DEVICES[0])
    a = estimate_depth(lf, device=DEVICES[0])
    b = estimate_depth(lf, device=DEVICES[0])
    assert np.array_equal(a.depth, b.depth, equal_nan=True) and np.array_equal(a.confidence, b.confidence)
    assert a.depth.shape == a.confidence.shape == (1, 9, 30, 48)
    assert np.all((a.confidence >= 0) & (a.confidence <= 1))
    assert np.all(a.confidence[np.isnan(a.depth)] == 0)
    assert a.lightfield.has_depth and a.lightfield.color is lf.color
    field = fw.froxelize(a.lightfield, device=DEVICES[0])
    valid = np.count_nonzero(~np.isnan(a.depth))
    assert field.valid_input_rays == valid  # NaN rays are invalid, every other ray is binned


def test_video_reuses_the_previous_frame():
    f0, _ = analytic_scene(3, 3, 48, 30, seed=0)
    color = np.stack([f0.color[0], f0.color[0]])
    video = fw.LightField(f0.cameras, color, None)
    est = estimate_depth(video, device=DEVICES[0])
    assert est.depth.shape[0] == 2 and est.last_slices is not None
    inner = (slice(None), slice(4, -4), slice(4, -4))
    e = np.abs(1 / est.depth[1][inner] - 1 / est.depth[0][inner]) * float(f0.cameras.fx[0]) * PITCH
    assert np.nanmean(e < 0.01) > 0.95  # the same frame again: the same depth (the prior only keeps it)
    assert [f["prior"] for f in est.info["frames"]] == [False, True]
    # the next window starts from this one: the same sweep, and the prior of its last frame
    nxt = estimate_depth(f0, device=DEVICES[0], previous=est)
    assert nxt.info["sweep"] == est.info["sweep"]
    with pytest.raises(ValueError, match="previous estimate"):
        estimate_depth(fw.LightField(CameraArray(3, 3, spacing=PITCH, width=40, height=30, fx=40.0),
                                     f0.color[:, :, :, :40], None), previous=est)


# -- bad input and extremes --------------------------------------------------------------------------------

def test_one_camera_is_an_error():
    cams = CameraArray(1, 1, width=16, height=12, fx=20.0)
    lf = fw.LightField(cams, np.zeros((1, 1, 12, 16, 3), np.uint8), None)
    with pytest.raises(ValueError, match="at least 2 cameras"):
        estimate_depth(lf)


def test_zero_baseline_is_an_error():
    pos = np.zeros((4, 3))
    with pytest.raises(ValueError, match="baseline|positions|different"):
        lf, _ = analytic_scene(2, 2, 32, 20, positions=pos)
        estimate_depth(lf)


def test_one_row_warns_and_estimates():
    lf, truth = analytic_scene(1, 4, 96, 60, slant=0.0)
    with pytest.warns(DepthEstimationWarning, match="one row"):
        est = estimate_depth(lf, device=DEVICES[0])
    assert scores(est, truth, camera=1)["median_abs_error_px"] < 0.05


def test_mirrored_array_negative_baseline():
    # camera 0 on the right: x decreasing with the index (a negative pitch); the geometry is the same
    lf0, truth = analytic_scene(3, 3, 64, 40, slant=0.0)
    pos = lf0.cameras.positions.copy()
    pos[:, 0] *= -1
    lf, truth_m = analytic_scene(3, 3, 64, 40, slant=0.0, positions=pos)
    a = scores(estimate_depth(lf0, device=DEVICES[0]), truth)
    b = scores(estimate_depth(lf, device=DEVICES[0]), truth_m)
    assert b["median_abs_error_px"] < 0.05 and abs(a["badpix_0.07"] - b["badpix_0.07"]) < 3


def test_blank_views():
    lf, truth = analytic_scene(3, 3, 64, 40)
    color = lf.color.copy()
    color[0, 2] = 0
    color[0, 6] = 255
    with pytest.warns(DepthEstimationWarning, match=r"camera\(s\) \[2, 6\] have blank views"):
        est = estimate_depth(fw.LightField(lf.cameras, color, None), device=DEVICES[0])
    assert np.isnan(est.depth[0, 2]).all() and np.isnan(est.depth[0, 6]).all()
    assert scores(est, truth)["median_abs_error_px"] < 0.05
    color[0, [0, 1, 3, 4, 5, 7, 8]] = 0
    with pytest.raises(ValueError, match="blank"):
        estimate_depth(fw.LightField(lf.cameras, color, None), device=DEVICES[0])


def test_surface_nearer_than_the_sweep_is_nan_not_wrong():
    lf, truth = analytic_scene(3, 3, 64, 40, slant=0.0)  # wall at 1.5 m
    with pytest.warns(DepthEstimationWarning, match="end slice"):
        est = estimate_depth(lf, device=DEVICES[0], depth_range=(2.5, 10.0))
    d = est.depth[0]
    assert np.isnan(d).mean() > 0.8
    assert not np.any(d[np.isfinite(d)] < 2.4)  # nothing is reported inside the range it was not in


def test_range_from_10_cm_to_infinity():
    lf, truth = analytic_scene(3, 3, 64, 40, sky=True)
    # 0.1 m needs ~110 native slices here; max_slices 48 makes the sweep three times coarser
    est = estimate_depth(lf, device=DEVICES[0], depth_range=(0.1, math.inf), max_slices=48)
    assert est.info["sweep"]["num_slices"] <= 48
    assert est.info["native_slices_per_sweep_slice"] > 1  # a coarser sweep, refined
    c = lf.num_cameras // 2
    ground = np.isfinite(truth[c])
    assert scores(est, truth, mask=ground)["median_abs_error_px"] < 0.1


@pytest.mark.parametrize("bad, match", [
    (dict(views="diagonal"), "views"), (dict(aggregation="mean"), "aggregation"),
    (dict(depth_range=(2.0, 1.0)), "depth_range"), (dict(depth_range=(0.0, 1.0)), "depth_range"),
    (dict(alpha=1.5), "alpha"), (dict(slice_step=0), "slice_step"), (dict(smooth_sigma=-1.0), "smooth_sigma"),
    (dict(refine_subdivisions=0), "refine_subdivisions"), (dict(max_batch=0), "max_batch"),
])
def test_bad_options(bad, match):
    with pytest.raises(ValueError, match=match):
        DepthOptions(**bad)


def test_not_a_lightfield():
    with pytest.raises(TypeError, match="LightField"):
        estimate_depth(np.zeros((3, 3)))
    lf, _ = analytic_scene(2, 2, 16, 12)
    with pytest.raises(TypeError, match="DepthOptions"):
        estimate_depth(lf, options={"views": "all"})


def test_warnings_are_quiet_for_a_good_capture():
    lf, _ = analytic_scene(3, 3, 48, 30)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate_depth(lf, device=DEVICES[0])


def test_views_of_different_sizes(tmp_path):
    from PIL import Image

    from froxwarp.io.capture import read_capture, write_capture

    lf, _ = analytic_scene(2, 2, 32, 20)
    sidecar = write_capture(tmp_path / "cap", lf)
    view = sorted((tmp_path / "cap").rglob("cam002.png"))[0]
    Image.fromarray(lf.color[0, 2, :16, :24]).save(view)
    with pytest.raises(Exception, match=r"cam002\.png.*24x16 px but the cameras are"):
        read_capture(sidecar)


@each_device
def test_linear_views_are_srgb_encoded_for_matching(device):
    """Linear (HDR) colour is matched on the sRGB display scale, clipped at 1 (the numpy twin: froxwarp.color)."""
    import warp as wp

    from froxwarp.color import srgb_encode
    from froxwarp.kernels import stereo_cost as ks

    x = np.random.default_rng(0).uniform(0, 1.2, (4000, 3)).astype(np.float32)
    rgb = wp.empty(len(x), dtype=wp.vec3, device=device)
    lum = wp.empty(len(x), dtype=wp.float32, device=device)
    wp.launch(ks.prepare_views, dim=len(x), inputs=[wp.array(x.reshape(-1), dtype=wp.float32, device=device), 1.0, 1],
              outputs=[rgb, lum], device=device)
    want = np.minimum(srgb_encode(x.astype(np.float64)), 1.0)
    np.testing.assert_allclose(rgb.numpy(), want, atol=1e-6)
    np.testing.assert_allclose(lum.numpy(), want @ [0.2126, 0.7152, 0.0722], atol=1e-6)


@pytest.mark.parametrize("views", ["png", "exr"])
def test_capture_frames_outside_the_views(tmp_path, views):
    from froxwarp.io.capture import read_capture, write_capture

    lf, _ = analytic_scene(2, 2, 32, 20)
    sidecar = write_capture(tmp_path / "cap", lf, views=views)
    assert read_capture(sidecar, frames=range(0, 1)).color.shape[0] == 1
    with pytest.raises(IndexError, match=r"frames range\(1, 3\) must be a non-empty step-1 range within the 1 frame"):
        read_capture(sidecar, frames=range(1, 3))
