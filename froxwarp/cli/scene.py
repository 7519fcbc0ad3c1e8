"""``froxwarp scene``: render the classroom scene to a light field (.lightfield, EXR or HCI folder)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..cameras import TRIGGER_PATTERNS
from ..demo import DEMO_SIZE
from ..summary import dump_json, lightfield_summary
from .context import Context, scene_rendering
from .options import add_command, add_scene_options, positive_float, positive_int


def add_parser(subparsers):
    p = add_command(subparsers, "scene", "render the classroom scene to a light field",
                    "Render the pyrender classroom (lambertian walls, glossy desks, metal, glints, windows) for a "
                    "planar camera array and write the light field: colour uint8 and planar depth in metres (inf = "
                    "background).")
    p.add_argument("-o", "--output", default="classroom.lightfield",
                   help="output: a .lightfield file, or a folder for --format exr/hci")
    p.add_argument("--format", choices=("auto", "lightfield", "exr", "hci"), default="auto",
                   help="auto: .lightfield suffix -> froxwarp store file, otherwise an EXR folder "
                        "(frame0000_cam000.exr ...); hci: HCI benchmark folder (one frame)")
    add_scene_options(p, defaults=DEMO_SIZE)
    g = p.add_argument_group("light-field video (5D)")
    g.add_argument("--frames", type=positive_int, default=1, help="frames of the animated classroom (1 = still)")
    g.add_argument("--frame-rate", type=positive_float, default=24.0, help="frames per second")
    g.add_argument("--trigger", "--subframes", dest="trigger", choices=("none",) + TRIGGER_PATTERNS,
                   default="sync", help="trigger pattern: sync (none) = every camera at once; columns: camera column "
                                        "j triggers at j/cols of a frame (the paper's sub-framing); rows; checkerboard")
    p.add_argument("--compress", action="store_true", help="deflate the .lightfield members (smaller, slower)")
    p.add_argument("--overwrite", action="store_true", help="replace views already in an EXR output folder")
    p.add_argument("--cameras-out", metavar="JSON", help="also write the camera array as JSON (for --cameras)")
    p.add_argument("--materials-out", metavar="NPZ", help="also write per-pixel material ids and kinds (.npz)")
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io import write_exr_lightfield, write_hci
    from ..io.store import save_lightfield

    out = Path(args.output)
    fmt = args.format
    if fmt == "auto":
        fmt = "lightfield" if out.suffix == ".lightfield" else "exr"
    if fmt == "lightfield" and out.suffix != ".lightfield":
        ctx.log(f"note: {out} has no .lightfield suffix")
    common = dict(rows=args.rows, cols=args.cols, width=args.width, height=args.height, spacing=args.spacing,
                  hfov_deg=args.hfov, seed=args.seed, noise_sigma=args.noise, supersample=args.supersample,
                  cache=not args.no_cache, progress=ctx.show_progress)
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
            out.parent.mkdir(parents=True, exist_ok=True)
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
