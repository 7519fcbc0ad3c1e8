"""A light-field video on a Dask LocalCluster into a Zarr v3 store (froxwarp.distributed, froxwarp.io.zarr_store):
bit for bit the single-process stream, a killed worker loses no window and duplicates none, an interrupted run
resumes from the manifest, the store renders like the windows in memory, errors name the path or option."""

import logging
import os
import signal
import threading
import time

import numpy as np
import pytest
from devices import each_device
from test_cli import assert_png, run, run_json

pytest.importorskip("zarr")
distributed = pytest.importorskip("dask.distributed")

from froxwarp import distributed as fd  # noqa: E402
from froxwarp import video as fv  # noqa: E402
from froxwarp.io import FormatError, save_lightfield  # noqa: E402
from froxwarp.io.zarr_store import open_store, window_name, write_window  # noqa: E402
from froxwarp.scenes import render_classroom_video  # noqa: E402
from froxwarp.summary import jsonable  # noqa: E402

FRAMES = 6
ARRAY = dict(frame_rate=6.0, rows=3, cols=3, width=48, height=30, progress=False, trigger_offsets="columns")


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    lf = render_classroom_video(frames=FRAMES, **ARRAY).labelled_lightfield()
    path = tmp_path_factory.mktemp("distributed") / "video.lightfield"
    save_lightfield(path, lf)
    return lf, path


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as c, distributed.Client(c) as client:
        yield c, client


def _reference(source, *, device="cpu", **windows):
    """The single-process pipeline: froxwarp.video.stream's reduced windows and reports (on the CPU by default)."""
    return list(fv.stream(fv.open_video(source), device=device, **windows))


def _assert_store_equals(store_path, reference):
    store = open_store(store_path)
    assert store.done() == [w.frames for w in reference] == store.planned
    assert store.manifest["done"] == [window_name(w.frames) for w in reference]
    assert os.listdir(store_path / "incoming") == ["zarr.json"]  # no copy left half-written
    for w in reference:
        field, ref = store.load(w.frames, device="cpu"), w.reduced
        assert list(field.arrays()) == list(ref.arrays())
        for name, array in ref.arrays().items():
            got, want = field.numpy(name), array.numpy()
            assert got.dtype == want.dtype and got.shape == want.shape and got.tobytes() == want.tobytes(), name
        assert field.invalid_rays.tobytes() == ref.invalid_rays.tobytes()
        for attr in ("grid", "num_frames", "frame_rate", "color_scale", "input_rays", "reduction", "color_encoding",
                     "first_frame"):
            assert getattr(field, attr) == getattr(ref, attr), attr
        # the hash-table diagnostics depend on what the process ran before (learned capacities); timings vary
        assert _no_seconds(field.info["reduction"]) == _no_seconds(ref.info["reduction"])
        assert _no_seconds(store.attributes(w.frames)["report"]) == _no_seconds(w.report)


def _no_seconds(d):
    return {k: v for k, v in jsonable(d).items() if k != "seconds"}


def test_store_equals_the_single_process_stream(video, cluster, tmp_path):
    lf, path = video
    address = cluster[0].scheduler_address
    result = fd.run_video(path, tmp_path / "a.zarr", window=2, scheduler=address, device="cpu")
    assert [w.frames for w in result.ran] == [range(0, 2), range(2, 4), range(4, 6)] and result.cluster == "joined"
    assert {w.status for w in result.ran} == {"written"} and result.summary()["rays_5d"] > 0
    _assert_store_equals(tmp_path / "a.zarr", _reference(path, window=2))
    # windows shipped by the driver (a light field in memory), overlapping
    fd.run_video(lf, tmp_path / "b.zarr", window=3, step=2, scheduler=address, device="cpu", max_in_flight=1)
    _assert_store_equals(tmp_path / "b.zarr", _reference(lf, window=3, step=2))


