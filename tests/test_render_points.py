"""``mode="points"`` (kernels/splat_points.py): one pixel per froxel under a hard z-buffer, then a 3 × 3 crack fill.

A numpy oracle of the same rule (centroid → nearest pixel, nearest froxel first with the z-buffer key's depth
bits, ties to the lower froxel id; the mean colour of the froxel's rays; an empty pixel takes the front-most of
its set 3 × 3 neighbours) gives the images exactly for targets in the array plane; off the plane (the general
kernel's division) the positions are compared up to rounding. Plus a measured leave-one-out floor, time windows
of a video, and the shortcut kernel against the general one.
"""

from __future__ import annotations

import numpy as np
import pytest
from render_scenes import ground_truth, seen_by_capture
from test_render import novel_targets, planes_scene, planes_field, rotation, subframed_video
from test_render_floors import MARGIN_DB, _loo_field
from view_scenes import glossy_lightfield, glossy_mask

import froxwarp as fw
from froxwarp import metrics
from froxwarp.reduction import reduce
from froxwarp.rendering import FILLED, HOLE, SPLATTED, Renderer, homogeneous_projection

EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)


def _fields() -> dict[str, fw.FroxelField]:
    full = planes_field()
    return {"full": full, "mean-all": reduce(full, "mean-all"),
            "adaptive": reduce(full, "adaptive", classification=fw.classify(full))}


