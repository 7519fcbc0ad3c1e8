"""Planning a planar camera-array capture, without Blender: arguments, frames, trigger offsets, the
array's layout, intrinsics and output paths. Standard library only (it runs in Blender's own Python, beside
:mod:`froxwarp.capture.blender`, which imports it); conventions as in that module's docstring.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Sequence

__all__ = [
    "FORMAT",
    "VERSION",
    "BACKGROUND_M",
    "SIDECAR",
    "TRIGGER_PATTERNS",
    "CaptureError",
    "parse_frames",
    "parse_vector",
    "trigger_offsets",
    "array_offsets",
    "array_world_positions",
    "fx_from_hfov",
    "fx_from_blender",
    "lens_for_fx",
    "view_path",
    "parse_args",
    "script_argv",
    "check_int",
    "parse_spacing",
    "planned_views",
]

FORMAT = "froxwarp.capture"
VERSION = 1
#: Depths at or beyond this many metres are background (Cycles writes 1e10 where a ray hits nothing).
BACKGROUND_M = 1e9
TRIGGER_PATTERNS = ("sync", "columns", "rows", "checkerboard")
SIDECAR = "cameras.json"


class CaptureError(ValueError):
    """A bad argument or an unusable scene; the message is one line naming the argument and value."""


# ---------------------------------------------------------------------------------------------------
# pure Python (no bpy): argument values, array layout, intrinsics
# ---------------------------------------------------------------------------------------------------
def parse_frames(text: str | int | Sequence[int]) -> list[int]:
    """Blender frame numbers from ``"5"``, ``"1-3"``, ``"1-3,7,10-12"`` (inclusive ranges), an int or a list."""
    if isinstance(text, bool):
        raise CaptureError(f"--frames: expected frame numbers, got {text!r}")
    if isinstance(text, int):
        return [text]
    if not isinstance(text, str):
        frames = list(text)
        if not frames or not all(isinstance(f, int) and not isinstance(f, bool) for f in frames):
            raise CaptureError(f"--frames: expected a non-empty list of integers, got {frames!r}")
    else:
        frames = []
        for part in text.replace(" ", "").split(","):
            m = re.fullmatch(r"(-?\d+)(?:-(-?\d+))?", part)
            if not m:
                raise CaptureError(f"--frames: cannot parse {part!r} in {text!r} (use e.g. 1-3,7)")
            a = int(m.group(1))
            b = a if m.group(2) is None else int(m.group(2))
            if b < a:
                raise CaptureError(f"--frames: range {part!r} runs backwards")
            frames.extend(range(a, b + 1))
    if len(set(frames)) != len(frames):
        raise CaptureError(f"--frames: frame numbers repeat in {text!r}")
    return frames


def parse_vector(text: str | Sequence[float], n: int, name: str) -> tuple[float, ...]:
    """``n`` finite floats from ``"x,y,z"`` or a sequence; ``name`` is the argument for the error."""
    try:
        values = [float(v) for v in (text.split(",") if isinstance(text, str) else text)]
    except (TypeError, ValueError):
        raise CaptureError(f"{name}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise CaptureError(f"{name}: expected {n} finite comma-separated numbers, got {text!r}")
    return tuple(values)


def trigger_offsets(pattern: str | Sequence[float] | None, rows: int, cols: int) -> list[float]:
    """Per-camera trigger offsets in frames, in [0, 1), camera order k = row · cols + col.

    ``sync`` (or None): all 0; ``columns``: col / cols (the paper's pattern, as
    ``CameraArray.subframe_columns``); ``rows``: row / rows; ``checkerboard``: 0 or 1/2 by (row + col)
    parity; or an explicit list (or comma-separated string) of rows · cols values.
    """
    n = rows * cols
    if pattern is None or pattern == "sync":
        return [0.0] * n
    if pattern == "columns":
        return [(k % cols) / cols for k in range(n)]
    if pattern == "rows":
        return [(k // cols) / rows for k in range(n)]
    if pattern == "checkerboard":
        return [0.5 * (((k // cols) + (k % cols)) % 2) for k in range(n)]
    if isinstance(pattern, str):
        if not re.fullmatch(r"[0-9eE.+\-, ]+", pattern):
            raise CaptureError(
                f"--trigger-offsets: unknown pattern {pattern!r}; use one of {', '.join(TRIGGER_PATTERNS)} "
                f"or {n} comma-separated offsets"
            )
        pattern = pattern.split(",")
    try:
        values = [float(v) for v in pattern]
    except (TypeError, ValueError):
        raise CaptureError(f"--trigger-offsets: expected numbers, got {pattern!r}") from None
    if len(values) != n:
        raise CaptureError(f"--trigger-offsets: got {len(values)} offsets for a {rows}x{cols} array ({n} cameras)")
    for k, v in enumerate(values):
        if not (0.0 <= v < 1.0):
            raise CaptureError(f"--trigger-offsets: offset of camera {k} is {v}; offsets must be in [0, 1) frames")
    return values




def array_offsets(rows: int, cols: int, spacing: tuple[float, float]) -> list[tuple[float, float, float]]:
    """Camera centres in the array frame (OpenCV axes, metres, centre at the origin, z = 0), order k."""
    sx, sy = spacing
    return [
        ((k % cols - (cols - 1) / 2.0) * sx, (k // cols - (rows - 1) / 2.0) * sy, 0.0) for k in range(rows * cols)
    ]


def array_world_positions(
    center: Sequence[float], rotation: Sequence[Sequence[float]], offsets: Sequence[Sequence[float]]
) -> list[tuple[float, float, float]]:
    """Blender world positions of array cameras.

    Args:
        center: array centre in Blender world coordinates (metres).
        rotation: 3×3 Blender camera-to-world rotation (rows of the matrix); columns are the camera's
            +X (image right), +Y (image up) and +Z (backwards) axes in world coordinates.
        offsets: camera centres in the array frame (OpenCV: x right, y down), from :func:`array_offsets`.

    The OpenCV axes of a Blender camera are (+X, −Y, −Z), so offset (x, y, z) maps to R · (x, −y, −z).
    """
    out = []
    for x, y, z in offsets:
        local = (x, -y, -z)
        out.append(tuple(center[i] + sum(rotation[i][j] * local[j] for j in range(3)) for i in range(3)))
    return out


def fx_from_hfov(hfov_deg: float, width: int) -> float:
    """Focal length in pixels of a horizontal field of view (degrees) across ``width`` pixels."""
    if not (0.0 < hfov_deg < 180.0):
        raise CaptureError(f"--hfov-deg: must be in (0, 180) degrees, got {hfov_deg}")
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


def fx_from_blender(
    lens_mm: float,
    sensor_width_mm: float,
    sensor_height_mm: float,
    sensor_fit: str,
    width: int,
    height: int,
    *,
    pixel_aspect_x: float = 1.0,
    pixel_aspect_y: float = 1.0,
) -> float:
    """Focal length in pixels of a Blender perspective camera (square pixels required).

    Blender's sensor fit: ``AUTO`` spans ``sensor_width`` across the larger image dimension,
    ``HORIZONTAL`` spans ``sensor_width`` across the width, ``VERTICAL`` ``sensor_height`` across the height.
    """
    if pixel_aspect_x != pixel_aspect_y:
        raise CaptureError(f"pixel aspect {pixel_aspect_x}:{pixel_aspect_y}: froxwarp needs square pixels (1:1)")
    if sensor_fit == "AUTO":
        sensor_fit, sensor = ("HORIZONTAL" if width >= height else "VERTICAL"), sensor_width_mm
    elif sensor_fit == "HORIZONTAL":
        sensor = sensor_width_mm
    elif sensor_fit == "VERTICAL":
        sensor = sensor_height_mm
    else:
        raise CaptureError(f"sensor_fit: unknown value {sensor_fit!r}")
    return lens_mm / sensor * (width if sensor_fit == "HORIZONTAL" else height)


def lens_for_fx(fx: float, width: int, sensor_width_mm: float) -> float:
    """Blender lens (mm) giving ``fx`` pixels with a horizontally fitted sensor ``sensor_width_mm`` wide."""
    return fx * sensor_width_mm / width


def view_path(frame: int, k: int) -> str:
    """Relative EXR path of camera ``k`` at Blender frame ``frame`` (``frame0001/cam000.exr``)."""
    return f"frame{frame:04d}/cam{k:03d}.exr"


# ---------------------------------------------------------------------------------------------------
# arguments
# ---------------------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one-line errors instead of usage + message
        raise CaptureError(message)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="froxwarp-blender-capture",
        description="Render a planar camera array (colour + planar depth [+ object index]) into a froxwarp capture folder.",
    )
    p.add_argument("--scene", help="a .blend file to open first (default: the loaded scene)")
    p.add_argument("--rows", type=int, required=True, help="camera rows (top to bottom)")
    p.add_argument("--cols", type=int, required=True, help="camera columns (left to right)")
    p.add_argument("--baseline", "--spacing", dest="baseline", required=True,
                   help="distance between neighbouring cameras in metres: one value or x,y")
    focal = p.add_mutually_exclusive_group()
    focal.add_argument("--fx", type=float, help="focal length in pixels")
    focal.add_argument("--hfov-deg", type=float, help="horizontal field of view in degrees")
    p.add_argument("--width", type=int, help="image width in pixels (default: the scene's)")
    p.add_argument("--height", type=int, help="image height in pixels (default: the scene's)")
    p.add_argument("--frames", help="frames to render: 5, 1-3, 1-3,7 (default: the current frame)")
    p.add_argument("--trigger-offsets", default="sync",
                   help="sync | columns | rows | checkerboard | N comma-separated offsets in [0, 1) frames")
    p.add_argument("--samples", type=int, help="render samples per pixel (default: the scene's)")
    p.add_argument("--engine", default="CYCLES", help="render engine (default CYCLES; its Z pass is planar depth)")
    p.add_argument("--device", choices=("CPU", "GPU"), help="Cycles device (default: the scene's)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--overwrite", action="store_true", help="replace existing files in --out")
    p.add_argument("--object-index", action="store_true", help="also write the Object Index pass (labels)")
    p.add_argument("--denoise", action="store_true", help="denoise the colour (OpenImageDenoise)")
    p.add_argument("--exr-depth", choices=("16", "32"), default="16",
                   help="colour bits per channel (depth and index are always 32-bit float)")
    aim = p.add_mutually_exclusive_group()
    aim.add_argument("--target", help="object the array looks at (its origin), along the array normal")
    p.add_argument("--center", help="array centre x,y,z in Blender world metres (default: the reference camera's)")
    p.add_argument("--camera", help="reference camera object (default: the scene camera)")
    p.add_argument("--view-layer", help="view layer to render (default: the first)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def parse_args(argv: Sequence[str]) -> dict:
    """Keyword arguments for :func:`capture` from command-line arguments (those after ``--`` only)."""
    ns = _parser().parse_args(list(argv))
    kw = vars(ns)
    kw["scene"] = kw.pop("scene")
    kw["baseline"] = parse_vector(kw["baseline"], 2, "--baseline") if "," in kw["baseline"] else _float(
        kw["baseline"], "--baseline")
    if kw["center"] is not None:
        kw["center"] = parse_vector(kw["center"], 3, "--center")
    if kw["frames"] is not None:
        kw["frames"] = parse_frames(kw["frames"])
    kw["color_depth"] = kw.pop("exr_depth")
    return kw


def _float(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise CaptureError(f"{name}: expected a number, got {text!r}") from None


def script_argv(argv: Sequence[str]) -> list[str]:
    """The script's own arguments: those after ``--`` (``blender -b … -P script -- …``), none inside the
    Blender binary otherwise, else all but the program name."""
    argv = list(argv)
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy.app, "binary_path", ""):
        return []  # inside the Blender binary: its own arguments are not ours
    return argv[1:]


# -- validation (before anything in the scene changes) ----------------------------------------------
def check_int(value, name: str, minimum: int = 1) -> int:
    """``value`` if it is an int ≥ ``minimum``, else a one-line :class:`CaptureError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise CaptureError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return value


def parse_spacing(baseline) -> tuple[float, float]:
    """(x, y) neighbour spacing in metres from one number or an ``x,y`` pair."""
    if isinstance(baseline, (int, float)) and not isinstance(baseline, bool):
        sp = (float(baseline), float(baseline))
    else:
        sp = parse_vector(baseline, 2, "baseline")
    if not all(math.isfinite(s) and s >= 0.0 for s in sp) or max(sp) <= 0.0:
        raise CaptureError(f"baseline: neighbour spacing must be finite, >= 0 metres and not all 0, got {baseline!r}")
    return sp


def planned_views(out: str, frames: Sequence[int], n: int, overwrite: bool) -> list[list[str]]:
    """The view paths (relative to ``out``) per frame and camera; refuses to replace files without ``overwrite``."""
    if "#" in out:
        raise CaptureError(f"out: {out!r} contains '#', which Blender replaces by the frame number")
    if os.path.exists(out) and not os.path.isdir(out):
        raise CaptureError(f"out: {out!r} exists and is not a folder")
    views = [[view_path(f, k) for k in range(n)] for f in frames]
    if not overwrite:
        for rel in [SIDECAR] + [p for row in views for p in row]:
            if os.path.exists(os.path.join(out, rel)):
                raise CaptureError(f"out: {os.path.join(out, rel)} exists; pass --overwrite (overwrite=True) to replace it")
    return views
