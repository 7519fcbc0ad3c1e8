"""Numerical extremes of the froxel transform (issue 16), each against the float64 numpy oracle
(tests/oracle.py): depths from 1 mm to 1e6 m and inf, baselines from 1 µm to 10 m, focal lengths from 10 to
1e5 px, images from 1×1 to 8192 px wide, keys at the edges of their bit fields (kernels/keys.py), HDR colours
of 1e4 ± 1e-2 whose spread a naive variance loses, and float32 depth against float64 geometry, which differ
only at cell boundaries (docs/ROBUSTNESS.md, "Numerical extremes")."""

from __future__ import annotations

import numpy as np
import pytest
from oracle import reference_field, reference_keys

import froxwarp as fw
from froxwarp.grid import FroxelGrid, KeyRangeError
from froxwarp.kernels import keys as key_kernels

EMPTY = np.iinfo(np.uint64).max
#: Rays whose continuous cell coordinate lies closer than this to a cell boundary may round either way
#: (tests/oracle.py); the kernel adds the 2^18 bias before its floor, where a float64 ulp is 5.8e-11 cells.
TIE = 1e-9


def ray_keys(field: fw.FroxelField, lf: fw.LightField) -> np.ndarray:
    """Every ray's key in ray-index order (EMPTY for invalid depth), read from the field's CSR lists (one frame)."""
    n, h, w = lf.num_cameras, lf.height, lf.width
    keys = np.full(n * h * w, EMPTY, np.uint64)
    cam, px = field.numpy("ray_camera"), field.numpy("ray_pixel")
    keys[(cam * h + px[:, 1]) * w + px[:, 0]] = np.repeat(field.numpy("keys"), field.numpy("counts"))
    return keys


def assert_keys_match_oracle(lf: fw.LightField, grid: FroxelGrid | None = None) -> tuple[fw.FroxelField, np.ndarray]:
    """froxelize(lf) on the CPU; its per-ray keys equal the oracle's wherever a ray is not within TIE of a cell
    boundary. Returns the field and the oracle keys."""
    grid = grid or FroxelGrid.from_cameras(lf.cameras)
    field = fw.froxelize(lf, grid, device="cpu")
    field.check_invariants(full=True)
    ref, valid, dist = reference_keys(lf, grid)
    got = ray_keys(field, lf)
    off = (got != ref) & (dist >= TIE)
    assert not off.any(), f"{off.sum()} rays away from a cell boundary got another key"
    assert field.num_rays == int(valid.sum())
    return field, ref


def array2x2(*, spacing: float = 0.1, fx: float = 100.0, width: int = 8, height: int = 6, **kw) -> fw.CameraArray:
    return fw.CameraArray(2, 2, spacing=spacing, width=width, height=height, fx=fx, **kw)


def lightfield(cams: fw.CameraArray, depth: np.ndarray | float, seed: int = 0) -> fw.LightField:
    n, h, w = len(cams), cams.height, cams.width
    rng = np.random.default_rng(seed)
    depth = np.broadcast_to(np.asarray(depth, np.float32), (n, h, w))
    return fw.LightField(cams, rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8), depth)


def jittered(depth: float, shape, seed: int = 0) -> np.ndarray:
    """``depth`` × (1 ± 1 %) (inf stays inf), float32."""
    rng = np.random.default_rng(seed)
    return (depth * rng.uniform(0.99, 1.01, shape)).astype(np.float32)