@each_device
def test_a_killed_worker_loses_no_window_and_duplicates_none(video, tmp_path, device):
    """A worker process is killed while it writes a window (its copy in incoming/ is seen half-written): Dask runs
    the window again elsewhere; the store ends with every window once, equal to the single-process pipeline.
    On CUDA the two workers are froxwarp's GPU cluster (one GPU each where there are two, else both on one)."""
    _, path = video
    store = tmp_path / "k.zarr"
    killed: dict = {}

    def kill_a_writer(client, stop):
        pids = set(client.run(os.getpid).values())
        while not stop.is_set():  # a worker's copy of a window, named NAME.PID.TOKEN, appears in incoming/
            for entry in os.listdir(store / "incoming") if (store / "incoming").is_dir() else []:
                name, _, rest = entry.partition(".")
                pid = rest.split(".")[0]
                if pid.isdigit() and int(pid) in pids:
                    pid = int(pid)
                    os.kill(pid, signal.SIGKILL)
                    killed.update(pid=pid, window=name)
                    return
            time.sleep(0.001)

    cluster_device = "cpu" if device == "cpu" else "cuda"
    with fd.cluster_client(workers=2, device=cluster_device,
                           cluster_options={"silence_logs": logging.CRITICAL}) as (client, _, worker_device):
        stop = threading.Event()
        watcher = threading.Thread(target=kill_a_writer, args=(client, stop))
        watcher.start()
        try:
            result = fd.run_video(path, store, window=1, scheduler=client.scheduler.address, device=worker_device)
        finally:
            stop.set()
            watcher.join()
        assert killed and killed["pid"] not in client.run(os.getpid).values()  # killed mid-run, mid-write
    assert sorted(w.frames.start for w in result.ran) == list(range(FRAMES))  # each window reported once
    windows = sorted(os.listdir(store / "windows"))
    assert windows == [f"{f:06d}-{f:06d}" for f in range(FRAMES)] + ["zarr.json"] and killed["window"] in windows
    _assert_store_equals(store, _reference(path, device=device, window=1))


class _Stop(Exception):
    pass


@each_device
def test_an_interrupted_run_resumes_from_the_manifest(video, tmp_path, device):
    _, path = video
    store = tmp_path / "r.zarr"

    def stop(done):
        raise _Stop

    with pytest.raises(_Stop):  # froxwarp's own LocalCluster, stopped on the way out
        fd.run_video(path, store, window=1, workers=1, device=device, on_window=stop)
    first = open_store(store).done()
    assert 1 <= len(first) < FRAMES and open_store(store).manifest["done"] == [window_name(r) for r in first]
    plans = []
    result = fd.run_video(path, store, window=1, workers=1, device=device, on_plan=lambda p, todo: plans.append(todo))
    assert plans[0] == [r for r in open_store(store).planned if r not in first]  # only the missing windows
    assert [w.frames for w in result.ran] == plans[0] and result.skipped == first
    _assert_store_equals(store, _reference(path, device=device, window=1))
    again = fd.run_video(path, store, window=1, device=device)  # nothing left: no cluster started
    assert again.ran == [] and again.cluster == "none" and len(again.skipped) == FRAMES


def test_window_writes_are_idempotent(video, cluster, tmp_path):
    lf, _ = video
    ref = _reference(lf, window=3)
    fd.run_video(lf, tmp_path / "w.zarr", window=3, frames=range(0, 3), scheduler=cluster[0].scheduler_address)
    store = open_store(tmp_path / "w.zarr")
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "w.zarr" / "windows" / "000000-000002").rglob("*")}
    assert write_window(store.path, ref[0].reduced, ref[0].report) is False  # a second attempt: left as it was
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "w.zarr" / "windows" / "000000-000002").rglob("*")}
    assert before == after and os.listdir(store.path / "incoming") == ["zarr.json"]


def test_the_store_renders_like_the_windows_in_memory(video, cluster, tmp_path):
    lf, path = video
    fd.run_video(path, tmp_path / "v.zarr", window=2, scheduler=cluster[0].scheduler_address, device="cpu")
    player = open_store(tmp_path / "v.zarr").video(device="cpu", cache=1)
    memory = fv.WindowedVideo(w.reduced for w in _reference(path, window=2))
    assert player.frames == memory.frames == range(0, FRAMES)
    for t in (0.25, 3.5, 5.0, 1.0):
        a, b = player.render(lf.cameras[4], time=t), memory.render(lf.cameras[4], time=t)
        assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)
    assert len(player._loaded) == 1 and player.field_at(1.0).first_frame == 0


