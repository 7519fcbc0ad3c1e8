"""Tests of the pyrender scene fixtures (froxwarp.scenes): determinism, depth vs a ray-cast oracle,
cross-view consistency, MSAA, the animated variant, sensor noise, the cache and occluders.

Small sizes (4×4 cameras at 96×64 px) keep a cold run short; renders are cached on disk
(``$FROXWARP_CACHE`` or ``~/.cache/froxwarp/scenes``), so reruns are fast.
"""

import time

import numpy as np
import pytest

from froxwarp.cameras import Camera
from froxwarp.scenes import (  # first: sets the headless EGL defaults before pyrender is imported
    MATERIAL_KINDS,
    RaycastOracle,
    SceneMeshes,
    ViewRenderer,
    cache_dir,
    classroom_scene,
    default_camera_array,
    msaa_disabled,
    oracle_depth,
    render_classroom,
    render_classroom_video,
    render_scene,
)
from froxwarp.scenes._geometry import box
from froxwarp.scenes._render import _reduce_supersampled

import pyrender  # noqa: E402, I001  (after froxwarp.scenes)

W, H = 96, 64


@pytest.fixture(scope="module")
def still():
    """The 4×4 classroom at 96×64 (cached on disk)."""
    return render_classroom(rows=4, cols=4, width=W, height=H, progress=False)


@pytest.fixture(scope="module")
def videos():
    """Synchronous and column-sub-framed 2×2 videos of 3 frames at 96×64 (cached on disk)."""
    kwargs = dict(frames=3, frame_rate=24.0, rows=2, cols=2, width=W, height=H, progress=False)
    return render_classroom_video(**kwargs), render_classroom_video(trigger_offsets="columns", **kwargs)


# -- basic structure ---------------------------------------------------------------------------------
def test_light_field_layout_and_materials(still):
    lf = still.lightfield
    assert lf.color.shape == (1, 16, H, W, 3) and lf.color.dtype == np.uint8
    assert lf.depth.shape == (1, 16, H, W) and lf.depth.dtype == np.float32
    assert still.material_ids.shape == (1, 16, H, W) and still.material_ids.dtype == np.uint16
    assert lf.num_invalid_rays == 0
    assert lf.cameras == default_camera_array(4, 4, width=W, height=H)
    assert still.materials[0].kind == "background"
    # Every material kind is present in the pixels, background pixels are exactly the inf-depth ones.
    for kind in MATERIAL_KINDS:
        assert still.kind_mask(kind).sum() > 0, kind
    np.testing.assert_array_equal(still.material_ids == 0, np.isinf(lf.depth))
    finite = lf.depth[np.isfinite(lf.depth)]
    assert 0.8 < finite.min() and finite.max() < 6.2  # near occluders at ~0.9 m, back wall at 6 m


def test_default_camera_array_fov():
    cams = default_camera_array(4, 4, width=1920, height=1200)
    assert cams.fx[0] == pytest.approx(960.0 / np.tan(np.radians(30.0)))
    assert cams.baseline == pytest.approx(0.21)
    assert cams.cx[0] == pytest.approx(959.5) and cams.cy[0] == pytest.approx(599.5)


# -- determinism ---------------------------------------------------------------------------------------
def test_render_is_deterministic_and_seed_changes_texture():
    kwargs = dict(rows=2, cols=2, width=64, height=40, cache=False, progress=False)
    a = render_classroom(**kwargs)
    b = render_classroom(**kwargs)
    np.testing.assert_array_equal(a.lightfield.color, b.lightfield.color)
    np.testing.assert_array_equal(a.lightfield.depth, b.lightfield.depth)
    np.testing.assert_array_equal(a.material_ids, b.material_ids)
    c = render_classroom(seed=1, **kwargs)
    np.testing.assert_array_equal(a.lightfield.depth, c.lightfield.depth)  # same geometry
    diffuse = a.kind_mask("diffuse")
    changed = np.any(a.lightfield.color != c.lightfield.color, axis=-1)
    assert changed[diffuse].mean() > 0.5


