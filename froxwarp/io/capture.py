"""Capture folders: per-camera views (EXR, or 8-bit PNG / JPEG) plus a ``cameras.json`` sidecar, and camera-array
JSON files.

The sidecar's format (``froxwarp.capture``, version :data:`CAPTURE_VERSION`) is specified in
``docs/CAPTURE_FORMAT.md``: the camera array, ``T`` lists of ``N`` view paths (relative to the sidecar),
the colour encoding, the depth pass and an optional integer label pass. :func:`read_capture` reads such a
folder as one :class:`~froxwarp.lightfield.LightField`; :func:`read_cameras_json` reads only the camera
array (from a sidecar, or from a file holding the array alone); :func:`write_capture` writes one.

Depth is optional, as on every real camera array: PNG / JPEG views are colour only, and EXR views without a
depth channel (``depth`` absent or ``null`` in the sidecar: the first view decides) or with ``"depth": {"kind":
"none"}`` are read as a light field without depth (``lf.has_depth`` False; :func:`froxwarp.estimate_depth`
makes it, ``froxwarp froxelize --depth estimate`` on the command line).

Cameras are numbered row-major, ``k = row · cols + col``, rows top to bottom; axes are OpenCV's (x right,
y down, z forward); lengths in metres, focal lengths and principal points in pixels.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..cameras import CameraArray, focal_from_hfov
from ..lightfield import COLOR_ENCODINGS, LightField
from . import FormatError
from .exr_views import BLENDER_BACKGROUND_DEPTH_M, LABEL_PASSES, lightfield_from_exr_views, select_frames

__all__ = ["CAPTURE_FORMAT", "CAPTURE_VERSION", "IMAGE_SUFFIXES", "SIDECAR_NAME", "capture_frame_count",
           "read_capture", "read_cameras_json", "write_capture"]

#: The sidecar's ``format`` value, the newest ``version`` this froxwarp reads, and its file name.
CAPTURE_FORMAT = "froxwarp.capture"
CAPTURE_VERSION = 1
SIDECAR_NAME = "cameras.json"

_CAMERA_KEYS = {"rows", "cols", "width", "height", "spacing", "fx", "fy", "cx", "cy", "hfov_deg", "positions",
                "trigger_offsets", "pixel_pitch_m", "focal_length_m"}
_SIDECAR_KEYS = {"format", "version", "cameras", "frame_rate", "frames", "views", "color_encoding", "depth",
                 "labels", "generator"}
_DEPTH_KEYS = {"kind", "channel", "background_m"}
_DEPTH_KINDS = ("planar", "none")
_LABEL_KEYS = {"pass", "channel"}
#: View files read as 8-bit colour images without depth (any other view must be ``.exr``).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
_IMAGE_MODES = ("RGB", "RGBA", "L", "LA", "P")


def _load_json(path: Path) -> Any:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such cameras file")
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None


def _cameras_from_dict(path: Path, data: Any, where: str) -> CameraArray:
    """A camera array from its JSON object ``data`` (``where`` names it in messages: ``cameras`` or ``""``)."""
    at = f"{where}: " if where else ""
    if not isinstance(data, dict):
        raise FormatError(f"{path}: {at}expected a JSON object describing the camera array, got {type(data).__name__}")
    unknown = sorted(set(data) - _CAMERA_KEYS)
    if unknown:
        raise FormatError(f"{path}: {at}unknown key(s) {unknown}; allowed: {sorted(_CAMERA_KEYS)}")
    missing = [k for k in ("rows", "cols", "width", "height") if k not in data]
    if missing:
        raise FormatError(f"{path}: {at}missing key(s) {missing}")
    kw = dict(data)
    if "hfov_deg" in kw:
        if "fx" in kw:
            raise FormatError(f"{path}: {at}give either fx (pixels) or hfov_deg (degrees), not both")
        try:
            hfov, width = float(kw.pop("hfov_deg")), float(kw["width"])
        except (TypeError, ValueError):
            raise FormatError(f"{path}: {at}hfov_deg = {data['hfov_deg']!r} and width = {data['width']!r} must be "
                              "numbers") from None
        try:
            kw["fx"] = focal_from_hfov(width, hfov)
        except ValueError as exc:
            raise FormatError(f"{path}: {at}{exc}") from None
    if "fx" not in kw:
        raise FormatError(f"{path}: {at}missing the focal length: fx (pixels) or hfov_deg (degrees)")
    if "positions" not in kw and "spacing" not in kw:
        raise FormatError(f"{path}: {at}missing spacing (metres) or positions")
    rows, cols = kw.pop("rows"), kw.pop("cols")
    try:
        if kw.get("positions") is not None:
            kw["positions"] = np.asarray(kw["positions"], dtype=np.float64)
        return CameraArray(rows, cols, **kw)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{path}: {at}invalid camera array: {exc}") from None


def read_cameras_json(path: str | os.PathLike) -> CameraArray:
    """A :class:`~froxwarp.cameras.CameraArray` from a JSON file.

    The file holds one object: either :meth:`CameraArray.to_dict` output (as ``froxwarp scene
    --cameras-out`` writes it), or a short form with ``rows``, ``cols``, ``width``, ``height`` (pixels),
    ``spacing`` (metres, one number or [x, y]) and the focal length as ``fx`` (pixels) or ``hfov_deg``
    (horizontal field of view in degrees); optional ``fy``, ``cx``, ``cy`` (pixels, scalar or one per
    camera), ``positions`` ((N, 3) metres, z = 0), ``trigger_offsets`` (frames in [0, 1)),
    ``pixel_pitch_m`` and ``focal_length_m``. A capture sidecar (``docs/CAPTURE_FORMAT.md``) gives its
    ``cameras`` object. Cameras are numbered row-major: k = row · cols + col.

    Raises:
        FileNotFoundError: no such file.
        FormatError: not JSON, an unknown or missing key, or values that make no camera array (one line
            naming the file, the key and the value).
    """
    path = Path(path)
    data = _load_json(path)
    if isinstance(data, dict) and isinstance(data.get("cameras"), dict):
        return _cameras_from_dict(path, data["cameras"], "cameras")
    return _cameras_from_dict(path, data, "")


def _check_keys(path: Path, obj: Any, allowed: set[str], where: str) -> dict:
    if not isinstance(obj, dict):
        raise FormatError(f"{path}: {where} must be a JSON object, got {json.dumps(obj)}")
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise FormatError(f"{path}: {where} has unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return obj


def _optional_str(path: Path, obj: dict, key: str, where: str) -> str | None:
    value = obj.get(key)
    if value is not None and not isinstance(value, str):
        raise FormatError(f"{path}: {where}.{key} = {json.dumps(value)} must be a channel name (string) or null")
    return value


def _views(path: Path, data: dict, n: int, rows: int, cols: int) -> list[list[Path]]:
    if "views" not in data:
        raise FormatError(f"{path}: missing key 'views' (T lists of {n} view paths, frame-major)")
    views = data["views"]
    if not isinstance(views, list) or not views:
        raise FormatError(f"{path}: views must be a non-empty list of frames (lists of {n} paths), got "
                          f"{json.dumps(views)[:80]}")
    frames = []
    for t, frame in enumerate(views):
        if not isinstance(frame, list) or not all(isinstance(v, str) for v in frame):
            raise FormatError(f"{path}: views[{t}] must be a list of {n} path strings, got {json.dumps(frame)[:80]}")
        if len(frame) != n:
            raise FormatError(f"{path}: views[{t}] lists {len(frame)} paths but cameras has rows x cols = "
                              f"{rows}x{cols} = {n}")
        frames.append([path.parent / v for v in frame])
    for t, frame in enumerate(frames):
        for k, view in enumerate(frame):
            if not view.is_file():
                raise FileNotFoundError(f"{path}: views[{t}][{k}] = {views[t][k]!r}: no such file {view}")
    return frames


def read_capture(
    path: str | os.PathLike,
    *,
    frame_rate: float | None = None,
    depth_channel: str | None = None,
    background_depth: float | None = None,
    frames: range | None = None,
) -> LightField:
    """Read a capture folder (views + ``cameras.json`` sidecar, ``docs/CAPTURE_FORMAT.md``) in one step.

    Args:
        path: the capture folder (holding ``cameras.json``) or the sidecar file itself.
        frame_rate: frames per second; default the sidecar's ``frame_rate``.
        depth_channel: the planar-depth channel of EXR views (then required in every view); default the
            sidecar's ``depth.channel``, else found automatically (:func:`froxwarp.io.read_exr_passes`).
        background_depth: depths at or beyond this (metres) are background (``inf``); default the sidecar's
            ``depth.background_m``, else :data:`~froxwarp.io.exr_views.BLENDER_BACKGROUND_DEPTH_M`.
        frames: read only these entries of ``views`` (a step-1 ``range``, default all) — a window of a video
            (:mod:`froxwarp.video`); the light field's ``first_frame`` is ``frames.start``.

    Returns:
        A light field named after the folder. EXR views: float32 colour as stored, depth in metres (inf
        background) — or no depth when the views have no depth channel and the sidecar names none, or its
        ``depth.kind`` is ``none`` — the sidecar's ``color_encoding`` (default ``linear``) and int32 ``labels``
        when the sidecar names a label pass. PNG / JPEG views (:data:`IMAGE_SUFFIXES`): uint8 colour, no depth,
        no labels, ``color_encoding`` default ``srgb``.

    Raises:
        FileNotFoundError: no sidecar, or a listed view file is missing (naming its ``views[t][k]`` entry).
        FormatError: a sidecar that is not ``froxwarp.capture``, is of a newer version, has an unknown,
            missing or ill-typed key, or lists a number of views other than rows x cols; views of mixed or
            unknown file types; image views with a depth channel or label pass asked for; or a broken view
            file. One line naming the file, the key and the value.
    """
    sidecar, data, cameras, views = _sidecar_views(path)
    rate = data.get("frame_rate")
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0
                             or not math.isfinite(rate)):
        raise FormatError(f"{sidecar}: frame_rate = {json.dumps(rate)} must be positive frames per second or null")
    images = _view_kind(sidecar, data, views) == "image"
    encoding = data.get("color_encoding", "srgb" if images else "linear")
    if encoding not in COLOR_ENCODINGS:
        raise FormatError(f"{sidecar}: color_encoding = {json.dumps(encoding)} must be one of {list(COLOR_ENCODINGS)}")
    spec = data.get("depth")
    depth = _check_keys(sidecar, spec or {}, _DEPTH_KEYS, "depth")
    kind = depth.get("kind", "planar")
    if kind not in _DEPTH_KINDS:
        raise FormatError(f"{sidecar}: depth.kind = {json.dumps(kind)} is not supported; use 'planar' (distance "
                          "along the optical axis, metres) or 'none' (colour only)")
    channel = _optional_str(sidecar, depth, "channel", "depth")
    if depth_channel is not None:
        channel = depth_channel
    background = depth.get("background_m", BLENDER_BACKGROUND_DEPTH_M)
    if isinstance(background, bool) or not isinstance(background, (int, float)) or not background > 0:
        raise FormatError(f"{sidecar}: depth.background_m = {json.dumps(background)} must be positive metres")
    # no depth object: read depth where the views have it; a planar one (or a channel): required; kind none: never
    mode = "none" if kind == "none" else ("required" if spec is not None or channel is not None else "auto")
    labels, label_channel = None, None
    if data.get("labels") is not None:
        spec_l = _check_keys(sidecar, data["labels"], _LABEL_KEYS, "labels")
        labels = spec_l.get("pass")
        if labels not in LABEL_PASSES:
            raise FormatError(f"{sidecar}: labels.pass = {json.dumps(labels)} must be one of {list(LABEL_PASSES)}")
        label_channel = _optional_str(sidecar, spec_l, "channel", "labels")
    rate = rate if frame_rate is None else frame_rate
    name = sidecar.parent.resolve().name
    if images:
        if mode == "required":
            what = f"depth channel {channel!r}" if channel is not None else f"depth = {json.dumps(spec)}"
            raise FormatError(f"{sidecar}: {what}, but the views are {views[0][0].suffix} images, which hold no "
                              "depth; leave depth out (or set {\"kind\": \"none\"}) and estimate it "
                              "(froxwarp froxelize --depth estimate)")
        if labels is not None:
            raise FormatError(f"{sidecar}: labels = {json.dumps(data['labels'])}, but the views are "
                              f"{views[0][0].suffix} images, which hold no label pass; set labels to null")
        return _lightfield_from_images(views, cameras, frame_rate=rate, name=name, color_encoding=encoding,
                                       frames=frames)
    return lightfield_from_exr_views(
        views, cameras,
        frame_rate=rate, name=name, depth_channel=channel,
        labels=labels, label_channel=label_channel,
        background_depth=float(background) if background_depth is None else background_depth,
        color_encoding=encoding, frames=frames, depth=mode,
    )


def _view_kind(sidecar: Path, data: dict, views: list[list[Path]]) -> str:
    """``"exr"`` or ``"image"``: what all of ``views`` are (mixed or unknown file types are an error)."""
    kinds = set()
    for t, frame in enumerate(views):
        for k, view in enumerate(frame):
            suffix = view.suffix.lower()
            if suffix == ".exr":
                kinds.add("exr")
            elif suffix in IMAGE_SUFFIXES:
                kinds.add("image")
            else:
                raise FormatError(f"{sidecar}: views[{t}][{k}] = {data['views'][t][k]!r}: unknown view file type "
                                  f"{view.suffix!r}; expected .exr or one of {list(IMAGE_SUFFIXES)}")
            if len(kinds) > 1:
                raise FormatError(f"{sidecar}: views[{t}][{k}] = {data['views'][t][k]!r}: views mix EXR and "
                                  "PNG/JPEG files; use one kind for every view")
    return kinds.pop()


def _read_image(path: Path, width: int, height: int, where: str) -> np.ndarray:
    """One 8-bit view as (H, W, 3) uint8 (grey and palette images become RGB; alpha is dropped)."""
    from PIL import Image

    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            rgb = np.asarray(img.convert("RGB"), dtype=np.uint8) if mode in _IMAGE_MODES else None
    except (OSError, SyntaxError, ValueError) as exc:
        raise FormatError(f"{path}: {where}: not a readable image ({exc})") from None
    if rgb is None:
        raise FormatError(f"{path}: {where}: unsupported image mode {mode!r}; expected 8-bit RGB, RGBA, grey or "
                          "palette (store high bit depths as EXR)")
    if rgb.shape[:2] != (height, width):
        raise FormatError(f"{path}: {where}: image is {rgb.shape[1]}x{rgb.shape[0]} px but the cameras are "
                          f"{width}x{height}")
    return rgb


def _lightfield_from_images(views: list[list[Path]], cameras: CameraArray, *, frame_rate: float | None, name: str,
                            color_encoding: str, frames: range | None) -> LightField:
    """A light field without depth from 8-bit image views (T lists of N files)."""
    views, first_frame = select_frames(views, frames)
    n, h, w = len(cameras), cameras.height, cameras.width
    color = np.empty((len(views), n, h, w, 3), dtype=np.uint8)
    for t, frame in enumerate(views):
        for k, view in enumerate(frame):
            color[t, k] = _read_image(view, w, h, f"frame {first_frame + t}, camera {k}")
    return LightField(cameras, color, None, color_encoding=color_encoding, frame_rate=frame_rate,
                      first_frame=first_frame, name=name)


def write_capture(
    folder: str | os.PathLike,
    lightfield: LightField,
    *,
    views: str = "png",
    overwrite: bool = False,
) -> Path:
    """Write ``lightfield`` as a capture folder (``docs/CAPTURE_FORMAT.md``); returns the sidecar's path.

    Views go to ``frameFFFF/camKKK.<views>`` (``FFFF`` the recording frame), the sidecar to ``cameras.json``.

    Args:
        folder: the capture folder (created if needed).
        lightfield: what to write.
        views: ``"png"``: 8-bit colour only, as a real camera array delivers (float colour clipped to 0–1 and
            rounded; depth and labels are not written); ``"exr"``: float32 ``R, G, B`` (uint8 colour / 255),
            planar depth ``Z`` in metres when the light field has depth (``inf`` background, NaN kept) and the
            labels as ``IndexOB.X`` when it has labels.
        overwrite: replace an existing ``cameras.json`` (else ``FileExistsError``).
    """
    if views not in ("png", "exr"):
        raise ValueError(f"views = {views!r}: expected 'png' or 'exr'")
    folder = Path(folder)
    sidecar = folder / SIDECAR_NAME
    if sidecar.exists() and not overwrite:
        raise FileExistsError(f"{sidecar}: exists; pass overwrite=True to replace the capture")
    folder.mkdir(parents=True, exist_ok=True)
    lf = lightfield
    paths = []
    for t in range(lf.num_frames):
        frame_paths = []
        for k in range(lf.num_cameras):
            rel = f"frame{lf.first_frame + t:04d}/cam{k:03d}.{views}"
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            if views == "png":
                from .images import save_png

                color = lf.color[t, k]
                save_png(folder / rel, color if color.dtype == np.uint8 else np.clip(lf.color_float(t, k), 0.0, 1.0))
            else:
                _write_exr_view(folder / rel, lf, t, k)
            frame_paths.append(rel)
        paths.append(frame_paths)
    exr = views == "exr"
    data: dict[str, Any] = {
        "format": CAPTURE_FORMAT, "version": CAPTURE_VERSION, "cameras": lf.cameras.to_dict(),
        "frame_rate": lf.frame_rate, "frames": [lf.first_frame + t for t in range(lf.num_frames)], "views": paths,
        "color_encoding": lf.color_encoding,
        "depth": ({"kind": "planar", "channel": "Z", "background_m": BLENDER_BACKGROUND_DEPTH_M}
                  if exr and lf.has_depth else {"kind": "none"}),
        "labels": {"pass": "object_index", "channel": "IndexOB.X"} if exr and lf.has_labels else None,
        "generator": {"name": "froxwarp.io.write_capture", "source": lf.name},
    }
    text = json.dumps(data, indent=1) + "\n"
    tmp = sidecar.with_name(f".{sidecar.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, sidecar)
    return sidecar


def _write_exr_view(path: Path, lf: LightField, t: int, k: int) -> None:
    import OpenEXR

    color = lf.color_float(t, k)
    channels = {c: np.ascontiguousarray(color[:, :, i], dtype=np.float32) for i, c in enumerate("RGB")}
    if lf.has_depth:
        channels["Z"] = np.ascontiguousarray(lf.depth[t, k], dtype=np.float32)
    if lf.has_labels:
        labels = lf.labels[t, k]
        largest = int(np.abs(labels.astype(np.int64)).max()) if labels.size else 0
        if largest > 2**24:
            raise ValueError(f"{path}: labels up to {largest} do not fit the float32 index pass exactly "
                             "(|label| <= 2^24)")
        channels["IndexOB.X"] = np.ascontiguousarray(labels, dtype=np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, channels).write(str(path))


def capture_frame_count(path: str | os.PathLike) -> int:
    """Frames (entries of ``views``) of the capture folder or sidecar ``path``; reads only the sidecar."""
    return len(_sidecar_views(path)[3])


def _sidecar_views(path: str | os.PathLike) -> tuple[Path, dict, CameraArray, list[list[Path]]]:
    """The sidecar's path, its checked JSON object, the camera array and the views (T lists of N paths)."""
    path = Path(path)
    sidecar = path / SIDECAR_NAME if path.is_dir() else path
    data = _load_json(sidecar)
    if not isinstance(data, dict):
        raise FormatError(f"{sidecar}: expected a JSON object (format {CAPTURE_FORMAT!r})")
    if data.get("format") != CAPTURE_FORMAT:
        raise FormatError(f"{sidecar}: format is {json.dumps(data.get('format'))}, expected {CAPTURE_FORMAT!r} (a file "
                          "holding only the camera array goes with froxwarp froxelize --exr-folder ... --cameras)")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise FormatError(f"{sidecar}: version = {json.dumps(version)} must be a positive integer")
    if version > CAPTURE_VERSION:
        raise FormatError(f"{sidecar}: {CAPTURE_FORMAT} version {version} is newer than this froxwarp reads "
                          f"(version {CAPTURE_VERSION}); update froxwarp")
    _check_keys(sidecar, data, _SIDECAR_KEYS, "the sidecar")
    if "cameras" not in data:
        raise FormatError(f"{sidecar}: missing key 'cameras' (the camera array)")
    cameras = _cameras_from_dict(sidecar, data["cameras"], "cameras")
    views = _views(sidecar, data, len(cameras), cameras.rows, cameras.cols)
    numbers = data.get("frames")
    if numbers is not None and (not isinstance(numbers, list) or len(numbers) != len(views)
                                or not all(isinstance(f, int) and not isinstance(f, bool) for f in numbers)):
        raise FormatError(f"{sidecar}: frames = {json.dumps(numbers)[:80]} must be a list of {len(views)} integers "
                          "(one per entry of views) or null")
    return sidecar, data, cameras, views
