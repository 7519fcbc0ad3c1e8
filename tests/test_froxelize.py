"""The froxel transform against the numpy oracle, its invariants, and its edge cases."""

import numpy as np
import pytest
import warp as wp
from devices import DEVICES, each_device, needs_cpu_and_cuda
from oracle import reference_field, reference_keys

import froxwarp as fw
from froxwarp.field import InvariantError
from froxwarp.transform import froxelize
from froxwarp.grid import FroxelGrid, KeyRangeError

INT_ARRAYS = ("keys", "counts", "offsets", "camera_counts", "ray_camera", "ray_pixel")
FLOAT_ARRAYS = ("mean_color", "spread", "centroid_ref", "depth_range", "ray_depth")


def random_lightfield(seed, *, rows=3, cols=4, width=23, height=17, frames=1, color_dtype=np.uint8,
                      per_camera=True, offsets=None):
    rng = np.random.default_rng(seed)
    n = rows * cols
    kw = {}
    if per_camera:
        kw = dict(fx=rng.uniform(18, 24, n), fy=rng.uniform(18, 24, n), cx=rng.uniform(9, 13, n),
                  cy=rng.uniform(6, 10, n))
    else:
        kw = dict(fx=20.0)
    cams = fw.CameraArray(rows, cols, spacing=(rng.uniform(0.03, 0.1), rng.uniform(0.03, 0.1)),
                          width=width, height=height, trigger_offsets=offsets, **kw)
    depth = rng.uniform(0.3, 6.0, (frames, n, height, width)).astype(np.float32)
    # structure: a plane per camera band so froxels hold several rays, plus background and invalid rays
    depth[:, :, : height // 3] = np.float32(2.0)
    depth[:, :, -2:] = np.inf
    mask = rng.random(depth.shape) < 0.02
    depth[mask] = np.nan
    depth[rng.random(depth.shape) < 0.01] = -1.0
    depth[rng.random(depth.shape) < 0.01] = 0.0
    if color_dtype == np.uint8:
        color = rng.integers(0, 256, (frames, n, height, width, 3), dtype=np.uint8)
    else:
        color = (rng.random((frames, n, height, width, 3)) * 4.0).astype(color_dtype)  # HDR up to 4
    return fw.LightField(cams, color, depth, frame_rate=24.0 if frames > 1 else None)


def assert_field_equals_oracle(field, ref, *, rtol=2e-6, atol=2e-6):
    for name in INT_ARRAYS:
        got = field.numpy(name).astype(np.int64)
        want = np.asarray(ref[name]).astype(np.int64)
        np.testing.assert_array_equal(got.reshape(want.shape), want, err_msg=name)
    np.testing.assert_array_equal(field.numpy("ray_color"), ref["ray_color"])
    for name in FLOAT_ARRAYS:
        got = field.numpy(name).astype(np.float64)
        want = np.asarray(ref[name], dtype=np.float64)
        np.testing.assert_allclose(got.reshape(want.shape), want, rtol=rtol, atol=atol, err_msg=name)


def no_ties(lf, grid):
    for frame in range(lf.num_frames):
        _, valid, dist = reference_keys(lf, grid, frame)
        assert dist[valid].min() > 1e-9, "test data puts a ray on a cell boundary; choose another seed"


@each_device
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_arrays_match_oracle(device, seed):
    lf = random_lightfield(seed, rows=1 + seed, cols=5 - seed)
    grid = FroxelGrid.from_cameras(lf.cameras)
    no_ties(lf, grid)
    field = froxelize(lf, grid, device=device)
    field.check_invariants()
    assert_field_equals_oracle(field, reference_field(lf, grid))
    assert field.num_invalid_rays == lf.num_invalid_rays > 0
    assert field.num_rays == lf.num_valid_rays


@pytest.mark.parametrize("seed", [0, 5])
def test_keys_agree_with_world_space_back_projection(seed):
    """Independent of the closed form: back-project each ray with its Camera, bin the world point."""
    lf = random_lightfield(seed, rows=3, cols=3)
    grid = FroxelGrid.from_cameras(lf.cameras)
    field = froxelize(lf, grid, device="cpu")
    cam, pix, z = field.numpy("ray_camera"), field.numpy("ray_pixel"), field.numpy("ray_depth")
    finite = np.isfinite(z)
    i, j, k, _ = grid.unpack(np.repeat(field.numpy("keys"), field.numpy("counts")))
    for c in range(lf.num_cameras):
        sel = finite & (cam == c)
        points = lf.cameras[c].back_project(pix[sel].astype(np.float64), z[sel])
        ci, cj, ck = grid.cell_of(points)
        np.testing.assert_array_equal(ci, i[sel])
        np.testing.assert_array_equal(cj, j[sel])
        np.testing.assert_array_equal(ck, k[sel])


@each_device
@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_float_colours_match_oracle(device, dtype):
    lf = random_lightfield(7, color_dtype=dtype)
    grid = FroxelGrid.from_cameras(lf.cameras)
    field = froxelize(lf, grid, device=device)
    assert field.numpy("ray_color").dtype == dtype
    assert_field_equals_oracle(field, reference_field(lf, grid), rtol=1e-5, atol=1e-6)


@each_device
@pytest.mark.parametrize("lateral,depth_scale", [(2.0, 1.0), (0.5, 1.0), (1.0, 3.0), (3.0, 0.25)])
def test_scaled_grids_match_oracle(device, lateral, depth_scale):
    lf = random_lightfield(3)
    grid = FroxelGrid.from_cameras(lf.cameras, lateral_scale=lateral, depth_scale=depth_scale)
    field = froxelize(lf, grid, device=device)
    field.check_invariants()
    assert_field_equals_oracle(field, reference_field(lf, grid))


@each_device
def test_identical_across_runs_and_hash_sizes(device):
    lf = random_lightfield(4, rows=4, cols=4, width=40, height=30)
    a = froxelize(lf, device=device)
    b = froxelize(lf, device=device)
    tiny = froxelize(lf, device=device, hash_capacity=2, max_probes=4)
    assert tiny.info["hash_growths"] > 0
    for other in (b, tiny):
        for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
            np.testing.assert_array_equal(a.numpy(name), other.numpy(name), err_msg=name)


@each_device
@pytest.mark.parametrize("plane_depth", [0.8, 1.37, 2.0, 5.5])
def test_fronto_parallel_plane_one_ray_per_camera(device, plane_depth):
    """The native raster matches the capture system: a plane seen by all cameras fills froxels with
    exactly one ray from each camera (no froxel holds two rays of one camera)."""
    cams = fw.CameraArray(4, 4, spacing=0.05, width=48, height=32, fx=40.0)
    depth = np.full((16, 32, 48), plane_depth, np.float32)
    color = np.zeros((16, 32, 48, 3), np.uint8)
    field = froxelize(fw.LightField(cams, color, depth), device=device)
    field.check_invariants()
    counts, cams_seen = field.numpy("counts"), field.numpy("camera_counts")
    np.testing.assert_array_equal(counts, cams_seen)  # never two rays of one camera in a froxel
    i, j, k, _ = field.ijkt()
    assert np.unique(k).size == 1  # one depth slice for one plane
    # the region every camera sees: disparity shift at this depth is at most f·B/2/z px
    shift = 40.0 * 0.075 / plane_depth
    inner = (i >= shift + 1) & (i <= 47 - shift - 1) & (j >= shift + 1) & (j <= 31 - shift - 1)
    assert inner.sum() > 0
    assert np.all(counts[inner] == 16)


@each_device
def test_infinity_disparity_limit_and_near_depths(device):
    cams = fw.CameraArray(2, 2, spacing=0.1, width=16, height=8, fx=50.0)
    grid = FroxelGrid.from_cameras(cams)
    limit = grid.disparity_limit_depth  # f·B = 5 m
    assert limit == pytest.approx(5.0)
    depth = np.empty((4, 8, 16), np.float32)
    depth[:, :, 0:4] = np.inf
    depth[:, :, 4:8] = np.float32(limit * 1.5)  # beyond the disparity limit: slice 0
    depth[:, :, 8:12] = np.float32(limit * 0.999)  # just inside: slice 1
    depth[:, :, 12:16] = np.float32(0.01)  # close to the cameras: 500 px of disparity
    lf = fw.LightField(cams, np.zeros((4, 8, 16, 3), np.uint8), depth)
    field = froxelize(lf, grid, device=device)
    ref = reference_field(lf, grid)
    assert_field_equals_oracle(field, ref)
    rays_k = np.repeat(field.ijkt()[2], field.numpy("counts"))
    z = field.numpy("ray_depth")
    assert np.all(rays_k[np.isinf(z)] == 0)
    assert np.all(rays_k[z == np.float32(limit * 1.5)] == 0)
    assert np.all(rays_k[z == np.float32(limit * 0.999)] == 1)
    assert np.all(rays_k[z == np.float32(0.01)] == 500)
    # background froxels: finite centroid in reference coordinates, w = 0, depth range inf
    bg = np.isinf(field.numpy("depth_range")[:, 0])
    assert bg.any() and np.all(field.numpy("centroid_ref")[bg, 2] == 0)
    assert np.all(np.isinf(field.centroid()[bg, 2]))


@each_device
def test_too_near_depth_is_an_error_naming_the_ray(device):
    cams = fw.CameraArray(2, 2, spacing=0.1, width=16, height=8, fx=50.0)
    depth = np.full((4, 8, 16), 2.0, np.float32)
    depth[3, 5, 7] = 1e-7  # 5e7 px of disparity: does not fit 16 bits
    lf = fw.LightField(cams, np.zeros((4, 8, 16, 3), np.uint8), depth)
    with pytest.raises(KeyRangeError, match=r"camera 3, pixel \(u=7, v=5\)"):
        froxelize(lf, device=device)


@each_device
def test_invalid_rays_are_counted_not_binned(device):
    cams = fw.CameraArray(1, 2, spacing=0.1, width=4, height=3, fx=5.0)
    depth = np.full((2, 3, 4), 1.0, np.float32)
    depth[0, 0, 0], depth[0, 1, 1], depth[1, 2, 3], depth[1, 0, 3] = np.nan, 0.0, -2.0, -np.inf
    lf = fw.LightField(cams, np.zeros((2, 3, 4, 3), np.uint8), depth)
    field = froxelize(lf, device=device)
    np.testing.assert_array_equal(field.invalid_rays, [[2, 2]])
    assert field.num_rays == 24 - 4
    assert "frame 0 camera 0: 2 of 12 rays have invalid depth" in lf.validity_report()
    pix = {(int(c), int(u), int(v)) for c, (u, v) in zip(field.numpy("ray_camera"), field.numpy("ray_pixel"))}
    assert (0, 0, 0) not in pix and (1, 3, 2) not in pix and len(pix) == 20


@each_device
def test_light_field_video_with_subframes(device):
    lf = random_lightfield(5, rows=2, cols=4, frames=3, offsets=[0, 0.25, 0.5, 0.75] * 2)
    grid = FroxelGrid.from_cameras(lf.cameras)
    assert grid.time_subdivisions == 4
    field = froxelize(lf, grid, device=device)
    field.check_invariants()
    assert_field_equals_oracle(field, reference_field(lf, grid))
    t = field.ijkt()[3]
    assert set(np.unique(t)) <= set(range(12))
    # each froxel's rays come from one sub-frame group: camera column ≡ t mod 4
    cols = field.numpy("ray_camera") % 4
    np.testing.assert_array_equal(cols, np.repeat(t % 4, field.numpy("counts")))
    np.testing.assert_array_equal(field.froxel_frame(), t // 4)


def test_invariant_check_catches_a_lost_ray():
    lf = random_lightfield(6)
    field = froxelize(lf, device="cpu")
    counts = field.numpy("counts")  # zero-copy on CPU: corrupt the field in place
    counts[0] -= 1
    with pytest.raises(InvariantError, match="not conserved"):
        field.check_invariants()


def test_key_packing_round_trip_and_range_errors():
    cams = fw.CameraArray(2, 2, width=8, height=8, fx=10.0)
    grid = FroxelGrid.from_cameras(cams)
    rng = np.random.default_rng(0)
    i = rng.integers(-(2**18) + 1, 2**18 - 1, 1000)
    j = rng.integers(-(2**18) + 1, 2**18 - 1, 1000)
    k = rng.integers(0, 2**16 - 1, 1000)
    t = rng.integers(0, 2**9 - 1, 1000)
    keys = grid.pack(i, j, k, t)
    assert np.all(keys < np.uint64(2**63))  # bit 63 stays free: int64 and uint64 order agree
    for a, b in zip(grid.unpack(keys), (i, j, k, t)):
        np.testing.assert_array_equal(a, b)
    order = np.lexsort((k, i, j, t))
    assert np.all(np.diff(keys[order].astype(np.float64)) >= 0)  # keys sort by (t, j, i, k)
    with pytest.raises(KeyRangeError, match="k = 65535"):
        grid.pack(0, 0, 2**16 - 1)
    with pytest.raises(KeyRangeError, match="i = 262144"):
        grid.pack(2**18, 0, 0)
    with pytest.raises(KeyRangeError, match="t = -1"):
        grid.pack(0, 0, 0, -1)


def test_grid_equations_one_and_two():
    cams = fw.CameraArray(4, 4, spacing=0.07, width=1920, height=1200, fx=1500.0)
    grid = FroxelGrid.from_cameras(cams)
    assert grid.baseline == pytest.approx(0.21)
    # eq. 1: one reference pixel at distance D
    assert grid.froxel_width(3.0) == pytest.approx(3.0 / 1500.0)
    # eq. 2 (corrected): the depth step for one pixel of disparity across B
    for d in (0.5, 2.0, 10.0, 100.0):
        disparity = 1500.0 * 0.21 / d
        z_next = 1500.0 * 0.21 / (disparity - 1.0)
        assert grid.froxel_depth(d) == pytest.approx(z_next - d, rel=1e-12)
    assert np.isinf(grid.froxel_depth(400.0))  # beyond f·B = 315 m
    # cell geometry: the cell centre lies in its own cell, bounds contain it
    i, j, k = np.array([5, -3, 900]), np.array([7, 1200, 4]), np.array([30, 1, 200])
    centre = grid.cell_center(i, j, k)
    np.testing.assert_array_equal(np.stack(grid.cell_of(centre), -1), np.stack([i, j, k], -1))
    lo, hi = grid.cell_bounds(i, j, k)
    assert np.all(lo <= centre) and np.all(centre <= hi)


@needs_cpu_and_cuda
def test_cpu_and_cuda_fields_agree():
    lf = random_lightfield(8, rows=4, cols=4, width=64, height=40, frames=2)
    cpu = froxelize(lf, device="cpu")
    gpu = froxelize(lf, device="cuda:0")
    for name in INT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(cpu.numpy(name), gpu.numpy(name), err_msg=name)
    for name in FLOAT_ARRAYS:
        np.testing.assert_allclose(cpu.numpy(name), gpu.numpy(name), rtol=1e-6, atol=1e-6, err_msg=name)


def test_field_moves_between_devices():
    lf = random_lightfield(9)
    field = froxelize(lf, device="cpu")
    for device in DEVICES:
        moved = field.to(device)
        np.testing.assert_array_equal(moved.numpy("keys"), field.numpy("keys"))
        assert str(moved.device) == device


@each_device
def test_uploaded_light_field_gives_the_same_field(device):
    from froxwarp.transform import upload

    lf = random_lightfield(10, frames=2)
    direct = froxelize(lf, device=device)
    resident = froxelize(upload(lf, device), time_stages=True)
    assert set(resident.info["timings"]) >= {"insert", "compact", "csr", "gather", "stats"}
    for name in INT_ARRAYS + FLOAT_ARRAYS:
        np.testing.assert_array_equal(direct.numpy(name), resident.numpy(name), err_msg=name)


@each_device
def test_cached_scratch_arrays_do_not_leak_between_transforms(device):
    """Transforms of one uploaded light field reuse scratch arrays: across grids, a grown table, a
    smaller froxel count after a larger one, and after release() each result equals a fresh transform."""
    from froxwarp.transform import upload

    lf = random_lightfield(11, frames=2)
    resident = upload(lf, device)
    grids = [FroxelGrid.from_cameras(lf.cameras, lateral_scale=s) for s in (0.5, 2.0, 1.0, 0.5)]
    froxelize(resident, hash_capacity=2, max_probes=4)  # leaves a small, grown table behind
    assert resident.scratch_bytes > 0
    for grid in grids:
        cached = froxelize(resident, grid)
        fresh = froxelize(lf, grid, device=device)
        assert cached.num_froxels == fresh.num_froxels
        for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
            np.testing.assert_array_equal(cached.numpy(name), fresh.numpy(name), err_msg=f"{grid.lateral_scale}: {name}")
    resident.release()
    assert resident.scratch_bytes == 0
    np.testing.assert_array_equal(froxelize(resident).numpy("keys"), froxelize(lf, device=device).numpy("keys"))


@pytest.fixture(scope="module")
def classroom():
    from froxwarp.scenes import render_classroom

    return render_classroom(rows=4, cols=4, width=96, height=60)


@each_device
def test_classroom_matches_oracle(device, classroom):
    lf = classroom.lightfield
    grid = FroxelGrid.from_cameras(lf.cameras)
    field = froxelize(lf, grid, device=device)
    field.check_invariants()
    assert field.num_rays == lf.num_valid_rays
    assert_field_equals_oracle(field, reference_field(lf, grid))
    # the native raster: never two rays of one camera in a froxel, anywhere in a real scene
    cams = field.numpy("ray_camera")
    pairs = np.unique(field.ray_froxel().astype(np.int64) * 16 + cams)
    assert pairs.size == field.num_rays


def test_17x17_array_counts_all_289_cameras():
    cams = fw.CameraArray(17, 17, spacing=0.01, width=24, height=16, fx=20.0)
    depth = np.full((289, 16, 24), 3.0, np.float32)  # disparity shift across the array: 0.8 px
    rng = np.random.default_rng(1)
    lf = fw.LightField(cams, rng.integers(0, 256, (289, 16, 24, 3), dtype=np.uint8), depth)
    field = froxelize(lf, device="cpu")
    field.check_invariants()
    assert field.numpy("camera_counts").max() == 289
    np.testing.assert_array_equal(field.numpy("camera_counts"), field.numpy("counts"))
    assert_field_equals_oracle(field, reference_field(lf, FroxelGrid.from_cameras(cams)))


def test_spread_is_stable_for_large_hdr_colours():
    """σ of colours 1e4 ± 1e-2: a naive Σx² − (Σx)²/n in float32 loses every digit; the shifted one-pass
    sums (deviations from the froxel's first ray) keep them."""
    cams = fw.CameraArray(4, 4, spacing=0.05, width=8, height=6, fx=8.0)
    depth = np.full((16, 6, 8), 2.0, np.float32)
    offsets = np.linspace(-0.01, 0.01, 16, dtype=np.float32)
    color = (np.float32(1e4) + offsets[:, None, None, None] * np.ones((16, 6, 8, 3), np.float32)).astype(np.float32)
    field = froxelize(fw.LightField(cams, color, depth), device="cpu")
    full = field.numpy("counts") == 16
    assert full.any()
    stored = color[:, 0, 0, 0].astype(np.float64)  # the float32 values the cameras recorded
    expected = stored.std()
    np.testing.assert_allclose(field.numpy("spread")[full], expected, rtol=1e-4)
    naive = np.sqrt(max(0.0, float(np.float32(np.sum(stored.astype(np.float32) ** 2) / 16)
                                   - np.float32(stored.astype(np.float32).mean()) ** 2)))
    assert abs(naive - expected) > 0.5 * expected  # the naive formula really fails here


@pytest.mark.parametrize("rows, cols", [(3, 2), (1, 4)])
def test_thread_order_does_not_change_the_field(rows, cols):
    """Per-ray kernels walk rays row-interleaved across cameras by default (kernels.keys.row_of_thread,
    bottom-up where a point's row falls with the camera index at the typical depth); camera-major order and
    the other row direction must give identical arrays (5D, invalid rays, uneven sizes)."""
    from froxwarp import transform, transform_workspace
    lf = random_lightfield(12, rows=rows, cols=cols, width=37, height=23, frames=2)
    resident = transform.upload(lf, "cpu")
    grid = resident.native_grid
    params = resident.workspace(grid).params
    coef_v = grid.camera_coefficients(lf.cameras)[1]
    assert params.rows_interleaved
    assert params.rows_descending == transform_workspace._rows_descending(coef_v, lf.depth[0])
    assert not resident.workspace(grid, thread_order="camera").params.rows_interleaved
    interleaved = froxelize(resident)
    camera_major = froxelize(resident, thread_order="camera")
    params.rows_descending = not params.rows_descending
    flipped = froxelize(resident)
    for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(interleaved.numpy(name), camera_major.numpy(name), err_msg=name)
        np.testing.assert_array_equal(interleaved.numpy(name), flipped.numpy(name), err_msg=name)


@each_device
@pytest.mark.parametrize("shell_above", [0, 32])
def test_segment_sort_kernel_sorts_any_segment(device, shell_above):
    """sort_segments on segments the transform rarely makes on the CPU (where rays arrive sorted):
    shuffled, reversed, nearly sorted, empty, and longer than every Shell gap."""
    from froxwarp.kernels import csr

    rng = np.random.default_rng(21)
    lengths = np.concatenate([[0, 1, 2, 31, 32, 33, 64, 1500], rng.integers(0, 40, 300)])
    pieces = []
    for i, n in enumerate(lengths):
        values = rng.choice(10**6, size=n, replace=False).astype(np.int32)
        kind = i % 3
        if kind == 1:
            values = np.sort(values)[::-1]
        elif kind == 2 and n > 1:
            values = np.sort(values)
            swap = rng.integers(0, n - 1)
            values[[swap, swap + 1]] = values[[swap + 1, swap]]
        pieces.append(values)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    order = wp.array(np.concatenate(pieces), dtype=wp.int32, device=device)
    wp.launch(csr.sort_segments, dim=len(lengths), inputs=[wp.array(offsets, dtype=wp.int32, device=device),
                                                           shell_above], outputs=[order], device=device)
    got = order.numpy()
    for values, begin, end in zip(pieces, offsets[:-1], offsets[1:]):
        np.testing.assert_array_equal(got[begin:end], np.sort(values))


@each_device
@pytest.mark.parametrize("segment_sort", ["shell", "insertion"])
def test_segment_sort_choice_does_not_change_the_field(device, segment_sort):
    """Every segment sort (froxelize.SEGMENT_SORTS) gives the default's arrays exactly (5D, invalid rays)."""
    from froxwarp import transform
    lf = random_lightfield(15, frames=2)
    resident = transform.upload(lf, device)
    default = froxelize(resident)
    other = froxelize(resident, segment_sort=segment_sort)
    assert resident.workspace(resident.native_grid, segment_sort=segment_sort).segment_sort == segment_sort
    assert froxelize(lf, device=device, segment_sort=segment_sort).num_froxels == default.num_froxels
    for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(default.numpy(name), other.numpy(name), err_msg=name)


def test_unknown_tuning_is_named():
    lf = random_lightfield(16)
    with pytest.raises(ValueError, match="segment_sort 'bogo'"):
        froxelize(lf, device="cpu", segment_sort="bogo")
    with pytest.raises(ValueError, match="thread_order 'diagonal'"):
        froxelize(fw.upload(lf, "cpu"), thread_order="diagonal")


def test_failed_scratch_allocation_leaves_a_usable_workspace(monkeypatch):
    """An allocation that fails while the hash table grows (e.g. out of device memory) must not leave
    the cached workspace claiming arrays it does not have; the next transform is still exact."""
    from froxwarp.transform import upload

    lf = random_lightfield(13)
    resident = upload(lf, "cpu")
    froxelize(resident)
    real_empty = wp.empty

    def failing_empty(shape, *args, **kwargs):
        if (shape if isinstance(shape, int) else shape[0]) >= 1 << 16:
            raise MemoryError("simulated out of memory")
        return real_empty(shape, *args, **kwargs)

    monkeypatch.setattr(wp, "empty", failing_empty)
    with pytest.raises(MemoryError):
        froxelize(resident, hash_capacity=1 << 16)
    monkeypatch.setattr(wp, "empty", real_empty)
    again = froxelize(resident, hash_capacity=1 << 16)  # the size that failed: must really be allocated now
    fresh = froxelize(lf, device="cpu")
    for name in INT_ARRAYS + FLOAT_ARRAYS:
        np.testing.assert_array_equal(again.numpy(name), fresh.numpy(name), err_msg=name)


def test_explicit_hash_capacity_does_not_stick_to_later_transforms():
    from froxwarp.transform import upload

    lf = random_lightfield(14)
    resident = upload(lf, "cpu")
    default = froxelize(lf, device="cpu").info["hash_capacity"]
    assert froxelize(resident, hash_capacity=1 << 20).info["hash_capacity"] == 1 << 20
    assert froxelize(resident).info["hash_capacity"] == default
