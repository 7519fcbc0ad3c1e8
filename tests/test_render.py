"""View synthesis by splatting: exact original views, hole-free novel views, time slices, CPU = CUDA."""

import functools

import numpy as np
import pytest
from devices import DEVICES, each_device, needs_cpu_and_cuda
from render_scenes import (
    Quad,
    ground_truth,
    layered_planes,
    lightfield_of,
    ray_cast,
    seen_by_capture,
    single_plane,
    small_array,
)

import froxwarp as fw
from froxwarp import metrics
from froxwarp.dibr import DibrRenderer, dibr, view_weights
from froxwarp.raster import RasterOptions
from froxwarp.reduction import reduce
from froxwarp.rendering import FILLED, HOLE, SPLATTED, Renderer, render, render_views, to_lightfield


def rotation(yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """Camera-to-world rotation: yaw about +y, then pitch about +x, then roll about +z (OpenCV axes)."""
    a, b, c = np.radians([yaw_deg, pitch_deg, roll_deg])
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return ry @ rx @ rz


@functools.lru_cache(maxsize=None)
def planes_scene():
    cams = small_array()
    quads = layered_planes()
    lf = lightfield_of(cams, quads)
    return cams, quads, lf


@functools.lru_cache(maxsize=None)
def planes_field(device="cpu"):
    return fw.froxelize(planes_scene()[2], device=device)


def novel_targets(cams):
    c5 = cams[5]
    mid = (cams[5].position + cams[6].position + cams[9].position + cams[10].position) / 4
    return {
        "between four cameras": c5.with_(position=mid),
        "between two cameras": c5.with_(position=(cams[5].position + cams[6].position) / 2),
        "in front of the array": c5.with_(position=mid + [0.0, 0.0, 0.3]),
        "outside the array": c5.with_(position=[0.12, 0.1, 0.0]),
        "higher resolution": c5.with_(position=mid).scaled(2.0),
        "longer focal length": c5.with_(position=mid, fx=120.0, fy=120.0),
        "rotated": c5.with_(position=mid + [0.01, -0.01, 0.0], rotation=rotation(6.0, -4.0, 3.0)),
    }


# -- original views ---------------------------------------------------------------------------------
@each_device
@pytest.mark.parametrize("options", [{}, {"own_rays": False}, {"own_rays": False, "mode": "froxels",
                                                                  "soft_depth": None}])
def test_fronto_parallel_plane_renders_exactly_at_an_original_camera(device, options):
    cams = small_array(width=64, height=48, fx=60.0)
    lf = lightfield_of(cams, single_plane(2.0))
    field = fw.froxelize(lf, device=device)
    renderer = Renderer(field)
    for k in (0, 5, 15):
        res = renderer.render(cams[k], **options)
        assert res.num_holes == 0
        assert np.all(res.mask == SPLATTED)
        np.testing.assert_allclose(res.color, lf.color_float(0, k), atol=1e-6, err_msg=f"camera {k}")
        np.testing.assert_allclose(res.depth, lf.depth[0, k], rtol=1e-5, err_msg=f"camera {k}")
        assert res.info["capture_camera"] == k


def test_two_plane_back_transform_is_lossless():
    """to_lightfield: every valid ray returns to its own pixel with its own colour and depth."""
    cams, quads, lf = planes_scene()
    depth = lf.depth.copy()
    depth[0, 3, 10:14, 20:30] = np.nan  # a few invalid rays: not reconstructed from themselves
    lf_bad = fw.LightField(cams, lf.color, depth)
    field = fw.froxelize(lf_bad, device="cpu")
    back = to_lightfield(field)
    valid = lf_bad.depth > 0
    assert back.color.dtype == np.uint8
    np.testing.assert_array_equal(back.color[valid], lf_bad.color[valid])
    np.testing.assert_array_equal(back.depth[valid], lf_bad.depth[valid])


@pytest.fixture(scope="module")
def classroom():
    scenes = pytest.importorskip("froxwarp.scenes")
    return scenes.render_classroom(rows=4, cols=4, width=192, height=120).lightfield


def test_classroom_full_field_reproduces_every_original_view(classroom):
    field = fw.froxelize(classroom, device="cpu")
    results = render_views(field)
    scores = [metrics.ssim(classroom.color_float(0, k), r.color) for k, r in enumerate(results)]
    assert np.mean(scores) >= 0.995 and np.min(scores) >= 0.99, scores
    # without the own-ray priority, every froxel is splatted from its rays' scene points
    plain = [metrics.ssim(classroom.color_float(0, k), renderer_color)
             for k, renderer_color in ((k, render(field, classroom.cameras[k], own_rays=False).color)
                                       for k in (0, 5))]
    assert min(plain) > 0.9, plain


def test_reduced_fields_render_their_single_colours(classroom):
    field = fw.froxelize(classroom, device="cpu")
    red = reduce(field, "mean-all")
    res = render(red, classroom.cameras[5])
    assert res.num_holes == 0
    s = metrics.ssim(classroom.color_float(0, 5), res.color)
    assert 0.85 < s < 1.0  # one colour per froxel loses the view dependence and some detail


@pytest.mark.parametrize("plane_depth", [1.3, 2.0, 3.7])
def test_reduced_froxels_land_on_the_pixels_their_rays_came_from(plane_depth):
    """Half-pixel convention: at an original camera, a one-colour froxel's cell centre (at its depth)
    lands on the very pixel whose ray it holds, so a fronto-parallel plane shows, at every pixel, the
    single colour of that pixel's froxel."""
    cams = small_array(width=48, height=32, fx=40.0)
    lf = lightfield_of(cams, single_plane(plane_depth))
    field = fw.froxelize(lf, device="cpu")
    red = reduce(field, "mean-all")
    ray_froxel = field.ray_froxel()
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    summary = red.numpy("ray_color")[red.numpy("offsets")[:-1]].astype(np.float32) / 255.0
    for k in (0, 6, 15):
        expected = np.zeros((32, 48, 3), np.float32)
        sel = cam == k
        expected[pix[sel, 1], pix[sel, 0]] = summary[ray_froxel[sel]]
        res = render(red, cams[k], mode="froxels", soft_depth=None, anchor="cell")
        assert res.num_holes == 0
        np.testing.assert_allclose(res.color, expected, atol=1e-6, err_msg=f"camera {k}")
        smooth = render(red, cams[k])  # default: centroid anchor, soft depth test
        assert smooth.num_holes == 0
        assert metrics.psnr(expected, smooth.color) > 25


def test_mixed_reduced_field_keeps_real_rays():
    cams, quads, lf = planes_scene()
    field = planes_field()
    red = reduce(field, "median-lambertian")
    assert 0 < red.num_rays < field.num_rays
    res = render(red, cams[6])
    assert res.num_holes == 0
    assert metrics.psnr(lf.color_float(0, 6), res.color) > 30


# -- novel views ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(novel_targets(small_array())))
def test_novel_views_have_no_holes_on_surfaces_some_camera_saw(name):
    cams, quads, lf = planes_scene()
    target = novel_targets(cams)[name]
    res = render(planes_field(), target)
    seen = seen_by_capture(target, quads, lf)
    holes_on_seen = int(np.count_nonzero((res.mask == HOLE) & seen))
    assert holes_on_seen == 0, f"{holes_on_seen} holes on surfaces seen by the capture"
    gt, gt_depth = ground_truth(target, quads)
    assert metrics.psnr(gt, res.color, mask=seen) > 22.0
    # depth is planar along the target's axis
    finite = seen & np.isfinite(gt_depth) & (res.mask == SPLATTED)
    rel = np.abs(res.depth[finite] - gt_depth[finite]) / gt_depth[finite]
    assert np.median(rel) < 0.01


def test_leave_one_out_beats_dibr_on_the_same_view():
    """Where no neighbour view is occluded both use the same samples (equal up to float rounding); where
    the nearest views miss a surface, the froxels still hold it from farther cameras."""
    cams, quads, lf = planes_scene()
    dib = DibrRenderer(lf, device="cpu")
    ours, base = [], []
    for k in (0, 5, 12):
        field = fw.froxelize(lf.without_camera(k), device="cpu")
        ours.append(metrics.psnr(lf.color_float(0, k), render(field, cams[k]).color))
        base.append(metrics.psnr(lf.color_float(0, k), dib.render(cams[k], exclude=[k]).color))
    assert all(a >= b - 0.01 for a, b in zip(ours, base)), (ours, base)


def fence_scene(cams, target: int) -> list[Quad]:
    """A wall behind a lattice of thin bars whose gaps, seen from camera ``target``, are exactly hidden
    from its four neighbours (each neighbour looks through a shift of half the lattice period) but
    visible from cameras two steps away."""
    spacing = float(cams.spacing[0])
    z_wall, z_bars = 3.0, 1.0
    period = 2 * spacing * (z_wall - z_bars) / z_wall
    c = cams.positions[target]
    quads = [Quad((-3, -2, z_wall), (6, 0, 0), (0, 4, 0), seed=1, frequency=2.5)]
    for n in range(-8, 9):
        x0 = c[0] * (z_wall - z_bars) / z_wall + n * period + period / 4
        y0 = c[1] * (z_wall - z_bars) / z_wall + n * period + period / 4
        quads.append(Quad((x0, -0.5, z_bars), (period / 2, 0, 0), (0, 1.0, 0), seed=20 + n % 3, frequency=0.0))
        quads.append(Quad((-0.6, y0, z_bars - 0.001), (1.2, 0, 0), (0, period / 2, 0), seed=30 + n % 3,
                          frequency=0.0))
    return quads


def test_leave_one_out_sees_what_the_nearest_views_miss():
    cams = small_array()
    k = 5
    lf = lightfield_of(cams, fence_scene(cams, k))
    field = fw.froxelize(lf.without_camera(k), device="cpu")
    ours = render(field, cams[k])
    base = dibr(lf, cams[k], exclude=[k], device="cpu")
    gt = lf.color_float(0, k)
    assert ours.num_holes == 0 < base.num_holes
    assert metrics.psnr(gt, ours.color) > metrics.psnr(gt, base.color) + 2.0


def test_hole_filling_marks_filled_pixels():
    cams, quads, lf = planes_scene()
    target = cams[5].with_(position=[0.14, 0.1, -0.2])
    plain = render(planes_field(), target)
    filled = render(planes_field(), target, raster=RasterOptions(fill_holes=True, hole_radius=24))
    assert plain.num_holes > 0 and not np.any(plain.mask == FILLED)
    assert np.any(filled.mask == FILLED)
    assert filled.num_holes < plain.num_holes
    kept = plain.mask == SPLATTED
    np.testing.assert_array_equal(filled.color[kept], plain.color[kept])
    assert np.all(np.isfinite(filled.color))


def test_soft_depth_test_and_froxel_mode_are_hole_free_between_cameras():
    cams, quads, lf = planes_scene()
    target = novel_targets(cams)["between four cameras"]
    seen = seen_by_capture(target, quads, lf)
    gt, _ = ground_truth(target, quads)
    for options in ({"mode": "froxels", "soft_depth": None}, {"mode": "froxels", "soft_depth": 2.0},
                    {"mode": "rays", "soft_depth": 1.0}, {"blend": 1}, {"blend": 2}):
        res = render(planes_field(), target, **options)
        assert np.count_nonzero((res.mask == HOLE) & seen) == 0, options
        assert metrics.psnr(gt, res.color, mask=seen) > 22.0, options


def test_render_is_deterministic_and_buffers_are_reused():
    cams, quads, lf = planes_scene()
    renderer = Renderer(planes_field())
    target = novel_targets(cams)["rotated"]
    a = renderer.render(target)
    renderer.render(cams[3])  # other size of work in between
    b = renderer.render(target)
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.mask, b.mask)


