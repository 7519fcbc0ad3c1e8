"""Windows staged ahead (froxwarp.streaming): the ring's slots are reused and never refilled while a window
still uses them, staged windows are their source's frames, the invalid-ray count on the device is the host's,
and stream() through the stager gives fields bit-identical to the unstreamed pipeline."""

import threading
import time

import numpy as np
import pytest
import warp as wp

import froxwarp as fw
from froxwarp import video as fv
from froxwarp.kernels import keys as key_kernels
from froxwarp.scenes import render_classroom_video
from froxwarp.streaming import WindowStager

from devices import needs_cuda
from handbuilt import small_cameras

FRAMES = 7
ARRAY = dict(frame_rate=6.0, rows=3, cols=3, width=40, height=24, progress=False, trigger_offsets="columns")
CPU = wp.get_device("cpu")


@pytest.fixture(scope="module")
def video():
    return render_classroom_video(frames=FRAMES, **ARRAY).labelled_lightfield()


def _frames_iter(video, fail_at=None):
    for f in range(video.num_frames):
        if f == fail_at:
            raise RuntimeError(f"camera driver lost frame {f}")
        yield video.frames([f])


def _window(video, rng):
    return video.frames(slice(rng.start, rng.stop))


def _no_read_ahead_threads():
    return not any(t.name == "froxwarp-read-ahead" and t.is_alive() for t in threading.enumerate())


