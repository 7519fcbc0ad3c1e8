"""The ``froxwarp`` command line: one subcommand per pipeline stage, plus ``bench`` and ``demo``.

::

    froxwarp scene      render the classroom scene → a light field (.lightfield, EXR or HCI folder)
    froxwarp froxelize  light field (.lightfield, EXR folder, HCI folder, foreign EXRs + cameras.json) → .froxel
    froxwarp stats      fristogram, classes, ray charts → figures (PNG) + stats.json
    froxwarp reduce     .froxel → reduced .froxel (mean-all, median-all, median-lambertian, adaptive)
    froxwarp render     original views, novel poses, times of a light-field video → PNG (+ EXR colour/depth)
    froxwarp eval       round-trip SSIM/PSNR per reduction mode; leave-one-out novel view vs DIBR
    froxwarp bench      quick timing of transform, classification, reduction and rendering
    froxwarp demo       all of the above on the classroom → a folder with index.html, PNGs, report.json
    froxwarp ply        export froxels as a PLY point cloud
    froxwarp info       describe a .froxel / .lightfield file or a light-field folder

Every subcommand takes ``--device auto|cpu|cuda|cuda:N``, ``--json`` (one JSON object on stdout, nothing
else there), ``--quiet`` (no progress bars or log lines on stderr) and ``--debug`` (tracebacks).

Exit codes: 0 success; 1 internal error (a bug: please report it with ``--debug`` output) or a system error
(disk full, I/O error); 2 usage error or bad input (unknown option, missing or unreadable file, corrupted
``.froxel``, invalid parameter value); 3 requested device unavailable (``--device cuda`` without a GPU, or no offscreen OpenGL/EGL to render the
classroom scene); 130 interrupted.

The entry point is :func:`main` (``froxwarp = "froxwarp.cli:main"``); ``main(argv)`` returns the exit code,
so tests drive it in-process.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import os
import platform
import shlex
import statistics
import sys
import time
import traceback
import zipfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "EXIT_DEVICE",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_USAGE",
    "CLIError",
    "DeviceUnavailable",
    "build_parser",
    "main",
    "run_demo",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_DEVICE = 3
EXIT_INTERRUPTED = 130

#: Default size of the demo / scene light field: 4×4 cameras at 320×200 (16:10 like the paper's 1920×1200);
#: the whole demo takes ~25 s on a 2-core CPU with cold caches (kernel compiles and scene rendering).
DEMO_SIZE = {"rows": 4, "cols": 4, "width": 320, "height": 200}


class CLIError(Exception):
    """Bad input or usage, reported as one line; exit code :data:`EXIT_USAGE` unless ``code`` says otherwise."""

    code = EXIT_USAGE


class DeviceUnavailable(CLIError):
    """The requested Warp device does not exist on this machine (exit :data:`EXIT_DEVICE`)."""

    code = EXIT_DEVICE


class RenderingUnavailable(DeviceUnavailable):
    """pyrender could not render offscreen (no EGL / OpenGL): exit :data:`EXIT_DEVICE`."""


@contextlib.contextmanager
def scene_rendering():
    """Turn a failure of pyrender's offscreen OpenGL (EGL) into :class:`RenderingUnavailable` with a hint."""
    try:
        yield
    except (ImportError, OSError, RuntimeError, AttributeError) as exc:
        module = type(exc).__module__ or ""
        text = f"{type(exc).__name__}: {exc}"
        if module.startswith(("OpenGL", "pyglet", "pyrender")) or any(
                word in text for word in ("EGL", "OpenGL", "GLX", "libGL", "pyglet")):
            raise RenderingUnavailable(
                f"rendering the scene needs offscreen OpenGL through EGL ({text}); on Debian/Ubuntu install "
                "libegl1 libegl-mesa0 libgl1-mesa-dri (or the NVIDIA EGL driver), or give froxwarp a light field "
                "made elsewhere") from None
        raise


# =================================================================================================
# Context: output, progress, timing
# =================================================================================================


class Context:
    """Per-invocation state: the resolved device, where messages go, progress bars and stage timings."""

    def __init__(self, args: argparse.Namespace, stdout, stderr):
        self.args = args
        self.stdout = stdout
        self.stderr = stderr
        self.json = bool(getattr(args, "json", False))
        self.quiet = bool(getattr(args, "quiet", False))
        self.timings: dict[str, float] = {}
        self._device = None

    # -- messages ----------------------------------------------------------------------------------
    @property
    def show_progress(self) -> bool:
        """Progress bars and log lines go to stderr unless ``--quiet`` or ``--json``."""
        return not (self.quiet or self.json)

    def log(self, message: str) -> None:
        if self.show_progress:
            print(message, file=self.stderr, flush=True)

    def progress(self, iterable: Iterable | None = None, *, desc: str, total: int | None = None, unit: str = "it"):
        from tqdm.auto import tqdm

        return tqdm(iterable, desc=desc, total=total, unit=unit, disable=not self.show_progress, file=self.stderr,
                    leave=False, dynamic_ncols=True)

    @contextlib.contextmanager
    def stage(self, name: str, message: str | None = None):
        """Time a stage (wall seconds, device synchronised) into ``self.timings[name]`` and log it."""
        import warp as wp

        if message:
            self.log(f"{message} ...")
        dev = self._device
        if dev is not None:
            wp.synchronize_device(dev)
        start = time.perf_counter()
        yield
        if dev is not None:
            wp.synchronize_device(dev)
        seconds = time.perf_counter() - start
        self.timings[name] = self.timings.get(name, 0.0) + seconds
        if message:
            self.log(f"{message}: {seconds:.2f} s")

    # -- device ------------------------------------------------------------------------------------
    @property
    def device(self):
        """The Warp device named by ``--device`` (``auto``: CUDA when present, else the CPU)."""
        if self._device is None:
            self._device = resolve_cli_device(getattr(self.args, "device", "auto"))
        return self._device


def resolve_cli_device(name: str | None):
    """``auto`` / ``cpu`` / ``cuda`` / ``cuda:N`` → a Warp device; :class:`DeviceUnavailable` if absent."""
    import warp as wp

    wp.init()
    name = (name or "auto").strip().lower()
    count = wp.get_cuda_device_count()
    if name == "auto":
        return wp.get_device("cuda:0" if count > 0 else "cpu")
    if name == "cpu":
        return wp.get_device("cpu")
    if name == "cuda":
        name = "cuda:0"
    if name.startswith("cuda:"):
        try:
            index = int(name.split(":", 1)[1])
        except ValueError:
            raise CLIError(f"--device {name!r}: expected auto, cpu, cuda or cuda:N") from None
        if index >= count or index < 0:
            have = f"{count} CUDA device(s)" if count else "no CUDA device (no GPU or no driver)"
            raise DeviceUnavailable(f"--device {name}: this machine has {have}; use --device cpu")
        return wp.get_device(name)
    raise CLIError(f"--device {name!r}: expected auto, cpu, cuda or cuda:N")


# =================================================================================================
# JSON helpers
# =================================================================================================


