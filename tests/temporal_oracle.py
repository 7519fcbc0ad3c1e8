"""numpy oracles of the 5D video path, used only by the tests (issue 25).

:func:`temporal_oracle` is :func:`froxwarp.classify_temporal` and :func:`reduce_temporal_oracle` is
:func:`froxwarp.reduce_temporal`, each written from the module docstrings (:mod:`froxwarp.temporal`,
:mod:`froxwarp.kernels.temporal`, :mod:`froxwarp.temporal_reduction`, :mod:`froxwarp.kernels.temporal_reduce`)
and the paper's section 4 / fig. 9, per point and per froxel in plain loops, in float64. They take the
field, its classification (surface classes and outlier rays) and, for the reduction, the 4D reduction of the
field (``fw.reduce``: its own oracle tests live in tests/test_reduce.py); nothing else of the product.

:func:`video_lightfield` builds a small light-field video whose regions are, by construction, lambertian,
view-dependent, bright in one camera, changing colour over time, moving (appearing and vanishing), or at
infinity; :func:`time_field` builds a field directly from per-(point, frame, phase) ray lists.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import warp as wp

import froxwarp as fw
from froxwarp.classification import FroxelClass
from froxwarp.kernels.keys import WINDOW_SLICE
from froxwarp.temporal import TemporalClass, TemporalState

COLOR_CHANGED, OCCUPANCY_CHANGED = 1, 2  # point_flags bits (froxwarp.temporal's docstring)


# -- inputs ------------------------------------------------------------------------------------------------


def video_lightfield(pattern: str = "sync", *, frames: int = 3, dtype=np.uint8, rows: int = 3, cols: int = 3,
                     width: int = 24, height: int = 16, seed: int = 0) -> fw.LightField:
    """A light-field video of a textured back plane (z = 2 m, its top rows at infinity) and a square at
    z = 1.1 m that moves right by 0.12 m a frame, with labels (the region ids below).

    Regions of the back plane (by the world point): 0 a checker texture (lambertian), 1 its colour ramps with
    the camera's x (view-dependent), 2 camera 4 sees it 90 levels brighter (one outlier camera), 3 its colour
    rises 25 levels a frame (changing), 4 sky (depth inf, constant colour); 5 the moving square. Sparse ±1
    colour noise and ±0.5 % depth noise (seeded, within a depth slice) vary the spreads and depth ranges. ``dtype`` uint8 (sRGB) or float (linear, 0–1).
    """
    cams = fw.CameraArray(rows, cols, spacing=0.1, width=width, height=height, fx=24.0).with_trigger_pattern(pattern)
    rng = np.random.default_rng(seed)
    n = cams.num_cameras
    color = np.zeros((frames, n, height, width, 3))
    depth = np.zeros((frames, n, height, width), np.float32)
    label = np.zeros((frames, n, height, width), np.int32)
    for t in range(frames):
        for c, cam in enumerate(cams):
            pix = cam.pixel_grid()
            back = cam.back_project(pix, np.full((height, width), 2.0))
            x, y = back[..., 0], back[..., 1]
            region = np.where(x > 0.45, 1, np.where(y > 0.3, 2, np.where((x > 0.1) & (y > -0.1), 3, 0)))
            col = np.where(((np.floor(x / 0.2) + np.floor(y / 0.2)) % 2 == 0)[..., None], [150.0, 90, 40],
                           [60.0, 120, 180])
            col = np.where((region == 1)[..., None], col + 30.0 * cam.position[0] / 0.1, col)
            col = np.where(((region == 2) & (c == 4))[..., None], col + 90.0, col)
            col = np.where((region == 3)[..., None], col + 25.0 * t, col)
            z = np.full((height, width), 2.0)
            sky = pix[..., 1] < 3
            region = np.where(sky, 4, region)
            col = np.where(sky[..., None], [200.0, 210, 230], col)
            z[sky] = np.inf
            # the square, 1.2 m away: where a camera's ray hits it in front of the back plane
            front = cam.back_project(pix, np.full((height, width), 1.1))
            x0 = -0.35 + 0.12 * (t + cam.trigger_offset)
            square = (front[..., 0] >= x0) & (front[..., 0] < x0 + 0.25) & (np.abs(front[..., 1] + 0.02) < 0.12)
            col = np.where(square[..., None], [230.0, 40, 70], col)
            z[square] = 1.1
            region = np.where(square, 5, region)
            col = col + (rng.random(col.shape) < 0.15) * rng.choice([-1.0, 1.0], col.shape)
            z = z * (1.0 + 0.005 * rng.uniform(-1.0, 1.0, z.shape))  # depth noise within the depth slice
            color[t, c], depth[t, c], label[t, c] = col, z, region
    color = np.clip(color, 0, 255)
    if np.dtype(dtype) == np.uint8:
        color = np.round(color).astype(np.uint8)
    else:
        color = _srgb_decode(color / 255.0).astype(dtype)
    return fw.LightField(cams, color, depth, labels=label, frame_rate=6.0)


def _srgb_decode(v):
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def time_field(points, *, cameras=None, frames=None, device="cpu"):
    """A field whose point p holds in time slice t the rays ``points[p][t]`` ((n, 3) uint8; None or missing:
    absent). With sub-framed ``cameras`` (``trigger_subdivisions`` = n) slice t is frame t // n, phase t % n.
    Froxels are in key order (time slice first, then the cell); ray r of a froxel of n rays is from camera
    r mod N (sorted, as a field's rays are), its pixel arbitrary."""
    from handbuilt import field_from_rays, small_cameras

    cameras = cameras or small_cameras()
    sub = cameras.trigger_subdivisions
    froxels, cells, slices = [], [], []
    num_slices = max(len(p) for p in points)
    for t in range(num_slices):
        for p, per_slice in enumerate(points):
            if t < len(per_slice) and per_slice[t] is not None:
                froxels.append(np.asarray(per_slice[t]))
                cells.append(p)
                slices.append(t)
    field = field_from_rays(froxels, cameras=cameras, device=device)
    off, cam = field.numpy("offsets"), field.numpy("ray_camera")
    cam = np.concatenate([np.sort(cam[a:b]) for a, b in zip(off[:-1], off[1:])] or [cam])
    field.ray_camera = wp.array(cam.astype(np.int32), dtype=wp.int32, device=device)  # canonical: by camera
    keys = field.grid.pack(np.asarray(cells), np.zeros(len(cells)), np.ones(len(cells)), np.asarray(slices))
    field.keys = wp.array(keys, dtype=wp.uint64, device=device)
    field.num_frames = frames if frames is not None else -(-num_slices // sub)
    return field


# -- classify_temporal -------------------------------------------------------------------------------------


def display8(field, color: np.ndarray) -> np.ndarray:
    """Stored ray colours on the 8-bit sRGB display scale of the thresholds (float64)."""
    c = np.asarray(color, dtype=np.float64) / field.color_scale
    if field.color_encoding == "linear":
        c = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0), 1.0 / 2.4) - 0.055)
    return c * 255.0


