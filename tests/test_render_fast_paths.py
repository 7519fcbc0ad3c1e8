"""The render's shortcuts give the images of the plain path, bit for bit (``Renderer.fast_paths``), and its reused
buffers never leak one render into another: output images handed to a caller stay theirs, the soft blend's sums
start at zero on every render (cleared by the resolve that reads them, or by a clearing pass after a render that
did not finish)."""

import numpy as np
import pytest
from render_scenes import lightfield_of, layered_planes, small_array
from test_render import novel_targets, planes_field, planes_scene, rotation, subframed_video

import froxwarp as fw
from froxwarp.raster import RasterOptions
from froxwarp.reduction import reduce
from froxwarp.rendering import Renderer

OPTIONS = [{}, {"mode": "froxels"}, {"mode": "froxels", "soft_depth": None}, {"soft_depth": None, "own_rays": False},
           {"anchor": "cell", "blend": 2}]


def assert_same_image(a, b):
    np.testing.assert_array_equal(a.color, b.color)
    np.testing.assert_array_equal(a.depth, b.depth)
    np.testing.assert_array_equal(a.mask, b.mask)


def plain(field):
    r = Renderer(field)
    r.fast_paths = False
    return r


def fields():
    full = planes_field()
    cls = fw.classify(full)
    return {"full": full, "mean-all": reduce(full, "mean-all"),
            "median-lambertian": reduce(full, "median-lambertian", classification=cls),
            "adaptive": reduce(full, "adaptive", classification=cls)}


@pytest.mark.parametrize("name", ["full", "mean-all", "median-lambertian", "adaptive"])
def test_fast_paths_give_the_images_of_the_plain_path(name):
    """One renderer drawing every target in turn (its caches and buffers carried from view to view) against a
    fresh plain renderer per view."""
    cams = planes_scene()[0]
    field = fields()[name]
    fast = Renderer(field)
    targets = [cams[0], cams[5], *novel_targets(cams).values()]
    for options in OPTIONS:
        for camera in targets:
            assert_same_image(fast.render(camera, **options), plain(field).render(camera, **options))


def test_own_rays_cover_a_full_fields_original_view_and_nothing_else_is_drawn():
    cams = planes_scene()[0]
    full, reduced = planes_field(), fields()["median-lambertian"]
    r = Renderer(full)
    res = r.render(cams[5], time_stages=True)
    assert res.info["own_rays_cover"] and res.timings["splat"] < 1e-3
    assert_same_image(res, plain(full).render(cams[5]))
    np.testing.assert_array_equal(res.color_uint8(), planes_scene()[2].color[0, 5])
    assert not Renderer(reduced).render(cams[5]).info["own_rays_cover"]  # its lambertian froxels hold no own rays
    assert not r.render(novel_targets(cams)["between two cameras"]).info["own_rays_cover"]


def test_own_rays_first_in_a_time_window_of_a_video():
    lf = subframed_video()
    field = fw.froxelize(lf, device="cpu")
    fast, slow = Renderer(field), plain(field)
    for time in (0.0, 0.5, 1.2, 1.6, 2.5):
        for k in range(len(lf.cameras)):
            for hold in ("latest", True, False):
                assert_same_image(fast.render(lf.cameras[k], time=time, hold=hold),
                                  slow.render(lf.cameras[k], time=time, hold=hold))


def test_own_rays_that_miss_one_pixel_leave_it_to_the_splats():
    """Two frames: the camera has rays enough for its view, but the rendered frame misses one pixel (invalid
    depth there): the splats must still be drawn."""
    cams = small_array(2, 2, width=32, height=24, fx=30.0)
    one = lightfield_of(cams, layered_planes())
    color = np.concatenate([one.color, one.color])
    depth = np.concatenate([one.depth, one.depth])
    depth[1, 3, 10, 12] = np.nan
    field = fw.froxelize(fw.LightField(cams, color, depth, frame_rate=24.0), device="cpu")
    res = Renderer(field).render(cams[3], time=1.0, hold=False)
    assert not res.info["own_rays_cover"] and res.mask[10, 12] == 1
    assert_same_image(res, plain(field).render(cams[3], time=1.0, hold=False))