@pytest.mark.parametrize("chunk", [1, 3, 32, 40])
def test_the_device_counts_the_invalid_rays_the_host_counts(chunk):
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 9.0, size=(5, 7, 40)).astype(np.float32)  # 5 cameras of 40x7
    flat = depth.reshape(-1)
    for value, n in [(np.nan, 37), (-np.inf, 5), (0.0, 11), (-1.0, 9), (np.inf, 20), (np.float32(1e-30), 4)]:
        flat[rng.choice(flat.size, n, replace=False)] = value
    depth[2] = np.nan  # a camera of nothing but invalid rays
    lf = fw.LightField(_cams(5, 40, 7), np.zeros((5, 7, 40, 3), np.uint8), depth)
    counts = wp.zeros(5, dtype=wp.int64, device=CPU)
    runs = -(-40 // chunk)
    wp.launch(key_kernels.count_invalid_rays, dim=5 * 7 * runs, inputs=[wp.array(flat, device=CPU), 40, chunk, 7],
              outputs=[counts], device=CPU)
    assert counts.numpy().tolist() == lf.invalid_counts()[0].tolist()
    assert counts.numpy()[2] == 7 * 40


def _cams(n, width, height):
    return small_cameras(rows=1, cols=n, width=width, height=height)


def test_staged_windows_are_the_source_frames_and_slots_are_reused(video):
    source = fv.open_video(_frames_iter(video), num_frames=FRAMES)
    with WindowStager(source, window=3, step=2, device=CPU, slots=2) as stager:
        seen = []
        for staged in stager:
            want = _window(video, staged.frames)
            lf = staged.lightfield
            assert lf.first_frame == staged.frames.start and lf.num_frames == len(staged.frames)
            assert np.array_equal(lf.color, want.color) and np.array_equal(lf.depth, want.depth)
            assert np.array_equal(lf.labels, want.labels)
            assert lf.invalid_counts().tolist() == want.invalid_counts().tolist()
            assert np.shares_memory(staged.resident.depth[0].numpy(), lf.depth)  # CPU: the slot itself
            seen.append((staged.frames, staged.slot, stager._slots[staged.slot].host_depth.ptr))
            staged.release()
    assert [s[0] for s in seen] == [range(0, 3), range(2, 5), range(4, 7)]
    assert [s[1] for s in seen] == [0, 1, 0]
    assert seen[0][2] == seen[2][2] != seen[1][2]  # the same memory, refilled
    assert _no_read_ahead_threads()


def test_a_window_held_is_never_refilled(video):
    source = fv.open_video(video)
    with WindowStager(source, window=2, device=CPU, slots=2) as stager:
        it = iter(stager)
        first = next(it)
        copy = first.lightfield.color.copy(), first.lightfield.depth.copy()
        second = next(it)
        second.release()  # slot 1 free again: the producer refills it with frames 4-5, then must wait for slot 0
        deadline = time.time() + 10
        while stager._ready.qsize() < 1 and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        assert stager._ready.qsize() == 1  # frames 4-5 staged; frames 6.. wait for the held slot
        assert np.array_equal(first.lightfield.color, copy[0]) and np.array_equal(first.lightfield.depth, copy[1])
        with pytest.raises(RuntimeError, match="already released"):
            second.release()
        first.release()
        rest = [w.frames for w in it if w.release() is None]
    assert rest == [range(4, 6), range(5, 7)]


@pytest.mark.parametrize("kind,window,step,read_ahead,slots", [
    ("memory", 3, None, True, 2),
    ("iterator", 3, 2, True, 2),
    ("iterator", 2, None, False, 1),
    ("memory", 4, 1, True, 3),
])
def test_stream_through_the_stager_is_the_unstreamed_pipeline(video, kind, window, step, read_ahead, slots):
    source = fv.open_video(video) if kind == "memory" else fv.open_video(_frames_iter(video), num_frames=FRAMES)
    results = list(fv.stream(source, window=window, step=step, device=CPU, keep_lightfield=True, keep_full=True,
                             read_ahead=read_ahead, slots=slots))
    assert [r.frames for r in results] == fv.window_ranges(FRAMES, window=window, step=step)
    for r in results:
        lf = _window(video, r.frames)
        # kept light fields were copied out of the ring before their slot was refilled
        assert np.array_equal(r.lightfield.color, lf.color) and np.array_equal(r.lightfield.depth, lf.depth)
        field = fw.froxelize(lf, device=CPU)
        classes = fw.classify(field, method="aware", assign=False)
        temporal = fw.classify_temporal(field, classes)
        reduced = fw.reduce_temporal(field, temporal, classes)
        for name, array in field.arrays().items():
            assert np.array_equal(array.numpy(), getattr(r.field, name).numpy()), name
        assert r.field.invalid_rays.tolist() == field.invalid_rays.tolist()
        for name, array in reduced.arrays().items():
            assert np.array_equal(array.numpy(), getattr(r.reduced, name).numpy()), name
        assert np.array_equal(temporal.classes.numpy(), r.temporal.classes.numpy())
    assert _no_read_ahead_threads()


def test_an_iterator_of_unknown_length_is_windowed_like_a_known_one(video):
    """Through the stager: the windows of window_ranges (no trailing window inside the one before), a frame
    range that starts late and stops early, and refused steps."""
    def run(**kw):
        return [r.frames for r in fv.stream(fv.open_video(_frames_iter(video)), device=CPU, **kw)]

    assert run(window=3, step=2) == [range(0, 3), range(2, 5), range(4, 7)]
    assert run(window=3, frames=range(2, 6)) == [range(2, 5), range(5, 6)]
    assert run(window=4, step=3) == [range(0, 4), range(3, 7)]
    with pytest.raises(ValueError, match="step 4 > window 3 would skip frames"):
        run(window=3, step=4)
    with pytest.raises(ValueError, match="window and step must be >= 1"):
        run(window=2, step=0)
    assert _no_read_ahead_threads()


def test_a_source_shorter_than_it_said_is_an_error_on_both_paths(video):
    for staging in (True, False):
        source = fv.open_video(_frames_iter(video.frames(slice(0, 5))), num_frames=FRAMES)
        with pytest.raises(EOFError, match=r"frames 3\.\.5 asked for, the source gave 2 \(it was said to hold 7"):
            list(fv.stream(source, window=3, device=CPU, staging=staging))
    assert _no_read_ahead_threads()


def test_without_read_ahead_a_held_window_must_be_released_first(video):
    with WindowStager(fv.open_video(video), window=2, device=CPU, slots=1, read_ahead=False) as stager:
        it = iter(stager)
        first = next(it)
        with pytest.raises(RuntimeError, match="all 1 slot\\(s\\) are held: release a window"):
            next(it)
        first.release()  # the stream ended with the error; releasing is still fine
        assert not stager._slots


def test_closing_frees_the_slots_and_workspaces(video):
    stager = WindowStager(fv.open_video(video), window=2, device=CPU)
    it = iter(stager)  # (an iterator dropped, e.g. next(iter(stager)), closes the stager at once)
    staged = next(it)
    fw.froxelize(staged.resident, device=CPU)
    kept = staged.release(keep_lightfield=True)
    assert staged.resident is None and stager._slots and stager._workspaces
    stager.close()
    assert not stager._slots and not stager._workspaces and _no_read_ahead_threads()
    want = video.frames(slice(0, 2))
    assert np.array_equal(kept.color, want.color) and kept.invalid_counts().tolist() == want.invalid_counts().tolist()


def test_one_slot_per_window_at_most(video):
    with WindowStager(fv.open_video(video), window=FRAMES, device=CPU, slots=2) as stager:
        assert stager.num_slots == 1


def test_one_transform_workspace_serves_every_window(video):
    source = fv.open_video(video)
    with WindowStager(source, window=2, device=CPU) as stager:
        scratch = set()
        for staged in stager:
            fw.froxelize(staged.resident, device=CPU)
            (ws,) = staged.resident.workspaces.values()
            scratch.add((id(ws), ws.ray_slot.ptr, ws.keys.ptr))
            staged.release()
    assert len(scratch) == 1


def test_a_source_error_reaches_the_consumer_and_stops_the_producer(video):
    source = fv.open_video(_frames_iter(video, fail_at=4), num_frames=FRAMES)
    got = []
    with pytest.raises(RuntimeError, match="camera driver lost frame 4"):
        for r in fv.stream(source, window=2, device=CPU):
            got.append(r.frames)
    assert got == [range(0, 2), range(2, 4)]
    assert _no_read_ahead_threads()


def test_leaving_a_stream_early_stops_the_producer(video):
    results = fv.stream(fv.open_video(video), window=2, device=CPU)
    assert next(results).frames == range(0, 2)
    results.close()
    assert _no_read_ahead_threads()


def test_a_window_of_another_layout_is_refused(video):
    frames = list(_frames_iter(video))
    frames[3] = frames[3].replace(color=frames[3].color.astype(np.float32) / 255)
    with pytest.raises(ValueError, match=r"frames 3\.\.: colour dtype float32 / labels True differ from the first "
                                         r"window's uint8"):
        list(fv.stream(fv.open_video(iter(frames), num_frames=FRAMES), window=2, device=CPU))


def test_the_live_benchmark_reports_steady_state_apart_from_the_first_windows():
    from benchmarks import live_bench

    res = live_bench.run("cpu", size="2x2x48x30", frames=8, window=2, distinct=2, warm=1)
    staged, unstaged = res["staged"], res["unstaged"]
    assert len(staged["windows"]) == 4 and len(staged["first_windows"]) == 1 and staged["steady"]["windows"] == 3
    assert staged["steady"]["frames"] == 6 and staged["steady"]["frames_per_second"] > 0
    assert len(unstaged["windows"]) == 3 and unstaged["steady"]["windows"] == 2  # baseline: warm + 2 windows
    assert set(staged["steady"]["seconds_per_frame"]) >= {"transform", "classify", "temporal", "reduce", "upload"}
    assert "upload" not in unstaged["steady"]["seconds_per_frame"]
    assert res["speedup_staged_vs_unstaged"] > 0 and "CPU" in res["upload_one_frame"]["note"]
    # the same windows, the same reduced rays, on both paths
    assert [w["rays_5d"] for w in staged["windows"][:3]] == [w["rays_5d"] for w in unstaged["windows"]]
    md = live_bench.markdown(res, {"cpu": "test", "device": "cpu", "commit": "x", "warp": "y"})
    assert "| staged (pinned ring, copy stream) |" in md and "First windows" in md


@needs_cuda
@pytest.mark.parametrize("read_ahead,slots", [(True, 2), (True, 1), (False, 2), (True, 3)])
def test_cuda_staged_stream_equals_the_unstaged_stream(read_ahead, slots):
    """On CUDA the ring's events are what keeps a slot from being refilled while its transform reads it: the
    staged stream (copy stream, pinned slots) must give the unstaged stream's fields bit for bit."""
    lf = render_classroom_video(frames=10, frame_rate=6.0, rows=4, cols=4, width=320, height=200, progress=False,
                                trigger_offsets="columns").lightfield
    runs, infos = {}, []
    for staging in (False, True):
        runs[staging] = []
        for r in fv.stream(fv.open_video(lf), window=3, step=2, device="cuda:0", staging=staging, keep_full=True,
                           keep_lightfield=True, read_ahead=read_ahead, slots=slots):
            runs[staging].append((r.frames, {n: a.numpy() for n, a in r.reduced.arrays().items()}, r.field.invalid_rays,
                                  r.lightfield))
            if staging:
                infos.append(r.field.info)
    # the third use of a slot replays the insert stage's CUDA graphs (the first loads, the second captures):
    # 5 windows use a slot 3 times with one or two slots
    assert not any("graph_error" in i for i in infos), infos
    assert sum(i["graph_replays"] for i in infos) > 0 or slots > 2
    assert [r[0] for r in runs[True]] == [r[0] for r in runs[False]] == fv.window_ranges(10, window=3, step=2)
    for (frames, got, invalid, kept), (_, want, want_invalid, _) in zip(runs[True], runs[False]):
        assert invalid.tolist() == want_invalid.tolist()
        for name in want:
            assert np.array_equal(got[name], want[name]), (frames, name)
        window = _window(lf, frames)
        assert np.array_equal(kept.color, window.color) and np.array_equal(kept.depth, window.depth)
    assert _no_read_ahead_threads()


@needs_cuda
def test_cuda_a_slot_is_refilled_only_after_its_transform_read_it():
    """Drive the stager directly, one slot, release right after enqueuing each transform (no synchronisation):
    only the slot's ``consumed`` event keeps the next upload from overwriting what the transform still reads."""
    dev = wp.get_device("cuda:0")
    lf = render_classroom_video(frames=8, frame_rate=6.0, rows=4, cols=4, width=320, height=200, progress=False,
                                trigger_offsets="columns").lightfield
    fields = []
    with WindowStager(fv.open_video(lf), window=2, device=dev, slots=1) as stager:
        for staged in stager:
            fields.append((staged.frames, fw.froxelize(staged.resident, device=dev)))
            staged.release()
    assert [f for f, _ in fields] == fv.window_ranges(8, window=2)
    for frames, field in fields:
        want = fw.froxelize(lf.frames(slice(frames.start, frames.stop)), device=dev)
        for name, array in want.arrays().items():
            assert np.array_equal(array.numpy(), getattr(field, name).numpy()), (frames, name)


def test_the_live_benchmark_paces_from_the_first_steady_frame():
    """With --pace the compiling windows' frames come at once and pacing starts at the first steady frame, so the
    steady state cannot be a catch-up of frames queued while the first windows compiled."""
    import time

    from benchmarks import live_bench

    video = type("V", (), {"num_frames": 1, "color": [0], "depth": [0],
                           "restaged": lambda self, c, d, labels, first_frame: (first_frame, time.perf_counter())})()
    got = list(live_bench._replay(video, 6, 20.0, unpaced=2))
    assert [f for f, _ in got] == list(range(6))
    assert got[1][1] - got[0][1] < 0.02  # the unpaced frames at once
    gaps = [got[i][1] - got[2][1] for i in range(2, 6)]  # frame 2 + k no earlier than k / 20 s after frame 2
    assert all(g >= k / 20.0 - 1e-3 for k, g in enumerate(gaps)) and gaps[-1] < 3 / 20.0 + 0.05
