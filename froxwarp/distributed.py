"""Long light-field videos on a Dask cluster, into a chunked Zarr v3 store: one task per window.

::

    from froxwarp import distributed
    run = distributed.run_video("capture.lightfield", "capture.zarr", window=8)   # a LocalCluster here
    run = distributed.run_video("capture/", "capture.zarr", window=8, scheduler="tcp://head:8786")

In a script, call it under ``if __name__ == "__main__":``: the local cluster's workers are spawned processes,
which import the script (code piped to ``python -`` cannot start them).

Each task reads its window (a path source: the worker reads those frames itself; a light field in memory
or an iterator of frames: the driver reads the window and ships it), runs :func:`froxwarp.video.stream`'s
pipeline on the worker's device (froxelize → classify → classify_temporal → reduce_temporal) and writes the
reduced window into the store (:func:`froxwarp.io.zarr_store.write_window`: whole or not at all, once).
So the store equals the single-process ``stream`` bit for bit (every array), a worker killed mid-run loses
no window (Dask runs its task again elsewhere) and duplicates none (the second writer finds the window
there), and a run interrupted and started again runs only the windows the store lacks.

Clusters: ``scheduler=ADDRESS`` joins a running one (its workers must see the store's folder and the
source's path); otherwise froxwarp starts and stops a ``LocalCluster`` of ``workers`` processes, one thread
each (CPU: one per core by default), or on CUDA one worker per GPU, each started with ``CUDA_VISIBLE_DEVICES`` set
to its GPU alone (dask-cuda's ``LocalCUDACluster`` when installed, else :func:`visible_device_cluster`;
``device="cuda:N"``: every worker on GPU N). Measured throughput and scheduler overhead: ``benchmarks/results/distributed_cpu.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import secrets
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import warp as wp

from .grid import FroxelGrid
from .lightfield import LightField
from .summary import jsonable
from .video import VideoSource, open_video, stream, window_ranges

__all__ = ["RunResult", "WindowDone", "cluster_client", "cluster_kind", "run_video", "visible_device_cluster"]


@dataclasses.dataclass
class WindowDone:
    """One finished window task: ``status`` ``"written"`` or ``"already-done"`` (an earlier attempt wrote it);
    ``report`` as :class:`froxwarp.video.WindowResult`'s; ``seconds`` of the task: ``window`` (read + pipeline)
    and ``write`` wall seconds, ``cpu`` seconds of the worker process meanwhile (empty when already done);
    ``worker`` address and process id that ran it."""

    frames: range
    status: str
    report: dict[str, Any]
    seconds: dict[str, float]
    worker: str
    pid: int


@dataclasses.dataclass
class RunResult:
    """A finished :func:`run_video`: the store, windows ``ran`` (this run) and ``skipped`` (done before),
    wall ``seconds`` of the whole run and of the cluster's start, ``workers`` used, ``cluster`` kind."""

    store: Path
    windows: list[range]
    ran: list[WindowDone]
    skipped: list[range]
    seconds: float
    startup_seconds: float
    workers: int
    cluster: str

    @property
    def frames_per_second(self) -> float:
        """Frames of the windows run per wall second, the cluster's start excluded."""
        frames = sum(len(w.frames) for w in self.ran)
        return frames / max(1e-9, self.seconds - self.startup_seconds)

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures of the run."""
        totals = {k: sum(w.report.get(k, 0) for w in self.ran) for k in ("rays", "rays_4d", "rays_5d")}
        return {"store": str(self.store), "windows": len(self.windows), "ran": len(self.ran),
                "skipped": len(self.skipped), "rewritten": sum(w.status != "written" for w in self.ran),
                "seconds": self.seconds, "startup_seconds": self.startup_seconds,
                "frames_per_second": self.frames_per_second, "workers": self.workers, "cluster": self.cluster,
                **totals}


def cluster_kind(device: str | None = None) -> str:
    """The cluster froxwarp starts for ``device``: ``"cuda"`` (CUDA devices present and ``device`` not
    ``"cpu"``) or ``"cpu"``."""
    if device is not None and str(device).lower() == "cpu":
        return "cpu"
    if device is not None and str(device).lower().startswith("cuda"):
        return "cuda"
    return "cuda" if wp.get_cuda_device_count() > 0 else "cpu"


@contextlib.contextmanager
def cluster_client(scheduler: str | None = None, *, workers: int | None = None, device: str | None = None,
                   connect_timeout: float = 10.0, cluster_options: dict[str, Any] | None = None
                   ) -> Iterator[tuple[Any, str, str | None]]:
    """A ``dask.distributed.Client`` and the cluster kind (and the device each worker should use, None: its own
    default), closed (the cluster it started stopped) on exit.

    Args:
        scheduler: a running scheduler's address (``tcp://host:8786``) to join; None: start a local cluster.
        workers: processes of the local cluster (default: one per core on the CPU, one per GPU on CUDA).
        device: ``"cpu"``, ``"cuda"`` or None (CUDA when present); picks the local cluster's kind.
        connect_timeout: seconds to wait for ``scheduler``.
        cluster_options: more keywords for ``LocalCluster`` / ``LocalCUDACluster`` (e.g. ``memory_limit``).
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("froxwarp.distributed needs dask.distributed: pip install 'froxwarp[distributed]'") from None
    if workers is not None and int(workers) < 1:
        raise ValueError(f"workers={workers}: must be >= 1")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{connect_timeout}s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"scheduler {scheduler}: cannot connect ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
        try:
            yield client, "joined", None if device is None else str(device)
        finally:
            client.close()
        return
    kind = cluster_kind(device)
    options = {"dashboard_address": ":0", "silence_logs": logging.ERROR, **(cluster_options or {})}
    if kind == "cpu":
        cluster = LocalCluster(n_workers=int(workers or os.cpu_count() or 1), threads_per_worker=1, processes=True,
                               **options)
        worker_device: str | None = "cpu"
    else:
        gpus = wp.get_cuda_device_count()
        if gpus == 0:
            raise ValueError(f"device={device}: this machine has no CUDA device")
        ids = _physical_gpus(device, gpus)
        try:
            from dask_cuda import LocalCUDACluster
        except ImportError:
            cluster = visible_device_cluster(ids, workers=int(workers or len(ids)), **options)
        else:
            cluster = LocalCUDACluster(n_workers=int(workers or len(ids)), threads_per_worker=1,
                                       CUDA_VISIBLE_DEVICES=",".join(ids), **options)
            kind = "cuda (dask-cuda)"
        worker_device = None  # each worker sees its own GPU alone, as cuda:0
    try:
        client = Client(cluster)
        try:
            yield client, kind, worker_device
        finally:
            client.close()
    finally:
        cluster.close()


