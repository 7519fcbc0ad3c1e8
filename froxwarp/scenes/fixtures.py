"""Rendered light-field fixtures of the classroom scene (4D stills and 5D sub-framed video), cached on disk.

Units: metres, seconds, pixels; colour uint8 (8-bit sRGB-like, as pyrender writes it); depth planar
float32 metres with ``inf`` = background.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Sequence

import numpy as np

from ..cameras import Camera, CameraArray, focal_from_hfov
from ..lightfield import LightField
from . import _cache
from ._render import render_camera, render_scene
from ._scene import MATERIAL_KINDS, MaterialInfo, Scene, SceneMeshes
from .classroom import SCENE_VERSION, classroom_scene

__all__ = ["SceneRender", "default_camera_array", "render_classroom", "render_classroom_video"]


def default_camera_array(
    rows: int = 4,
    cols: int = 4,
    *,
    width: int = 192,
    height: int = 120,
    spacing: float = 0.07,
    hfov_deg: float = 60.0,
) -> CameraArray:
    """A planar array for the classroom: square pixels, centred principal points.

    Args:
        rows, cols: array size.
        width, height: image size in pixels (the paper's classroom: 1920×1200).
        spacing: camera spacing in metres (both axes).
        hfov_deg: horizontal field of view in degrees; ``fx = fy = (width / 2) / tan(hfov / 2)``.
    """
    fx = focal_from_hfov(width, hfov_deg)
    return CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx)


@dataclasses.dataclass(frozen=True, eq=False)
class SceneRender:
    """A rendered light field plus the ground truth needed to score algorithms on it.

    Attributes:
        lightfield: colour (T, N, H, W, 3) uint8 and planar depth (T, N, H, W) float32 metres.
        material_ids: (T, N, H, W) uint16 id of the object seen by each pixel (0 = background).
        materials: id → :class:`MaterialInfo` (name, kind); kinds are :data:`MATERIAL_KINDS`.
        times: (T, N) capture time in seconds of each frame and camera,
            ``(frame + trigger_offset[camera]) / frame_rate`` (zeros for a still).
        scene: the scene description (objects, motion, lights).
        cached: True when the arrays were loaded from the fixture cache.
    """

    lightfield: LightField
    material_ids: np.ndarray
    materials: dict[int, MaterialInfo]
    times: np.ndarray
    scene: Scene
    cached: bool = False

    @property
    def cameras(self) -> CameraArray:
        return self.lightfield.cameras

    def labelled_lightfield(self) -> LightField:
        """The light field with the material ids as its labels (the transform then carries each froxel's
        majority material and its purity: ``field.majority_label``, ``field.label_purity``)."""
        return self.lightfield.replace(labels=self.material_ids)

    def meshes(self, frame: int = 0, camera: int = 0) -> SceneMeshes:
        """World triangles as camera ``camera`` saw them in frame ``frame`` (its own trigger time)."""
        return self.scene.meshes(float(self.times[frame, camera]))

    def truth(self, camera: Camera, times: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """pyrender's ground truth for any camera at recording times ``times`` (frames; sub-frames allowed):
        colour (T, H, W, 3) uint8, planar depth (T, H, W) metres, material ids (T, H, W)."""
        rate = self.lightfield.frame_rate
        seconds = [0.0 for _ in times] if rate is None else [float(t) / rate for t in times]
        return render_camera(self.scene, camera, seconds)

    def material_ids_of_kind(self, kind: str) -> np.ndarray:
        """Sorted material ids whose kind is ``kind`` (one of :data:`MATERIAL_KINDS`)."""
        if kind not in MATERIAL_KINDS:
            raise ValueError(f"kind must be one of {MATERIAL_KINDS}, got {kind!r}")
        return np.array(sorted(i for i, m in self.materials.items() if m.kind == kind), dtype=np.uint16)

    def kind_mask(self, kind: str) -> np.ndarray:
        """(T, N, H, W) bool: pixels whose material has kind ``kind``."""
        return np.isin(self.material_ids, self.material_ids_of_kind(kind))

    def material_id(self, name: str) -> int:
        """The id of the object called ``name``."""
        for i, m in self.materials.items():
            if m.name == name:
                return i
        raise KeyError(f"no material named {name!r}")


def _capture_times(cameras: CameraArray, frames: int, frame_rate: float | None, first_frame: int = 0) -> np.ndarray:
    """(T, N) seconds: ``(frame + trigger_offset) / frame_rate`` for frames ``first_frame …``; zeros for a still."""
    if frame_rate is None:
        return np.zeros((1, len(cameras)))
    return (first_frame + np.arange(frames)[:, None] + cameras.trigger_offsets[None, :]) / float(frame_rate)


def _render_cached(
    *,
    name: str,
    scene: Scene,
    cameras: CameraArray,
    seed: int,
    frames: int,
    frame_rate: float | None,
    noise_sigma: float,
    supersample: int,
    cache: bool,
    progress: bool | None,
    first_frame: int = 0,
) -> SceneRender:
    times = _capture_times(cameras, frames, frame_rate, first_frame)
    key = {
        "scene": name,
        "version": SCENE_VERSION,
        "cameras": cameras.to_dict(),
        "seed": int(seed),
        "times": times.tolist(),
        "frame_rate": frame_rate,
        "noise_sigma": float(noise_sigma),
        "supersample": int(supersample),
    }
    materials = scene.materials
    path = _cache.cache_path(name, key)
    entry = _cache.load(path, key) if cache else None
    if entry is not None:
        arrays, _ = entry
        color, depth, ids = arrays["color"], arrays["depth"], arrays["material_ids"]
    else:
        color, depth, ids = render_scene(
            scene, cameras, times=times, supersample=supersample, noise_sigma=noise_sigma,
            noise_seed=seed, progress=progress, first_frame=first_frame,
        )
        if cache:
            meta = {
                "key": key,
                "materials": {str(i): dataclasses.asdict(m) for i, m in materials.items()},
            }
            _cache.store(path, {"color": color, "depth": depth, "material_ids": ids, "times": times}, meta)
    lf = LightField(cameras, color, depth, frame_rate=frame_rate, first_frame=first_frame, name=scene.name)
    return SceneRender(lf, ids, materials, times, scene, cached=entry is not None)


def render_classroom(**options) -> SceneRender:
    """Render the classroom scene (at t = 0) for a planar camera array: a 4D light field.

    Keyword arguments (all optional):
        rows, cols, width, height, spacing, hfov_deg: the array, as :func:`default_camera_array` takes them
            (its defaults: the 4×4 array of 192×120 pixels); not used when ``cameras`` is given.
        cameras: an explicit camera array (e.g. per-camera principal points).
        seed: texture / colour seed of the scene, also seeds the sensor noise (default 0).
        noise_sigma: Gaussian sensor noise σ on the 8-bit scale, independent per camera (default 0: none).
        supersample: render at this factor without MSAA, then reduce (colour: box filter in linear
            light; depth and material id: the median of each block, never a blend of two surfaces; default 1).
        cache: read / write the fixture cache (see :mod:`froxwarp.scenes._cache`; default True).
        progress: tqdm progress bar (default: when rendering more than 4 views).
    """
    _check_keywords("render_classroom", options)
    return _render_classroom("classroom", 1, None, None, **options)


def render_classroom_video(
    *,
    frames: int = 4,
    frame_rate: float = 24.0,
    trigger_offsets: str | Sequence[float] | None = None,
    first_frame: int = 0,
    **options,
) -> SceneRender:
    """Render the animated classroom (spinning colour disk, moving globe): a 5D light field of T frames.

    Each camera renders the scene at its own trigger time ``t = (frame + trigger_offset) / frame_rate``
    seconds, so sub-framed capture is simulated truthfully.

    Args:
        frames: number of frames T.
        frame_rate: frames per second.
        trigger_offsets: ``None`` keeps the array's offsets (0 for :func:`default_camera_array`:
            synchronous capture); a pattern of :func:`froxwarp.cameras.trigger_pattern` (``"sync"``,
            ``"columns"``: column j triggers at j/cols of a frame, ``"rows"``, ``"checkerboard"``) or one
            offset per camera in [0, 1) frames.
        first_frame: the recording frame of the first rendered frame (render a window of a long video:
            frames ``first_frame … first_frame + frames − 1``; the light field's ``first_frame``).
        options: the keyword arguments of :func:`render_classroom`.
    """
    _check_keywords("render_classroom_video", options)
    if int(frames) < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    if not (np.isfinite(frame_rate) and frame_rate > 0):
        raise ValueError(f"frame_rate must be positive frames per second, got {frame_rate}")
    if int(first_frame) < 0:
        raise ValueError(f"first_frame must be >= 0, got {first_frame}")
    return _render_classroom("classroom_video", int(frames), float(frame_rate), trigger_offsets,
                             first_frame=int(first_frame), **options)


def _render_classroom(
    name: str,
    frames: int,
    frame_rate: float | None,
    trigger_offsets: str | Sequence[float] | None,
    /,
    *,
    cameras: CameraArray | None = None,
    seed: int = 0,
    noise_sigma: float = 0.0,
    supersample: int = 1,
    cache: bool = True,
    progress: bool | None = None,
    first_frame: int = 0,
    **array,
) -> SceneRender:
    """The classroom seen by ``cameras`` (default: ``default_camera_array(**array)``) with the trigger offsets
    ``trigger_offsets`` (see :func:`render_classroom_video`), ``frames`` frames at ``frame_rate`` (None: a
    still), cached as ``name``."""
    if cameras is None:
        cameras = default_camera_array(**array)
    if trigger_offsets is not None:
        cameras = cameras.with_trigger_pattern(trigger_offsets)
    return _render_cached(
        name=name, scene=classroom_scene(seed), cameras=cameras, seed=seed, frames=frames, frame_rate=frame_rate,
        noise_sigma=noise_sigma, supersample=supersample, cache=cache, progress=progress, first_frame=first_frame,
    )


def _check_keywords(caller: str, options: dict) -> None:
    """The TypeError Python raises for a keyword ``caller`` does not take (see :func:`render_classroom`)."""
    known = set(inspect.signature(default_camera_array).parameters)
    known |= {p.name for p in inspect.signature(_render_classroom).parameters.values() if p.kind is p.KEYWORD_ONLY}
    for key in options:
        if key not in known:
            raise TypeError(f"{caller}() got an unexpected keyword argument {key!r}")
