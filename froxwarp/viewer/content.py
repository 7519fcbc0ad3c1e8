"""What a viewer shows: its source (field, light field, video windows), the field shown and its classes.

:func:`open_source` turns anything :func:`froxwarp.view` accepts into a :class:`ViewerContent`: a
:class:`~froxwarp.FroxelField`, a :class:`~froxwarp.LightField` (froxelized on the device), a
:class:`~froxwarp.playback.WindowedVideo` or a list of window fields, or a path — a ``.froxel`` file, any light
field :func:`froxwarp.io.load_lightfield_any` reads, the output folder of ``froxwarp video`` (``video.json`` and
one ``.froxel`` per window, loaded one window at a time) or the output folder of ``froxwarp demo`` (its
``data/`` files when saved with ``--save-data``, else the classroom re-rendered from ``report.json``'s
parameters, from the scene cache).

:meth:`ViewerContent.update` brings the shown field to :class:`PipelineSettings` and a time: it selects the
window holding the time, classifies the window's full field with the settings' rule and reduces it in the
settings' mode. Device memory: the window's full field, at most one derived field (the reduced one shown)
and the classification's per-froxel and per-ray arrays — a field that is replaced is released before its
successor is computed. Not thread-safe: the viewer calls it from its one worker thread.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..classification import CLASS_NAMES, METHODS, Classification, classify
from ..field import FroxelField
from ..lightfield import LightField
from ..reduction import MODES, reduce

__all__ = ["FULL", "PipelineSettings", "ViewerContent", "Window", "open_source"]

#: The field setting that shows the full (unreduced) field.
FULL = "full"


@dataclasses.dataclass(frozen=True)
class PipelineSettings:
    """The pipeline the viewer shows: ``field`` is :data:`FULL` or a reduction mode
    (:data:`froxwarp.reduction.MODES`); ``method``, ``std_threshold`` (τσ) and ``z_threshold`` (τz, both on the
    8-bit scale) are :func:`froxwarp.classify`'s."""

    field: str = FULL
    method: str = "paper"
    std_threshold: float = 2.0
    z_threshold: float = 4.0

    def __post_init__(self):
        if self.field != FULL and self.field not in MODES:
            raise ValueError(f"field must be {FULL!r} or one of {MODES}, got {self.field!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")

    @property
    def classify_kwargs(self) -> dict[str, Any]:
        return {"method": self.method, "std_threshold": float(self.std_threshold),
                "z_threshold": float(self.z_threshold)}


@dataclasses.dataclass(eq=False)
class Window:
    """One time window of the source: recording frames ``first_frame`` … ``first_frame + num_frames − 1``, its
    field in memory or the ``.froxel`` file it is loaded from."""

    first_frame: int
    num_frames: int
    field: FroxelField | None = None
    path: Path | None = None

    def holds(self, time: float) -> bool:
        return self.first_frame <= time < self.first_frame + self.num_frames


