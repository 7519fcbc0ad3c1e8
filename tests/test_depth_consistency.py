"""Cross-view depth consistency (froxwarp.depth_consistency): kernels against a numpy oracle, exact depth
kept, planted spikes flagged and rebinned, noise reduced and estimated, occlusion edges spared, invalid
rays kept invalid, determinism."""

import numpy as np
import pytest
from devices import each_device

import froxwarp as fw
from froxwarp import depth_consistency as dc

SPACING, FX, W, H = 0.07, 100.0, 96, 64
Z_FRONT, Z_BACK = 1.5, 4.0


def two_plane_lightfield(rows=4, cols=4):
    """4×4 cameras: a textured back plane at 4 m and a front rectangle at 1.5 m (occlusion edges).

    Returns (light field, front mask (N, H, W), slices per inverse metre of the native raster)."""
    cams = fw.CameraArray(rows, cols, spacing=SPACING, width=W, height=H, fx=FX)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    depth = np.empty((len(cams), H, W), np.float32)
    color = np.empty((len(cams), H, W, 3), np.uint8)
    front = np.empty((len(cams), H, W), bool)
    for k in range(len(cams)):
        dx, dy = (u - cams.cx[k]) / FX, (v - cams.cy[k]) / FX
        x0, y0 = cams.positions[k, :2]
        xf, yf = x0 + dx * Z_FRONT, y0 + dy * Z_FRONT
        f = (xf > -0.30) & (xf < 0.10) & (yf > -0.20) & (yf < 0.15)
        z = np.where(f, Z_FRONT, Z_BACK)
        xs, ys = x0 + dx * z, y0 + dy * z
        for ch in range(3):
            color[k, ..., ch] = (127 + 100 * np.sin(7.0 * xs + 3.0 * ch) * np.cos(5.0 * ys)).astype(np.uint8)
        depth[k], front[k] = z, f
    grid = fw.FroxelGrid.from_cameras(cams)
    return fw.LightField(cams, color, depth), front, grid.fx_ref * grid.baseline


def with_slices(lf, spw, delta):
    """The light field with ``delta`` slices added to every ray's disparity (≤ 0 → background)."""
    d = spw / lf.depth.astype(np.float64) + delta
    z = np.where(d > 0, spw / np.maximum(d, 1e-12), np.inf).astype(np.float32)
    return lf.replace(depth=z)


def slice_error(lf, truth, spw):
    a, b = lf.depth.astype(np.float64), truth.depth.astype(np.float64)
    return np.abs(spw / a - spw / b)


# -- numpy oracle of the votes (float32 like the kernel) -------------------------------------------------

def oracle_votes(lf, tol, neighbours, spw):
    cams = lf.cameras
    depth = lf.depth[0]
    n, h, w_ = depth.shape
    inv = np.where(depth > 0, np.float32(1) / np.where(depth > 0, depth, 1), np.float32(-1)).astype(np.float32)
    v, u = np.mgrid[0:h, 0:w_].astype(np.float32)
    out = np.zeros((n, h, w_, 3), np.int32)
    f32 = np.float32
    for a in range(n):
        wa = inv[a]
        for b in neighbours[a]:
            ub = (f32(cams.fx[b]) / f32(cams.fx[a]) * (u - f32(cams.cx[a])) + f32(cams.cx[b])
                  + f32(cams.fx[b]) * (f32(cams.positions[a, 0]) - f32(cams.positions[b, 0])) * wa)
            vb = (f32(cams.fy[b]) / f32(cams.fy[a]) * (v - f32(cams.cy[a])) + f32(cams.cy[b])
                  + f32(cams.fy[b]) * (f32(cams.positions[a, 1]) - f32(cams.positions[b, 1])) * wa)
            inside = (ub >= -0.5) & (ub < w_ - 0.5) & (vb >= -0.5) & (vb < h - 0.5) & (wa >= 0)
            u0, v0 = np.floor(ub).astype(np.int64), np.floor(vb).astype(np.int64)
            best = np.full(wa.shape, -1.0, np.float32)
            gap = np.full(wa.shape, np.inf, np.float32)
            for dv in (0, 1):
                for du in (0, 1):
                    wb = inv[b][np.clip(v0 + dv, 0, h - 1), np.clip(u0 + du, 0, w_ - 1)]
                    g = np.abs(wb - wa)
                    take = (wb >= 0) & (g < gap)
                    best, gap = np.where(take, wb, best), np.where(take, g, gap)
            found = inside & (best >= 0)
            delta = (best - wa) * f32(spw)
            out[a, ..., 0] += found & (np.abs(delta) <= tol)
            out[a, ..., 1] += found & (delta > tol)
            out[a, ..., 2] += found & (delta < -tol)
    return out


@pytest.fixture(scope="module")
def scene():
    return two_plane_lightfield()