# -- depth vs the ray-cast oracle ------------------------------------------------------------------------
def test_depth_matches_raycast_oracle(still):
    lf = still.lightfield
    oracle = RaycastOracle(still.meshes())
    n_pixels = n_both = n_close = n_mask_diff = n_mask_diff_off_edge = n_ids_equal = 0
    for k, cam in enumerate(lf.cameras):
        ref, ref_ids = oracle.raycast(cam)
        got = lf.depth[0, k]
        both = np.isfinite(ref) & np.isfinite(got)
        rel = np.abs(got[both] - ref[both]) / ref[both]
        n_pixels += got.size
        n_both += both.sum()
        n_close += (rel <= 1e-3).sum()
        n_ids_equal += (ref_ids == still.material_ids[0, k]).sum()
        # Background masks may differ only at silhouettes: a pixel next to a mask edge of the oracle.
        bg_ref = np.isinf(ref)
        diff = bg_ref != np.isinf(got)
        pad = np.pad(bg_ref, 1, mode="edge")
        near_edge = np.zeros_like(bg_ref)
        for dv in (-1, 0, 1):
            for du in (-1, 0, 1):
                near_edge |= pad[1 + dv : 1 + dv + H, 1 + du : 1 + du + W] != bg_ref
        n_mask_diff += diff.sum()
        n_mask_diff_off_edge += (diff & ~near_edge).sum()
    assert n_close >= 0.99 * n_both
    assert n_mask_diff <= 1e-3 * n_pixels
    assert n_mask_diff_off_edge == 0
    assert n_ids_equal >= 0.99 * n_pixels
    assert np.isinf(lf.depth).sum() > 0.01 * n_pixels  # the windows show background


def test_oracle_skips_back_faces_and_reports_misses():
    # Camera inside a closed box (sees only its back faces), a wall 3 m ahead that covers the left half.
    inner = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    wall = box((-5.0, 0.0, 3.05), (10.0, 10.0, 0.1))
    vertices = np.concatenate([inner.positions, wall.positions])
    faces = np.concatenate([inner.faces, wall.faces + len(inner.positions)]).astype(np.int32)
    ids = np.array([1] * len(inner.faces) + [2] * len(wall.faces), dtype=np.uint16)
    meshes = SceneMeshes(vertices, faces, ids)
    cam = Camera(width=16, height=8, fx=8.0, fy=8.0, cx=7.5, cy=3.5)
    depth, mat = RaycastOracle(meshes).raycast(cam)
    left = np.arange(16) < 8
    np.testing.assert_allclose(depth[:, left], 3.0, rtol=1e-6)
    assert np.all(mat[:, left] == 2)
    assert np.all(np.isinf(depth[:, ~left])) and np.all(mat[:, ~left] == 0)
    np.testing.assert_array_equal(oracle_depth(meshes, cam), depth)


# -- cross-view consistency --------------------------------------------------------------------------------
def _reprojected_differences(render, a: int, b: int, kind: str) -> np.ndarray:
    """Max-channel |colour_a − colour_b| of the ``kind`` pixels of camera a seen unoccluded by camera b.

    Pixels of a are back-projected with their depth and projected into b; only pixels landing within
    0.15 px of a pixel centre of b (nearest-neighbour sampling is then exact to that), passing a z-test
    (b's depth within 0.1 %) and hitting the same object in b are compared.
    """
    lf, ids = render.lightfield, render.material_ids[0]
    ca, cb = lf.cameras[a], lf.cameras[b]
    da = lf.depth[0, a]
    sel = render.kind_mask(kind)[0, a] & np.isfinite(da)
    points = ca.back_project(ca.pixel_grid()[sel], da[sel])
    uv, z = cb.project(points)
    iuv = np.round(uv).astype(np.int64)
    inside = (iuv[:, 0] >= 0) & (iuv[:, 0] < cb.width) & (iuv[:, 1] >= 0) & (iuv[:, 1] < cb.height)
    iuv = np.clip(iuv, 0, [cb.width - 1, cb.height - 1])
    zb = lf.depth[0, b][iuv[:, 1], iuv[:, 0]]
    same = ids[b][iuv[:, 1], iuv[:, 0]] == ids[a][sel]
    keep = inside & (np.abs(zb - z) <= 1e-3 * z) & same & (np.abs(uv - np.round(uv)).max(axis=1) <= 0.15)
    col_a = lf.color[0, a][sel][keep].astype(np.int64)
    col_b = lf.color[0, b][iuv[keep, 1], iuv[keep, 0]].astype(np.int64)
    return np.abs(col_a - col_b).max(axis=1)


