"""The HCI 4D light-field benchmark layout (Honauer et al. 2016): read and write.

A folder holds ``parameters.cfg`` (INI), ``input_CamNNN.png`` (8-bit sRGB, camera ``k = row·num_cams_x
+ col``, rows top to bottom), per-view ``gt_depth_lowres_CamNNN.pfm`` (planar depth in metres, 1e11 =
background) and/or ``gt_disp_lowres_CamNNN.pfm`` (disparity in pixels), and for the centre view
``gt_depth_lowres.pfm`` / ``gt_disp_lowres.pfm``.

Camera model. Cameras sit on a square grid of pitch ``B = baseline_mm / 1000`` metres with parallel
axes; ``f_px = focal_length_mm · max(W, H) / sensor_size_mm`` (square pixels). The sensors are
**shifted** so that the plane ``Z = Z_focus`` (``focus_distance_m``) has zero disparity:

    cx_k = (W − 1)/2 + f_px · x_k / Z_focus,   cy_k = (H − 1)/2 + f_px · y_k / Z_focus

for the camera at ``(x_k, y_k, 0)``. A point at planar depth ``Z`` then has the signed disparity
``d = B · f_px · (1/Z − 1/Z_focus)`` (positive = nearer than the focus plane), and a centre-view pixel
``(x, y)`` appears in view (row i, col j) at ``(x − d·(j − jc), y − d·(i − ic))``.

``focus_distance_m = inf`` — or ``0``, the HCI Blender add-on's spelling of infinity — means unshifted
sensors (disparity 0 at infinity). :func:`write_hci` writes ``inf`` for froxwarp arrays whose principal
points are all equal.
"""

from __future__ import annotations

import configparser
import datetime
import os
import re
from pathlib import Path

import numpy as np
from PIL import Image

from .._version import __version__
from ..cameras import CameraArray
from ..lightfield import LightField
from . import FormatError
from .pfm import background_to_inf, read_pfm, write_pfm

__all__ = ["read_hci", "write_hci", "depth_to_disparity", "disparity_to_depth"]

#: How HCI stores background depth (metres), and the threshold above which a stored depth is background.
HCI_BACKGROUND_DEPTH_M = 1e11
HCI_BACKGROUND_THRESHOLD_M = 1e10
#: Largest principal-point error (pixels) :func:`write_hci` accepts between the array and its HCI model.
PRINCIPAL_POINT_TOLERANCE_PX = 1e-6
#: Relative precision of float32 disparity maps; 1/Z within 4 of these of zero is read as background.
_FLOAT32_REL = 2.0**-24

_REQUIRED = {
    "intrinsics": ("focal_length_mm", "image_resolution_x_px", "image_resolution_y_px", "sensor_size_mm"),
    "extrinsics": ("num_cams_x", "num_cams_y", "baseline_mm", "focus_distance_m"),
}
_INPUT_NAME = re.compile(r"input_Cam(\d+)\.png")
_PNG_MODES = ("RGB", "RGBA", "L", "P")


