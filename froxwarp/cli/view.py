"""``froxwarp view``: an interactive viewer in the browser (:func:`froxwarp.view`, on viser)."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from .context import CLIError, Context
from .options import add_command, non_negative_float, positive_float, positive_int


def add_parser(subparsers):
    from ..reduction import MODES

    p = add_command(subparsers, "view", "interactive viewer in the browser (viser): cameras, froxels, live renders",
                    "Serve an interactive viewer of a froxel field and print its URL (the only line on stdout): the "
                    "capture cameras as frustums, the froxels as a point cloud coloured by mean colour, class, camera "
                    "count or spread, and froxwarp's own render of the browser's camera (a size picked from measured "
                    "render times while it moves, refined when it rests). The panel switches between the full and the "
                    "reduced fields, moves the classification thresholds, toggles classes and scrubs the time of a "
                    "video. Runs until Ctrl-C (or --duration). Needs viser: pip install 'froxwarp[viewer]'.")
    p.add_argument("input", help=".froxel file, light field (.lightfield, EXR, HCI or capture folder), the output "
                                 "folder of 'froxwarp video' (video.json) or of 'froxwarp demo'")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0: reachable from other machines)")
    p.add_argument("--port", type=int, default=8080, help="port (taken: the next free one; 0: any free port)")
    g = p.add_argument_group("what is shown at start (all of it can be changed in the browser)")
    g.add_argument("--field", choices=("full", *MODES), default="full", help="the full field or a reduction")
    g.add_argument("--method", choices=("paper", "robust", "aware", "model"), default=None,
                   help="classification rule (default: paper, or a demo folder's own)")
    g.add_argument("--std-threshold", type=non_negative_float, default=None, metavar="TAU",
                   help="lambertian if sigma <= TAU (8-bit levels; default 2.0)")
    g.add_argument("--z-threshold", type=non_negative_float, default=None, metavar="TAU",
                   help="outlier rays have a z-score > TAU (default 4.0)")
    g.add_argument("--time", type=float, default=None, help="time in frames (videos)")
    g.add_argument("--points", action="store_true", help="draw the froxel point cloud")
    g = p.add_argument_group("pacing")
    g.add_argument("--fps", type=positive_float, default=15.0,
                   help="frames per second wanted while the camera moves (picks the render size)")
    g.add_argument("--point-budget", type=positive_int, default=200_000, help="most froxels drawn as points")
    g.add_argument("--duration", type=non_negative_float, default=None, metavar="SECONDS",
                   help="stop after SECONDS (default: run until Ctrl-C)")
    return p


def _lingering_threads(extra: list[threading.Thread], *, seconds: float) -> list[str]:
    """Names of the threads that would hold the interpreter's exit (the non-daemon ones but this, and ``extra``)
    still alive after up to ``seconds`` of waiting for them."""
    deadline = time.monotonic() + seconds
    threads = [t for t in threading.enumerate() if not t.daemon and t is not threading.current_thread()] + extra
    for thread in threads:
        thread.join(timeout=max(0.0, deadline - time.monotonic()))
    return [t.name for t in threads if t.is_alive()]


def run(ctx: Context, args) -> dict[str, Any]:
    from ..viewer import ViewerOptions, view

    if not 0 <= args.port <= 65535:
        raise CLIError(f"--port {args.port}: expected 0..65535")
    if args.time is not None and not math.isfinite(args.time):
        raise CLIError(f"--time {args.time}: expected a finite number of frames")
    options = ViewerOptions(frame_seconds=1.0 / args.fps, point_budget=args.point_budget, show_points=args.points)
    try:
        import viser  # noqa: F401
    except ImportError:
        raise CLIError("the viewer needs viser: pip install 'froxwarp[viewer]' (or pip install viser)") from None
    with ctx.stage("open", f"opening {args.input} on {ctx.device}"):
        viewer = view(args.input, host=args.host, port=args.port, device=ctx.device, field=args.field,
                      method=args.method, std_threshold=args.std_threshold, z_threshold=args.z_threshold,
                      time=args.time, options=options)
    interrupted = False
    try:
        # the one line on stdout (on stderr with --json, whose stdout holds only the summary)
        print(f"froxwarp view: {viewer.url}", file=ctx.stderr if ctx.json else ctx.stdout, flush=True)
        if ctx.show_progress:
            print("serving; Ctrl-C stops", file=ctx.stderr, flush=True)
        viewer.wait(args.duration)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        viewer.stop()
    # seen on a loaded 2-core machine: after Ctrl-C something (a thread, an exit handler) kept the interpreter
    # from exiting; the viewer holds no files, so once its output is out the process ends without waiting (after
    # --duration, threads still running get 5 s first)
    lingering = [] if interrupted else _lingering_threads(viewer.threads, seconds=5.0)
    ctx.end_process = interrupted or bool(lingering)
    if lingering and ctx.args.debug:
        print(f"froxwarp view: not waiting for threads {', '.join(lingering)}", file=ctx.stderr)
    if ctx.show_progress:
        print("froxwarp view: stopped", file=ctx.stderr)
    summary = {"input": args.input, "url": viewer.url, "port": viewer.port, "interrupted": interrupted,
               "errors": viewer.errors, "render": viewer.stats(), "shown": viewer.content.summary()}
    return summary if ctx.json else {}  # nothing more on stdout than the URL line
