"""Render tests that can fail (issue 16): camera weights with known answers, and absolute floors measured on a
view-dependent scene, for leave-one-out views (the held-out camera's rays are not in the field,
``own_rays=False``), off-plane targets and adaptive-reduced fields, in both render modes.

The round trip at a capture camera passes by construction (its own rays, or the coinciding camera's full
weight); these do not. Every floor is a measured value (CPU backend, this repository's 2-core machine,
commit 81fbcad: written beside it) minus ``MARGIN_DB``; the renders are deterministic on a device, so the
margin only absorbs float rounding across devices and harmless changes. A planted one-line bug in
``kernels/splat.py`` or ``kernels/ulr.py`` fails at least one of them (docs/ROBUSTNESS.md lists which).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import warp as wp
from devices import each_device
from render_scenes import seen_by_capture
from view_scenes import (
    GLINT_QUADS,
    array_plane_crossing,
    camera_colour_plane,
    camera_colours,
    glossy_lightfield,
    glossy_mask,
    glossy_truth,
    ulr_weights_numpy,
)

import froxwarp as fw
from froxwarp import metrics
from froxwarp.classification import classify
from froxwarp.reduction import reduce
from froxwarp.rendering import HOLE, render, ulr_weights

#: Floors are the measured PSNR minus this (dB).
MARGIN_DB = 0.5


# -- camera weights with known answers ------------------------------------------------------------------
@each_device
def test_ulr_weights_match_their_float64_definition(device):
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 5, 9, 16):
        for k in (1, 2, 3, 4):
            d = rng.uniform(0.01, 0.2, n)
            (thr, _, nearest), w = ulr_weights(d, k, eps=1e-9, device=device)
            order = np.sort(d)
            want = ulr_weights_numpy(np.c_[d, np.zeros(n)], np.zeros(2), k) if n > k else None
            if want is None:  # fewer cameras than K + 1: no threshold, weights 1/d
                want = (1 / d) / (1 / d).sum()
            np.testing.assert_allclose(w, want, rtol=2e-5, atol=1e-7, err_msg=f"n={n} k={k}")
            assert nearest == pytest.approx(order[0], rel=1e-6)
            assert thr == pytest.approx(order[k], rel=1e-6) if n > k else thr > 1e29
    # the K nearest all tie with the threshold: the tied nearest share the weight equally
    _, w = ulr_weights(np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.2]), 4, eps=1e-9, device=device)
    np.testing.assert_allclose(w, [0.2] * 5 + [0.0], atol=1e-7)
    # a target on a camera's ray takes that camera alone
    _, w = ulr_weights(np.array([0.03, 0.0, 0.05]), 2, eps=1e-6, device=device)
    np.testing.assert_array_equal(w, [0.0, 1.0, 0.0])


def _plane_targets(cams) -> dict[str, fw.Camera]:
    c5, c6, c9 = (cams[i].position for i in (5, 6, 9))
    return {"off-grid": cams[5].with_(position=0.62 * c5 + 0.38 * c6 + 0.27 * (c9 - c5)),
            "near a camera": cams[5].with_(position=c5 + 0.1 * (c6 - c5) + 0.05 * (c9 - c5)),
            "outside the array": cams[5].with_(position=c5 + [-0.1, -0.09, 0.0]),
            "in front": cams[5].with_(position=0.62 * c5 + 0.38 * c6 + [0.0, 0.0, 0.25]),
            "behind": cams[5].with_(position=0.5 * c5 + 0.5 * c9 + [0.004, 0.0, -0.4])}


@functools.lru_cache(maxsize=None)
def _colour_plane_field(device: str):
    return fw.froxelize(camera_colour_plane(), device=device)


def _blend_error(device: str, target: str, options: dict) -> tuple[np.ndarray, fw.Camera]:
    """|render − Σ_c w_c(s) colour_c| (8-bit levels) on the inner pixels a splat covered; w: the float64 ULR
    weights at each pixel's array-plane crossing s."""
    lf = camera_colour_plane()
    cams = lf.cameras
    tgt = _plane_targets(cams)[target]
    depth = np.full((tgt.height, tgt.width), 1.88 - tgt.position[2])  # the plane, in the (unrotated) target
    w = ulr_weights_numpy(cams.positions[:, :2], array_plane_crossing(tgt, depth), options.get("blend", 4))
    want = w @ (camera_colours(cams.num_cameras) / 255.0)
    res = render(_colour_plane_field(device), tgt, **options)
    inner = np.zeros(depth.shape, bool)
    inner[8:-8, 10:-10] = True
    inner &= res.mask != HOLE
    return np.abs(res.color - want)[inner].max(axis=-1) * 255.0, tgt