def test_stage_timings_are_reported():
    cams, _, _ = planes_scene()
    res = render(planes_field(), cams[0], time_stages=True, soft_depth=2.0, raster=RasterOptions(fill_holes=True))
    assert {"select", "clear", "splat", "soft", "resolve", "holes", "total"} <= set(res.timings)
    assert res.timings["total"] >= res.timings["splat"] >= 0


def test_background_froxels_project_as_directions():
    """Rays that hit nothing (depth inf) render as background at any translation, never as inf/NaN."""
    cams = small_array(width=48, height=32, fx=40.0)
    lf = lightfield_of(cams, [])  # background only
    field = fw.froxelize(lf, device="cpu")
    for target in (cams[0].with_(position=[0.3, -0.2, 0.5]), cams[0].with_(position=[0.0, 0.0, -1.0])):
        res = render(field, target)
        assert np.all(np.isfinite(res.color))
        assert np.all(np.isinf(res.depth[res.mask != HOLE]))
        gt, _ = ground_truth(target, [])
        covered = res.mask != HOLE
        assert covered.mean() > 0.9
        assert np.abs(res.color[covered] - gt[covered]).max() < 0.02


def test_render_options_are_checked():
    cams, _, _ = planes_scene()
    field = planes_field()
    with pytest.raises(ValueError, match="blend"):
        render(field, cams[0], blend=5)
    with pytest.raises(ValueError, match="mode"):
        render(field, cams[0], mode="voxels")
    with pytest.raises(ValueError, match="anchor"):
        render(field, cams[0], anchor="corner")
    with pytest.raises(TypeError):
        render(field, "camera 0")