# -- depth, baseline, focal length, resolution --------------------------------------------------------
@pytest.mark.parametrize("depth", [1e-3, 1e-2, 0.1, 1.0, 10.0, 1e2, 1e3, 1e4, 1e5, 1e6, np.inf])
def test_depths_from_a_millimetre_to_a_million_metres_and_infinity(depth):
    """f·B = 10 m (100 px, 0.1 m): the disparity limit is 10 m, the nearest depth the 16-bit slice holds
    10 m / 65535 = 0.15 mm. Every ray is binned as the oracle bins it; beyond the limit all share slice 0."""
    cams = array2x2()
    lf = lightfield(cams, jittered(depth, (4, 6, 8)))
    field, ref = assert_keys_match_oracle(lf)
    grid = field.grid
    _, _, k, _ = grid.unpack(ref)
    w0, w1 = grid.inverse_depth_bounds(k)
    inv = 1.0 / lf.depth[0].reshape(-1).astype(np.float64)
    assert ((w0 <= inv) & (inv < w1)).all()  # each ray lies in its slice's inverse-depth interval
    limit = grid.disparity_limit_depth
    if depth * 0.99 > limit:
        assert (k == 0).all()
    elif depth * 1.01 < limit:
        assert (k > 0).all()
    else:  # 10 m ± 1 %: both sides of the limit
        assert set(np.unique(k)) == {0, 1}


def test_the_nearest_depth_the_key_holds():
    """Slice k = floor(f·B / z) must stay below 2^16 − 1: z just beyond f·B / 65535 fits (k = 65534), just
    before it is a KeyRangeError naming the ray."""
    cams = array2x2()
    fb = FroxelGrid.from_cameras(cams).disparity_limit_depth
    near = np.float32(fb / (key_kernels.K_LIMIT - 0.05))  # k_f = 65534.95 (float32 rounding of z: ± 0.004)
    field, ref = assert_keys_match_oracle(lightfield(cams, near))
    assert field.grid.unpack(ref)[2].max() == key_kernels.K_LIMIT - 1
    with pytest.raises(KeyRangeError, match=r"48 ray\(s\) fall outside .* camera 1, pixel \(u=0, v=0\), depth "):
        fw.froxelize(lightfield(cams, np.where(np.arange(4)[:, None, None] == 1, np.float32(fb / 65535.5), 1.0)),
                     device="cpu")


@pytest.mark.parametrize("baseline", [1e-6, 1e-4, 1e-2, 1.0, 10.0])
def test_baselines_from_a_micrometre_to_ten_metres(baseline):
    """At every baseline the depths that fit its raster — from f·B / 60000 (slice 60000, lateral offsets of
    up to 30000 px between the cameras) to 100 f·B and inf — bin as the oracle does."""
    cams = array2x2(spacing=baseline)
    fb = 100.0 * baseline
    depth = np.array([fb / 60000, fb / 1000, fb / 10, fb, 100 * fb, np.inf])
    depth = np.resize(depth, (4, 6, 8)) * np.random.default_rng(1).uniform(0.999, 1.001, (4, 6, 8))
    field, ref = assert_keys_match_oracle(lightfield(cams, depth.astype(np.float32)))
    k = field.grid.unpack(ref)[2]
    assert 59900 < k.max() < 60100 and k.min() == 0


@pytest.mark.parametrize("fx", [10.0, 100.0, 1e3, 1e4, 1e5])
def test_focal_lengths_from_ten_to_a_hundred_thousand_pixels(fx):
    """0.05 m spacing; depths from f·B / 60000 to inf, with 16 random depths per camera."""
    cams = array2x2(spacing=0.05, fx=fx)
    fb = fx * 0.05
    rng = np.random.default_rng(2)
    depth = np.exp(rng.uniform(np.log(fb / 60000), np.log(100 * fb), (4, 6, 8)))
    depth[:, 0, :2] = np.inf
    assert_keys_match_oracle(lightfield(cams, depth.astype(np.float32)))


@pytest.mark.parametrize(("width", "height"), [(1, 1), (8192, 2), (2, 8192)])
def test_images_from_one_pixel_to_8192_wide(width, height):
    """Two cameras of 1×1, 8192×2 and 2×8192 px: keys as the oracle's, and a render at camera 0 gives its view."""
    cams = fw.CameraArray(1, 2, spacing=0.05, width=width, height=height, fx=max(width, height) / 2.0)
    rng = np.random.default_rng(3)
    lf = lightfield(cams, rng.uniform(0.5, 5.0, (2, height, width)).astype(np.float32))
    field, _ = assert_keys_match_oracle(lf)
    image = fw.render(field, cams[0])
    np.testing.assert_allclose(image.color, lf.color_float(0, 0), atol=1e-6)
    assert image.num_holes == 0


