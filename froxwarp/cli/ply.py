"""``froxwarp ply``: export froxels as a PLY point cloud."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .context import CLIError, Context
from .inputs import load_field_input
from .options import add_classify_options, add_command, classify_kwargs, positive_float
from .outputs import Outputs, add_overwrite_option, output_option


def add_parser(subparsers):
    p = add_command(subparsers, "ply", "export froxels as a PLY point cloud",
                    "One vertex per froxel at its centroid (world metres, OpenCV axes: y down), mean colour, ray and "
                    "camera counts, spread, frame and (with --classify or a classified field) the class.")
    p.add_argument("input", help=".froxel file, or a light field")
    p.add_argument("-o", "--output", help="output .ply (default: input with suffix .ply)")
    p.add_argument("--ascii", action="store_true", help="ASCII PLY instead of binary little-endian")
    p.add_argument("--include-background", action="store_true", help="also write froxels at infinite depth")
    p.add_argument("--background-depth", type=positive_float, default=None, metavar="M",
                   help="planar depth in metres for background froxels (with --include-background)")
    p.add_argument("--classify", action="store_true", help="classify first and write the class property")
    add_overwrite_option(p, "an existing .ply output")
    add_classify_options(p)
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..classification import classify
    from ..io.ply import export_ply

    out = Outputs([args.input], overwrite=args.overwrite).file(
        output_option(args.output), args.output or Path(args.input).with_suffix(".ply"), (".ply",))
    field, _ = load_field_input(ctx, args.input)
    if args.classify:
        if field.reduction is not None and field.classes is None:
            raise CLIError(f"{args.input}: a reduced field without classes cannot be classified")
        if field.reduction is None:
            with ctx.stage("classify", f"classifying ({args.method})"):
                classify(field, assign=True, **classify_kwargs(args))
    with ctx.stage("ply", f"writing {out}"):
        vertices = export_ply(out, field, binary=not args.ascii, include_background=args.include_background,
                              background_depth=args.background_depth)
    return {"output": str(out), "vertices": vertices, "froxels": field.num_froxels,
            "classes": field.classes is not None}