def _dot32(a: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``wp.dot`` of a float32 4-vector with the rows of ``h`` as the CPU kernel computes it: ``r = a0·h0``, then
    ``r = fma(a_i, h_i, r)`` (the compiler contracts ``r += a_i · h_i``; the product is exact in float64)."""
    r = (a[0] * h[:, 0]).astype(np.float32)
    for i in range(1, 4):
        r = (np.float64(a[i]) * h[:, i].astype(np.float64) + r.astype(np.float64)).astype(np.float32)
    return r


def points_oracle(field: fw.FroxelField, camera: fw.Camera, *, fill: bool = True, ranges=None):
    """(colour, depth, mask) of the points render, in numpy float32 as the kernels compute it, keys as they pack
    them (float32 inverse depth, two low bits dropped)."""
    g = field.grid
    k_ref = np.array([[g.fx_ref, 0, g.cx_ref], [0, g.fy_ref, g.cy_ref], [0, 0, 1]], np.float64)
    m = homogeneous_projection(k_ref, np.eye(3), np.array([g.x_ref, g.y_ref, 0.0]), camera).astype(np.float32)
    cen = field.numpy("centroid_ref").astype(np.float64)
    ids = np.arange(field.num_froxels) if ranges is None else np.concatenate([np.arange(b, e) for b, e in ranges])
    c32 = field.numpy("centroid_ref")[ids]
    h = np.c_[c32[:, 0], c32[:, 1], np.ones(ids.size, np.float32), c32[:, 2]].astype(np.float32)
    affine = bool(np.all(m[2] == np.array([0, 0, 1, 0], np.float32)))
    p = [_dot32(m[r], h) for r in range(3)]
    p2 = np.float32(1.0) if affine else p[2]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_p2 = np.float32(1.0) / p2
        inv = c32[:, 2] if affine else c32[:, 2] * inv_p2
        x, y = (p[0] * inv_p2 + np.float32(0.5)), (p[1] * inv_p2 + np.float32(0.5))
        px, py = np.floor(x), np.floor(y)
        drawn = (p2 > 0) & (inv <= np.float32(1e3)) & (px >= 0) & (px < camera.width) & (py >= 0) & (py < camera.height)
    bits = inv[drawn].astype(np.float32).view(np.uint32).astype(np.uint64)
    keys = (np.uint64(1 << 63) | (((np.uint64(0x7FFFFFFF) - bits) >> np.uint64(2)) << np.uint64(32))
            | ids[drawn].astype(np.uint64))
    zb = np.full(camera.height * camera.width, EMPTY, np.uint64)
    np.minimum.at(zb, (py[drawn] * camera.width + px[drawn]).astype(np.int64), keys)
    zb = zb.reshape(camera.height, camera.width)
    mask = np.where(zb != EMPTY, SPLATTED, HOLE).astype(np.uint8)
    if fill:
        padded = np.pad(zb, 1, constant_values=EMPTY)
        front = np.min([padded[1 + dy: 1 + dy + camera.height, 1 + dx: 1 + dx + camera.width]
                        for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
        filled = (zb == EMPTY) & (front != EMPTY)
        zb = np.where(filled, front, zb)
        mask[filled] = FILLED
    # colours: the froxel's rays' mean (float32 sum of the stored values, times 1/scale / count)
    off, col = field.numpy("offsets"), field.numpy("ray_color").astype(np.float32)
    counts = np.diff(off).astype(np.float32)
    sums = np.add.reduceat(col, off[:-1], axis=0).astype(np.float32) if field.num_froxels else col[:0]
    scale = np.float32(1.0 / field.color_scale)
    mean = sums * (scale / counts)[:, None] if counts.max(initial=1) > 1 else sums * scale
    covered = zb != EMPTY
    fid = (zb & np.uint64(0xFFFFFFFF)).astype(np.int64)
    color = np.zeros((camera.height, camera.width, 3), np.float32)
    color[covered] = mean[fid[covered]]
    back = np.uint32(0x7FFFFFFF) - (((zb >> np.uint64(32)) & np.uint64(0x1FFFFFFF)).astype(np.uint32) << 2 | 3)
    with np.errstate(divide="ignore"):
        depth = np.where(covered, np.float32(1.0) / back.view(np.float32), np.float32(np.inf)).astype(np.float32)
    return color, depth, mask


def assert_oracle(res, want):
    np.testing.assert_array_equal(res.mask, want[2])
    np.testing.assert_array_equal(res.color, want[0])
    np.testing.assert_array_equal(res.depth, want[1])


IN_PLANE = ["between two cameras", "between four cameras", "outside the array", "higher resolution",
            "longer focal length"]


@pytest.mark.parametrize("name", ["full", "mean-all", "adaptive"])
def test_points_render_equals_its_numpy_oracle_in_the_array_plane(name):
    cams = planes_scene()[0]
    field = _fields()[name]
    r = Renderer(field)
    targets = {"capture camera 5": cams[5], **{k: novel_targets(cams)[k] for k in IN_PLANE}}
    for label, camera in targets.items():
        res = r.render(camera, mode="points")
        assert res.info["mode"] == "points" and not res.info["own_rays"], label
        assert_oracle(res, points_oracle(field, camera))
        r.point_fill = False
        assert_oracle(r.render(camera, mode="points"), points_oracle(field, camera, fill=False))
        r.point_fill = True


def test_the_fill_closes_one_pixel_cracks_and_leaves_wide_holes():
    """A froxel grid sparser than the target (three target pixels a froxel) leaves holes the fill closes
    partly; pixels beyond one neighbour stay holes."""
    cams = planes_scene()[0]
    field = _fields()["mean-all"]
    target = novel_targets(cams)["between four cameras"].scaled(3.0)
    r = Renderer(field)
    assert_oracle(r.render(target, mode="points"), points_oracle(field, target))
    r.point_fill = False
    bare = r.render(target, mode="points").mask.copy()
    r.point_fill = True
    res = r.render(target, mode="points")
    assert (bare == HOLE).sum() > (res.mask == HOLE).sum() > 0
    assert np.array_equal(res.mask == FILLED, (bare == HOLE) & (res.mask != HOLE))


def test_the_affine_kernel_equals_the_general_one():
    cams = planes_scene()[0]
    for field in _fields().values():
        for camera in (cams[5], novel_targets(cams)["between four cameras"]):
            plain = Renderer(field)
            plain.fast_paths = False
            assert_oracle(Renderer(field).render(camera, mode="points"),
                          (lambda res: (res.color, res.depth, res.mask))(plain.render(camera, mode="points")))


@pytest.mark.parametrize("target", ["in front of the array", "rotated", "behind the array"])
def test_an_off_plane_target_projects_every_froxel_by_the_full_projection(target):
    """The general kernel (a division per froxel): the oracle's pixels up to float rounding (at most a few
    pixels differ), and the scene's ground truth on the pixels a capture camera saw (measured PSNR beside)."""
    cams, quads, lf = planes_scene()
    mid = (cams[5].position + cams[6].position + cams[9].position + cams[10].position) / 4
    camera = {"in front of the array": novel_targets(cams)["in front of the array"],
              "rotated": cams[5].with_(position=mid + [0.0, 0.0, 0.1], rotation=rotation(8.0, -5.0, 4.0)),
              "behind the array": cams[5].with_(position=mid + [0.01, 0.0, -0.3])}[target]
    field = _fields()["mean-all"]
    res = Renderer(field).render(camera, mode="points")
    want = points_oracle(field, camera)
    differ = np.any(res.color != want[0], axis=-1) | (res.mask != want[2])
    assert differ.mean() < 0.002, differ.sum()
    gt, _ = ground_truth(camera, quads)
    seen = seen_by_capture(camera, quads, lf)
    assert np.count_nonzero((res.mask == HOLE) & seen) <= 0.002 * seen.sum()
    measured = {"in front of the array": 21.81, "rotated": 23.44, "behind the array": 26.60}[target]
    assert metrics.psnr(gt, res.color, mask=seen) >= measured - MARGIN_DB