@each_device
@pytest.mark.parametrize("options", [{}, {"blend": 1}, {"blend": 2}, {"blend": 3}, {"mode": "froxels"},
                                     {"mode": "froxels", "soft_depth": None}, {"mode": "froxels", "blend": 2}],
                         ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "default")
@pytest.mark.parametrize("target", ["off-grid", "near a camera", "outside the array"])
def test_a_target_in_the_array_plane_shows_the_ulr_blend_of_the_cameras(device, target, options):
    """Camera k sees the plane in one flat colour of its own, so each pixel's colour is the blend of the
    camera weights. Measured: exact (0.00 levels) in every mode and K; allowed 0.5 (rounding)."""
    err, _ = _blend_error(device, target, options)
    assert err.size > 2000 and err.max() <= 0.5, (err.max(), err.mean())


#: Measured (mean, 99th percentile) error in levels of a target off the array plane, where the blend follows
#: each froxel's array-plane crossing (not each pixel's): rays / froxels soft: in front 0.14 / 1.01, behind
#: 0.27 / 1.52; froxels with a hard z-buffer: 1.54 / 5.28 and 1.28 / 5.65; K = 2: 0.36 / 4.74, 0.37 / 3.72.
OFF_PLANE_BOUNDS = {("in front", "default"): (0.14, 1.01), ("behind", "default"): (0.27, 1.52),
                    ("in front", "hard"): (1.54, 5.28), ("behind", "hard"): (1.28, 5.65),
                    ("in front", "blend2"): (0.36, 4.74), ("behind", "blend2"): (0.37, 3.72)}


@each_device
@pytest.mark.parametrize("target", ["in front", "behind"])
def test_a_target_off_the_array_plane_blends_by_its_array_plane_crossing(device, target):
    """Bounds: the measured mean error + 0.25 levels, the 99th percentile + 1 level."""
    for name, options in (("default", {}), ("default", {"mode": "froxels", "soft_depth": 2.0}),
                          ("hard", {"mode": "froxels", "soft_depth": None}), ("blend2", {"blend": 2})):
        err, _ = _blend_error(device, target, options)
        mean, p99 = OFF_PLANE_BOUNDS[(target, name)]
        assert err.mean() <= mean + 0.25 and np.percentile(err, 99) <= p99 + 1.0, (options, err.mean(),
                                                                                   np.percentile(err, 99))


# -- measured floors on a view-dependent scene -------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def _loo_field(device: str, camera: int, reduced: bool):
    """The glossy planes without ``camera``; ``reduced``: adaptive, classified with method='robust' (the
    glints of cameras 0 and 15 become outlier rays beside a synthetic inlier ray)."""
    _, _, lf = glossy_lightfield()
    field = fw.froxelize(lf.without_camera(camera), device=device)
    if reduced:
        field = reduce(field, "adaptive", classification=classify(field, method="robust"))
    return field


#: Leave-one-out PSNR (dB), whole view / glossy surfaces, measured: (camera, mode, field) → (all, glossy).
LOO_MEASURED = {
    (5, "rays", "full"): (35.32, 36.69), (5, "rays", "adaptive"): (34.71, 34.97),
    (5, "froxels", "full"): (31.66, 33.65), (5, "froxels", "adaptive"): (31.74, 33.82),
    (10, "rays", "full"): (36.42, 37.07), (10, "rays", "adaptive"): (35.86, 35.84),
    (10, "froxels", "full"): (31.79, 33.34), (10, "froxels", "adaptive"): (31.97, 33.46),
}


@each_device
@pytest.mark.parametrize("camera,mode,kind", list(LOO_MEASURED), ids=lambda v: str(v))
def test_leave_one_out_meets_its_measured_floor(device, camera, mode, kind):
    cams, quads, lf = glossy_lightfield()
    field = _loo_field(device, camera, kind == "adaptive")
    assert field.cameras.num_cameras == 15 and (kind == "full") == (field.reduction is None)
    res = render(field, cams[camera], own_rays=False, **({"mode": "froxels"} if mode == "froxels" else {}))
    assert res.info["capture_camera"] == -1 and res.num_holes == 0
    gt = lf.color_float(0, camera)
    glossy = glossy_mask(cams[camera], quads)
    measured = LOO_MEASURED[(camera, mode, kind)]
    got = (metrics.psnr(gt, res.color), metrics.psnr(gt, res.color, mask=glossy))
    assert got[0] >= measured[0] - MARGIN_DB and got[1] >= measured[1] - MARGIN_DB, (got, measured)