def wilson_hilferty(dof: float, z: float) -> float:
    """χ²_dof(q) / dof for the normal quantile z of q (the approximation the classifier documents)."""
    a = 2.0 / (9.0 * dof)
    return max(1.0 - a + z * np.sqrt(a), 0.0) ** 3


def group_points(field):
    """(froxel_point, point_begin, point_froxels): scene points = distinct (i, j, k), numbered in the order of
    their spatial key (the key with t = 0); each point's froxels in time-slice order."""
    i, j, k, t = field.ijkt()
    spatial = field.grid.pack(i, j, k, np.zeros_like(t))
    cells = np.unique(spatial)
    froxel_point = np.searchsorted(cells, spatial).astype(np.int32)
    order = np.lexsort((t, froxel_point)).astype(np.int32)
    begin = np.searchsorted(froxel_point[order], np.arange(cells.size + 1)).astype(np.int32)
    return froxel_point, begin, order


def temporal_oracle(field, classification, *, tau_change=2.0, noise_sigma=None, alpha=1e-3, min_rays=2,
                    min_slices=2, occupancy=True) -> dict:
    """Every output of ``classify_temporal`` from the rule in :mod:`froxwarp.kernels.temporal`'s docstring.

    Also returns ``margin``: the smallest relative distance |between − threshold| / threshold of any channel
    of any decided point (a state that float64 rounding could flip has a margin near 1e-15), leaving out exact
    ties, counted in ``ties`` (between = threshold exactly: dyadic means, e.g. 0.25 = τ² with no spread, which
    the kernels compute exactly too: static, the rule's ``>``)."""
    sigma2 = (classification.noise_sigma if noise_sigma is None else noise_sigma) ** 2
    z = NormalDist().inv_cdf(1.0 - alpha / 3.0)
    n_sub = field.grid.time_subdivisions
    frames = field.num_frames
    color = display8(field, field.numpy("ray_color"))
    usable_ray = classification.ray_outlier.numpy()[: field.num_rays] == 0
    off = field.numpy("offsets")
    t = field.ijkt()[3]
    froxel_point, begin, order = group_points(field)
    num_points = begin.size - 1
    state = np.zeros(num_points, np.int32)
    slices = np.zeros(num_points, np.int32)
    change = np.zeros(num_points, np.float32)
    flags = np.zeros(num_points, np.int32)
    margin, ties = np.inf, 0
    for p in range(num_points):
        members = order[begin[p]:begin[p + 1]]
        seen_enough, moved = False, False
        means, sizes, squares, dof = [], [], [], 0
        between = np.zeros(3)
        for phase in range(n_sub):
            of_phase = [f for f in members if t[f] % n_sub == phase]
            seen_enough |= len(of_phase) >= min_slices
            moved |= 0 < len(of_phase) < frames
            usable = []
            for f in of_phase:
                rays = color[off[f]:off[f + 1]][usable_ray[off[f]:off[f + 1]]]
                if len(rays) >= min_rays:
                    usable.append(rays)
            if len(usable) < min_slices:
                continue
            m = np.array([r.mean(axis=0) for r in usable])
            between += ((m - m.mean(axis=0)) ** 2).sum(axis=0)
            dof += len(usable) - 1
            sizes += [len(r) for r in usable]
            squares += [((r - r.mean(axis=0)) ** 2).sum(axis=0) for r in usable]
        moved = moved and occupancy and frames >= min_slices
        flags[p] = OCCUPANCY_CHANGED if moved else 0
        slices[p] = len(sizes)
        if dof == 0:
            state[p] = (TemporalState.CHANGING if moved else TemporalState.TOO_FEW_SLICES if not seen_enough
                        else TemporalState.TOO_FEW_RAYS)
            continue
        between /= dof
        pooled = sum(sizes) - len(sizes)
        s_w = np.sum(squares, axis=0) / pooled if pooled > 0 else np.zeros(3)
        threshold = tau_change**2 + np.maximum(sigma2, s_w) * np.mean(1.0 / np.array(sizes)) * wilson_hilferty(dof, z)
        if np.any(between > threshold):
            flags[p] |= COLOR_CHANGED
        state[p] = TemporalState.CHANGING if flags[p] else TemporalState.STATIC
        change[p] = np.float32(np.sqrt(between.max()))
        ties += int(np.sum(between == threshold))
        apart = between != threshold
        if np.any(apart):
            margin = min(margin, float(np.min(np.abs(between - threshold)[apart] / threshold[apart])))
    surface = classification.classes.numpy()
    fig9 = np.full(field.num_froxels, TemporalClass.UNDETERMINED, np.int32)
    for f in range(field.num_froxels):
        s = state[froxel_point[f]]
        if s not in (TemporalState.STATIC, TemporalState.CHANGING):
            continue
        changing = int(s == TemporalState.CHANGING)
        if surface[f] in (FroxelClass.LAMBERTIAN, FroxelClass.OUTLIER):  # outliers count as lambertian
            fig9[f] = TemporalClass.LAMBERTIAN_STATIC + changing
        elif surface[f] == FroxelClass.NON_LAMBERTIAN:
            fig9[f] = TemporalClass.NON_LAMBERTIAN_STATIC + changing
    counts = {name: int(np.sum(fig9 == c)) for c, name in zip(TemporalClass, fw.temporal.TEMPORAL_CLASS_NAMES)}
    point_counts = {s.name.lower().replace("_", "-"): int(np.sum(state == s)) for s in TemporalState}
    return {"froxel_point": froxel_point, "point_begin": begin, "point_froxels": order, "point_state": state,
            "point_slices": slices, "point_change": change, "point_flags": flags, "classes": fig9,
            "counts": counts, "point_counts": point_counts, "margin": margin, "ties": ties}


