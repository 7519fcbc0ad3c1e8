"""``classify(method="model")``: known answers, texture is not view dependence, the measured noise model
(per intensity and camera), a float64 oracle of the fit, bad input and extremes (2-3 rays, one camera row,
clipped and HDR colours, a capture without flat regions)."""

import dataclasses

import numpy as np
import pytest
import warp as wp
from devices import each_device
from handbuilt import field_from_rays, plane_lightfield, small_cameras

import froxwarp as fw
from froxwarp.classification import METHODS, FroxelClass, classify
from froxwarp.model_select import ModelOptions, NoiseProfile, estimate_noise_profile

U, L, O, N = (int(c) for c in FroxelClass)
NO_POSITION = ModelOptions(fit_min_rays=1 << 30, quadratic_min_rays=1 << 30, biquadratic_min_rays=1 << 30)


def rays_at(cams, targets_u, cam_ids, v0=5, w0=0.5):
    """Pixels and depths that put each ray (of camera ``cam_ids[q]``) at reference column ``targets_u[q]``."""
    grid = fw.FroxelGrid.from_cameras(cams)
    cu, _ = grid.camera_coefficients(cams)
    a, b, g = cu[cam_ids, 0], cu[cam_ids, 1], cu[cam_ids, 2]
    u = np.round((targets_u - b - g * w0) / a)
    w = w0 + (targets_u - (a * u + b + g * w0)) / g
    return np.stack([u, np.full_like(u, v0)], axis=1).astype(np.int32), 1.0 / w


def scattered(n_froxels, cams, rng, n=16):
    """Pixels and depths of ``n_froxels`` froxels of ``n`` rays (cameras 0, 1, …) at sub-pixel offsets independent
    of the camera, as rays of a real froxel have them."""
    cam_ids = np.arange(n) % cams.num_cameras
    out = [rays_at(cams, 10 + f + rng.uniform(-0.45, 0.45, n), cam_ids) for f in range(n_froxels)]
    return [p for p, _ in out], [z for _, z in out]


def biquadratic(u, v):
    """The position model of a 16-ray froxel: 1, u, v, u², u·v, v², u²·v, u·v², u²·v²."""
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v, u * u * v, u * v * v, u * u * v * v], 1)


def positions(field):
    cu, cv = field.grid.camera_coefficients(field.cameras)
    cam, pix, z = field.numpy("ray_camera"), field.numpy("ray_pixel"), field.numpy("ray_depth").astype(np.float64)
    return cu[cam, 0] * pix[:, 0] + cu[cam, 1] + cu[cam, 2] / z, cv[cam, 0] * pix[:, 1] + cv[cam, 1] + cv[cam, 2] / z


def textured_field(n_froxels, rng, *, view=0.0, noise=1.0, cams=None, texture=40.0, device="cpu"):
    """16-ray froxels (float32 colours on 0-1, sRGB) whose colour is a function of the hit position (a gradient
    of ``texture`` levels per pixel plus curvature) and, with ``view``, of the camera x (± ``view`` levels)."""
    cams = cams or small_cameras()
    n = 16
    cam_ids = np.arange(n) % cams.num_cameras
    x_c = cams.positions[cam_ids, 0] / np.abs(cams.positions[:, 0]).max()
    colors, pixels, depths = [], [], []
    for f in range(n_froxels):
        target = 10 + f + rng.uniform(-0.45, 0.45, n)  # sub-pixel offsets independent of the camera
        pix, z = rays_at(cams, target, cam_ids)
        pixels.append(pix)
        depths.append(z)
        d = target - target.mean()
        g = rng.choice([-1, 1]) * rng.uniform(0.5, 1.0, 3) * texture
        c = 120.0 + np.outer(d, g) + np.outer(d * d, g) + np.outer(x_c, np.full(3, view))
        colors.append((c + rng.normal(0, noise, c.shape)) / 255.0)
    return field_from_rays(colors, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32, device=device)


