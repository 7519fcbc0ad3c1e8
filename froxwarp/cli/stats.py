"""``froxwarp stats``: fristogram, classes and ray charts → figures (PNG) + ``stats.json``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..summary import dump_json, field_summary
from .context import CLIError, Context
from .inputs import load_field_input
from .options import add_classify_options, add_command, add_grid_options, classify_kwargs
from .outputs import Outputs, add_overwrite_option, output_option


def add_parser(subparsers):
    p = add_command(subparsers, "stats", "fristogram, classes and ray charts -> figures + stats.json",
                    "Classify the froxels and write the fristogram (froxels by distinct cameras, paper fig. 5), the "
                    "class distribution over rays per froxel (fig. 6) and froxel ray charts (fig. 2) as PNG "
                    "figures, and all numbers as stats.json.")
    p.add_argument("input", help=".froxel file (or a light field, froxelized on the fly)")
    p.add_argument("--out-dir", help="folder for figures and stats.json (default: <input stem>-stats)")
    p.add_argument("-o", "--output", help="also save the classified field (.froxel with classes)")
    p.add_argument("--no-figures", action="store_true", help="numbers only (stats.json), no PNG figures")
    add_overwrite_option(p, "an earlier run's stats.json and figures (and an existing -o file)")
    add_classify_options(p)
    add_grid_options(p)
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..analysis import class_distribution, example_froxels, fristogram
    from ..classification import classify
    from ..io.store import save_field

    src = Path(args.input)
    outputs = Outputs([args.input], overwrite=args.overwrite)
    out_dir = outputs.folder(output_option(args.out_dir, "--out-dir"), args.out_dir or
                             src.parent / f"{src.stem if src.is_file() else src.name}-stats",
                             writes=("stats.json", "*.png"), describe="a folder of figures and stats.json")
    if args.output:
        outputs.file("-o", args.output, (".froxel",))
    field, _ = load_field_input(ctx, args.input, grid_args=args)
    if field.reduction is not None:
        raise CLIError(f"{args.input}: is reduced ({field.reduction}); stats need the full field")
    with ctx.stage("classify", f"classifying {field.num_froxels:,} froxels ({args.method})"):
        cls = classify(field, assign=True, **classify_kwargs(args))
    for w in cls.warnings:
        ctx.log(f"warning: {w}")
    fr_cam, fr_rays = fristogram(field, "cameras"), fristogram(field, "rays")
    dist = class_distribution(field, cls)
    examples = example_froxels(field, cls)
    result: dict[str, Any] = {
        "input": str(src), "out_dir": str(out_dir), "field": field_summary(field),
        "fristogram": fr_cam.to_dict(), "fristogram_rays": fr_rays.to_dict(),
        "classification": cls.to_dict(), "class_distribution": dist.to_dict(), "example_froxels": examples,
    }
    if not args.no_figures:
        from ..plots import write_stats_figures

        with ctx.stage("figures", f"writing figures to {out_dir}"):
            figs = write_stats_figures(out_dir, field, fr_cam, fr_rays, dist, cls, examples)
        result["figures"] = {k: str(v) for k, v in figs.items()}
    Outputs.create(out_dir)
    (out_dir / "stats.json").write_text(dump_json(result, indent=1) + "\n")
    result["stats_json"] = str(out_dir / "stats.json")
    if args.output:
        with ctx.stage("write", f"writing the classified field {args.output}"):
            save_field(args.output, field)
        result["output"] = args.output
    return result