def change_tolerance(field) -> float:
    """How far the kernels' RMS change may lie from the float64 oracle's, beyond its float32 rounding.

    The display transform of linear colours (kernels/display.py ``srgb_encode``) raises to the power
    ``1.0 / 2.4``, which Warp folds to a float32 constant: the exponent is off by up to half a float32 ulp
    (measured: up to 202 float32 ulps of the change, 1.2e-7 levels, without this allowance). A display value
    ``255 · 1.055 · x^e`` then moves by at most ``255 · 1.055 · max_x x^e |ln x| · Δe``, ``max_x x^e |ln x| =
    2.4 / e``; a slice mean by no more, and the RMS of the mean's deviations by at most twice that. Display-
    encoded (uint8, sRGB) colours are exact: 0."""
    if field.color_encoding != "linear":
        return 0.0
    de = float(np.spacing(np.float32(1.0 / 2.4))) / 2.0
    return 2.0 * 255.0 * 1.055 * (2.4 / np.e) * de


def assert_temporal_equal(result, expected: dict, field) -> None:
    """Every array of a TemporalClassification against :func:`temporal_oracle`: integers exactly, the RMS
    change (float64 in both, rounded to float32) within one float32 ulp (plus :func:`change_tolerance`)."""
    for name in ("froxel_point", "point_begin", "point_froxels", "point_state", "point_slices", "point_flags",
                 "classes"):
        got = getattr(result, name).numpy()
        assert got.dtype == np.int32 and np.array_equal(got, expected[name]), (name, got, expected[name])
    got = result.point_change.numpy()
    want = expected["point_change"]
    assert got.dtype == np.float32
    allowed = np.spacing(want).astype(np.float64) + change_tolerance(field)
    excess = np.abs(got.astype(np.float64) - want) - allowed
    assert np.all(excess <= 0), ("point_change", np.flatnonzero(excess > 0)[:10], got[excess > 0][:5], want[excess > 0][:5])
    assert result.counts == expected["counts"] and result.point_counts == expected["point_counts"]


