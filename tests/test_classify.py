"""Surface classification: known answers for every class, the unreachable z threshold, HDR colours,
a numpy oracle for the paper and robust rules, noise and texture handling of ``aware``, and the
per-material accuracy measurement."""

import json

import numpy as np
import pytest
import warp as wp
from devices import each_device, needs_cpu_and_cuda
from handbuilt import field_from_rays, plane_lightfield, small_cameras

import froxwarp as fw
from froxwarp.accuracy import material_confusion, view_dependence_reference
from froxwarp.aware import AwareOptions, estimate_noise_sigma, fit_residuals, normal_quantile
from froxwarp.classification import (
    CLASS_NAMES,
    FroxelClass,
    classify,
    max_z_score,
    unreachable_z_max_rays,
)

U, L, O, N = (int(c) for c in FroxelClass)
rng0 = np.random.default_rng(12345)


def outlier_froxel(n, k=1, base=100, delta=120):
    rays = np.full((n, 3), base)
    rays[:k] += delta
    return rays


# -- numpy oracle of the paper and robust rules ---------------------------------------------------------

def oracle_classes(froxels, method, tau_s=2.0, tau_z=4.0, frac=0.25, scale=1.0):
    out = []
    for rays in froxels:
        x = np.asarray(rays, dtype=np.float64) * (255.0 / scale)
        n = x.shape[0]
        if n < 2:
            out.append(U)
            continue
        mu = x.mean(axis=0)
        sig = x.std(axis=0).max()
        if sig <= tau_s:
            out.append(L)
            continue
        if method == "paper":
            dev = np.abs(x - mu).max(axis=1)
            outl = dev > tau_z * x.std(axis=0, ddof=1).max()
        else:
            med = np.median(x, axis=0)
            mad = np.median(np.abs(x - med), axis=0).max()
            outl = np.abs(x - med).max(axis=1) > max(tau_z * 1.482602218505602 * mad, tau_s)
        k = int(outl.sum())
        few = max(1, int(np.floor(frac * n)))
        if 1 <= k <= few and n - k >= 2 and x[~outl].std(axis=0).max() <= tau_s:
            out.append(O)
        else:
            out.append(N)
    return np.array(out)


def known_froxels():
    """(rays, expected paper class, expected robust class)."""
    return [
        (np.full((16, 3), 77), L, L),                                   # identical colours
        (np.full((1, 3), 30), U, U),                                    # single ray
        (np.array([[10, 20, 30], [200, 0, 255]]), N, N),                # two very different rays
        (outlier_froxel(30), O, O),                                     # n = 30 > 17: z can reach 4
        (outlier_froxel(16), N, O),                                     # n = 16: max z = 3.75 < 4
        (outlier_froxel(16, k=4), N, O),                                # 4 = 25 % of 16: still "a few"
        (outlier_froxel(16, k=5), N, N),                                # 5 > 25 %: not a few
        (np.r_[np.full((8, 3), 100), np.full((8, 3), 103)], L, L),     # σ = 1.5 ≤ 2
        (np.r_[np.full((8, 3), 100), np.full((8, 3), 105)], N, N),     # σ = 2.5 > 2
        (rng0.integers(0, 256, (16, 3)), N, N),                         # random colours
    ]


@each_device
@pytest.mark.parametrize("method", ["paper", "robust"])
def test_known_answers(device, method):
    items = known_froxels()
    field = field_from_rays([r for r, _, _ in items], device=device)
    c = classify(field, method=method)
    want = [p if method == "paper" else r for _, p, r in items]
    np.testing.assert_array_equal(c.numpy(), want)
    assert field.classes is None  # the field is not changed unless asked
    assert classify(field, method=method, assign=True).classes is field.classes
    assert sum(c.counts.values()) == field.num_froxels
    assert c.ray_counts["undetermined"] == 1
    # outlier rays: flagged only in OUTLIER froxels, exactly the bright ones
    flags = c.ray_outlier.numpy()
    off = field.numpy("offsets")
    for f, (rays, *_rest) in enumerate(items):
        got = flags[off[f]:off[f + 1]]
        if c.numpy()[f] == O:
            np.testing.assert_array_equal(got, (np.asarray(rays)[:, 0] > 150).astype(np.uint8))
            assert c.outlier_counts.numpy()[f] == got.sum()
        else:
            assert not got.any()