def test_method_is_registered_and_returns_a_classification():
    assert "model" in METHODS
    lf, band = plane_lightfield(noise=1.0, width=72, height=24)
    field = fw.froxelize(lf, device="cpu")
    c = classify(field, method="model")
    assert c.method == "model" and c.degree is not None and c.degree.shape == c.classes.shape
    assert set(c.params["noise_profile"]) >= {"table", "gain"} and sum(c.counts.values()) == field.num_froxels
    assert sum(c.params["degree_counts"].values()) == field.num_froxels
    cls, deg = c.numpy(), c.degree.numpy()
    from froxwarp.accuracy import froxel_materials

    mat, _ = froxel_materials(field, band)
    full = field.numpy("counts") == 16
    assert (cls[full & (mat == 0)] == L).mean() > 0.98  # flat band
    assert (cls[full & (mat == 1)] == O).mean() > 0.9  # camera 5 80 levels brighter: one outlier ray
    ramp = full & (mat == 2)
    assert (cls[ramp] == N).mean() > 0.98 and (deg[ramp] == 1).mean() > 0.9  # colour linear in the camera x
    assert (deg[cls == L] == 0).all()


def test_texture_is_not_view_dependence():
    """A colour that depends on where a ray hits the froxel is lambertian with the hit position as a covariate,
    view dependence at independent hit positions is found, and without the covariate texture is mistaken for
    view dependence."""
    rng = np.random.default_rng(7)
    textured = textured_field(60, rng)
    assert (classify(textured, method="model").numpy() == L).mean() > 0.98
    # without the covariate (noise as measured with it): the texture is taken for view dependence
    profile = estimate_noise_profile(textured)
    no_position = dataclasses.replace(NO_POSITION, noise=profile)
    assert (classify(textured, method="model", model=no_position).numpy() >= O).mean() > 0.9
    assert (classify(textured, method="paper").numpy() >= O).mean() > 0.9
    viewed = textured_field(60, rng, view=12.0)
    c = classify(viewed, method="model", model=ModelOptions(noise=profile))  # the noise of the lambertian field
    assert (c.numpy() == N).mean() > 0.95 and (c.degree.numpy() == 1).mean() > 0.8


@each_device
def test_position_fit_matches_float64_oracle(device):
    """σ = max-channel √(RSS / (m − k)) of the weighted position model (gains from the noise profile) equals a
    numpy weighted least-squares fit."""
    rng = np.random.default_rng(11)
    cams = small_cameras()
    field = textured_field(30, rng, noise=3.0, cams=cams, texture=10.0, device=device)
    gain = rng.uniform(0.5, 2.0, cams.num_cameras)
    profile = NoiseProfile(np.full((3, 16), 4.0), gain)
    c = classify(field, method="model", model=ModelOptions(noise=profile))
    u, v = positions(field)
    off = field.numpy("offsets")
    x = field.numpy("ray_color").astype(np.float64) * 255.0
    w = 1.0 / gain[field.numpy("ray_camera")]
    want = []
    for f in range(field.num_froxels):
        s = slice(off[f], off[f + 1])
        uu, vv = u[s] - u[s].mean(), v[s] - v[s].mean()
        a = biquadratic(uu, vv)
        sw = np.sqrt(w[s])[:, None]
        coef, *_ = np.linalg.lstsq(a * sw, x[s] * sw, rcond=None)
        rss = (((x[s] - a @ coef) ** 2) * w[s][:, None]).sum(0)
        want.append(np.sqrt(rss.max() / (a.shape[0] - a.shape[1])))
    np.testing.assert_allclose(c.sigma.numpy(), want, rtol=1e-4)


def wilson_hilferty_ratio(dof, z):
    a = 2.0 / (9.0 * dof)
    return np.maximum(1.0 - a + z * np.sqrt(a), 0.0) ** 3


def test_fit_test_matches_its_definition():
    """LAMBERTIAN exactly where every channel's RSS / (m − k) of the position model ≤ tol² + var · χ²_dof(z) / dof
    (Wilson–Hilferty, z = Φ⁻¹(1 − α/3)), on froxels whose noise straddles the limit (τσ = tol: one path)."""
    from froxwarp.aware import normal_quantile

    rng = np.random.default_rng(21)
    cams = small_cameras()
    n, nf, var, tol = 16, 300, 1.0, 0.5
    pixels, depths = scattered(nf, cams, rng, n)
    colors = [(100.0 + rng.normal(0, 1, (n, 3)) * s) / 255.0 for s in np.linspace(0.6, 2.2, nf)]
    field = field_from_rays(colors, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32)
    options = ModelOptions(noise=NoiseProfile(np.full((3, 16), var), np.ones(16)), tolerance=tol)
    c = classify(field, method="model", model=options, std_threshold=tol)
    u, v = positions(field)
    x = field.numpy("ray_color").astype(np.float64) * 255.0
    z = normal_quantile(1.0 - options.alpha / 3.0)
    want = []
    for f in range(nf):
        s = slice(f * n, (f + 1) * n)
        uu, vv = u[s] - u[s].mean(), v[s] - v[s].mean()
        a = biquadratic(uu, vv)
        coef, *_ = np.linalg.lstsq(a, x[s], rcond=None)
        rss = ((x[s] - a @ coef) ** 2).sum(0)
        dof = n - a.shape[1]
        want.append(bool(np.all(rss / dof <= tol * tol + var * wilson_hilferty_ratio(dof, z))))
    got = c.numpy() == L
    assert 0.2 < np.mean(want) < 0.8  # the froxels straddle the limit
    np.testing.assert_array_equal(got, want)