@pytest.mark.parametrize("a, b", [(5, 6), (5, 9), (10, 11)])
def test_diffuse_colours_agree_across_views(still, a, b):
    diff = _reprojected_differences(still, a, b, "diffuse")
    assert diff.size > 500
    assert np.median(diff) <= 2
    assert np.percentile(diff, 95) <= 6


def _spread_over_cameras(render, source: int, kind: str) -> np.ndarray:
    """Colour range (max-channel max − min) over all cameras of the ``kind`` points seen by ``source``.

    Same selection as :func:`_reprojected_differences` (within 0.25 px of a pixel centre, z-test, same
    object); points seen by fewer than 4 cameras are dropped.
    """
    lf, ids = render.lightfield, render.material_ids[0]
    cam, depth = lf.cameras[source], lf.depth[0, source]
    sel = render.kind_mask(kind)[0, source] & np.isfinite(depth)
    points = cam.back_project(cam.pixel_grid()[sel], depth[sel])
    hi = np.full((len(points), 3), -1)
    lo = np.full((len(points), 3), 256)
    seen = np.zeros(len(points), dtype=np.int64)
    for k, c in enumerate(lf.cameras):
        uv, z = c.project(points)
        iuv = np.round(uv).astype(np.int64)
        inside = (iuv[:, 0] >= 0) & (iuv[:, 0] < c.width) & (iuv[:, 1] >= 0) & (iuv[:, 1] < c.height)
        iuv = np.clip(iuv, 0, [c.width - 1, c.height - 1])
        zk = lf.depth[0, k][iuv[:, 1], iuv[:, 0]]
        good = inside & (np.abs(zk - z) <= 1e-3 * z) & (ids[k][iuv[:, 1], iuv[:, 0]] == ids[source][sel])
        good &= np.abs(uv - np.round(uv)).max(axis=1) <= 0.25
        col = lf.color[0, k][iuv[:, 1], iuv[:, 0]].astype(np.int64)
        hi = np.where(good[:, None], np.maximum(hi, col), hi)
        lo = np.where(good[:, None], np.minimum(lo, col), lo)
        seen += good
    return (hi - lo).max(axis=1)[seen >= 4]


def test_glossy_colours_depend_on_view(still):
    diffuse = _spread_over_cameras(still, 5, "diffuse")
    glossy = _spread_over_cameras(still, 5, "glossy")
    assert diffuse.size > 1000 and glossy.size > 100
    assert np.percentile(diffuse, 50) <= 2
    assert np.percentile(glossy, 90) > 10 * max(np.percentile(diffuse, 90), 1)


def test_glints_are_seen_by_few_cameras(still):
    lf = still.lightfield
    few = 0
    for name in ("glint_0", "glint_1", "glint_2"):
        mask = still.material_ids[0] == still.material_id(name)
        peak = np.array([lf.color[0, k][mask[k]].max() if mask[k].any() else -1 for k in range(16)])
        bright, dark = (peak >= 240).sum(), ((peak >= 0) & (peak < 200)).sum()
        few += int(1 <= bright <= 6 and dark >= 3)
    assert few >= 2


# -- MSAA --------------------------------------------------------------------------------------------------
def _two_colour_scene():
    """A red box, rotated 20° about the view axis, on a blue background (flat colours)."""
    c, s = np.cos(np.radians(20)), np.sin(np.radians(20))
    pose = np.eye(4)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[2, 3] = 2.0
    m = box((0, 0, 0), (0.6, 0.6, 0.1)).transformed(pose)
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(1.0, 0.0, 0.0, 1.0))
    scene = pyrender.Scene(bg_color=(0.0, 0.0, 1.0, 1.0))
    scene.add(pyrender.Mesh([pyrender.Primitive(positions=m.positions, normals=m.normals, indices=m.faces, material=material)]))
    return scene


