"""Evaluation protocols: how well a froxel field reproduces and predicts views, next to the DIBR baseline.

(a) :func:`round_trip` — original-view round trip: render every capture camera from a field (full or
    reduced) and compare with the captured image. For a full field this is the back-transform to the
    two-plane parameterisation (exact with ``own_rays``); for a reduced field it measures what the
    reduction lost.
(b) :func:`leave_one_out` — novel-view prediction: for each camera c, froxelize the light field without c,
    render c's pose and compare with c's captured image; the DIBR baseline forward-warps the remaining
    views into the same pose, so every number has a comparison.

Scores are computed on the 0–1 colour scale (``data_range = 1``) over the pixels whose ground-truth
depth is valid (see :func:`froxwarp.metrics.valid_depth_mask`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import metrics
from .dibr import DibrRenderer
from .field import FroxelField
from .transform import froxelize
from .grid import FroxelGrid
from .lightfield import LightField
from .rendering import HOLE, Renderer, RenderResult, _capture_time

__all__ = ["Evaluation", "ViewScore", "leave_one_out", "round_trip", "score_view"]


@dataclasses.dataclass(frozen=True)
class ViewScore:
    """Quality of one rendered view against its ground truth.

    Attributes:
        camera: capture camera index (in the full light field).
        psnr, ssim: on valid ground-truth pixels (0–1 scale).
        coverage: fraction of valid ground-truth pixels the render covered (mask ≠ hole).
        holes: valid ground-truth pixels left uncovered.
        seconds: render time (wall clock, synchronised), or None.
    """

    camera: int
    psnr: float
    ssim: float
    coverage: float
    holes: int
    seconds: float | None = None


def _over_views(score: str, statistic: Callable[[list[float]], Any], doc: str) -> property:
    """A read-only :class:`Evaluation` property: ``statistic`` of one :class:`ViewScore` field over the views."""
    return property(lambda self: float(statistic([getattr(s, score) for s in self.scores])), doc=doc)


@dataclasses.dataclass
class Evaluation:
    """Scores of one method over a set of views."""

    protocol: str
    method: str
    scores: list[ViewScore]
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    mean_psnr = _over_views("psnr", np.mean, "Mean PSNR over the views (dB).")
    min_psnr = _over_views("psnr", np.min, "Lowest PSNR of a view (dB).")
    mean_ssim = _over_views("ssim", np.mean, "Mean SSIM over the views.")
    min_ssim = _over_views("ssim", np.min, "Lowest SSIM of a view.")

    @property
    def total_holes(self) -> int:
        return int(sum(s.holes for s in self.scores))

    def psnr_of(self, camera: int) -> float:
        return next(s.psnr for s in self.scores if s.camera == camera)

    def to_dict(self) -> dict[str, Any]:
        return {
            "protocol": self.protocol, "method": self.method,
            "mean_psnr": self.mean_psnr, "min_psnr": self.min_psnr,
            "mean_ssim": self.mean_ssim, "min_ssim": self.min_ssim, "holes": self.total_holes,
            "views": [dataclasses.asdict(s) for s in self.scores], "info": self.info,
        }

    def summary(self) -> str:
        return (f"{self.protocol} / {self.method}: PSNR mean {self.mean_psnr:.2f} dB (min {self.min_psnr:.2f}), "
                f"SSIM mean {self.mean_ssim:.4f} (min {self.min_ssim:.4f}), {self.total_holes} holes "
                f"over {len(self.scores)} views")


def score_view(result: RenderResult, color: np.ndarray, depth: np.ndarray | None = None, *, camera: int = -1,
               seconds: float | None = None) -> ViewScore:
    """Score a render against ground-truth colour (H, W, 3; uint8 or 0–1 float) and depth (validity)."""
    gt = np.asarray(color)
    gt = gt.astype(np.float32) / 255.0 if gt.dtype == np.uint8 else gt.astype(np.float32)
    valid = np.ones(gt.shape[:2], bool) if depth is None else metrics.valid_depth_mask(depth)
    covered = result.mask != HOLE
    n_valid = max(1, int(valid.sum()))
    return ViewScore(
        camera=int(camera),
        psnr=metrics.psnr(gt, result.color, data_range=1.0, mask=valid),
        ssim=metrics.ssim(gt, result.color, data_range=1.0, mask=valid),
        coverage=float((covered & valid).sum()) / n_valid,
        holes=int((~covered & valid).sum()),
        seconds=seconds,
    )


def _timed_score(render: Callable[[], RenderResult], color, depth, camera: int, *, warm_up: bool = False) -> ViewScore:
    """Score ``render()`` (synchronised, wall clock), after an untimed first call with ``warm_up``."""
    if warm_up:
        render()  # kernel load, buffers
    start = time.perf_counter()
    result = _synced(render())
    seconds = time.perf_counter() - start
    return score_view(result, color, depth, camera=camera, seconds=seconds)


def round_trip(
    field: FroxelField,
    lightfield: LightField,
    *,
    frame: int = 0,
    cameras: Sequence[int] | None = None,
    method: str | None = None,
    **render_options,
) -> Evaluation:
    """(a) Render the original views of ``field`` and score them against ``lightfield`` (same cameras).

    Args:
        field: a full or reduced field of ``lightfield``.
        frame: which frame (each camera at its own capture time in that frame).
        cameras: camera indices (default all).
        render_options: passed to :meth:`froxwarp.rendering.Renderer.render` (e.g. ``own_rays=False``).
    """
    if len(field.cameras) != lightfield.num_cameras:
        raise ValueError("field and light field have different camera arrays")
    renderer = Renderer(field)
    ids = list(range(lightfield.num_cameras)) if cameras is None else [int(c) for c in cameras]
    out = []
    for k in ids:
        cam, t = field.cameras[k], _capture_time(field, k, frame)
        color, depth = lightfield.view(k, frame)
        out.append(_timed_score(lambda: renderer.render(cam, time=t, **render_options), color, depth, k))
    name = method or ("froxwarp" if field.reduction is None else f"froxwarp[{field.reduction}]")
    return Evaluation("round-trip", name, out, info={
        "frame": frame, "reduction": field.reduction, "rays": field.num_rays, "froxels": field.num_froxels,
        "options": {k: v for k, v in render_options.items()},
    })


def leave_one_out(
    lightfield: LightField,
    *,
    cameras: Sequence[int] | None = None,
    frame: int = 0,
    grid_options: dict[str, Any] | None = None,
    reduce: str | Callable[[FroxelField], FroxelField] | None = None,
    device=None,
    render_options: dict[str, Any] | None = None,
    dibr_options: dict[str, Any] | None = None,
    baseline: bool = True,
) -> dict[str, Evaluation]:
    """(b) Leave-one-out novel views: build the field without camera c, render c, compare with c's image.

    Args:
        lightfield: the full capture (4D, or one ``frame`` of a video).
        cameras: cameras to leave out in turn (default all).
        grid_options: ``FroxelGrid.from_cameras`` keywords (``lateral_scale``, ``depth_scale``) for the
            field of the remaining cameras.
        reduce: optionally reduce each leave-one-out field first: a :data:`froxwarp.reduction.MODES` name or
            a callable ``field → field``.
        device: Warp device for froxelize, render and DIBR.
        render_options, dibr_options: keywords of the froxel renderer and of the DIBR baseline.
        baseline: also score DIBR (from the same remaining views).

    Returns:
        ``{"froxwarp": Evaluation, "dibr": Evaluation}`` (the latter when ``baseline``).
    """
    lf = lightfield if lightfield.num_frames == 1 else lightfield.frames(slice(frame, frame + 1))
    ids = list(range(lf.num_cameras)) if cameras is None else [int(c) for c in cameras]
    render_options = dict(render_options or {})
    dibr_options = dict(dibr_options or {})
    reducer = _reducer(reduce)
    dibr_renderer = DibrRenderer(lf, device=device) if baseline else None
    frox_scores, dibr_scores = [], []
    for k in ids:
        rest = lf.without_camera(k)
        grid = FroxelGrid.from_cameras(rest.cameras, **(grid_options or {}))
        field = froxelize(rest, grid, device=device)
        if reducer is not None:
            field = reducer(field)
        target = lf.cameras[k]
        color, depth = lf.view(k)
        renderer = Renderer(field)
        frox_scores.append(_timed_score(lambda: renderer.render(target, **render_options), color, depth, k,
                                        warm_up=True))
        if dibr_renderer is not None:
            dibr_scores.append(_timed_score(lambda: dibr_renderer.render(target, exclude=[k], **dibr_options),
                                            color, depth, k, warm_up=True))
    info = {"frame": frame, "grid_options": grid_options or {}, "reduce": reduce if isinstance(reduce, str) else
            (None if reduce is None else getattr(reduce, "__name__", "callable"))}
    out = {"froxwarp": Evaluation("leave-one-out", "froxwarp", frox_scores,
                                  info={**info, "options": render_options})}
    if baseline:
        out["dibr"] = Evaluation("leave-one-out", "dibr", dibr_scores, info={**info, "options": dibr_options})
    return out


def _synced(result: RenderResult) -> RenderResult:
    import warp as wp

    wp.synchronize_device(result.color_array.device)
    return result


def _reducer(reduce):
    if reduce is None:
        return None
    if callable(reduce):
        return reduce
    from .reduction import reduce as reduce_field

    return lambda field: reduce_field(field, reduce)