def test_noise_profile_measures_intensity_and_camera():
    """Poisson-Gaussian noise (variance 0.5 + 0.03 · value levels²) and one camera 4x noisier are measured back."""
    rng = np.random.default_rng(3)
    cams = small_cameras()
    gain = np.ones(cams.num_cameras)
    gain[3] = 4.0
    froxels = []
    for level in np.repeat(np.linspace(20, 235, 24), 50):
        var = (0.5 + 0.03 * level) * gain[np.arange(16)]
        froxels.append((level + rng.normal(0, 1, (16, 3)) * np.sqrt(var)[:, None]) / 255.0)
    pixels, depths = scattered(len(froxels), cams, rng)
    field = field_from_rays(froxels, cameras=cams, color_dtype=np.float32, pixels=pixels, depth=depths)
    profile = estimate_noise_profile(field)
    for level in (50.0, 120.0, 200.0):
        want = np.sqrt(0.5 + 0.03 * level)
        assert abs(profile.std_at(level) / want - 1) < 0.2, (level, profile.std_at(level), want)
    assert abs(profile.gain[3] / 4.0 - 1) < 0.3 and np.all(np.abs(np.delete(profile.gain, 3) - 1) < 0.2)
    flat = estimate_noise_profile(field, options=ModelOptions(per_intensity=False, per_camera=False))
    assert np.ptp(flat.table, axis=1).max() == 0 and np.all(flat.gain == 1)
    # ... and the classification uses them: the noisy camera does not make its rays outliers
    c = classify(field, method="model")
    assert (c.numpy() == L).mean() > 0.97


def test_noise_measured_on_a_sample_of_a_large_field():
    """``noise_froxels`` below the field's froxels: every k-th froxel is measured, and the profile stays close."""
    rng = np.random.default_rng(13)
    field = textured_field(400, rng, noise=2.0)
    full = estimate_noise_profile(field)
    part = estimate_noise_profile(field, options=ModelOptions(noise_froxels=150))
    assert full.info["froxels_sampled"] == 400 and part.info["froxels_sampled"] == 134  # every 3rd
    assert abs(part.std_at(120.0) / full.std_at(120.0) - 1) < 0.15


def test_noise_from_a_capture_without_flat_regions():
    """Every froxel textured (no flat region anywhere): the position model absorbs the texture and the noise
    (σ = 2 levels) is measured within 20 %."""
    rng = np.random.default_rng(5)
    field = textured_field(400, rng, noise=2.0)
    profile = estimate_noise_profile(field)
    assert abs(profile.std_at(120.0) / 2.0 - 1) < 0.2, profile.std_at(120.0)


def test_two_and_three_ray_froxels():
    field = field_from_rays([np.full((2, 3), 90), [[90, 90, 90], [150, 150, 150]], np.full((3, 3), 60),
                             [[60, 60, 60], [60, 60, 60], [200, 200, 200]], np.full((1, 3), 10)])
    c = classify(field, method="model", model=ModelOptions(noise=NoiseProfile(np.ones((3, 16)), np.ones(16))))
    cls, deg = c.numpy(), c.degree.numpy()
    assert cls[0] == L and cls[2] == L and cls[4] == U
    assert cls[1] == N and deg[1] == -1  # two rays: no direction model to choose, the class's default
    assert cls[3] in (O, N) and np.isfinite(c.sigma.numpy()).all()


