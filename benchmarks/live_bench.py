"""Live video: a camera array's frames through the windowed pipeline as they arrive, in frames per second.

``python -m benchmarks.live_bench --device cuda --size 4x4x1920x1200 --frames 64`` (or ``--suite live`` of
:mod:`benchmarks.run`). The animated classroom is rendered once (``--distinct`` frames, pyrender) and replayed
by a frame iterator for ``--frames`` frames (a camera driver's stream: each frame a new recording frame, the
content cycling; with ``--pace FPS`` each frame arrives no earlier than its recording time). The frames go
through :func:`froxwarp.video.stream` — staged ahead into pinned slots, uploaded on a copy stream,
froxelize → classify (aware) → temporal → 5D reduction per window — and, in the same run, through the
unstaged path (``staging=False``: each window read in the consumer's thread, uploaded from pageable memory
inside the transform) as the baseline.

Reported apart: the first windows (kernel compilation and first allocations: not samples) and the steady
state (frames per second over the later windows, the upload included because it is inside the stream; per
stage seconds per frame; latency from a window's last frame to its reduced field); the upload of one frame
alone, pageable and pinned; device memory (mempool in use after each window: flat when nothing accumulates);
and a GPU profile of one steady window (kernel time by kernel, CUPTI through ``wp.timing_begin``, against the
window's wall time: the rest is host time and idle device). Results: ``benchmarks/results/live_<cpu|cuda>.*``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any


#: Goals of issue 25 (frames per second, steady state, upload included).
GOAL_FPS = {"4x4x1920x1200": 30.0, "8x8x1920x1200": 15.0}


def _replay(video, frames: int, pace: float | None, *, unpaced: int = 0):
    """One-frame light fields for recording frames 0 … frames − 1, cycling through ``video``'s frames (views of
    its arrays, no copies); with ``pace``, the first ``unpaced`` frames (the windows that compile kernels) are
    handed out at once and frame f ≥ ``unpaced`` no earlier than (f − unpaced) / pace seconds after frame
    ``unpaced`` was asked for, so the steady state is not a catch-up of frames queued while kernels compiled."""
    t0 = None
    for f in range(frames):
        if pace and f >= unpaced:
            if t0 is None:
                t0 = time.perf_counter()
            delay = t0 + (f - unpaced) / pace - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        src = f % video.num_frames
        yield video.restaged(video.color[src:src + 1], video.depth[src:src + 1], labels=None, first_frame=f)


def _windows(video, dev, *, frames, window, pace, staging, graphs=True, profile_window=None,
             unpaced: int = 0) -> dict[str, Any]:
    """Stream the replayed video; per window: wall time since the previous window (or the start), the
    report's seconds, rays and the device memory in use."""
    import warp as wp

    from froxwarp import video as fv

    source = fv.open_video(_replay(video, frames, pace, unpaced=unpaced), num_frames=frames)
    rows, profile = [], None
    t_prev = time.perf_counter()
    it = fv.stream(source, window=window, device=dev, staging=staging, graphs=graphs)
    index = 0
    while True:
        profiling = profile_window is not None and index == profile_window and dev.is_cuda
        if profiling:
            wp.synchronize_device(dev)
            t_prev = time.perf_counter()
            wp.timing_begin(cuda_filter=wp.TIMING_ALL)
        result = next(it, None)
        if profiling:
            wp.synchronize_device(dev)
            profile = _profile(wp.timing_end(), time.perf_counter() - t_prev)
        if result is None:
            break
        now = time.perf_counter()
        row = {"frames": [result.frames.start, result.frames.stop - 1], "wall": now - t_prev,
               "seconds": dict(result.report["seconds"]), "rays": result.report["rays"],
               "rays_5d": result.report["rays_5d"]}
        if "graph_replays" in result.report:
            row["graph_replays"] = result.report["graph_replays"]
        if dev.is_cuda:
            row["device_mib"] = wp.get_mempool_used_mem_current(dev) / 2**20
            row["device_peak_mib"] = wp.get_mempool_used_mem_high(dev) / 2**20
        rows.append(row)
        result = None
        t_prev = now
        index += 1
    return {"windows": rows, "profile": profile}