@each_device
def test_votes_match_numpy_oracle(scene, device):
    lf, _, spw = scene
    rng = np.random.default_rng(1)
    noisy = with_slices(lf, spw, rng.normal(0, 0.7, lf.depth.shape) + (rng.random(lf.depth.shape) < 0.03) * 20.0)
    r = dc.check_depth(noisy, mode="flag", tolerance=1.0, device=device)
    expect = oracle_votes(noisy, np.float32(1.0), r.neighbours, spw)
    same = np.all(r.votes[0].astype(np.int32) == expect, axis=-1)
    assert same.mean() >= 0.999, f"{(~same).sum()} of {same.size} rays disagree with the oracle"
    a, o, c = (expect[..., i] for i in range(3))
    contradicted = (c > 0) & (a < 2)
    flagged = np.isnan(r.lightfield.depth[0])
    assert (flagged == contradicted).mean() >= 0.999
    assert r.counts["contradicted"] == int(flagged.sum()) == r.flagged


@each_device
def test_exact_depth_keeps_almost_every_ray(scene, device):
    lf, front, spw = scene
    for mode in dc.MODES:
        r = dc.check_depth(lf, mode=mode, device=device)
        assert r.tolerance == 1.0 and r.sigma < 0.05
        # measured: no ray flagged on this scene in any mode (bound with room: 0.1 %)
        assert r.flagged <= 0.001 * lf.num_rays, (mode, r.counts)
        assert slice_error(r.lightfield, lf, spw)[np.isfinite(r.lightfield.depth)].max() < 0.05
    r = dc.check_depth(lf, mode="flag", device=device)
    assert r.counts["consistent"] >= 0.97 * lf.num_rays, r.counts


@each_device
def test_occlusion_edges_are_not_flagged_en_masse(scene, device):
    lf, front, spw = scene
    edge = np.zeros_like(front)
    for k in range(front.shape[0]):  # back-plane rays within 3 px of the front rectangle
        f = front[k]
        near = np.zeros_like(f)
        for d in range(-3, 4):
            near |= np.roll(f, d, axis=0) | np.roll(f, d, axis=1)
        edge[k] = near & ~f
    r = dc.check_depth(lf, mode="flag", device=device)
    flagged = np.isnan(r.lightfield.depth[0])
    assert edge.sum() > 2000
    assert flagged[edge].mean() <= 0.01
    assert r.counts["occluded"] == 0  # eight voters around: some neighbour always sees a disoccluded ray
    # one voter: the disocclusion strips are occluded-only, kept unless asked for; asked for, they stay few
    r1 = dc.check_depth(lf, mode="flag", neighbours=1, device=device)
    assert r1.counts["occluded"] > 500 and r1.flagged == r1.counts["contradicted"] <= 0.001 * lf.num_rays
    r2 = dc.check_depth(lf, mode="flag", neighbours=1, flag_occluded=True, device=device)
    assert r2.flagged == r1.counts["occluded"] + r1.counts["contradicted"] <= 0.05 * lf.num_rays
    assert np.isnan(r2.lightfield.depth[0])[edge].mean() > 0.1


def planted_spikes(lf, spw, front, *, sign, seed=2, fraction=0.02):
    """Spikes of sign · (5–40) slices on random rays in the interior of the front rectangle and the back plane."""
    rng = np.random.default_rng(seed)
    interior = np.zeros_like(front)
    for k in range(front.shape[0]):
        f = front[k]
        grown = f.copy()
        for d in range(-6, 7):
            grown |= np.roll(f, d, axis=0) | np.roll(f, d, axis=1)
        shrunk = f.copy()
        for d in range(-6, 7):
            shrunk &= np.roll(f, d, axis=0) & np.roll(f, d, axis=1)
        interior[k] = shrunk | ~grown
    interior[:, :6], interior[:, -6:], interior[:, :, :6], interior[:, :, -6:] = False, False, False, False
    pick = interior & (rng.random(front.shape) < fraction)
    delta = np.zeros(lf.depth.shape)
    delta[0][pick] = sign * rng.uniform(5.0, 40.0, int(pick.sum()))
    return with_slices(lf, spw, delta), pick


@each_device
def test_planted_spikes_are_flagged(scene, device):
    lf, front, spw = scene
    near, pick = planted_spikes(lf, spw, front, sign=+1)
    r = dc.check_depth(near, mode="flag", device=device)
    assert pick.sum() > 300
    flagged = np.isnan(r.lightfield.depth[0])
    assert flagged[pick].mean() >= 0.98  # a nearer depth is refuted by the neighbours that see past it
    assert flagged[~pick].mean() <= 0.002
    far, pick = planted_spikes(lf, spw, front, sign=-1, seed=3)
    r = dc.check_depth(far, mode="flag", device=device)
    assert np.isnan(r.lightfield.depth[0])[pick].mean() <= 0.1  # farther looks like occlusion ...
    r = dc.check_depth(far, mode="flag", flag_occluded=True, device=device)
    flagged = np.isnan(r.lightfield.depth[0])
    assert flagged[pick].mean() >= 0.9  # ... which flag_occluded catches
    assert flagged[~pick].mean() <= 0.02


