"""The 5D path held to the 4D path's test standard (issue 25): ``classify_temporal`` and ``reduce_temporal``
against the numpy oracles of tests/temporal_oracle.py on small light-field videos (synchronous and
sub-framed, uint8 and float colour, every reduction mode), every array of the results compared; then one
hand-built scene point per surface class × temporal state of the paper's fig. 9, its answer known by
construction and asserted exactly."""

import numpy as np
import pytest
import warp as wp
from devices import DEVICES, each_device
from handbuilt import small_cameras
from temporal_oracle import (
    COLOR_CHANGED,
    OCCUPANCY_CHANGED,
    assert_reduced_equal,
    assert_temporal_equal,
    reduce_temporal_oracle,
    temporal_oracle,
    time_field,
    video_lightfield,
)

import froxwarp as fw
from froxwarp.classification import FroxelClass
from froxwarp.kernels.keys import WINDOW_SLICE
from froxwarp.temporal import TemporalClass, TemporalState

MODES = fw.reduction.MODES
#: Where the fixtures and known answers run (the CPU where this Warp build compiles CPU kernels).
BASE = DEVICES[0]

# -- the numpy oracles on light-field videos -----------------------------------------------------------------

VIDEOS = {  # (trigger pattern, colour dtype, frames, noise seed)
    "sync-uint8": ("sync", np.uint8, 3, 0),
    "columns-uint8": ("columns", np.uint8, 3, 1),
    "checkerboard-uint8": ("checkerboard", np.uint8, 4, 2),
    "columns-float32": ("columns", np.float32, 3, 3),
    "rows-float16": ("rows", np.float16, 3, 4),
}
OPTIONS = {
    "default": {},
    "one-ray-slices": dict(min_rays=1),
    "three-slices-tight": dict(min_slices=3, tau_change=0.5, alpha=0.05),
    "noisy": dict(noise_sigma=6.0, min_rays=3),
    "occupancy-off": dict(occupancy=False),  # the moving square's cells seen in one frame: too few slices
}


@pytest.fixture(scope="module", params=list(VIDEOS))
def video(request):
    pattern, dtype, frames, seed = VIDEOS[request.param]
    field = fw.froxelize(video_lightfield(pattern, dtype=dtype, frames=frames, seed=seed), device=BASE)
    return request.param, field, {m: fw.classify(field, method=m) for m in ("paper", "aware")}


@each_device
@pytest.mark.parametrize("options", list(OPTIONS))
def test_classify_temporal_matches_the_numpy_oracle(video, options, device):
    name, field, classes = video
    field = field.to(device)
    for method, classification in classes.items():
        kw = OPTIONS[options]
        classification = fw.classify(field, method=method) if device != BASE else classification
        result = fw.classify_temporal(field, classification, **kw)
        expected = temporal_oracle(field, classification, **kw)
        # Well posed: no decided point lies within float64 rounding of its threshold (measured: ≥ 0.010 apart;
        # exact ties, between = τ² = 0.25 in the 3 channels of one point, in checkerboard-uint8
        # three-slices-tight with the paper rule: the kernels compute them exactly too, static).
        assert expected["margin"] > 1e-6, (name, method, expected["margin"])
        assert_temporal_equal(result, expected, field)
        if options == "default":
            # The videos exercise every state (too-few-slices without the occupancy rule) and every reason.
            count = expected["point_counts"]
            assert count["static"] > 100 and count["changing"] > 30 and count["too-few-rays"] > 0, count
            flags = expected["point_flags"]
            assert {0, COLOR_CHANGED, OCCUPANCY_CHANGED, COLOR_CHANGED | OCCUPANCY_CHANGED} <= set(flags.tolist())
            assert all(v > 0 for k, v in expected["counts"].items() if k != "non-lambertian-changing")
        if options == "occupancy-off":
            assert expected["point_counts"]["too-few-slices"] > 0 and not np.any(expected["point_flags"] & OCCUPANCY_CHANGED)


