"""Temporal analysis per scene point (froxwarp.temporal): hand-built known answers, a static video, the
animated classroom, a numpy oracle, determinism."""

import numpy as np
import pytest
from devices import each_device
from temporal_oracle import time_field

import froxwarp as fw
from froxwarp.scenes import render_classroom, render_classroom_video
from froxwarp.temporal import (
    TEMPORAL_CLASS_NAMES,
    TemporalClass,
    TemporalState,
    classify_temporal,
)


def _rays(colour, n, jitter=1):
    """n rays of one grey level with a ±jitter pattern (spread ≈ jitter)."""
    return np.clip(colour + jitter * (np.arange(n) % 2 * 2 - 1)[:, None] * np.ones(3), 0, 255)


@each_device
def test_handbuilt_points_have_known_answers(device):
    alternating = np.where((np.arange(8) % 2)[:, None] == 1, 200, 50) * np.ones(3)
    dim = np.where((np.arange(8) % 2)[:, None] == 1, 60, 10) * np.ones(3)
    points = [
        [_rays(100, 8), _rays(100, 8), _rays(100, 8)],  # 0: static, lambertian
        [_rays(100, 8), _rays(130, 8), _rays(160, 8)],  # 1: changing, lambertian
        [_rays(100, 1), _rays(150, 1), _rays(200, 1)],  # 2: one ray per slice: too few rays
        [_rays(100, 8)],  # 3: one time slice: too few slices
        [alternating, alternating, alternating],  # 4: static, non-lambertian (within-slice spread 75)
        [dim, dim + 180, dim],  # 5: changing, non-lambertian (a change far beyond its spread of 25)
        [None, _rays(90, 8), None],  # 6: seen in one of three slices
    ]
    field = time_field(points, device=device)
    classes = fw.classify(field, method="paper")
    result = classify_temporal(field, classes, noise_sigma=1.0, occupancy=False)
    assert result.num_points == 7
    states = result.point_state.numpy()
    S = TemporalState
    assert states.tolist() == [S.STATIC, S.CHANGING, S.TOO_FEW_RAYS, S.TOO_FEW_SLICES, S.STATIC, S.CHANGING,
                               S.TOO_FEW_SLICES]
    assert result.point_slices.numpy().tolist() == [3, 3, 0, 0, 3, 3, 0]
    np.testing.assert_allclose(result.point_change.numpy()[1], 30.0, rtol=1e-6)  # std of 100, 130, 160
    point = result.froxel_point.numpy()
    C = TemporalClass
    expected = {0: C.LAMBERTIAN_STATIC, 1: C.LAMBERTIAN_CHANGING, 2: C.UNDETERMINED, 3: C.UNDETERMINED,
                4: C.NON_LAMBERTIAN_STATIC, 5: C.NON_LAMBERTIAN_CHANGING, 6: C.UNDETERMINED}
    assert result.classes.numpy().tolist() == [expected[p] for p in point]
    assert result.point_counts == {"too-few-slices": 2, "too-few-rays": 1, "static": 2, "changing": 2}
    assert result.counts["undetermined"] == 3 + 1 + 1 and sum(result.counts.values()) == field.num_froxels
    assert len(result.warnings) == 2
    assert "2 of 7 scene points" in result.warnings[0] and "fewer than 2 time slices of any one trigger phase" in result.warnings[0]
    assert "1 of 7 scene points" in result.warnings[1]
    assert result.to_dict()["point_counts"]["changing"] == 2
    assert result.fraction("changing") == 0.5
    assert result.changed_by() == {"color": 2, "occupancy": 0, "both": 0}

    # With the occupancy rule (default), points 3 and 6 — seen in one of the field's 3 frames — change.
    result = classify_temporal(field, classes, noise_sigma=1.0)
    assert result.point_state.numpy().tolist() == [S.STATIC, S.CHANGING, S.TOO_FEW_RAYS, S.CHANGING, S.STATIC,
                                                   S.CHANGING, S.CHANGING]
    flags = fw.temporal.COLOR_CHANGED, fw.temporal.OCCUPANCY_CHANGED
    assert result.point_flags.numpy().tolist() == [0, flags[0], 0, flags[1], 0, flags[0], flags[1]]
    assert result.changed_by() == {"color": 2, "occupancy": 2, "both": 0}
    assert result.counts["lambertian-changing"] == 3 + 2 and len(result.warnings) == 1
    begin, froxels = result.point_begin.numpy(), result.point_froxels.numpy()
    for p in range(result.num_points):  # the grouping: each point's froxels, in time order
        members = froxels[begin[p]:begin[p + 1]]
        assert np.all(point[members] == p) and np.all(np.diff(field.ijkt()[3][members]) > 0)


