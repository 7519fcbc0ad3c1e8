"""``froxwarp video``: a light-field video streamed in windows → 5D-reduced ``.froxel`` windows + video.json,
and optionally frames rendered at any times (:mod:`froxwarp.video`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..summary import dump_json
from .context import CLIError, Context
from .inputs import require_input_depth
from .options import (add_classify_options, add_command, add_depth_options, classify_kwargs, depth_options,
                      frame_span, positive_int, time_range, vector3)
from .outputs import Outputs, add_overwrite_option

#: The manifest of an output folder.
MANIFEST = "video.json"


def add_parser(subparsers):
    from ..reduction import MODES

    p = add_command(subparsers, "video", "light-field video -> 5D-reduced windows (.froxel) + video.json",
                    "Stream a light-field video (a .lightfield file, a froxwarp EXR folder, a capture folder such as "
                    "a Blender EXR sequence with cameras.json) in windows of --window frames: froxelize, classify, "
                    "static/changing per scene point, 5D reduction (static points stored once per window). Only one "
                    "window is in memory at a time. Writes one .froxel per window and video.json (per-window rays, "
                    "classes and timings) into the output folder; --render-times renders frames from them. A video "
                    "without depth (PNG/JPEG views + cameras.json) needs --depth estimate: each window's depth is "
                    "estimated frame by frame, the window before's last frame as its prior.")
    p.add_argument("input", help="light-field video: .lightfield file, EXR folder or capture folder")
    p.add_argument("-o", "--output", required=True, help="output folder (created; must be new or empty unless "
                                                         "--overwrite)")
    p.add_argument("--window", type=positive_int, default=8, help="frames per window")
    p.add_argument("--step", type=positive_int, default=None,
                   help="frames between window starts (default: --window, abutting; smaller: overlapping)")
    p.add_argument("--frames", type=frame_span, default=None, metavar="FIRST:LAST",
                   help="only these recording frames (LAST included)")
    p.add_argument("--mode", choices=MODES, default="median-lambertian", help="the 4D reduction inside the 5D one")
    add_overwrite_option(p, "an earlier video output in the folder (its windows, video.json, frames)")
    add_depth_options(p)
    add_classify_options(p)
    p.set_defaults(method="aware")
    g = p.add_argument_group("rendering frames from the windows")
    g.add_argument("--render-times", type=time_range, metavar="START:STOP[:STEP]",
                   help="render these times (recording frames, STOP included) into OUTPUT/frames/")
    g.add_argument("--render-view", type=int, default=None, help="original view rendered (default: nearest the centre)")
    g.add_argument("--render-position", type=vector3, metavar="X,Y,Z",
                   help="render a novel view at this position (metres, looking along +z) instead")
    return p


def _output_folder(args, source: Path) -> Path:
    """The checked output folder (:class:`~froxwarp.cli.outputs.Outputs`; not an input, no earlier video output
    replaced without --overwrite, not inside the input), emptied of an earlier run's windows when replacing."""
    outputs = Outputs([source], overwrite=args.overwrite)
    out = outputs.folder("-o", args.output, writes=(MANIFEST, "window_*.froxel", "frames/t*.png"),
                         describe="a folder of video windows")
    if source.resolve() in out.resolve().parents:
        raise CLIError(f"-o {out}: is inside the input {source}; choose another folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
        raise CLIError(f"-o {out}: is a non-empty folder without {MANIFEST}; choose a new or empty folder")
    for old in [*out.glob("window_*.froxel"), *(out / "frames").glob("t*.png")]:  # --overwrite was given
        old.unlink()
    return outputs.create(out)


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io.store import save_field
    from ..video import WindowedVideo, open_video, stream, window_ranges

    source_path = Path(args.input)
    if not source_path.exists():
        raise CLIError(f"{source_path}: no such file or folder")
    if args.step is not None and args.step > args.window:
        raise CLIError(f"--step {args.step} > --window {args.window} would skip frames")
    estimate = depth_options(args)
    with ctx.stage("open", f"opening {source_path}"):
        source = open_video(source_path)
        if estimate is None:  # --depth given: a video without depth is heard of before any work
            first = 0 if args.frames is None else min(args.frames.start, source.num_frames - 1)
            require_input_depth(source.read(range(first, first + 1)), source_path, command="video")
    if args.frames is not None and args.frames.stop > source.num_frames:
        raise CLIError(f"--frames {args.frames.start}:{args.frames.stop - 1}: the video has frames "
                       f"0..{source.num_frames - 1}")
    planned = window_ranges(source.num_frames, window=args.window, step=args.step, frames=args.frames)
    if args.render_times is not None:  # checked before any work
        start, stop, _ = args.render_times
        if start < planned[0].start or stop >= planned[-1].stop:
            raise CLIError(f"--render-times {start:g}:{stop:g}: the windows hold times {planned[0].start} to "
                           f"< {planned[-1].stop}")
        if args.render_view is not None and not 0 <= args.render_view < len(source.cameras):
            raise CLIError(f"--render-view {args.render_view}: the cameras are 0..{len(source.cameras) - 1}")
    out = _output_folder(args, source_path)
    windows, fields = [], []
    with ctx.stage("stream", f"{len(planned)} window(s) of {min(args.window, len(planned[0]))} frames on {ctx.device}"):
        results = stream(source, window=args.window, step=args.step, frames=args.frames, device=ctx.device,
                         classify_options=classify_kwargs(args), mode=args.mode,
                         depth="given" if estimate is None else "estimate", depth_options=estimate)
        for result in ctx.progress(results, desc="windows", total=len(planned), unit="window"):
            name = f"window_{result.frames.start:06d}-{result.frames.stop - 1:06d}.froxel"
            save_field(out / name, result.reduced)
            windows.append({"file": name, **result.report})
            for warning in result.report["depth"].get("warnings", []):
                ctx.log(f"warning: depth estimate of frames {result.frames.start}..{result.frames.stop - 1}: {warning}")
            if args.render_times is not None:
                fields.append(result.reduced)
    totals = {k: sum(w[k] for w in windows) for k in ("rays", "rays_4d", "rays_5d")}
    manifest = {"format": "froxwarp.video-windows", "version": 1, "source": str(source_path),
                "frames": [planned[0].start, planned[-1].stop - 1], "window": args.window,
                "step": args.step or args.window, "mode": args.mode, "classify": args.method, "depth": args.depth,
                **totals, "windows": windows}
    (out / MANIFEST).write_text(dump_json(manifest, indent=1) + "\n")
    result: dict[str, Any] = {"output": str(out), "manifest": str(out / MANIFEST), "windows": len(windows),
                              "depth": args.depth, **totals}
    if args.render_times is not None:
        result["frames"] = _render(ctx, args, WindowedVideo(fields), out / "frames")
    if not ctx.json:
        print(f"{len(windows)} window(s) -> {out}: {totals['rays']:,} rays, {totals['rays_4d']:,} after the 4D "
              f"reduction, {totals['rays_5d']:,} after the 5D one", file=ctx.stdout)
    return result


def _render(ctx: Context, args, player, folder: Path) -> list[dict[str, Any]]:
    folder.mkdir(exist_ok=True)
    return render_times(ctx, player, player.fields[0].cameras, args.render_times, folder, view=args.render_view,
                        position=args.render_position)


def render_times(ctx: Context, player, cams, times: tuple[float, float, float], folder: Path, *,
                 view: int | None, position, source: str | None = None) -> list[dict[str, Any]]:
    """Render ``player`` (anything with ``render(camera, time=...)``: a WindowedVideo, a store's video) at the
    times ``start:stop:step`` (frames) from capture camera ``view`` (default: the central one) or the reference
    camera moved to ``position`` (metres), one ``t00000.png`` … into the existing ``folder``; returns a record per
    frame (time, PNG path, coverage)."""
    import math

    import numpy as np

    from ..evaluate import central_camera
    from ..io.images import save_png

    start, stop, step = times
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if position is not None:
        camera = cams.reference.with_(position=np.asarray(position, dtype=np.float64))
    else:
        camera = cams[central_camera(cams) if view is None else view]
    out = []
    with ctx.stage("render", f"rendering {count} time(s)" + (f" from {source}" if source else "")):
        for i in ctx.progress(range(count), desc="render", total=count, unit="frame"):
            t = start + i * step
            image = player.render(camera, time=t)
            path = folder / f"t{i:05d}.png"
            save_png(path, image.color)
            out.append({"time": t, "png": str(path), "coverage": image.coverage})
    return out
