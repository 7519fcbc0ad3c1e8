"""``froxwarp scene``: render the classroom scene to a light field (.lightfield, EXR or HCI folder)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..cameras import TRIGGER_PATTERNS
from ..demo import DEMO_SIZE
from ..summary import dump_json, lightfield_summary
from .context import CLIError, Context, check_memory, scene_rendering
from .options import add_command, add_scene_options, positive_float, positive_int
from .outputs import Outputs, add_overwrite_option

#: Bytes per pixel and view the scene keeps (colour uint8 × 3, depth float32, material id uint16), and per
#: supersampled pixel of the one view being rendered (OpenGL read-back, segmentation, reduction).
_BYTES_PER_PIXEL, _BYTES_PER_RENDER_PIXEL = 9, 24


def add_parser(subparsers):
    p = add_command(subparsers, "scene", "render the classroom scene to a light field",
                    "Render the pyrender classroom (lambertian walls, glossy desks, metal, glints, windows) for a "
                    "planar camera array and write the light field: colour uint8 and planar depth in metres (inf = "
                    "background).")
    p.add_argument("-o", "--output", default="classroom.lightfield",
                   help="output: a .lightfield file, or a folder (no suffix) for --format exr/hci")
    p.add_argument("--format", choices=("auto", "lightfield", "exr", "hci"), default="auto",
                   help="auto: .lightfield suffix -> froxwarp store file, no suffix -> an EXR folder "
                        "(frame0000_cam000.exr ...), any other suffix is an error; hci: HCI benchmark folder (one "
                        "frame)")
    add_scene_options(p, defaults=DEMO_SIZE)
    g = p.add_argument_group("light-field video (5D)")
    g.add_argument("--frames", type=positive_int, default=1, help="frames of the animated classroom (1 = still)")
    g.add_argument("--frame-rate", type=positive_float, default=24.0, help="frames per second")
    g.add_argument("--trigger", "--subframes", dest="trigger", choices=("none",) + TRIGGER_PATTERNS,
                   default="sync", help="trigger pattern: sync (none) = every camera at once; columns: camera column "
                                        "j triggers at j/cols of a frame (the paper's sub-framing); rows; checkerboard")
    p.add_argument("--compress", action="store_true", help="deflate the .lightfield members (smaller, slower)")
    add_overwrite_option(p, "an existing output (.lightfield file, the views of an EXR or HCI folder, --cameras-out, "
                            "--materials-out)")
    p.add_argument("--cameras-out", metavar="JSON", help="also write the camera array as JSON (for --cameras)")
    p.add_argument("--materials-out", metavar="NPZ", help="also write per-pixel material ids and kinds (.npz)")
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io import write_exr_lightfield, write_hci
    from ..io.store import save_lightfield

    out, fmt = _check_outputs(args)
    _check_size(ctx, args)
    common = dict(rows=args.rows, cols=args.cols, width=args.width, height=args.height, spacing=args.spacing,
                  hfov_deg=args.hfov, seed=args.seed, noise_sigma=args.noise, supersample=args.supersample,
                  cache=not args.no_cache, progress=ctx.show_bars)
    with ctx.stage("scene", f"rendering the classroom ({args.rows}x{args.cols} cameras, {args.width}x{args.height} px"
                            f"{', %d frames' % args.frames if args.frames > 1 else ''})"):
        with scene_rendering():
            from .. import scenes

            trigger = "sync" if args.trigger == "none" else args.trigger
            if args.frames > 1 or trigger != "sync":
                sr = scenes.render_classroom_video(frames=args.frames, frame_rate=args.frame_rate,
                                                   trigger_offsets=None if trigger == "sync" else trigger, **common)
            else:
                sr = scenes.render_classroom(**common)
    lf = sr.lightfield
    with ctx.stage("write", f"writing {out} ({fmt})"):
        if fmt == "lightfield":
            save_lightfield(out, lf, compress=args.compress)
        elif fmt == "exr":
            write_exr_lightfield(out, lf, overwrite=args.overwrite)
        else:
            write_hci(out, lf)
    if args.cameras_out:
        Path(args.cameras_out).write_text(dump_json(lf.cameras.to_dict(), indent=1) + "\n")
    if args.materials_out:
        np.savez_compressed(args.materials_out, material_ids=sr.material_ids,
                            material_names=np.array([sr.materials[i].name for i in sorted(sr.materials)]),
                            material_kinds=np.array([sr.materials[i].kind for i in sorted(sr.materials)]),
                            material_index=np.array(sorted(sr.materials)))
    return {"output": str(out), "format": fmt, "cached": sr.cached, "lightfield": lightfield_summary(lf),
            "cameras_out": args.cameras_out, "materials_out": args.materials_out}


def _check_outputs(args) -> tuple[Path, str]:
    """(output path, format) once every output passed :class:`~froxwarp.cli.outputs.Outputs`' checks."""
    outputs = Outputs([], overwrite=args.overwrite)
    out, fmt = Path(args.output), args.format
    if fmt == "auto":
        if out.suffix.lower() == ".lightfield":
            fmt = "lightfield"
        elif out.suffix and not out.is_dir():
            raise CLIError(f"-o {out}: unknown suffix {out.suffix!r}; write a .lightfield file, or a folder name "
                           "without a suffix (EXR views; --format hci for an HCI folder)")
        else:
            fmt = "exr"
    if fmt == "lightfield":
        outputs.file("-o", out, (".lightfield",))
    elif fmt == "exr":
        outputs.folder("-o", out, writes=("frame*_cam*.exr",), describe="an EXR folder")
    else:
        if args.frames > 1 or args.trigger not in ("sync", "none"):
            raise CLIError("--format hci holds one still frame; drop --frames/--trigger or use --format exr")
        outputs.folder("-o", out, writes=("parameters.cfg", "input_Cam*.png", "gt_*.pfm"), describe="an HCI folder")
    if args.cameras_out:
        outputs.file("--cameras-out", args.cameras_out, (".json",))
    if args.materials_out:
        outputs.file("--materials-out", args.materials_out, (".npz",))
    return out, fmt


def _check_size(ctx: Context, args) -> None:
    """Refuse, before rendering, a scene this machine's memory cannot hold."""
    views = args.rows * args.cols * args.frames
    pixels = args.width * args.height
    need = views * pixels * _BYTES_PER_PIXEL + pixels * args.supersample ** 2 * _BYTES_PER_RENDER_PIXEL
    check_memory(need, f"the light field ({views} views of {args.width}x{args.height} px)",
                 "use a smaller --width/--height (or fewer --rows/--cols/--frames, a lower --supersample)")
