"""Light-field video benchmark: the windowed pipeline on the animated classroom, frame by frame.

``python -m benchmarks.run --device cpu --suite video`` (or ``python -m benchmarks.video_bench``): the
classroom video (column-group sub-framing by default) rendered one frame at a time by pyrender and streamed
through :func:`froxwarp.video.stream` in abutting windows — froxelize, classify (aware), temporal classes,
5D reduction — then every chosen original view rendered at its capture time of every frame from the 5D
field. Recorded: seconds per frame for each stage (pyrender's time excluded), rays kept by the 5D reduction
against the 4D reduction frame by frame, SSIM of the rendered original views against the input, and the
peak memory of whole runs of 4, 16 and 64 frames (each in a fresh process streaming the frames from one
``.lightfield`` file, at a smaller size: peak RSS above the post-import baseline on the CPU, Warp's mempool
high-water mark on CUDA) — flat in the frame count when memory is bounded by the window. Results: ``benchmarks/results/video_<cpu|cuda>.json`` / ``.md``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _frames(size: str, frames: int, pattern: str, frame_rate: float, seconds: dict[str, float]):
    """One-frame light fields of the animated classroom, rendered as they are needed (render time in
    ``seconds["scene"]``)."""
    from froxwarp.scenes import render_classroom_video

    rows, cols, width, height = (int(x) for x in size.split("x"))
    for f in range(frames):
        t0 = time.perf_counter()
        lf = render_classroom_video(frames=1, first_frame=f, frame_rate=frame_rate, rows=rows, cols=cols, width=width,
                                    height=height, trigger_offsets=pattern, progress=False, cache=False).lightfield
        seconds["scene"] = seconds.get("scene", 0.0) + time.perf_counter() - t0
        yield lf


def run(device: str = "cpu", *, size: str = "4x4x640x400", frames: int = 16, window: int = 4,
        pattern: str = "columns", frame_rate: float = 24.0, views: str = "all",
        memory_frames: str = "4,16,64", memory_size: str = "4x4x320x200") -> dict[str, Any]:
    import froxwarp as fw
    from froxwarp import video as fv
    from froxwarp.rendering import capture_time

    scene_seconds: dict[str, float] = {}
    source = fv.open_video(_frames(size, frames, pattern, frame_rate, scene_seconds), num_frames=frames)
    view_ids = [int(v) for v in views.split(",")] if views != "all" else list(range(len(source.cameras)))
    windows, stage, renders, ssim = [], {}, [], []
    steady_frames = 0
    for result in fv.stream(source, window=window, device=device, keep_lightfield=True):
        if windows:  # the first window compiles kernels: reported apart, not a sample
            steady_frames += len(result.frames)
            for name, sec in result.report["seconds"].items():
                stage[name] = stage.get(name, 0.0) + sec
        renderer = fw.Renderer(result.reduced)
        renderer.render(result.reduced.cameras[view_ids[0]], time=result.frames.start)  # warm (compiles once)
        for frame in result.frames:
            for k in view_ids:
                cam = result.reduced.cameras[k]
                t0 = time.perf_counter()
                image = renderer.render(cam, time=capture_time(result.reduced, k, frame))
                _ = image.color  # synchronises: the copy waits for the device
                renders.append(time.perf_counter() - t0)
                truth = result.lightfield.color_float(frame - result.frames.start, k)
                ssim.append(fw.ssim(image.color, truth))
        windows.append(result.report)
        del result, renderer
    memory = memory_runs(device, memory_size, [int(n) for n in memory_frames.split(",")], window, pattern,
                         frame_rate)
    rays_4d = sum(w["rays_4d"] for w in windows)
    rays_5d = sum(w["rays_5d"] for w in windows)
    return {
        "inputs": {"size": size, "frames": frames, "window": window, "pattern": pattern, "frame_rate": frame_rate,
                   "views": view_ids, "classify": "aware", "mode": "median-lambertian"},
        "seconds_per_frame": {name: sec / max(1, steady_frames) for name, sec in stage.items()},
        "steady_frames": steady_frames,
        "first_window_seconds": windows[0]["seconds"],
        "render_seconds_median": float(np.median(renders)), "renders": len(renders),
        "scene_seconds_per_frame": scene_seconds.get("scene", 0.0) / frames,
        "rays": sum(w["rays"] for w in windows), "rays_4d": rays_4d, "rays_5d": rays_5d,
        "kept_5d_vs_4d": rays_5d / max(1, rays_4d),
        "ssim": {"min": float(np.min(ssim)), "mean": float(np.mean(ssim)), "count": len(ssim)},
        "windows": windows, "memory": memory,
    }


def memory_runs(device: str, size: str, counts: list[int], window: int, pattern: str,
                frame_rate: float) -> list[dict[str, Any]]:
    """Peak memory of whole streamed runs of each frame count, each in a fresh process reading the frames
    window by window from one ``.lightfield`` file (frame f: the classroom's frame 0 with its colours rolled by
    f pixels, so every frame differs and the scene needs no re-rendering)."""
    import tempfile

    from froxwarp.io import save_lightfield
    from froxwarp.scenes import render_classroom_video

    rows, cols, width, height = (int(x) for x in size.split("x"))
    base = render_classroom_video(frames=1, frame_rate=frame_rate, rows=rows, cols=cols, width=width, height=height,
                                  trigger_offsets=pattern, progress=False).lightfield
    n = max(counts)
    color = np.stack([np.roll(base.color[0], f, axis=2) for f in range(n)])
    video = fw_lightfield(base, color, np.repeat(base.depth, n, axis=0))
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "video.lightfield"
        save_lightfield(path, video)
        del video, color
        for count in counts:
            cmd = [sys.executable, "-m", "benchmarks.video_bench", "--probe", str(path), "--device", device,
                   "--frames", str(count), "--window", str(window)]
            run_ = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
            out.append({**json.loads(run_.stdout.strip().splitlines()[-1]), "size": size})
    return out


def fw_lightfield(base, color, depth):
    import froxwarp as fw

    return fw.LightField(base.cameras, color, depth, frame_rate=base.frame_rate, name="memory probe")


def _current_rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _probe_main(args) -> None:
    """One memory run (``--probe PATH``): stream ``--frames`` frames of the file; print memory as JSON. A thread
    samples the resident set every 5 ms (the process's high-water mark would also hold Warp's start-up)."""
    import threading

    import warp as wp

    from froxwarp import video as fv
    from froxwarp._device import resolve_device

    dev = resolve_device(args.device)
    source = fv.open_video(args.probe)
    wp.synchronize_device(dev)
    baseline = _current_rss_mib()
    peak = [baseline]
    done = threading.Event()

    def sample() -> None:
        while not done.wait(0.005):
            peak[0] = max(peak[0], _current_rss_mib())

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    rays = 0
    for result in fv.stream(source, window=args.window, frames=range(args.frames), device=dev):
        rays += result.report["rays"]
        del result
    wp.synchronize_device(dev)
    done.set()
    sampler.join()
    peak[0] = max(peak[0], _current_rss_mib())
    out = {"frames": args.frames, "window": args.window, "rays": rays, "baseline_rss_mib": baseline,
           "peak_rss_mib": peak[0], "pipeline_rss_mib": peak[0] - baseline}
    if dev.is_cuda:
        out["device_peak_mib"] = wp.get_mempool_used_mem_high(dev) / 2**20
    print(json.dumps(out))


def markdown(res: dict[str, Any], info: dict[str, Any]) -> str:
    i = res["inputs"]
    lines = [f"# Light-field video: the windowed pipeline ({info.get('gpu') or info['cpu']}, {info['device']})", "",
             f"Commit {info.get('commit')}, Warp {info.get('warp')}. The animated classroom, {i['size']} × "
             f"{i['frames']} frames at {i['frame_rate']} fps, trigger pattern `{i['pattern']}`, windows of "
             f"{i['window']} frames (abutting), classify `aware`, 5D reduction over `{i['mode']}`. "
             "Command: `python -m benchmarks.run --device " + ("cuda" if "cuda" in info["device"] else "cpu")
             + " --suite video`.", "",
             f"Seconds per frame over the {res.get('steady_frames', '?')} frames after the first window (which "
             "compiles kernels; its seconds are listed below the table). `read` is the source's iterator, i.e. "
             "pyrender rendering the frames; read, stage (the copy into the stream's slots) and upload run beside "
             "the stages of the window before; latency is from a window's last frame to its reduced field.", "",
             "| stage | seconds per frame |", "|---|---:|"]
    for name, sec in res["seconds_per_frame"].items():
        lines.append(f"| {name} | {sec:.4f} |")
    if "first_window_seconds" in res:
        first = ", ".join(f"{k} {v:.3f}" for k, v in res["first_window_seconds"].items())
        lines += ["", f"First window (not in the table), seconds: {first}.", ""]
    lines.append(f"| render (one original view, median of {res['renders']}) | {res['render_seconds_median']:.4f} |")
    lines += ["", f"pyrender (scene, not froxwarp): {res['scene_seconds_per_frame']:.2f} s per frame.", "",
              f"Rays: {res['rays']:,} captured → {res['rays_4d']:,} after the 4D reduction frame by frame → "
              f"{res['rays_5d']:,} after the 5D reduction ({100 * res['kept_5d_vs_4d']:.1f} % of the 4D).", "",
              f"SSIM of the rendered original views (views {i['views']}, every frame, each at its capture time) "
              f"against the input: min {res['ssim']['min']:.4f}, mean {res['ssim']['mean']:.4f} "
              f"({res['ssim']['count']} renders).", "",
              "| window frames | rays | 4D rays | 5D rays | 5D / 4D | static points | changing points |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for w in res["windows"]:
        lines.append(f"| {w['frames'][0]}–{w['frames'][1]} | {w['rays']:,} | {w['rays_4d']:,} | {w['rays_5d']:,} | "
                     f"{100 * w['kept_5d_vs_4d']:.1f} % | {w['points']['static']:,} | {w['points']['changing']:,} |")
    lines += ["", f"Peak memory of whole runs (fresh process each, frames read window by window from one "
              f".lightfield file; {res['memory'][0]['size']}, windows of {res['memory'][0]['window']}; RSS after the "
              "imports is the baseline):", "",
              "| frames | rays | baseline RSS (MiB) | peak RSS (MiB) | pipeline (peak − baseline, MiB) | device peak (MiB) |",
              "|---:|---:|---:|---:|---:|---:|"]
    for m in res["memory"]:
        dev = f"{m['device_peak_mib']:.1f}" if "device_peak_mib" in m else "—"
        lines.append(f"| {m['frames']} | {m['rays']:,} | {m['baseline_rss_mib']:.1f} | {m['peak_rss_mib']:.1f} | "
                     f"{m['pipeline_rss_mib']:.1f} | {dev} |")
    return "\n".join(lines)


def write(res: dict[str, Any], device: str) -> None:
    from benchmarks.common import machine, write_result

    info = machine(device)
    tag = "cuda" if "cuda" in device else "cpu"
    write_result(f"video_{tag}", {"machine": info, **res}, markdown(res, info))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT (default 4x4x640x400; CUDA 4x4x1920x1200)")
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--window", type=int, default=4)
    parser.add_argument("--pattern", default="columns")
    parser.add_argument("--frame-rate", type=float, default=24.0)
    parser.add_argument("--views", default="all", help="original views scored at every frame: all or a comma list")
    parser.add_argument("--memory-frames", default="4,16,64")
    parser.add_argument("--memory-size", default=None, help="size of the memory runs (default 4x4x320x200; CUDA 4x4x640x400)")
    parser.add_argument("--probe", metavar="PATH", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    cuda = "cuda" in args.device
    if args.probe:
        _probe_main(args)
        return 0
    size = args.size or ("4x4x1920x1200" if cuda else "4x4x640x400")
    memory_size = args.memory_size or ("4x4x640x400" if cuda else "4x4x320x200")
    device = "cuda:0" if cuda else "cpu"
    res = run(device, size=size, frames=args.frames, window=args.window, pattern=args.pattern,
              frame_rate=args.frame_rate, views=args.views, memory_frames=args.memory_frames, memory_size=memory_size)
    write(res, device)
    print(markdown(res, __import__("benchmarks.common", fromlist=["machine"]).machine(device)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