@each_device
@pytest.mark.parametrize("mode", ["rays", "froxels"])
def test_an_adaptive_field_shows_the_inlier_colour_where_far_cameras_glint(device, mode):
    """Cameras 0 and 15 see two matte surfaces 80 levels brighter; without camera 5 the adaptive field keeps
    their rays beside a synthetic inlier ray. Camera 5's nearest cameras (1, 4, 6, 9) see no glint, so neither
    may its render. Measured mean error on those surfaces (levels), full / adaptive: rays 4.22 / 4.26,
    froxels 7.20 / 7.22 (17.41 before the froxel-mode fix of commit 81fbcad)."""
    from render_scenes import ray_cast

    cams, quads, lf = glossy_lightfield()
    on_glint = np.isin(ray_cast(cams[5], quads)[2], GLINT_QUADS)
    gt = lf.color_float(0, 5)
    errors = []
    for reduced in (False, True):
        res = render(_loo_field(device, 5, reduced), cams[5], own_rays=False,
                     **({"mode": "froxels"} if mode == "froxels" else {}))
        errors.append(float(np.abs(res.color - gt).max(axis=-1)[on_glint].mean() * 255))
    full, adaptive = errors
    assert adaptive <= full + 0.5 and adaptive <= {"rays": 4.26, "froxels": 7.22}[mode] + 0.5, errors


#: Novel views of the full (16-camera) field off the array plane and between cameras, PSNR (dB) on the pixels
#: some capture camera saw, measured: (target, mode) → (all, glossy).
NOVEL_MEASURED = {("in front", "rays"): (25.26, 24.41), ("in front", "froxels"): (24.97, 23.82),
                  ("behind", "rays"): (23.26, 24.40), ("behind", "froxels"): (23.53, 24.12),
                  ("off-grid", "rays"): (31.72, 28.94), ("off-grid", "froxels"): (27.82, 25.40)}


def _novel_targets(cams) -> dict[str, fw.Camera]:
    c5 = cams[5]
    mid = (cams[5].position + cams[6].position + cams[9].position + cams[10].position) / 4
    return {"in front": c5.with_(position=mid + [0.0, 0.0, 0.15]),
            "behind": c5.with_(position=mid + [0.01, -0.01, -0.25]),
            "off-grid": c5.with_(position=cams[5].position * 0.7 + cams[6].position * 0.3)}


@functools.lru_cache(maxsize=None)
def _full_glossy_field(device: str):
    return fw.froxelize(glossy_lightfield()[2], device=device)


@each_device
@pytest.mark.parametrize("target,mode", list(NOVEL_MEASURED), ids=lambda v: str(v))
def test_novel_views_meet_their_measured_floors(device, target, mode):
    cams, quads, lf = glossy_lightfield()
    tgt = _novel_targets(cams)[target]
    gt, _ = glossy_truth(tgt, quads)
    seen = seen_by_capture(tgt, quads, lf)
    res = render(_full_glossy_field(device), tgt, **({"mode": "froxels"} if mode == "froxels" else {}))
    assert np.count_nonzero((res.mask == HOLE) & seen) == 0
    measured = NOVEL_MEASURED[(target, mode)]
    got = (metrics.psnr(gt, res.color, mask=seen), metrics.psnr(gt, res.color, mask=seen & glossy_mask(tgt, quads)))
    assert got[0] >= measured[0] - MARGIN_DB and got[1] >= measured[1] - MARGIN_DB, (got, measured)


