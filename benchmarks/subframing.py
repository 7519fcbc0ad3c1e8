"""The sub-framing trade, measured: synchronous vs staggered capture of the same animation.

``python -m benchmarks.subframing --device cpu`` (also ``python -m benchmarks.run --suite subframing``).
The animated classroom is captured by the same 4×4 array at the same frame rate with each trigger pattern
(synchronous, rows, columns, checkerboard: 1, 4, 4 and 2 time slices per frame). For each capture:
rays per froxel per time slice and effective temporal resolution (time slices per second), then renders of
the array-centre view (a novel view: no capture camera there) at sub-frame times ``1 + (j + ½)/8`` frames,
scored against pyrender's ground truth at that exact time: the moving globe's centroid error and IoU
(rendered from the same capture with the globe's mask as colour, :mod:`froxwarp.motion`) and the whole
view's SSIM, with the default ``hold="latest"`` and with ``hold=True``. Figures: the trade (error vs rays
per slice), a fig. 10-like comparison at one sub-frame time, and fig. 9-like point timelines of the column
capture. Results: ``benchmarks/results/subframing_<cpu|cuda>.*``.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

PATTERNS = ("sync", "rows", "columns", "checkerboard")


def run(device: str = "cpu", *, size: str = "4x4x320x200", frame_rate: float = 12.0, frames: int = 3,
        patterns: tuple[str, ...] = PATTERNS, samples: int = 8) -> dict[str, Any]:
    import froxwarp as fw
    from froxwarp.motion import moving_object_errors
    from froxwarp.scenes import render_classroom_video

    rows, cols, width, height = (int(x) for x in size.split("x"))
    times = [1.0 + (j + 0.5) / samples for j in range(samples)]
    show = samples // 2
    results, renders, extras = [], {}, {}
    truth = None
    for pattern in patterns:
        t0 = time.perf_counter()
        video = render_classroom_video(frames=frames, frame_rate=frame_rate, rows=rows, cols=cols, width=width,
                                       height=height, trigger_offsets=pattern, progress=False)
        field = fw.froxelize(video.labelled_lightfield(), device=device)
        target = video.cameras.reference.with_(position=np.zeros(3))
        if truth is None:  # the same scene and times for every pattern
            color, _, ids = video.truth(target, times)
            truth = (color.astype(np.float32) / 255.0, ids == video.material_id("globe"))
        holds = ("latest", True)
        errors = moving_object_errors(video, ["globe"], target, times, holds=holds, device=device)
        color_r = fw.Renderer(field)
        row: dict[str, Any] = {
            "pattern": pattern, "slices_per_frame": field.grid.time_subdivisions,
            "temporal_resolution_hz": frame_rate * field.grid.time_subdivisions,
            "cameras_per_slice": len(video.cameras) / field.grid.time_subdivisions,
            "froxels": field.num_froxels, "rays": field.num_rays,
            "rays_per_froxel": field.num_rays / max(1, field.num_froxels),
        }
        for hold, suffix in zip(holds, ("", "_hold")):
            ssims, seconds = [], []
            for a, t in enumerate(times):
                s0 = time.perf_counter()
                image = color_r.render(target, time=t, hold=hold)
                ssims.append(fw.ssim(image.color, truth[0][a]))
                seconds.append(time.perf_counter() - s0)
                if hold == "latest" and a == show:
                    renders[pattern] = image.color
            row["centroid_px" + suffix] = float(np.mean([e["centroid_px"] for e in errors[hold]]))
            row["centroid_px_max" + suffix] = float(np.max([e["centroid_px"] for e in errors[hold]]))
            row["iou" + suffix] = float(np.mean([e["iou"] for e in errors[hold]]))
            row["ssim" + suffix] = float(np.mean(ssims))
            row["render_seconds" + suffix] = float(np.median(seconds))
        row["seconds"] = time.perf_counter() - t0
        results.append(row)
        if pattern == "columns":
            classes = fw.classify(field, method="aware")
            extras["timelines"] = (field, fw.classify_temporal(field, classes), video)
        print(f"{pattern}: {row['centroid_px']:.2f} px (hold=True {row['centroid_px_hold']:.2f}), "
              f"{row['rays_per_froxel']:.2f} rays/froxel/slice, {row['seconds']:.1f} s", flush=True)
    return {"inputs": {"size": size, "frame_rate": frame_rate, "frames": frames, "times": times,
                       "target": "array centre (novel view)", "object": "globe"},
            "results": results, "_renders": renders, "_truth": truth[0][show], "_truth_mask": truth[1][show],
            "_extras": extras}


def markdown(res: dict[str, Any], info: dict[str, Any], figures: dict[str, str]) -> str:
    i = res["inputs"]
    lines = [f"# The sub-framing trade ({info.get('gpu') or info['cpu']}, {info['device']})", "",
             f"Commit {info.get('commit')}, Warp {info.get('warp')}. The animated classroom, {i['size']}, "
             f"{i['frames']} frames at {i['frame_rate']} fps, the same array and frame rate for every trigger "
             f"pattern. Renders of the {i['target']} at {len(i['times'])} sub-frame times in frame 1–2, scored "
             f"against pyrender's truth at that time; object: the moving {i['object']}. Command: "
             "`python -m benchmarks.subframing --device " + ("cuda" if "cuda" in info["device"] else "cpu") + "`.",
             "", "| pattern | slices / frame | time slices / s | cameras / slice | rays / froxel / slice | "
             "centroid error px (latest) | max | IoU | SSIM | centroid error px (hold=True) | IoU | SSIM |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["results"]:
        lines.append(f"| {r['pattern']} | {r['slices_per_frame']} | {r['temporal_resolution_hz']:.0f} | "
                     f"{r['cameras_per_slice']:.0f} | {r['rays_per_froxel']:.2f} | {r['centroid_px']:.2f} | "
                     f"{r['centroid_px_max']:.2f} | {r['iou']:.3f} | {r['ssim']:.4f} | {r['centroid_px_hold']:.2f} | "
                     f"{r['iou_hold']:.3f} | {r['ssim_hold']:.4f} |")
    lines += ["", "Figures: " + ", ".join(f"[{k}]({v})" for k, v in figures.items()) + "."]
    return "\n".join(lines)


def write(res: dict[str, Any], device: str) -> None:
    from benchmarks import common
    from froxwarp.plots import save_figure
    from froxwarp.video_plots import example_points, plot_capture_comparison, plot_point_timelines, plot_subframing_trade

    info = common.machine(device)
    tag = "cuda" if "cuda" in device else "cpu"
    base = common.RESULTS / f"subframing_{tag}"
    figures = {"trade": save_figure(plot_subframing_trade(res["results"]), f"{base}_trade")[0].name}
    ys, xs = np.nonzero(res["_truth_mask"])
    crop = None
    if ys.size:
        pad = 12
        crop = (slice(max(0, ys.min() - pad), ys.max() + pad), slice(max(0, xs.min() - pad), xs.max() + pad))
    images = {"truth": res["_truth"], **res["_renders"]}
    errors = {r["pattern"]: f"{r['centroid_px']:.2f} px" for r in res["results"]}
    figures["fig. 10 comparison"] = save_figure(plot_capture_comparison(images, crop=crop, errors=errors),
                                                f"{base}_fig10", formats=("png",))[0].name
    if "timelines" in res["_extras"]:
        field, temporal, video = res["_extras"]["timelines"]
        points = example_points(field, temporal, video)
        if points:
            figures["fig. 9 timelines"] = save_figure(plot_point_timelines(field, temporal, points), f"{base}_fig9",
                                                      formats=("png",))[0].name
    payload = {k: v for k, v in res.items() if not k.startswith("_")}
    common.write_result(f"subframing_{tag}", {"machine": info, **payload, "figures": figures},
                        markdown(res, info, figures))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--size", default=None, help="ROWSxCOLSxWIDTHxHEIGHT (default 4x4x320x200; CUDA 4x4x1920x1200)")
    parser.add_argument("--frame-rate", type=float, default=12.0)
    parser.add_argument("--patterns", default=",".join(PATTERNS))
    args = parser.parse_args(argv)
    device = "cuda:0" if "cuda" in args.device else "cpu"
    size = args.size or ("4x4x1920x1200" if device != "cpu" else "4x4x320x200")
    res = run(device, size=size, frame_rate=args.frame_rate, patterns=tuple(args.patterns.split(",")))
    write(res, device)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