def test_one_camera_row_is_rank_deficient_and_says_so():
    """All rays from one camera row: the direction model has rank 1 (x only); a colour change along x is still
    found, the result says the direction model was reduced."""
    rng = np.random.default_rng(9)
    cams = small_cameras()
    n = 16
    cam_ids = np.arange(n) % 4  # cameras 0-3: the top row
    x_c = cams.positions[cam_ids, 0] / np.abs(cams.positions[:, 0]).max()
    colors, pixels, depths = [], [], []
    for f in range(40):
        target = 10 + f + rng.uniform(-0.45, 0.45, n)
        pix, z = rays_at(cams, target, cam_ids)
        pixels.append(pix)
        depths.append(z)
        colors.append((120.0 + np.outer(x_c, [15, 15, 15]) + rng.normal(0, 1, (n, 3))) / 255.0)
    field = field_from_rays(colors, cameras=cams, pixels=pixels, depth=depths, color_dtype=np.float32)
    camera = np.repeat(cam_ids[None], 40, 0).ravel()
    field.ray_camera = wp.array(camera.astype(np.int32), dtype=wp.int32, device="cpu")
    c = classify(field, method="model", model=ModelOptions(noise=NoiseProfile(np.ones((3, 16)), np.ones(16))))
    assert c.params["rank_deficient_froxels"] == 40 and any("rank-deficient" in w for w in c.warnings)
    assert (c.numpy() == N).all() and (c.degree.numpy() == 1).mean() > 0.8


def test_clipped_and_saturated_colours():
    rng = np.random.default_rng(4)
    froxels = [np.clip(rng.uniform(40, 200) + rng.normal(0, 2, (16, 3)), 0, 255).round() for _ in range(300)]
    white = [np.full((16, 3), 255) for _ in range(50)]
    highlight = []
    for _ in range(20):
        rays = np.clip(150 + rng.normal(0, 2, (16, 3)), 0, 255).round()
        rays[3] = 255
        highlight.append(rays)
    field = field_from_rays(froxels + white + highlight)
    c = classify(field, method="model")
    cls = c.numpy()
    assert (cls[:300] == L).mean() > 0.97 and (cls[300:350] == L).all()
    assert (cls[350:] == O).mean() > 0.9
    assert 1.5 < c.params["noise_profile"]["table"][1][8] ** 0.5 < 2.6  # clipped froxels left out of the estimate


def test_hdr_values_far_above_white():
    """Linear colour 5-20 x white (display 500-900 levels) with 0.3 % noise: lambertian; a ±25 % change with the
    camera: non-lambertian."""
    rng = np.random.default_rng(8)
    cams = small_cameras()
    x_c = cams.positions[np.arange(16), 0] / np.abs(cams.positions[:, 0]).max()
    flat = [rng.uniform(5, 20) * (1 + rng.normal(0, 0.003, (16, 3))) for _ in range(200)]
    view = [rng.uniform(5, 20) * (1 + 0.25 * np.outer(x_c, [1, 1, 1])) for _ in range(40)]
    pixels, depths = scattered(240, cams, rng)
    field = field_from_rays(flat + view, cameras=cams, color_dtype=np.float32, pixels=pixels, depth=depths)
    field.color_encoding = "linear"
    c = classify(field, method="model")
    cls = c.numpy()
    # every display value above 240 shares the noise table's last bin: HDR noise that grows with the value is
    # modelled by one variance there (measured: 89.5 % of the flat froxels lambertian)
    assert (cls[:200] == L).mean() > 0.85 and (cls[200:] >= O).all()
    assert any("brighter than display white" in w for w in c.warnings)


def test_no_residual_dof_anywhere_is_said():
    field = field_from_rays([np.full((1, 3), 30)] * 5)
    c = classify(field, method="model")
    assert (c.numpy() == U).all() and any("no froxel had residual degrees of freedom" in w for w in c.warnings)