def _physical_gpus(device: str | None, gpus: int) -> list[str]:
    """The ``CUDA_VISIBLE_DEVICES`` entries of the GPUs the workers use: every GPU this process sees, or the one
    ``cuda:N`` names (entries of this process's own ``CUDA_VISIBLE_DEVICES`` when it has one)."""
    visible = [x.strip() for x in os.environ.get("CUDA_VISIBLE_DEVICES", "").split(",") if x.strip()]
    mapping = visible if visible else [str(i) for i in range(gpus)]
    if device is not None and ":" in str(device):
        index = int(str(device).split(":", 1)[1])
        if not 0 <= index < gpus:
            raise ValueError(f"device={device}: this machine has {gpus} CUDA device(s)")
        return [mapping[index]]
    return mapping[:gpus]


def visible_device_cluster(gpus: list[str], *, workers: int | None = None, dashboard_address: str = ":0",
                           silence_logs: int = logging.ERROR, **worker_options: Any):
    """A local Dask cluster of ``workers`` processes (default one per GPU), one thread each, worker ``i`` started
    with ``CUDA_VISIBLE_DEVICES=gpus[i % len(gpus)]`` so that it sees its GPU alone (as ``cuda:0``) and creates
    no context on the others: what dask-cuda's ``LocalCUDACluster`` does, for machines without dask-cuda.
    ``worker_options``: more keywords of each worker's ``Nanny`` (e.g. ``memory_limit``)."""
    from dask.distributed import Nanny, Scheduler, SpecCluster

    if not gpus:
        raise ValueError("visible_device_cluster: no GPU given")
    n = int(workers or len(gpus))
    specs = {i: {"cls": Nanny, "options": {"nthreads": 1, **worker_options,
                                           "env": {**worker_options.get("env", {}),
                                                   "CUDA_VISIBLE_DEVICES": str(gpus[i % len(gpus)])}}}
             for i in range(n)}
    return SpecCluster(workers=specs, scheduler={"cls": Scheduler, "options": {"dashboard_address": dashboard_address}},
                       silence_logs=silence_logs)