# -- time (5D) --------------------------------------------------------------------------------------
def moving_board(frame: int, col_offset: float) -> list[Quad]:
    """A wall and a board sliding right by 0.1 m per frame; ``col_offset`` in frames."""
    x = -0.3 + 0.1 * (frame + col_offset)
    return [Quad((-3.0, -2.0, 3.0), (6.0, 0.0, 0.0), (0.0, 4.0, 0.0), seed=1, frequency=2.0),
            Quad((x, -0.2, 1.5), (0.3, 0.0, 0.0), (0.0, 0.4, 0.0), seed=frame + 7, frequency=6.0)]


@functools.lru_cache(maxsize=None)
def subframed_video():
    cams = small_array(2, 2, width=48, height=32, fx=40.0).subframe_columns()  # columns at 0 and 1/2 frame
    colors, depths = [], []
    for frame in range(3):
        cc, dd = [], []
        for cam in cams:
            col, dep, _ = ray_cast(cam, moving_board(frame, cam.trigger_offset))
            cc.append(np.clip(np.rint(col * 255), 0, 255).astype(np.uint8))
            dd.append(dep)
        colors.append(np.stack(cc))
        depths.append(np.stack(dd))
    return fw.LightField(cams, np.stack(colors), np.stack(depths), frame_rate=24.0)