# -- keys at the edges of their bit fields ----------------------------------------------------------------
def test_pack_and_unpack_at_the_edges_of_every_field():
    grid = FroxelGrid.from_cameras(array2x2())
    lo, hi = -key_kernels.IJ_BIAS, key_kernels.IJ_LIMIT - 1 - key_kernels.IJ_BIAS
    i = np.array([lo, hi, lo, hi, 0])
    j = np.array([hi, lo, lo, hi, 0])
    k = np.array([0, key_kernels.K_LIMIT - 1, key_kernels.K_LIMIT - 1, 0, 7])
    t = np.array([0, key_kernels.WINDOW_SLICE, key_kernels.WINDOW_SLICE - 1, key_kernels.T_LIMIT - 1, 3])
    keys = grid.pack(i, j, k, t)
    for got, want in zip(grid.unpack(keys), (i, j, k, t)):
        np.testing.assert_array_equal(got, want)
    assert keys.max() < np.uint64(1 << 63)  # bit 63 stays free: keys order alike as uint64 and int64
    top = key_kernels.IJ_LIMIT - 1  # i, j at their largest (biased), t = 2^9 - 2, k = 0
    assert int(keys[3]) == (510 << 54) | (top << 35) | (top << 16)
    for name, bad in (("i", dict(i=lo - 1)), ("i", dict(i=hi + 1)), ("j", dict(j=hi + 1)),
                      ("k", dict(k=key_kernels.K_LIMIT)), ("k", dict(k=-1)), ("t", dict(t=key_kernels.T_LIMIT))):
        args = {"i": 0, "j": 0, "k": 0, "t": 0, **bad}
        with pytest.raises(KeyRangeError, match=rf"froxel index {name} = {list(bad.values())[0]} does not fit"):
            grid.pack(**args)


def edge_grid(cx_ref: float, cy_ref: float) -> FroxelGrid:
    return FroxelGrid(fx_ref=1.0, fy_ref=1.0, cx_ref=cx_ref, cy_ref=cy_ref, x_ref=0.0, y_ref=0.0, baseline=0.1)


@pytest.mark.parametrize(("cx_ref", "cy_ref", "i", "j"), [
    (262142.0, 0.0, 262142, 0),  # the largest column cell: i + 2^18 = 2^19 - 2
    (-262144.5, 0.0, -262144, 0),  # the smallest: i + 2^18 = 0
    (0.0, 262142.4, 0, 262142),
    (0.0, -262144.5, 0, -262144),
])
def test_lateral_cells_at_the_edges_of_the_key(cx_ref, cy_ref, i, j):
    """One-pixel cameras (u = v = 0, cx = cy = 0) seeing infinity (1/z = 0): the reference pixel is exactly
    (cx_ref, cy_ref), so a grid with those principal points puts the rays on the key's lateral edge."""
    cams = fw.CameraArray(1, 2, spacing=0.1, width=1, height=1, fx=1.0, cx=0.0, cy=0.0)
    lf = lightfield(cams, np.inf)
    field, ref = assert_keys_match_oracle(lf, edge_grid(cx_ref, cy_ref))
    gi, gj, gk, _ = field.grid.unpack(ref)
    assert (gi == i).all() and (gj == j).all() and (gk == 0).all()


@pytest.mark.parametrize(("cx_ref", "cy_ref"), [(262142.5, 0.0), (-262144.51, 0.0), (0.0, 262142.5),
                                                (0.0, -262144.51)])
