"""``froxwarp cluster``: a light-field video on a Dask cluster into a Zarr v3 store, and reading the store back.

::

    froxwarp cluster run capture.lightfield -o capture.zarr --window 8            # LocalCluster, one worker per core
    froxwarp cluster run capture/ -o capture.zarr --scheduler tcp://head:8786      # join a running cluster
    froxwarp cluster info capture.zarr [--window 000008-000015]                    # windows done / one window
    froxwarp cluster render capture.zarr --times 0:47:0.5 -o frames/               # frames at any times

The work is :func:`froxwarp.distributed.run_video` and :mod:`froxwarp.io.zarr_store`; running ``run`` again on
an interrupted store resumes it (only missing windows run).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .context import CLIError, Context, resolve_cli_device
from .options import add_classify_options, add_command, classify_kwargs, frame_span, positive_int, time_range, vector3
from .outputs import Outputs, add_overwrite_option


def add_parser(subparsers):
    from ..reduction import MODES
    from .options import HelpFormatter

    top = subparsers.add_parser("cluster", help="light-field video on a Dask cluster -> Zarr v3 store; inspect, render",
                                description="Process a long light-field video on a Dask cluster, one task per window, "
                                            "into a chunked Zarr v3 store (run), describe the store or one window "
                                            "(info), render frames from it (render).", formatter_class=HelpFormatter)
    actions = top.add_subparsers(dest="action", metavar="ACTION", required=True)

    p = add_command(actions, "run", "process a video on a cluster into STORE.zarr (resumes an interrupted store)",
                    "One Dask task per window (froxelize, classify, static/changing points, 5D reduction on the "
                    "worker's device), written by the workers into a Zarr v3 store: a group per window, chunked arrays, "
                    "a manifest. A worker that dies has its window run again elsewhere; running the same command on "
                    "an interrupted store runs only the windows it lacks. Without --scheduler froxwarp starts and "
                    "stops a local cluster (CPU: one worker process per core; CUDA: one per GPU).")
    p.add_argument("input", help="light-field video: .lightfield file, EXR folder or capture folder (the workers "
                                 "read it: with --scheduler it must be at the same path on every worker)")
    p.add_argument("-o", "--output", required=True, metavar="STORE", help="the store folder (e.g. video.zarr)")
    p.add_argument("--window", type=positive_int, default=8, help="frames per window")
    p.add_argument("--step", type=positive_int, default=None,
                   help="frames between window starts (default: --window, abutting; smaller: overlapping)")
    p.add_argument("--frames", type=frame_span, default=None, metavar="FIRST:LAST",
                   help="only these recording frames (LAST included)")
    p.add_argument("--mode", choices=MODES, default="median-lambertian", help="the 4D reduction inside the 5D one")
    p.add_argument("--cameras", default=None, metavar="JSON", help="camera-array JSON for a folder of foreign EXR views")
    g = p.add_argument_group("cluster")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="join this running Dask scheduler (tcp://host:8786) instead of starting a local cluster")
    g.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core, or one per GPU)")
    g.add_argument("--retries", type=int, default=2, metavar="N", help="reruns of a window whose task failed")
    g.add_argument("--overwrite", action="store_true",
                   help="replace a store made with other settings (a store with the same settings is resumed)")
    g.add_argument("--no-compress", action="store_true", help="store the arrays uncompressed (default: Zstandard)")
    add_classify_options(p)
    p.set_defaults(method="aware")

    p = add_command(actions, "info", "describe a store: settings, windows done and missing; or one window",
                    "Print a store's manifest (cameras, windows planned, done, missing, bytes) or, with --window, one "
                    "window's field (froxels, rays, classes, timings).")
    p.add_argument("store", help="a store written by 'froxwarp cluster run'")
    p.add_argument("--window", default=None, metavar="W", help="a window: its name (FIRST-LAST) or index among those done")

    p = add_command(actions, "render", "render frames at any times from a store (windows loaded on demand)",
                    "Render times (recording frames) from the store's windows, loading only the windows they need, "
                    "into PNGs.")
    p.add_argument("store", help="a store written by 'froxwarp cluster run'")
    p.add_argument("--times", type=time_range, required=True, metavar="START:STOP[:STEP]",
                   help="times to render (recording frames, STOP included)")
    p.add_argument("-o", "--output", required=True, metavar="FOLDER", help="output folder of t00000.png, ...")
    add_overwrite_option(p, "earlier frames t*.png in the folder")
    p.add_argument("--view", type=int, default=None, help="original view rendered (default: nearest the centre)")
    p.add_argument("--position", type=vector3, metavar="X,Y,Z",
                   help="render a novel view at this position (metres, looking along +z) instead")
    return top


def run(ctx: Context, args) -> dict[str, Any]:
    return {"run": _run, "info": _info, "render": _render}[args.action](ctx, args)


def _device_option(ctx: Context, args) -> str | None:
    """``--device`` for the workers: None (auto), ``cpu``, ``cuda``, ``cuda:N``; checked here for a local cluster."""
    name = (args.device or "auto").strip().lower()
    if args.scheduler is None:
        resolve_cli_device(name)  # DeviceUnavailable / CLIError before any work
    elif name != "cpu" and name != "auto" and not name.startswith("cuda"):
        raise CLIError(f"--device {name!r}: expected auto, cpu, cuda or cuda:N")
    return None if name == "auto" else name


def _run(ctx: Context, args) -> dict[str, Any]:
    from ..distributed import run_video

    source = Path(args.input)
    Outputs([source, args.cameras], overwrite=args.overwrite)  # the inputs exist
    out = Path(args.output)  # a store is resumed, or replaced with --overwrite (froxwarp.io.zarr_store.create_store)
    if out.resolve() == source.resolve() or source.resolve() in out.resolve().parents:
        raise CLIError(f"-o {out}: is the input {source} or inside it; froxwarp never writes over its input, "
                       "choose another output name")
    if args.step is not None and args.step > args.window:
        raise CLIError(f"--step {args.step} > --window {args.window} would skip frames")
    if args.retries < 0:
        raise CLIError(f"--retries {args.retries}: must be >= 0")
    device = _device_option(ctx, args)
    state: dict[str, Any] = {}

    def on_plan(planned, todo):
        if len(todo) < len(planned):
            ctx.log(f"resuming {out}: {len(planned) - len(todo)} of {len(planned)} window(s) done")
        state["bar"] = ctx.progress(None, desc="windows", total=len(todo), unit="window")

    def on_window(done):
        state["bar"].update(1)

    where = f"scheduler {args.scheduler}" if args.scheduler else "a local cluster"
    with ctx.stage("cluster", f"{source} -> {out} on {where}"):
        try:
            result = run_video(source, out, window=args.window, step=args.step, frames=args.frames,
                               scheduler=args.scheduler, workers=args.workers, device=device,
                               classify_options=classify_kwargs(args), mode=args.mode,
                               source_options={"cameras": args.cameras} if args.cameras else None,
                               overwrite=args.overwrite, retries=args.retries, compress=not args.no_compress,
                               on_plan=on_plan, on_window=on_window)
        except FileExistsError as exc:
            raise CLIError(str(exc).replace("overwrite (--overwrite)", "--overwrite")) from None
        finally:
            if "bar" in state:
                state["bar"].close()
    summary = result.summary()
    if not ctx.json:
        s = summary
        more = f", {s['skipped']} done before" if s["skipped"] else ""
        speed = f", {s['frames_per_second']:.2f} frames/s on {s['workers']} worker(s)" if s["ran"] else ""
        print(f"wrote {out}: {s['windows']} window(s), {s['ran']} run{more}{speed}", file=ctx.stdout)
    return {"output": str(out), **summary}


def _open(path: str):
    from ..io.zarr_store import open_store

    return open_store(path)


def _info(ctx: Context, args) -> dict[str, Any]:
    store = _open(args.store)
    if args.window is None:
        result = {"kind": "video store", **store.summary()}
        if not ctx.json:
            s = result
            cams = s["cameras"]
            print(f"{store!r}\n  source {s['source']}, {s['num_frames']} frame(s) at {s['frame_rate']} fps, "
                  f"{cams['rows']}x{cams['cols']} cameras of {cams['width']}x{cams['height']} px\n"
                  f"  windows of {s['settings']['window']} every {s['settings']['step']} frame(s), mode "
                  f"{s['settings']['mode']}; done {len(s['done'])}, missing {len(s['missing'])}"
                  f"{' (' + ', '.join(s['missing'][:4]) + (' ...' if len(s['missing']) > 4 else '') + ')' if s['missing'] else ''}"
                  f"; {s['bytes']:,} bytes", file=ctx.stdout)
        return result
    from ..io.zarr_store import window_name
    from ..summary import field_summary

    window = int(args.window) if args.window.lstrip("-").isdigit() else args.window
    frames = store.resolve(window)
    field = store.load(frames, device="cpu")
    report = store.attributes(frames)["report"]
    if not ctx.json:
        print(f"window {window_name(frames)}: {field!r}\n  rays {report.get('rays', 0):,} -> 4D "
              f"{report.get('rays_4d', 0):,} -> 5D {report.get('rays_5d', 0):,}; points {report.get('points')}",
              file=ctx.stdout)
    return {"kind": "video store window", "store": str(store.path), "window": window_name(frames),
            "field": field_summary(field), "report": report}


def _render(ctx: Context, args) -> dict[str, Any]:
    from .video import render_times

    store = _open(args.store)
    player = store.video(device=ctx.device)
    start, stop, step = args.times
    span = player.frames
    if start < span.start or stop >= span.stop:
        raise CLIError(f"--times {start:g}:{stop:g}: the store's windows hold times {span.start} to < {span.stop}")
    cams = store.cameras
    if args.view is not None and not 0 <= args.view < len(cams):
        raise CLIError(f"--view {args.view}: the cameras are 0..{len(cams) - 1}")
    outputs = Outputs([store.path], overwrite=args.overwrite)
    folder = outputs.create(outputs.folder("-o", args.output, writes=("t*.png",), describe="a folder of frames"))
    images = render_times(ctx, player, cams, args.times, folder, view=args.view, position=args.position,
                          source=str(store.path))
    if not ctx.json:
        print(f"wrote {len(images)} frame(s) to {folder}", file=ctx.stdout)
    return {"output": str(folder), "frames": images}
