"""``froxwarp eval``: round-trip SSIM/PSNR per reduction mode; leave-one-out novel view vs DIBR."""

from __future__ import annotations

import math
from typing import Any

from ..summary import field_summary, lightfield_summary
from .context import CLIError, Context
from .inputs import froxelize_with_progress, read_lightfield, require_input_depth
from .options import add_classify_options, add_command, camera_list, classify_kwargs


def add_parser(subparsers):
    p = add_command(subparsers, "eval", "SSIM/PSNR: round trip per reduction mode, leave-one-out vs DIBR",
                    "Measure quality against the input views: render every original view from the full field and "
                    "each reduced field (SSIM, PSNR vs the captured view), and the leave-one-out novel view "
                    "(froxelize without one camera, render it) against depth-image-based rendering from its 4 "
                    "nearest views.")
    p.add_argument("input", help="the light field (.lightfield, EXR or HCI folder)")
    p.add_argument("--field", help="a .froxel made from INPUT (default: froxelize INPUT)")
    p.add_argument("--modes", default="all", help="reduction modes: comma list, 'all' or 'none'")
    p.add_argument("--views", default="all", help="original views to compare: 'all' or a comma list")
    p.add_argument("--holdout", default="auto",
                   help="leave-one-out camera(s): index, comma list, 'all', 'auto' (nearest the array centre) or "
                        "'none'")
    p.add_argument("--frame", type=int, default=0, help="frame of a light-field video to evaluate")
    p.add_argument("--per-view", action="store_true", help="include per-view numbers in the JSON")
    add_classify_options(p)
    return p


def _parse_modes(text: str) -> list[str]:
    from ..reduction import MODES

    if text in ("all", ""):
        return list(MODES)
    if text == "none":
        return []
    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise CLIError(f"--modes: unknown reduction mode(s) {bad}; choose from {list(MODES)}, 'all' or 'none'")
    return modes


def _check_values(args, lf) -> tuple[list[int], list[int]]:
    """(views, leave-one-out cameras) of the options, every value checked against the light field before any
    work: cameras 0..N-1, frames 0..T-1, images at least SSIM's window, a camera to keep when leaving one out."""
    from ..demo import MIN_SIDE
    from ..evaluate import central_camera

    n = lf.num_cameras
    if not 0 <= args.frame < lf.num_frames:
        what = "a still light field (--frame 0 only)" if lf.num_frames == 1 else f"frames 0..{lf.num_frames - 1}"
        raise CLIError(f"--frame {args.frame}: {args.input} is {what}")
    if min(lf.cameras.width, lf.cameras.height) < MIN_SIDE:
        raise CLIError(f"{args.input}: views of {lf.cameras.width}x{lf.cameras.height} px are smaller than SSIM's "
                       f"{MIN_SIDE}x{MIN_SIDE} window; eval needs at least {MIN_SIDE} px per side")
    views = camera_list("--views", args.views, n)
    if args.holdout == "none":
        return views, []
    holdouts = [central_camera(lf.cameras)] if args.holdout == "auto" else camera_list("--holdout", args.holdout, n)
    if n < 2:
        raise CLIError(f"--holdout {args.holdout}: {args.input} has one camera, none is left to render it from; "
                       "use --holdout none")
    return views, holdouts


def _load_field(ctx: Context, args, lf):
    from ..io.store import load_field

    if not args.field:
        return froxelize_with_progress(ctx, lf)
    with ctx.stage("load", f"loading {args.field}"):
        field = load_field(args.field, device=ctx.device)
    if field.reduction is not None:
        raise CLIError(f"{args.field}: is reduced ({field.reduction}); eval needs the full field")
    if field.cameras != lf.cameras or field.input_rays != lf.num_rays:
        raise CLIError(f"{args.field}: was not made from {args.input} (cameras or ray counts differ)")
    return field


def run(ctx: Context, args) -> dict[str, Any]:
    from ..classification import classify
    from ..evaluate import leave_one_out_table, reduce_modes, round_trip_table
    from ..reduction import NEEDS_CLASSES

    modes = _parse_modes(args.modes)
    with ctx.stage("load", f"reading {args.input}"):
        lf = read_lightfield(args.input)
    require_input_depth(lf, args.input, hint="froxwarp eval scores views against depth it is given (leave-one-out "
                                             "froxelizes the other views): save one with estimated depth first "
                                             "(Python: fw.io.save_lightfield(PATH, fw.estimate_depth(lf).lightfield))")
    views, holdouts = _check_values(args, lf)
    field = _load_field(ctx, args, lf)
    cls = None
    if any(m in NEEDS_CLASSES for m in modes):
        with ctx.stage("classify", f"classifying ({args.method})"):
            cls = classify(field, assign=False, **classify_kwargs(args))
    result: dict[str, Any] = {"input": args.input, "lightfield": lightfield_summary(lf), "field": field_summary(field)}
    if cls is not None:
        result["classification"] = cls.to_dict()
    fields = reduce_modes(field, modes, cls, stages=ctx.stages)
    with ctx.stage("round_trip", f"round trip: {len(views)} view(s) x {len(fields)} field(s)"):
        result["round_trip"] = round_trip_table(fields, lf, views, frame=args.frame, stages=ctx.stages)
    if holdouts:
        loo_modes = ("adaptive",) if "adaptive" in modes else tuple(modes[:1])
        lf_frame = lf if lf.num_frames == 1 else lf.frames(slice(args.frame, args.frame + 1))
        result["leave_one_out"] = leave_one_out_table(lf_frame, holdouts, modes=loo_modes,
                                                      classify_options=classify_kwargs(args), device=ctx.device,
                                                      stages=ctx.stages)
    if not args.per_view:
        for r in [*result["round_trip"].values(), *result.get("leave_one_out", {}).get("methods", {}).values()]:
            r.pop("per_view", None)
    if not ctx.json:
        _print_table(ctx, result)
    return result


def _fmt_psnr(p) -> str:
    return "inf" if p is None or (isinstance(p, float) and math.isinf(p)) else f"{p:.2f}"


def _print_table(ctx: Context, result: dict) -> None:
    lines = ["", f"{'mode':<20} {'rays':>12} {'kept':>8} {'SSIM mean':>10} {'SSIM min':>9} {'PSNR mean':>10}"]
    for name, r in result["round_trip"].items():
        lines.append(f"{name:<20} {r['rays']:>12,} {100 * r['kept_fraction']:>7.2f}% {r['ssim_mean']:>10.4f} "
                     f"{r['ssim_min']:>9.4f} {_fmt_psnr(r['psnr_mean']):>10}")
    loo = result.get("leave_one_out")
    if loo:
        lines += ["", f"leave-one-out, camera {loo['camera']}:"]
        for name, r in loo["methods"].items():
            lines.append(f"  {name:<22} SSIM {r['ssim']:.4f}  PSNR {_fmt_psnr(r['psnr'])} dB  coverage "
                         f"{100 * r['coverage']:.1f} %")
    print("\n".join(lines), file=ctx.stdout)
