"""Argument types, the common options and the option groups several subcommands share."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..aware import AwareOptions
from .context import CLIError

__all__ = ["DEPTH_SOURCES", "EPILOG", "HelpFormatter", "add_classify_options", "add_command", "add_depth_options",
           "add_grid_options", "add_scene_options", "camera_list", "classify_kwargs", "depth_options",
           "non_negative_float", "positive_float", "positive_int", "size", "frame_span", "time_range", "vector3"]

EPILOG = """\
units: metres (positions, depth, spacing), pixels (image sizes, focal lengths), frames (time),
colours 0-255 for thresholds (the 8-bit scale), SSIM in [0, 1], PSNR in dB.
exit codes: 0 ok; 1 internal error (a bug: rerun with --debug and report it) or system error (disk
full); 2 usage error or bad input (missing/corrupted file, invalid value, an output that exists without
--overwrite or is an input, a size this machine's memory cannot hold); 3 device unavailable (--device
cuda without a GPU, or no offscreen OpenGL/EGL for rendering the scene); 130 interrupted.
outputs: an input is never written over; an existing output is replaced only with --overwrite; the
folder an output goes into must exist.
examples:
  froxwarp demo                                  # whole pipeline -> froxwarp-demo/index.html
  froxwarp scene -o classroom.lightfield         # 4x4 cameras at 320x200
  froxwarp froxelize classroom.lightfield        # -> classroom.froxel
  froxwarp froxelize --exr-folder nerf_views/ --cameras cameras.json -o nerf.froxel
  froxwarp froxelize capture/ --depth estimate -o capture.froxel   # PNG views + cameras.json, no depth
  froxwarp stats classroom.froxel                # -> classroom-stats/ (figures + stats.json)
  froxwarp reduce classroom.froxel --mode adaptive
  froxwarp render classroom.adaptive.froxel --view all -o renders/
  froxwarp render classroom.froxel --position 0,0,0.5 --look-at 0,0,4 -o novel.png
  froxwarp eval classroom.lightfield --json
  froxwarp ply classroom.froxel -o scene.ply --format 3dgs   # a 3D Gaussian splatting scene (SH by class)
"""


class HelpFormatter(argparse.HelpFormatter):
    """Shows meaningful defaults; wraps one-line descriptions, keeps multi-line text (the epilog) as written."""

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return text + " (default: %(default)s)"


# -- argument types -----------------------------------------------------------------------------------
def vector3(text: str) -> np.ndarray:
    """``X,Y,Z`` (metres) → a float64 array of 3 finite numbers."""
    parts = text.replace(" ", "").split(",")
    try:
        values = np.array([float(p) for p in parts], dtype=np.float64)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers X,Y,Z (metres)") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected three finite numbers X,Y,Z (metres)")
    return values


def size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` (pixels) → (width, height)."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, e.g. 320x200") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be positive")
    return w, h


def positive_int(text: str) -> int:
    """An integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be >= 1")
    return value


def non_negative_float(text: str) -> float:
    """A finite number ≥ 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{value} must be a finite number >= 0")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = non_negative_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} must be > 0")
    return value


def camera_list(option: str, text: str, n: int) -> list[int]:
    """``all``, a camera index or a comma list of them (cameras 0..n-1) → indices; :class:`CLIError` otherwise."""
    if text == "all":
        return list(range(n))
    try:
        ids = [int(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"{option} {text!r}: expected a camera index, a comma list or 'all'") from None
    bad = [k for k in ids if not 0 <= k < n]
    if bad:
        raise CLIError(f"{option} {bad[0]}: the cameras are 0..{n - 1}")
    return ids


def frame_span(text: str) -> range:
    """``FIRST:LAST`` (recording frames, LAST included) → a range."""
    try:
        first, last = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected FIRST:LAST (recording frames, LAST included)") from None
    if first < 0 or last < first:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 0 <= FIRST <= LAST")
    return range(first, last + 1)


def time_range(text: str) -> tuple[float, float, float]:
    """``START:STOP[:STEP]`` (frames, STEP > 0, default 1) → (start, stop, step)."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected START:STOP[:STEP] in frames") from None
    if len(values) == 2:
        values.append(1.0)
    if len(values) != 3 or not all(math.isfinite(v) for v in values) or values[2] <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected START:STOP[:STEP] in frames with STEP > 0")
    return values[0], values[1], values[2]


# -- parsers and option groups ------------------------------------------------------------------------------
def _common_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("common options")
    g.add_argument("--device", default="auto", metavar="DEV",
                   help="Warp device: auto (CUDA when present, else CPU), cpu, cuda or cuda:N")
    g.add_argument("--json", action="store_true",
                   help="print one JSON summary object on stdout (progress and logs off; non-finite numbers "
                        "such as the PSNR of identical images are written as null)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bars or log lines on stderr")
    g.add_argument("--debug", action="store_true", help="show tracebacks and Warp's own messages")
    return common


def add_command(subparsers, name: str, help_text: str, description: str) -> argparse.ArgumentParser:
    """A subcommand parser with the common options (``--device``, ``--json``, ``--quiet``, ``--debug``)."""
    return subparsers.add_parser(name, help=help_text, description=description, parents=[_common_parser()],
                                 formatter_class=HelpFormatter, epilog=EPILOG.split("examples:")[0])