def test_a_held_result_keeps_its_pixels_and_a_dropped_one_is_reused():
    cams = planes_scene()[0]
    r = Renderer(planes_field())
    a = r.render(cams[5])
    a_color = a.color.copy()
    view = r.render(cams[6]).color  # a numpy view holds its render's arrays too
    view_copy = view.copy()
    b = r.render(novel_targets(cams)["between four cameras"])
    np.testing.assert_array_equal(a.color, a_color)
    np.testing.assert_array_equal(view, view_copy)
    assert len({a.color_array.ptr, b.color_array.ptr, view.ctypes.data}) == 3
    ptr = b.color_array.ptr
    del b
    c = r.render(cams[10])
    assert c.color_array.ptr == ptr  # the dropped set came back
    assert_same_image(c, Renderer(planes_field()).render(cams[10]))


def test_soft_sums_start_at_zero_on_every_render():
    cams = planes_scene()[0]
    target = novel_targets(cams)["rotated"]
    r = Renderer(planes_field())
    first = r.render(target)
    for options in ({}, {"soft_depth": None}, {"mode": "froxels"}, {}):  # soft after hard after soft
        r.render(cams[3], **options)
    assert_same_image(r.render(target), first)
    r.buffers.accum.fill_(7)  # a soft pass whose resolve never ran (an error in between)
    r.buffers.accum_dirty = True
    assert_same_image(r.render(target), first)
    # without a margin ring (and with a wider tent) the blend reaches pixels no footprint covers: never summed
    for raster in (RasterOptions(footprint_margin=0.0), RasterOptions(footprint_margin=0.0, filter_scale=3.0)):
        wide = plain(planes_field()).render(target, raster=raster)
        away = target.with_(rotation=rotation(30.0, 0.0, 0.0))  # half its view sees nothing: pixels stay empty
        for camera in (cams[3], away):
            r.render(camera, raster=raster)
        assert_same_image(r.render(target, raster=raster), wide)


def test_a_target_outside_the_image_plane_band_and_at_the_borders():
    """Splats that miss the image (the early out) and footprints cut by the border, affine and projective."""
    cams = small_array(3, 3, width=40, height=30, fx=40.0)
    lf = lightfield_of(cams, layered_planes())
    field = fw.froxelize(lf, device="cpu")
    fast, slow = Renderer(field), plain(field)
    for pos in ([0.6, 0.0, 0.0], [0.0, -0.5, 0.0], [0.3, 0.2, 0.4], [-0.2, 0.1, -0.3]):
        camera = cams[4].with_(position=pos)
        for options in OPTIONS:
            assert_same_image(fast.render(camera, **options), slow.render(camera, **options))


def test_grouped_kernels_with_more_than_64_cameras():
    """The camera-group kernels of targets in the array plane (kernels/splat_groups.py) on a 9 × 9 array: both halves
    of the camera masks, froxels of few groups (ranked one by one) and of many (cameras walked in rank order), own
    rays in ray mode, froxel and ray mode, hard and soft; and a field whose multi-ray froxels hold synthetic rays
    (adaptive) keeps the general kernel."""
    cams = small_array(9, 9, width=24, height=18, fx=24.0)
    full = fw.froxelize(lightfield_of(cams, layered_planes()), device="cpu")
    fast, slow = Renderer(full), plain(full)
    mid = (cams[40].position + cams[41].position + cams[49].position + cams[50].position) / 4
    targets = [cams[70], cams[40].with_(position=mid), cams[13].with_(position=(cams[13].position + cams[14].position) / 2),
               cams[40].with_(position=mid, fx=40.0, fy=40.0)]
    for options in (*OPTIONS, {"mode": "froxels", "blend": 1}, {"mode": "froxels", "soft_depth": None, "blend": 3}):
        for camera in targets:
            assert_same_image(fast.render(camera, **options), slow.render(camera, **options))
    assert isinstance(fast.tables.camera_groups(), tuple)  # the grouped kernels drew these views
    counts = np.diff(fast.tables.camera_groups()[0].numpy())
    assert counts.max() > 64 and counts.min() < 9  # masks' upper half; both ranking branches (n² ≤ 5 · 81 or not)
    adaptive = reduce(full, "adaptive", classification=fw.classify(full))
    r = Renderer(adaptive)
    for camera in targets[1:3]:
        assert_same_image(r.render(camera), plain(adaptive).render(camera))