def jsonable(value: Any) -> Any:
    """``value`` as strict JSON data: numpy scalars/arrays → Python, non-finite floats → None, paths → str."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str):
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    return str(value)


def dump_json(value: Any, *, indent: int | None = None) -> str:
    return json.dumps(jsonable(value), indent=indent, allow_nan=False)


# =================================================================================================
# Argument parsing helpers
# =================================================================================================


class _Formatter(argparse.HelpFormatter):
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


def _vector3(text: str) -> np.ndarray:
    parts = text.replace(" ", "").split(",")
    try:
        values = np.array([float(p) for p in parts], dtype=np.float64)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers X,Y,Z (metres)") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected three finite numbers X,Y,Z (metres)")
    return values


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, e.g. 320x200") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be positive")
    return w, h


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be >= 1")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{value} must be a finite number >= 0")
    return value


def _positive_float(text: str) -> float:
    value = _non_negative_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} must be > 0")
    return value


def _time_range(text: str) -> tuple[float, float, float]:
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


def _add_grid_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("froxel raster (paper eq. 1 and 2)")
    g.add_argument("--lateral-scale", type=_positive_float, default=1.0, metavar="S",
                   help="lateral cell size in reference-camera pixels (1 = native raster; larger = coarser)")
    g.add_argument("--depth-scale", type=_positive_float, default=1.0, metavar="S",
                   help="depth cell size in pixels of disparity across the largest baseline (1 = native)")
    g.add_argument("--time-subdivisions", type=_positive_int, default=None, metavar="N",
                   help="time slices per frame for sub-framed video (default: from the trigger offsets)")


def _add_classify_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("classification (colours on the 8-bit scale 0-255)")
    g.add_argument("--method", choices=("paper", "robust", "aware"), default="paper",
                   help="paper: std + z-score rule; robust: median/MAD outliers; aware: noise- and "
                        "position-aware fit (see froxwarp.classify)")
    g.add_argument("--std-threshold", type=_non_negative_float, default=2.0, metavar="TAU",
                   help="lambertian if the colour spread sigma <= TAU (8-bit levels; paper: 2.0)")
    g.add_argument("--z-threshold", type=_non_negative_float, default=4.0, metavar="TAU",
                   help="outlier rays have a z-score > TAU (paper: 4.0; unreachable for n <= 17 rays)")
    g.add_argument("--noise-sigma", default="auto", metavar="SIGMA",
                   help="method aware only: sensor noise sigma (8-bit levels), or 'auto' to estimate it")


def _classify_kwargs(args) -> dict[str, Any]:
    kw: dict[str, Any] = {"method": args.method, "std_threshold": args.std_threshold, "z_threshold": args.z_threshold}
    if args.method == "aware":
        if str(args.noise_sigma).lower() == "auto":
            kw["noise_sigma"] = "auto"
        else:
            try:
                kw["noise_sigma"] = float(args.noise_sigma)
            except ValueError:
                raise CLIError(f"--noise-sigma {args.noise_sigma!r}: expected a number (8-bit levels) or 'auto'"
                               ) from None
    return kw


def _add_scene_options(p: argparse.ArgumentParser, *, defaults: dict[str, int]) -> None:
    g = p.add_argument_group("classroom scene and camera array")
    g.add_argument("--rows", type=_positive_int, default=defaults["rows"], help="camera rows")
    g.add_argument("--cols", type=_positive_int, default=defaults["cols"], help="camera columns")
    g.add_argument("--width", type=_positive_int, default=defaults["width"], help="image width in pixels")
    g.add_argument("--height", type=_positive_int, default=defaults["height"], help="image height in pixels")
    g.add_argument("--spacing", type=_positive_float, default=0.07, help="camera spacing in metres")
    g.add_argument("--hfov", type=_positive_float, default=60.0, help="horizontal field of view in degrees")
    g.add_argument("--seed", type=int, default=0, help="scene seed (textures, chair colours, noise)")
    g.add_argument("--noise", type=_non_negative_float, default=0.0, metavar="SIGMA",
                   help="Gaussian sensor noise sigma on the 8-bit scale (0 = none)")
    g.add_argument("--supersample", type=_positive_int, default=1,
                   help="render at this factor without MSAA and reduce (anti-aliasing)")
    g.add_argument("--no-cache", action="store_true",
                   help="do not read or write the scene cache ($FROXWARP_CACHE or ~/.cache/froxwarp/scenes)")


# =================================================================================================
# Inputs: light fields, fields, cameras.json
# =================================================================================================

def store_format(path: Path) -> str | None:
    """The ``format`` of a froxwarp store file (``froxwarp.FroxelField`` / ``froxwarp.LightField``), else None."""
    try:
        with zipfile.ZipFile(path) as zf:
            manifest = json.loads(zf.read("manifest.json").decode("utf-8"))
        return manifest.get("format") if isinstance(manifest, dict) else None
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError):
        return None


def load_lightfield_any(
    path: str | os.PathLike | None,
    *,
    exr_folder: str | os.PathLike | None = None,
    cameras: str | os.PathLike | None = None,
    frame_rate: float | None = None,
    depth_channel: str | None = None,
    background_depth: float | None = None,
):
    """Read a light field: a ``.lightfield`` file, a froxwarp EXR folder, an HCI folder, a capture folder, or
    foreign EXRs.

    A capture folder holds EXR views and a ``cameras.json`` sidecar (``docs/CAPTURE_FORMAT.md``); ``path``
    may also be the sidecar itself. Foreign EXR views (Blender renders, NeRF depth maps: colour linear 0–1,
    planar depth in metres) need ``exr_folder`` (one ``.exr`` per camera, or one subfolder of them per
    frame) and a ``cameras`` JSON file (see :func:`froxwarp.io.read_cameras_json`). ``frame_rate``,
    ``depth_channel`` and ``background_depth`` override a sidecar's values.
    """
    from .io import lightfield_from_exr_views, read_cameras_json, read_capture, read_exr_lightfield, read_hci
    from .io.capture import SIDECAR_NAME
    from .io.exr_views import BLENDER_BACKGROUND_DEPTH_M
    from .io.store import LIGHTFIELD_FORMAT, load_lightfield

    if exr_folder is not None:
        if path is not None:
            raise CLIError("give either an input path or --exr-folder, not both")
        if cameras is None:
            raise CLIError("--exr-folder needs --cameras CAMERAS.json (the array the views were rendered with)")
        folder = Path(exr_folder)
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such folder of EXR views")
        return lightfield_from_exr_views(
            folder, read_cameras_json(cameras), frame_rate=frame_rate, name=folder.name, depth_channel=depth_channel,
            background_depth=BLENDER_BACKGROUND_DEPTH_M if background_depth is None else background_depth,
        )
    if cameras is not None:
        raise CLIError("--cameras is used with --exr-folder (foreign EXR views)")
    if path is None:
        raise CLIError("no input: give a light field (.lightfield file, EXR, HCI or capture folder) or --exr-folder")
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    capture = dict(frame_rate=frame_rate, depth_channel=depth_channel, background_depth=background_depth)
    if path.is_dir():
        if (path / "parameters.cfg").is_file():
            return read_hci(path, frame_rate=frame_rate)
        if (path / SIDECAR_NAME).is_file():
            return read_capture(path, **capture)
        if any(p.name.startswith("frame") and p.suffix == ".exr" for p in path.iterdir()):
            return read_exr_lightfield(path)
        if any(p.suffix.lower() == ".exr" for p in path.iterdir()):
            raise CLIError(f"{path}: EXR views without froxwarp headers or a {SIDECAR_NAME} capture sidecar; read them "
                           f"with --exr-folder {path} --cameras CAMERAS.json")
        raise CLIError(f"{path}: not a light-field folder (no parameters.cfg, no {SIDECAR_NAME}, no frame*_cam*.exr "
                       "views)")
    if path.suffix.lower() == ".json":
        return read_capture(path, **capture)
    fmt = store_format(path)
    if fmt is not None and fmt != LIGHTFIELD_FORMAT:
        raise CLIError(f"{path}: is a {fmt!r} file, not a light field")
    return load_lightfield(path)


def load_field_any(ctx: Context, path: str | os.PathLike, *, grid_args=None):
    """A froxel field from a ``.froxel`` file, or froxelized on the fly from any light-field input."""
    from .io.store import FIELD_FORMAT, load_field

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if path.is_file() and path.suffix.lower() != ".json" and store_format(path) in (FIELD_FORMAT, None):
        with ctx.stage("load", f"loading {path}"):
            return load_field(path, device=ctx.device), None
    with ctx.stage("load", f"reading light field {path}"):
        lf = load_lightfield_any(path)
    field = froxelize_with_progress(ctx, lf, grid_args)
    return field, lf


def make_grid(cameras, args):
    from .grid import FroxelGrid

    if args is None:
        return None
    return FroxelGrid.from_cameras(
        cameras, lateral_scale=args.lateral_scale, depth_scale=args.depth_scale,
        time_subdivisions=args.time_subdivisions,
    )


def froxelize_with_progress(ctx: Context, lf, grid_args=None):
    """froxelize on ``ctx.device``; a light-field video gets a per-frame progress bar."""
    from .transform import froxelize

    grid = make_grid(lf.cameras, grid_args)
    with ctx.stage("froxelize", f"froxelizing {lf.num_rays:,} rays ({lf.num_frames} frame(s), "
                                f"{lf.num_cameras} cameras) on {ctx.device}"):
        if lf.num_frames > 1 and ctx.show_progress:
            bar = ctx.progress(desc="froxelize", total=lf.num_frames, unit="frame")
            try:
                return froxelize(lf, grid, device=ctx.device, progress=lambda done, total: bar.update(1))
            finally:
                bar.close()
        return froxelize(lf, grid, device=ctx.device)


def lightfield_summary(lf) -> dict[str, Any]:
    cams = lf.cameras
    return {
        "name": lf.name, "frames": lf.num_frames, "cameras": {"rows": cams.rows, "cols": cams.cols},
        "width": lf.width, "height": lf.height, "color_dtype": str(lf.color.dtype), "rays": lf.num_rays,
        "invalid_rays": lf.num_invalid_rays, "frame_rate": lf.frame_rate, "baseline_m": cams.baseline,
        "bytes": lf.nbytes, "color_encoding": lf.color_encoding, "labels": lf.labels is not None,
    }


def field_summary(field) -> dict[str, Any]:
    s = field.summary()
    s["classified"] = field.classes is not None
    return s


# =================================================================================================
# Images
# =================================================================================================


def save_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB (or grey) image as PNG (uint8, or float 0–1) atomically; returns the path."""
    from PIL import Image

    from .color import to_uint8
    from .io.store import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        Image.fromarray(np.ascontiguousarray(to_uint8(image))).save(f, format="PNG", optimize=True)
    return path


def save_exr_image(path: str | os.PathLike, color: np.ndarray, depth: np.ndarray | None = None,
                   mask: np.ndarray | None = None) -> Path:
    """Write colour (float32 R, G, B, 0–1 scale) and planar depth ``Z`` (metres, inf = none) as one EXR."""
    import OpenEXR

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c = np.asarray(color, dtype=np.float32)
    channels = {name: np.ascontiguousarray(c[:, :, i]) for i, name in enumerate("RGB")}
    if depth is not None:
        channels["Z"] = np.ascontiguousarray(depth, dtype=np.float32)
    if mask is not None:
        channels["A"] = np.ascontiguousarray((np.asarray(mask) > 0).astype(np.float32))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))
    return path


# =================================================================================================
# Subcommands
# =================================================================================================


def cmd_scene(ctx: Context, args) -> dict[str, Any]:
    from .io import write_exr_lightfield, write_hci
    from .io.store import save_lightfield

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
            from .scenes import render_classroom, render_classroom_video

            if args.frames > 1 or args.subframes != "none":
                sr = render_classroom_video(frames=args.frames, frame_rate=args.frame_rate,
                                            trigger_offsets="columns" if args.subframes == "columns" else None,
                                            **common)
            else:
                sr = render_classroom(**common)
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