def test_time_windows_select_the_latest_capture_of_every_camera_group():
    lf = subframed_video()
    field = fw.froxelize(lf, device="cpu")
    r = Renderer(field)
    assert field.grid.time_subdivisions == 2
    assert r.time_window(None) == (0, 1)
    assert r.time_window(0.0, hold=False) == (0, 0)
    assert r.time_window(1.6) == (2, 3)  # t = floor(3.2) = 3: column 1 at 1.5, column 0 at 1.0
    assert r.time_window(1.2) == (1, 2)  # t = 2: column 0 at 1.0, column 1 held from 0.5
    assert r.time_window(99.0) == (4, 5)  # clamped to the recording
    t = field.ijkt()[3]
    b, e = r.froxel_range((2, 3))
    assert np.all((t[b:e] >= 2) & (t[b:e] <= 3)) and np.count_nonzero((t >= 2) & (t <= 3)) == e - b


def test_video_views_render_exactly_at_their_capture_times():
    lf = subframed_video()
    field = fw.froxelize(lf, device="cpu")
    back = to_lightfield(field)
    np.testing.assert_array_equal(back.color, lf.color)
    # hold=False at a column-1 sub-frame shows only froxels of that sub-frame
    r = Renderer(field)
    res = r.render(lf.cameras[1], time=1.5, hold=False)
    assert res.info["time_window"] == (3, 3)
    np.testing.assert_array_equal(res.color_uint8(), lf.color[1, 1])