def grey(values) -> np.ndarray:
    """Rays of equal R, G, B values (8-bit)."""
    return np.repeat(np.asarray(values)[:, None], 3, axis=1)


#: 8-bit ray sets whose population σ is exactly 2 = τσ (n·Σx² − (Σx)² = 4n²; the n = 9 ones with means 101.33
#: and 99.67, no binary fraction), and sets of the same sizes just above it (σ 2.5, 2.28, 2.15).
AT_SIGMA = [[100, 104], [99, 99, 103, 103], [95, 99, 99, 99, 100, 101, 101, 102],
            [98, 99, 100, 101, 101, 102, 103, 104, 104], [97, 97, 98, 99, 100, 100, 101, 102, 103], [100] * 4 + [104] * 4]
ABOVE_SIGMA = [[100, 105], [99, 99, 103, 104], [100] * 4 + [104] * 3 + [105]]


@each_device
@pytest.mark.parametrize("method", ["paper", "robust"])
def test_known_answers_at_the_thresholds(device, method):
    """σ = τσ is lambertian, any σ above it is not; a ray exactly at the outlier threshold is an inlier, one
    level beyond it an outlier; inliers of σ = τσ exactly are accepted (issue 16: 8-bit colour lands on the
    boundaries). Every value is exact in float64, so the answers are the rule's, not rounding's."""
    sets = [grey(s) for s in AT_SIGMA + ABOVE_SIGMA]
    for s in sets[: len(AT_SIGMA)]:
        assert np.isclose(s[:, 0].std(), 2.0, rtol=0, atol=1e-12)
    assert all(s[:, 0].std() > 2.0 for s in sets[len(AT_SIGMA):])
    c = classify(field_from_rays(sets, device=device), method=method).numpy()
    np.testing.assert_array_equal(c, [L] * len(AT_SIGMA) + [N] * len(ABOVE_SIGMA))

    if method == "paper":
        # n = 25, one ray 50 levels up: mean 102, deviation 48, sample std 10 → z = 4.8 exactly
        rays = grey([150] + [100] * 24)
        field = field_from_rays([rays, rays], device=device)
        at = classify(field, method="paper", z_threshold=4.8)
        below = classify(field, method="paper", z_threshold=4.79)
        np.testing.assert_array_equal(at.numpy(), [N, N])  # z > τz is an outlier; z = τz is not
        np.testing.assert_array_equal(below.numpy(), [O, O])
        np.testing.assert_array_equal(below.ray_outlier.numpy()[:25], [1] + [0] * 24)
        return
    # robust: MAD 0, so the threshold is τσ = 2 levels from the median; 220 fails the std test for all
    field = field_from_rays([grey([100] * 14 + [102, 220]), grey([100] * 14 + [103, 220]),
                             grey([100] * 4 + [104] * 4 + [220]), grey([100] * 4 + [104] * 3 + [105, 220])],
                            device=device)
    c = classify(field, method="robust")
    np.testing.assert_array_equal(c.numpy(), [O, O, O, N])  # the last: inliers of σ > 2
    flags = c.ray_outlier.numpy()
    np.testing.assert_array_equal(flags[:16], [0] * 15 + [1])  # 102: at the threshold, an inlier
    np.testing.assert_array_equal(flags[16:32], [0] * 14 + [1, 1])  # 103: one level beyond it
    np.testing.assert_array_equal(flags[32:41], [0] * 8 + [1])  # inliers of σ = 2 exactly are accepted


@each_device
def test_aware_known_answers_without_noise(device):
    items = known_froxels()
    field = field_from_rays([r for r, _, _ in items], device=device)
    c = classify(field, method="aware", aware=AwareOptions(noise_sigma=0.0))
    # same as robust except the σ = 1.5 froxel: its unbiased residual variance (ddof ≥ 1) is still ≤ τσ²
    np.testing.assert_array_equal(c.numpy(), [r for _, _, r in items])