def _grid(rows: int, cols: int, baseline_m: float) -> tuple[np.ndarray, np.ndarray]:
    """x and y (metres) of the HCI cameras ``k = row·cols + col``, centred at the origin, y down."""
    k = np.arange(rows * cols)
    return (k % cols - (cols - 1) / 2.0) * baseline_m, (k // cols - (rows - 1) / 2.0) * baseline_m


def _num(value: float) -> str:
    """A float as the shortest text that reads back exactly (``inf`` for infinity)."""
    return repr(float(value))


def _inverse_focus(focus_distance_m: float) -> float:
    """1 / Z_focus, with ``inf`` and ``0`` (the add-on's infinity) giving 0."""
    return 0.0 if focus_distance_m == 0.0 or np.isposinf(focus_distance_m) else 1.0 / focus_distance_m


def depth_to_disparity(
    depth: np.ndarray, *, baseline_m: float, focal_length_px: float, focus_distance_m: float
) -> np.ndarray:
    """HCI disparity in pixels, ``d = B · f_px · (1/Z − 1/Z_focus)``, of planar depth ``Z`` in metres.

    ``inf`` depth (background) gives ``−B · f_px / Z_focus``; invalid depth (NaN or ``<= 0``) gives NaN.
    ``focus_distance_m = inf`` (or 0) means unshifted sensors. Returns float32.
    """
    z = np.asarray(depth, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = baseline_m * focal_length_px * (1.0 / z - _inverse_focus(focus_distance_m))
    return np.where(z > 0, d, np.nan).astype(np.float32)


def disparity_to_depth(
    disparity: np.ndarray, *, baseline_m: float, focal_length_px: float, focus_distance_m: float
) -> np.ndarray:
    """Planar depth in metres from HCI disparity in pixels: ``1/Z = d / (B · f_px) + 1/Z_focus``.

    Disparities are float32 data, so ``1/Z`` is only known to about ``2⁻²⁴ · |d| / (B · f_px)``. Where
    ``1/Z`` lies within four such steps of zero the point is background (``inf``, e.g. HCI's 1e11 m
    background, whose disparity is ``−B · f_px / Z_focus``); where it is clearly negative (a point beyond
    infinity) or the disparity is NaN the depth is NaN (invalid). ``focus_distance_m = inf`` (or 0) means
    unshifted sensors. Returns float32.
    """
    d = np.asarray(disparity, dtype=np.float64)
    bf = baseline_m * focal_length_px
    inv = d / bf + _inverse_focus(focus_distance_m)
    tol = 4.0 * _FLOAT32_REL * np.abs(d) / bf
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(inv > tol, 1.0 / inv, np.where(inv >= -tol, np.inf, np.nan))
    return z.astype(np.float32)


# -- reading --------------------------------------------------------------------------------------


def _read_parameters(path: Path) -> dict:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (an HCI folder needs parameters.cfg)")
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read_string(path.read_text(), source=str(path))
    except (configparser.Error, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: not a valid INI file ({exc})") from None
    params = {}
    for section, keys in _REQUIRED.items():
        for key in keys:
            if not parser.has_option(section, key):
                raise FormatError(f"{path}: missing key [{section}] {key}")
            text = parser.get(section, key)
            try:
                params[key] = int(text) if key.endswith("_px") or key.startswith("num_cams") else float(text)
            except ValueError:
                raise FormatError(f"{path}: [{section}] {key} = {text!r} is not a number") from None
    for key in ("image_resolution_x_px", "image_resolution_y_px", "num_cams_x", "num_cams_y"):
        if params[key] < 1:
            raise FormatError(f"{path}: {key} = {params[key]} must be >= 1")
    for key in ("focal_length_mm", "sensor_size_mm", "baseline_mm"):
        if not (np.isfinite(params[key]) and params[key] > 0):
            raise FormatError(f"{path}: {key} = {params[key]} must be positive and finite")
    if not params["focus_distance_m"] >= 0:
        raise FormatError(
            f"{path}: focus_distance_m = {params['focus_distance_m']} must be positive metres, inf, or 0 (= inf)"
        )
    params["scene"] = parser.get("meta", "scene", fallback="")
    return params


def _read_png(path: Path, width: int, height: int) -> np.ndarray:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing input view")
    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            rgb = np.asarray(img.convert("RGB"), dtype=np.uint8) if mode in _PNG_MODES else None
    except (OSError, SyntaxError, ValueError) as exc:
        raise FormatError(f"{path}: not a readable PNG image ({exc})") from None
    if rgb is None:
        raise FormatError(f"{path}: unsupported image mode {mode!r} (expected 8-bit RGB)")
    if rgb.shape[:2] != (height, width):
        raise FormatError(
            f"{path}: image is {rgb.shape[1]}x{rgb.shape[0]} px but parameters.cfg says {width}x{height}"
        )
    return rgb


def _read_map(path: Path, width: int, height: int) -> np.ndarray:
    values = read_pfm(path)
    if values.ndim != 2:
        raise FormatError(f"{path}: expected a one-channel (Pf) map, got {values.shape[2]} channels")
    if values.shape != (height, width):
        raise FormatError(
            f"{path}: map is {values.shape[1]}x{values.shape[0]} px but parameters.cfg says {width}x{height}"
        )
    return values


def read_hci(folder: str | os.PathLike, *, frame_rate: float | None = None) -> LightField:
    """Read an HCI benchmark folder as a 4D light field (uint8 colour, depth in metres, inf = background).

    Depth per camera comes from ``gt_depth_lowres_CamNNN.pfm``; else from ``gt_disp_lowres_CamNNN.pfm``
    via :func:`disparity_to_depth`; for the centre camera also from ``gt_depth_lowres.pfm`` or
    ``gt_disp_lowres.pfm``. A folder with none of these maps (the benchmark's test scenes, a real capture
    in HCI layout) is read as a light field without depth (``lf.has_depth`` False: estimate it with
    :func:`froxwarp.estimate_depth`); one that has maps for some cameras and not others is an error. The camera array models the shifted sensors as per-camera principal points
    (see the module docstring) and carries ``pixel_pitch_m = sensor_size_mm / 1000 / max(W, H)`` and
    ``focal_length_m``. The centre camera's pose (``center_cam_*``) is not used: the light field is in
    the array's own frame.

    Args:
        folder: the scene folder.
        frame_rate: frames per second, if the still light field belongs to a video.

    Raises:
        FileNotFoundError: ``parameters.cfg``, every input view, an ``input_CamNNN.png`` inside the
            camera range, or every depth/disparity map of some camera while other cameras have one, is
            missing (the message names the camera and the files tried).
        FormatError: a missing or malformed key in ``parameters.cfg``; a broken PNG or PFM; an image size
            that disagrees with ``parameters.cfg``; input views that end before or beyond the declared
            camera grid (the message names ``num_cams_x``, ``num_cams_y`` and the views found).
    """
    folder = Path(folder)
    cfg = folder / "parameters.cfg"
    p = _read_parameters(cfg)
    width, height = p["image_resolution_x_px"], p["image_resolution_y_px"]
    rows, cols = p["num_cams_y"], p["num_cams_x"]
    n = rows * cols
    found = sorted(int(m.group(1)) for f in folder.iterdir() if (m := _INPUT_NAME.fullmatch(f.name)))
    if not found:
        raise FileNotFoundError(f"{folder}: no input views (input_Cam000.png, ...)")
    if found[-1] != n - 1:  # more or fewer views than the grid: name both sides; a gap inside is a missing file
        raise FormatError(
            f"{cfg}: num_cams_x = {cols}, num_cams_y = {rows} declare {n} cameras but {folder} holds "
            f"{len(found)} input view(s), input_Cam{found[0]:03d}.png .. input_Cam{found[-1]:03d}.png"
        )
    baseline = p["baseline_mm"] / 1000.0
    f_px = p["focal_length_mm"] * max(width, height) / p["sensor_size_mm"]
    focus = p["focus_distance_m"]
    inv_focus = _inverse_focus(focus)
    x, y = _grid(rows, cols, baseline)
    cameras = CameraArray(
        rows, cols, spacing=baseline, width=width, height=height, fx=f_px, fy=f_px,
        cx=(width - 1) / 2.0 + f_px * x * inv_focus, cy=(height - 1) / 2.0 + f_px * y * inv_focus,
        pixel_pitch_m=p["sensor_size_mm"] / 1000.0 / max(width, height), focal_length_m=p["focal_length_mm"] / 1000.0,
    )
    centre = (rows // 2) * cols + cols // 2 if rows % 2 == 1 and cols % 2 == 1 else None
    first = _read_png(folder / "input_Cam000.png", width, height)  # its size is checked before n views are allocated
    color = np.empty((n, height, width, 3), dtype=np.uint8)
    has_depth = any(f.name.startswith(("gt_depth_lowres", "gt_disp_lowres")) and f.suffix == ".pfm"
                    for f in folder.iterdir())
    depth = np.empty((n, height, width), dtype=np.float32) if has_depth else None
    for k in range(n):
        color[k] = first if k == 0 else _read_png(folder / f"input_Cam{k:03d}.png", width, height)
        if depth is None:
            continue
        sources = [(f"gt_depth_lowres_Cam{k:03d}.pfm", "depth"), (f"gt_disp_lowres_Cam{k:03d}.pfm", "disp")]
        if k == centre:
            sources += [("gt_depth_lowres.pfm", "depth"), ("gt_disp_lowres.pfm", "disp")]
        for name, kind in sources:
            path = folder / name
            if path.is_file():
                values = _read_map(path, width, height)
                if kind == "depth":
                    depth[k] = background_to_inf(values, threshold=HCI_BACKGROUND_THRESHOLD_M)
                else:
                    depth[k] = disparity_to_depth(
                        values, baseline_m=baseline, focal_length_px=f_px, focus_distance_m=focus
                    )
                break
        else:
            raise FileNotFoundError(
                f"{folder}: no depth for camera {k}: none of {', '.join(name for name, _ in sources)} exists "
                "(other cameras have maps; remove them all to read the folder without depth)"
            )
    return LightField(cameras, color, depth, color_encoding="srgb", frame_rate=frame_rate,
                      name=p["scene"] or folder.name)


# -- writing --------------------------------------------------------------------------------------


def _hci_model(cameras: CameraArray, focus_distance_m: float | None) -> tuple[float, float, float]:
    """(baseline_m, f_px, focus_distance_m) of an array HCI can express, else ValueError saying why."""
    if np.any(cameras.trigger_offsets != 0):
        raise ValueError("write_hci: HCI has no capture timing; the cameras have non-zero trigger offsets")
    f_px = float(cameras.fx[0])
    if np.any(cameras.fx != f_px) or np.any(cameras.fy != f_px):
        raise ValueError("write_hci: HCI needs one focal length for all cameras with fx == fy (square pixels)")
    used = [axis for axis, count in ((0, cameras.cols), (1, cameras.rows)) if count > 1]
    if len(used) == 2 and cameras.spacing[0] != cameras.spacing[1]:
        raise ValueError(f"write_hci: HCI needs equal x and y camera spacing, got {cameras.spacing.tolist()} m")
    baseline = float(cameras.spacing[used[0] if used else 0])
    if baseline <= 0:
        if used:
            raise ValueError("write_hci: HCI needs a positive camera spacing")
        baseline = 1.0  # a single camera: any baseline describes it
    x, y = _grid(cameras.rows, cameras.cols, baseline)
    if not np.allclose(cameras.positions, np.stack([x, y, np.zeros_like(x)], axis=1), rtol=0.0, atol=1e-9):
        raise ValueError("write_hci: HCI needs the cameras on the regular grid of their spacing, centred at the origin")
    dx, dy = cameras.cx - (cameras.width - 1) / 2.0, cameras.cy - (cameras.height - 1) / 2.0
    lever = f_px * np.concatenate([x, y])
    shift = np.concatenate([dx, dy])
    inv = float(lever @ shift / (lever @ lever)) if np.any(lever) else 0.0
    residual = np.abs(shift - lever * inv)
    if residual.max() > PRINCIPAL_POINT_TOLERANCE_PX:
        k = int(np.argmax(residual)) % len(cameras)
        raise ValueError(
            f"write_hci: principal points are not HCI shifted sensors (image centre + f·position/Z_focus): "
            f"camera {k} has (cx, cy) = ({cameras.cx[k]}, {cameras.cy[k]})"
        )
    if inv < 0:
        raise ValueError(f"write_hci: the sensor shifts imply a focus distance of {1 / inv} m, behind the array")
    if focus_distance_m is None:
        return baseline, f_px, (np.inf if inv == 0 else 1.0 / inv)
    if not focus_distance_m >= 0:
        raise ValueError(
            f"write_hci: focus_distance_m must be positive metres, inf or 0 (= inf), got {focus_distance_m}"
        )
    error = np.abs(lever).max(initial=0.0) * abs(_inverse_focus(focus_distance_m) - inv)
    if error > PRINCIPAL_POINT_TOLERANCE_PX:
        implied = "inf" if inv == 0 else f"{1 / inv} m"
        raise ValueError(
            f"write_hci: focus_distance_m = {focus_distance_m} disagrees with the principal points (they imply "
            f"{implied}; off by {error:.3g} px)"
        )
    return baseline, f_px, float(focus_distance_m)


def write_hci(
    folder: str | os.PathLike,
    lf: LightField,
    *,
    focus_distance_m: float | None = None,
    sensor_size_mm: float | None = None,
) -> None:
    """Write a 4D light field in the HCI layout (readable by :func:`read_hci` and the HCI toolkit).

    Writes ``parameters.cfg``, ``input_CamNNN.png`` (8-bit: uint8 colour exactly, float colour clipped to
    0–1 and rounded), ``gt_depth_lowres_CamNNN.pfm`` (float32 metres, background inf written as 1e11, NaN
    kept), ``gt_disp_lowres_CamNNN.pfm`` (float32 pixels, NaN where depth is invalid) and, when the grid
    has a centre camera, ``gt_depth_lowres.pfm`` / ``gt_disp_lowres.pfm``. A light field without depth
    gets the views and ``parameters.cfg`` only (:func:`read_hci` reads it back without depth).

    Args:
        folder: output folder (created if needed).
        lf: a one-frame light field whose array HCI can express: one square-pixel focal length, equal x/y
            spacing on the default grid, zero trigger offsets, principal points of the shifted-sensor form.
        focus_distance_m: written as ``focus_distance_m``. ``None`` (default) writes the focus distance the
            principal points imply — ``inf`` when they are all equal (unshifted sensors). A given value must
            reproduce the principal points within ``PRINCIPAL_POINT_TOLERANCE_PX`` (e.g. 1e9 instead of
            inf for tools that cannot parse inf), so the written folder always reads back correctly.
        sensor_size_mm: the larger sensor side; default ``pixel_pitch_m · max(W, H)`` when the array knows
            its pixel pitch, else 35 mm. ``focal_length_mm`` is then chosen to reproduce ``fx``.

    Raises:
        ValueError: the light field has several frames or an array HCI cannot express (the message says why).
    """
    if lf.num_frames != 1:
        raise ValueError(f"write_hci: HCI holds one frame, the light field has {lf.num_frames}; pass lf.frames([t])")
    cams = lf.cameras
    baseline, f_px, focus = _hci_model(cams, focus_distance_m)
    width, height = cams.width, cams.height
    if sensor_size_mm is None:
        sensor_size_mm = 35.0 if cams.pixel_pitch_m is None else cams.pixel_pitch_m * max(width, height) * 1000.0
    focal_length_mm = f_px * sensor_size_mm / max(width, height)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    color = lf.color[0]
    if color.dtype != np.uint8:
        color = np.rint(np.clip(lf.color_float(0), 0.0, 1.0) * 255.0).astype(np.uint8)
    if lf.has_depth:
        depth = lf.depth[0]
        disparity = depth_to_disparity(depth, baseline_m=baseline, focal_length_px=f_px, focus_distance_m=focus)
        stored_depth = np.where(np.isposinf(depth), np.float32(HCI_BACKGROUND_DEPTH_M), depth)
    else:  # a light field without depth: the views and parameters.cfg only
        disparity = np.zeros((0,), np.float32)
    centre = (cams.rows // 2) * cams.cols + cams.cols // 2 if cams.rows % 2 == 1 and cams.cols % 2 == 1 else None
    for k in range(len(cams)):
        Image.fromarray(np.ascontiguousarray(color[k])).save(folder / f"input_Cam{k:03d}.png")
        if not lf.has_depth:
            continue
        write_pfm(folder / f"gt_depth_lowres_Cam{k:03d}.pfm", stored_depth[k])
        write_pfm(folder / f"gt_disp_lowres_Cam{k:03d}.pfm", disparity[k])
        if k == centre:
            write_pfm(folder / "gt_depth_lowres.pfm", stored_depth[k])
            write_pfm(folder / "gt_disp_lowres.pfm", disparity[k])

    finite = disparity[np.isfinite(disparity)]
    disp_min, disp_max = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    parser = configparser.ConfigParser(interpolation=None)
    parser["intrinsics"] = {
        "focal_length_mm": _num(focal_length_mm),
        "image_resolution_x_px": str(width),
        "image_resolution_y_px": str(height),
        "sensor_size_mm": _num(sensor_size_mm),
        "fstop": "inf",  # froxwarp cameras are pinholes
    }
    parser["extrinsics"] = {
        "num_cams_x": str(cams.cols),
        "num_cams_y": str(cams.rows),
        "baseline_mm": _num(baseline * 1000.0),
        "focus_distance_m": _num(focus),
        "offset": _num(baseline * f_px * _inverse_focus(focus)),  # sensor shift between neighbours, px
        **{f"center_cam_{axis}": "0.0" for axis in ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad")},
    }
    parser["meta"] = {
        "scene": lf.name or folder.name,
        "category": "froxwarp",
        "date": datetime.date.today().isoformat(),
        "version": f"froxwarp {__version__}",
        "authors": "froxwarp",
        "contact": "",
        "cycles_seed": "0",
        "disp_min": _num(disp_min),
        "disp_max": _num(disp_max),
        "frustum_disp_min": _num(disp_min),
        "frustum_disp_max": _num(disp_max),
        "depth_map_scale": "1.0",  # no high-resolution maps are written
    }
    with open(folder / "parameters.cfg", "w") as f:
        parser.write(f)