def test_msaa_is_disabled_and_edges_are_not_blended(still, monkeypatch):
    assert msaa_disabled()
    cam = Camera(width=64, height=48, fx=60.0, fy=60.0, cx=31.5, cy=23.5)
    with ViewRenderer(64, 48) as renderer:
        color, depth = renderer.render(_two_colour_scene(), cam, flags=pyrender.RenderFlags.FLAT)
    colours = {tuple(c) for c in color.reshape(-1, 3)}
    assert colours == {(255, 0, 0), (0, 0, 255)}
    np.testing.assert_array_equal(np.isinf(depth), np.all(color == (0, 0, 255), axis=-1))
    # Control: pyrender's own 4x MSAA blends edge pixels (so the check above can fail).
    monkeypatch.setattr(
        pyrender.renderer, "glRenderbufferStorageMultisample", pyrender.renderer.glRenderbufferStorageMultisample.original
    )
    r = pyrender.OffscreenRenderer(64, 48)
    try:
        scene = _two_colour_scene()
        scene.add(pyrender.IntrinsicsCamera(60.0, 60.0, 32.0, 24.0, znear=0.1, zfar=100.0), pose=np.diag([1.0, -1, -1, 1]))
        msaa_color, _ = r.render(scene, pyrender.RenderFlags.FLAT)
    finally:
        r.delete()
    assert len({tuple(c) for c in msaa_color.reshape(-1, 3)}) > 2


def test_supersample_reduction_never_blends_surfaces():
    # Four 2×2 blocks: (depth, id) samples and the expected (depth, id).
    cases = [
        ([1.0, 5.0, 5.0, np.inf], [1, 2, 2, 0], 5.0, 2),  # middle samples on one object
        ([1.0, 2.0, 5.0, 5.0], [1, 1, 2, 2], 2.0, 1),  # middle samples on two objects: the nearer
        ([2.0, 2.0, 4.0, 4.0], [3, 3, 3, 3], 2.0 / (0.5 + 0.25), 3),  # one plane: mean inverse depth
        ([1.0, np.inf, np.inf, np.inf], [1, 0, 0, 0], np.inf, 0),  # mostly background
    ]
    depth = np.zeros((2, 8), dtype=np.float32)
    ids = np.zeros((2, 8), dtype=np.uint16)
    for j, (d, i, _, _) in enumerate(cases):
        depth[:, 2 * j : 2 * j + 2] = np.reshape(d, (2, 2))
        ids[:, 2 * j : 2 * j + 2] = np.reshape(i, (2, 2))
    color = np.zeros((2, 8, 3), dtype=np.uint8)
    color[0, 1] = color[1, 0] = 255
    c, d, i = _reduce_supersampled(color, depth, ids, 2)
    np.testing.assert_allclose(d[0], [e[2] for e in cases], rtol=1e-6)
    np.testing.assert_array_equal(i[0], [e[3] for e in cases])
    assert c[0, 0, 0] == round(255 * 0.5 ** (1 / 2.2))  # box filter in linear light


def test_supersampled_depth_is_exact_where_a_block_sees_one_plane():
    r = render_classroom(rows=1, cols=2, width=64, height=40, supersample=2, progress=False)
    assert r.lightfield.color.shape == (1, 2, 40, 64, 3)
    oracle = RaycastOracle(r.meshes())
    cam = r.cameras[0]
    ref, ref_ids = oracle.raycast(cam)
    fine, fine_ids = oracle.raycast(cam.scaled(4))
    ids = fine_ids.reshape(40, 4, 64, 4).transpose(0, 2, 1, 3).reshape(40, 64, 16)
    inv = 1.0 / fine.astype(np.float64).reshape(40, 4, 64, 4).transpose(0, 2, 1, 3).reshape(40, 64, 16)
    # Blocks where one object is seen through a plane: 4×4 samples of one id, inverse depth affine in (u, v).
    dv, du = np.mgrid[0:4, 0:4].reshape(2, 16)
    design = np.stack([np.ones(16), du, dv], axis=1)
    with np.errstate(invalid="ignore"):
        fit = inv @ np.linalg.pinv(design).T @ design.T
        planar = np.abs(fit - inv).max(axis=-1) <= 1e-5 * inv[..., 0]
    uniform = np.all(ids == ids[..., :1], axis=-1) & (ids[..., 0] > 0) & planar
    assert uniform.mean() > 0.5
    got = r.lightfield.depth[0, 0]
    close = np.abs(got[uniform] - ref[uniform]) <= 1e-3 * ref[uniform]
    assert close.mean() >= 0.99
    assert (r.material_ids[0, 0][uniform] == ref_ids[uniform]).mean() >= 0.99


