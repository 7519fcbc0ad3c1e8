"""5D reduction (froxwarp.temporal_reduction): a static video reduces to one frame, the animated classroom
keeps its quality with fewer rays, the window layer holds only static points and the weighted means the
module documents, renders at every frame draw it; determinism and the store round trip."""

import numpy as np
import pytest
from devices import each_device

import froxwarp as fw
from froxwarp.kernels.keys import WINDOW_SLICE
from froxwarp.scenes import render_classroom, render_classroom_video
from froxwarp.temporal import TemporalState


@pytest.fixture(scope="module")
def static_video():
    still = render_classroom(rows=3, cols=3, width=48, height=30, progress=False).lightfield
    video = still.replace(color=np.repeat(still.color, 3, axis=0), depth=np.repeat(still.depth, 3, axis=0))
    return still, video


def test_a_static_video_reduces_to_the_froxels_of_one_frame(static_video):
    still, video = static_video
    one = fw.froxelize(still, device="cpu")
    flat = fw.reduce(one, "median-lambertian", classification=fw.classify(one, method="aware"))
    field = fw.froxelize(video, device="cpu")
    classes = fw.classify(field, method="aware")
    # min_rays=1: a one-ray point is decided by the noise model too (σ_n), so every point is static.
    temporal = fw.classify_temporal(field, classes, min_rays=1)
    assert temporal.point_counts["static"] == temporal.num_points == one.num_froxels
    reduced = fw.reduce_temporal(field, temporal, classes)
    reduced.check_invariants(full=True)
    assert reduced.reduction == "temporal-median-lambertian"
    assert (reduced.num_froxels, reduced.num_rays) == (flat.num_froxels, flat.num_rays) == (2240, 6823)
    assert np.all(reduced.ijkt()[3] == WINDOW_SLICE)
    report = reduced.info["reduction"]
    assert report["rays_4d"] == 3 * flat.num_rays and report["rays_after"] == flat.num_rays
    assert report["window_froxels"] == 2240 and report["merged_froxels"] == 3 * 2240
    # Every frame renders as the one-frame reduction does (the window layer is drawn at every time).
    for frame in range(3):
        for a, b in zip(fw.render_views(reduced, frame=frame, cameras=[0, 4]), fw.render_views(flat, cameras=[0, 4])):
            np.testing.assert_allclose(a.color, b.color, atol=1e-6)
    # Default min_rays=2: the 101 one-ray points are undetermined and stay in each of the 3 slices.
    default = fw.reduce_temporal(field, fw.classify_temporal(field, classes), classes)
    assert default.num_froxels == 2240 + 2 * 101


@pytest.fixture(scope="module", params=["sync", "columns"])
def classroom(request):
    video = render_classroom_video(frames=3, frame_rate=6.0, rows=3, cols=3, width=64, height=40, progress=False,
                                   trigger_offsets=request.param)
    lf = video.labelled_lightfield()
    field = fw.froxelize(lf, device="cpu")
    classes = fw.classify(field, method="aware")
    temporal = fw.classify_temporal(field, classes)
    return video, lf, field, classes, temporal, fw.reduce_temporal(field, temporal, classes)


def test_classroom_keeps_its_quality_with_fewer_rays(classroom):
    video, lf, field, classes, temporal, reduced = classroom
    reduced.check_invariants(full=True)
    flat = fw.reduce(field, "median-lambertian", classification=classes)
    report = reduced.info["reduction"]
    assert report["rays_4d"] == flat.num_rays
    # Measured (64×40, 3 frames): sync 69,120 → 4D 30,388 → 5D 11,498 rays; columns → 38,120 → 12,583.
    assert reduced.num_rays <= 0.45 * flat.num_rays
    five_ssim, four_ssim = [], []
    for frame in range(3):
        five = fw.render_views(reduced, frame=frame, own_rays=False)
        four = fw.render_views(flat, frame=frame, own_rays=False)
        for k in range(len(lf.cameras)):
            truth = lf.color[frame, k].astype(np.float32) / 255.0
            five_ssim.append(fw.ssim(five[k].color, truth))
            four_ssim.append(fw.ssim(four[k].color, truth))
    five_ssim, four_ssim = np.array(five_ssim), np.array(four_ssim)
    # Measured (own_rays=False, every original view at its capture time, hold="latest"): 5D min 0.9496 / mean
    # 0.9662 (sync), min 0.9493 / mean 0.9656 (columns); the 4D reduction frame by frame: min 0.9543 / mean
    # 0.9691 (sync), min 0.9777 / mean 0.9899 (columns: a view's own column triggers alone at its time, so its
    # own slice draws it; in 5D the static points come from the window layer's means of all slices). Worst
    # 5D − 4D: −0.0097 (sync: 9 pixels at the globe's and disk's silhouettes), −0.029 (columns).
    assert five_ssim.min() >= 0.94 and five_ssim.mean() >= 0.96
    assert (five_ssim - four_ssim).min() >= -0.04


