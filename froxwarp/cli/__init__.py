"""The ``froxwarp`` command line: one subcommand per pipeline stage, plus ``bench`` and ``demo``.

::

    froxwarp scene      render the classroom scene → a light field (.lightfield, EXR or HCI folder)
    froxwarp froxelize  light field (.lightfield, EXR folder, HCI folder, foreign EXRs + cameras.json) → .froxel
    froxwarp stats      fristogram, classes, ray charts → figures (PNG) + stats.json
    froxwarp reduce     .froxel → reduced .froxel (mean-all, median-all, median-lambertian, adaptive)
    froxwarp render     original views, novel poses, times of a light-field video → PNG (+ EXR colour/depth)
    froxwarp video      light-field video streamed in windows → 5D-reduced .froxel windows + video.json
    froxwarp cluster    light-field video on a Dask cluster → Zarr v3 store (run, info, render)
    froxwarp eval       round-trip SSIM/PSNR per reduction mode; leave-one-out novel view vs DIBR
    froxwarp bench      quick timing of transform, classification, reduction and rendering
    froxwarp demo       all of the above on the classroom → a folder with index.html, PNGs, report.json
    froxwarp ply        export froxels as a PLY point cloud, or as a 3D Gaussian splatting scene (--format 3dgs)
    froxwarp info       describe a .froxel / .lightfield file or a light-field folder
    froxwarp view       an interactive viewer in the browser (viser): cameras, froxels, live renders, classes, time

Each subcommand is a module of this package with ``add_parser(subparsers)`` and ``run(ctx, args) -> dict``;
the work is done by the library (:mod:`froxwarp.io.discover`, :mod:`froxwarp.evaluate`, :mod:`froxwarp.bench`,
:mod:`froxwarp.demo`, ...), this package parses, prints and maps errors to exit codes.

Every subcommand takes ``--device auto|cpu|cuda|cuda:N``, ``--json`` (one JSON object on stdout, nothing
else there), ``--quiet`` (no progress bars or log lines on stderr) and ``--debug`` (tracebacks).

Exit codes: 0 success; 1 internal error (a bug: please report it with ``--debug`` output) or a system error
(disk full, I/O error); 2 usage error or bad input (unknown option, missing or unreadable file, corrupted
``.froxel``, invalid parameter value, an output that exists without ``--overwrite`` or is an input, a size
the machine's memory cannot hold); 3 requested device unavailable (``--device cuda`` without a GPU, or no
offscreen OpenGL/EGL to render the classroom scene); 130 interrupted.

Outputs (:mod:`froxwarp.cli.outputs`, checked before any work): an input is never written over, an existing
output is replaced only with ``--overwrite``, a file output has one of its suffixes, the folder it goes
into exists. Values are checked against the input before the work starts. Warp runs at log level WARNING
(no banner or module lines; ``--debug`` shows them) and progress bars are drawn only on a terminal.

The entry point is :func:`main` (``froxwarp = "froxwarp.cli:main"``); ``main(argv)`` returns the exit code,
so tests drive it in-process.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
import traceback
from collections.abc import Sequence

from .._native_output import native_stderr_silenced
from ..summary import dump_json
from . import bench, cluster, demo, eval, froxelize, info, ply, reduce, render, scene, stats, video, view
from .context import (EXIT_DEVICE, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, CLIError, Context,
                      DeviceUnavailable, ResourceError)
from .options import EPILOG, HelpFormatter

__all__ = ["EXIT_DEVICE", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "CLIError",
           "DeviceUnavailable", "build_parser", "dump_json", "main"]

#: The subcommands in help order.
COMMANDS = (scene, froxelize, stats, reduce, render, video, cluster, eval, bench, demo, ply, info, view)

_BAD_INPUT = (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError,
              ValueError, IndexError)


def build_parser() -> argparse.ArgumentParser:
    """The ``froxwarp`` argument parser (each subcommand's ``run`` in ``func``)."""
    from .._version import __version__

    parser = argparse.ArgumentParser(
        prog="froxwarp",
        description="Froxel-centred light fields on NVIDIA Warp: light field -> froxels -> classes -> "
                    "reduced rays -> rendered views.",
        epilog=EPILOG, formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"froxwarp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.add_parser(sub).set_defaults(func=command.run)
    return parser


def _out_of_memory(exc: BaseException) -> bool:
    """A failed allocation: numpy's MemoryError or Warp's "Failed to allocate N bytes on device ..."."""
    return isinstance(exc, MemoryError) or (isinstance(exc, RuntimeError) and "Failed to allocate" in str(exc))


def _classify_error(exc: BaseException) -> tuple[int, str]:
    """(exit code, kind) of an exception raised by a subcommand."""
    from ..field import InvariantError

    if isinstance(exc, CLIError):
        if isinstance(exc, ResourceError):
            return exc.code, "resource"
        return exc.code, "device" if isinstance(exc, DeviceUnavailable) else "input"
    if _out_of_memory(exc):
        return EXIT_USAGE, "resource"
    if isinstance(exc, InvariantError):
        return EXIT_INTERNAL, "internal"
    if isinstance(exc, _BAD_INPUT):
        return EXIT_USAGE, "input"
    if isinstance(exc, OSError):  # disk full, I/O error: the system, not froxwarp or its input
        return EXIT_INTERNAL, "system"
    return EXIT_INTERNAL, "internal"


def _parse(argv: list[str], stdout, stderr) -> argparse.Namespace | int:
    """The parsed arguments, or the exit code of ``--help``, ``--version`` (0) or a usage error (2)."""
    usage_errors = io.StringIO()
    try:  # help and --version go to stdout, usage errors to stderr
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(usage_errors):
            return build_parser().parse_args(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
        text = usage_errors.getvalue()
        stderr.write(text)
        if code and "--json" in argv:
            message = text.strip().splitlines()[-1] if text.strip() else "usage error"
            print(dump_json({"ok": False, "command": next((a for a in argv if not a.startswith("-")), None),
                             "exit_code": code, "error": message, "error_type": "UsageError", "kind": "usage"}),
                  file=stdout)
        return code


def _report_error(ctx: Context, args, exc: Exception) -> int:
    """One line (and the hint or traceback) on stderr, the JSON error object with ``--json``; the exit code."""
    stderr = ctx.stderr
    code, kind = _classify_error(exc)
    message = str(exc) or type(exc).__name__
    if kind == "resource" and not isinstance(exc, CLIError):
        message = (f"out of memory ({message.splitlines()[0]}); make the job smaller: image size (--width/--height, "
                   "--size), cameras (--rows/--cols) or frames")
    if kind == "internal":
        print(f"froxwarp {args.command}: internal error: {type(exc).__name__}: {message}", file=stderr)
        if not args.debug:
            print("hint: this is a bug, not a problem with your input; rerun with --debug for the traceback "
                  "and report it", file=stderr)
    else:
        print(f"froxwarp {args.command}: {'system error' if kind == 'system' else 'error'}: {message}", file=stderr)
    if args.debug:
        traceback.print_exc(file=stderr)
    if ctx.json:
        print(dump_json({"ok": False, "command": args.command, "exit_code": code, "error": message,
                         "error_type": type(exc).__name__, "kind": kind}), file=ctx.stdout)
    return code


def main(argv: Sequence[str] | None = None, *, stdout=None, stderr=None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    owns_process = argv is None  # the command line proper (not a call from Python): it may end the process
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parse(argv, stdout, stderr)
    if isinstance(args, int):
        return args
    args.argv = argv[1:]
    ctx = Context(args, stdout, stderr)
    with contextlib.redirect_stdout(stderr):  # Warp prints its banner (--debug) with print()
        _init_warp_quietly(args.debug)
    start = time.perf_counter()
    try:
        # library prints must never reach stdout in --json mode, nor Warp's "Module ... loaded" lines (--debug)
        with contextlib.redirect_stdout(stderr if ctx.json or args.debug else stdout):
            result = args.func(ctx, args)
    except KeyboardInterrupt:
        print("froxwarp: interrupted", file=stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - every error becomes an exit code and one line
        return _report_error(ctx, args, exc)
    if ctx.json:
        payload = {"ok": True, "command": args.command, **(result or {}), "wall_seconds": time.perf_counter() - start,
                   "timings": {**ctx.timings, **((result or {}).get("timings") or {})}}
        print(dump_json(payload), file=stdout)
    elif result and args.command not in ("eval", "bench", "info", "demo", "cluster"):
        _print_human(ctx, args.command, result)
    if owns_process and ctx.end_process:
        # a library thread (a viewer callback, a render) would hold the interpreter's exit: what was to be
        # printed is out, so end here rather than hang after Ctrl-C
        for stream in (stdout, stderr):
            stream.flush()
        os._exit(EXIT_OK)
    return EXIT_OK


def _init_warp_quietly(debug: bool) -> None:
    """Warp at log level WARNING (no banner, no "Module ... loaded" lines; DEBUG with ``--debug``), initialised
    with its native "CUDA driver not found" warning dropped unless ``--debug``: on a machine without a GPU it
    says nothing a user can act on (``--device cuda`` reports the missing device itself, exit 3)."""
    import warp as wp

    wp.config.log_level = 10 if debug else 30
    if debug:
        wp.init()
        return
    with native_stderr_silenced():
        wp.init()


def _print_human(ctx: Context, command: str, result: dict) -> None:
    lines = []
    if "output" in result:
        lines.append(f"wrote {result['output']}")
    if "field" in result and isinstance(result["field"], dict):
        f = result["field"]
        lines.append(f"  {f['froxels']:,} froxels, {f['rays']:,} rays of {f['input_rays']:,} "
                     f"({f['invalid_rays']:,} invalid), {f['bytes'] / 2**20:.1f} MiB")
    if "ply" in result:
        lines.append(f"wrote {result['ply']['path']} ({result['ply']['vertices']:,} vertices)")
    if "stats_json" in result:
        lines.append(f"wrote {result['stats_json']}")
        c = result["classification"]["counts"]
        lines.append("  classes: " + ", ".join(f"{k} {v:,}" for k, v in c.items()))
    if "images" in result and command == "render":
        lines.append(f"  {len(result['images'])} image(s), {result['seconds_per_view'] * 1e3:.1f} ms per view")
    print("\n".join(lines), file=ctx.stdout)