def test_errors_name_the_path_or_option(video, cluster, tmp_path):
    lf, path = video
    with pytest.raises(FileNotFoundError, match="nope.lightfield: no such file"):
        fd.run_video(tmp_path / "nope.lightfield", tmp_path / "x.zarr", window=2)
    with pytest.raises(FileNotFoundError, match="the parent folder .*missing does not exist"):
        fd.run_video(path, tmp_path / "missing" / "x.zarr", window=2)
    with pytest.raises(ValueError, match="mode 'median': choose one of mean-all"):
        fd.run_video(path, tmp_path / "x.zarr", window=2, mode="median")
    with pytest.raises(ValueError, match="step 3 > window 2"):
        fd.run_video(path, tmp_path / "x.zarr", window=2, step=3)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "a.txt").write_text("x")
    with pytest.raises(FormatError, match="other: not a Zarr store"):
        fd.run_video(path, tmp_path / "other", window=2)
    with pytest.raises(FileExistsError, match="not a Zarr store .*; refusing to delete it"):
        fd.run_video(path, tmp_path / "other", window=2, overwrite=True)
    (tmp_path / "afile.zarr").write_text("x")
    with pytest.raises(FileExistsError, match="afile.zarr: not a Zarr store .*; refusing to delete it"):
        fd.run_video(path, tmp_path / "afile.zarr", window=2, overwrite=True)
    assert (tmp_path / "afile.zarr").read_text() == "x" and (tmp_path / "other" / "a.txt").read_text() == "x"
    with pytest.raises(ValueError, match=r"scheduler tcp://127.0.0.1:9: cannot connect"):
        fd.run_video(path, tmp_path / "t.zarr", window=2, scheduler="tcp://127.0.0.1:9", connect_timeout=1)
    store = fd.run_video(lf, tmp_path / "s.zarr", window=2, frames=range(0, 2), device="cpu",
                         scheduler=cluster[0].scheduler_address).store
    with pytest.raises(FileExistsError, match=r"s.zarr: a store made with other settings \(step: 2 there, 3 now, window: 2"):
        fd.run_video(lf, store, window=3, frames=range(0, 2))
    with pytest.raises(IndexError, match=r"s.zarr: no window 000002-000003 \(done: 000000-000001\)"):
        open_store(store).load("000002-000003")
    with pytest.raises(FileNotFoundError, match="nostore.zarr: no such store"):
        open_store(tmp_path / "nostore.zarr")
    with pytest.raises(ValueError, match="pass num_frames"):
        fd.run_video(iter([lf.frames([0])]), tmp_path / "i.zarr", window=1)


def test_cli_runs_resumes_inspects_and_renders(video, cluster, tmp_path):
    _, path = video
    store = tmp_path / "c.zarr"
    address = cluster[0].scheduler_address
    data = run_json("cluster", "run", path, "-o", store, "--window", 2, "--scheduler", address, "--device", "cpu")
    assert (data["windows"], data["ran"], data["skipped"]) == (3, 3, 0) and data["rays_5d"] > 0
    again = run_json("cluster", "run", path, "-o", store, "--window", 2, "--device", "cpu")  # resumes: nothing to do
    assert (again["ran"], again["skipped"]) == (0, 3)
    _, _, err = run("cluster", "run", path, "-o", store, "--window", 3, "--device", "cpu", expect=2)
    assert err.strip().splitlines()[-1].endswith("; pass --overwrite or choose another path")
    info = run_json("cluster", "info", store)
    assert info["done"] == ["000000-000001", "000002-000003", "000004-000005"] and info["missing"] == []
    one = run_json("cluster", "info", store, "--window", "000002-000003")
    assert one["field"]["reduction"] == "temporal-median-lambertian" and one["report"]["frames"] == [2, 3]
    _, out, _ = run("cluster", "info", store, "--window", -1)
    assert out.startswith("window 000004-000005: FroxelField(")
    frames = run_json("cluster", "render", store, "--times", "0:5:1", "-o", tmp_path / "frames", "--device", "cpu")
    assert len(frames["frames"]) == 6 and all(f["coverage"] > 0.9 for f in frames["frames"])
    assert_png(tmp_path / "frames" / "t00005.png", (48, 30))
    _, _, err = run("cluster", "render", store, "--times", "0:1", "-o", tmp_path / "frames", "--device", "cpu", expect=2)
    assert "already holds t00000.png and 5 more from an earlier run; pass --overwrite" in err
    run("cluster", "render", store, "--times", "0:1", "-o", tmp_path / "frames", "--overwrite", "--device", "cpu")


@pytest.mark.parametrize("argv, message", [
    (["run", "{video}", "-o", "{tmp}/x.zarr", "--window", 2, "--step", 3], "--step 3 > --window 2 would skip frames"),
    (["run", "{tmp}/nope.lightfield", "-o", "{tmp}/x.zarr"], "nope.lightfield: no such file or folder"),
    (["run", "{video}", "-o", "{tmp}/x.zarr", "--device", "cuda:7"], "--device cuda:7: this machine has"),
    (["run", "{video}", "-o", "{video}"], "froxwarp never writes over its input"),
    (["info", "{tmp}/nope.zarr"], "nope.zarr: no such store"),
    (["info", "{video}"], "video.lightfield: not a Zarr store"),
    (["render", "{tmp}/nope.zarr", "--times", "0:1", "-o", "{tmp}/f"], "nope.zarr: no such store"),
])
def test_cli_errors_are_one_line(video, tmp_path, argv, message):
    _, path = video
    argv = [str(a).format(video=path, tmp=tmp_path) for a in argv]
    code, _, err = run("cluster", *argv, expect=None)
    lines = err.strip().splitlines()
    assert code in (2, 3) and message in lines[-1] and lines[-1].startswith("froxwarp cluster: error:"), err


