"""Froxel-transform benchmark: rays/s, time per stage, peak memory and bytes per ray vs ray count.

Each size runs in its own subprocess (so peak memory is per size). The input is the analytic
slanted-plane light field (exact depth, lambertian texture, background rows), or, with ``--scene
classroom``, the pyrender classroom. Times exclude the host→device upload (the light field is made
resident first with :func:`froxwarp.transform.upload`); the upload is reported separately.

Beside the transform (issue 25), each size reports:

* the upload as its own rows (CUDA): ``fw.upload`` as it is (pageable host memory, allocates), a pageable
  ``wp.copy`` into resident buffers, a pinned one (host arrays from ``wp.empty(..., device="cpu",
  pinned=True)``), each in ms and GB/s, and the pinned upload of the next frame on a second stream while
  the froxelize of this one runs (both together vs each alone); on the CPU these rows are "n/a (CPU:
  zero-copy)";
* classify (``paper`` and ``aware``) + reduce (``median-lambertian``), median ms;
* the memory floor: the field's bytes at the device's copy bandwidth (a large ``wp.copy`` device→device
  in the same run; numpy on the CPU), and, where torch is importable, a torch anchor: ``torch.unique`` +
  ``scatter_add`` binning of the same rays by the field's froxel keys;
* the issue-25 goals (one H100/H200) beside: froxelize and classify + reduce ≤ 2 ms at 4x4x1920x1200 and
  ≤ 8 ms at 8x8x1920x1200.

First use is reported apart from the steady state: the first transform (and classify + reduce) in a fresh
process, with Warp's kernel cache cold (an empty ``WARP_CACHE_PATH``) and warm (the same folder again),
at one size (``--first-use-size``, default the first); the per-size medians always follow a warm-up.

    python -m benchmarks.transform_bench --device cpu
    python -m benchmarks.transform_bench --device cpu --sizes 4x4x160x100 --repeats 2    # quick check
    python -m benchmarks.transform_bench --device cuda --sizes 4x4x480x300,4x4x1920x1200,8x8x1920x1200
    python -m benchmarks.transform_bench --merge a/transform_cuda.json b/transform_cuda.json  # one size per call
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_SIZES = {
    "cpu": "4x4x320x200,4x4x640x400,4x4x960x600,4x4x1920x1200,8x8x1920x1200",
    "cuda": "4x4x320x200,4x4x640x400,4x4x960x600,4x4x1920x1200,8x8x960x600,8x8x1920x1200",
}


#: Issue-25 goals on one H100/H200, ms: froxelize and classify (paper or aware) + reduce, per size.
GOALS_MS = {"4x4x1920x1200": 2.0, "8x8x1920x1200": 8.0}
#: The reduction mode of the classify + reduce rows (the scaling suite's; keeps every ray of a non-lambertian froxel).
REDUCE_MODE = "median-lambertian"
#: Bytes of the device→device copy that measures the copy bandwidth (CUDA; the CPU copies less, with numpy).
COPY_BYTES = {"cuda": 1 << 30, "cpu": 1 << 27}
CPU_UPLOAD = "n/a (CPU: zero-copy)"


def _parse_size(text: str) -> tuple[int, int, int, int]:
    rows, cols, w, h = (int(x) for x in text.lower().split("x"))
    return rows, cols, w, h


def run_one(size: str, device_name: str, repeats: int, scene: str) -> dict:
    """Time one size in this process (called in a subprocess by :func:`main`)."""
    import warp as wp

    wp.config.log_level = 30
    import froxwarp as fw
    from benchmarks.common import slanted_plane_lightfield
    from benchmarks.harness import peak_rss_bytes
    from froxwarp.transform import upload

    rows, cols, w, h = _parse_size(size)
    if scene == "classroom":
        from froxwarp.scenes import render_classroom

        lf = render_classroom(rows=rows, cols=cols, width=w, height=h).lightfield
    else:
        lf = slanted_plane_lightfield(rows, cols, w, h)
    lf.invalid_counts()  # validation bookkeeping, cached on the light field
    device = wp.get_device(device_name)
    rss_before = peak_rss_bytes()
    t0 = time.perf_counter()
    resident = upload(lf, device)
    wp.synchronize_device(device)
    upload_s = time.perf_counter() - t0
    totals = _time_transforms(resident, repeats)
    if device.is_cuda:
        activity = _profile_activities(fw.froxelize, resident)
        host = _profile_host(fw.froxelize, resident)
        ablations = _ablations(resident, repeats)
        arrival = _arrival_order(resident)
        last = fw.froxelize(resident)
        pieces = _library_pieces(last, resident.workspace(resident.native_grid).capacity, repeats)
        del last
    staged = fw.froxelize(resident, time_stages=True)
    staged.check_invariants()
    peak_rss = peak_rss_bytes()
    peak_device = int(wp.get_mempool_used_mem_high(device)) if device.is_cuda else None  # before the extras below
    out = {
        "size": size, "rays": lf.num_rays, "input_bytes": lf.nbytes, "froxels": staged.num_froxels,
        "rays_per_froxel": staged.num_rays / staged.num_froxels, "field_bytes": staged.nbytes,
        "bytes_per_ray": staged.bytes_per_ray, "upload_s": upload_s,
        "total_s_median": statistics.median(totals), "total_s_min": min(totals), "repeats": repeats,
        "rays_per_s": lf.num_rays / statistics.median(totals),
        "stages_s": staged.info["timings"], "hash_capacity": staged.info["hash_capacity"],
    }
    if device.is_cuda:
        out["activities_ms"] = activity
        out["host_profile_ms"] = host
        out["ablations_ms"] = ablations
        out["arrival_order"] = arrival
        out["library_pieces_ms"] = pieces
        out["peak_device_bytes"] = peak_device
    else:
        out["peak_rss_bytes"] = int(peak_rss)
        out["rss_before_transform_bytes"] = int(rss_before)
    # issue 25: classify + reduce, the memory floor, the torch anchor, the upload rows (after the peaks above);
    # each guarded, so that a failure there leaves the transform's figures standing (the error is recorded)
    out["classify_reduce_ms"] = _guarded(_classify_reduce, staged, repeats)
    out["copy_bandwidth"] = _guarded(_copy_bandwidth, device)
    gbps = out["copy_bandwidth"].get("GBps_read_write")
    out["memory_floor_ms"] = ({"field": staged.nbytes / (gbps * 1e9) * 1e3,
                               "field_and_input": (staged.nbytes + lf.nbytes) / (gbps * 1e9) * 1e3}
                              if gbps else {"error": "no copy bandwidth"})
    out["torch_anchor"] = _guarded(_torch_anchor, staged, resident, repeats)
    out["upload"] = (_guarded(_upload_rows, lf, resident, staged, repeats) if device.is_cuda
                     else {"skipped": CPU_UPLOAD, "bytes": int(lf.depth.nbytes + lf.color.nbytes)})
    return out


def _load_average() -> float | None:
    """The machine's 1-minute load average (other processes competing for the cores), or None."""
    import os

    try:
        return round(os.getloadavg()[0], 2)
    except (OSError, AttributeError):
        return None