def test_lean_one_ray_kernels_carry_ray_ids_only_without_multi_ray_froxels():
    """Froxel mode's one-ray z-buffer kernel keys splats by ray index (and stores no colour) only when no multi-ray
    froxel is drawn; a field of both kinds keeps render slots. Both give the plain path's images."""
    cams = planes_scene()[0]
    full, one = planes_field(), fields()["mean-all"]
    assert Renderer(one).tables.froxel_lists[0][0].size == 0 and Renderer(full).tables.froxel_lists[1][0].size > 0
    target = novel_targets(cams)["between two cameras"]
    for field in (one, full):
        for options in ({"mode": "froxels", "soft_depth": None}, {"mode": "froxels"}):
            assert_same_image(Renderer(field).render(target, **options), plain(field).render(target, **options))


def test_render_kernels_compile_for_cuda(tmp_path):
    """The lean, grouped and points kernels (vector int64 atomics, bit counts, uint64 atomic_min) compile for CUDA
    (sm_90) with NVRTC, so a GPU run is not the first place a codegen error shows; skipped where this Warp cannot
    compile CUDA."""
    import warp as wp

    from froxwarp.kernels import splat, splat_fast, splat_groups, splat_points, splat_resolve

    cams = planes_scene()[0]
    r = Renderer(planes_field())  # makes the kernels' overloads for the field's colour type
    r.render(novel_targets(cams)["between two cameras"])
    r.render(novel_targets(cams)["between two cameras"], mode="points")
    try:
        for module in (splat_fast, splat_groups, splat_resolve, splat, splat_points):
            wp.compile_aot_module(module, arch=90, module_dir=tmp_path)
    except RuntimeError as exc:
        if "NVRTC" in str(exc) or "CUDA" in str(exc):
            pytest.skip(f"this Warp cannot compile CUDA here: {exc}")
        raise
    assert len(list(tmp_path.glob("*.cubin"))) + len(list(tmp_path.glob("*.ptx"))) >= 5


@pytest.mark.parametrize("options", [{}, {"own_rays": False}])
def test_original_views_of_a_reduced_field_in_ray_mode(options):
    """Every original view of the median-lambertian field in ray mode (the paper's anchor render, soft depth test):
    the lean kernels of synthetic one-ray froxels for affine views (kernels/splat_fast.py), and the grouped ray-mode
    kernel's shortcut past its ranking and fallback layer where a froxel holds the target camera (here some of its
    multi-ray froxels hold it and some do not: both ways are drawn)."""
    cams = planes_scene()[0]
    field = fields()["median-lambertian"]
    counts, ray_camera = field.numpy("counts"), field.numpy("ray_camera")
    froxel_of_ray = np.repeat(np.arange(counts.size), counts)
    multi = counts > 1
    assert np.count_nonzero(ray_camera[field.numpy("offsets")[np.flatnonzero(counts == 1)]] < 0) > 0
    fast, slow = Renderer(field), plain(field)
    for k in range(len(cams)):
        holding = np.unique(froxel_of_ray[(ray_camera == k) & multi[froxel_of_ray]])
        assert 0 < holding.size < np.count_nonzero(multi)
        assert_same_image(fast.render(cams[k], **options), slow.render(cams[k], **options))