# -- froxels of synthetic and real rays (adaptive reduction), known answers ------------------------------------
@functools.lru_cache(maxsize=None)
def _synthetic_and_real(device: str, keep: tuple[int, ...], synthetic: tuple[tuple[int, int, int], ...]):
    """The camera-colour plane reduced by hand like adaptive outlier froxels: each froxel keeps its synthetic
    rays, of the colours ``synthetic`` (8-bit), first, then its real rays of the cameras ``keep``, unchanged."""
    from froxwarp.field import FroxelField

    field = _colour_plane_field(device)
    synthetic = np.asarray(synthetic, np.uint8)
    n_syn = len(synthetic)
    off, cam = field.numpy("offsets"), field.numpy("ray_camera")
    kept = np.isin(cam, keep)
    counts = (np.add.reduceat(kept.astype(np.int32), off[:-1]) + n_syn).astype(np.int32)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    slot = np.zeros(offsets[-1], bool)  # the synthetic rays: the first n_syn of every froxel
    slot[(offsets[:-1, None] + np.arange(n_syn)).ravel()] = True
    mean_depth = np.add.reduceat(field.numpy("ray_depth"), off[:-1]) / np.diff(off)
    color = np.empty((offsets[-1], 3), np.uint8)
    color[slot] = np.tile(synthetic, (field.num_froxels, 1))
    color[~slot] = field.numpy("ray_color")[kept]
    depth = np.empty(offsets[-1], np.float32)
    depth[slot] = np.repeat(mean_depth, n_syn)
    depth[~slot] = field.numpy("ray_depth")[kept]
    camera = np.full(offsets[-1], -1, np.int32)
    camera[~slot] = cam[kept]
    pixel = np.full((offsets[-1], 2), -1, np.int32)
    pixel[~slot] = field.numpy("ray_pixel")[kept]
    arr = lambda a, dt: wp.array(np.ascontiguousarray(a), dtype=dt, device=field.device)  # noqa: E731
    return FroxelField(
        grid=field.grid, cameras=field.cameras, num_frames=1, frame_rate=None, color_scale=field.color_scale,
        input_rays=field.input_rays, invalid_rays=field.invalid_rays, keys=field.keys, counts=arr(counts, wp.int32),
        offsets=arr(offsets, wp.int32), camera_counts=field.camera_counts, mean_color=field.mean_color,
        spread=field.spread, centroid_ref=field.centroid_ref, depth_range=field.depth_range,
        ray_color=arr(color, wp.uint8), ray_depth=arr(depth, wp.float32), ray_camera=arr(camera, wp.int32),
        ray_pixel=arr(pixel, wp.vec2i), reduction="adaptive")


#: Real rays kept beside the synthetic one: camera 6 (a near neighbour of the targets, weighted) and the
#: diagonal neighbours of camera 5 (outliers that no target near camera 5 weights).
MIXED_KEEP = (0, 2, 6, 8, 10)
MIXED_SYNTHETIC = (128, 128, 128)


@each_device
@pytest.mark.parametrize("options", [{}, {"mode": "froxels"}, {"mode": "froxels", "soft_depth": None}],
                         ids=["rays", "froxels", "froxels-hard"])
@pytest.mark.parametrize("target", ["off-grid", "near camera 6"])
def test_synthetic_and_real_rays_blend_by_the_targets_camera_weights(device, target, options):
    """An outlier froxel of the adaptive reduction (its inlier median as one synthetic ray, plus its outlier
    rays): each real ray weighs its camera's ULR weight for the target, the synthetic ray what they leave.
    Measured: exact (0.00 levels) in both modes; allowed 0.5."""
    lf = camera_colour_plane()
    cams = lf.cameras
    mixed = _synthetic_and_real(device, MIXED_KEEP, (MIXED_SYNTHETIC,))
    c5, c6, c10 = (cams[i].position for i in (5, 6, 10))
    tgt = (_plane_targets(cams)["off-grid"] if target == "off-grid" else
           cams[5].with_(position=c6 + 0.15 * (c5 - c6) + 0.1 * (c10 - c6)))
    w = ulr_weights_numpy(cams.positions[:, :2], tgt.position[None, :2])[0]
    real = np.isin(np.arange(cams.num_cameras), MIXED_KEEP)
    colours = camera_colours(cams.num_cameras) / 255.0
    want = w[real] @ colours[real] + (1.0 - w[real].sum()) * np.array(MIXED_SYNTHETIC) / 255.0
    assert 0.05 < w[real].sum() < 0.95  # a real blend of both kinds
    res = render(mixed, tgt, **options)
    inner = res.mask[8:-8, 10:-10] != HOLE
    err = np.abs(res.color[8:-8, 10:-10] - want)[inner].max(axis=-1) * 255.0
    assert inner.all() and err.max() <= 0.5, (err.max(), err.mean())
    if options.get("mode") == "froxels":
        # two synthetic rays in a froxel stand for their mean colour (no reduction makes two today; froxel
        # mode's rule). Measured: exact.
        pair = (tuple(c - 40 for c in MIXED_SYNTHETIC), tuple(c + 40 for c in MIXED_SYNTHETIC))
        res = render(_synthetic_and_real(device, MIXED_KEEP, pair), tgt, **options)
        err = np.abs(res.color[8:-8, 10:-10] - want)[inner].max(axis=-1) * 255.0
        assert err.max() <= 0.5, (err.max(), err.mean())