def run_video(
    source: str | os.PathLike | LightField | VideoSource | Iterable[LightField],
    store: str | os.PathLike,
    *,
    window: int,
    step: int | None = None,
    frames: range | None = None,
    num_frames: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    device: str | None = None,
    grid: FroxelGrid | None = None,
    classify_options: dict[str, Any] | None = None,
    temporal_options: dict[str, Any] | None = None,
    mode: str = "median-lambertian",
    source_options: dict[str, Any] | None = None,
    overwrite: bool = False,
    retries: int = 2,
    chunk_bytes: int | None = None,
    compress: bool = True,
    max_in_flight: int | None = None,
    on_window: Callable[[WindowDone], None] | None = None,
    on_plan: Callable[[list[range], list[range]], None] | None = None,
    cluster_options: dict[str, Any] | None = None,
    connect_timeout: float = 10.0,
) -> RunResult:
    """Process a light-field video on a Dask cluster, one task per window, into the Zarr v3 store ``store``.

    Args:
        source: a path (any layout :func:`froxwarp.open_video` reads; each worker reads its window's frames —
            the path must be visible to the workers), a :class:`LightField`, a :class:`VideoSource` or an
            iterable of one-frame light fields (the driver reads each window and ships it to a worker).
        store: the store's folder (``*.zarr``); an existing store made with the same settings is resumed (only
            its missing windows run).
        window, step, frames: the windows (:func:`froxwarp.video.window_ranges`).
        num_frames: with an iterable source, its length (required: the store plans every window).
        scheduler: join this running Dask scheduler; None: start a local cluster (:func:`cluster_client`).
        workers: local cluster processes; device: ``"cpu"``, ``"cuda"``, ``"cuda:N"`` or None (CUDA when present).
        grid, classify_options, temporal_options, mode: as :func:`froxwarp.video.stream`.
        source_options: ``cameras`` and ``frame_rate``, ``depth_channel``, ``background_depth`` for a path source.
        overwrite: replace a store made with other settings.
        retries: times Dask reruns a window whose task raised (a worker that dies has its tasks moved anyway).
        chunk_bytes, compress: chunking and Zstandard compression of the arrays (:func:`write_window`).
        max_in_flight: windows shipped by the driver and not finished yet at most (default twice the workers).
        on_window: called on the driver with each :class:`WindowDone` as it finishes (progress bars).
        on_plan: called with (windows planned, windows to run) before any task starts.
        cluster_options: more keywords for the local cluster; connect_timeout: seconds to wait for ``scheduler``.
    """
    from .io.zarr_store import create_store
    from .reduction import MODES

    if mode not in MODES:  # before any cluster starts
        raise ValueError(f"mode {mode!r}: choose one of {', '.join(MODES)}")
    by_path = isinstance(source, (str, os.PathLike))
    options = dict(source_options or {})
    if by_path:
        if not Path(source).exists():
            raise FileNotFoundError(f"{source}: no such file or folder")
        video = open_video(source, **options)
    else:
        video = source if isinstance(source, VideoSource) else open_video(source, num_frames=num_frames)
        if options:
            raise ValueError(f"source_options {sorted(options)} apply to a path source only")
    if video.num_frames is None:
        raise ValueError("run_video: the frame iterator's length is unknown; pass num_frames")
    planned = window_ranges(video.num_frames, window=window, step=step, frames=frames)
    cams = video.cameras
    settings = jsonable({"window": int(window), "step": int(step or window),
                         "frames": [planned[0].start, planned[-1].stop - 1], "mode": mode,
                         "classify": {"method": "aware", **(classify_options or {})},
                         "temporal": temporal_options or {}, "grid": None if grid is None else grid.to_dict()})
    out = create_store(store, cameras=cams, grid=grid or FroxelGrid.from_cameras(cams), windows=planned,
                       settings=settings, source=str(source) if by_path else video.name, num_frames=video.num_frames,
                       overwrite=overwrite)
    out.clean_incoming()
    todo = out.missing()
    skipped = [r for r in planned if r not in todo]
    if on_plan is not None:
        on_plan(planned, todo)
    start = time.perf_counter()
    ran: list[WindowDone] = []
    if not todo:
        out.mark_done()
        return RunResult(out.path, planned, ran, skipped, 0.0, 0.0, 0, "none")
    task = {"store": str(out.path.resolve()), "device": device, "grid": grid, "mode": mode, "compress": compress,
            "classify_options": classify_options, "temporal_options": temporal_options,
            "chunk_bytes": chunk_bytes, "cameras": cams.to_dict()}
    if by_path:
        task["path"], task["source_options"] = str(Path(source).resolve()), options
    try:
        with cluster_client(scheduler, workers=workers, device=device, cluster_options=cluster_options,
                            connect_timeout=connect_timeout) as (client, kind, worker_dev):
            task["device"] = worker_dev
            startup = time.perf_counter() - start
            n_workers = max(1, len(client.nthreads()))
            limit = len(todo) if by_path else int(max_in_flight or 2 * n_workers)
            with contextlib.closing(_drive(client, task, todo, None if by_path else video, limit, int(retries),
                                           out)) as finished:  # closing it cancels what is left
                for done in finished:
                    ran.append(done)
                    if on_window is not None:
                        on_window(done)
            seconds = time.perf_counter() - start
    finally:
        out.mark_done()  # after the local cluster stopped: a window finished while it stopped counts too
    out.clean_incoming()
    ran.sort(key=lambda w: w.frames.start)
    return RunResult(out.path, planned, ran, skipped, seconds, startup, n_workers, kind)