def test_one_cell_beyond_the_lateral_edge_is_a_key_range_error(cx_ref, cy_ref):
    cams = fw.CameraArray(1, 2, spacing=0.1, width=1, height=1, fx=1.0, cx=0.0, cy=0.0)
    with pytest.raises(KeyRangeError, match=r"2 ray\(s\) fall outside the froxel key's range; first: frame 0, "
                                            r"camera 0, pixel \(u=0, v=0\), depth inf m"):
        fw.froxelize(lightfield(cams, np.inf), edge_grid(cx_ref, cy_ref), device="cpu")


def test_time_slices_at_the_edge_of_the_key():
    """Captured rays use t < 2^9 − 2 (the window slice): two frames of 509 sub-frames reach t = 509; 510 sub-frames
    would put frame 1 in the window slice and are refused."""
    cams = array2x2()
    rng = np.random.default_rng(4)
    lf = fw.LightField(cams, rng.integers(0, 256, (2, 4, 6, 8, 3), dtype=np.uint8),
                       rng.uniform(1, 5, (2, 4, 6, 8)).astype(np.float32))
    grid = FroxelGrid.from_cameras(cams, time_subdivisions=509)
    field = fw.froxelize(lf, grid, device="cpu")
    t = grid.unpack(field.numpy("keys"))[3]
    assert set(np.unique(t)) == {0, key_kernels.WINDOW_SLICE - 1}
    with pytest.raises(KeyRangeError, match=r"frame 1 with 510 sub-frames gives time slice 510, beyond the key's "
                                            r"9-bit time field \(max 509\)"):
        fw.froxelize(lf, FroxelGrid.from_cameras(cams, time_subdivisions=510), device="cpu")


# -- HDR colours -------------------------------------------------------------------------------------------------
def test_hdr_spread_of_1e4_plus_minus_1e_2_against_float64():
    """Colours 1e4 ± 1e-2 (float32 steps of 2^-10 there): the per-froxel spread equals the float64 oracle's (the
    stored float32 values, two-pass) although Σx² − (Σx)²/n in float32 keeps no digit of it."""
    cams = fw.CameraArray(3, 3, spacing=0.05, width=16, height=12, fx=16.0)
    rng = np.random.default_rng(5)
    depth = np.where(rng.random((9, 12, 16)) < 0.7, 2.0, rng.uniform(0.5, 6.0, (9, 12, 16))).astype(np.float32)
    color = (1e4 + rng.uniform(-1e-2, 1e-2, (9, 12, 16, 3))).astype(np.float32)
    lf = fw.LightField(cams, color, depth)
    field, _ = assert_keys_match_oracle(lf)
    ref = reference_field(lf, field.grid)
    counts = field.numpy("counts")
    assert counts.max() == 9 and (counts > 1).sum() > 100
    spread, want = field.numpy("spread").astype(np.float64), ref["spread"]
    multi = counts > 1
    rel = np.abs(spread[multi] - want[multi]) / want[multi]
    assert rel.max() < 1e-6  # measured 5.6e-8 (the float32 rounding of the stored spread)
    assert (spread[~multi] == 0).all()
    np.testing.assert_allclose(field.numpy("mean_color"), ref["mean_color"], rtol=1e-7)  # measured 4.9e-8
    # the naive one-pass formula in float32, per froxel: off by more than half the spread
    x = field.numpy("ray_color").astype(np.float32)
    starts = field.numpy("offsets")[:-1]
    n = counts.astype(np.float32)[:, None]
    naive = np.sqrt(np.maximum(np.add.reduceat(x * x, starts) / n - (np.add.reduceat(x, starts) / n) ** 2, 0))
    wrong = np.abs(naive[multi] - want[multi]) > 0.5 * want[multi]
    assert wrong.mean() > 0.9  # measured 1.0: every froxel of several rays