# -- animated variant ------------------------------------------------------------------------------------
def test_video_static_walls_identical_and_disk_changes(videos):
    sync, _ = videos
    lf = sync.lightfield
    assert lf.num_frames == 3 and lf.frame_rate == 24.0
    np.testing.assert_allclose(sync.times, np.arange(3)[:, None] / 24.0 * np.ones((1, 4)))
    ids = sync.material_ids
    walls = [sync.material_id(n) for n in ("wall_left", "wall_back", "wall_right", "floor", "blackboard")]
    disk = sync.material_id("color_disk")
    for k in range(4):
        static = np.isin(ids[0, k], walls) & np.isin(ids[1, k], walls)
        assert static.sum() > 1000
        np.testing.assert_array_equal(lf.color[0, k][static], lf.color[1, k][static])
        on_disk = (ids[0, k] == disk) & (ids[1, k] == disk)
        assert on_disk.sum() > 50
        changed = np.any(lf.color[0, k][on_disk] != lf.color[1, k][on_disk], axis=-1)
        assert changed.mean() > 0.05
    globe = sync.material_id("globe")
    assert np.any((ids[0] == globe) != (ids[2] == globe))  # the globe moved


def test_video_subframe_columns_render_each_camera_at_its_trigger_time(videos):
    sync, sub = videos
    np.testing.assert_allclose(sub.cameras.trigger_offsets, [0.0, 0.5, 0.0, 0.5])
    np.testing.assert_allclose(sub.times, (np.arange(3)[:, None] + [0.0, 0.5, 0.0, 0.5]) / 24.0)
    disk = sync.material_id("color_disk")
    # Column 0 triggers at the frame time: identical to synchronous capture.
    np.testing.assert_array_equal(sub.lightfield.color[:, [0, 2]], sync.lightfield.color[:, [0, 2]])
    # Column 1 sees the disk half a frame later (7.5° further): disk pixels differ, walls do not.
    for k in (1, 3):
        on_disk = (sub.material_ids[0, k] == disk) & (sync.material_ids[0, k] == disk)
        changed = np.any(sub.lightfield.color[0, k][on_disk] != sync.lightfield.color[0, k][on_disk], axis=-1)
        assert changed.mean() > 0.02
    # And it equals a still render of the scene at t = 0.5 / 24 s.
    scene = classroom_scene(0)
    color, _, _ = render_scene(scene, sub.cameras.subset([1]), times=np.array([[0.5 / 24.0]]), progress=False)
    np.testing.assert_array_equal(color[0, 0], sub.lightfield.color[0, 1])


@pytest.mark.parametrize("pattern", ["rows", "checkerboard", [0.0, 0.25, 0.5, 0.75]])
def test_video_trigger_patterns_render_each_camera_at_its_own_time(pattern):
    """Each camera of a triggered video equals a synchronous (single-time) render of that camera at its
    trigger time. pyrender differs run to run in ~1e-6 of the pixels, so at most 0.1 % may differ."""
    fps, frames = 24.0, 2
    video = render_classroom_video(frames=frames, frame_rate=fps, trigger_offsets=pattern, rows=2, cols=2,
                                   width=48, height=30, progress=False)
    offsets = video.cameras.trigger_offsets
    assert len(np.unique(offsets)) > 1
    scene = classroom_scene(0)
    for k in range(4):
        times = ((np.arange(frames) + offsets[k]) / fps)[:, None]
        np.testing.assert_allclose(video.times[:, k], times[:, 0])
        color, _, _ = render_scene(scene, video.cameras.subset([k]), times=times, progress=False)
        differ = np.any(color[:, 0] != video.lightfield.color[:, k], axis=-1)
        assert differ.mean() <= 1e-3, (k, differ.mean())