def _guarded(fn, *args) -> dict:
    """``fn(*args)``, or ``{"error": ...}`` (traceback on stderr) when it raises."""
    try:
        return fn(*args)
    except Exception as exc:  # a benchmark extra must not take the transform's figures with it
        import traceback

        traceback.print_exc(file=sys.stderr)
        return {"error": f"{type(exc).__name__}: {exc}"[:300]}


def _time_transforms(resident, repeats: int, **options) -> list[float]:
    """Seconds per transform after a warm-up (compiles / loads kernels, touches memory): CUDA events on
    a GPU, wall time on the CPU (:func:`benchmarks.harness.timed`)."""
    import froxwarp as fw

    from .harness import timed

    return timed(lambda: fw.froxelize(resident, **options), resident.device, repeats=repeats, warmup=1)[1]["times_s"]


def _wall_runs(fn, device, runs: int) -> list[float]:
    """Seconds of ``runs`` calls of ``fn`` after one untimed call, wall clock with the device synchronised at
    both ends (what a caller waits for, host-blocking copies included)."""
    import warp as wp

    times = []
    for i in range(runs + 1):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        result = fn()
        wp.synchronize_device(device)
        if i:
            times.append(time.perf_counter() - t0)
        del result
    return times


def _upload_rows(lf, resident, field, repeats: int) -> dict:
    """One frame host → device (CUDA), as its own rows: ``fw.upload`` as it is (pageable numpy memory, allocates
    the device arrays), a pageable ``wp.copy`` into resident device arrays, a pinned one (host arrays from
    ``wp.empty(..., device="cpu", pinned=True)``), and the pinned upload of the next frame on a second stream
    overlapped with a froxelize of the resident frame on the device's stream (both together vs each alone).

    Returns ms and GB/s per row; ``pinned_field_identical``: a froxelize of the pinned-uploaded arrays gives the
    keys and counts of ``field`` (the upload is the same data)."""
    import warp as wp

    import froxwarp as fw
    from froxwarp.transform import DeviceLightField, upload

    device = resident.device
    nbytes = int(lf.depth.nbytes + lf.color.nbytes)
    runs = max(2, min(repeats, 5))

    def gbps(seconds: float) -> float:
        return nbytes / seconds / 1e9

    def row(seconds: list[float]) -> dict:
        med = statistics.median(seconds)
        return {"ms": med * 1e3, "min_ms": min(seconds) * 1e3, "GBps": gbps(med), "runs": len(seconds)}

    out = {"bytes": nbytes, "frames": lf.num_frames}
    out["fw.upload (pageable, allocates)"] = row(_wall_runs(lambda: upload(lf, device), device, runs))
    # what a streaming loop keeps: device arrays for this frame and the next, host sources pageable and pinned
    arrays = list(resident.depth) + list(resident.color)
    dest = [wp.empty(a.shape, dtype=a.dtype, device=device) for a in arrays]
    nxt = [wp.empty(a.shape, dtype=a.dtype, device=device) for a in arrays]
    host = [lf.depth[f].reshape(-1) for f in range(lf.num_frames)] + [lf.color[f].reshape(-1, 3)
                                                                       for f in range(lf.num_frames)]
    pageable = [wp.array(np.ascontiguousarray(h), dtype=a.dtype, device="cpu", copy=False)
                for h, a in zip(host, arrays)]
    t0 = time.perf_counter()
    pinned = [wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True) for a in arrays]
    out["pinned_alloc_ms"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    for p, h in zip(pinned, pageable):
        p.numpy()[...] = h.numpy()
    out["staging_into_pinned_ms"] = (time.perf_counter() - t0) * 1e3  # a camera SDK would write there directly

    def copy_all(sources, targets, stream=None):
        for src, dst in zip(sources, targets):
            wp.copy(dst, src, stream=stream)

    out["pageable wp.copy"] = row(_wall_runs(lambda: copy_all(pageable, dest), device, runs))
    out["pinned wp.copy"] = row(_wall_runs(lambda: copy_all(pinned, dest), device, runs))
    frames = lf.num_frames
    copied = DeviceLightField(lightfield=lf, device=device, depth=tuple(dest[:frames]), color=tuple(dest[frames:]))
    again = fw.froxelize(copied)
    out["pinned_field_identical"] = bool(again.num_froxels == field.num_froxels
                                         and np.array_equal(again.numpy("keys"), field.numpy("keys"))
                                         and np.array_equal(again.numpy("counts"), field.numpy("counts")))
    del again, copied

    # the overlap: a copy stream uploads the next frame while the device's stream froxelizes this one. Warp's
    # wp.Stream is blocking: it synchronises with the legacy default stream, on which every array.numpy()
    # read-back runs (froxelize reads back once per frame), so that read-back waits for the whole upload; a
    # non-blocking stream (CU_STREAM_NON_BLOCKING, froxwarp.streaming's) does not. Both are measured.
    streams = {"wp.Stream": wp.Stream(device)}
    try:
        from froxwarp.streaming import nonblocking_stream

        streams["non-blocking"] = nonblocking_stream(device)
    except Exception as exc:  # noqa: BLE001 - the row is left out, saying why
        out["non_blocking_stream_error"] = f"{type(exc).__name__}: {exc}"[:200]
    main = wp.get_stream(device)

    def events():
        return wp.Event(device, enable_timing=True), wp.Event(device, enable_timing=True)

    def pinned_alone() -> float:
        copy_stream = streams["wp.Stream"]
        start, end = events()
        copy_stream.record_event(start)
        copy_all(pinned, nxt, stream=copy_stream)
        copy_stream.record_event(end)
        return wp.get_event_elapsed_time(start, end) / 1e3

    def froxelize_alone() -> float:
        start, end = events()
        main.record_event(start)
        result = fw.froxelize(resident)
        main.record_event(end)
        seconds = wp.get_event_elapsed_time(start, end) / 1e3
        del result
        return seconds

    def both(copy_stream) -> float:
        start, end = events()
        main.record_event(start)
        copy_stream.wait_event(start)
        copy_all(pinned, nxt, stream=copy_stream)  # pinned → async: returns at once
        result = fw.froxelize(resident)
        main.wait_stream(copy_stream)
        main.record_event(end)
        seconds = wp.get_event_elapsed_time(start, end) / 1e3
        del result
        return seconds

    timers = {"pinned upload alone": pinned_alone, "froxelize alone": froxelize_alone}
    timers.update({f"both, {kind}": (lambda st=st: both(st)) for kind, st in streams.items()})
    samples: dict[str, list[float]] = {name: [] for name in timers}
    for i in range(runs + 1):  # interleaved, the first round untimed
        for name, fn in timers.items():
            wp.synchronize_device(device)
            seconds = fn()
            if i:
                samples[name].append(seconds)
    wp.synchronize_device(device)
    over: dict = {name: statistics.median(v) * 1e3 for name, v in samples.items()}
    alone = (over["pinned upload alone"], over["froxelize alone"])
    over["sum alone"] = sum(alone)
    # hidden: 1 = the shorter one hidden completely (both take as long as the longer), 0 = none (the sum)
    over["hidden"] = {kind: (sum(alone) - over[f"both, {kind}"]) / min(alone) if min(alone) > 0 else 0.0
                      for kind in streams}
    out["overlap_ms"] = over
    out["overlap_runs"] = runs
    del pinned, pageable, dest, nxt
    return out


def _classify_reduce(field, repeats: int) -> dict:
    """Median ms of ``fw.classify(field, method=m)`` + ``fw.reduce(field, REDUCE_MODE, classification=...)``
    for the paper and aware rules, together and apart (one warm-up each; CUDA events on a GPU)."""
    import froxwarp as fw

    from .harness import timed

    out = {"mode": REDUCE_MODE}
    for method in ("paper", "aware"):
        cls, t_cls = timed(lambda: fw.classify(field, method=method), field.device, repeats=repeats, warmup=1)
        red, t_red = timed(lambda: fw.reduce(field, REDUCE_MODE, classification=cls), field.device, repeats=repeats,
                           warmup=1)
        _, t_both = timed(lambda: fw.reduce(field, REDUCE_MODE, classification=fw.classify(field, method=method)),
                          field.device, repeats=repeats, warmup=1)
        out[method] = {"classify_ms": t_cls["median_s"] * 1e3, "reduce_ms": t_red["median_s"] * 1e3,
                       "classify_reduce_ms": t_both["median_s"] * 1e3, "classify_reduce_min_ms": t_both["min_s"] * 1e3,
                       "kept_rays": red.num_rays}
        del cls, red
    return out


def _copy_bandwidth(device, nbytes: int | None = None) -> dict:
    """The device's copy bandwidth, read + write bytes per second: median of 5 ``wp.copy`` of ``nbytes``
    device → device after a warm-up (CUDA events), or of numpy copies on the CPU (one core, as Warp's CPU
    kernels)."""
    import warp as wp

    nbytes = nbytes or COPY_BYTES["cuda" if device.is_cuda else "cpu"]
    if device.is_cuda:
        from .harness import timed

        while True:
            try:
                src = wp.zeros(nbytes // 4, dtype=wp.float32, device=device)
                dst = wp.empty(nbytes // 4, dtype=wp.float32, device=device)
                break
            except RuntimeError:
                if nbytes <= 1 << 26:
                    raise
                nbytes //= 4
        _, t = timed(lambda: wp.copy(dst, src), device, repeats=5, warmup=1)
        seconds, how = t["median_s"], "wp.copy device→device, CUDA events"
        del src, dst
    else:
        src = np.ones(nbytes // 4, dtype=np.float32)
        dst = np.empty_like(src)
        times = []
        for i in range(6):
            t0 = time.perf_counter()
            np.copyto(dst, src)
            if i:
                times.append(time.perf_counter() - t0)
        seconds, how = statistics.median(times), "numpy copy (one core)"
    return {"bytes": nbytes, "copy_ms": seconds * 1e3, "GBps_read_write": 2 * nbytes / seconds / 1e9, "how": how}


def ray_keys(field, lightfield):
    """Each ray's froxel key in capture order (camera, v, u) of one frame, as int64 (keys use 63 bits), −1 for
    a ray the field does not hold (invalid depth): the input of the torch anchor, made on the field's device."""
    import warp as wp

    @wp.kernel
    def scatter_keys(offsets: wp.array(dtype=wp.int32), keys: wp.array(dtype=wp.uint64),
                     ray_camera: wp.array(dtype=wp.int32), ray_pixel: wp.array(dtype=wp.vec2i), width: int,
                     height: int, out: wp.array(dtype=wp.int64)):
        f = wp.tid()
        key = wp.int64(keys[f])
        for q in range(offsets[f], offsets[f + 1]):
            p = ray_pixel[q]
            out[(wp.int64(ray_camera[q]) * wp.int64(height) + wp.int64(p[1])) * wp.int64(width) + wp.int64(p[0])] = key

    n = lightfield.num_cameras * lightfield.height * lightfield.width
    out = wp.full(n, value=-1, dtype=wp.int64, device=field.device)
    if field.num_froxels:
        wp.launch(scatter_keys, dim=field.num_froxels,
                  inputs=[field.offsets, field.keys, field.ray_camera, field.ray_pixel, lightfield.width,
                          lightfield.height], outputs=[out], device=field.device)
    wp.synchronize_device(field.device)
    return out


def _torch_anchor(field, resident, repeats: int) -> dict:
    """torch ``unique`` + ``scatter_add`` binning of the field's rays by their froxel keys, the rays in capture
    order (keys given: made from the field by a Warp kernel, not timed): the mean colour and ray count per
    froxel. Median ms (CUDA events on torch's stream; wall time on the CPU). Skipped without torch."""
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        return {"skipped": "torch not importable"}
    if resident.lightfield.num_frames != 1:
        return {"skipped": "one frame only"}
    import torch
    import warp as wp

    per_ray = ray_keys(field, resident.lightfield)
    keys_all = wp.to_torch(per_ray)
    valid = keys_all >= 0
    keys = keys_all[valid].contiguous()
    colors = wp.to_torch(resident.color[0]).reshape(-1, 3)[valid].float().contiguous()
    tdev = keys.device

    def binning():
        uniq, inverse, counts = torch.unique(keys, sorted=True, return_inverse=True, return_counts=True)
        sums = torch.zeros((uniq.shape[0], 3), dtype=torch.float32, device=tdev)
        sums.scatter_add_(0, inverse.unsqueeze(1).expand(-1, 3), colors)
        return uniq, counts, sums / counts.unsqueeze(1)

    times = []
    for i in range(repeats + 1):
        if tdev.type == "cuda":
            torch.cuda.synchronize(tdev)
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            uniq, counts, _mean = binning()
            end.record()
            end.synchronize()
            seconds = start.elapsed_time(end) / 1e3
        else:
            t0 = time.perf_counter()
            uniq, counts, _mean = binning()
            seconds = time.perf_counter() - t0
        if i:
            times.append(seconds)
    matches = bool(uniq.shape[0] == field.num_froxels
                   and np.array_equal(counts.cpu().numpy(), field.numpy("counts"))
                   and np.array_equal(uniq.cpu().numpy().astype(np.uint64), field.numpy("keys")))
    out = {"ms": statistics.median(times) * 1e3, "min_ms": min(times) * 1e3, "rays": int(keys.shape[0]),
           "froxels": int(uniq.shape[0]), "matches_field": matches, "torch": torch.__version__}
    del keys_all, valid, keys, colors, uniq, counts, _mean, per_ray
    if tdev.type == "cuda":
        torch.cuda.empty_cache()
    return out


def first_use(size: str, device_name: str, scene: str) -> dict:
    """In this (fresh) process: seconds of the first froxelize and the first classify (paper, aware) + reduce,
    each synchronised, and of the call after it (called in a subprocess by :func:`_first_use_runs`, with
    ``WARP_CACHE_PATH`` naming an empty or a filled kernel cache)."""
    t0 = time.perf_counter()
    import warp as wp

    wp.config.log_level = 30
    import froxwarp as fw
    from benchmarks.common import slanted_plane_lightfield
    from froxwarp.transform import upload

    wp.init()
    device = wp.get_device(device_name)
    import_init_s = time.perf_counter() - t0
    rows, cols, w, h = _parse_size(size)
    if scene == "classroom":
        from froxwarp.scenes import render_classroom

        lf = render_classroom(rows=rows, cols=cols, width=w, height=h).lightfield
    else:
        lf = slanted_plane_lightfield(rows, cols, w, h)
    lf.invalid_counts()
    resident = upload(lf, device)
    wp.synchronize_device(device)
    out = {"size": size, "cache": wp.config.kernel_cache_dir, "import_init_s": import_init_s}

    def twice(name, fn):
        for label in ("first", "second"):
            wp.synchronize_device(device)
            start = time.perf_counter()
            result = fn()
            wp.synchronize_device(device)
            out[f"{name}_{label}_s"] = time.perf_counter() - start
        return result

    field = twice("froxelize", lambda: fw.froxelize(resident))
    for method in ("paper", "aware"):
        twice(f"classify_reduce_{method}",
              lambda: fw.reduce(field, REDUCE_MODE, classification=fw.classify(field, method=method)))
    return out


def _first_use_runs(size: str, device: str, scene: str, which: str) -> list[dict]:
    """:func:`first_use` in fresh processes: Warp's kernel cache cold (an empty folder) and then warm (the
    same folder, filled by the cold run); ``which``: ``both``, ``warm`` (one run to fill the cache untimed
    first) or ``none``."""
    if which == "none":
        return []
    runs = []
    with tempfile.TemporaryDirectory(prefix="froxwarp_kernel_cache_") as cache:
        import os

        env = {**os.environ, "WARP_CACHE_PATH": cache}
        for state in ("cold", "warm"):
            proc = subprocess.run([sys.executable, "-m", "benchmarks.transform_bench", "--first-use-one", size,
                                   "--device", device, "--scene", scene], capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                runs.append({"cache_state": state, "size": size,
                             "error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed"})
                print(f"first use ({state} cache) failed\n{proc.stderr[-2000:]}", file=sys.stderr)
                break
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            row["cache_state"] = state
            if state == "warm" or which == "both":
                runs.append(row)
    return runs


def _ablations(resident, repeats: int) -> dict[str, float]:
    """Median ms of the transform with one design choice changed: threads in camera-major ray order
    (instead of rows interleaved across cameras), the other segment sorts (froxelize.SEGMENT_SORTS), and
    hash tables of 1/2 and 1/4 the default slots."""
    from froxwarp.transform import SEGMENT_SORTS

    grid = resident.native_grid
    out = {"default": statistics.median(_time_transforms(resident, repeats)) * 1e3}
    capacity = resident.workspace(grid).capacity
    default_sort = resident.workspace(grid).segment_sort
    variants = {"camera-major threads": {"thread_order": "camera"}}
    variants.update({f"segment sort: {name}": {"segment_sort": name} for name in SEGMENT_SORTS if name != default_sort})
    for label, options in variants.items():
        resident.release()
        out[label] = statistics.median(_time_transforms(resident, repeats, **options)) * 1e3
    for div in (2, 4):
        resident.release()
        out[f"hash table /{div} ({capacity // div} slots)"] = statistics.median(
            _time_transforms(resident, repeats, hash_capacity=capacity // div)) * 1e3
    resident.release()
    return out


def _arrival_order(resident) -> dict[str, float]:
    """How far from canonical the insert's arrival order leaves the froxels' rays (what the segment sort
    has to undo), from the last frame's scratch arrays of a fresh transform: the fraction of froxels
    whose rays are not in ray-index order, and of rays that follow a larger ray index in their froxel."""
    import warp as wp

    import froxwarp as fw
    from froxwarp.kernels import csr

    @wp.kernel
    def descents(local_offsets: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32),
                 totals: wp.array(dtype=wp.int64)):
        f = wp.tid()
        n = wp.int64(0)
        for q in range(local_offsets[f] + 1, local_offsets[f + 1]):
            if order[q - 1] > order[q]:
                n += wp.int64(1)
        if n > wp.int64(0):
            wp.atomic_add(totals, 0, wp.int64(1))
            wp.atomic_add(totals, 1, n)

    if resident.lightfield.num_frames != 1:  # the scratch arrays hold only the last frame
        return {}
    field = fw.froxelize(resident)
    ws = resident.workspace(resident.native_grid)
    froxels = field.num_froxels
    order = wp.empty(ws.ray_slot.shape[0], dtype=wp.int32, device=resident.device)
    offsets = wp.empty(froxels + 1, dtype=wp.int32, device=resident.device)  # the scatter's cursors, set again
    wp.launch(csr.place_segments, dim=froxels + 1, inputs=[ws.sort_slots[:froxels], ws.local_offsets, 0],
              outputs=[ws.slot_base, offsets], device=resident.device)
    wp.launch(csr.scatter_rays, dim=ws.run_threads, inputs=[ws.params, ws.chunk, ws.ray_slot, ws.slot_base],
              outputs=[order], device=resident.device)
    totals = wp.zeros(2, dtype=wp.int64, device=resident.device)
    wp.launch(descents, dim=froxels, inputs=[ws.local_offsets, order], outputs=[totals], device=resident.device)
    unsorted, rays_out_of_order = (int(x) for x in totals.numpy())
    return {"froxels_unsorted_fraction": unsorted / max(1, froxels),
            "rays_after_a_larger_fraction": rays_out_of_order / max(1, field.num_rays)}


def _library_pieces(field, capacity: int, repeats: int) -> dict[str, float]:
    """Median ms of the Warp library calls inside a transform that the activity profile cannot see: the
    radix sort of the froxel keys (all 63 key bits and only the bits that vary) and the tally scan."""
    import warp as wp

    from .harness import timed as timed_run

    def timed(fn) -> float:
        """Median milliseconds of ``fn`` on the field's device (one warm-up)."""
        return timed_run(fn, field.device, repeats=repeats, warmup=1)[1]["median_s"] * 1e3

    n = field.num_froxels
    keys_np = field.numpy("keys")
    span_bits = int(keys_np[-1] - keys_np[0]).bit_length() if n else 0
    keys = wp.empty(2 * n, dtype=wp.uint64, device=field.device)
    vals = wp.empty(2 * n, dtype=wp.int32, device=field.device)
    reversed_keys = wp.array(keys_np[::-1].copy(), dtype=wp.uint64, device=field.device)

    def sort(end_bit):
        wp.copy(keys, reversed_keys, count=n)
        wp.utils.radix_sort_pairs(keys, vals, n, 0, end_bit)

    tally = wp.zeros(capacity, dtype=wp.vec2i, device=field.device)
    return {"copy of the keys (subtract from the sorts)": timed(lambda: wp.copy(keys, reversed_keys, count=n)),
            "radix sort, 63 key bits": timed(lambda: sort(63)),
            f"radix sort, {span_bits} bits (key span)": timed(lambda: sort(max(1, span_bits))),
            f"tally scan ({capacity} vec2i)": timed(lambda: wp.utils.array_scan(tally, tally, inclusive=True))}


def _profile_activities(transform, resident) -> dict[str, list]:
    """GPU time per kernel / memcpy / memset of one transform (CUPTI activity records via Warp).

    Returns ``{activity: [count, total ms]}``, longest first; ``"(busy)"`` is their sum, to compare
    with the wall time (the difference is launch gaps and host synchronisation).
    """
    import warp as wp

    wp.timing_begin()
    field = transform(resident)
    records = wp.timing_end()
    del field
    totals: dict[str, list] = {}
    for rec in records:
        name = re.sub(r"_[0-9a-f]{6,}_cuda_kernel_forward$", "", rec.name)
        entry = totals.setdefault(name, [0, 0.0])
        entry[0] += 1
        entry[1] += rec.elapsed
    ordered = dict(sorted(totals.items(), key=lambda kv: -kv[1][1]))
    ordered["(busy)"] = [sum(v[0] for v in totals.values()), sum(v[1] for v in totals.values())]
    return ordered


def _profile_host(transform, resident, calls: int = 5) -> list[list]:
    """Host (Python) time per call of the functions that spend most of it, ``[[function, calls/transform,
    own ms/transform, cumulative ms/transform], ...]`` (cProfile; the waits for the GPU show up in the
    functions that read back)."""
    import cProfile
    import pstats

    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(calls):
        transform(resident)
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    rows = [[f"{pstats.func_std_string(fn)}", nc / calls, tt * 1e3 / calls, ct * 1e3 / calls]
            for fn, (_cc, nc, tt, ct, _callers) in stats.items()]
    return sorted(rows, key=lambda r: -r[2])[:15]


def _fit_exponent(rows: list[dict]) -> float | None:
    """Least-squares slope of log time vs log rays over the sizes that ran (None below two sizes)."""
    ok = [r for r in rows if "error" not in r]
    if len(ok) < 2:
        return None
    return float(np.polyfit(np.log([r["rays"] for r in ok]), np.log([r["total_s_median"] for r in ok]), 1)[0])


def _goal(size: str, ms: float | None, device: str) -> str:
    """The issue-25 goal cell of a size: ``≤ 2 ms: 3.1× over`` / ``≤ 2 ms: met`` on CUDA, the goal alone on
    the CPU (it is a GPU goal), ``—`` for a size without one."""
    goal = GOALS_MS.get(size)
    if goal is None:
        return "—"
    if device == "cpu" or ms is None:
        return f"≤ {goal:g} ms (GPU)"
    return f"≤ {goal:g} ms: " + ("met" if ms <= goal else f"{ms / goal:.1f}× over")


def _issue25_markdown(info: dict, rows: list[dict], first_runs: list[dict]) -> list[str]:
    """The issue-25 sections: froxelize against the goal, the memory floor and the torch anchor; classify +
    reduce; the upload rows; first use apart from the steady state."""
    device = info["device"]
    ok = [r for r in rows if "error" not in r]
    md: list[str] = []
    floored = [r for r in ok if r.get("memory_floor_ms")]
    measured = [r["copy_bandwidth"] for r in floored if "GBps_read_write" in r["copy_bandwidth"]]
    if floored:
        bw = measured[0] if measured else {"GBps_read_write": float("nan"), "how": "failed", "bytes": 0}
        md += ["", "## Against the goals, the memory floor and the anchor", "",
               f"Memory floor = the field's bytes (B/ray × rays) at the device's copy bandwidth, "
               f"{bw['GBps_read_write']:.0f} GB/s read + write ({bw['how']}, {bw['bytes'] / 2**20:.0f} MiB, same run); "
               "with the input's bytes read as well in brackets. Torch anchor: `torch.unique` + `scatter_add` "
               "binning of the same rays by the field's froxel keys (keys given, rays in capture order; mean colour "
               "and count per froxel), median of the same repeats. Goals (issue 25) are for one H100/H200.", "",
               "| input | froxelize ms | goal | memory floor ms | froxelize ÷ floor | torch anchor ms | "
               "froxelize ÷ anchor |",
               "|---|---|---|---|---|---|---|"]
        for r in floored:
            ms = r["total_s_median"] * 1e3
            floor = r["memory_floor_ms"]
            anchor = r.get("torch_anchor", {})
            if "ms" in anchor:
                a_cell = f"{anchor['ms']:.2f}" + ("" if anchor.get("matches_field") else " (froxels differ!)")
                a_ratio = f"{ms / anchor['ms']:.2f}"
            else:
                a_cell, a_ratio = anchor.get("skipped") or f"failed: {anchor.get('error', '?')}", "—"
            if "field" in floor:
                f_cell, f_ratio = f"{floor['field']:.3f} ({floor['field_and_input']:.3f})", f"{ms / floor['field']:.1f}"
            else:
                f_cell, f_ratio = f"failed: {floor.get('error', '?')}", "—"
            md.append(f"| {r['size']} | {ms:.2f} | {_goal(r['size'], ms, device)} | {f_cell} | {f_ratio} | {a_cell} "
                      f"| {a_ratio} |")
    classified = [r for r in ok if r.get("classify_reduce_ms")]
    if classified:
        mode = next((r["classify_reduce_ms"]["mode"] for r in classified if "mode" in r["classify_reduce_ms"]),
                    REDUCE_MODE)
        md += ["", f"## Classify + reduce (`fw.classify(field, method=...)` + `fw.reduce(field, \"{mode}\", "
               "classification=...)`)", "",
               "Median ms after a warm-up (each call's own read-backs included, as a caller waits for them).", "",
               "| input | paper: classify + reduce ms | goal | classify | reduce | aware: classify + reduce ms | goal "
               "| classify | reduce | kept rays (paper / aware) |",
               "|---|---|---|---|---|---|---|---|---|---|"]
        for r in classified:
            c = r["classify_reduce_ms"]
            if "error" in c:
                md.append(f"| {r['size']} | failed: {c['error']} |")
                continue
            cells = []
            for m in ("paper", "aware"):
                cells += [f"{c[m]['classify_reduce_ms']:.2f}", _goal(r["size"], c[m]["classify_reduce_ms"], device),
                          f"{c[m]['classify_ms']:.2f}", f"{c[m]['reduce_ms']:.2f}"]
            md.append(f"| {r['size']} | " + " | ".join(cells)
                      + f" | {c['paper']['kept_rays'] / r['rays']:.1%} / {c['aware']['kept_rays'] / r['rays']:.1%} |")
    uploaded = [r for r in ok if r.get("upload")]
    if uploaded:
        md += ["", "## Upload, one frame host → device", "",
               "`fw.upload` is what the library does today (numpy → `wp.array`, pageable, allocating); the "
               "copies go into device arrays kept from frame to frame, from the numpy arrays (pageable) or from "
               "host arrays of `wp.empty(..., device=\"cpu\", pinned=True)` (wall time, device synchronised "
               "at both ends). Overlap: the pinned upload of the next frame on a second stream while the "
               "device's stream froxelizes this one (CUDA events; hidden = share of the shorter one that "
               "disappears, 1 = fully overlapped), on a `wp.Stream` (blocking: it waits for the legacy default "
               "stream, which every `array.numpy()` read-back uses, and that read-back for it) and on a "
               "non-blocking stream (`CU_STREAM_NON_BLOCKING`). Same field = a froxelize of the pinned upload gives "
               "the same keys and counts.", "",
               "| input | MB | fw.upload ms | GB/s | pageable wp.copy ms | GB/s | pinned wp.copy ms | GB/s | "
               "froxelize alone ms | pinned upload alone ms | both, wp.Stream ms | hidden | both, non-blocking "
               "stream ms | hidden | same field |",
               "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in uploaded:
            u = r["upload"]
            mb = f"{u['bytes'] / 1e6:.0f}" if "bytes" in u else "—"
            if "error" in u:
                md.append(f"| {r['size']} | {mb} | failed: {u['error']} |")
                continue
            if "skipped" in u:
                na = u["skipped"]  # the ms cells say why, the rest stay empty
                cells = [na, "—", na, "—", na, "—", "—", na, na, "—", na, "—", "—"]
                md.append(f"| {r['size']} | {mb} | " + " | ".join(cells) + " |")
                continue
            o = u["overlap_ms"]
            both = []
            for kind in ("wp.Stream", "non-blocking"):
                if f"both, {kind}" in o:
                    both += [f"{o[f'both, {kind}']:.2f}", f"{o['hidden'][kind]:.2f}"]
                else:
                    both += ["—", "—"]
            md.append(
                f"| {r['size']} | {mb} | "
                + " | ".join(f"{u[k]['ms']:.2f} | {u[k]['GBps']:.1f}"
                             for k in ("fw.upload (pageable, allocates)", "pageable wp.copy", "pinned wp.copy"))
                + f" | {o['froxelize alone']:.2f} | {o['pinned upload alone']:.2f} | " + " | ".join(both)
                + f" | {'yes' if u['pinned_field_identical'] else 'NO'} |")
        pinned = [r for r in uploaded if "pinned_alloc_ms" in r["upload"]]
        if pinned:
            md += ["", "Pinned buffers: " + "; ".join(
                f"{r['size']} allocated in {r['upload']['pinned_alloc_ms']:.0f} ms, filled from numpy in "
                f"{r['upload']['staging_into_pinned_ms']:.0f} ms" for r in pinned)
                + " (once per buffer; a camera SDK would write into them directly)."]
    if first_runs:
        steady = {r["size"]: r for r in ok}
        md += ["", "## First use apart from the steady state", "",
               "A fresh process per row (`--first-use-one`), Warp's kernel cache cold (an empty `WARP_CACHE_PATH`) "
               "and then warm (the same folder); each call synchronised, wall time. The steady-state medians "
               "of the tables above always follow a warm-up and never include compilation.", "",
               "| size | kernel cache | import + init s | first froxelize s | second | first classify (paper) + "
               "reduce s | second | first classify (aware) + reduce s | second | steady froxelize ms |",
               "|---|---|---|---|---|---|---|---|---|---|"]
        for f in first_runs:
            if "error" in f:
                md.append(f"| {f['size']} | {f['cache_state']} | failed: {f['error']} |")
                continue
            st = steady.get(f["size"])
            md.append(f"| {f['size']} | {f['cache_state']} | {f['import_init_s']:.2f} | "
                      + " | ".join(f"{f[f'{n}_first_s']:.3f} | {f[f'{n}_second_s']:.3f}"
                                   for n in ("froxelize", "classify_reduce_paper", "classify_reduce_aware"))
                      + (f" | {st['total_s_median'] * 1e3:.2f} |" if st else " | — |"))
    return md


def _markdown(info: dict, scene: str, repeats: int, rows: list[dict], fit: float | None,
              first_runs: list[dict] | None = None) -> str:
    """The result file's markdown: table per size, ``fit`` (:func:`_fit_exponent`), the issue-25 sections
    (goals, floor, anchor, classify + reduce, upload, first use), ablations, arrival order, library pieces,
    profile."""
    ok = [r for r in rows if "error" not in r]
    order = ["insert", "compact", "csr", "gather", "stats", "concat", "check"]
    stage_names = sorted({k for r in ok for k in r["stages_s"]} - {"upload"},
                         key=lambda k: order.index(k) if k in order else len(order))
    load = info.get("load_average_1min_at_start")
    md = [f"# Froxel transform benchmark ({info.get('gpu') or info['cpu']}, {info['device']})", "",
          f"Commit {info.get('commit') or 'unknown'}, Warp {info['warp']}, {info.get('cpu_count', '?')} CPU cores "
          f"({info['cpu']}" + (f", load average {load:.2f} at the start" if load is not None else "")
          + f"), scene `{scene}`, median of {repeats} runs after a warm-up; input already "
          "resident on the device (upload listed separately). Peak memory: "
          + ("device mempool high-water mark." if info["device"] != "cpu" else "process max RSS (includes the input)."), "",
          "| input | rays | froxels | rays/froxel | total ms | M rays/s | B/ray (field) | peak MiB | upload ms | "
          + " | ".join(f"{s} ms" for s in stage_names) + " |",
          "|" + "---|" * (9 + len(stage_names))]
    for r in ok:
        peak = r.get("peak_device_bytes", r.get("peak_rss_bytes", 0)) / 2**20
        md.append(
            f"| {r['size']} | {r['rays']/1e6:.2f} M | {r['froxels']/1e6:.3f} M | {r['rays_per_froxel']:.2f} | "
            f"{r['total_s_median']*1e3:.2f} | {r['rays_per_s']/1e6:.1f} | {r['bytes_per_ray']:.1f} | {peak:.0f} | "
            f"{r['upload_s']*1e3:.1f} | " + " | ".join(f"{r['stages_s'].get(s, 0)*1e3:.2f}" for s in stage_names) + " |"
        )
    for r in rows:
        if "error" in r:
            md.append(f"| {r['size']} | failed: {r['error']} |")
    if fit is not None:
        md += ["", f"Cost vs rays: time ∝ rays^{fit:.3f} (least-squares fit in log-log over all sizes)."]
    md += ["", "Stage times come from a separate run that synchronises after each stage; totals do not."]
    md += _issue25_markdown(info, rows, first_runs or [])
    ablated = [r for r in ok if r.get("ablations_ms")]
    if ablated:
        names = list(ablated[0]["ablations_ms"])
        md += ["", "Ablations (median ms, same runs' settings, one design choice changed at a time):", "",
               "| input | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
        md += [f"| {r['size']} | " + " | ".join(f"{r['ablations_ms'].get(n, float('nan')):.2f}" for n in names) + " |"
               for r in ablated]
    arrived = [r for r in ok if r.get("arrival_order")]
    if arrived:
        md += ["", "Arrival order the segment sort undoes (fraction of froxels whose rays the insert left out of "
               "ray-index order; fraction of rays that follow a larger index in their froxel):", ""]
        md += [f"- {r['size']}: " + ", ".join(f"{k} {v:.4f}" for k, v in r["arrival_order"].items()) for r in arrived]
    pieced = [r for r in ok if r.get("library_pieces_ms")]
    if pieced:
        md += ["", "Library calls inside the transform, timed alone (median ms, CUDA events):", ""]
        md += [f"- {r['size']}: " + ", ".join(f"{k} {v:.3f}" for k, v in r["library_pieces_ms"].items()) for r in pieced]
    profiled = [r for r in ok if r.get("activities_ms")]
    if profiled:
        md += ["", "GPU time per kernel of one transform (CUPTI activity records through `wp.timing_begin`; "
               "CUB's sort and scans are not recorded; `(busy)` = their sum):", ""]
        for r in profiled:
            md.append(f"- {r['size']}: " + ", ".join(f"{k.replace('forward kernel ', '')} {v[1]:.3f}"
                                                   for k, v in r["activities_ms"].items()))
    return "\n".join(md)


def _merge(paths: list[str], name: str) -> int:
    """Combine result files of one machine and scene (e.g. one size per GPU call) into ``<name>``."""
    from benchmarks.common import load_result, write_result

    def label(info: dict) -> str:
        return f"{info.get('gpu') or info['cpu']} ({info['device']})"

    parts = []
    for path in paths:
        part = load_result(Path(path).stem, Path(path).parent)
        if part is None:
            raise SystemExit(f"{path}: no readable result file")
        parts.append(part)
    first = parts[0]
    for path, part in zip(paths, parts):
        for field in ("scene", "repeats"):
            if part[field] != first[field]:
                raise SystemExit(f"{path}: {field} {part[field]!r} differs from {paths[0]}'s {first[field]!r}")
        if label(part["machine"]) != label(first["machine"]):
            raise SystemExit(f"{path}: measured on {label(part['machine'])}, not on {label(first['machine'])} "
                             f"like {paths[0]}")
    rows = sorted((r for part in parts for r in part["results"]), key=lambda r: r.get("rays", 0))
    fit = _fit_exponent(rows)
    first_runs = [f for part in parts for f in part.get("first_use", [])]
    jp, mp = write_result(name, {"machine": first["machine"], "scene": first["scene"], "repeats": first["repeats"],
                                 "exponent": fit, "results": rows, "first_use": first_runs,
                                 "merged_from": [part.get("date") for part in parts]},
                          _markdown(first["machine"], first["scene"], first["repeats"], rows, fit, first_runs))
    print(f"wrote {jp} and {mp}")
    return 0


def _print_issue25(row: dict, device: str) -> None:
    """The issue-25 lines of one size on the console: floor, anchor, classify + reduce, upload, with the goals."""
    ms = row["total_s_median"] * 1e3
    bw, floor, anchor = row["copy_bandwidth"], row["memory_floor_ms"], row["torch_anchor"]
    print(f"{'':>18}froxelize {ms:.2f} ms [{_goal(row['size'], ms, device)}]; memory floor "
          + (f"{floor['field']:.3f} ms (field B at {bw['GBps_read_write']:.0f} GB/s copy, read+write)"
             if "field" in floor else f"failed: {bw.get('error', floor.get('error'))}")
          + "; torch anchor "
          + (f"{anchor['ms']:.2f} ms ({anchor['froxels']} froxels, matches field: {anchor['matches_field']})"
             if "ms" in anchor else anchor.get("skipped") or f"failed: {anchor.get('error')}"))
    c = row["classify_reduce_ms"]
    if "error" in c:
        print(f"{'':>18}classify + reduce failed: {c['error']}")
    else:
        for m in ("paper", "aware"):
            v = c[m]["classify_reduce_ms"]
            print(f"{'':>18}classify ({m}) + reduce ({c['mode']}) {v:.2f} ms [{_goal(row['size'], v, device)}] "
                  f"= classify {c[m]['classify_ms']:.2f} + reduce {c[m]['reduce_ms']:.2f}")
    u = row["upload"]
    if "skipped" in u or "error" in u:
        print(f"{'':>18}upload rows: " + (u.get("skipped") or f"failed: {u['error']}"))
        return
    for k in ("fw.upload (pageable, allocates)", "pageable wp.copy", "pinned wp.copy"):
        print(f"{'':>18}upload {u[k]['ms']:9.2f} ms {u[k]['GBps']:7.1f} GB/s  {k}")
    o = u["overlap_ms"]
    print(f"{'':>18}overlap: froxelize {o['froxelize alone']:.2f} ms + pinned upload {o['pinned upload alone']:.2f} ms "
          "alone; both: " + ", ".join(f"{o[f'both, {kind}']:.2f} ms on a {kind} copy stream (hidden {h:.2f})"
                                      for kind, h in o["hidden"].items())
          + f"; pinned-upload field identical: {u['pinned_field_identical']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="Warp device: cpu or cuda (default cpu)")
    parser.add_argument("--sizes", default=None, help="comma list of ROWSxCOLSxWIDTHxHEIGHT")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per size (default cpu 3, cuda 20)")
    parser.add_argument("--scene", choices=("slanted-plane", "classroom"), default="slanted-plane")
    parser.add_argument("--name", default=None, help="result file stem (default transform_<device>)")
    parser.add_argument("--merge", nargs="+", metavar="JSON", default=None,
                        help="combine result files of one machine (e.g. one size per GPU call) into --name")
    parser.add_argument("--first-use", choices=("both", "warm", "none"), default="both",
                        help="first transform in a fresh process with Warp's kernel cache cold and warm (both, the "
                             "default), warm only, or none")
    parser.add_argument("--first-use-size", default=None, help="size of the first-use runs (default: the first size)")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--first-use-one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.merge:
        return _merge(args.merge, args.name or "transform_cuda")
    device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    repeats = args.repeats or (20 if device != "cpu" else 3)
    if args.one:
        print(json.dumps(run_one(args.one, device, repeats, args.scene)))
        return 0
    if args.first_use_one:
        print(json.dumps(first_use(args.first_use_one, device, args.scene)))
        return 0

    from benchmarks.common import machine, write_result

    sizes = (args.sizes or DEFAULT_SIZES["cuda" if device != "cpu" else "cpu"]).split(",")
    began = time.perf_counter()
    info = machine(device)
    info["load_average_1min_at_start"] = _load_average()
    name = args.name or f"transform_{'cuda' if device != 'cpu' else 'cpu'}"
    command = "python -m benchmarks.transform_bench " + " ".join(sys.argv[1:] if argv is None else argv)
    rows: list[dict] = []
    first_runs: list[dict] = []

    def save(pending: list[str]) -> tuple[Path, Path]:
        """The result files as they stand (written after every step, so a run stopped by a time limit keeps
        the sizes it measured; ``pending`` names what it had not reached)."""
        fit = _fit_exponent(rows)
        md = _markdown(info, args.scene, repeats, rows, fit, first_runs) + f"\n\nCommand: `{command}`."
        if pending:
            md += "\n\nIncomplete run: not measured yet: " + ", ".join(pending) + "."
        return write_result(name, {"machine": info, "command": command, "scene": args.scene, "repeats": repeats,
                                   "exponent": fit, "results": rows, "first_use": first_runs, "pending": pending}, md)

    first_size = args.first_use_size or sizes[0]
    todo = sizes + ([f"first use at {first_size}"] if args.first_use != "none" else [])
    for size in sizes:
        proc = subprocess.run(
            [sys.executable, "-m", "benchmarks.transform_bench", "--one", size, "--device", device,
             "--repeats", str(repeats), "--scene", args.scene],
            capture_output=True, text=True,
        )
        todo.remove(size)
        if proc.returncode != 0:
            print(f"{size}: failed\n{proc.stderr[-2000:]}", file=sys.stderr)
            rows.append({"size": size, "error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed"})
            save(todo)
            continue
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append(row)
        save(todo)
        print(f"{size:>16} {row['rays']/1e6:8.2f} M rays  {row['total_s_median']*1e3:10.2f} ms  "
              f"{row['rays_per_s']/1e6:8.2f} M rays/s  {row['bytes_per_ray']:.1f} B/ray", flush=True)
        for activity, (count, ms) in row.get("activities_ms", {}).items():
            print(f"{'':>18}{ms:9.3f} ms  {count:4d}x  {activity}")
        for name_, ms in row.get("ablations_ms", {}).items():
            print(f"{'':>18}ablation {ms:9.3f} ms  {name_}")
        for name_, x in row.get("arrival_order", {}).items():
            print(f"{'':>18}arrival  {x:9.4f}     {name_}")
        for name_, ms in row.get("library_pieces_ms", {}).items():
            print(f"{'':>18}library  {ms:9.3f} ms  {name_}")
        for name_, calls, own, cum in row.get("host_profile_ms", [])[:8]:
            print(f"{'':>18}host {own:8.3f} ms own {cum:8.3f} ms cum {calls:5.1f}x  {name_[-90:]}")
        _print_issue25(row, device)
        print(f"{'':>18}({time.perf_counter() - began:.1f} s so far)", flush=True)
    # first use last: it does not depend on the order (its own kernel cache), and a time limit that stops it
    # leaves every size's steady-state figures written
    first_runs.extend(_first_use_runs(first_size, device, args.scene, args.first_use))
    for f in first_runs:
        if "error" not in f:
            print(f"{f['size']:>16} first use, {f['cache_state']} cache: import+init {f['import_init_s']:.2f} s, "
                  f"froxelize {f['froxelize_first_s']:.3f} s then {f['froxelize_second_s']:.3f} s, classify+reduce "
                  f"paper {f['classify_reduce_paper_first_s']:.3f} s then {f['classify_reduce_paper_second_s']:.3f} s, "
                  f"aware {f['classify_reduce_aware_first_s']:.3f} s then {f['classify_reduce_aware_second_s']:.3f} s",
                  flush=True)
    if first_runs:
        print(f"{'':>18}({time.perf_counter() - began:.1f} s in all)", flush=True)
    jp, mp = save([])
    print(f"wrote {jp} and {mp}")
    return 0 if all("error" not in r for r in rows + first_runs) else 1


if __name__ == "__main__":
    sys.exit(main())