def cmd_froxelize(ctx: Context, args) -> dict[str, Any]:
    from .io.ply import export_ply
    from .io.store import save_field

    with ctx.stage("load", "reading the light field"):
        lf = load_lightfield_any(args.input, exr_folder=args.exr_folder, cameras=args.cameras,
                                 frame_rate=args.frame_rate, depth_channel=args.depth_channel,
                                 background_depth=args.background_depth)
    if lf.num_invalid_rays:
        ctx.log(f"{lf.num_invalid_rays:,} of {lf.num_rays:,} rays have invalid depth (NaN or <= 0) and are not "
                "binned")
    field = froxelize_with_progress(ctx, lf, args)
    if args.output:
        out = Path(args.output)
    elif args.input:
        src = Path(args.input)
        out = src.with_suffix(".froxel") if src.is_file() else src.parent / f"{src.name}.froxel"
    else:
        out = Path(args.exr_folder).resolve().parent / f"{Path(args.exr_folder).resolve().name}.froxel"
    with ctx.stage("write", f"writing {out}"):
        out.parent.mkdir(parents=True, exist_ok=True)
        save_field(out, field, compress=args.compress)
    result = {"output": str(out), "lightfield": lightfield_summary(lf), "field": field_summary(field)}
    if args.ply:
        with ctx.stage("ply", f"writing {args.ply}"):
            result["ply"] = {"path": args.ply, "vertices": export_ply(args.ply, field)}
    return result


def _classify_and_analyse(ctx: Context, field, args):
    from .analysis import class_distribution, example_froxels, fristogram
    from .classification import classify

    with ctx.stage("classify", f"classifying {field.num_froxels:,} froxels ({args.method})"):
        cls = classify(field, assign=True, **_classify_kwargs(args))
    for w in cls.warnings:
        ctx.log(f"warning: {w}")
    fr_cam = fristogram(field, "cameras")
    fr_rays = fristogram(field, "rays")
    dist = class_distribution(field, cls)
    examples = example_froxels(field, cls)
    return cls, fr_cam, fr_rays, dist, examples


def write_stats_figures(out_dir: Path, field, fr_cam, fr_rays, dist, cls, examples, *, label: str = "",
                        dpi: int = 150) -> dict[str, Path]:
    """Fristogram, class distribution and ray-chart figures as PNGs in ``out_dir``; returns {name: path}."""
    import matplotlib.pyplot as plt

    from . import plots

    makers = {
        "fristogram": lambda: plots.plot_fristogram(fr_cam),
        "fristogram_rays": lambda: plots.plot_fristogram(fr_rays, title="Froxels by rays per froxel"),
        "class_distribution": lambda: plots.plot_class_distribution(dist),
    }
    if examples:
        makers["ray_charts"] = lambda: plots.plot_froxel_rays(field, examples, classification=cls)
    return {name: save_plot(make(), out_dir / f"{name}.png", dpi=dpi, plt=plt) for name, make in makers.items()}


def save_plot(fig, path: Path, *, dpi: int = 150, plt=None) -> Path:
    """Save a matplotlib figure as one PNG (froxwarp.plots style) and close it."""
    from . import plots

    if plt is None:
        import matplotlib.pyplot as plt
    try:
        (png,) = plots.save_figure(fig, path, formats=("png",), dpi=dpi)
    finally:
        plt.close(fig)
    return png


def cmd_stats(ctx: Context, args) -> dict[str, Any]:
    from .io.store import save_field

    field, _ = load_field_any(ctx, args.input, grid_args=args)
    if field.reduction is not None:
        raise CLIError(f"{args.input}: is reduced ({field.reduction}); stats need the full field")
    src = Path(args.input)
    out_dir = Path(args.out_dir) if args.out_dir else src.parent / f"{src.stem if src.is_file() else src.name}-stats"
    cls, fr_cam, fr_rays, dist, examples = _classify_and_analyse(ctx, field, args)
    result: dict[str, Any] = {
        "input": str(src), "out_dir": str(out_dir), "field": field_summary(field),
        "fristogram": fr_cam.to_dict(), "fristogram_rays": fr_rays.to_dict(),
        "classification": cls.to_dict(), "class_distribution": dist.to_dict(), "example_froxels": examples,
    }
    if not args.no_figures:
        with ctx.stage("figures", f"writing figures to {out_dir}"):
            figs = write_stats_figures(out_dir, field, fr_cam, fr_rays, dist, cls, examples, label=src.stem)
        result["figures"] = {k: str(v) for k, v in figs.items()}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "stats.json").write_text(dump_json(result, indent=1) + "\n")
    result["stats_json"] = str(out_dir / "stats.json")
    if args.output:
        with ctx.stage("write", f"writing the classified field {args.output}"):
            save_field(args.output, field)
        result["output"] = args.output
    return result


def cmd_reduce(ctx: Context, args) -> dict[str, Any]:
    from .classification import classify
    from .io.ply import export_ply
    from .io.store import save_field
    from .reduction import reduce

    field, _ = load_field_any(ctx, args.input, grid_args=None)
    if field.reduction is not None:
        raise CLIError(f"{args.input}: is already reduced ({field.reduction}); reduce the full field")
    classification = None
    if args.mode in ("median-lambertian", "adaptive"):
        with ctx.stage("classify", f"classifying {field.num_froxels:,} froxels ({args.method})"):
            classification = classify(field, assign=False, **_classify_kwargs(args))
        for w in classification.warnings:
            ctx.log(f"warning: {w}")
    with ctx.stage("reduce", f"reducing ({args.mode})"):
        reduced = reduce(field, args.mode, classification=classification)
    src = Path(args.input)
    out = Path(args.output) if args.output else src.parent / f"{src.stem}.{args.mode}.froxel"
    with ctx.stage("write", f"writing {out}"):
        out.parent.mkdir(parents=True, exist_ok=True)
        save_field(out, reduced, compress=args.compress)
    report = dict(reduced.info.get("reduction", {}))
    result = {"output": str(out), "mode": args.mode, "reduction": report, "field": field_summary(reduced)}
    if classification is not None:
        result["classification"] = classification.to_dict()
    if args.ply:
        with ctx.stage("ply", f"writing {args.ply}"):
            result["ply"] = {"path": args.ply, "vertices": export_ply(args.ply, reduced)}
    ctx.log(f"kept {report.get('rays_after', reduced.num_rays):,} of {report.get('rays_before', 0):,} rays "
            f"({100 * report.get('kept_fraction', 0):.2f} %)")
    return result


def look_at_camera(eye, target, *, up=(0.0, -1.0, 0.0), width: int, height: int, fx: float, fy: float | None = None,
                   cx: float | None = None, cy: float | None = None):
    """:meth:`Camera.look_at` with command-line errors (world metres, OpenCV axes, ``up`` default −y)."""
    from .cameras import Camera

    try:
        return Camera.look_at(eye, target, up=up, width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)
    except ValueError as exc:
        raise CLIError(f"--position/--look-at/--up: {exc}") from None


def _target_camera(field, args):
    """The novel-view camera of ``render``: pose from --position/--look-at, intrinsics from the reference."""
    from .cameras import Camera, focal_from_hfov

    ref = field.cameras.reference
    width, height = args.size if args.size else (ref.width, ref.height)
    sx = width / ref.width
    if args.fx is not None and args.hfov is not None:
        raise CLIError("give --fx or --hfov, not both")
    if args.fx is not None:
        fx = args.fx
    elif args.hfov is not None:
        if not 0 < args.hfov < 180:
            raise CLIError(f"--hfov {args.hfov}: must be in (0, 180) degrees")
        fx = focal_from_hfov(width, args.hfov)
    else:
        fx = ref.fx * sx
    fy = fx * (ref.fy / ref.fx)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    position = args.position
    if args.look_at is not None:
        return look_at_camera(position, args.look_at, up=args.up, width=width, height=height, fx=fx, fy=fy, cx=cx,
                              cy=cy)
    return Camera(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy, position=position)


def _write_render(res, path: Path, *, exr: bool) -> dict[str, Any]:
    save_png(path, res.color)
    entry: dict[str, Any] = {"png": str(path), "coverage": res.coverage, "holes": res.num_holes}
    if exr:
        exr_path = path.with_suffix(".exr")
        save_exr_image(exr_path, res.color, res.depth, res.mask)
        entry["exr"] = str(exr_path)
    return entry