# -- noise -------------------------------------------------------------------------------------------------
def test_noise_has_requested_sigma_and_is_per_camera(still):
    sigma = 4.0
    noisy = render_classroom(rows=4, cols=4, width=W, height=H, noise_sigma=sigma, progress=False)
    clean = still.lightfield.color.astype(np.float64)
    diff = noisy.lightfield.color.astype(np.float64) - clean
    unclipped = (clean > 4 * sigma) & (clean < 255 - 4 * sigma)
    assert abs(diff[unclipped].std() - sigma) <= 0.2 * sigma
    assert abs(diff[unclipped].mean()) < 0.1 * sigma
    np.testing.assert_array_equal(noisy.lightfield.depth, still.lightfield.depth)
    corr = np.corrcoef(diff[0, 0].ravel(), diff[0, 1].ravel())[0, 1]
    assert abs(corr) < 0.05


# -- cache -------------------------------------------------------------------------------------------------
def test_cache_hit_is_identical_and_fast(tmp_path, monkeypatch):
    monkeypatch.setenv("FROXWARP_CACHE", str(tmp_path))
    assert cache_dir() == tmp_path
    kwargs = dict(rows=2, cols=2, width=48, height=32, progress=False)
    first = render_classroom(**kwargs)
    assert not first.cached
    files = list(tmp_path.glob("classroom-*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    start = time.perf_counter()
    second = render_classroom(**kwargs)
    elapsed = time.perf_counter() - start
    assert second.cached and elapsed < 1.0
    np.testing.assert_array_equal(first.lightfield.color, second.lightfield.color)
    np.testing.assert_array_equal(first.lightfield.depth, second.lightfield.depth)
    np.testing.assert_array_equal(first.material_ids, second.material_ids)
    assert first.materials == second.materials and second.cameras == first.cameras
    # Other parameters are other entries; a corrupt file is a miss and is rewritten.
    assert not render_classroom(seed=3, **kwargs).cached
    files[0].write_bytes(b"not an npz")
    third = render_classroom(**kwargs)
    assert not third.cached
    np.testing.assert_array_equal(first.lightfield.color, third.lightfield.color)
    assert render_classroom(**kwargs).cached


# -- occluders ---------------------------------------------------------------------------------------------
def _occluded_by(render, source: int, occluder: str, points_filter=None):
    """For scene points seen by camera ``source``: (points, cameras) bool, True where ``occluder`` covers them."""
    lf, ids = render.lightfield, render.material_ids[0]
    cam = lf.cameras[source]
    depth = lf.depth[0, source]
    sel = np.isfinite(depth) & (depth > 2.5)
    points = cam.back_project(cam.pixel_grid()[sel], depth[sel])
    if points_filter is not None:
        points = points[points_filter(points)]
    occ_id = render.material_id(occluder)
    hidden = np.zeros((len(points), len(lf.cameras)), dtype=bool)
    valid = np.ones(len(points), dtype=bool)
    for k, c in enumerate(lf.cameras):
        uv, _ = c.project(points)
        iuv = np.round(uv).astype(np.int64)
        valid &= (iuv[:, 0] >= 0) & (iuv[:, 0] < c.width) & (iuv[:, 1] >= 0) & (iuv[:, 1] < c.height)
        iuv = np.clip(iuv, 0, [c.width - 1, c.height - 1])
        hidden[:, k] = ids[k][iuv[:, 1], iuv[:, 0]] == occ_id
    return hidden[valid]


def test_vertical_pole_hides_points_from_whole_columns(still):
    hidden = _occluded_by(still, 5, "vertical_pole").reshape(-1, 4, 4)  # (points, rows, cols)
    assert np.all(hidden == hidden[:, :1, :])  # the same in every row of a column
    per_col = hidden[:, 0, :]
    partly = per_col.any(axis=1) & ~per_col.all(axis=1)
    assert partly.sum() > 50  # points hidden from some whole columns and seen by the others


def test_horizontal_rail_hides_points_from_whole_rows(still):
    # Points left of the pole's and the rail end's lines of sight (x/z < 0.1), so only the rail occludes.
    hidden = _occluded_by(still, 5, "horizontal_rail", lambda p: p[:, 0] / p[:, 2] < 0.1).reshape(-1, 4, 4)
    assert np.all(hidden == hidden[:, :, :1])  # the same in every column of a row
    per_row = hidden[:, :, 0]
    partly = per_row.any(axis=1) & ~per_row.all(axis=1)
    assert partly.sum() > 50