# -- float32 keys against float64 ---------------------------------------------------------------------------
def boundary_lightfield(seed: int = 6):
    """4×4 cameras whose principal points alternate by one pixel, with a third of the rays exactly (in float64)
    on a depth-slice boundary z = f·B / k, a sixth on a column boundary (u_ref = m + 1/2), 5 % at infinity
    (exact column ties, 1/z = 0) and the rest random. Returns (light field with float32 depth, float64 depth)."""
    rng = np.random.default_rng(seed)
    n, h, w = 16, 48, 64
    cams = fw.CameraArray(4, 4, spacing=0.05, width=w, height=h, fx=60.0, cx=(w - 1) / 2 + np.tile([0.0, 1.0], 8))
    grid = FroxelGrid.from_cameras(cams)
    fb = grid.fx_ref * grid.baseline
    coef_u, _ = grid.camera_coefficients(cams)
    z = np.exp(rng.uniform(np.log(0.01), np.log(50.0), (n, h, w)))
    pick = rng.random((n, h, w))
    z = np.where(pick < 1 / 3, fb / rng.integers(1, 60000, (n, h, w)), z)
    cam = np.arange(n)[:, None, None] + np.zeros((n, h, w), int)
    u = np.arange(w) + np.zeros((n, h, w), int)
    inv = (rng.integers(-300, 300, (n, h, w)) + 0.5 - coef_u[cam, 0] * u - coef_u[cam, 1]) / coef_u[cam, 2]
    lateral = (pick >= 1 / 3) & (pick < 0.5) & (inv > 1 / 50) & (inv < 1 / 0.01)
    z = np.where(lateral, 1.0 / np.where(lateral, inv, 1.0), z)
    z = np.where(pick > 0.95, np.inf, z)
    lf = fw.LightField(cams, rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8), z.astype(np.float32))
    return lf, z


def test_kernel_keys_equal_the_float64_oracle_but_at_ties():
    """The kernel's keys (float64 arithmetic on the float32 depth, bias added before the floor) against the
    oracle's float64 definition: on 49,152 rays, 2,772 of them within 1e-9 cells of a boundary, they differ on
    62 rays, all within 1.8e-12 cells of a boundary (measured)."""
    lf, _ = boundary_lightfield()
    grid = FroxelGrid.from_cameras(lf.cameras)
    field = fw.froxelize(lf, grid, device="cpu")
    ref, valid, dist = reference_keys(lf, grid)
    got = ray_keys(field, lf)
    differ = got != ref
    assert (dist < TIE).sum() > 1000  # the test is about boundaries: measured 2772
    assert dist[differ].max(initial=0.0) < 1e-10  # measured 1.8e-12 (62 rays)
    assert (got[valid] != EMPTY).all()


def test_float32_depth_changes_keys_only_within_its_rounding_of_a_boundary():
    """Keys of the stored float32 depth against keys of the float64 depth it was rounded from: they differ
    only where the float64 point lies within float32's relative rounding (2^-24) of the cell coordinates
    (f·B/z for the slice, |g|/z for the lateral parallax term) of a boundary — measured: 12,919 of 49,152 rays
    differ, all at most 0.045 of that band from a boundary (they were put on boundaries), none elsewhere."""
    lf, z64 = boundary_lightfield()
    grid = FroxelGrid.from_cameras(lf.cameras)
    k32, valid, _ = reference_keys(lf, grid)
    exact = fw.LightField(lf.cameras, lf.color, lf.depth)
    exact.depth = z64[None]  # the oracle on the float64 depth (a LightField keeps float32: set it after)
    k64, _, d64 = reference_keys(exact, grid)
    coef_u, coef_v = grid.camera_coefficients(lf.cameras)
    cam = np.repeat(np.arange(lf.num_cameras), lf.height * lf.width)
    inv = 1.0 / z64.reshape(-1)
    band = 2.0**-24 * inv * (grid.fx_ref * grid.baseline + np.abs(coef_u[cam, 2]) + np.abs(coef_v[cam, 2]))
    differ = k32 != k64
    assert differ.sum() > 1000  # the boundary rays flip either way: measured 12919
    assert (d64[differ] <= band[differ]).all()
    assert not (differ & (d64 > band + TIE)).any()