def cmd_render(ctx: Context, args) -> dict[str, Any]:
    from .rendering import Renderer, _capture_time

    field, _ = load_field_any(ctx, args.input, grid_args=None)
    renderer = Renderer(field)
    opts = dict(blend=args.blend, fill_holes=args.fill_holes, soft_depth=args.soft_depth)
    n = len(field.cameras)
    jobs: list[tuple[str, Any, float | None]] = []  # (file stem, camera, time)
    if args.position is not None:
        if args.view is not None:
            raise CLIError("give --view (an original view) or --position (a novel pose), not both")
        cam = _target_camera(field, args)
        kind = "novel"
        base = [("novel", cam)]
    else:
        if args.look_at is not None or args.size or args.fx is not None or args.hfov is not None:
            raise CLIError("--look-at, --size, --fx and --hfov describe a novel view: add --position X,Y,Z")
        view = args.view if args.view is not None else str(default_view(field.cameras))
        if view == "all":
            ids = list(range(n))
        else:
            try:
                ids = [int(v) for v in view.split(",")]
            except ValueError:
                raise CLIError(f"--view {view!r}: expected a camera index, a comma list or 'all'") from None
        bad = [k for k in ids if not 0 <= k < n]
        if bad:
            raise CLIError(f"--view {bad[0]}: the field has cameras 0..{n - 1}")
        kind = "original"
        base = [(f"view_{k:03d}", field.cameras[k]) for k in ids]
    if args.times is not None and args.time is not None:
        raise CLIError("give --time or --times, not both")
    if args.times is not None:
        start, stop, step = args.times
        count = int(math.floor((stop - start) / step + 1e-9)) + 1
        if count < 1:
            raise CLIError(f"--times {start}:{stop}:{step} is empty")
        if count > 100000:
            raise CLIError(f"--times {start}:{stop}:{step} gives {count} frames; at most 100000")
        times = [start + i * step for i in range(count)]
        for stem, cam in base:
            for i, t in enumerate(times):
                jobs.append((f"{stem}_t{i:05d}", cam, t))
    else:
        for stem, cam in base:
            if args.time is not None:
                t = args.time
            elif kind == "original":
                t = _capture_time(field, cam.index, args.frame) if field.num_frames > 1 or \
                    field.grid.time_subdivisions > 1 else None
            else:
                t = float(args.frame)
            jobs.append((stem, cam, t))
    if field.num_frames > 1 or args.frame:
        if not 0 <= args.frame < field.num_frames:
            raise CLIError(f"--frame {args.frame}: the field has frames 0..{field.num_frames - 1}")
    single = len(jobs) == 1
    if args.output:
        out = Path(args.output)
    else:
        out = Path("render.png") if single else Path("renders")
    if single and out.suffix.lower() != ".png":
        if out.suffix:
            raise CLIError(f"-o {out}: a single view is written as PNG (use a .png name, --exr adds an .exr)")
        out = out / f"{jobs[0][0]}.png"
    images = []
    with ctx.stage("render", f"rendering {len(jobs)} view(s) on {field.device}"):
        for stem, cam, t in ctx.progress(jobs, desc="render", total=len(jobs), unit="view"):
            res = renderer.render(cam, time=t, **opts)
            path = out if single else out / f"{stem}.png"
            entry = _write_render(res, path, exr=args.exr)
            entry.update({"time": t, "camera": cam.index, "position": cam.position.tolist()})
            images.append(entry)
    if not single:
        (out / "renders.json").write_text(dump_json({"images": images}, indent=1) + "\n")
    return {"input": args.input, "kind": kind, "field": field_summary(field), "output": str(out), "images": images,
            "seconds_per_view": ctx.timings["render"] / max(1, len(jobs))}


def _parse_modes(text: str) -> list[str]:
    from .reduction import MODES

    if text in ("all", ""):
        return list(MODES)
    if text == "none":
        return []
    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise CLIError(f"--modes: unknown reduction mode(s) {bad}; choose from {list(MODES)}, 'all' or 'none'")
    return modes