def test_unreachable_z_threshold_is_reported():
    assert unreachable_z_max_rays(4.0) == 17
    assert unreachable_z_max_rays(3.75) == 16
    assert unreachable_z_max_rays(0.5) == 1
    assert max_z_score(16) == pytest.approx(3.75)
    assert max_z_score(18) > 4.0 >= max_z_score(17)
    field = field_from_rays([outlier_froxel(16), outlier_froxel(16), outlier_froxel(30), np.full((4, 3), 9)])
    c = classify(field)
    assert len(c.warnings) == 1
    w = c.warnings[0]
    assert "n <= 17" in w and "2 of the 3 froxels that failed the std test" in w
    assert classify(field, method="robust").warnings == []
    # a reachable threshold gives no warning
    assert classify(field, z_threshold=0.5).warnings == []
    # nor does a field where no froxel reached the z test ("0 of the 0 froxels" says nothing)
    assert classify(field_from_rays([np.full((4, 3), 9), np.full((16, 3), 200)])).warnings == []


@each_device
@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_extreme_hdr_colours(device, dtype):
    """Colours far above 1.0 with tiny spreads: float32 Σx² − (Σx)²/n would cancel to garbage."""
    base = 5000.0 if dtype == np.float32 else 1000.0
    step = 2.0 ** -11 if dtype == np.float32 else 0.5   # one ulp at that magnitude
    small = base + step * np.arange(16)[:, None] * np.ones(3)          # σ on 8-bit: tiny (f32) / big (f16)
    flat = np.full((16, 3), base)
    field = field_from_rays([small, flat, outlier_froxel(30, base=base, delta=base)], color_dtype=dtype,
                            device=device)
    c = classify(field)
    x8 = small.astype(np.float64) * 255.0
    want_sigma = x8.std(axis=0).max()
    np.testing.assert_allclose(c.sigma.numpy()[0], want_sigma, rtol=1e-5)
    assert c.sigma.numpy()[1] == 0.0
    expected_first = L if want_sigma <= 2.0 else N
    np.testing.assert_array_equal(c.numpy(), [expected_first, L, O])
    naive = np.float32((x8.astype(np.float32) ** 2).mean(axis=0) - x8.astype(np.float32).mean(axis=0) ** 2)
    if dtype == np.float32:
        assert abs(float(np.sqrt(np.abs(naive)).max()) - want_sigma) > 1.0  # the naive formula really fails