@each_device
@pytest.mark.parametrize("mode", MODES)
def test_reduce_temporal_matches_the_numpy_oracle(video, mode, device):
    name, field, classes = video
    field = field.to(device)
    for method, classification in classes.items():
        classification = fw.classify(field, method=method) if device != BASE else classification
        temporal = fw.classify_temporal(field, classification)
        expected_temporal = temporal_oracle(field, classification)
        flat = fw.reduce(field, mode, classification=classification)
        expected = reduce_temporal_oracle(field, classification, expected_temporal, flat)
        reduced = fw.reduce_temporal(field, temporal, classification, mode=mode)
        assert reduced.reduction == "temporal-" + mode
        reduced.check_invariants(full=True)
        assert_reduced_equal(reduced, expected, field)
        # Both ways of storing a merged point occur, and the window layer holds what it replaces.
        window = slice(reduced.num_froxels - expected["window_froxels"], None)
        synthetic = np.add.reduceat(reduced.numpy("ray_camera") == -1, reduced.numpy("offsets")[:-1])[window]
        assert np.any(synthetic == 1) and np.all(reduced.ijkt()[3][window] == WINDOW_SLICE)
        if mode in ("median-lambertian", "adaptive"):
            assert np.any(synthetic == 0), name  # one frame's real rays
        assert reduced.info["reduction"]["rays_4d"] == flat.num_rays


def test_the_videos_merge_points_of_several_trigger_phases():
    """Sub-framed capture: a merged point's one frame holds the rays of each phase's first froxel (checked
    above against the oracle); here that such points exist, so the check is not vacuous."""
    field = fw.froxelize(video_lightfield("columns", seed=1), device=BASE)
    classification = fw.classify(field, method="paper")
    temporal = temporal_oracle(field, classification)
    t = field.ijkt()[3] % field.grid.time_subdivisions
    begin, order = temporal["point_begin"], temporal["point_froxels"]
    static = np.flatnonzero(temporal["point_state"] == TemporalState.STATIC)
    phases = [len(set(t[order[begin[p]:begin[p + 1]]].tolist())) for p in static]
    assert max(phases) == 3 and sum(1 for n in phases if n > 1) > 20


# -- known answers: one scene point per fig. 9 class and temporal state -------------------------------------


def flat(level, n=8, jitter=1):
    """n rays of one grey level ± jitter (alternating; spread = jitter ≤ τσ = 2: lambertian)."""
    return np.clip(level + jitter * (np.arange(n) % 2 * 2 - 1)[:, None] * np.ones(3), 0, 255)


def alternating(lo, hi, n=8):
    """n rays alternating between two grey levels (spread (hi − lo) / 2 > τσ: non-lambertian)."""
    return np.where((np.arange(n) % 2)[:, None] == 1, hi, lo) * np.ones(3)