# -- reduce_temporal ---------------------------------------------------------------------------------------


def reduce_temporal_oracle(field, classification, temporal: dict, flat) -> dict:
    """Every array of ``reduce_temporal(field, temporal, classification)`` from its docstrings, given the
    oracle's temporal grouping and states and ``flat = fw.reduce(field, mode, classification=...)``.

    Kept froxels (points not static): key order, the full field's statistics, their 4D-reduced rays. Then one
    froxel per static point in spatial key order: key in the window slice; weights = the froxels' ray counts
    before reduction; mean colour and centroid weighted means, spread (population std) and distinct cameras those
    of all the point's rays (the merged froxel before reduction, as :mod:`froxwarp.field` defines them), depth
    range the union; class and labels of the froxel with the most rays (the earliest of equals); rays: one
    synthetic ray (weighted mean colour, weighted harmonic-mean depth) when every froxel was summarised by one
    synthetic ray, else the 4D-reduced rays of each trigger phase's first froxel, in time order."""
    i, j, k, _ = field.ijkt()
    full = {name: field.numpy(name) for name in ("counts", "camera_counts", "mean_color", "spread", "centroid_ref",
                                                 "depth_range")}
    keys = field.numpy("keys")
    full_off, full_camera = field.numpy("offsets"), field.numpy("ray_camera")
    full_color = field.numpy("ray_color").astype(np.float64)
    labels = field.majority_label is not None
    if labels:
        full["majority_label"], full["label_purity"] = field.numpy("majority_label"), field.numpy("label_purity")
    surface = classification.classes.numpy()
    r_counts, r_off = flat.numpy("counts"), flat.numpy("offsets")
    rays = {name: flat.numpy(name) for name in ("ray_color", "ray_depth", "ray_camera", "ray_pixel")}
    dtype = rays["ray_color"].dtype
    n_sub = field.grid.time_subdivisions
    t = field.ijkt()[3]
    point, begin, order = temporal["froxel_point"], temporal["point_begin"], temporal["point_froxels"]
    static = temporal["point_state"] == TemporalState.STATIC
    froxels = {name: [] for name in ("keys", "counts", "camera_counts", "mean_color", "spread", "centroid_ref",
                                     "depth_range", "classes", "majority_label", "label_purity")}
    out_rays = {name: [] for name in rays}
    spread_tolerance = []

    def add_rays(f):
        for name in rays:
            out_rays[name].extend(rays[name][r_off[f]:r_off[f + 1]])

    for f in range(field.num_froxels):
        if static[point[f]]:
            continue
        froxels["keys"].append(keys[f])
        froxels["counts"].append(r_counts[f])
        for name in ("camera_counts", "mean_color", "spread", "centroid_ref", "depth_range"):
            froxels[name].append(full[name][f])
        froxels["classes"].append(surface[f])
        if labels:
            froxels["majority_label"].append(full["majority_label"][f])
            froxels["label_purity"].append(full["label_purity"][f])
        add_rays(f)
    for p in np.flatnonzero(static):
        members = order[begin[p]:begin[p + 1]]
        f0 = members[0]
        w = full["counts"][members].astype(np.float64)
        froxels["keys"].append(field.grid.pack(i[f0], j[f0], k[f0], WINDOW_SLICE))
        weighted = lambda a: np.float32((w[:, None] * a[members].astype(np.float64)).sum(axis=0) / w.sum())
        froxels["mean_color"].append(weighted(full["mean_color"]))
        froxels["centroid_ref"].append(weighted(full["centroid_ref"]))
        union = np.concatenate([np.arange(full_off[f], full_off[f + 1]) for f in members])
        froxels["spread"].append(np.float32((full_color[union] / field.color_scale).std(axis=0)))
        # the kernel pools the froxels' float32 means and spreads: |Δσ| ≤ max |Δσ_f| + 2 max |Δμ_f| (the union's
        # σ is the RMS of the vector (σ_f, μ_f − μ) over its rays), plus its own rounding to float32
        spread_tolerance.append(np.spacing(full["spread"][members]).max(axis=0)
                                + 2 * np.spacing(full["mean_color"][members]).max(axis=0)
                                + np.spacing(froxels["spread"][-1]))
        froxels["camera_counts"].append(np.unique(full_camera[union]).size)
        dr = full["depth_range"][members]
        froxels["depth_range"].append(np.array([dr[:, 0].min(), dr[:, 1].max()], np.float32))
        best = members[int(np.argmax(full["counts"][members]))]  # argmax: the first of equals
        froxels["classes"].append(surface[best])
        if labels:
            froxels["majority_label"].append(full["majority_label"][best])
            froxels["label_purity"].append(full["label_purity"][best])
        if np.all(r_counts[members] == 1) and np.all(full["counts"][members] > 1):
            col = rays["ray_color"][r_off[members]].astype(np.float64)
            mean = (w[:, None] * col).sum(axis=0) / w.sum()
            inv = (w / rays["ray_depth"][r_off[members]].astype(np.float64)).sum()
            out_rays["ray_color"].append(np.floor(mean + 0.5).astype(dtype) if dtype == np.uint8 else mean.astype(dtype))
            out_rays["ray_depth"].append(np.float32(w.sum() / inv) if inv > 0 else np.float32(np.inf))
            out_rays["ray_camera"].append(-1)
            out_rays["ray_pixel"].append(np.array([-1, -1], np.int32))
            froxels["counts"].append(1)
        else:
            phases = set()
            n = 0
            for f in members:
                if t[f] % n_sub not in phases:
                    phases.add(t[f] % n_sub)
                    add_rays(f)
                    n += r_counts[f]
            froxels["counts"].append(n)
    shapes = {"mean_color": (3,), "spread": (3,), "centroid_ref": (3,), "depth_range": (2,), "ray_color": (3,),
              "ray_pixel": (2,)}
    dtypes = {"keys": np.uint64, "mean_color": np.float32, "spread": np.float32, "centroid_ref": np.float32,
              "depth_range": np.float32, "label_purity": np.float32, "ray_color": dtype, "ray_depth": np.float32}
    out = {}
    for name, values in {**froxels, **out_rays}.items():
        out[name] = np.array(values, dtype=dtypes.get(name, np.int32)).reshape((len(values),) + shapes.get(name, ()))
    if not labels:
        del out["majority_label"], out["label_purity"]
    out["offsets"] = np.concatenate([[0], np.cumsum(out["counts"])]).astype(np.int32)
    out["spread_tolerance"] = np.array(spread_tolerance, np.float64).reshape(-1, 3)
    out["window_froxels"] = int(static.sum())
    out["merged_froxels"] = int(static[point].sum())
    return out


