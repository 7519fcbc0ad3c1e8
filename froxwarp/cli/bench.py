"""``froxwarp bench``: quick timing of each stage, or one benchmark script of the repository (``--suite``)."""

from __future__ import annotations

import shlex
from typing import Any

from ..summary import lightfield_summary
from .context import CLIError, Context, scene_rendering
from .inputs import read_lightfield, require_input_depth
from .options import add_command, positive_int


def add_parser(subparsers):
    p = add_command(subparsers, "bench", "quick timing of transform, classification, reduction and rendering",
                    "Time each stage (median of --repeats runs after a warm-up that compiles the kernels) on the "
                    "classroom scene or a given light field. --suite NAME runs benchmarks/NAME_bench.py of a "
                    "froxwarp checkout instead (its own arguments with --suite-args).")
    p.add_argument("input", nargs="?", help="light field to time (default: render the classroom)")
    p.add_argument("--rows", type=positive_int, default=4, help="camera rows of the classroom")
    p.add_argument("--cols", type=positive_int, default=4, help="camera columns")
    p.add_argument("--width", type=positive_int, default=320, help="image width in pixels")
    p.add_argument("--height", type=positive_int, default=200, help="image height in pixels")
    p.add_argument("--repeats", type=positive_int, default=3, help="timed runs per stage")
    p.add_argument("--suite", help="run a benchmark script of benchmarks/ (e.g. transform) instead")
    p.add_argument("--suite-args", default="", metavar="ARGS",
                   help="extra arguments for the --suite script, as one quoted string")
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..bench import quick_bench

    if args.suite:
        return _suite(ctx, args)
    if args.input:
        with ctx.stage("load", f"reading {args.input}"):
            lf = read_lightfield(args.input)
        require_input_depth(lf, args.input, hint="froxwarp bench times the transform, which needs depth: save a light "
                                                 "field with estimated depth first (Python: fw.io.save_lightfield(PATH, "
                                                 "fw.estimate_depth(lf).lightfield))")
    else:
        with ctx.stage("scene", f"rendering the classroom ({args.rows}x{args.cols}, {args.width}x{args.height})"), \
                scene_rendering():
            from .. import scenes

            lf = scenes.render_classroom(rows=args.rows, cols=args.cols, width=args.width, height=args.height,
                                         progress=ctx.show_bars).lightfield
    result = {"lightfield": lightfield_summary(lf), **quick_bench(lf, device=ctx.device, repeats=args.repeats,
                                                                   stages=ctx.stages)}
    if not ctx.json:
        lines = [f"{lf.num_rays:,} rays, {result['froxels']:,} froxels on {result['device']} (median of "
                 f"{args.repeats}; warm-up {result['warmup_seconds']:.2f} s)"]
        lines += [f"  {k:<28} {v * 1e3:10.2f} ms" for k, v in result["seconds"].items()]
        lines.append(f"  froxelize throughput          {result['rays_per_second_froxelize'] / 1e6:10.2f} M rays/s")
        print("\n".join(lines), file=ctx.stdout)
    return result


def _suite(ctx: Context, args) -> dict[str, Any]:
    from ..bench import load_suite

    try:
        module = load_suite(args.suite)
    except ModuleNotFoundError as exc:
        raise CLIError(f"--suite {args.suite}: {exc}") from None
    name = module.__name__.rsplit(".", 1)[-1]
    argv = ["--device", "cuda" if ctx.device.is_cuda else "cpu", *shlex.split(args.suite_args)]
    with ctx.stage("suite", f"running benchmarks.{name} {' '.join(argv)}"):
        code = module.main(argv)
    if code:
        raise CLIError(f"benchmarks.{name} exited with status {code}")
    return {"suite": name, "argv": argv, "exit_code": int(code or 0)}