def _drive(client, task: dict[str, Any], todo: list[range], video: VideoSource | None, limit: int, retries: int,
           out) -> Iterator[WindowDone]:
    """Submit the windows (at most ``limit`` in flight; ``video``: read them here and ship them) and yield each as
    it finishes; on any exception, the tasks not finished are cancelled."""
    from dask.distributed import as_completed

    from .io.zarr_store import window_name

    token = secrets.token_hex(4)
    pending = iter(todo)

    def submit(frames: range):
        lf = None if video is None else video.read(frames)
        return client.submit(_window_task, task, frames.start, frames.stop, lf,
                             key=f"froxwarp-window-{token}-{window_name(frames)}", retries=retries, pure=False)

    futures = as_completed(loop=client.loop)
    last_flush = time.perf_counter()
    try:
        for frames in _take(pending, limit):
            futures.add(submit(frames))
        for future in futures:
            done = _window_done(future.result())
            future.release()
            for frames in _take(pending, 1 if video is not None else 0):
                futures.add(submit(frames))
            if time.perf_counter() - last_flush > 2.0:  # the manifest's done list, not on every window
                out.mark_done()
                last_flush = time.perf_counter()
            yield done
    except BaseException:
        for future in list(futures.futures):
            future.cancel()
        raise


def _take(iterator: Iterator[range], n: int) -> list[range]:
    out = []
    for _ in range(n):
        item = next(iterator, None)
        if item is None:
            break
        out.append(item)
    return out


def _window_done(result: dict[str, Any]) -> WindowDone:
    return WindowDone(range(result["start"], result["stop"]), result["status"], result["report"], result["seconds"],
                      result["worker"], result["pid"])


# -- on the worker -------------------------------------------------------------------------------------------
def _window_task(task: dict[str, Any], start: int, stop: int, lightfield: LightField | None) -> dict[str, Any]:
    """One window on a worker: read, the stream pipeline, the idempotent write; returns what the driver records."""
    from .cameras import CameraArray
    from .io.zarr_store import CHUNK_BYTES, VideoStore, write_window

    frames = range(start, stop)
    worker = _worker_name()
    store = VideoStore(task["store"], {})
    if store.has_window(frames):  # an earlier attempt (its worker died before reporting) wrote it
        report = store.attributes(frames)["report"]
        return {"start": start, "stop": stop, "status": "already-done", "report": report, "seconds": {},
                "worker": worker, "pid": os.getpid()}
    t0, c0 = time.perf_counter(), time.process_time()
    if lightfield is None:
        from .io import load_lightfield_any

        path, options = task["path"], dict(task["source_options"])
        cameras = options.pop("cameras", None)

        def read(rng: range) -> LightField:
            return load_lightfield_any(path, cameras=cameras, frames=rng, **options)
    else:
        def read(rng: range) -> LightField:
            return lightfield.frames(slice(rng.start - lightfield.first_frame, rng.stop - lightfield.first_frame))

    source = VideoSource(read, cameras=CameraArray.from_dict(task["cameras"]), num_frames=stop)
    results = stream(source, window=len(frames), frames=frames, device=task["device"],
                     grid=task["grid"], classify_options=task["classify_options"],
                     temporal_options=task["temporal_options"], mode=task["mode"])
    result = next(results)
    t1 = time.perf_counter()
    written = write_window(task["store"], result.reduced, result.report,
                           chunk_bytes=task["chunk_bytes"] or CHUNK_BYTES, compress=task["compress"])
    report = jsonable(result.report)
    result = None
    next(results, None)  # lets stream release the window and return freed heap pages
    return {"start": start, "stop": stop, "status": "written" if written else "already-done", "report": report,
            "seconds": {"window": t1 - t0, "write": time.perf_counter() - t1, "cpu": time.process_time() - c0},
            "worker": worker, "pid": os.getpid()}


def _worker_name() -> str:
    try:
        from dask.distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"
