"""``froxwarp reduce``: ``.froxel`` → reduced ``.froxel`` (mean-all, median-all, median-lambertian, adaptive)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..summary import field_summary
from .context import CLIError, Context
from .inputs import load_field_input
from .options import add_classify_options, add_command, classify_kwargs
from .outputs import Outputs, add_overwrite_option, output_option


def add_parser(subparsers):
    from ..reduction import MODES

    p = add_command(subparsers, "reduce", "reduce the rays of a froxel field",
                    "Surface-aware ray reduction (paper section 4): mean-all / median-all keep one ray per froxel; "
                    "median-lambertian keeps one ray for lambertian froxels and all rays otherwise; adaptive also "
                    "keeps only the inlier median plus the outlier rays of outlier froxels.")
    p.add_argument("input", help=".froxel file (full field), or a light field")
    p.add_argument("--mode", choices=MODES, default="adaptive", help="reduction mode")
    p.add_argument("-o", "--output", help="output .froxel (default: <input stem>.<mode>.froxel)")
    p.add_argument("--ply", metavar="PATH", help="also export the reduced froxels as a PLY point cloud")
    p.add_argument("--compress", action="store_true", help="deflate the .froxel members")
    add_overwrite_option(p, "an existing .froxel (and --ply) output")
    add_classify_options(p)
    return p


def check_outputs(args) -> Path:
    """The reduced field's path (default ``<input stem>.<mode>.froxel``) and --ply, checked before any work."""
    src = Path(args.input)
    outputs = Outputs([args.input], overwrite=args.overwrite)
    out = outputs.file(output_option(args.output), args.output or src.parent / f"{src.stem}.{args.mode}.froxel",
                       (".froxel",))
    if args.ply:
        outputs.file("--ply", args.ply, (".ply",))
    return out


def run(ctx: Context, args) -> dict[str, Any]:
    from ..classification import classify
    from ..io.ply import export_ply
    from ..io.store import save_field
    from ..reduction import NEEDS_CLASSES, reduce

    out = check_outputs(args)
    field, _ = load_field_input(ctx, args.input)
    if field.reduction is not None:
        raise CLIError(f"{args.input}: is already reduced ({field.reduction}); reduce the full field")
    classification = None
    if args.mode in NEEDS_CLASSES:
        with ctx.stage("classify", f"classifying {field.num_froxels:,} froxels ({args.method})"):
            classification = classify(field, assign=False, **classify_kwargs(args))
        for w in classification.warnings:
            ctx.log(f"warning: {w}")
    with ctx.stage("reduce", f"reducing ({args.mode})"):
        reduced = reduce(field, args.mode, classification=classification)
    with ctx.stage("write", f"writing {out}"):
        save_field(out, reduced, compress=args.compress)
    report = dict(reduced.info.get("reduction", {}))
    result = {"output": str(out), "mode": args.mode, "reduction": report, "field": field_summary(reduced)}
    if classification is not None:
        result["classification"] = classification.to_dict()
    if args.ply:
        with ctx.stage("ply", f"writing {args.ply}"):
            result["ply"] = {"path": args.ply, "vertices": export_ply(args.ply, reduced)}
    ctx.log(f"kept {report.get('rays_after', reduced.num_rays):,} of {report.get('rays_before', 0):,} rays "
            f"({100 * report.get('kept_fraction', 0):.2f} %)")
    return result
