"""Ray reduction: exact kept rays for every mode and class, synthetic-ray conventions, medians of any
size, source dtypes, invariants, determinism, and the plane light field."""

import numpy as np
import pytest
from devices import each_device, needs_cpu_and_cuda
from handbuilt import field_from_rays, plane_lightfield

import froxwarp as fw
from froxwarp.classification import FroxelClass, classify
from froxwarp.reduction import MODES, reduce

U, L, O, N = (int(c) for c in FroxelClass)


def hand_field(device="cpu", dtype=np.uint8):
    """Froxels: lambertian (odd n, even n), single ray, outlier (n = 30, 2 outliers), non-lambertian."""
    lam_odd = np.array([[100, 50, 20]] * 4 + [[101, 51, 21]] * 3)                 # 7 rays
    lam_even = np.array([[10, 10, 10], [11, 11, 11], [12, 12, 12], [12, 12, 12]])  # median 11.5 → 12 (uint8)
    single = np.array([[200, 100, 0]])
    out = np.full((30, 3), 60)
    out[[3, 17]] = [250, 250, 250]
    non = np.array([[0, 0, 0], [255, 128, 64], [40, 200, 90], [90, 20, 180]])
    rays = [lam_odd, lam_even, single, out, non]
    depths = [np.arange(1, 8, dtype=np.float32), np.array([2.0, 4.0, 3.0, 1.0]), np.array([5.0]),
              np.linspace(1.0, 2.0, 30), np.array([1.0, 2.0, 3.0, np.inf])]
    return field_from_rays([r.astype(dtype) if dtype == np.uint8 else r / 255.0 for r in rays],
                           color_dtype=dtype, depth=depths, device=device), rays


@each_device
def test_modes_on_hand_built_field(device):
    field, rays = hand_field(device)
    c = classify(field, method="robust")
    np.testing.assert_array_equal(c.numpy(), [L, L, U, O, N])
    expected_counts = {
        "mean-all": [1, 1, 1, 1, 1],
        "median-all": [1, 1, 1, 1, 1],
        "median-lambertian": [1, 1, 1, 30, 4],
        "adaptive": [1, 1, 1, 3, 4],
    }
    for mode in MODES:
        red = reduce(field, mode, classification=c)
        red.check_invariants()
        assert red.reduction == mode and red.num_froxels == field.num_froxels
        np.testing.assert_array_equal(red.numpy("counts"), expected_counts[mode])
        np.testing.assert_array_equal(red.classes.numpy(), c.numpy())
        np.testing.assert_array_equal(red.numpy("keys"), field.numpy("keys"))
        rep = red.info["reduction"]
        assert rep["rays_before"] == field.num_rays == 46 and rep["rays_after"] == sum(expected_counts[mode])
        assert rep["kept_fraction"] == pytest.approx(rep["rays_after"] / 46)
        assert rep["rays_by_class"]["lambertian"] == {"before": 11, "after": 2}
        off = red.numpy("offsets")
        color, cam, pix, z = (red.numpy(k) for k in ("ray_color", "ray_camera", "ray_pixel", "ray_depth"))
        # single-ray froxel: its real ray, unchanged
        assert cam[off[2]] == 0 and tuple(pix[off[2]]) == (2, 0) and list(color[off[2]]) == [200, 100, 0]
        # lambertian froxels: one synthetic ray
        for f in (0, 1):
            assert cam[off[f]] == -1 and tuple(pix[off[f]]) == (-1, -1)
        if mode == "mean-all":
            np.testing.assert_array_equal(color[off[0]], np.round(rays[0].mean(axis=0)))  # 100.43 → 100
            np.testing.assert_array_equal(color[off[1]], [11, 11, 11])                    # 11.25 → 11
        else:
            np.testing.assert_array_equal(color[off[0]], [100, 50, 20])
            np.testing.assert_array_equal(color[off[1]], [12, 12, 12])                    # 11.5 rounds to 12
        assert z[off[0]] == 4.0 and z[off[1]] == 2.5                                     # median depths
        if mode == "adaptive":
            s = slice(off[3], off[4])
            np.testing.assert_array_equal(cam[s], [-1, 3, 1])                              # inlier median, outliers
            np.testing.assert_array_equal(color[s], [[60, 60, 60], [250, 250, 250], [250, 250, 250]])
            inlier_depth = np.delete(np.linspace(1.0, 2.0, 30), [3, 17]).astype(np.float32)
            assert z[off[3]] == pytest.approx(np.median(inlier_depth))
        if mode in ("median-lambertian", "adaptive"):
            np.testing.assert_array_equal(color[off[4]:off[5]], rays[4])                   # kept unchanged
            np.testing.assert_array_equal(z[off[4]:off[5]], [1.0, 2.0, 3.0, np.inf])
    # the adaptive mode keeps fewer rays than median-lambertian
    assert reduce(field, "adaptive", classification=c).num_rays < reduce(
        field, "median-lambertian", classification=c).num_rays