# -- the fallback layer: froxels that no weighted camera sees (disocclusions), known answers ----------------------
def _disoccluded(field, far: tuple[int, ...], lo: tuple[int, int], hi: tuple[int, int], behind: int, depth: float):
    """``field`` (the camera-colour plane) with a disocclusion: the froxels of reference cells ``lo`` ≤ (i, j) <
    ``hi`` keep only the rays of the cameras ``far``, and camera ``behind``'s rays of those cells come back as
    one-ray froxels of a surface at ``depth`` metres, behind the plane (a background only that camera saw)."""
    from froxwarp.field import FroxelField

    i, j, _, _ = field.ijkt()
    inside = (i >= lo[0]) & (i < hi[0]) & (j >= lo[1]) & (j < hi[1])
    off, cam = field.numpy("offsets"), field.numpy("ray_camera")
    ray_froxel = np.repeat(np.arange(field.num_froxels), np.diff(off))
    keep = ~inside[ray_froxel] | np.isin(cam, far)
    back = np.flatnonzero(inside[ray_froxel] & (cam == behind))
    order = np.concatenate([np.flatnonzero(keep), back])
    counts = np.concatenate([np.add.reduceat(keep.astype(np.int32), off[:-1]), np.ones(back.size, np.int32)])
    froxels = np.concatenate([np.arange(field.num_froxels), ray_froxel[back]])
    depth_of = field.numpy("ray_depth")[order]
    depth_of[-back.size:] = depth
    dev = field.device
    arr = lambda a, dt: wp.array(np.ascontiguousarray(a), dtype=dt, device=dev)  # noqa: E731
    per_froxel = {name: arr(field.numpy(name)[froxels], dt) for name, dt in
                  (("keys", wp.uint64), ("camera_counts", wp.int32), ("mean_color", wp.vec3f), ("spread", wp.vec3f),
                   ("centroid_ref", wp.vec3f), ("depth_range", wp.vec2f))}
    return FroxelField(
        grid=field.grid, cameras=field.cameras, num_frames=1, frame_rate=None, color_scale=field.color_scale,
        input_rays=field.input_rays, invalid_rays=field.invalid_rays, counts=arr(counts, wp.int32),
        offsets=arr(np.concatenate([[0], np.cumsum(counts)]), wp.int32), ray_color=arr(field.numpy("ray_color")[order],
                                                                                           wp.uint8),
        ray_depth=arr(depth_of, wp.float32), ray_camera=arr(cam[order], wp.int32),
        ray_pixel=arr(field.numpy("ray_pixel")[order], wp.vec2i), **per_froxel)


@each_device
def test_the_fallback_layer_shows_what_no_weighted_camera_sees(device):
    """Cameras 0 and 3 alone see a patch of the plane (none of the target's nearest cameras does), camera 15
    alone a surface behind it. Ray mode: every pixel shows either the weighted blend of all cameras or, in the
    patch, the fallback: the ULR blend of cameras 0 and 3 (2 candidates: weights 1/d) at the plane's depth,
    never the surface behind, never a mix of the layers. Measured: 3027 pixels of the weighted blend, 621 of
    the fallback, none more than 0.22 levels from one of them. Froxel mode (no fallback layer: each froxel
    blends its own cameras): the patch shows that blend too (measured: the same 621 pixels)."""
    lf = camera_colour_plane()
    cams = lf.cameras
    field = _disoccluded(_colour_plane_field(device), (0, 3), (34, 20), (62, 44), behind=15, depth=4.0)
    tgt = _plane_targets(cams)["off-grid"]
    colours = camera_colours(cams.num_cameras) / 255.0
    weighted = ulr_weights_numpy(cams.positions[:, :2], tgt.position[None, :2])[0] @ colours
    d = np.linalg.norm(cams.positions[[0, 3], :2] - tgt.position[:2], axis=1)
    fallback = ((1 / d) / (1 / d).sum()) @ colours[[0, 3]]
    inner = (slice(8, -8), slice(10, -10))
    res = render(field, tgt)
    e_weighted = np.abs(res.color - weighted).max(axis=-1)[inner] * 255
    e_fallback = np.abs(res.color - fallback).max(axis=-1)[inner] * 255
    assert res.num_holes == 0
    assert np.minimum(e_weighted, e_fallback).max() <= 0.5, np.minimum(e_weighted, e_fallback).max()
    shown = e_fallback <= 0.5
    assert 600 <= shown.sum() <= 640 and (e_weighted <= 0.5).sum() >= 3000, (shown.sum(), (e_weighted <= 0.5).sum())
    np.testing.assert_allclose(res.depth[inner][shown], 1.88 - tgt.position[2], rtol=1e-4)
    res = render(field, tgt, mode="froxels")
    patch = np.abs(res.color - fallback).max(axis=-1)[inner] * 255 <= 0.5
    assert 600 <= patch.sum() <= 640, patch.sum()
