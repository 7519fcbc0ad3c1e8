"""``froxwarp render``: original views, novel poses or times of a light-field video → PNG (+ EXR)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..raster import RasterOptions
from ..rendering import MODES
from ..summary import dump_json, field_summary
from .context import CLIError, Context, check_memory
from .inputs import load_field_input
from .options import add_command, camera_list, non_negative_float, positive_float, size, time_range, vector3
from .outputs import Outputs, add_overwrite_option, output_option

#: Bytes per target pixel a render allocates on its device (z-buffer 8, soft-blend accumulator 32, colour,
#: depth and mask 17, hole filling 17 more) and on the host (numpy copies, 8-bit PNG, EXR channels).
_DEVICE_BYTES_PER_PIXEL, _HOST_BYTES_PER_PIXEL = 74, 40


def add_parser(subparsers):
    p = add_command(subparsers, "render", "render original views, novel poses or times -> PNG (+EXR)",
                    "Render views of a froxel field by splatting. Original views: --view K, a comma list or all. "
                    "Novel views: --position X,Y,Z in metres (array frame: x right, y down, z forward; the array is "
                    "the plane z = 0 centred at the origin), optionally --look-at and --up; intrinsics default to "
                    "the reference camera's. Light-field video: --time T (frames) or a sequence --times "
                    "START:STOP:STEP.")
    p.add_argument("input", help=".froxel file (full or reduced), or a light field")
    p.add_argument("-o", "--output", help="PNG file for one view (default render.png), folder for several: --view "
                                          "all, a comma list, or --times (default renders/)")
    p.add_argument("--view", help="original view(s): camera index k = row*cols + col, a comma list, or 'all' "
                                  "(default: the camera nearest the array centre)")
    g = p.add_argument_group("novel view")
    g.add_argument("--position", type=vector3, metavar="X,Y,Z", help="camera centre in metres")
    g.add_argument("--look-at", type=vector3, metavar="X,Y,Z", help="point to look at (default: along +z)")
    g.add_argument("--up", type=vector3, default="0,-1,0", metavar="X,Y,Z",
                   help="world up direction (y is down, so up is -y)")
    g.add_argument("--size", type=size, metavar="WxH", help="image size in pixels (default: the capture size)")
    g.add_argument("--fx", type=positive_float, help="focal length in pixels (default: reference camera, scaled)")
    g.add_argument("--hfov", type=positive_float, help="horizontal field of view in degrees (instead of --fx)")
    g = p.add_argument_group("time (light-field video)")
    g.add_argument("--time", type=float, help="time in frames (float; sub-frames for sub-framed capture)")
    g.add_argument("--times", type=time_range, metavar="START:STOP[:STEP]",
                   help="render a sequence of times (frames, STOP inclusive) into the output folder")
    g.add_argument("--frame", type=int, default=None,
                   help="recording frame of the original views (video fields; default: the field's first)")
    g.add_argument("--hold", choices=("latest", "all", "none"), default="latest",
                   help="sub-framed video: latest = the slice of the time first, the other camera groups' last "
                        "captures fill its holes; all = every group's last capture alike; none = that slice only")
    g = p.add_argument_group("splatting")
    g.add_argument("--mode", choices=MODES, default="rays",
                   help="rays: every chosen ray its own splat (quality); froxels: one splat per froxel; points: one "
                        "pixel per froxel, the fastest preview")
    g.add_argument("--blend", type=int, choices=(1, 2, 3, 4), default=4,
                   help="capture cameras blended per froxel (view-dependent colour)")
    g.add_argument("--soft-depth", type=non_negative_float, default=None, metavar="R",
                   help="soft depth test: blend splats within relative depth R of the front (e.g. 0.01)")
    g.add_argument("--fill-holes", action="store_true", help="fill disocclusions from the surrounding background")
    p.add_argument("--exr", action="store_true",
                   help="also write <name>.exr: R,G,B (float, 0-1), Z (planar depth, metres, inf = none), "
                        "A (coverage)")
    add_overwrite_option(p, "existing images (and renders.json) of the output")
    return p


#: ``--hold`` → :meth:`froxwarp.Renderer.render`'s ``hold``.
_HOLD = {"latest": "latest", "all": True, "none": False}


def _several(args) -> bool:
    """Whether the options ask for several images (a folder output), decided before the field is read."""
    return args.times is not None or (args.view is not None and (args.view.strip() == "all" or "," in args.view))


def _check_output(args) -> tuple[Outputs, Path, bool]:
    """(checks, the -o path, whether it is a folder) before any work; the files in a folder are checked
    once the views are known (:meth:`Outputs.files_in`)."""
    outputs = Outputs([args.input], overwrite=args.overwrite)
    option = output_option(args.output)
    if _several(args):
        how = "--times" if args.times is not None else f"--view {args.view}"
        out = outputs.folder(option, args.output or "renders", describe=f"a folder ({how} renders several views)")
        return outputs, out, True
    out = Path(args.output or "render.png")
    if out.suffix or (out.exists() and not out.is_dir()):
        outputs.file(option, out, (".png",))
        if args.exr:
            outputs.file(f"{option} (with --exr)", out.with_suffix(".exr"), (".exr",))
        return outputs, out, False
    return outputs, outputs.folder(option, out, describe="a folder"), True


def _image_names(stems: list[str], args) -> list[str]:
    """The files a folder output will hold."""
    names = [f"{s}.png" for s in stems] + ([f"{s}.exr" for s in stems] if args.exr else [])
    return names + (["renders.json"] if _several(args) else [])


def _check_time(field, args) -> None:
    """--time / --times within the recording frames the field holds: first <= t < first + num_frames (a still
    field: first <= t < first + 1)."""
    first, frames = field.first_frame, field.num_frames
    still = frames == 1 and field.grid.time_subdivisions == 1
    end = first + frames
    what = (f"a still light field (one frame: {first} <= t < {end})" if still
            else f"{frames} frame(s) ({first} <= t < {end})")
    if args.time is not None and not first <= args.time < end:
        raise CLIError(f"--time {args.time:g}: the field is {what}")
    if args.times is not None:
        start, stop, _ = args.times
        if not (first <= start < end and first <= stop < end):
            raise CLIError(f"--times {start:g}:{stop:g}: the field is {what}")


def _check_memory(field, jobs, ctx: Context) -> None:
    """Refuse a target size the device (or host) cannot hold, before the first allocation."""
    pixels = max(cam.width * cam.height for _, cam, _ in jobs)
    size = f"{jobs[0][1].width}x{jobs[0][1].height}" if len(jobs) == 1 else "the largest"
    change = "use a smaller --size (or --device cpu)" if field.device.is_cuda else "use a smaller --size"
    what = f"rendering a {size} px view"
    if field.device.is_cuda:
        check_memory(pixels * _DEVICE_BYTES_PER_PIXEL, what, change, device=field.device)
        check_memory(pixels * _HOST_BYTES_PER_PIXEL, what, change)
    else:
        check_memory(pixels * (_DEVICE_BYTES_PER_PIXEL + _HOST_BYTES_PER_PIXEL), what, change)


def _target_camera(field, args):
    """The novel-view camera: pose from --position/--look-at/--up, intrinsics from the reference camera."""
    from ..cameras import Camera, focal_from_hfov

    ref = field.cameras.reference
    width, height = args.size if args.size else (ref.width, ref.height)
    if args.fx is not None and args.hfov is not None:
        raise CLIError("give --fx or --hfov, not both")
    if args.fx is not None:
        fx = args.fx
    elif args.hfov is not None:
        if not 0 < args.hfov < 180:
            raise CLIError(f"--hfov {args.hfov}: must be in (0, 180) degrees")
        fx = focal_from_hfov(width, args.hfov)
    else:
        fx = ref.fx * (width / ref.width)
    fy = fx * (ref.fy / ref.fx)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    if args.look_at is None:
        return Camera(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy, position=args.position)
    try:
        return Camera.look_at(args.position, args.look_at, up=args.up, width=width, height=height, fx=fx, fy=fy,
                              cx=cx, cy=cy)
    except ValueError as exc:
        raise CLIError(f"--position/--look-at/--up: {exc}") from None


def _original_cameras(field, view: str | None) -> list:
    from ..evaluate import central_camera

    view = view if view is not None else str(central_camera(field.cameras))
    return [(f"view_{k:03d}", field.cameras[k]) for k in camera_list("--view", view, len(field.cameras))]


def _jobs(field, args) -> tuple[str, list[tuple[str, Any, float | None]]]:
    """(kind, [(file stem, camera, time in frames or None)]) of the options."""
    from ..rendering import capture_time

    if args.position is not None:
        if args.view is not None:
            raise CLIError("give --view (an original view) or --position (a novel pose), not both")
        kind, base = "novel", [("novel", _target_camera(field, args))]
    else:
        if args.look_at is not None or args.size or args.fx is not None or args.hfov is not None:
            raise CLIError("--look-at, --size, --fx and --hfov describe a novel view: add --position X,Y,Z")
        kind, base = "original", _original_cameras(field, args.view)
    if args.times is not None and args.time is not None:
        raise CLIError("give --time or --times, not both")
    first, last = field.first_frame, field.first_frame + field.num_frames - 1
    frame = first if args.frame is None else args.frame
    if not first <= frame <= last:
        raise CLIError(f"--frame {args.frame}: the field holds frames {first}..{last}")
    jobs = []
    if args.times is not None:
        start, stop, step = args.times
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if count < 1:
            raise CLIError(f"--times {start}:{stop}:{step} is empty")
        if count > 100000:
            raise CLIError(f"--times {start}:{stop}:{step} gives {count} frames; at most 100000")
        for stem, cam in base:
            jobs += [(f"{stem}_t{i:05d}", cam, start + i * step) for i in range(count)]
    else:
        for stem, cam in base:
            if args.time is not None:
                t = args.time
            elif kind == "original":
                video = field.num_frames > 1 or field.grid.time_subdivisions > 1
                t = capture_time(field, cam.index, frame) if video else None
            else:
                t = float(frame)
            jobs.append((stem, cam, t))
    return kind, jobs


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io.images import save_exr_image, save_png
    from ..rendering import Renderer

    outputs, out, folder = _check_output(args)
    field, _ = load_field_input(ctx, args.input)
    _check_time(field, args)
    kind, jobs = _jobs(field, args)
    _check_memory(field, jobs, ctx)
    single = not _several(args)
    if folder:
        outputs.files_in(output_option(args.output), out, _image_names([stem for stem, _, _ in jobs], args))
        Outputs.create(out)
        if single:
            out = out / f"{jobs[0][0]}.png"
    renderer = Renderer(field)
    images = []
    with ctx.stage("render", f"rendering {len(jobs)} view(s) on {field.device}"):
        for stem, cam, t in ctx.progress(jobs, desc="render", total=len(jobs), unit="view"):
            res = renderer.render(cam, time=t, mode=args.mode, blend=args.blend, soft_depth=args.soft_depth, hold=_HOLD[args.hold],
                                  raster=RasterOptions(fill_holes=args.fill_holes))
            path = out if single else out / f"{stem}.png"
            save_png(path, res.color)
            entry: dict[str, Any] = {"png": str(path), "coverage": res.coverage, "holes": res.num_holes}
            if args.exr:
                entry["exr"] = str(save_exr_image(path.with_suffix(".exr"), res.color, res.depth, res.mask))
            entry.update({"time": t, "camera": cam.index, "position": cam.position.tolist()})
            images.append(entry)
    if not single:
        (out / "renders.json").write_text(dump_json({"images": images}, indent=1) + "\n")
    return {"input": args.input, "kind": kind, "field": field_summary(field), "output": str(out), "images": images,
            "seconds_per_view": ctx.timings["render"] / max(1, len(jobs))}