@each_device
def test_rebin_brings_spikes_back(scene, device):
    lf, front, spw = scene
    near, pick = planted_spikes(lf, spw, front, sign=+1)
    r = dc.check_depth(near, mode="rebin", device=device)
    err = slice_error(r.lightfield, lf, spw)[0]
    fixed = np.isfinite(err) & (err <= r.tolerance)
    assert fixed[pick].mean() >= 0.95, r.counts
    assert r.counts["rebinned"] >= 0.95 * pick.sum()
    untouched = ~pick
    np.testing.assert_array_equal(r.lightfield.depth[0][untouched & (r.status[0] == 0)],
                                  near.depth[0][untouched & (r.status[0] == 0)])


@each_device
def test_denoise_reduces_gaussian_noise(scene, device):
    lf, _, spw = scene
    rng = np.random.default_rng(4)
    noisy = with_slices(lf, spw, rng.normal(0.0, 1.0, lf.depth.shape))
    sigma = dc.estimate_depth_noise(noisy, device=device)
    assert 0.9 <= sigma <= 1.3  # σ = 1 slice; occlusion pairs add a little
    assert dc.estimate_depth_noise(lf, device=device) < 0.05
    before = slice_error(noisy, lf, spw)
    r = dc.check_depth(noisy, mode="denoise", device=device)
    after = slice_error(r.lightfield, lf, spw)
    ok = np.isfinite(after)
    assert ok.mean() >= 0.995
    rms_before, rms_after = np.sqrt((before**2).mean()), np.sqrt((after[ok] ** 2).mean())
    assert rms_after <= 0.7 * rms_before, (rms_before, rms_after)
    # rebin alone leaves Gaussian noise where it is (it only touches contradicted rays)
    r = dc.check_depth(noisy, mode="rebin", device=device)
    assert np.sqrt(np.nanmean(slice_error(r.lightfield, lf, spw) ** 2)) >= 0.9 * rms_before


@each_device
def test_invalid_rays_stay_invalid_and_counted(scene, device):
    lf, _, spw = scene
    depth = lf.depth.copy()
    depth[0, 5, 10, 10:20] = np.nan
    depth[0, 6, 30, 40:45] = -1.0
    depth[0, 7, 0, 0] = -np.inf
    bad = lf.replace(depth=depth)
    for mode in dc.MODES:
        r = dc.check_depth(bad, mode=mode, device=device)
        assert r.counts["invalid"] == 16
        out = r.lightfield.depth
        assert not np.any(out[~(depth > 0)] > 0)
        assert r.lightfield.num_invalid_rays == 16 + r.flagged
        field = fw.froxelize(r.lightfield, device=device)
        assert field.num_invalid_rays == 16 + r.flagged
        field.check_invariants()


@each_device
def test_identical_run_to_run(scene, device):
    lf, front, spw = scene
    rng = np.random.default_rng(5)
    noisy = with_slices(lf, spw, rng.normal(0, 1.0, lf.depth.shape) + (rng.random(lf.depth.shape) < 0.02) * 25.0)
    a = dc.check_depth(noisy, mode="denoise", device=device)
    b = dc.check_depth(noisy, mode="denoise", device=device)
    np.testing.assert_array_equal(a.lightfield.depth, b.lightfield.depth)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.votes, b.votes)
    assert a.counts == b.counts


def test_neighbours_and_depth_scale_and_errors(scene):
    lf, _, _ = scene
    nb = dc.neighbour_cameras(lf.cameras, 4)
    assert sorted(nb[5].tolist()) == [1, 4, 6, 9]
    assert nb[0].tolist() == [1, 4, 5, 2]  # two at one spacing, the diagonal, then the lower index of two at 2
    assert dc.neighbour_cameras(lf.cameras, 99).shape == (16, 15)
    assert dc.suggest_depth_scale(0.0) == 1.0
    assert dc.suggest_depth_scale(0.75) == 2.0
    assert dc.suggest_depth_scale(1.0) == 2.0
    assert dc.suggest_depth_scale(3.0) == 8.0
    assert dc.suggest_depth_scale(100.0) == 16.0
    with pytest.raises(ValueError, match="mode"):
        dc.check_depth(lf, mode="fix")
    with pytest.raises(ValueError, match="tolerance"):
        dc.check_depth(lf, tolerance=-1.0)
    with pytest.raises(ValueError, match="sigma"):
        dc.suggest_depth_scale(float("nan"))
    with pytest.raises(ValueError, match="neighbours"):
        dc.neighbour_cameras(lf.cameras, 0)