def with_outlier(level, n=20, bright=250):
    """n − 1 rays at ``level`` and one at ``bright``: the paper's rule calls it an outlier (z = 4.25 > τz = 4
    is reachable from 18 rays on)."""
    rays = np.full((n, 3), float(level))
    rays[n // 2] = bright
    return rays


def blue(level, n=8):
    rays = flat(100, n)
    rays[:, 2] = level
    return rays


S, C, K = TemporalState, TemporalClass, FroxelClass
SUBFRAMED = dict(rows=2, cols=2)  # "columns": two trigger phases; slice t = frame · 2 + phase

#: name: (slices of the one point, options, state, flags, slices used, RMS change, fig. 9 class, surface class)
CASES = {
    "lambertian-static": ([flat(100)] * 3, {}, S.STATIC, 0, 3, 0.0, C.LAMBERTIAN_STATIC, K.LAMBERTIAN),
    "lambertian-changing": ([flat(100), flat(130), flat(160)], {}, S.CHANGING, COLOR_CHANGED, 3, 30.0,
                            C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "non-lambertian-static": ([alternating(50, 200)] * 3, {}, S.STATIC, 0, 3, 0.0, C.NON_LAMBERTIAN_STATIC,
                              K.NON_LAMBERTIAN),
    # slice means 35, 215, 35: deviations −60, 120, −60, Σ² / 2 = 10800 (the within spread 25 allows ~25²·1)
    "non-lambertian-changing": ([alternating(10, 60), alternating(190, 240), alternating(10, 60)], {}, S.CHANGING,
                                COLOR_CHANGED, 3, np.sqrt(10800.0), C.NON_LAMBERTIAN_CHANGING, K.NON_LAMBERTIAN),
    # outliers count as lambertian, and the outlier ray is left out of the slice means (its 250 → 200 would move
    # the mean of 20 rays by 2.5 levels)
    "outlier-static": ([with_outlier(100), with_outlier(100, bright=200), with_outlier(100)], {}, S.STATIC, 0, 3,
                       0.0, C.LAMBERTIAN_STATIC, K.OUTLIER),
    "outlier-changing": ([with_outlier(100), with_outlier(130), with_outlier(160)], {}, S.CHANGING, COLOR_CHANGED,
                         3, 30.0, C.LAMBERTIAN_CHANGING, K.OUTLIER),
    "undetermined-too-few-slices": ([None, flat(90), None], dict(occupancy=False), S.TOO_FEW_SLICES, 0, 0, 0.0,
                                    C.UNDETERMINED, K.LAMBERTIAN),
    # one frame of two trigger phases: a slice per phase, no phase seen twice (the occupancy rule needs 2 frames)
    "undetermined-too-few-slices-one-frame": ([flat(100), flat(100)], dict(cameras=SUBFRAMED), S.TOO_FEW_SLICES,
                                              0, 0, 0.0, C.UNDETERMINED, K.LAMBERTIAN),
    "undetermined-too-few-rays": ([flat(100, 1), flat(150, 1), flat(200, 1)], {}, S.TOO_FEW_RAYS, 0, 0, 0.0,
                                  C.UNDETERMINED, K.UNDETERMINED),
    # 20 rays, but the outlier is not usable: 19 < min_rays = 20
    "undetermined-too-few-rays-outliers-not-usable": ([with_outlier(100)] * 3, dict(min_rays=20), S.TOO_FEW_RAYS,
                                                      0, 0, 0.0, C.UNDETERMINED, K.OUTLIER),
    # a point decided static from one-ray slices (min_rays = 1) whose froxels cannot be classified: undetermined
    "undetermined-surface-of-a-static-point": ([flat(100, 1)] * 3, dict(min_rays=1), S.STATIC, 0, 3, 0.0,
                                               C.UNDETERMINED, K.UNDETERMINED),
    "occupancy-appears": ([None, flat(100), flat(100)], {}, S.CHANGING, OCCUPANCY_CHANGED, 2, 0.0,
                          C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "occupancy-vanishes": ([flat(100), flat(100), None], {}, S.CHANGING, OCCUPANCY_CHANGED, 2, 0.0,
                           C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "occupancy-hidden-for-a-frame": ([alternating(50, 200), None, alternating(50, 200)], {}, S.CHANGING,
                                     OCCUPANCY_CHANGED, 2, 0.0, C.NON_LAMBERTIAN_CHANGING, K.NON_LAMBERTIAN),
    "occupancy-seen-once": ([None, flat(100), None], {}, S.CHANGING, OCCUPANCY_CHANGED, 0, 0.0,
                            C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    # means 100, 160: Σ (±30)² / 1 = 1800
    "occupancy-and-colour": ([None, flat(100), flat(160)], {}, S.CHANGING, OCCUPANCY_CHANGED | COLOR_CHANGED, 2,
                             np.sqrt(1800.0), C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "occupancy-rule-off": ([None, flat(100), flat(100)], dict(occupancy=False), S.STATIC, 0, 2, 0.0,
                           C.LAMBERTIAN_STATIC, K.LAMBERTIAN),
    # means 100, 101, 100 (no jitter): Σ (m − m̄)² / 2 = 1/3 < τ² = 4
    "colour-change-within-tolerance": ([flat(100, jitter=0), flat(101, jitter=0), flat(100, jitter=0)], {},
                                       S.STATIC, 0, 3, np.sqrt(1.0 / 3.0), C.LAMBERTIAN_STATIC, K.LAMBERTIAN),
    "colour-change-in-one-channel": ([blue(100), blue(100), blue(140)], {}, S.CHANGING, COLOR_CHANGED, 3,
                                     np.sqrt(1600.0 / 3), C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    # a change of 4 levels that σ_n = 20 explains (8 rays: 20² / 8 · χ² allowance ≫ 4²) but τ + no noise does not
    "colour-change-within-noise": ([flat(100, jitter=0), flat(104, jitter=0), flat(100, jitter=0)],
                                   dict(noise_sigma=20.0), S.STATIC, 0, 3, np.sqrt(16.0 / 3.0), C.LAMBERTIAN_STATIC,
                                   K.LAMBERTIAN),
    "colour-change-beyond-noise": ([flat(100, jitter=0), flat(104, jitter=0), flat(100, jitter=0)],
                                   dict(noise_sigma=0.0), S.CHANGING, COLOR_CHANGED, 3, np.sqrt(16.0 / 3.0),
                                   C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    # two trigger phases see the point differently (other cameras), each the same in every frame: static
    "subframed-phases-differ-static": ([flat(100), flat(160)] * 3, dict(cameras=SUBFRAMED), S.STATIC, 0, 6, 0.0,
                                       C.LAMBERTIAN_STATIC, K.LAMBERTIAN),
    # phase 1 changes 100 → 130 → 160: Σ (m − m̄_φ)² / ν = 1800 / (2 + 2)
    "subframed-one-phase-changes": ([flat(100), flat(100), flat(100), flat(130), flat(100), flat(160)],
                                    dict(cameras=SUBFRAMED), S.CHANGING, COLOR_CHANGED, 6, np.sqrt(450.0),
                                    C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "subframed-one-phase-sees-it-once": ([flat(100), None, flat(100), flat(100), flat(100), None],
                                         dict(cameras=SUBFRAMED), S.CHANGING, OCCUPANCY_CHANGED, 3, 0.0,
                                         C.LAMBERTIAN_CHANGING, K.LAMBERTIAN),
    "subframed-one-phase-never-sees-it": ([flat(100), None] * 3, dict(cameras=SUBFRAMED), S.STATIC, 0, 3, 0.0,
                                          C.LAMBERTIAN_STATIC, K.LAMBERTIAN),
    # phase 0 has one-ray slices (too few rays, their change unseen); phase 1 decides
    "subframed-one-phase-too-few-rays": ([flat(100, 1), flat(100), flat(180, 1), flat(100), flat(30, 1), flat(100)],
                                         dict(cameras=SUBFRAMED), S.STATIC, 0, 3, 0.0, None, None),
}


def _case_field(slices, options):
    options = dict(options)
    cams = options.pop("cameras", None)
    cameras = (small_cameras(rows=cams["rows"], cols=cams["cols"]).with_trigger_pattern("columns") if cams
               else small_cameras())
    return time_field([slices], cameras=cameras, device=BASE), options


@pytest.mark.parametrize("case", list(CASES))
def test_known_answer(case):
    slices, options, state, flags, used, change, fig9, surface = CASES[case]
    field, options = _case_field(slices, options)
    classification = fw.classify(field, method="paper")
    if surface is not None:
        assert np.all(classification.classes.numpy() == surface)
    result = fw.classify_temporal(field, classification, **options)
    assert result.num_points == 1
    assert result.point_state.numpy().tolist() == [state]
    assert result.point_flags.numpy().tolist() == [flags]
    assert result.point_slices.numpy().tolist() == [used]
    np.testing.assert_allclose(result.point_change.numpy()[0], change, rtol=2**-23, atol=0)
    if fig9 is not None:
        assert result.classes.numpy().tolist() == [fig9] * field.num_froxels
    else:  # mixed surface classes: the one-ray froxels are undetermined, the others lambertian
        expected = np.where(field.numpy("counts") == 1, C.UNDETERMINED, C.LAMBERTIAN_STATIC)
        assert result.classes.numpy().tolist() == expected.tolist()
    assert_temporal_equal(result, temporal_oracle(field, classification, **options), field)
    if options.get("occupancy", True):
        # Only static points are stored once for the window; the others keep every froxel in its slice.
        reduced = fw.reduce_temporal(field, result, classification)
        merged = state == S.STATIC
        assert reduced.num_froxels == (1 if merged else field.num_froxels)
        assert np.all((reduced.ijkt()[3] == WINDOW_SLICE) == merged)
        flat_field = fw.reduce(field, "median-lambertian", classification=classification)
        expected = reduce_temporal_oracle(field, classification, temporal_oracle(field, classification, **options),
                                          flat_field)
        assert_reduced_equal(reduced, expected, field)


# -- known answers of the window layer ----------------------------------------------------------------------


def test_a_merged_mean_ray_is_the_count_weighted_mean_and_harmonic_depth():
    """Three lambertian slices of 4, 6, 10 rays with medians 100, 101, 103 and depths 1, 2, inf: one synthetic ray
    of colour (400 + 606 + 1030) / 20 = 101.8 → 102 and depth 20 / (4/1 + 6/2 + 10/inf) = 20/7."""
    from handbuilt import field_from_rays

    field = time_field([[flat(100, 4, 0), flat(101, 6, 0), flat(103, 10, 0)]], device=BASE)
    rebuilt = field_from_rays([flat(100, 4, 0), flat(101, 6, 0), flat(103, 10, 0)],
                              depth=[1.0, 2.0, np.inf], device=BASE)
    rebuilt.keys, rebuilt.num_frames = field.keys, field.num_frames
    classification = fw.classify(rebuilt, method="paper")
    temporal = fw.classify_temporal(rebuilt, classification)
    assert temporal.point_state.numpy().tolist() == [S.STATIC]
    reduced = fw.reduce_temporal(rebuilt, temporal, classification)
    assert reduced.num_froxels == 1 and reduced.num_rays == 1
    assert reduced.numpy("ray_color").tolist() == [[102, 102, 102]]
    assert reduced.numpy("ray_depth")[0] == np.float32(20.0 / 7.0)
    assert reduced.numpy("ray_camera").tolist() == [-1] and reduced.numpy("ray_pixel").tolist() == [[-1, -1]]
    np.testing.assert_allclose(reduced.numpy("mean_color")[0], 101.8 / 255.0, rtol=1e-6)
    assert reduced.numpy("depth_range").tolist() == [[1.0, np.inf]]
    assert reduced.numpy("counts").tolist() == [1] and reduced.numpy("classes").tolist() == [K.LAMBERTIAN]
    # all 20 rays: (4 · 1.8² + 6 · 0.8² + 10 · 1.2²) / 20 = 1.56; cameras 0 … 9 (ray r of a froxel: camera r)
    np.testing.assert_allclose(reduced.numpy("spread")[0], np.sqrt(1.56) / 255.0, rtol=1e-6)
    assert reduced.numpy("camera_counts").tolist() == [10]


def test_a_merged_mean_ray_rounds_half_up():
    """Two slices of 4 rays, medians 100 and 101: the mean 100.5 is stored as 101 (uint8, to nearest, half up)."""
    field = time_field([[flat(100, 4, 0), flat(101, 4, 0)]], device=BASE)
    classification = fw.classify(field, method="paper")
    reduced = fw.reduce_temporal(field, fw.classify_temporal(field, classification), classification)
    assert reduced.numpy("ray_color").tolist() == [[101, 101, 101]]


def test_a_merged_point_of_non_lambertian_slices_keeps_one_frame_per_phase():
    """Sub-framed (two phases), three frames, non-lambertian and static: the window froxel holds frame 0's rays
    of phase 0, then of phase 1 (8 + 6 rays), its class that of the froxel with the most rays."""
    phase0, phase1 = alternating(50, 200, 8), alternating(60, 210, 6)
    cameras = small_cameras(rows=2, cols=2).with_trigger_pattern("columns")
    field = time_field([[phase0, phase1] * 3], cameras=cameras, device=BASE)
    classification = fw.classify(field, method="paper")
    temporal = fw.classify_temporal(field, classification)
    assert temporal.point_state.numpy().tolist() == [S.STATIC]
    reduced = fw.reduce_temporal(field, temporal, classification)
    assert reduced.num_froxels == 1 and reduced.numpy("counts").tolist() == [14]
    np.testing.assert_array_equal(reduced.numpy("ray_color"), np.concatenate([phase0, phase1]).astype(np.uint8))
    off = field.numpy("offsets")
    np.testing.assert_array_equal(reduced.numpy("ray_camera"), field.numpy("ray_camera")[np.r_[off[0]:off[2]]])
    assert reduced.numpy("classes").tolist() == [K.NON_LAMBERTIAN]


def test_a_merged_froxel_takes_the_class_of_its_largest_froxel():
    """Lambertian slices of 8 rays around one of 12 non-lambertian rays (spread 3 > τσ), all of mean 100: static;
    the window froxel is non-lambertian with that froxel's label (12 rays), and stores frame 0's rays: its one
    synthetic ray."""
    field = time_field([[flat(100, 8), alternating(97, 103, 12), flat(100, 8)]], device=BASE)
    field.majority_label = wp.array(np.array([5, 9, 5], np.int32), dtype=wp.int32, device=BASE)
    field.label_purity = wp.array(np.array([1.0, 0.75, 1.0], np.float32), dtype=wp.float32, device=BASE)
    classification = fw.classify(field, method="paper")
    assert classification.classes.numpy().tolist() == [K.LAMBERTIAN, K.NON_LAMBERTIAN, K.LAMBERTIAN]
    temporal = fw.classify_temporal(field, classification)
    assert temporal.point_state.numpy().tolist() == [S.STATIC]
    reduced = fw.reduce_temporal(field, temporal, classification)
    assert reduced.numpy("classes").tolist() == [K.NON_LAMBERTIAN]
    assert reduced.numpy("majority_label").tolist() == [9] and reduced.numpy("label_purity").tolist() == [0.75]
    assert reduced.numpy("counts").tolist() == [1] and reduced.numpy("ray_camera").tolist() == [-1]
    assert reduced.numpy("ray_color").tolist() == [[100, 100, 100]]
    # the spread of all 28 rays (each slice's mean 100): (8 · 1² + 12 · 3² + 8 · 1²) / 28
    np.testing.assert_allclose(reduced.numpy("spread")[0], np.sqrt(124.0 / 28.0) / 255.0, rtol=1e-6)


def test_a_merged_sub_framed_point_has_the_cameras_and_spread_of_every_phase():
    """Two trigger phases (cameras 0, 2 and 1, 3 of a 2 × 2 array in columns) see a point in colours 100 and 160,
    each the same in all 3 frames: static, merged, and its window froxel holds 4 cameras (each froxel 2) and the
    spread of all its rays, 30 levels (each froxel 0). Before issue 25 it took the largest of its froxels'."""
    cameras = small_cameras(rows=2, cols=2).with_trigger_pattern("columns")
    field = time_field([[flat(100, 4, 0), flat(160, 4, 0)] * 3], cameras=cameras, device=BASE)
    phase = field.ijkt()[3] % 2
    field.ray_camera = wp.array(np.repeat(np.where(phase == 0, 0, 1), 4) + np.tile([0, 0, 2, 2], 6),
                                         dtype=wp.int32, device=BASE)
    field.camera_counts = wp.array(np.full(6, 2), dtype=wp.int32, device=BASE)
    classification = fw.classify(field, method="paper")
    temporal = fw.classify_temporal(field, classification)
    assert temporal.point_state.numpy().tolist() == [S.STATIC]
    reduced = fw.reduce_temporal(field, temporal, classification)
    assert reduced.num_froxels == 1 and reduced.numpy("camera_counts").tolist() == [4]
    np.testing.assert_allclose(reduced.numpy("spread")[0], 30.0 / 255.0, rtol=1e-6)
    np.testing.assert_allclose(reduced.numpy("mean_color")[0], 130.0 / 255.0, rtol=1e-6)
    assert reduced.numpy("ray_color").tolist() == [[130, 130, 130]]  # one mean ray


def test_a_merged_point_whose_cameras_change_between_frames_counts_each_camera_once():
    """Synchronous capture, a static point seen by cameras 0 0 1 1, then 1 1 2 2, then 2 2 3 3 (two rays a camera,
    as on a coarser raster): 4 distinct cameras; each froxel 2."""
    field = time_field([[flat(100, 4)] * 3], device=BASE)
    field.ray_camera = wp.array(np.array([0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3], np.int32), dtype=wp.int32, device=BASE)
    field.camera_counts = wp.array(np.full(3, 2, np.int32), dtype=wp.int32, device=BASE)
    classification = fw.classify(field, method="paper")
    temporal = fw.classify_temporal(field, classification)
    reduced = fw.reduce_temporal(field, temporal, classification)
    assert reduced.num_froxels == 1 and reduced.numpy("camera_counts").tolist() == [4]