def _profile(results, wall: float) -> dict[str, Any]:
    """GPU time per kernel / copy of one window (ms), largest first, and their sum against the wall time."""
    by_name: dict[str, float] = {}
    for r in results:
        name = r.name.split("_")[0] if r.name.startswith("memcpy") else r.name.rsplit("_", 1)[0]
        by_name[name] = by_name.get(name, 0.0) + r.elapsed
    busy = sum(by_name.values())
    top = dict(sorted(by_name.items(), key=lambda kv: -kv[1])[:25])
    return {"wall_ms": wall * 1e3, "gpu_busy_ms": busy, "records": len(results), "top_ms": top}


def _steady(run: dict[str, Any], warm: int, window: int) -> dict[str, Any]:
    rows = run["windows"][warm:]
    if not rows:
        return {}
    frames = sum(r["frames"][1] - r["frames"][0] + 1 for r in rows)
    wall = sum(r["wall"] for r in rows)
    stages = {k: sum(r["seconds"].get(k, 0.0) for r in rows) / frames for k in rows[0]["seconds"] if k != "latency"}
    latency = [r["seconds"]["latency"] for r in rows if "latency" in r["seconds"]]
    out = {"windows": len(rows), "frames": frames, "wall_seconds": wall, "frames_per_second": frames / wall,
           "seconds_per_frame": stages,
           "latency_seconds": {"median": statistics.median(latency), "max": max(latency)} if latency else None}
    if "device_mib" in rows[0]:
        mem = [r["device_mib"] for r in rows]
        out["device_mib"] = {"first": mem[0], "last": mem[-1], "min": min(mem), "max": max(mem),
                             "peak": rows[-1]["device_peak_mib"]}
    return out


def _upload_rows(video, dev, repeats: int) -> dict[str, Any]:
    """One frame's colour + depth host → device: pageable (numpy) and pinned, ms and GB/s (CUDA events)."""
    import warp as wp

    if not dev.is_cuda:
        return {"note": "CPU: the device reads host memory in place (no upload)"}
    from froxwarp._device import warp_color_dtype

    color, depth = video.color[0].reshape(-1, 3), video.depth[0].reshape(-1)
    nbytes = color.nbytes + depth.nbytes
    dtype = warp_color_dtype(color.dtype)
    dc = wp.empty(color.shape[0], dtype=wp.types.vector(3, dtype), device=dev)
    dd = wp.empty(depth.shape[0], dtype=wp.float32, device=dev)
    pc = wp.empty(color.shape[0], dtype=wp.types.vector(3, dtype), device="cpu", pinned=True)
    pd = wp.empty(depth.shape[0], dtype=wp.float32, device="cpu", pinned=True)
    pc.numpy()[:] = color
    pd.numpy()[:] = depth
    hc = wp.array(color, dtype=wp.types.vector(3, dtype), device="cpu", copy=False)
    hd = wp.array(depth, dtype=wp.float32, device="cpu", copy=False)
    out = {"bytes": nbytes}
    for kind, (c, d) in {"pageable": (hc, hd), "pinned": (pc, pd)}.items():
        times = []
        for _ in range(repeats + 1):
            e0, e1 = wp.Event(dev, enable_timing=True), wp.Event(dev, enable_timing=True)
            wp.synchronize_device(dev)
            wp.record_event(e0)
            wp.copy(dc, c)
            wp.copy(dd, d)
            wp.record_event(e1)
            wp.synchronize_event(e1)
            times.append(wp.get_event_elapsed_time(e0, e1))
        ms = statistics.median(times[1:])
        out[kind] = {"ms": ms, "GB_per_s": nbytes / ms / 1e6}
    return out