@each_device
@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test_float_colours(device, dtype):
    field, rays = hand_field(device, dtype=dtype)
    red = reduce(field, "median-all")
    got = red.numpy("ray_color")
    assert got.dtype == dtype
    want = np.median(rays[1] / 255.0, axis=0).astype(dtype)
    np.testing.assert_allclose(got[1].astype(np.float64), want.astype(np.float64), rtol=1e-3)
    mean = reduce(field, "mean-all").numpy("ray_color")
    np.testing.assert_allclose(mean[0].astype(np.float64), (rays[0] / 255.0).mean(axis=0), rtol=1e-3)


@each_device
def test_median_of_large_froxels_matches_numpy(device):
    rng = np.random.default_rng(0)
    sizes = [2, 3, 255, 256, 1001, 4096]
    rays = [rng.uniform(0, 3, (n, 3)).astype(np.float32) for n in sizes]
    rays.append(np.repeat(rng.uniform(0, 1, (5, 3)), 97, axis=0).astype(np.float32))  # many ties
    field = field_from_rays(rays, color_dtype=np.float32, depth=[rng.uniform(1, 9, r.shape[0]) for r in rays],
                            device=device)
    red = reduce(field, "median-all")
    want = np.array([np.median(r.astype(np.float64), axis=0) for r in rays], dtype=np.float32)
    np.testing.assert_array_equal(red.numpy("ray_color"), want)
    z = field.numpy("ray_depth")
    off = field.numpy("offsets")
    want_z = np.array([np.median(z[a:b].astype(np.float64)) for a, b in zip(off[:-1], off[1:])], dtype=np.float32)
    np.testing.assert_array_equal(red.numpy("ray_depth"), want_z)
    # mean of HDR colours, computed in float64
    hdr = field_from_rays([np.full((1000, 3), 60000.0, np.float32) + np.arange(1000)[:, None].astype(np.float32)],
                          color_dtype=np.float32, device=device)
    np.testing.assert_allclose(reduce(hdr, "mean-all").numpy("ray_color")[0], 60499.5, rtol=1e-7)


def test_deterministic_and_errors():
    field, _ = hand_field()
    a = reduce(field, "adaptive", method="robust")
    b = reduce(field, "adaptive", method="robust")
    for name in ("ray_color", "ray_depth", "ray_camera", "ray_pixel", "offsets"):
        np.testing.assert_array_equal(a.numpy(name), b.numpy(name))
    assert a.info["reduction"]["classification"] == "robust"
    # without a classification, the paper's rule is used (its z threshold cannot flag n = 30? it can: 29/√30 > 4)
    plain = reduce(field, "median-lambertian")
    assert plain.info["reduction"]["classification"] == "paper"
    assert reduce(field, "mean-all").classes is None
    with pytest.raises(ValueError, match="unknown reduction mode"):
        reduce(field, "median-everything")
    with pytest.raises(ValueError, match="already reduced"):
        reduce(a, "mean-all")
    with pytest.raises(TypeError, match="needs no classification"):
        reduce(field, "mean-all", method="robust")
    other = field_from_rays([np.full((3, 3), 1)])
    with pytest.raises(ValueError, match="does not belong"):
        reduce(field, "adaptive", classification=classify(other))


def test_plane_lightfield_reduction():
    lf, _ = plane_lightfield(width=72, height=24)
    field = fw.froxelize(lf, device="cpu")
    c = classify(field, method="robust")
    n = {mode: reduce(field, mode, classification=c).num_rays for mode in MODES}
    assert n["mean-all"] == n["median-all"] == field.num_froxels
    assert n["mean-all"] < n["adaptive"] < n["median-lambertian"] < field.num_rays
    # one outlier ray per outlier froxel: adaptive keeps 2 rays there instead of 16
    assert n["median-lambertian"] - n["adaptive"] >= 10 * c.counts["outlier"]
    red = reduce(field, "adaptive", classification=c)
    assert red.info["reduction"]["kept_fraction_of_capture"] == pytest.approx(n["adaptive"] / lf.num_rays)
    # a reduced field moves between devices like any other
    assert red.to("cpu").num_rays == red.num_rays


@needs_cpu_and_cuda
@pytest.mark.parametrize("mode", MODES)
def test_cpu_and_cuda_agree(mode):
    lf, _ = plane_lightfield(noise=1.0, width=96, height=32)
    out = []
    for device in ("cpu", "cuda:0"):
        field = fw.froxelize(lf, device=device)
        out.append(reduce(field, mode, method="robust"))
    for name in ("offsets", "ray_color", "ray_depth", "ray_camera", "ray_pixel"):
        np.testing.assert_array_equal(out[0].numpy(name), out[1].numpy(name), err_msg=name)
