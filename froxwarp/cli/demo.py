"""``froxwarp demo``: the whole pipeline on the classroom → a report folder (:func:`froxwarp.demo.run_demo`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..demo import DEMO_SIZE, run_demo
from .context import Context, scene_rendering
from .options import (add_classify_options, add_command, add_scene_options, classify_kwargs, positive_float,
                      positive_int)


def add_parser(subparsers):
    p = add_command(subparsers, "demo", "run everything on the classroom -> a folder with index.html",
                    "Render the classroom scene, froxelize, classify, reduce in each mode, render original and "
                    "novel views, measure SSIM and PSNR against the input (and against pyrender ground truth for a "
                    "novel pose) and write a self-contained report folder: index.html, the figures and images as "
                    "PNG and all numbers in report.json. The default size runs in about a minute on a laptop CPU.")
    p.add_argument("-o", "--output", default="froxwarp-demo", help="report folder")
    add_scene_options(p, defaults=DEMO_SIZE)
    add_classify_options(p)
    p.add_argument("--view", type=int, default=None, help="camera shown in the render comparison (default: nearest "
                                                          "the array centre)")
    p.add_argument("--holdout", type=int, default=None, help="leave-one-out camera (default: --view)")
    p.add_argument("--diff-gain", type=positive_float, default=4.0,
                   help="difference images show |render - input| x GAIN")
    p.add_argument("--frames", type=positive_int, default=1,
                   help="with N >= 2: add the light-field video section (the animated classroom over N frames: "
                        "temporal classes, 5D reduction, sub-framed vs synchronous capture)")
    p.add_argument("--save-data", action="store_true",
                   help="also save data/classroom.lightfield, data/classroom.froxel and data/classroom.ply")
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    with scene_rendering():
        report = run_demo(
            args.output, rows=args.rows, cols=args.cols, width=args.width, height=args.height, spacing=args.spacing,
            hfov_deg=args.hfov, seed=args.seed, noise_sigma=args.noise, supersample=args.supersample,
            cache=not args.no_cache, classify_options=classify_kwargs(args), view=args.view, holdout=args.holdout,
            diff_gain=args.diff_gain, save_data=args.save_data, frames=args.frames, device=ctx.device,
            stages=ctx.stages,
            command="froxwarp demo " + " ".join(args.argv))
    out = Path(args.output)
    result = {"output": str(out), "index": report["index"], "report_json": str(out / "report.json"),
              "total_seconds": report["total_seconds"],
              "round_trip": {k: {kk: v[kk] for kk in ("rays", "kept_fraction", "ssim_mean", "psnr_mean")}
                             for k, v in report["round_trip"].items()},
              "leave_one_out": {k: {"ssim": v["ssim"], "psnr": v["psnr"]}
                                for k, v in report["leave_one_out"]["methods"].items()},
              "novel_views": {p: {k: {kk: v.get(kk) for kk in ("ssim", "psnr", "coverage")}
                                  for k, v in e["methods"].items()} for p, e in report["novel_views"]["poses"].items()},
              "timings": dict(ctx.timings)}
    if report.get("video"):
        v = report["video"]
        result["video"] = {k: v[k] for k in ("frames", "rays", "rays_4d", "rays_5d", "points", "ssim_original_views",
                                            "subframing")}
    if not ctx.json:
        print(f"report: {Path(report['index']).resolve()}  ({result['total_seconds']:.1f} s)", file=ctx.stdout)
    return result