def test_noise_and_tolerance_decide_a_small_change():
    """A change of 4 levels in means of 8 rays: changing without noise, static when σ_n = 20 explains it."""
    field = time_field([[_rays(100, 8, 0), _rays(104, 8, 0), _rays(100, 8, 0)]])
    classes = fw.classify(field, method="paper")
    assert classify_temporal(field, classes, noise_sigma=0.0).point_counts["changing"] == 1
    assert classify_temporal(field, classes, noise_sigma=20.0).point_counts["static"] == 1
    assert classify_temporal(field, classes, noise_sigma=0.0, tau_change=5.0).point_counts["static"] == 1
    assert classify_temporal(field, classes, min_rays=9).point_counts["too-few-rays"] == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(tau_change=-1.0), "tau_change must be"),
        (dict(noise_sigma=float("nan")), "noise_sigma must be"),
        (dict(alpha=1.0), r"alpha must be in \(0, 1\)"),
        (dict(min_rays=0), "min_rays must be >= 1, got 0"),
        (dict(min_slices=1), "min_slices must be >= 2"),
    ],
)
def test_option_errors(kwargs, message):
    field = time_field([[_rays(100, 4), _rays(100, 4)]])
    with pytest.raises(ValueError, match=message):
        classify_temporal(field, fw.classify(field), **kwargs)


def test_needs_a_full_field_and_its_own_classification():
    field = time_field([[_rays(100, 4), _rays(100, 4)]])
    classes = fw.classify(field)
    with pytest.raises(ValueError, match="classify needs a full field"):
        classify_temporal(fw.reduce(field, "median-lambertian", classification=classes), classes)
    other = time_field([[_rays(100, 4), _rays(100, 4)], [_rays(50, 4)]])
    with pytest.raises(ValueError, match="classification has 2 froxels, the field 3"):
        classify_temporal(other, classes)


def test_a_4d_field_is_undetermined_with_a_warning():
    field = time_field([[_rays(100, 4)], [_rays(50, 4)]])
    result = classify_temporal(field, fw.classify(field))
    assert result.point_counts["too-few-slices"] == 2 and result.counts["undetermined"] == 2
    assert len(result.warnings) == 1


def test_static_scene_over_frames_is_static():
    """The still classroom repeated over 3 frames, with independent sensor noise σ = 2 per frame."""
    still = render_classroom(rows=3, cols=3, width=48, height=30, progress=False).lightfield
    rng = np.random.default_rng(0)
    color = np.repeat(still.color, 3, axis=0).astype(np.float64)
    color = np.clip(np.rint(color + rng.normal(0.0, 2.0, color.shape)), 0, 255).astype(np.uint8)
    video = still.replace(color=color, depth=np.repeat(still.depth, 3, axis=0))
    field = fw.froxelize(video, device="cpu")
    result = classify_temporal(field, fw.classify(field, method="aware"))
    determined = result.point_counts["static"] + result.point_counts["changing"]
    assert determined >= 0.9 * result.num_points
    # Measured: 0 of 2139 determined points changing (σ_n estimated 2.35); 101 of 2240 too few rays.
    assert result.point_counts["changing"] <= 0.005 * determined


@pytest.fixture(scope="module", params=["sync", "columns", "checkerboard"])
def classroom(request):
    """The animated classroom, 3×3 × 48×30, 3 frames at 6 fps (the globe moves visibly), per trigger pattern."""
    video = render_classroom_video(frames=3, frame_rate=6.0, rows=3, cols=3, width=48, height=30, progress=False,
                                   trigger_offsets=request.param)
    field = fw.froxelize(video.labelled_lightfield(), device="cpu")
    classes = fw.classify(field, method="aware")
    return video, field, classes, classify_temporal(field, classes)


def _changing_share(video, field, result, names):
    label = field.numpy("majority_label")
    state = result.point_state.numpy()[result.froxel_point.numpy()]
    sel = np.isin(label, [video.material_id(n) for n in names]) & (state >= TemporalState.STATIC)
    return float(np.mean(state[sel] == TemporalState.CHANGING)), int(sel.sum())


def test_classroom_moving_objects_change_and_walls_do_not(classroom):
    video, field, _, result = classroom
    walls, n_walls = _changing_share(video, field, result, ["wall_left", "wall_right", "wall_back", "floor",
                                                            "ceiling", "blackboard"])
    disk, n_disk = _changing_share(video, field, result, ["color_disk"])
    globe, n_globe = _changing_share(video, field, result, ["globe"])
    # Measured (froxels of determined points changing; walls = walls, floor, ceiling, blackboard), with the
    # occupancy rule (without it: walls 0.0 / 0.09 / 0.0 %, globe 35.3 / 24.4 / 18.3 %):
    #   sync          walls 0.38 % of 3123, colour disk 94.4 % of 162, globe 86.4 % of 44
    #   columns       walls 1.13 % of 6900, colour disk 95.4 % of 327, globe 100 % of 102
    #   checkerboard  walls 0.77 % of 5808, colour disk 95.1 % of 306, globe 78.0 % of 82
    # The walls' changing froxels change occupancy (12 / 72 / 45): wall cells the moving globe hides from
    # a trigger phase for a frame. The disk's static rest: cells whose colour barely changes as it spins.
    assert n_walls > 2000 and walls <= 0.02
    assert n_disk > 100 and disk >= 0.85
    assert n_globe > 20 and globe >= 0.7
    assert result.counts["lambertian-changing"] > 0 and result.counts["non-lambertian-changing"] > 0
    assert result.counts["lambertian-static"] > result.counts["lambertian-changing"]