@pytest.mark.parametrize("kwargs, match", [
    ({"tolerance": -1.0}, "tolerance"),
    ({"alpha": 0.0}, "alpha"),
    ({"alpha_direction": 1.0}, "alpha_direction"),
    ({"fit_min_rays": 3}, "fit_min_rays"),
    ({"quadratic_min_rays": 6}, "quadratic_min_rays"),
    ({"biquadratic_min_rays": 9}, "biquadratic_min_rays"),
    ({"min_dof": 0}, "min_dof"),
    ({"collinear_r2": 1.0}, "collinear_r2"),
    ({"noise": 2.0}, "noise"),
    ({"quantile": 1.5}, "quantile"),
    ({"noise_froxels": 0}, "noise_froxels"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ModelOptions(**kwargs)


def test_bad_input():
    field = field_from_rays([np.full((4, 3), 30)])
    with pytest.raises(ValueError, match="model options are for method='model'"):
        classify(field, method="aware", model=ModelOptions())
    with pytest.raises(ValueError, match="noise table"):
        NoiseProfile(np.ones((3, 4)), np.ones(16))
    with pytest.raises(ValueError, match="noise gains"):
        NoiseProfile(np.ones((3, 16)), np.zeros(16))
    with pytest.raises(ValueError, match="camera gains"):
        classify(field, method="model", model=ModelOptions(noise=NoiseProfile(np.ones((3, 16)), np.ones(4))))


def test_gaussians_export_the_chosen_model():
    """``froxels_to_gaussians`` fits each froxel at the degree ``method="model"`` chose (capped by its cameras)."""
    from froxwarp.gaussians import froxels_to_gaussians

    lf, _ = plane_lightfield(noise=1.0, width=72, height=24)
    field = fw.froxelize(lf, device="cpu")
    c = classify(field, method="model")
    scene = froxels_to_gaussians(field, classification=c)
    chosen = c.degree.numpy()[scene.froxel]
    feasible = np.floor(np.sqrt(field.numpy("camera_counts")[scene.froxel])).astype(int) - 1
    cls = c.numpy()[scene.froxel]
    want = np.where(chosen >= 0, chosen, np.where(cls == N, 3, 0))
    np.testing.assert_array_equal(scene.froxel_degree, np.minimum(want, np.minimum(feasible, 3)))
    assert (scene.froxel_degree == 1).sum() > 0 and (scene.froxel_degree == 0).sum() > 0


def test_cli_method_model(tmp_path):
    """``froxwarp stats --method model`` classifies with the model method (one JSON line, the classification's
    method and degree histogram)."""
    import io
    import json

    from froxwarp import cli
    from froxwarp.io.store import save_field

    lf, _ = plane_lightfield(noise=1.0, width=48, height=24)
    save_field(tmp_path / "plane.froxel", fw.froxelize(lf, device="cpu"))
    out, err = io.StringIO(), io.StringIO()
    code = cli.main(["stats", str(tmp_path / "plane.froxel"), "--out-dir", str(tmp_path / "stats"), "--method", "model",
                     "--no-figures", "--device", "cpu", "--json"], stdout=out, stderr=err)
    assert code == 0, err.getvalue()
    data = json.loads(out.getvalue().strip().splitlines()[-1])
    assert data["classification"]["method"] == "model"
    assert sum(data["classification"]["params"]["degree_counts"].values()) == data["classification"]["froxels"]


def test_cli_3dgs_export_uses_the_model_degrees(tmp_path):
    """``froxwarp ply --format 3dgs --method model`` writes what the library exports for that classification."""
    import io

    from froxwarp import cli
    from froxwarp.gaussians import froxels_to_gaussians, read_3dgs_ply
    from froxwarp.io.store import save_field

    lf, _ = plane_lightfield(noise=1.0, width=48, height=24)
    field = fw.froxelize(lf, device="cpu")
    save_field(tmp_path / "plane.froxel", field)
    code = cli.main(["ply", str(tmp_path / "plane.froxel"), "-o", str(tmp_path / "plane.ply"), "--format", "3dgs",
                     "--method", "model", "--device", "cpu"], stdout=io.StringIO(), stderr=io.StringIO())
    assert code == 0
    want = froxels_to_gaussians(field, classification=classify(field, method="model"))
    got = read_3dgs_ply(tmp_path / "plane.ply")
    assert len(got) == len(want) and got.degree == want.degree
    np.testing.assert_allclose(got.sh, want.sh, atol=1e-6)


def _has_fma() -> bool:
    """Whether this CPU has fused multiply-add instructions (x86 "fma" flag; every arm64 CPU has them)."""
    import platform

    if platform.machine().lower() in ("aarch64", "arm64"):
        return True
    try:
        with open("/proc/cpuinfo") as f:
            return " fma" in f.read()
    except OSError:
        return False


def _profile_built_with(field, **module_options):
    """The noise profile and model classification of ``field`` with the model kernels compiled with
    ``module_options`` (restored afterwards)."""
    from froxwarp.kernels import model_select as km

    saved = {k: wp.get_module_options(km)[k] for k in module_options}
    wp.set_module_options(module_options, module=km)
    try:
        profile = estimate_noise_profile(field)
        c = classify(field, method="model", assign=False, model=ModelOptions(noise=profile))
        return profile, c.numpy(), c.sigma.numpy(), c.ray_outlier.numpy()
    finally:
        wp.set_module_options(saved, module=km)


def test_noise_profile_does_not_depend_on_fma_contraction():
    """CPU ↔ CUDA agreement of the model method (issue 29): its noise profile is a discrete function of float64 fits
    (the exact-fit test, log2 histogram bins, quantiles), so the arithmetic must be the same on every device. CUDA's
    NVRTC contracts a·b + c into an FMA unless told not to; the model kernels are compiled with ``fuse_fp`` off.

    The noisy planes field of ``benchmarks/device_agreement.py`` (input "2") has an exact fit (froxel 2681: 8 rays
    at 6 distinct hit positions, blue equal at the repeated ones) whose residual g_yy − Σ L_yj² cancels to 0
    without FMA and to rounding noise > 0 with it: one extra sample in the lowest log bin moved the blue table's
    5 % quantile down a bin (5.907 → 5.417 levels² in bins 0-2), and with it the camera gains and σ of 3978 of
    4017 froxels. Here the CPU emulates CUDA's default: the kernels built with FMA contraction
    (``-ffp-contract=fast``) must give that different profile (so this field exercises the bug), and built with
    contraction off explicitly the same bits as the shipped build."""
    from froxwarp.kernels import model_select as km

    assert wp.get_module_options(km)["fuse_fp"] is False
    lf, _ = plane_lightfield(noise=2.0, width=96, height=32, seed=1)
    field = fw.froxelize(lf, device="cpu")
    shipped = _profile_built_with(field)
    flags = wp.config.cpu_compiler_flags or ""
    strict = _profile_built_with(field, fuse_fp=False, cpu_compiler_flags=flags + " -ffp-contract=off")
    assert np.array_equal(strict[0].table, shipped[0].table) and np.array_equal(strict[0].gain, shipped[0].gain)
    for a, b in zip(strict[1:], shipped[1:]):
        assert np.array_equal(a, b)
    if not _has_fma() or "-march=native" not in flags:
        pytest.skip("no FMA instructions in this CPU build: CUDA's contraction cannot be emulated")
    fused = _profile_built_with(field, fuse_fp=True, cpu_compiler_flags=flags + " -ffp-contract=fast")
    assert fused[0].info["froxel_channel_samples"] == shipped[0].info["froxel_channel_samples"] + 1
    assert not np.array_equal(fused[0].table, shipped[0].table)
    assert np.allclose(shipped[0].table[2, :3], 2.0 ** ((180.5) / 8 - 20))  # log bin 180 without FMA (the CPU's)


def test_log_bins_are_decided_by_comparisons():
    """The noise samples' log2 bins come from comparisons with host-made float64 edges (``log_bin``), not from
    ``log2`` (whose last bit differs between the CPU's and CUDA's maths libraries): a value exactly at an edge is
    in that bin, one ulp below it in the bin before, on either side of the clamped ends too."""
    from froxwarp.kernels import model_select as km

    @wp.kernel
    def bins(values: wp.array(dtype=wp.float64), edges: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.int32)):
        i = wp.tid()
        out[i] = km.log_bin(values[i], edges)

    edges = km.log_bin_edges()
    assert edges.shape == (km.LOG_BINS,) and np.all(np.diff(edges) > 0) and edges[160] == 1.0
    values = np.concatenate([edges, np.nextafter(edges, 0.0), np.nextafter(edges, np.inf), [1e-300, 1e300]])
    out = wp.empty(values.size, dtype=wp.int32, device="cpu")
    wp.launch(bins, dim=values.size, inputs=[wp.array(values, dtype=wp.float64, device="cpu"),
                                             wp.array(edges, dtype=wp.float64, device="cpu")], outputs=[out],
              device="cpu")
    want = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, km.LOG_BINS - 1)
    np.testing.assert_array_equal(out.numpy(), want)
    k = np.arange(km.LOG_BINS)
    np.testing.assert_array_equal(out.numpy()[: km.LOG_BINS], k)
    np.testing.assert_array_equal(out.numpy()[km.LOG_BINS : 2 * km.LOG_BINS], np.maximum(k - 1, 0))
