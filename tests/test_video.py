"""Streaming a light-field video in windows (froxwarp.video): every source reads the same frames, windows
match the whole-video pipeline where they coincide, times stay the recording's, errors name the problem."""

import numpy as np
import pytest

import froxwarp as fw
from froxwarp import video as fv
from froxwarp.io import load_lightfield, save_lightfield, write_exr_lightfield
from froxwarp.scenes import render_classroom_video

FRAMES = 6
ARRAY = dict(frame_rate=6.0, rows=3, cols=3, width=48, height=30, progress=False, trigger_offsets="columns")


@pytest.fixture(scope="module")
def video():
    return render_classroom_video(frames=FRAMES, **ARRAY).labelled_lightfield()


def _frames_iter():
    for f in range(FRAMES):
        yield render_classroom_video(frames=1, first_frame=f, **ARRAY).labelled_lightfield()


def _same_frames(a, b):
    assert a.first_frame == b.first_frame and a.num_frames == b.num_frames
    assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)


def test_window_ranges():
    assert fv.window_ranges(6, window=3) == [range(0, 3), range(3, 6)]
    assert fv.window_ranges(6, window=4, step=2) == [range(0, 4), range(2, 6)]
    assert fv.window_ranges(7, window=3) == [range(0, 3), range(3, 6), range(4, 7)]  # the last one ends at 6
    assert fv.window_ranges(6, window=10) == [range(0, 6)]
    assert fv.window_ranges(10, window=2, frames=range(4, 8)) == [range(4, 6), range(6, 8)]
    with pytest.raises(ValueError, match="step 4 > window 3 would skip frames"):
        fv.window_ranges(6, window=3, step=4)
    with pytest.raises(ValueError, match="window and step must be >= 1"):
        fv.window_ranges(6, window=0)
    with pytest.raises(ValueError, match=r"frames range\(4, 9\) must be"):
        fv.window_ranges(6, window=2, frames=range(4, 9))


def test_every_source_reads_the_same_windows(video, tmp_path):
    save_lightfield(tmp_path / "v.lightfield", video)
    write_exr_lightfield(tmp_path / "exr", video)
    sources = {
        "memory": fv.open_video(video),
        "lightfield": fv.open_video(tmp_path / "v.lightfield"),
        "exr": fv.open_video(tmp_path / "exr"),
        "iterator": fv.open_video(_frames_iter(), num_frames=FRAMES),
    }
    for name, source in sources.items():
        assert source.num_frames == FRAMES, name
        got = list(fv.windows(source, window=4, step=2))
        assert [w.first_frame for w in got] == [0, 2], name
        for w in got:
            _same_frames(w, video.frames(slice(w.first_frame, w.first_frame + 4)))
    # A frame range of a .lightfield reads those frames alone; its first_frame is saved and read back.
    part = load_lightfield(tmp_path / "v.lightfield", frames=range(3, 5))
    _same_frames(part, video.frames(slice(3, 5)))
    save_lightfield(tmp_path / "part.lightfield", part)
    assert load_lightfield(tmp_path / "part.lightfield").first_frame == 3
    with pytest.raises(IndexError, match="within the file's 6 frame"):
        load_lightfield(tmp_path / "v.lightfield", frames=range(5, 7))


def test_an_iterator_of_unknown_length_runs_to_its_end():
    got = list(fv.windows(fv.open_video(_frames_iter()), window=4, step=3))
    assert [(w.first_frame, w.num_frames) for w in got] == [(0, 4), (3, 3)]


def test_iterator_errors_name_the_frame(video):
    with pytest.raises(ValueError, match="frame 1 expected, the iterator gave frame 2"):
        list(fv.windows(fv.open_video(iter([video.frames([0]), video.frames([2])])), window=2))
    with pytest.raises(TypeError, match="one-frame LightFields"):
        list(fv.windows(fv.open_video(iter([video.frames([0]), video])), window=2))
    with pytest.raises(ValueError, match="iterator is empty"):
        fv.open_video(iter([]))
    with pytest.raises(ValueError, match="starts at frame 2; pass a whole recording"):
        fv.open_video(video.frames(slice(2, 4)))


def test_windows_match_the_whole_video_where_they_coincide(video):
    whole = fw.froxelize(video, device="cpu")
    results = list(fv.stream(fv.open_video(video), window=3, device="cpu", keep_full=True))
    assert [r.frames for r in results] == [range(0, 3), range(3, 6)]
    n = whole.grid.time_subdivisions
    wi, wj, wk, wt = whole.ijkt()
    whole_classes = fw.classify(whole, method="aware").classes.numpy()
    for r in results:
        assert r.field.first_frame == r.reduced.first_frame == r.frames.start
        i, j, k, t = r.field.ijkt()
        sel = (wt >= r.frames.start * n) & (wt < r.frames.stop * n)
        # The window's froxels are the whole video's froxels of its frames, its time slices shifted.
        assert np.array_equal(np.stack([i, j, k, t + r.frames.start * n]), np.stack([wi[sel], wj[sel], wk[sel], wt[sel]]))
        assert np.array_equal(r.field.numpy("ray_color"),
                              whole.numpy("ray_color")[whole.numpy("offsets")[np.flatnonzero(sel)[0]]:
                                                       whole.numpy("offsets")[np.flatnonzero(sel)[-1] + 1]])
        assert np.array_equal(r.classification.classes.numpy(), whole_classes[sel])
        # A render at a recording time inside the window equals the whole video's (same froxels drawn).
        t_mid = r.frames.start + 1.6
        a = fw.render(r.field, video.cameras[4], time=t_mid)
        b = fw.render(whole, video.cameras[4], time=t_mid)
        assert np.array_equal(a.color, b.color)
        report = r.report
        assert report["rays_5d"] == r.reduced.num_rays < report["rays_4d"] and set(report["seconds"]) == {
            "read", "stage", "upload", "wait", "transform", "classify", "temporal", "reduce", "latency"}
        assert report["seconds"]["latency"] > report["seconds"]["transform"] and report["seconds"]["upload"] == 0.0
    # One window over the whole video is the whole-video pipeline.
    (single,) = fv.stream(fv.open_video(video), window=FRAMES, device="cpu")
    classes = fw.classify(whole, method="aware")
    direct = fw.reduce_temporal(whole, fw.classify_temporal(whole, classes), classes)
    for name, array in direct.arrays().items():
        assert np.array_equal(array.numpy(), getattr(single.reduced, name).numpy()), name


def test_windowed_video_renders_any_time(video):
    fields = [r.reduced for r in fv.stream(fv.open_video(video), window=4, step=2, device="cpu")]
    player = fv.WindowedVideo(fields)
    assert player.frames == range(0, FRAMES)
    assert player.field_at(0.5).first_frame == 0 and player.field_at(3.5).first_frame == 2
    assert player.field_at(3.0).first_frame == 0  # equally central in both: the earlier window
    assert player.field_at(5.9).first_frame == 2
    image = player.render(video.cameras[4], time=4.25)
    assert image.coverage > 0.99 and image.info["time_window"][0] >= 0
    with pytest.raises(ValueError, match="time 6.5 is outside the video's frames 0..6"):
        player.render(video.cameras[4], time=6.5)