class ViewerContent:
    """The source and what is shown of it (module doc). Attributes after :meth:`update`: ``base`` (the current
    window's field), ``shown`` (the field drawn: ``base`` or its reduction), ``classification`` (of ``base``;
    None for a reduced base), ``classes`` (numpy int32 per froxel of ``base``, or None), ``settings``."""

    def __init__(self, windows: Sequence[Window], *, lightfield: LightField | None = None, name: str = "",
                 device=None, initial: PipelineSettings | None = None):
        if not windows:
            raise ValueError("the viewer needs at least one field")
        self.windows = sorted(windows, key=lambda w: w.first_frame)
        self.lightfield = lightfield
        self.name = name
        self.device = device
        self.initial = initial or PipelineSettings()
        self.base: FroxelField | None = None
        self.shown: FroxelField | None = None
        self.classification: Classification | None = None
        self.classes: np.ndarray | None = None
        self.settings: PipelineSettings | None = None
        self._window: Window | None = None
        first = self.windows[0]
        probe = first.field if first.field is not None else self._load(first)
        #: what every window shares (taken from the first one)
        self.cameras = probe.cameras
        self.time_subdivisions = probe.grid.time_subdivisions
        self.frame_rate = probe.frame_rate
        self.color_encoding = probe.color_encoding
        self.num_froxels = probe.num_froxels
        w = probe.numpy("centroid_ref")[:, 2] if probe.num_froxels else np.zeros(0, np.float32)
        w = w[w > 0]
        #: median depth of the first window's scene points (metres; 1 when it has none): where the view orbits
        self.median_depth = float(np.median(1.0 / w)) if w.size else 1.0
        self._preloaded = (first, probe) if first.field is None else None

    # -- what the source is ----------------------------------------------------------------------------
    @property
    def frames(self) -> range:
        """Recording frames the source holds."""
        return range(self.windows[0].first_frame, max(w.first_frame + w.num_frames for w in self.windows))

    @property
    def is_video(self) -> bool:
        return len(self.frames) > 1 or self.time_subdivisions > 1

    @property
    def editable(self) -> bool:
        """Whether the current window is a full field (so the viewer classifies and reduces it)."""
        if self.base is not None:
            return self.base.reduction is None
        first = self.windows[0].field or self._preloaded[1]
        return first.reduction is None

    @property
    def window(self) -> Window | None:
        """The window shown (None before the first :meth:`update`)."""
        return self._window

    def window_at(self, time: float) -> Window:
        """The window used for ``time`` (recording frames): one holding it, nearest its centre; clamped to the
        source's frames."""
        t = min(max(float(time), self.frames.start), self.frames.stop - 1e-6)
        holding = [w for w in self.windows if w.holds(t)] or self.windows
        return min(holding, key=lambda w: (abs(w.first_frame + w.num_frames / 2 - t), w.first_frame))

    def _load(self, window: Window) -> FroxelField:
        from ..io.store import load_field

        return load_field(window.path, device=self.device)

    def _field_of(self, window: Window) -> FroxelField:
        if window.field is not None:
            return window.field
        pre, self._preloaded = self._preloaded, None
        return pre[1] if pre is not None and pre[0] is window else self._load(window)

    # -- bringing the shown field up to date ------------------------------------------------------------
    def update(self, settings: PipelineSettings, time: float | None = None) -> dict[str, bool]:
        """Select the window of ``time`` (recording frames; None: the first) and apply ``settings``; returns
        which of ``window``, ``classes`` and ``shown`` changed (the renderer and the point cloud follow them).
        The caller must hold no reference to the previously shown field (a renderer) while this runs."""
        changed = {"window": False, "classes": False, "shown": False}
        window = self.window_at(self.frames.start if time is None else time)
        if window is not self._window:
            self.shown = self.classification = self.classes = self.base = None  # released before the next loads
            if self._preloaded is not None and self._preloaded[0] is not window:
                self._preloaded = None
            self.base = self._field_of(window)
            self._window, self.settings = window, None
            changed["window"] = True
        old, base = self.settings, self.base
        if base.reduction is not None:  # a reduced window (a 5D-reduced video, a reduced .froxel) is shown as is
            if old is None:
                self.shown = base
                self.classes = None if base.classes is None else base.classes.numpy()
                changed["classes"] = changed["shown"] = True
            self.settings = settings
            return changed
        if old is None or old.classify_kwargs != settings.classify_kwargs:
            if self.shown is not base:
                self.shown = None
            self.classification = None
            self.classification = classify(base, **settings.classify_kwargs)
            self.classes = self.classification.numpy()
            changed["classes"] = True
        if changed["classes"] or old.field != settings.field:
            self.shown = None  # release the reduced field before computing its successor
            self.shown = base if settings.field == FULL else reduce(base, settings.field,
                                                                     classification=self.classification)
            changed["shown"] = True
        self.settings = settings
        return changed

    def resident_fields(self) -> list[FroxelField]:
        """The distinct fields this content holds on the device (the memory rule of the module doc)."""
        out: list[FroxelField] = []
        for f in (self.base, self.shown, None if self._preloaded is None else self._preloaded[1]):
            if f is not None and all(f is not g for g in out):
                out.append(f)
        return out

    # -- numbers for the panel ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """Froxels and rays of the window and of the shown field, classes and rays kept per class."""
        base, shown = self.base, self.shown
        out: dict[str, Any] = {"froxels": base.num_froxels, "rays": base.num_rays, "shown_rays": shown.num_rays,
                               "reduction": shown.reduction, "saved_reduced": base.reduction is not None,
                               "captured_rays": base.valid_input_rays,
                               "frames": [self.frames.start, self.frames.stop - 1]}
        if self.classification is not None:
            out["classes"] = dict(self.classification.counts)
            out["class_rays"] = dict(self.classification.ray_counts)
        elif self.classes is not None:
            counts = np.bincount(self.classes, minlength=len(CLASS_NAMES))
            out["classes"] = {name: int(counts[i]) for i, name in enumerate(CLASS_NAMES)}
        report = (shown.info or {}).get("reduction") or {}
        if "rays_by_class" in report and shown is not base:
            out["kept_by_class"] = {k: v["after"] for k, v in report["rays_by_class"].items()}
        return out