def test_cluster_kind_follows_the_device():
    import warp as wp

    assert fd.cluster_kind("cpu") == "cpu" and fd.cluster_kind("cuda:1") == fd.cluster_kind("CUDA") == "cuda"
    assert fd.cluster_kind(None) == ("cuda" if wp.get_cuda_device_count() else "cpu")
    with pytest.raises(ValueError, match="workers=0: must be >= 1"):
        with fd.cluster_client(workers=0):
            pass


def test_the_benchmark_extrapolates_linearly_in_windows():
    from benchmarks import distributed_bench as bench

    run = {"workers": 1, "frames_per_second": 4.0, "task_seconds_mean": 1.0, "cpu_seconds_per_window_median": 0.9,
           "overhead_per_window": 0.01, "worker_peak_rss_mib": [400.0]}
    res = {"inputs": {"window": 4, "frames": 8, "rays": 800, "lightfield_bytes": 5600},
           "runs": [run, {**run, "workers": 2, "frames_per_second": 7.0, "overhead_per_window": 0.05}],
           "noop": {"batch_per_task": 0.002},
           "sizes": [{"frames": 4, "windows": 1, "bytes": 1100, "disk_bytes": 4096, "files": 30, "manifest_bytes": 500},
                     {"frames": 8, "windows": 2, "bytes": 2100, "disk_bytes": 8192, "files": 59, "manifest_bytes": 520}]}
    x = bench.extrapolate(res, 100_000)
    assert x["windows"] == 25_000 and x["rays"] == 10_000_000 and x["lightfield_bytes"] == 70_000_000
    assert x["store_bytes"] == 2100 + 1000 * 24_998 and x["manifest_bytes"] == 520 + 20 * 24_998
    assert x["worker_hours"] == pytest.approx(25_000 / 3600) and x["cpu_hours"] == pytest.approx(0.9 * 25_000 / 3600)
    assert x["wall_hours"] == {"1": pytest.approx(25_000 / 3600), "2": pytest.approx(100_000 / 7 / 3600)}
    assert x["scheduler_seconds"] == pytest.approx(50.0) and x["worker_peak_rss_mib"] == 400.0


def test_the_benchmark_finds_a_store_that_differs_from_the_stream(video, cluster, tmp_path):
    """The GPU run's bit-equality check (benchmarks.distributed_bench): equal stores pass, one changed array or a
    missing window fails, named."""
    from benchmarks import distributed_bench as bench

    _, path = video
    fd.run_video(path, tmp_path / "a.zarr", window=3, scheduler=cluster[0].scheduler_address, device="cpu")
    reference = bench._digests((w.frames, w.reduced) for w in _reference(path, window=3))
    ok = bench._store_matches(tmp_path / "a.zarr", reference)
    assert ok["bit_identical"] and ok["windows"] == 2 and ok["arrays"] == sum(len(v) for v in reference.values())
    window = sorted(reference)[-1]
    name = sorted(reference[window])[0]
    changed = {w: dict(v) for w, v in reference.items()}
    changed[window][name] = "0" * 64
    bad = bench._store_matches(tmp_path / "a.zarr", changed)
    assert not bad["bit_identical"] and bad["differing"] == [f"{window}/{name}"]
    extra = {**reference, "frames-999": reference[window]}
    assert not bench._store_matches(tmp_path / "a.zarr", extra)["bit_identical"]


def test_gpu_workers_each_see_their_own_gpu_alone(monkeypatch):
    """Without dask-cuda, worker i of a GPU cluster starts with CUDA_VISIBLE_DEVICES set to its GPU (checked in
    the worker processes; no GPU needed), and cuda:N / this process's own CUDA_VISIBLE_DEVICES map to the
    physical GPUs."""
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    assert fd._physical_gpus(None, 2) == ["0", "1"] and fd._physical_gpus("cuda", 2) == ["0", "1"]
    assert fd._physical_gpus("cuda:1", 2) == ["1"]
    with pytest.raises(ValueError, match="device=cuda:2: this machine has 2 CUDA device"):
        fd._physical_gpus("cuda:2", 2)
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3, 5")
    assert fd._physical_gpus(None, 2) == ["3", "5"] and fd._physical_gpus("cuda:1", 2) == ["5"]
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    with pytest.raises(ValueError, match="no GPU given"):
        fd.visible_device_cluster([])
    with fd.visible_device_cluster(["0", "1"], workers=3) as cluster, distributed.Client(cluster) as client:
        seen = client.run(lambda: os.environ.get("CUDA_VISIBLE_DEVICES"))
        assert sorted(seen.values()) == ["0", "0", "1"] and os.environ.get("CUDA_VISIBLE_DEVICES") is None
        assert client.submit(abs, -3).result() == 3