def _oracle(field, classes, result, tau=2.0, alpha=1e-3, min_rays=2, min_slices=2, occupancy=True):
    """numpy: the rule of froxwarp.kernels.temporal for every point (states and RMS change)."""
    from statistics import NormalDist

    z = NormalDist().inv_cdf(1 - alpha / 3)
    sigma2 = classes.noise_sigma**2
    color = field.numpy("ray_color").astype(np.float64) * 255.0 / field.color_scale
    keep = classes.ray_outlier.numpy() == 0
    off = field.numpy("offsets")
    phase = field.ijkt()[3] % field.grid.time_subdivisions
    point = result.froxel_point.numpy()
    states, change = [], []
    for p in range(result.num_points):
        froxels = np.flatnonzero(point == p)
        seen_enough, between, dof, ns, ss = False, np.zeros(3), 0, [], []
        moved = False
        for ph in range(field.grid.time_subdivisions):
            of_phase = froxels[phase[froxels] == ph]
            seen_enough |= len(of_phase) >= min_slices
            moved |= occupancy and field.num_frames >= min_slices and 0 < len(of_phase) < field.num_frames
            rays = [color[off[f]:off[f + 1]][keep[off[f]:off[f + 1]]] for f in of_phase]
            rays = [x for x in rays if len(x) >= min_rays]
            if len(rays) >= min_slices:
                m = np.array([x.mean(axis=0) for x in rays])
                between += ((m - m.mean(axis=0)) ** 2).sum(axis=0)
                dof += len(rays) - 1
                ns += [len(x) for x in rays]
                ss += [((x - x.mean(axis=0)) ** 2).sum(axis=0) for x in rays]
        if not seen_enough or dof == 0:
            states.append(TemporalState.CHANGING if moved else TemporalState.TOO_FEW_SLICES if not seen_enough
                          else TemporalState.TOO_FEW_RAYS)
            change.append(0.0)
            continue
        between /= dof
        s_w = np.sum(ss, axis=0) / (sum(ns) - len(ns)) if sum(ns) > len(ns) else np.zeros(3)
        a = 2.0 / (9.0 * dof)
        chi = max(1 - a + z * np.sqrt(a), 0.0) ** 3
        thr = tau**2 + np.maximum(sigma2, s_w) * np.mean(1.0 / np.array(ns)) * chi
        states.append(TemporalState.CHANGING if moved or np.any(between > thr) else TemporalState.STATIC)
        change.append(np.sqrt(between.max()))
    return np.array(states), np.array(change)


def test_classroom_matches_numpy_oracle_and_is_deterministic(classroom):
    _, field, classes, result = classroom
    # Grouping: froxels of one point share (i, j, k).
    i, j, k, _ = field.ijkt()
    point = result.froxel_point.numpy()
    cells = np.stack([i, j, k], axis=1)
    _, inverse = np.unique(cells, axis=0, return_inverse=True)
    assert len(np.unique(inverse)) == result.num_points
    assert np.all(np.unique(np.stack([inverse.ravel(), point], axis=1), axis=0)[:, 0] == np.arange(result.num_points))
    states, change = _oracle(field, classes, result)
    assert np.array_equal(states, result.point_state.numpy())
    np.testing.assert_allclose(result.point_change.numpy(), change, rtol=1e-5, atol=1e-4)
    again = classify_temporal(field, classes)
    for name in ("classes", "froxel_point", "point_state", "point_change"):
        assert np.array_equal(getattr(again, name).numpy(), getattr(result, name).numpy()), name
    assert TEMPORAL_CLASS_NAMES == ("undetermined", "lambertian-static", "lambertian-changing",
                                    "non-lambertian-static", "non-lambertian-changing")


@each_device
def test_classroom_same_on_every_device(classroom, device):
    """The grouping is a radix sort of unique keys and every point is one thread: integers agree exactly."""
    _, field, _, reference = classroom
    moved = field.to(device)
    result = classify_temporal(moved, fw.classify(moved, method="aware"))
    for name in ("classes", "froxel_point", "point_state", "point_slices"):
        assert np.array_equal(getattr(result, name).numpy(), getattr(reference, name).numpy()), name
    np.testing.assert_allclose(result.point_change.numpy(), reference.point_change.numpy(), rtol=1e-5, atol=1e-4)