# -- opening sources -------------------------------------------------------------------------------------------
def open_source(source, *, device=None, initial: PipelineSettings | None = None) -> ViewerContent:
    """A :class:`ViewerContent` for ``source`` (see the module doc for what it may be); fields are read onto (or
    froxelized on) ``device`` (default: CUDA when present)."""
    from .._device import resolve_device
    from ..playback import WindowedVideo

    dev = resolve_device(device)
    if isinstance(source, FroxelField):
        return ViewerContent([Window(source.first_frame, source.num_frames, field=source)], device=dev,
                             initial=initial, name="field")
    if isinstance(source, LightField):
        from ..transform import froxelize

        field = froxelize(source, device=dev)
        return ViewerContent([Window(field.first_frame, field.num_frames, field=field)], lightfield=source,
                             device=dev, initial=initial, name=source.name)
    if isinstance(source, WindowedVideo):
        source = source.fields
    if isinstance(source, (list, tuple)):
        if not all(isinstance(f, FroxelField) for f in source):
            raise TypeError("a list source must hold FroxelFields (the windows of a video)")
        return ViewerContent([Window(f.first_frame, f.num_frames, field=f) for f in source], device=dev,
                             initial=initial, name="video")
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"cannot view a {type(source).__name__}: give a FroxelField, LightField, WindowedVideo, "
                        "a list of window fields or a path")
    return _open_path(Path(source), dev, initial)


def _open_path(path: Path, dev, initial: PipelineSettings | None) -> ViewerContent:
    from ..io.discover import load_field_any

    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if path.is_dir() and (path / "video.json").is_file():
        return _open_video_folder(path, dev, initial)
    if path.is_dir() and (path / "report.json").is_file() and (path / "index.html").is_file():
        return _open_demo_folder(path, dev, initial)
    field, lf = load_field_any(path, device=dev)
    return ViewerContent([Window(field.first_frame, field.num_frames, field=field)], lightfield=lf, device=dev,
                         initial=initial, name=path.name)


def _open_video_folder(path: Path, dev, initial) -> ViewerContent:
    """The windows of ``froxwarp video``'s output folder, each loaded when the time reaches it."""
    manifest = json.loads((path / "video.json").read_text())
    if manifest.get("format") != "froxwarp.video-windows":
        raise ValueError(f"{path / 'video.json'}: not a froxwarp video manifest (format {manifest.get('format')!r})")
    windows = []
    for entry in manifest.get("windows", []):
        first, last = (int(v) for v in entry["frames"])
        file = path / entry["file"]
        if not file.is_file():
            raise FileNotFoundError(f"{file}: listed in {path / 'video.json'} but missing")
        windows.append(Window(first, last - first + 1, path=file))
    if not windows:
        raise ValueError(f"{path / 'video.json'} lists no windows")
    return ViewerContent(windows, device=dev, initial=initial, name=path.name)


def _open_demo_folder(path: Path, dev, initial) -> ViewerContent:
    """``froxwarp demo``'s folder: its saved data, else the classroom of its report re-rendered (scene cache)."""
    from ..io.store import load_field, load_lightfield
    from ..transform import froxelize

    report = json.loads((path / "report.json").read_text())
    settings = initial or _demo_settings(report)
    data = path / "data"
    lf = load_lightfield(data / "classroom.lightfield") if (data / "classroom.lightfield").is_file() else None
    if (data / "classroom.froxel").is_file():
        field = load_field(data / "classroom.froxel", device=dev)
    else:
        if lf is None:
            lf = _demo_scene(report)
        field = froxelize(lf, device=dev)
    return ViewerContent([Window(field.first_frame, field.num_frames, field=field)], lightfield=lf, device=dev,
                         initial=settings, name=str(report.get("scene", {}).get("name", path.name)))


def _demo_settings(report: dict) -> PipelineSettings:
    c = report.get("classification") or {}
    try:
        return PipelineSettings(method=c.get("method", "paper"), std_threshold=float(c.get("std_threshold", 2.0)),
                                z_threshold=float(c.get("z_threshold", 4.0)))
    except (TypeError, ValueError):
        return PipelineSettings()


def _demo_scene(report: dict) -> LightField:
    """The classroom of a demo report, rendered again (cached on disk after the demo's own render)."""
    from ..scenes import render_classroom

    s = report.get("scene") or {}
    cams = s.get("cameras") or {}
    try:
        options = dict(rows=int(cams["rows"]), cols=int(cams["cols"]), width=int(s["width"]), height=int(s["height"]),
                       spacing=float(s.get("spacing_m", 0.07)), hfov_deg=float(s.get("hfov_deg", 60.0)),
                       seed=int(s.get("seed", 0)), noise_sigma=float(s.get("noise_sigma", 0.0)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"demo report.json: no scene parameters to re-render the classroom from ({exc})") from None
    match = re.search(r"--supersample[ =](\d+)", str(report.get("command", "")))
    options["supersample"] = int(match.group(1)) if match else 1
    return render_classroom(**options, progress=False).lightfield
