"""``froxwarp ply``: export froxels as a PLY point cloud, or as a 3D Gaussian splatting scene (``--format 3dgs``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .context import CLIError, Context
from .inputs import load_field_input
from .options import add_classify_options, add_command, classify_kwargs, positive_float
from .outputs import Outputs, add_overwrite_option, output_option

#: ``--format``: froxwarp's own point cloud, or the original 3DGS PLY layout (:mod:`froxwarp.gaussians`).
FORMATS = ("points", "3dgs")
#: ``--sh-degree``: ``auto`` = by class (degree 0 unless non-lambertian, then the highest the cameras determine).
SH_DEGREES = ("auto", "0", "1", "2", "3")


def add_parser(subparsers):
    p = add_command(subparsers, "ply", "export froxels as a PLY point cloud or a 3DGS scene",
                    "--format points (default): one vertex per froxel at its centroid (world metres, OpenCV axes: "
                    "y down), mean colour, ray and camera counts, spread, frame and (with --classify or a "
                    "classified field) the class. --format 3dgs: one 3D Gaussian per froxel in the original 3D "
                    "Gaussian splatting PLY layout (x y z nx ny nz f_dc_0..2 f_rest_* opacity scale_0..2 "
                    "rot_0..3, float32), which 3DGS viewers and trainers read; colour as spherical harmonics "
                    "fitted to the froxel's rays (sRGB display scale), SH degree by class (--sh-degree auto: "
                    "degree 0 unless non-lambertian; the classes of a classified field, else --method) or one "
                    "degree for all (each froxel capped by its distinct cameras).")
    p.add_argument("input", help=".froxel file, or a light field (froxelized on the fly)")
    p.add_argument("-o", "--output", help="output .ply (default: input with suffix .ply)")
    p.add_argument("--format", choices=FORMATS, default="points",
                   help="points: froxwarp's point cloud; 3dgs: 3D Gaussian splatting scene")
    p.add_argument("--sh-degree", choices=SH_DEGREES, default="auto",
                   help="--format 3dgs: spherical-harmonics degree; auto = by class (0 where lambertian, up to 3)")
    p.add_argument("--ascii", action="store_true", help="ASCII PLY instead of binary little-endian (points only)")
    p.add_argument("--include-background", action="store_true", help="also write froxels at infinite depth")
    p.add_argument("--background-depth", type=positive_float, default=None, metavar="M",
                   help="planar depth in metres for background froxels (with --include-background; points only)")
    p.add_argument("--classify", action="store_true",
                   help="classify first and write the class property (points; 3dgs classifies whenever "
                        "--sh-degree auto meets an unclassified field)")
    add_overwrite_option(p, "an existing .ply output")
    add_classify_options(p)
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..classification import classify
    from ..io.ply import export_ply

    gaussians = args.format == "3dgs"
    if gaussians and args.ascii:
        raise CLIError("--ascii: the 3DGS layout is binary little-endian only (drop --ascii or use --format points)")
    if gaussians and args.background_depth is not None:
        raise CLIError("--background-depth is for --format points; 3dgs places background froxels at twice the "
                       "farthest finite depth (--include-background)")
    if not gaussians and args.sh_degree != "auto":
        raise CLIError("--sh-degree is for --format 3dgs")
    out = Outputs([args.input], overwrite=args.overwrite).file(
        output_option(args.output), args.output or Path(args.input).with_suffix(".ply"), (".ply",))
    field, _ = load_field_input(ctx, args.input)
    classify_now = args.classify or (gaussians and args.sh_degree == "auto" and field.classes is None)
    result = None
    if classify_now:
        if field.reduction is not None and field.classes is None:
            raise CLIError(f"{args.input}: a reduced field without classes cannot be classified")
        if field.reduction is None:
            with ctx.stage("classify", f"classifying ({args.method})"):
                result = classify(field, assign=True, **classify_kwargs(args))
    if gaussians:
        return _write_3dgs(ctx, args, field, out, result)
    with ctx.stage("ply", f"writing {out}"):
        vertices = export_ply(out, field, binary=not args.ascii, include_background=args.include_background,
                              background_depth=args.background_depth)
    return {"output": str(out), "format": "points", "vertices": vertices, "froxels": field.num_froxels,
            "classes": field.classes is not None}


def _write_3dgs(ctx: Context, args, field, out: Path, classification=None) -> dict[str, Any]:
    import numpy as np

    from ..gaussians import froxels_to_gaussians, write_3dgs_ply

    degree = None if args.sh_degree == "auto" else int(args.sh_degree)
    with ctx.stage("gaussians", f"fitting SH ({'by class' if degree is None else f'degree {degree}'}) to "
                                f"{field.num_froxels:,} froxels"):
        # classification: this run's, so that --method model's chosen degree per froxel is the one exported
        scene = froxels_to_gaussians(field, classification=classification if degree is None else None,
                                     degree=degree, include_background=args.include_background)
    if not len(scene):
        raise CLIError(f"{args.input}: no froxel at a finite depth to export (try --include-background)")
    with ctx.stage("ply", f"writing {out}"):
        size = write_3dgs_ply(out, scene)
    return {"output": str(out), "format": "3dgs", "vertices": len(scene), "froxels": field.num_froxels,
            "sh_degree": scene.degree, "sh_degree_choice": args.sh_degree, "bytes": size,
            "degree_histogram": np.bincount(scene.froxel_degree, minlength=4).tolist(),
            "classes": field.classes is not None}