def test_window_layer_holds_static_points_with_their_weighted_means(classroom):
    video, lf, field, classes, temporal, reduced = classroom
    t = reduced.ijkt()[3]
    window = np.flatnonzero(t == WINDOW_SLICE)
    assert window.size == reduced.info["reduction"]["window_froxels"] > 0
    # Only static points are merged: the moving objects stay (almost) entirely in their time slices.
    moving = np.isin(reduced.numpy("majority_label")[window],
                     [video.material_id("globe"), video.material_id("color_disk")])
    assert moving.mean() <= 0.02
    # numpy: each window froxel's key, counts, and (mean-ray points) colour as the module docstring says.
    flat = fw.reduce(field, "median-lambertian", classification=classes)
    state = temporal.point_state.numpy()
    begin, froxels = temporal.point_begin.numpy(), temporal.point_froxels.numpy()
    static = np.flatnonzero(state == TemporalState.STATIC)
    assert window.size == static.size
    i, j, k, _ = field.ijkt()
    ri, rj, rk, _ = reduced.ijkt()
    fcounts, rcounts, off = field.numpy("counts"), flat.numpy("counts"), flat.numpy("offsets")
    fcolor = flat.numpy("ray_color").astype(np.float64)
    out_off, out_color = reduced.numpy("offsets"), reduced.numpy("ray_color")
    checked = 0
    for g, p in zip(window, static):
        members = froxels[begin[p]:begin[p + 1]]
        assert (ri[g], rj[g], rk[g]) == (i[members[0]], j[members[0]], k[members[0]])
        if np.all(rcounts[members] == 1) and np.all(fcounts[members] > 1):  # summarised: one mean ray
            w = fcounts[members].astype(np.float64)
            expected = np.floor((fcolor[off[members]] * w[:, None]).sum(axis=0) / w.sum() + 0.5)  # half up
            assert out_off[g + 1] - out_off[g] == 1
            np.testing.assert_array_equal(out_color[out_off[g]], expected)
            checked += 1
    assert checked > 100


def test_deterministic_and_survives_the_store(classroom, tmp_path):
    _, _, field, classes, temporal, reduced = classroom
    again = fw.reduce_temporal(field, temporal, classes)
    for name, array in reduced.arrays().items():
        assert np.array_equal(array.numpy(), getattr(again, name).numpy()), name
    fw.io.save_field(tmp_path / "video.froxel", reduced)
    loaded = fw.io.load_field(tmp_path / "video.froxel", device="cpu")
    a = fw.render(reduced, reduced.cameras[4], time=1.5)
    b = fw.render(loaded, loaded.cameras[4], time=1.5)
    assert np.array_equal(a.color, b.color) and a.info["froxel_ranges"] == b.info["froxel_ranges"]


@each_device
def test_same_on_every_device(classroom, device):
    _, _, field, _, _, reference = classroom
    moved = field.to(device)
    classes = fw.classify(moved, method="aware")
    result = fw.reduce_temporal(moved, fw.classify_temporal(moved, classes), classes)
    for name in ("keys", "counts", "ray_camera", "ray_color"):
        assert np.array_equal(getattr(result, name).numpy(), getattr(reference, name).numpy()), name


def test_errors_name_the_problem(classroom):
    _, _, field, classes, temporal, reduced = classroom
    with pytest.raises(ValueError, match="already reduced"):
        fw.reduce_temporal(reduced, temporal, classes)
    with pytest.raises(ValueError, match="occupancy rule"):
        fw.reduce_temporal(field, fw.classify_temporal(field, classes, occupancy=False), classes)
    with pytest.raises(ValueError, match="unknown reduction mode 'median'"):
        fw.reduce_temporal(field, temporal, classes, mode="median")
    other = fw.froxelize(render_classroom(rows=3, cols=3, width=48, height=30, progress=False).lightfield, device="cpu")
    with pytest.raises(ValueError, match="must belong to this field"):
        fw.reduce_temporal(other, temporal, classes)