def run(device: str = "cpu", *, size: str = "4x4x640x400", frames: int = 64, window: int = 4, distinct: int = 4,
        warm: int = 2, pace: float | None = None, baseline_frames: int | None = None, pattern: str = "columns",
        frame_rate: float = 30.0, repeats: int = 5) -> dict[str, Any]:
    import warp as wp

    from froxwarp._device import resolve_device
    from froxwarp.scenes import render_classroom_video

    dev = resolve_device(device)
    rows, cols, width, height = (int(x) for x in size.split("x"))
    t0 = time.perf_counter()
    video = render_classroom_video(frames=distinct, frame_rate=frame_rate, rows=rows, cols=cols, width=width,
                                   height=height, trigger_offsets=pattern, progress=False).lightfield
    render_seconds = time.perf_counter() - t0
    unpaced = warm * window  # the compiling windows' frames come at once (see _replay)
    staged = _windows(video, dev, frames=frames, window=window, pace=pace, staging=True,
                      profile_window=min(warm, max(0, frames // window - 1)), unpaced=unpaced)
    baseline_frames = baseline_frames or min(frames, (warm + 2) * window)
    unstaged = _windows(video, dev, frames=baseline_frames, window=window, pace=pace, staging=False, unpaced=unpaced)
    no_graphs = _windows(video, dev, frames=baseline_frames, window=window, pace=pace, staging=True, graphs=False,
                         unpaced=unpaced) \
        if dev.is_cuda else None
    res = {
        "size": size, "frames": frames, "window": window, "distinct_frames": distinct, "warm_windows": warm,
        "pace_fps": pace, "pattern": pattern, "rays_per_frame": rows * cols * width * height,
        "render_seconds": render_seconds,
        "staged": {"first_windows": staged["windows"][:warm], "steady": _steady(staged, warm, window),
                   "windows": staged["windows"], "profile": staged["profile"]},
        "unstaged": {"first_windows": unstaged["windows"][:warm], "steady": _steady(unstaged, warm, window),
                     "windows": unstaged["windows"]},
        "staged_without_graphs": None if no_graphs is None else {
            "first_windows": no_graphs["windows"][:warm], "steady": _steady(no_graphs, warm, window),
            "windows": no_graphs["windows"]},
        "upload_one_frame": _upload_rows(video, dev, repeats),
        "goal_fps": GOAL_FPS.get(size),
    }
    s, u = res["staged"]["steady"], res["unstaged"]["steady"]
    if s and u:
        res["speedup_staged_vs_unstaged"] = s["frames_per_second"] / u["frames_per_second"]
    wp.synchronize_device(dev)
    return res


def markdown(res: dict[str, Any], info: dict[str, Any]) -> str:
    dev = info.get("gpu") or info.get("cpu")
    s, u = res["staged"]["steady"], res["unstaged"]["steady"]
    lines = [f"# Live video through froxels ({dev}, {info.get('device')})", "",
             f"Commit {info.get('commit')}, Warp {info.get('warp')}. The animated classroom {res['size']} "
             f"({res['rays_per_frame']:,} rays a frame), {res['distinct_frames']} rendered frames replayed as "
             f"{res['frames']} recording frames, windows of {res['window']} (abutting), classify `aware`, 5D reduction "
             f"over `median-lambertian`; {'frames paced at ' + str(res['pace_fps']) + ' fps after the first ' + str(res['warm_windows']) + ' windows (theirs at once)' if res['pace_fps'] else 'frames as fast as the pipeline takes them'}. "
             f"Steady state = windows after the first {res['warm_windows']} (those compile kernels and allocate: listed apart). "
             f"Command: `python -m benchmarks.live_bench --device {info.get('device')} --size {res['size']} "
             f"--frames {res['frames']}`.", ""]
    goal = res.get("goal_fps")
    lines += ["| path | steady frames/s | goal | windows | latency median / max (s) |", "|---|---:|---:|---:|---:|"]
    g = (res.get("staged_without_graphs") or {}).get("steady")
    for name, st in (("staged (pinned ring, copy stream)", s), ("staged, no CUDA graphs", g),
                     ("unstaged (pageable, in the transform)", u)):
        if st:
            lat = st.get("latency_seconds")
            lat_s = f"{lat['median']:.3f} / {lat['max']:.3f}" if lat else "—"
            lines.append(f"| {name} | {st['frames_per_second']:.2f} | {goal or '—'} | {st['windows']} | {lat_s} |")
    if "speedup_staged_vs_unstaged" in res:
        lines += ["", f"Staged / unstaged, same run: {res['speedup_staged_vs_unstaged']:.2f}×."]
    lines += ["", "Seconds per frame by stage, steady state (stages of a window run one after another on the "
                  "compute stream; read, stage and upload of the next window run beside them on the staged path):", "",
              "| stage | staged | unstaged |", "|---|---:|---:|"]
    for k in dict.fromkeys([*(s or {}).get("seconds_per_frame", {}), *(u or {}).get("seconds_per_frame", {})]):
        a = (s or {}).get("seconds_per_frame", {}).get(k)
        b = (u or {}).get("seconds_per_frame", {}).get(k)
        lines.append(f"| {k} | {'—' if a is None else f'{a * 1e3:.2f} ms'} | {'—' if b is None else f'{b * 1e3:.2f} ms'} |")
    lines += ["", "First windows (compilation, first allocations; not in the steady state), wall seconds:", ""]
    for name in ("staged", "unstaged"):
        walls = ", ".join(f"{r['wall']:.2f}" for r in res[name]["first_windows"])
        lines.append(f"- {name}: {walls}")
    up = res["upload_one_frame"]
    lines += ["", "Upload of one frame alone (colour + depth):", ""]
    if "pinned" in up:
        lines += [f"- {up['bytes'] / 1e6:.1f} MB: pageable {up['pageable']['ms']:.2f} ms "
                  f"({up['pageable']['GB_per_s']:.1f} GB/s), pinned {up['pinned']['ms']:.2f} ms "
                  f"({up['pinned']['GB_per_s']:.1f} GB/s)"]
    else:
        lines += [f"- {up['note']}"]
    if s and "device_mib" in s:
        m = s["device_mib"]
        lines += ["", f"Device memory in use after each steady window (Warp mempool): first {m['first']:.0f} MiB, "
                      f"last {m['last']:.0f} MiB, range {m['min']:.0f}–{m['max']:.0f} MiB; high-water {m['peak']:.0f} MiB."]
    prof = res["staged"].get("profile")
    if prof:
        lines += ["", f"GPU profile of one steady window (CUPTI): wall {prof['wall_ms']:.1f} ms, GPU busy "
                      f"{prof['gpu_busy_ms']:.1f} ms ({prof['records']} records; CUB's sorts and scans included as "
                      "their kernels). The rest is host time (launches, read-backs) with the device idle.", "",
                  "| kernel / copy | ms |", "|---|---:|"]
        lines += [f"| {k} | {v:.3f} |" for k, v in prof["top_ms"].items()]
    return "\n".join(lines)


def write(res: dict[str, Any], device: str) -> None:
    from benchmarks.common import machine, write_result

    info = machine(device)
    tag = "cuda" if "cuda" in device else "cpu"
    suffix = "" if res["size"] in ("4x4x1920x1200", "4x4x160x100") else "_" + res["size"].split("x", 2)[0] + "x" + \
        res["size"].split("x")[1]
    if res["pace_fps"]:
        suffix += f"_paced{res['pace_fps']:g}"
    write_result(f"live_{tag}{suffix}", {"machine": info, **res}, markdown(res, info))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT (default CUDA 4x4x1920x1200, CPU 4x4x160x100)")
    parser.add_argument("--frames", type=int, default=None, help="frames streamed (default CUDA 64, CPU 16)")
    parser.add_argument("--window", type=int, default=4)
    parser.add_argument("--distinct", type=int, default=4, help="frames rendered and replayed")
    parser.add_argument("--warm", type=int, default=2, help="first windows left out of the steady state")
    parser.add_argument("--pace", type=float, default=None, help="frames arrive at this rate (fps)")
    parser.add_argument("--baseline-frames", type=int, default=None)
    args = parser.parse_args(argv)
    cuda = "cuda" in args.device
    device = "cuda:0" if cuda else "cpu"
    size = args.size or ("4x4x1920x1200" if cuda else "4x4x160x100")
    res = run(device, size=size, frames=args.frames or (64 if cuda else 16), window=args.window,
              distinct=args.distinct, warm=args.warm, pace=args.pace, baseline_frames=args.baseline_frames)
    write(res, device)
    from benchmarks.common import machine

    print(markdown(res, machine(device)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