#: Arrays a float64 mean rounded to float32 (or the source float dtype): compared within one ulp.
ROUNDED = ("mean_color", "centroid_ref")


def assert_reduced_equal(result, expected: dict, field) -> None:
    """Every array of the 5D-reduced field against :func:`reduce_temporal_oracle`: exact, except the weighted
    means (one ulp of their float type: the kernel sums in float64 in the same order), the merged spreads (the
    oracle's ``spread_tolerance``) and the synthetic rays' float colours and depths (one ulp of the stored
    dtype)."""
    arrays = result.arrays()
    assert set(arrays) == {n for n in expected if n in fw.field.FIELD_SCHEMA}, sorted(arrays)
    synthetic = expected["ray_camera"] == -1
    window = np.arange(expected["keys"].size) >= expected["keys"].size - expected["window_froxels"]
    for name, got in arrays.items():
        got, want = got.numpy(), expected[name]
        assert got.dtype == want.dtype and got.shape == want.shape, (name, got.dtype, got.shape, want.shape)
        if name == "spread":
            assert np.array_equal(got[~window], want[~window]), name
            excess = np.abs(got[window].astype(np.float64) - want[window]) - expected["spread_tolerance"]
            assert np.all(excess <= 0), (name, np.flatnonzero((excess > 0).any(axis=1))[:10])
        elif name in ROUNDED or (name in ("ray_color", "ray_depth") and want.dtype != np.uint8):
            inexact = window if name in ROUNDED else synthetic
            exact = ~inexact
            assert np.array_equal(got[exact], want[exact], equal_nan=True), name
            g, e = got[inexact].astype(np.float64), want[inexact]
            finite = np.isfinite(e)
            assert np.array_equal(np.isfinite(g), finite) and np.all(g[~finite] == e[~finite]), name
            ulp = np.spacing(np.abs(e[finite])).astype(np.float64)
            assert np.all(np.abs(g[finite] - e[finite].astype(np.float64)) <= ulp), (name, np.abs(g - e).max())
        else:
            assert np.array_equal(got, want, equal_nan=True), (name, np.flatnonzero(
                (got != want).reshape(got.shape[0], -1).any(axis=1))[:10])
    report = result.info["reduction"]
    assert report["window_froxels"] == expected["window_froxels"]
    assert report["merged_froxels"] == expected["merged_froxels"]
    assert report["froxels"] == field.num_froxels and report["froxels_after"] == expected["keys"].size
    assert report["frames"] == field.num_frames and result.num_frames == field.num_frames
    assert result.first_frame == field.first_frame and result.color_scale == field.color_scale
    assert result.input_rays == field.input_rays
