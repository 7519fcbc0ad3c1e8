"""``froxwarp froxelize``: light field → ``.froxel`` (optionally a PLY of the froxels)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..summary import field_summary, lightfield_summary
from .context import Context
from .inputs import depth_summary, froxelize_with_progress, read_lightfield, with_depth
from .options import add_command, add_depth_options, add_grid_options, depth_options, frame_span, positive_float
from .outputs import Outputs, add_overwrite_option, output_option


def add_parser(subparsers):
    p = add_command(subparsers, "froxelize", "light field -> froxel field (.froxel)",
                    "Transform a light field into its froxel-centred representation and save it as a .froxel file. "
                    "Inputs: a .lightfield file, a froxwarp EXR folder (frame*_cam*.exr), an HCI benchmark folder, a "
                    "capture folder (EXR views + cameras.json sidecar, docs/CAPTURE_FORMAT.md: what the Blender "
                    "capture script writes; or PNG/JPEG views, colour only), or foreign EXR views (Blender renders, "
                    "NeRF colour + planar depth in metres) with --exr-folder and --cameras. An input without depth "
                    "(a real capture: colour only) needs --depth estimate.")
    p.add_argument("input", nargs="?",
                   help="light field: .lightfield file, EXR folder, HCI folder, or capture folder / its cameras.json")
    p.add_argument("-o", "--output", help="output .froxel file (default: next to the input, suffix .froxel)")
    g = p.add_argument_group("foreign EXR views (depth maps produced elsewhere, e.g. by a NeRF)")
    g.add_argument("--exr-folder", metavar="DIR",
                   help="one .exr per camera (sorted by name, numbers as numbers: camera k = row*cols + col), or "
                        "one subfolder per frame of them; channels R,G,B (linear 0-1) and planar depth Z / "
                        "Depth.Z / Depth.V in metres")
    g.add_argument("--cameras", metavar="JSON",
                   help="camera array JSON: {rows, cols, width, height, spacing (m), fx (px) or hfov_deg, "
                        "[fy, cx, cy, positions, trigger_offsets]} or the output of scene --cameras-out")
    g.add_argument("--depth-channel", help="name of the planar-depth channel (default: found automatically)")
    g.add_argument("--background-depth", type=positive_float, default=None, metavar="M",
                   help="depths at or beyond M metres are background (inf); default 1e9 (Blender's 1e10)")
    g.add_argument("--frame-rate", type=positive_float, default=None, help="frames per second of a video input")
    p.add_argument("--frames", type=frame_span, default=None, metavar="FIRST:LAST",
                   help="a video's recording frames FIRST..LAST only (read alone; the field keeps their times)")
    add_depth_options(p)
    add_grid_options(p)
    p.add_argument("--ply", metavar="PATH", help="also export the froxels as a PLY point cloud")
    p.add_argument("--compress", action="store_true", help="deflate the .froxel members (smaller, slower)")
    add_overwrite_option(p, "an existing .froxel (and --ply) output")
    return p


def _default_output(args) -> Path:
    """``<input>.froxel`` next to the input (a folder ``views/`` gives ``views.froxel`` beside it)."""
    if args.input:
        src = Path(args.input)
        return src.with_suffix(".froxel") if src.is_file() else src.parent / f"{src.name}.froxel"
    folder = Path(args.exr_folder).resolve()
    return folder.parent / f"{folder.name}.froxel"


def check_outputs(args) -> tuple[Path, str | None]:
    """The .froxel output and the --ply path, checked against the inputs and the file system."""
    outputs = Outputs([args.input, args.exr_folder, args.cameras], overwrite=args.overwrite)
    out = outputs.file(output_option(args.output), args.output or _default_output(args), (".froxel",))
    if args.ply:
        outputs.file("--ply", args.ply, (".ply",))
    return out, args.ply


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io.ply import export_ply
    from ..io.store import save_field

    depth_options(args)  # a bad --depth-views is heard before the input is read
    with ctx.stage("load", "reading the light field"):
        lf = read_lightfield(args.input, exr_folder=args.exr_folder, cameras=args.cameras, frame_rate=args.frame_rate,
                             frames=args.frames,
                             depth_channel=args.depth_channel, background_depth=args.background_depth)
    out, _ = check_outputs(args)  # after reading (an unreadable input is the first thing to hear), before the work
    lf, est = with_depth(ctx, lf, args, args.input or args.exr_folder, command="froxelize")
    if lf.num_invalid_rays:
        what = "the estimate left unreliable (NaN)" if est is not None else "have invalid depth (NaN or <= 0)"
        ctx.log(f"{lf.num_invalid_rays:,} of {lf.num_rays:,} rays {what} and are not binned")
    field = froxelize_with_progress(ctx, lf, args)
    with ctx.stage("write", f"writing {out}"):
        save_field(out, field, compress=args.compress)
    result = {"output": str(out), "lightfield": lightfield_summary(lf), "field": field_summary(field),
              "depth": {"source": "given"} if est is None else depth_summary(est)}
    if args.ply:
        with ctx.stage("ply", f"writing {args.ply}"):
            result["ply"] = {"path": args.ply, "vertices": export_ply(args.ply, field)}
    return result