@pytest.mark.parametrize("method", ["paper", "robust"])
def test_random_fields_match_oracle(method):
    rng = np.random.default_rng(7)
    froxels = []
    for _ in range(300):
        n = int(rng.choice([1, 2, 3, 5, 16, 17, 18, 40, 257]))
        base = rng.uniform(0, 1, 3)
        kind = rng.integers(0, 4)
        x = np.tile(base, (n, 1))
        if kind == 1:
            x = x + rng.normal(0, 0.004, x.shape)            # near the τσ = 2/255 boundary
        elif kind == 2:
            x = x + rng.normal(0, 0.002, x.shape)
            x[: 1 if rng.random() < 0.5 else max(1, n // 6)] += 0.4  # outliers
        elif kind == 3:
            x = rng.uniform(0, 1, (n, 3))
        froxels.append(np.clip(x, 0, 4).astype(np.float32))
    field = field_from_rays(froxels, color_dtype=np.float32)
    c = classify(field, method=method)
    want = oracle_classes(froxels, method)
    np.testing.assert_array_equal(c.numpy(), want)
    assert set(np.unique(want)) == {U, L, O, N}


def test_deterministic_and_options():
    field = field_from_rays([outlier_froxel(30), rng0.integers(0, 256, (40, 3))])
    a = classify(field, method="aware")
    b = classify(field, method="aware")
    np.testing.assert_array_equal(a.numpy(), b.numpy())
    np.testing.assert_array_equal(a.sigma.numpy(), b.sigma.numpy())
    d = a.to_dict()
    json.dumps(d)
    assert d["method"] == "aware" and d["params"]["noise_source"] == "estimated"
    assert any("noise level estimated from only" in w for w in a.warnings)
    with pytest.raises(ValueError, match="unknown classification method"):
        classify(field, method="magic")
    with pytest.raises(ValueError, match="std_threshold"):
        classify(field, std_threshold=-1)
    with pytest.raises(ValueError, match="max_outlier_fraction"):
        classify(field, max_outlier_fraction=1.5)
    with pytest.raises(ValueError, match="fit_min_rays"):
        classify(field, method="aware", aware=AwareOptions(fit_min_rays=3))
    assert field.classes is None
    c = classify(field, assign=True)
    assert field.classes is c.classes


def _positions(field):
    cu, cv = field.grid.camera_coefficients(field.cameras)
    cam, pix, z = field.numpy("ray_camera"), field.numpy("ray_pixel"), field.numpy("ray_depth").astype(np.float64)
    w = 1.0 / z
    return cu[cam, 0] * pix[:, 0] + cu[cam, 1] + cu[cam, 2] * w, cv[cam, 0] * pix[:, 1] + cv[cam, 1] + cv[cam, 2] * w


def _rays_at(cams, grid, targets_u, v0=5, w0=0.5):
    """Pixels and depths that put ray q (camera q % N) at reference column ``targets_u[q]`` exactly."""
    cu, _ = grid.camera_coefficients(cams)
    c = np.arange(targets_u.size) % cams.num_cameras
    a, b, g = cu[c, 0], cu[c, 1], cu[c, 2]
    u = np.round((targets_u - b - g * w0) / a)
    w = w0 + (targets_u - (a * u + b + g * w0)) / g
    return np.stack([u, np.full_like(u, v0)], axis=1).astype(np.int32), 1.0 / w


def test_aware_absorbs_texture_gradients_but_not_view_dependence():
    """A texture gradient across the froxel is lambertian for ``aware`` (not for ``paper``); a colour
    change linear in the camera position stays non-lambertian even where the ray positions inside the
    froxel are themselves linear in the camera position (the ambiguous case)."""
    rng = np.random.default_rng(3)
    cams = small_cameras()
    grid = fw.FroxelGrid.from_cameras(cams)
    nf, n = 40, 16
    pixels, depths, colors, targets = [], [], [], []
    for f in range(nf):
        target = 10 + f + rng.uniform(-0.45, 0.45, n)            # sub-pixel offsets independent of the camera
        targets.append(target)
        pix, z = _rays_at(cams, grid, target)
        pixels.append(pix)
        depths.append(z)
        g = rng.choice([-1, 1]) * rng.uniform(20, 60, 3) / 255.0  # 20–60 levels per pixel
        colors.append(0.5 + np.outer(target - target.mean(), g))
    textured = field_from_rays(colors, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32)
    u, _ = _positions(textured)
    np.testing.assert_allclose(u, np.concatenate(targets), atol=1e-9)
    assert (classify(textured, method="paper").numpy() == N).mean() > 0.9
    assert (classify(textured, method="aware", aware=AwareOptions(noise_sigma=0.0)).numpy() == L).all()
    # view dependence linear in x_c at offsets that are linear in x_c as well: not absorbed
    x_c = cams.positions[np.arange(n) % cams.num_cameras, 0]
    pixels, depths, ramp = [], [], []
    for f in range(nf):
        pix, z = _rays_at(cams, grid, 10 + f + 2.0 * x_c)
        pixels.append(pix)
        depths.append(z)
        ramp.append(0.5 + np.outer(x_c / x_c.max(), [20, 20, 20]) / 255.0)
    ramped = field_from_rays(ramp, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32)
    assert (classify(ramped, method="aware", aware=AwareOptions(noise_sigma=0.0)).numpy() == N).all()
    assert (classify(ramped, method="aware", aware=AwareOptions(noise_sigma=0.0, camera_r2=1.01)).numpy() == L).all()  # ablation


def test_aware_under_noise_and_noise_estimate():
    rng = np.random.default_rng(5)
    flat = [np.clip(rng.uniform(40, 200, 3) + rng.normal(0, 3.0, (16, 3)), 0, 255) for _ in range(600)]
    view = [np.clip(rng.uniform(40, 200, 3) + np.outer(np.linspace(-1, 1, 16), [25, 25, 25])
                    + rng.normal(0, 3.0, (16, 3)), 0, 255) for _ in range(200)]
    field = field_from_rays([np.round(x) for x in flat + view])
    sigma = estimate_noise_sigma(field)
    assert 2.7 < sigma < 3.4
    aware = classify(field, method="aware").numpy()
    paper_c = classify(field)
    paper = paper_c.numpy()
    assert any("below the median spread" in w for w in paper_c.warnings)
    assert (aware[:600] == L).mean() > 0.98 and (aware[600:] == N).mean() > 0.98
    assert (paper[:600] == L).mean() < 0.05
    given = classify(field, method="aware", aware=AwareOptions(noise_sigma=3.0))
    assert given.noise_sigma == 3.0 and given.params["noise_source"] == "given"


def test_reduced_field_is_rejected():
    from froxwarp.reduction import reduce

    field = field_from_rays([np.full((4, 3), 5)])
    red = reduce(field, "mean-all")
    with pytest.raises(ValueError, match="reduced"):
        classify(red)


# -- accuracy measurement -------------------------------------------------------------------------------

MATERIALS = {0: {"name": "background", "kind": "background"}, 1: {"name": "wall", "kind": "diffuse"},
             2: {"name": "desk", "kind": "glossy"}, 3: {"name": "rail", "kind": "metal"}}


def test_material_confusion_counts():
    # 6 froxels on a 4×4 array, material ids per (camera, pixel)
    cams = small_cameras()
    items = [np.full((16, 3), 50), np.full((16, 3), 60), outlier_froxel(16, k=4), np.r_[np.full((8, 3), 0),
             np.full((8, 3), 90)], np.full((16, 3), 80), np.full((1, 3), 5)]
    field = field_from_rays(items, cameras=cams)
    ids = np.zeros((1, 16, cams.height, cams.width), np.uint16)
    # froxel f uses pixel (f, 0) of cameras 0..15
    ids[0, :, 0, 0] = 1          # wall, lambertian → TN
    ids[0, :, 0, 1] = 1          # wall, lambertian → TN
    ids[0, :, 0, 2] = 2          # desk, outlier (robust) → TP
    ids[0, :12, 0, 3] = 3        # rail (12 of 16 rays), non-lambertian → TP
    ids[0, :, 0, 4] = 2          # desk but lambertian → FN
    ids[0, :, 0, 5] = 1          # single ray → undetermined
    c = classify(field, method="robust", assign=True)
    np.testing.assert_array_equal(c.numpy(), [L, L, O, N, L, U])
    mc = material_confusion(field, c, material_ids=ids, materials=MATERIALS)
    assert (mc.tp, mc.fn, mc.tn, mc.fp, mc.undetermined) == (2, 1, 2, 0, 1)
    assert mc.tpr == pytest.approx(2 / 3) and mc.tnr == 1.0
    assert mc.balanced_accuracy == pytest.approx(0.5 * (2 / 3 + 1.0))
    rail = next(m for m in mc.materials if m["name"] == "rail")
    assert rail["froxels"] == 1 and rail["classes"]["non-lambertian"] == 1
    json.dumps(mc.to_dict())
    assert "| wall | diffuse | 3 |" in mc.table()
    # purity filter drops the rail froxel (12/16 = 0.75)
    assert material_confusion(field, c, material_ids=ids, materials=MATERIALS, min_purity=0.8).tp == 1
    # a reference that says the lambertian desk froxel is view-independent: it is no longer a positive
    truth = np.array([0, 0, 1, 1, 0, 0], bool)
    mt = material_confusion(field, c, material_ids=ids, materials=MATERIALS, view_dependent_truth=truth)
    assert (mt.tp, mt.fn, mt.view_independent_positives) == (2, 0, 1) and mt.balanced_accuracy == 1.0
    # field.classes is used when classes is None; the scene-render form works too
    class SR:
        material_ids = ids
        materials = MATERIALS
    assert material_confusion(field, None, SR()).tp == 2


def test_plane_lightfield_bands_and_accuracy():
    """A 4×4 light field of a plane: flat band → lambertian, one-bright-camera band → outlier (robust,
    aware), colour ramp over the cameras → non-lambertian; with noise σ = 3 only ``aware`` holds up."""
    mats = {0: {"name": "flat", "kind": "diffuse"}, 1: {"name": "one-bright", "kind": "metal"},
            2: {"name": "ramp", "kind": "glossy"}}
    for noise, plain_ok in ((0.0, True), (3.0, False)):
        lf, band = plane_lightfield(noise=noise, width=72, height=24)
        field = fw.froxelize(lf, device="cpu")
        full = field.numpy("counts") == 16
        for method in ("paper", "robust", "aware"):
            c = classify(field, method=method)
            mc = material_confusion(field, c, material_ids=band, materials=mats, min_purity=1.0)
            kinds = {m["name"]: m for m in mc.materials}
            if method != "aware" and not plain_ok:
                assert mc.balanced_accuracy < 0.6
                continue
            assert mc.balanced_accuracy > 0.9, (noise, method, mc.table())
            flat = kinds["flat"]
            assert flat["classes"]["lambertian"] >= 0.98 * (flat["froxels"] - flat["classes"]["undetermined"])
            if method != "paper":
                cls = c.numpy()
                from froxwarp.accuracy import froxel_materials
                mat, _ = froxel_materials(field, band)
                sel = full & (mat == 1)
                assert (cls[sel] == O).mean() > 0.9


@each_device
def test_view_dependence_reference(device):
    field = field_from_rays([np.full((16, 3), 50), outlier_froxel(16)], device=device)
    np.testing.assert_array_equal(view_dependence_reference(field, field), [False, True])
    other = field_from_rays([np.full((16, 3), 50)], device=device)
    with pytest.raises(ValueError, match="same froxels"):
        view_dependence_reference(other, field)


@needs_cpu_and_cuda
@pytest.mark.parametrize("method", ["paper", "robust", "aware"])
def test_cpu_and_cuda_agree(method):
    lf, _ = plane_lightfield(noise=2.0, width=96, height=32)
    cpu = fw.froxelize(lf, device="cpu")
    gpu = fw.froxelize(lf, device="cuda:0")
    options = {"aware": AwareOptions(noise_sigma=2.0)} if method == "aware" else {}
    a = classify(cpu, method=method, **options)
    b = classify(gpu, method=method, **options)
    np.testing.assert_array_equal(a.numpy(), b.numpy())
    np.testing.assert_array_equal(a.ray_outlier.numpy(), b.ray_outlier.numpy())
    np.testing.assert_allclose(a.sigma.numpy(), b.sigma.numpy(), rtol=1e-5, atol=1e-5)
    assert set(CLASS_NAMES) == set(a.counts)


@each_device
@pytest.mark.parametrize("num_froxels", [1, 37, 50_000])
def test_class_tally_matches_numpy(device, num_froxels):
    """The device tally behind Classification.counts / ray_counts, the reduction report and the threshold
    warnings equals numpy's bincount and masks (every counter, fewer and more froxels than threads)."""
    from froxwarp.classification import class_tally
    from froxwarp.kernels import tally as t

    rng = np.random.default_rng(num_froxels)
    cls = rng.integers(0, 4, num_froxels).astype(np.int32)
    n = rng.integers(1, 30, num_froxels).astype(np.int32)
    after = np.minimum(n, rng.integers(1, 4, num_froxels)).astype(np.int32)
    sigma = (rng.random(num_froxels) * 5).astype(np.float32)
    got = class_tally(*(wp.array(a, device=device) for a in (cls, n)), counts_after=wp.array(after, device=device),
                      sigma=wp.array(sigma, device=device), z_max_rays=6, std_threshold=2.0)
    small = (n >= 2) & (n <= 6)
    well = n >= 8
    expect = np.concatenate([np.bincount(cls, minlength=4), np.bincount(cls, weights=n, minlength=4),
                             np.bincount(cls, weights=after, minlength=4),
                             [(cls >= 2).sum(), ((cls >= 2) & small).sum(), small.sum(), well.sum(),
                              (well & (sigma > 2.0)).sum()]]).astype(np.int64)
    assert got.shape == (t.TALLY_SIZE,)
    np.testing.assert_array_equal(got, expect)


@each_device
@pytest.mark.parametrize("clipped", [False, True])
def test_noise_estimate_equals_its_float64_definition(device, clipped):
    """estimate_noise_sigma (device samples, radix sort, two order statistics) equals the documented
    quantile computed by numpy in float64; with every mean colour clipped it falls back to all fitted froxels."""
    lf, _ = plane_lightfield(noise=3.0, width=96, height=32, seed=4)
    if clipped:
        lf.color[...] = np.maximum(lf.color, 250)  # every froxel mean > 247: none passes the clipping test
    field = fw.froxelize(lf, device=device)
    sigma, info = estimate_noise_sigma(field, return_info=True)
    resid_var, resid_dof = fit_residuals(field)
    var = resid_var.numpy().astype(np.float64)
    dof = resid_dof.numpy().astype(np.float64)
    mean8 = field.numpy("mean_color").astype(np.float64) * 255.0
    use = (dof >= 3) & np.all((mean8 >= 8.0) & (mean8 <= 247.0), axis=1)
    assert use.any() != clipped
    if clipped:
        use = dof >= 1
    a = 2.0 / (9.0 * 3.0 * dof[use])
    q_nu = np.maximum(1.0 - a + normal_quantile(0.2) * np.sqrt(a), 1e-3) ** 3
    expect = float(np.sqrt(np.quantile(var[use] / q_nu, 0.2)))
    assert info["froxels_used"] == int(use.sum())
    assert sigma == pytest.approx(expect, rel=1e-12)


def test_noise_floor_tally_compares_in_float64():
    """σ is stored as float32; the threshold is a Python float: float32(0.1) > 0.1 must count as above."""
    from froxwarp.classification import class_tally
    from froxwarp.kernels import tally as t

    n = 200
    sigma = np.full(n, np.float32(0.1))
    got = class_tally(wp.array(np.ones(n, np.int32)), wp.array(np.full(n, 8, np.int32)),
                      sigma=wp.array(sigma), std_threshold=0.1)
    assert got[t.WELL_OBSERVED] == n and got[t.ABOVE_STD] == n


def _aware_residuals_oracle(field, *, fit_min_rays=6, quadratic_min_rays=12, ridge=1e-3, min_r2=0.9):
    """float64 numpy of the ``aware`` position fit: (channel-mean unbiased residual variance, dof) per froxel."""
    u, v = _positions(field)
    cams = field.cameras
    cxy = (cams.positions[:, :2] - cams.positions[:, :2].mean(axis=0)) / cams.baseline
    cam = field.numpy("ray_camera")
    x8 = field.numpy("ray_color").astype(np.float64) * (255.0 / field.color_scale)
    off = field.numpy("offsets")
    var = np.zeros(field.num_froxels)
    dof = np.zeros(field.num_froxels)
    for f in range(field.num_froxels):
        sl = slice(off[f], off[f + 1])
        m = off[f + 1] - off[f]
        if m < 2:
            continue
        y = x8[sl] - x8[sl].mean(axis=0)
        npar = 1.0
        if m >= fit_min_rays:
            p = np.stack([u[sl], v[sl]], axis=1)
            p = p - p.mean(axis=0)
            c = cxy[cam[sl]] - cxy[cam[sl]].mean(axis=0)
            s_pc, s_cc, s_pp0 = p.T @ c, c.T @ c, p.T @ p
            proj = s_pc @ np.linalg.inv(s_cc + 1e-9 * m * np.eye(2))
            explained = np.diag(proj @ s_pc.T)
            proj = proj * (explained >= min_r2 * np.diag(s_pp0))[:, None]
            pp = p - c @ proj.T
            z = pp
            if m >= quadratic_min_rays:
                q = np.stack([pp[:, 0] ** 2, pp[:, 0] * pp[:, 1], pp[:, 1] ** 2], axis=1)
                z = np.concatenate([pp, q - q.mean(axis=0)], axis=1)
            s = z.T @ z
            a = s + ridge * m * np.eye(z.shape[1])
            y = y - z @ np.linalg.solve(a, z.T @ y)
            npar = 1.0 + np.trace(np.linalg.solve(a, s))
        var[f] = ((y * y).sum(axis=0) / (m - npar)).mean()
        dof[f] = m - npar
    return var, dof


@each_device
def test_aware_position_fit_matches_float64_oracle(device):
    """The kernel's residual variance and effective dof equal the float64 definition: no slope below
    fit_min_rays, a ridge plane on p⊥ (camera-explained components removed) up to quadratic_min_rays, the
    plane plus centred quadratic terms above."""
    rng = np.random.default_rng(8)
    cams = small_cameras()
    froxels, pixels, depths = [], [], []
    for n in list(range(2, 17)) * 3:
        pixels.append(np.stack([rng.integers(20, 24, n), rng.integers(10, 14, n)], axis=1))
        depths.append(rng.uniform(1.0, 3.0, n))
        froxels.append(np.clip(rng.normal(0.5, 0.1, (n, 3)), 0, 1))
    field = field_from_rays(froxels, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32,
                            device=device)
    for quad in (12, 1 << 30):
        var, dof = fit_residuals(field, AwareOptions(quadratic_min_rays=quad))
        want_var, want_dof = _aware_residuals_oracle(field, quadratic_min_rays=quad)
        np.testing.assert_allclose(dof.numpy(), want_dof, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(var.numpy(), want_var, rtol=1e-5, atol=1e-9)
    assert want_dof.max() > 10 and (dof.numpy() > 0).all()


def test_aware_absorbs_texture_curvature():
    """A texture that curves across a froxel's footprint (a blurred line, a falloff: colour quadratic in
    the position) is texture for the quadratic fit (lambertian); the plane alone leaves it in the residual
    (non-lambertian)."""
    rng = np.random.default_rng(11)
    cams = small_cameras()
    grid = fw.FroxelGrid.from_cameras(cams)
    pixels, depths, colors = [], [], []
    for f in range(30):
        target = 10 + f + rng.uniform(-0.5, 0.5, 16)
        pix, z = _rays_at(cams, grid, target)
        pixels.append(pix)
        depths.append(z)
        t = target - (10 + f) - rng.uniform(-0.2, 0.2)
        colors.append(0.3 + np.outer(t, rng.uniform(-20, 20, 3) / 255.0)
                      + np.outer(t * t, rng.uniform(60, 120, 3) / 255.0))
    field = field_from_rays(colors, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32)
    curved = classify(field, method="aware", aware=AwareOptions(noise_sigma=0.5)).numpy()
    plane = classify(field, method="aware", aware=AwareOptions(noise_sigma=0.5, quadratic_min_rays=1 << 30)).numpy()
    assert (curved == L).mean() > 0.9
    assert (plane == L).mean() < 0.5
    with pytest.raises(ValueError, match="quadratic_min_rays"):
        AwareOptions(quadratic_min_rays=7)
    with pytest.raises(ValueError, match="aware options are for method='aware'"):
        classify(field, method="paper", aware=AwareOptions())


@each_device
def test_aware_reuses_the_noise_fit_without_changing_a_bit(device):
    """With σ_n "auto" the classification reads the noise estimator's fit (s²_max, dof) instead of fitting
    again; given the same σ_n it fits from scratch. Both must give the same classes, σ, outlier rays."""
    rng = np.random.default_rng(5)
    lf, _ = plane_lightfield(width=48, height=24, noise=2.5, seed=3)
    color = lf.color.copy()
    color[0, 5, 4:20, 10:30] = np.clip(color[0, 5, 4:20, 10:30].astype(int) + 60, 0, 255)  # one camera's highlight
    color[0, 9, :, ::7] = rng.integers(0, 255, color[0, 9, :, ::7].shape)  # view-dependent streaks
    field = fw.froxelize(lf.replace(color=color), device=device)
    auto = fw.classify(field, method="aware")
    given = fw.classify(field, method="aware", aware=AwareOptions(noise_sigma=auto.noise_sigma))
    assert auto.params["noise_source"] == "estimated" and given.params["noise_source"] == "given"
    for name in ("classes", "sigma", "ray_outlier", "outlier_counts"):
        assert np.array_equal(getattr(auto, name).numpy(), getattr(given, name).numpy()), name
    counts = np.bincount(auto.classes.numpy(), minlength=4)
    assert counts[1] > 0 and counts[2] > 0 and counts[3] > 0  # every branch of the kernel ran