# -- DIBR baseline ----------------------------------------------------------------------------------
def test_dibr_at_a_capture_camera_returns_its_view():
    cams, quads, lf = planes_scene()
    res = dibr(lf, cams[6], device="cpu")
    assert res.info["views"] == (6,)
    np.testing.assert_allclose(res.color, lf.color_float(0, 6), atol=1e-6)
    idx, w = view_weights(np.array([0.1, 0.05, 0.2, 0.05, 0.3]), 2)
    assert list(idx) == [1, 3] and np.allclose(w, [0.5, 0.5])


# -- devices ----------------------------------------------------------------------------------------
def assert_images_agree(a, b, *, max_fraction=1e-3, atol=1e-4):
    """CPU and CUDA round floats differently (fused multiply-adds): a splat edge that falls within an ulp
    of a pixel centre may flip. Require all but ``max_fraction`` of the pixels to agree to ``atol``."""
    same_mask = a.mask == b.mask
    close = same_mask & np.all(np.abs(a.color - b.color) <= atol, axis=-1)
    fa, fb = np.isfinite(a.depth), np.isfinite(b.depth)
    both = fa & fb
    depth_close = np.ones(a.depth.shape, bool)
    depth_close[both] = np.abs(a.depth[both] - b.depth[both]) <= 1e-4 * np.abs(a.depth[both])
    close &= (fa == fb) & depth_close
    assert 1.0 - close.mean() <= max_fraction, f"{np.count_nonzero(~close)} of {close.size} pixels differ"


@needs_cpu_and_cuda
def test_cpu_and_cuda_images_agree():
    cams, quads, lf = planes_scene()
    cpu, gpu = planes_field("cpu"), planes_field("cuda:0")
    for target in list(novel_targets(cams).values()) + [cams[5]]:
        for options in ({}, {"raster": RasterOptions(fill_holes=True)}):
            assert_images_agree(render(cpu, target, **options), render(gpu, target, **options))
        # hard z-buffer: neighbouring froxels of one surface tie in depth to an ulp, so rounding picks the
        # winner of a few pixels differently (measured on an H100: at most 12 of 6144 pixels)
        options = {"mode": "froxels", "soft_depth": None}
        assert_images_agree(render(cpu, target, **options), render(gpu, target, **options), max_fraction=5e-3)
    red_cpu, red_gpu = reduce(cpu, "mean-all"), reduce(gpu, "mean-all")
    assert_images_agree(render(red_cpu, cams[6]), render(red_gpu, cams[6]))
    target = novel_targets(cams)["between four cameras"]
    assert_images_agree(dibr(lf, target, device="cpu"), dibr(lf, target, device="cuda:0"))


@each_device
def test_render_runs_on_every_device(device):
    cams, quads, lf = planes_scene()
    field = planes_field(device)
    res = render(field, novel_targets(cams)["between two cameras"])
    assert res.info["device"] == str(field.device)
    assert res.num_holes == 0


def test_devices_listed():
    assert "cpu" in DEVICES
