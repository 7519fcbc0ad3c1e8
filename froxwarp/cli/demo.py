"""``froxwarp demo``: the whole pipeline on the classroom → a report folder (:func:`froxwarp.demo.run_demo`)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from ..demo import DEMO_SIZE, MIN_SIDE, check_demo_options, run_demo
from .context import CLIError, Context, check_memory, scene_rendering
from .options import (add_classify_options, add_command, add_depth_options, add_scene_options, classify_kwargs,
                      depth_options, positive_float, positive_int)
from .outputs import Outputs, add_overwrite_option

#: A lower bound of the demo's memory per ray: the light field (9 bytes per pixel) and its froxel field.
_BYTES_PER_RAY = 64


def add_parser(subparsers):
    p = add_command(subparsers, "demo", "run everything on the classroom -> a folder with index.html",
                    "Render the classroom scene, froxelize, classify, reduce in each mode, render original and "
                    "novel views, measure SSIM and PSNR against the input (and against pyrender ground truth for a "
                    "novel pose) and write a self-contained report folder: index.html, the figures and images as "
                    "PNG and all numbers in report.json. The default size runs in about a minute on a laptop CPU. "
                    "With --depth estimate the report also gets an estimated-depth section: depth from the colour "
                    "alone, scored against the scene's true depth, and what it does to froxels, classes, ray "
                    "reduction and leave-one-out views.")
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
    add_depth_options(p)
    for action in p._actions:  # the demo has no input: say what the two choices do here
        if "--depth" in action.option_strings:
            action.help = ("given: the scene's true (rendered) depth only; estimate: also estimate depth from the "
                           "colour alone (froxwarp.estimate_depth) and add the estimated-depth section to the report "
                           "(the still light field; the video section keeps the true depth)")
    p.add_argument("--save-data", action="store_true",
                   help="also save data/classroom.lightfield, data/classroom.froxel and data/classroom.ply")
    add_overwrite_option(p, "the report of an earlier run in the output folder")
    return p


def check_options(args) -> Path:
    """Every option the demo can check before it renders anything; the report folder (not created yet)."""
    n = args.rows * args.cols
    if n < 2:
        raise CLIError(f"--rows {args.rows} --cols {args.cols}: the demo needs at least 2 cameras (leave-one-out)")
    if min(args.width, args.height) < MIN_SIDE:
        raise CLIError(f"--width {args.width} --height {args.height}: the demo scores views with SSIM's "
                       f"{MIN_SIDE}x{MIN_SIDE} window; both must be at least {MIN_SIDE} px")
    for option, k in (("--view", args.view), ("--holdout", args.holdout)):
        if k is not None and not 0 <= k < n:
            raise CLIError(f"{option} {k}: the array has cameras 0..{n - 1}")
    depth_options(args)  # --depth-views without --depth estimate, or a view set the estimator rejects
    check_demo_options(rows=args.rows, cols=args.cols, width=args.width, height=args.height, view=args.view,
                       holdout=args.holdout)
    out = Outputs([], overwrite=args.overwrite).folder("-o", args.output, writes=("report.json",),
                                                      describe="a report folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "report.json").is_file():
        raise CLIError(f"-o {out}: is a non-empty folder that holds no froxwarp report; choose a new or empty folder")
    rays = args.rows * args.cols * args.width * args.height
    check_memory(rays * _BYTES_PER_RAY, f"the demo ({args.rows}x{args.cols} views of {args.width}x{args.height} px)",
                 "use a smaller --width/--height or fewer --rows/--cols")
    return out


def run(ctx: Context, args) -> dict[str, Any]:
    out = check_options(args)
    created = not out.exists()
    try:
        report = _run(ctx, args)
    except BaseException:
        if created and out.is_dir():  # a half-written report folder this run made: nothing of the user's in it
            shutil.rmtree(out, ignore_errors=True)
        raise
    return _summary(ctx, out, report)


def _run(ctx: Context, args) -> dict[str, Any]:
    with scene_rendering():
        return run_demo(
            args.output, rows=args.rows, cols=args.cols, width=args.width, height=args.height, spacing=args.spacing,
            hfov_deg=args.hfov, seed=args.seed, noise_sigma=args.noise, supersample=args.supersample,
            cache=not args.no_cache, classify_options=classify_kwargs(args), view=args.view, holdout=args.holdout,
            diff_gain=args.diff_gain, save_data=args.save_data, frames=args.frames,
            depth_estimate=depth_options(args), device=ctx.device,
            stages=ctx.stages,
            command="froxwarp demo " + " ".join(args.argv))


def _summary(ctx: Context, out: Path, report: dict[str, Any]) -> dict[str, Any]:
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
    if report.get("depth_estimate"):
        d = report["depth_estimate"]
        result["depth_estimate"] = {"views": d["views"], "seconds": d["info"]["seconds"],
                                    "valid_fraction": d["valid_fraction"],
                                    "centre_view": d["scores"]["centre_view"],
                                    "mean_over_views": d["scores"]["mean_over_views"],
                                    "downstream": {k: d["downstream"][k] for k in ("froxels", "rays_kept",
                                                                                  "leave_one_out")},
                                    "same_class": d["downstream"]["class_agreement"]["same_class"]}
    if not ctx.json:
        print(f"report: {Path(report['index']).resolve()}  ({result['total_seconds']:.1f} s)", file=ctx.stdout)
    return result