def _parse_views(text: str, n: int) -> list[int]:
    if text == "all":
        return list(range(n))
    try:
        ids = [int(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"--views {text!r}: expected 'all' or a comma list of camera indices") from None
    bad = [k for k in ids if not 0 <= k < n]
    if bad:
        raise CLIError(f"--views: camera {bad[0]} is outside 0..{n - 1}")
    return ids


def default_view(cameras) -> int:
    """The camera nearest the array centre (ties: the lowest index)."""
    d = np.linalg.norm(cameras.positions - cameras.positions.mean(axis=0), axis=1)
    return int(np.argmin(d))


def _needs_classes(mode: str) -> bool:
    return mode in ("median-lambertian", "adaptive")


def _evaluation_row(ev, **extra) -> dict[str, Any]:
    """An :class:`froxwarp.evaluate.Evaluation` as the CLI's summary row (means, minima, per view)."""
    per_view = [dataclasses.asdict(s) for s in ev.scores]
    seconds = [s.seconds for s in ev.scores if s.seconds is not None]
    return {
        **extra,
        "views": len(ev.scores),
        "ssim_mean": ev.mean_ssim, "ssim_min": ev.min_ssim,
        "psnr_mean": ev.mean_psnr, "psnr_min": ev.min_psnr,
        "coverage_mean": float(np.mean([s.coverage for s in ev.scores])) if ev.scores else float("nan"),
        "holes": ev.total_holes,
        "render_seconds_per_view": float(np.mean(seconds)) if seconds else None,
        "per_view": per_view,
    }


def reduce_all(ctx: Context, field, modes: Sequence[str], cls) -> dict[str, Any]:
    """``{"full": field, mode: reduced field, ...}`` (the classification is shared by the modes needing it)."""
    from .reduction import reduce

    fields = {"full": field}
    with ctx.stage("reduce", f"reducing ({', '.join(modes)})" if modes else None):
        for m in modes:
            fields[m] = reduce(field, m, classification=cls if _needs_classes(m) else None)
    return fields


def evaluate_round_trip(ctx: Context, fields: dict[str, Any], lf, views: list[int], *,
                        frame: int = 0) -> dict[str, dict]:
    """Protocol (a) of :mod:`froxwarp.evaluate` for every field: render the original views, score them."""
    from . import evaluate

    full = fields["full"]
    results: dict[str, dict] = {}
    bar = ctx.progress(desc=f"round trip ({len(views)} views per field)", total=len(fields), unit="field")
    try:
        for name, f in fields.items():
            ev = evaluate.round_trip(f, lf, frame=frame, cameras=views, method=name)
            results[name] = _evaluation_row(
                ev, mode=name, rays=f.num_rays, froxels=f.num_froxels,
                kept_fraction=f.num_rays / max(1, full.num_rays),
                kept_fraction_of_capture=f.num_rays / max(1, full.input_rays),
                bytes=f.nbytes, reduce_seconds=f.info.get("reduction", {}).get("seconds", 0.0))
            bar.update(1)
    finally:
        bar.close()
    return results


def evaluate_holdout(ctx: Context, lf, holdouts: Sequence[int], args, *, modes: Sequence[str] = ("adaptive",),
                     keep: Callable[[str, Any], None] | None = None) -> dict[str, Any]:
    """Protocol (b) of :mod:`froxwarp.evaluate` (leave-one-out) for the full field, each of ``modes`` and DIBR.

    ``keep(method, RenderResult)`` receives the renders of the first held-out camera (for report images).
    """
    from . import evaluate
    from .dibr import DibrRenderer
    from .reduction import reduce
    from .rendering import Renderer

    n = lf.num_cameras
    if n < 2:
        raise CLIError("leave-one-out needs at least 2 cameras")
    bad = [k for k in holdouts if not 0 <= k < n]
    if bad:
        raise CLIError(f"--holdout {bad[0]}: the light field has cameras 0..{n - 1}")
    holdouts = list(holdouts)
    first = holdouts[0]
    ckw = _classify_kwargs(args)
    out: dict[str, Any] = {"camera": first, "cameras": holdouts, "position": lf.cameras[first].position.tolist(),
                           "methods": {}}

    def recorder(name: str, mode: str | None):
        order = iter(holdouts)
        rays: list[int] = []

        def fn(f):
            k = next(order)
            if mode is not None:
                f = reduce(f, mode, **(ckw if _needs_classes(mode) else {}))
            rays.append(f.num_rays)
            if keep is not None and k == first:
                keep(name, Renderer(f).render(lf.cameras[k]))
            return f

        fn.__name__ = mode or "full"
        return fn, rays

    with ctx.stage("holdout", f"leave-one-out: camera(s) {', '.join(map(str, holdouts))}"):
        bar = ctx.progress(desc="leave-one-out", total=1 + len(modes), unit="method")
        try:
            for i, mode in enumerate([None, *modes]):
                name = f"froxels ({mode or 'full'})"
                fn, rays = recorder(name, mode)
                evs = evaluate.leave_one_out(lf, cameras=holdouts, reduce=fn, device=ctx.device, baseline=i == 0)
                out["methods"][name] = _loo_row(evs["froxwarp"], rays=int(round(float(np.mean(rays)))))
                if i == 0:
                    dibr_row = _loo_row(evs["dibr"], rays=lf.num_rays * (n - 1) // n)
                bar.update(1)
        finally:
            bar.close()
        out["methods"]["DIBR (4 views)"] = dibr_row
        if keep is not None:
            keep("DIBR (4 views)", DibrRenderer(lf, device=ctx.device).render(lf.cameras[first], exclude=[first]))
    return out


def _loo_row(ev, *, rays: int) -> dict[str, Any]:
    row = _evaluation_row(ev, rays=rays)
    row.update(ssim=row["ssim_mean"], psnr=row["psnr_mean"], coverage=row["coverage_mean"],
               render_seconds=row["render_seconds_per_view"])
    return row


def cmd_eval(ctx: Context, args) -> dict[str, Any]:
    from .classification import classify
    from .io.store import load_field

    with ctx.stage("load", f"reading {args.input}"):
        lf = load_lightfield_any(args.input)
    if args.field:
        with ctx.stage("load", f"loading {args.field}"):
            field = load_field(args.field, device=ctx.device)
        if field.reduction is not None:
            raise CLIError(f"{args.field}: is reduced ({field.reduction}); eval needs the full field")
        if field.cameras != lf.cameras or field.input_rays != lf.num_rays:
            raise CLIError(f"{args.field}: was not made from {args.input} (cameras or ray counts differ)")
    else:
        field = froxelize_with_progress(ctx, lf)
    modes = _parse_modes(args.modes)
    views = _parse_views(args.views, lf.num_cameras)
    cls = None
    if any(m in ("median-lambertian", "adaptive") for m in modes):
        with ctx.stage("classify", f"classifying ({args.method})"):
            cls = classify(field, assign=False, **_classify_kwargs(args))
    result: dict[str, Any] = {"input": args.input, "lightfield": lightfield_summary(lf), "field": field_summary(field)}
    if cls is not None:
        result["classification"] = cls.to_dict()
    fields = reduce_all(ctx, field, modes, cls)
    with ctx.stage("round_trip", f"round trip: {len(views)} view(s) x {len(fields)} field(s)"):
        result["round_trip"] = evaluate_round_trip(ctx, fields, lf, views, frame=args.frame)
    if args.holdout != "none":
        if args.holdout == "auto":
            holdouts = [default_view(lf.cameras)]
        else:
            holdouts = _parse_views(args.holdout, lf.num_cameras)
        loo_modes = ("adaptive",) if "adaptive" in modes else tuple(modes[:1])
        lf_frame = lf if lf.num_frames == 1 else lf.frames(slice(args.frame, args.frame + 1))
        result["leave_one_out"] = evaluate_holdout(ctx, lf_frame, holdouts, args, modes=loo_modes)
    if not args.per_view:
        for r in [*result["round_trip"].values(), *result.get("leave_one_out", {}).get("methods", {}).values()]:
            r.pop("per_view", None)
    if not ctx.json:
        _print_eval_table(ctx, result)
    return result


def _fmt_psnr(p) -> str:
    return "inf" if p is None or (isinstance(p, float) and math.isinf(p)) else f"{p:.2f}"


def _print_eval_table(ctx: Context, result: dict) -> None:
    lines = ["", f"{'mode':<20} {'rays':>12} {'kept':>8} {'SSIM mean':>10} {'SSIM min':>9} {'PSNR mean':>10}"]
    for name, r in result["round_trip"].items():
        lines.append(f"{name:<20} {r['rays']:>12,} {100 * r['kept_fraction']:>7.2f}% {r['ssim_mean']:>10.4f} "
                     f"{r['ssim_min']:>9.4f} {_fmt_psnr(r['psnr_mean']):>10}")
    loo = result.get("leave_one_out")
    if loo:
        lines += ["", f"leave-one-out, camera {loo['camera']}:"]
        for name, r in loo["methods"].items():
            lines.append(f"  {name:<22} SSIM {r['ssim']:.4f}  PSNR {_fmt_psnr(r['psnr'])} dB  coverage "
                         f"{100 * r['coverage']:.1f} %")
    print("\n".join(lines), file=ctx.stdout)


def _median_time(fn: Callable[[], Any], repeats: int, device) -> tuple[float, Any]:
    import warp as wp

    times, out = [], None
    for _ in range(repeats):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        out = fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def cmd_bench(ctx: Context, args) -> dict[str, Any]:
    if args.suite:
        return _bench_suite(ctx, args)
    from .classification import classify
    from .dibr import DibrRenderer
    from .transform import froxelize, upload
    from .reduction import MODES, reduce
    from .rendering import Renderer

    if args.input:
        with ctx.stage("load", f"reading {args.input}"):
            lf = load_lightfield_any(args.input)
    else:
        with ctx.stage("scene", f"rendering the classroom ({args.rows}x{args.cols}, {args.width}x{args.height})"), \
                scene_rendering():
            from .scenes import render_classroom

            lf = render_classroom(rows=args.rows, cols=args.cols, width=args.width, height=args.height,
                                  progress=ctx.show_progress).lightfield
    dev = ctx.device
    resident = upload(lf, dev)
    lf.invalid_counts()
    ctx.log(f"warming up (compiles or loads the Warp kernels) on {dev} ...")
    t0 = time.perf_counter()
    field = froxelize(resident)
    cls = classify(field, assign=False)
    reduced = {m: reduce(field, m, classification=cls) for m in MODES}
    target = lf.cameras[default_view(lf.cameras)]
    Renderer(field).render(target)
    dibr_r = DibrRenderer(lf, device=dev)
    dibr_r.render(target, exclude=[target.index])
    warmup = time.perf_counter() - t0
    r = args.repeats
    stages: dict[str, float] = {}
    bar = ctx.progress(desc="bench", total=4 + 2 * len(MODES), unit="stage")
    stages["froxelize"], field = _median_time(lambda: froxelize(resident), r, dev)
    bar.update(1)
    stages["classify"], cls = _median_time(lambda: classify(field, assign=False), r, dev)
    bar.update(1)
    for m in MODES:
        stages[f"reduce {m}"], reduced[m] = _median_time(lambda m=m: reduce(field, m, classification=cls), r, dev)
        bar.update(1)
    rend = Renderer(field)
    stages["render full"], _ = _median_time(lambda: rend.render(target), r, dev)
    bar.update(1)
    for m in MODES:
        rr = Renderer(reduced[m])
        rr.render(target)
        stages[f"render {m}"], _ = _median_time(lambda rr=rr: rr.render(target), r, dev)
        bar.update(1)
    stages["dibr 4 views"], _ = _median_time(lambda: dibr_r.render(target, exclude=[target.index]), r, dev)
    bar.update(1)
    bar.close()
    result = {
        "device": str(dev), "lightfield": lightfield_summary(lf), "froxels": field.num_froxels, "repeats": r,
        "warmup_seconds": warmup, "seconds": stages,
        "rays_per_second_froxelize": lf.num_rays / max(stages["froxelize"], 1e-12),
        "rays_kept": {m: reduced[m].num_rays for m in MODES}, "environment": environment(dev),
    }
    if not ctx.json:
        lines = [f"{lf.num_rays:,} rays, {field.num_froxels:,} froxels on {dev} (median of {r}; warm-up "
                 f"{warmup:.2f} s)"]
        lines += [f"  {k:<28} {v * 1e3:10.2f} ms" for k, v in stages.items()]
        lines.append(f"  froxelize throughput          {result['rays_per_second_froxelize'] / 1e6:10.2f} M rays/s")
        print("\n".join(lines), file=ctx.stdout)
    return result


def _bench_suite(ctx: Context, args) -> dict[str, Any]:
    import importlib

    name = args.suite if args.suite.endswith("_bench") else f"{args.suite}_bench"
    try:
        module = importlib.import_module(f"benchmarks.{name}")
    except ImportError:
        raise CLIError(f"--suite {args.suite}: benchmarks.{name} is not importable (run from the repository root, "
                       "where benchmarks/ lives)") from None
    dev = ctx.device
    argv = ["--device", "cuda" if dev.is_cuda else "cpu", *shlex.split(args.suite_args)]
    with ctx.stage("suite", f"running benchmarks.{name} {' '.join(argv)}"):
        code = module.main(argv)
    if code:
        raise CLIError(f"benchmarks.{name} exited with status {code}")
    return {"suite": name, "argv": argv, "exit_code": int(code or 0)}


def cmd_ply(ctx: Context, args) -> dict[str, Any]:
    from .classification import classify
    from .io.ply import export_ply

    field, _ = load_field_any(ctx, args.input, grid_args=None)
    if args.classify:
        if field.reduction is not None and field.classes is None:
            raise CLIError(f"{args.input}: a reduced field without classes cannot be classified")
        if field.reduction is None:
            with ctx.stage("classify", f"classifying ({args.method})"):
                classify(field, assign=True, **_classify_kwargs(args))
    out = Path(args.output) if args.output else Path(args.input).with_suffix(".ply")
    with ctx.stage("ply", f"writing {out}"):
        out.parent.mkdir(parents=True, exist_ok=True)
        vertices = export_ply(out, field, binary=not args.ascii, include_background=args.include_background,
                              background_depth=args.background_depth)
    return {"output": str(out), "vertices": vertices, "froxels": field.num_froxels,
            "classes": field.classes is not None}


def cmd_info(ctx: Context, args) -> dict[str, Any]:
    from .io.store import FIELD_FORMAT, load_field

    path = Path(args.input)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if path.is_file() and path.suffix.lower() != ".json" and store_format(path) in (FIELD_FORMAT, None):
        field = load_field(path, device="cpu")
        result = {"kind": "froxel field", "path": str(path), "field": field_summary(field),
                  "file_bytes": path.stat().st_size}
        rep = field.info.get("reduction")
        if rep:
            result["reduction"] = rep
        text = repr(field)
    else:
        lf = load_lightfield_any(path)
        result = {"kind": "light field", "path": str(path), "lightfield": lightfield_summary(lf),
                  "cameras": lf.cameras.to_dict()}
        text = repr(lf) + "\n" + repr(lf.cameras)
    if not ctx.json:
        print(text, file=ctx.stdout)
    return result


# =================================================================================================
# Demo
# =================================================================================================


def environment(device) -> dict[str, Any]:
    import warp as wp

    from . import __version__

    env = {"froxwarp": __version__, "warp": wp.__version__, "numpy": np.__version__,
           "python": platform.python_version(), "platform": platform.platform(), "device": str(device),
           "device_name": getattr(device, "name", str(device)), "cpu_count": os.cpu_count()}
    try:
        model = [ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")]
        if model:
            env["cpu"] = model[0]
    except OSError:
        env["cpu"] = platform.processor() or platform.machine()
    return env


def run_demo(ctx: Context, args) -> dict[str, Any]:
    """The whole pipeline on the classroom scene into ``args.output`` (see ``froxwarp demo --help``)."""
    from . import report as rep
    from .accuracy import material_confusion
    from .classification import classify
    from .io.ply import export_ply
    from .io.store import save_field, save_lightfield
    from .reduction import MODES
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise CLIError(f"-o {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "report.json").is_file():
        raise CLIError(f"-o {out}: is a non-empty folder that holds no froxwarp report; choose a new or empty folder")
    for sub in ("inputs", "figures", "renders", "novel"):  # images of an earlier run (e.g. a larger array)
        for old in (out / sub).glob("*.png") if (out / sub).is_dir() else ():
            old.unlink()
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    dev = ctx.device
    size = f"{args.rows}x{args.cols} cameras, {args.width}x{args.height} px"
    with ctx.stage("scene", f"rendering the classroom ({size})"), scene_rendering():
        from .scenes import render_classroom

        sr = render_classroom(rows=args.rows, cols=args.cols, width=args.width, height=args.height,
                              spacing=args.spacing, hfov_deg=args.hfov, seed=args.seed, noise_sigma=args.noise,
                              supersample=args.supersample, cache=not args.no_cache, progress=ctx.show_progress)
    lf = sr.lightfield
    cams = lf.cameras
    view = default_view(cams) if args.view is None else args.view
    holdout = view if args.holdout is None else args.holdout
    for name, k in (("--view", view), ("--holdout", holdout)):
        if not 0 <= k < len(cams):
            raise CLIError(f"{name} {k}: the array has cameras 0..{len(cams) - 1}")

    images: dict[str, Any] = {}
    with ctx.stage("images", None):
        images["inputs"] = [
            {"camera": k, "row": cams.row_col(k)[0], "col": cams.row_col(k)[1],
             "png": rep.relpath(save_png(out / "inputs" / f"cam_{k:03d}.png", lf.color[0, k]), out)}
            for k in range(len(cams))
        ]

    field = froxelize_with_progress(ctx, lf)
    with ctx.stage("classify", f"classifying {field.num_froxels:,} froxels ({args.method})"):
        cls = classify(field, assign=True, **_classify_kwargs(args))
    for w in cls.warnings:
        ctx.log(f"warning: {w}")
    from .analysis import class_distribution, example_froxels, fristogram

    with ctx.stage("analysis", "fristogram, class distribution, example froxels"):
        fr_cam = fristogram(field, "cameras")
        fr_rays = fristogram(field, "rays")
        dist = class_distribution(field, cls, label=lf.name)
        examples = example_froxels(field, cls)
        confusion, confusion_objects = {}, []
        for method in ("paper", "robust", "aware"):
            c = cls if method == args.method else classify(field, assign=False, **{**_classify_kwargs(args),
                                                                                  "method": method})
            mc = material_confusion(field, c, sr)
            confusion_objects.append(mc)
            confusion[method] = {"counts": c.counts, "balanced_accuracy": mc.balanced_accuracy, "tpr": mc.tpr,
                                 "tnr": mc.tnr, "balanced_accuracy_rays": mc.balanced_accuracy_rays,
                                 "kinds": mc.kinds, "warnings": c.warnings}
        field.classes = cls.classes
    with ctx.stage("figures", "figures"):
        from . import plots

        figs = write_stats_figures(out / "figures", field, fr_cam, fr_rays, dist, cls, examples, label=lf.name)
        figs["material_classes"] = save_plot(plots.plot_material_classes(confusion_objects),
                                             out / "figures" / "material_classes.png")
    images["figures"] = {k: rep.relpath(v, out) for k, v in figs.items()}

    from .rendering import Renderer

    fields = reduce_all(ctx, field, list(MODES), cls)
    with ctx.stage("round_trip", f"round trip: {len(cams)} views x {len(fields)} fields"):
        round_trip = evaluate_round_trip(ctx, fields, lf, list(range(len(cams))))
    with ctx.stage("figures", None):
        from . import plots

        rows = [{"mode": k, "kept_percent": 100 * v["kept_fraction_of_capture"], "ssim": v["ssim_mean"]}
                for k, v in round_trip.items()]
        images["figures"]["reduction"] = rep.relpath(
            save_plot(plots.plot_reduction(rows), out / "figures" / "reduction.png"), out)
    gain = args.diff_gain
    truth = lf.color[0, view]
    images["renders"] = {}
    with ctx.stage("images", None):
        images["renders_input"] = rep.relpath(save_png(out / "renders" / "input.png", truth), out)
        for name, f in fields.items():
            res = Renderer(f).render(cams[view])
            slug = rep.slug(name)
            images["renders"][name] = {
                "render": rep.relpath(save_png(out / "renders" / f"{slug}.png", res.color), out),
                "diff": rep.relpath(save_png(out / "renders" / f"{slug}_diff.png",
                                             rep.difference_image(res.color, truth, gain=gain)), out),
            }
        images["colorbar"] = rep.relpath(rep.save_colorbar(out / "renders" / "colorbar.png", gain=gain), out)

    loo_images: dict[str, Any] = {}
    truth_h = lf.color[0, holdout]

    def keep_loo(name, res):
        slug = "loo_" + rep.slug(name)
        loo_images[name] = {
            "render": rep.relpath(save_png(out / "novel" / f"{slug}.png", res.color), out),
            "diff": rep.relpath(save_png(out / "novel" / f"{slug}_diff.png",
                                         rep.difference_image(res.color, truth_h, gain=gain)), out),
        }

    loo = evaluate_holdout(ctx, lf, [holdout], args, modes=("adaptive",), keep=keep_loo)
    images["leave_one_out"] = {"truth": rep.relpath(save_png(out / "novel" / "loo_truth.png", truth_h), out),
                               "methods": loo_images}

    novel = demo_novel_views(ctx, fields, lf, sr, out, gain=gain)
    images["novel"] = novel.pop("images")

    data_files = {}
    if args.save_data:
        with ctx.stage("save", "saving the light field, fields and PLY"):
            (out / "data").mkdir(exist_ok=True)
            save_lightfield(out / "data" / "classroom.lightfield", lf)
            save_field(out / "data" / "classroom.froxel", field)
            data_files["lightfield"] = "data/classroom.lightfield"
            data_files["field"] = "data/classroom.froxel"
            data_files["ply"] = "data/classroom.ply"
            data_files["ply_vertices"] = export_ply(out / "data" / "classroom.ply", field)
    total = time.perf_counter() - wall0
    report = {
        "title": "froxwarp demo: the classroom light field",
        "scene": {**lightfield_summary(lf), "seed": args.seed, "noise_sigma": args.noise, "cached": sr.cached,
                  "spacing_m": args.spacing, "hfov_deg": args.hfov, "view": view, "holdout": holdout,
                  "materials": {kind: int(len(sr.material_ids_of_kind(kind))) for kind in
                                ("diffuse", "glossy", "metal", "emissive")}},
        "field": field_summary(field),
        "grid": {"disparity_limit_depth_m": field.grid.disparity_limit_depth, "baseline_m": field.grid.baseline,
                 "froxel_width_at_3m_m": float(field.grid.froxel_width(3.0)),
                 "froxel_depth_at_3m_m": float(field.grid.froxel_depth(3.0))},
        "fristogram": fr_cam.to_dict(), "fristogram_rays": fr_rays.to_dict(),
        "classification": cls.to_dict(), "class_distribution": dist.to_dict(), "example_froxels": examples,
        "material_confusion": confusion,
        "round_trip": round_trip, "leave_one_out": loo, "novel_views": novel,
        "diff_gain": gain, "images": images, "data": data_files,
        "timings": dict(ctx.timings), "total_seconds": total, "environment": environment(dev),
        "command": "froxwarp demo " + " ".join(getattr(args, "_argv", [])),
    }
    with ctx.stage("report", "writing the report"):
        (out / "report.json").write_text(dump_json(report, indent=1) + "\n")
        index = rep.write_report(out, report)
    report["timings"] = dict(ctx.timings)
    result = {"output": str(out), "index": str(index), "report_json": str(out / "report.json"),
              "total_seconds": time.perf_counter() - wall0,
              "round_trip": {k: {kk: v[kk] for kk in ("rays", "kept_fraction", "ssim_mean", "psnr_mean")}
                             for k, v in round_trip.items()},
              "leave_one_out": {k: {"ssim": v["ssim"], "psnr": v["psnr"]} for k, v in loo["methods"].items()},
              "novel_views": {p: {k: {kk: v.get(kk) for kk in ("ssim", "psnr", "coverage")}
                                  for k, v in e["methods"].items()} for p, e in novel["poses"].items()},
              "timings": dict(ctx.timings)}
    if not ctx.json:
        print(f"report: {index.resolve()}  ({result['total_seconds']:.1f} s)", file=ctx.stdout)
    return result


def demo_novel_views(ctx: Context, fields: dict[str, Any], lf, sr, out: Path, *, gain: float) -> dict[str, Any]:
    """Novel poses where no capture camera is: the array centre (interpolation) and a pose beyond the
    array's edge (extrapolation), both scored against pyrender ground truth, and a pose moved into the
    room and turned (no ground truth: froxels vs DIBR side by side)."""
    from . import evaluate
    from . import report as rep
    from .cameras import CameraArray
    from .dibr import DibrRenderer
    from .rendering import Renderer

    with scene_rendering():
        from .scenes import render_scene
    cams = lf.cameras
    ref = cams.reference
    renderers = {"froxels (full)": Renderer(fields["full"])}
    if "adaptive" in fields:
        renderers["froxels (adaptive)"] = Renderer(fields["adaptive"])
    dibr_r = DibrRenderer(lf, device=ctx.device)
    result: dict[str, Any] = {"poses": {}}
    images: dict[str, Any] = {}
    x_edge = float(cams.positions[:, 0].max())
    step = float(cams.spacing[0]) if cams.spacing[0] > 0 else 0.07
    poses = [
        ("array centre", np.zeros(3), None),
        ("beyond the array edge", np.array([x_edge + 1.5 * step, -0.5 * step, 0.0]), None),
        ("forward and turned", np.array([0.12, -0.08, 0.3]), np.array([0.0, 0.0, 4.0])),
    ]
    with ctx.stage("novel", "novel views"):
        for pose, eye, look_at in ctx.progress(poses, desc="novel views", total=len(poses), unit="pose"):
            slug_p = rep.slug(pose)
            entry: dict[str, Any] = {"position": eye.tolist(), "methods": {}}
            imgs: dict[str, Any] = {"truth": None, "methods": {}}
            gt = None
            if look_at is None:
                # ground truth: pyrender, a 1x1 array at the pose with the reference intrinsics
                cam = ref.with_(position=eye)
                gt_cams = CameraArray(1, 1, width=ref.width, height=ref.height, fx=ref.fx, fy=ref.fy, cx=ref.cx,
                                      cy=ref.cy, positions=eye[None, :])
                with scene_rendering():
                    gt_color, gt_depth, _ = render_scene(sr.scene, gt_cams, progress=False)
                gt = (gt_color[0, 0], gt_depth[0, 0])
                entry["ground_truth"] = "pyrender"
                imgs["truth"] = rep.relpath(save_png(out / "novel" / f"{slug_p}_truth.png", gt[0]), out)
            else:
                cam = look_at_camera(eye, look_at, width=ref.width, height=ref.height, fx=ref.fx)
                entry["look_at"] = look_at.tolist()
                entry["ground_truth"] = None
            methods = [(name, lambda r=r: r.render(cam)) for name, r in renderers.items()]
            if gt is None:
                methods.append(("froxels (full, holes filled)",
                                lambda: renderers["froxels (full)"].render(cam, fill_holes=True)))
            methods.append(("DIBR (4 views)", lambda: dibr_r.render(cam, views=4)))
            for name, fn in methods:
                t0 = time.perf_counter()
                res = fn()
                sec = time.perf_counter() - t0
                slug = f"{slug_p}_{rep.slug(name)}"
                im = {"render": rep.relpath(save_png(out / "novel" / f"{slug}.png", res.color), out)}
                if gt is not None:
                    score = evaluate.score_view(res, gt[0], gt[1], seconds=sec)
                    entry["methods"][name] = {"ssim": score.ssim, "psnr": score.psnr, "coverage": score.coverage,
                                              "holes": score.holes, "render_seconds": sec}
                    im["diff"] = rep.relpath(save_png(out / "novel" / f"{slug}_diff.png",
                                                      rep.difference_image(res.color, gt[0], gain=gain)), out)
                else:
                    entry["methods"][name] = {"coverage": res.coverage, "render_seconds": sec}
                imgs["methods"][name] = im
            result["poses"][pose] = entry
            images[pose] = imgs
    result["images"] = images
    return result


def cmd_demo(ctx: Context, args) -> dict[str, Any]:
    return run_demo(ctx, args)


# =================================================================================================
# Parser
# =================================================================================================

_EPILOG = """\
units: metres (positions, depth, spacing), pixels (image sizes, focal lengths), frames (time),
colours 0-255 for thresholds (the 8-bit scale), SSIM in [0, 1], PSNR in dB.
exit codes: 0 ok; 1 internal error (a bug: rerun with --debug and report it) or system error (disk
full); 2 usage error or bad input (missing/corrupted file, invalid value); 3 device unavailable
(--device cuda without a GPU, or no offscreen OpenGL/EGL for rendering the scene); 130 interrupted.
examples:
  froxwarp demo                                  # whole pipeline -> froxwarp-demo/index.html
  froxwarp scene -o classroom.lightfield         # 4x4 cameras at 320x200
  froxwarp froxelize classroom.lightfield        # -> classroom.froxel
  froxwarp froxelize --exr-folder nerf_views/ --cameras cameras.json -o nerf.froxel
  froxwarp stats classroom.froxel                # -> classroom-stats/ (figures + stats.json)
  froxwarp reduce classroom.froxel --mode adaptive
  froxwarp render classroom.adaptive.froxel --view all -o renders/
  froxwarp render classroom.froxel --position 0,0,0.5 --look-at 0,0,4 -o novel.png
  froxwarp eval classroom.lightfield --json
"""


def build_parser() -> argparse.ArgumentParser:
    common = _common_parser()
    parser = argparse.ArgumentParser(
        prog="froxwarp",
        description="Froxel-centred light fields on NVIDIA Warp: light field -> froxels -> classes -> "
                    "reduced rays -> rendered views.",
        epilog=_EPILOG, formatter_class=_Formatter,
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"froxwarp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add(name: str, help_text: str, description: str, func) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=description, parents=[common], formatter_class=_Formatter,
                           epilog=_EPILOG.split("examples:")[0])
        p.set_defaults(func=func)
        return p

    # scene
    p = add("scene", "render the classroom scene to a light field",
            "Render the pyrender classroom (lambertian walls, glossy desks, metal, glints, windows) for a planar "
            "camera array and write the light field: colour uint8 and planar depth in metres (inf = background).",
            cmd_scene)
    p.add_argument("-o", "--output", default="classroom.lightfield",
                   help="output: a .lightfield file, or a folder for --format exr/hci")
    p.add_argument("--format", choices=("auto", "lightfield", "exr", "hci"), default="auto",
                   help="auto: .lightfield suffix -> froxwarp store file, otherwise an EXR folder "
                        "(frame0000_cam000.exr ...); hci: HCI benchmark folder (one frame)")
    _add_scene_options(p, defaults=DEMO_SIZE)
    g = p.add_argument_group("light-field video (5D)")
    g.add_argument("--frames", type=_positive_int, default=1, help="frames of the animated classroom (1 = still)")
    g.add_argument("--frame-rate", type=_positive_float, default=24.0, help="frames per second")
    g.add_argument("--subframes", choices=("none", "columns"), default="none",
                   help="columns: camera column j triggers at j/cols of a frame (the paper's sub-framing)")
    p.add_argument("--compress", action="store_true", help="deflate the .lightfield members (smaller, slower)")
    p.add_argument("--overwrite", action="store_true", help="replace views already in an EXR output folder")
    p.add_argument("--cameras-out", metavar="JSON", help="also write the camera array as JSON (for --cameras)")
    p.add_argument("--materials-out", metavar="NPZ", help="also write per-pixel material ids and kinds (.npz)")

    # froxelize
    p = add("froxelize", "light field -> froxel field (.froxel)",
            "Transform a light field into its froxel-centred representation and save it as a .froxel file. "
            "Inputs: a .lightfield file, a froxwarp EXR folder (frame*_cam*.exr), an HCI benchmark folder, a "
            "capture folder (EXR views + cameras.json sidecar, docs/CAPTURE_FORMAT.md: what the Blender capture "
            "script writes), or foreign EXR views (Blender renders, NeRF colour + planar depth in metres) with "
            "--exr-folder and --cameras.", cmd_froxelize)
    p.add_argument("input", nargs="?",
                   help="light field: .lightfield file, EXR folder, HCI folder, or capture folder / its cameras.json")
    p.add_argument("-o", "--output", help="output .froxel file (default: next to the input, suffix .froxel)")
    g = p.add_argument_group("foreign EXR views (depth maps produced elsewhere, e.g. by a NeRF)")
    g.add_argument("--exr-folder", metavar="DIR",
                   help="one .exr per camera (sorted by name, numbers as numbers: camera k = row*cols + col), or "
                        "one subfolder per frame of them; channels R,G,B (linear 0-1) and planar depth Z / "
                        "Depth.Z / Depth.V in metres")
    g.add_argument("--cameras", metavar="JSON",
                   help="camera array JSON: {rows, cols, width, height, spacing (m), fx (px) or hfov_deg, "
                        "[fy, cx, cy, positions, trigger_offsets]} or the output of scene --cameras-out")
    g.add_argument("--depth-channel", help="name of the planar-depth channel (default: found automatically)")
    g.add_argument("--background-depth", type=_positive_float, default=None, metavar="M",
                   help="depths at or beyond M metres are background (inf); default 1e9 (Blender's 1e10)")
    g.add_argument("--frame-rate", type=_positive_float, default=None, help="frames per second of a video input")
    _add_grid_options(p)
    p.add_argument("--ply", metavar="PATH", help="also export the froxels as a PLY point cloud")
    p.add_argument("--compress", action="store_true", help="deflate the .froxel members (smaller, slower)")

    # stats
    p = add("stats", "fristogram, classes and ray charts -> figures + stats.json",
            "Classify the froxels and write the fristogram (froxels by distinct cameras, paper fig. 5), the "
            "class distribution over rays per froxel (fig. 6) and froxel ray charts (fig. 2) as PNG figures, "
            "and all numbers as stats.json.", cmd_stats)
    p.add_argument("input", help=".froxel file (or a light field, froxelized on the fly)")
    p.add_argument("--out-dir", help="folder for figures and stats.json (default: <input stem>-stats)")
    p.add_argument("-o", "--output", help="also save the classified field (.froxel with classes)")
    p.add_argument("--no-figures", action="store_true", help="numbers only (stats.json), no PNG figures")
    _add_classify_options(p)
    _add_grid_options(p)

    # reduce
    p = add("reduce", "reduce the rays of a froxel field",
            "Surface-aware ray reduction (paper section 4): mean-all / median-all keep one ray per froxel; "
            "median-lambertian keeps one ray for lambertian froxels and all rays otherwise; adaptive also keeps "
            "only the inlier median plus the outlier rays of outlier froxels.", cmd_reduce)
    p.add_argument("input", help=".froxel file (full field), or a light field")
    p.add_argument("--mode", choices=("mean-all", "median-all", "median-lambertian", "adaptive"), default="adaptive",
                   help="reduction mode")
    p.add_argument("-o", "--output", help="output .froxel (default: <input stem>.<mode>.froxel)")
    p.add_argument("--ply", metavar="PATH", help="also export the reduced froxels as a PLY point cloud")
    p.add_argument("--compress", action="store_true", help="deflate the .froxel members")
    _add_classify_options(p)

    # render
    p = add("render", "render original views, novel poses or times -> PNG (+EXR)",
            "Render views of a froxel field by splatting. Original views: --view K, a comma list or all. "
            "Novel views: --position X,Y,Z in metres (array frame: x right, y down, z forward; the array is the "
            "plane z = 0 centred at the origin), optionally --look-at and --up; intrinsics default to the "
            "reference camera's. Light-field video: --time T (frames) or a sequence --times START:STOP:STEP.",
            cmd_render)
    p.add_argument("input", help=".froxel file (full or reduced), or a light field")
    p.add_argument("-o", "--output", help="PNG file for one view (default render.png), folder for several "
                                          "(default renders/)")
    p.add_argument("--view", help="original view(s): camera index k = row*cols + col, a comma list, or 'all' "
                                  "(default: the camera nearest the array centre)")
    g = p.add_argument_group("novel view")
    g.add_argument("--position", type=_vector3, metavar="X,Y,Z", help="camera centre in metres")
    g.add_argument("--look-at", type=_vector3, metavar="X,Y,Z", help="point to look at (default: along +z)")
    g.add_argument("--up", type=_vector3, default="0,-1,0", metavar="X,Y,Z",
                   help="world up direction (y is down, so up is -y)")
    g.add_argument("--size", type=_size, metavar="WxH", help="image size in pixels (default: the capture size)")
    g.add_argument("--fx", type=_positive_float, help="focal length in pixels (default: reference camera, scaled)")
    g.add_argument("--hfov", type=_positive_float, help="horizontal field of view in degrees (instead of --fx)")
    g = p.add_argument_group("time (light-field video)")
    g.add_argument("--time", type=float, help="time in frames (float; sub-frames for sub-framed capture)")
    g.add_argument("--times", type=_time_range, metavar="START:STOP[:STEP]",
                   help="render a sequence of times (frames, STOP inclusive) into the output folder")
    g.add_argument("--frame", type=int, default=0, help="frame of the original views (video fields)")
    g = p.add_argument_group("splatting")
    g.add_argument("--blend", type=int, choices=(1, 2, 3, 4), default=4,
                   help="capture cameras blended per froxel (view-dependent colour)")
    g.add_argument("--soft-depth", type=_non_negative_float, default=None, metavar="R",
                   help="soft depth test: blend splats within relative depth R of the front (e.g. 0.01)")
    g.add_argument("--fill-holes", action="store_true", help="fill disocclusions from the surrounding background")
    p.add_argument("--exr", action="store_true",
                   help="also write <name>.exr: R,G,B (float, 0-1), Z (planar depth, metres, inf = none), "
                        "A (coverage)")

    # eval
    p = add("eval", "SSIM/PSNR: round trip per reduction mode, leave-one-out vs DIBR",
            "Measure quality against the input views: render every original view from the full field and "
            "each reduced field (SSIM, PSNR vs the captured view), and the leave-one-out novel view (froxelize "
            "without one camera, render it) against depth-image-based rendering from its 4 nearest views.",
            cmd_eval)
    p.add_argument("input", help="the light field (.lightfield, EXR or HCI folder)")
    p.add_argument("--field", help="a .froxel made from INPUT (default: froxelize INPUT)")
    p.add_argument("--modes", default="all", help="reduction modes: comma list, 'all' or 'none'")
    p.add_argument("--views", default="all", help="original views to compare: 'all' or a comma list")
    p.add_argument("--holdout", default="auto",
                   help="leave-one-out camera(s): index, comma list, 'all', 'auto' (nearest the array centre) or "
                        "'none'")
    p.add_argument("--frame", type=int, default=0, help="frame of a light-field video to evaluate")
    p.add_argument("--per-view", action="store_true", help="include per-view numbers in the JSON")
    _add_classify_options(p)

    # bench
    p = add("bench", "quick timing of transform, classification, reduction and rendering",
            "Time each stage (median of --repeats runs after a warm-up that compiles the kernels) on the "
            "classroom scene or a given light field. --suite NAME runs benchmarks/NAME_bench.py instead "
            "(from the repository root; its own arguments with --suite-args).", cmd_bench)
    p.add_argument("input", nargs="?", help="light field to time (default: render the classroom)")
    p.add_argument("--rows", type=_positive_int, default=4, help="camera rows of the classroom")
    p.add_argument("--cols", type=_positive_int, default=4, help="camera columns")
    p.add_argument("--width", type=_positive_int, default=320, help="image width in pixels")
    p.add_argument("--height", type=_positive_int, default=200, help="image height in pixels")
    p.add_argument("--repeats", type=_positive_int, default=3, help="timed runs per stage")
    p.add_argument("--suite", help="run a benchmark script of benchmarks/ (e.g. transform) instead")
    p.add_argument("--suite-args", default="", metavar="ARGS",
                   help="extra arguments for the --suite script, as one quoted string")

    # demo
    p = add("demo", "run everything on the classroom -> a folder with index.html",
            "Render the classroom scene, froxelize, classify, reduce in each mode, render original and novel "
            "views, measure SSIM and PSNR against the input (and against pyrender ground truth for a novel "
            "pose) and write a self-contained report folder: index.html, the figures and images as PNG and "
            "all numbers in report.json. The default size runs in about a minute on a laptop CPU.", cmd_demo)
    p.add_argument("-o", "--output", default="froxwarp-demo", help="report folder")
    _add_scene_options(p, defaults=DEMO_SIZE)
    _add_classify_options(p)
    p.add_argument("--view", type=int, default=None, help="camera shown in the render comparison (default: nearest "
                                                          "the array centre)")
    p.add_argument("--holdout", type=int, default=None, help="leave-one-out camera (default: --view)")
    p.add_argument("--diff-gain", type=_positive_float, default=4.0,
                   help="difference images show |render - input| x GAIN")
    p.add_argument("--save-data", action="store_true",
                   help="also save data/classroom.lightfield, data/classroom.froxel and data/classroom.ply")

    # ply
    p = add("ply", "export froxels as a PLY point cloud",
            "One vertex per froxel at its centroid (world metres, OpenCV axes: y down), mean colour, ray and "
            "camera counts, spread, frame and (with --classify or a classified field) the class.", cmd_ply)
    p.add_argument("input", help=".froxel file, or a light field")
    p.add_argument("-o", "--output", help="output .ply (default: input with suffix .ply)")
    p.add_argument("--ascii", action="store_true", help="ASCII PLY instead of binary little-endian")
    p.add_argument("--include-background", action="store_true", help="also write froxels at infinite depth")
    p.add_argument("--background-depth", type=_positive_float, default=None, metavar="M",
                   help="planar depth in metres for background froxels (with --include-background)")
    p.add_argument("--classify", action="store_true", help="classify first and write the class property")
    _add_classify_options(p)

    # info
    p = add("info", "describe a .froxel / .lightfield file or a light-field folder",
            "Print sizes, cameras and conservation numbers of a froxwarp file or light-field folder.", cmd_info)
    p.add_argument("input", help=".froxel, .lightfield, EXR folder or HCI folder")
    return parser


# =================================================================================================
# main
# =================================================================================================

_BAD_INPUT = (FileNotFoundError, FileExistsError, IsADirectoryError, NotADirectoryError, PermissionError,
              ValueError, IndexError)


def _classify_error(exc: BaseException) -> tuple[int, str]:
    """(exit code, kind) of an exception raised by a subcommand."""
    if isinstance(exc, CLIError):
        return exc.code, "device" if isinstance(exc, DeviceUnavailable) else "input"
    try:
        from .field import InvariantError
    except ImportError:  # pragma: no cover
        InvariantError = ()  # noqa: N806
    if InvariantError and isinstance(exc, InvariantError):
        return EXIT_INTERNAL, "internal"
    if isinstance(exc, _BAD_INPUT):
        return EXIT_USAGE, "input"
    if isinstance(exc, OSError):  # disk full, I/O error: the system, not froxwarp or its input
        return EXIT_INTERNAL, "system"
    return EXIT_INTERNAL, "internal"


def main(argv: Sequence[str] | None = None, *, stdout=None, stderr=None) -> int:
    """Run the command line; returns the exit code (see the module docstring)."""
    stdout = sys.stdout if stdout is None else stdout
    stderr = sys.stderr if stderr is None else stderr
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    usage_errors = io.StringIO()
    try:  # help and --version go to stdout, usage errors to stderr
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(usage_errors):
            args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) or a usage error (2)
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
        text = usage_errors.getvalue()
        stderr.write(text)
        if code and "--json" in argv:
            message = text.strip().splitlines()[-1] if text.strip() else "usage error"
            print(dump_json({"ok": False, "command": next((a for a in argv if not a.startswith("-")), None),
                             "exit_code": code, "error": message, "error_type": "UsageError", "kind": "usage"}),
                  file=stdout)
        return code
    args._argv = argv[1:]
    ctx = Context(args, stdout, stderr)
    import warp as wp

    wp.config.log_level = 10 if args.debug else 30
    start = time.perf_counter()
    try:
        # library prints (and Warp's) must never reach stdout in --json mode
        with contextlib.redirect_stdout(stderr if ctx.json else stdout):
            result = args.func(ctx, args)
    except KeyboardInterrupt:
        print("froxwarp: interrupted", file=stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - every error becomes an exit code and one line
        code, kind = _classify_error(exc)
        message = str(exc) or type(exc).__name__
        if kind == "internal":
            print(f"froxwarp {args.command}: internal error: {type(exc).__name__}: {message}", file=stderr)
            if args.debug:
                traceback.print_exc(file=stderr)
            else:
                print("hint: this is a bug, not a problem with your input; rerun with --debug for the traceback "
                      "and report it", file=stderr)
        else:
            label = "system error" if kind == "system" else "error"
            print(f"froxwarp {args.command}: {label}: {message}", file=stderr)
            if args.debug:
                traceback.print_exc(file=stderr)
        if ctx.json:
            print(dump_json({"ok": False, "command": args.command, "exit_code": code, "error": message,
                             "error_type": type(exc).__name__, "kind": kind}), file=stdout)
        return code
    if ctx.json:
        payload = {"ok": True, "command": args.command, **(result or {}), "wall_seconds": time.perf_counter() - start,
                   "timings": {**ctx.timings, **((result or {}).get("timings") or {})}}
        print(dump_json(payload), file=stdout)
    elif result and args.command not in ("eval", "bench", "info", "demo"):
        _print_human(ctx, args.command, result)
    return EXIT_OK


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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