#: Leave-one-out PSNR (dB) of the points render, whole view / glossy surfaces, measured (CPU, branch points): the
#: full glossy field without camera 5 / 10 rendered at that camera. Froxel mode: 31.7 / 33.7 dB (test_render_floors):
#: the mean of all of a froxel's rays shows every camera's glint, and a point has no footprint to blend.
LOO_MEASURED = {5: (23.97, 22.51), 10: (23.58, 22.16)}


@pytest.mark.parametrize("camera", list(LOO_MEASURED))
def test_points_leave_one_out_meets_its_measured_floor(camera):
    cams, quads, lf = glossy_lightfield()
    field = _loo_field("cpu", camera, False)
    res = Renderer(field).render(cams[camera], mode="points", own_rays=False)
    assert res.info["capture_camera"] == -1 and res.num_holes == 0
    gt = lf.color_float(0, camera)
    got = (metrics.psnr(gt, res.color), metrics.psnr(gt, res.color, mask=glossy_mask(cams[camera], quads)))
    want = LOO_MEASURED[camera]
    assert got[0] >= want[0] - MARGIN_DB and got[1] >= want[1] - MARGIN_DB, (got, want)


def test_points_draw_the_time_window_of_a_video():
    """Each window's froxels only (hold False / True), and ``hold="latest"``: the slice where it drew a froxel, the
    held window elsewhere (its holes and its filled pixels)."""
    lf = subframed_video()
    field = fw.froxelize(lf, device="cpu")
    r = Renderer(field)
    for time in (0.0, 0.5, 1.2, 2.5):
        for k in (0, 3):
            camera = lf.cameras[k]
            for hold in (False, True):
                want = points_oracle(field, camera, ranges=r.froxel_ranges(r.time_window(time, hold)))
                assert_oracle(r.render(camera, time=time, hold=hold, mode="points"), want)
            latest = r.render(camera, time=time, mode="points")
            fresh = points_oracle(field, camera, ranges=r.froxel_ranges(r.time_window(time, False)))
            held = points_oracle(field, camera, ranges=r.froxel_ranges(r.time_window(time, True)))
            use = (fresh[2] == SPLATTED)[..., None]  # a filled pixel of the slice is a guess: the held one shows
            np.testing.assert_array_equal(latest.color, np.where(use, fresh[0], held[0]))


def test_points_mode_is_validated_and_listed():
    from froxwarp.rendering import MODES

    assert "points" in MODES
    with pytest.raises(ValueError, match="points"):
        Renderer(planes_field()).render(planes_scene()[0][5], mode="point")