def add_grid_options(p: argparse.ArgumentParser) -> None:
    """``--lateral-scale``, ``--depth-scale``, ``--time-subdivisions`` (the froxel raster)."""
    g = p.add_argument_group("froxel raster (paper eq. 1 and 2)")
    g.add_argument("--lateral-scale", type=positive_float, default=1.0, metavar="S",
                   help="lateral cell size in reference-camera pixels (1 = native raster; larger = coarser)")
    g.add_argument("--depth-scale", type=positive_float, default=1.0, metavar="S",
                   help="depth cell size in pixels of disparity across the largest baseline (1 = native)")
    g.add_argument("--time-subdivisions", type=positive_int, default=None, metavar="N",
                   help="time slices per frame for sub-framed video (default: from the trigger offsets)")


def add_classify_options(p: argparse.ArgumentParser) -> None:
    """``--method``, ``--std-threshold``, ``--z-threshold``, ``--noise-sigma`` (8-bit scale)."""
    g = p.add_argument_group("classification (colours on the 8-bit scale 0-255)")
    g.add_argument("--method", choices=("paper", "robust", "aware", "model"), default="paper",
                   help="paper: std + z-score rule; robust: median/MAD outliers; aware: noise- and "
                        "position-aware fit; model: per-froxel choice of colour model (texture, then view direction) under "
                        "the noise measured per intensity and camera (see froxwarp.classify)")
    g.add_argument("--std-threshold", type=non_negative_float, default=2.0, metavar="TAU",
                   help="lambertian if the colour spread sigma <= TAU (8-bit levels; paper: 2.0)")
    g.add_argument("--z-threshold", type=non_negative_float, default=4.0, metavar="TAU",
                   help="outlier rays have a z-score > TAU (paper: 4.0; unreachable for n <= 17 rays)")
    g.add_argument("--noise-sigma", default="auto", metavar="SIGMA",
                   help="method aware only: sensor noise sigma (8-bit levels), or 'auto' to estimate it")


def classify_kwargs(args) -> dict[str, Any]:
    """The :func:`froxwarp.classify` keywords of the classification options."""
    kw: dict[str, Any] = {"method": args.method, "std_threshold": args.std_threshold, "z_threshold": args.z_threshold}
    if args.method == "aware":
        noise: float | str = "auto"
        if str(args.noise_sigma).lower() != "auto":
            try:
                noise = float(args.noise_sigma)
            except ValueError:
                raise CLIError(f"--noise-sigma {args.noise_sigma!r}: expected a number (8-bit levels) or 'auto'"
                               ) from None
        try:
            kw["aware"] = AwareOptions(noise_sigma=noise)
        except ValueError as exc:
            raise CLIError(f"--noise-sigma {args.noise_sigma!r}: {exc}") from None
    return kw


#: Where ``--depth`` takes the light field's depth from: the input's own maps, or estimated from its colour.
DEPTH_SOURCES = ("given", "estimate")


def add_depth_options(p: argparse.ArgumentParser, *, given: str = "the input's own depth maps") -> None:
    """``--depth {given,estimate}`` and ``--depth-views`` (:func:`froxwarp.estimate_depth`)."""
    g = p.add_argument_group("depth (a capture of colour only has none: estimate it)")
    g.add_argument("--depth", choices=DEPTH_SOURCES, default="given",
                   help=f"given: {given} (an input without depth is an error); estimate: estimate depth from the "
                        "colour by a plane sweep over the froxel raster's depth slices (froxwarp.estimate_depth)")
    g.add_argument("--depth-views", default=None, metavar="VIEWS",
                   help="with --depth estimate: the views each camera is matched against: all, cross (the centre "
                        "row and column), sub3 / sub5 / ... (the NxN sub-array around it); default: the "
                        "estimator's (all)")


def depth_options(args):
    """The :class:`froxwarp.DepthOptions` of ``--depth estimate`` (None for ``--depth given``); :class:`CLIError`
    for ``--depth-views`` without ``--depth estimate`` or a value the estimator rejects."""
    views = getattr(args, "depth_views", None)
    if getattr(args, "depth", "given") != "estimate":
        if views is not None:
            raise CLIError(f"--depth-views {views}: only goes with --depth estimate (the input's own depth is used "
                           "as given)")
        return None
    from .. import DepthOptions

    try:
        return DepthOptions() if views is None else DepthOptions(views=views)
    except (TypeError, ValueError) as exc:
        raise CLIError(f"--depth-views {views!r}: {exc}") from None


def add_scene_options(p: argparse.ArgumentParser, *, defaults: dict[str, int]) -> None:
    """The classroom scene and camera array (rows, cols, size, spacing, field of view, seed, noise, cache)."""
    g = p.add_argument_group("classroom scene and camera array")
    g.add_argument("--rows", type=positive_int, default=defaults["rows"], help="camera rows")
    g.add_argument("--cols", type=positive_int, default=defaults["cols"], help="camera columns")
    g.add_argument("--width", type=positive_int, default=defaults["width"], help="image width in pixels")
    g.add_argument("--height", type=positive_int, default=defaults["height"], help="image height in pixels")
    g.add_argument("--spacing", type=positive_float, default=0.07, help="camera spacing in metres")
    g.add_argument("--hfov", type=positive_float, default=60.0, help="horizontal field of view in degrees")
    g.add_argument("--seed", type=int, default=0, help="scene seed (textures, chair colours, noise)")
    g.add_argument("--noise", type=non_negative_float, default=0.0, metavar="SIGMA",
                   help="Gaussian sensor noise sigma on the 8-bit scale (0 = none)")
    g.add_argument("--supersample", type=positive_int, default=1,
                   help="render at this factor without MSAA and reduce (anti-aliasing)")
    g.add_argument("--no-cache", action="store_true",
                   help="do not read or write the scene cache ($FROXWARP_CACHE or ~/.cache/froxwarp/scenes)")
