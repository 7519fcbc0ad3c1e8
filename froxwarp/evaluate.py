"""Evaluation protocols: how well a froxel field reproduces and predicts views, next to the DIBR baseline.

(a) :func:`round_trip` — original-view round trip: render every capture camera from a field (full or
    reduced) and compare with the captured image. For a full field this is the back-transform to the
    two-plane parameterisation (exact with ``own_rays``); for a reduced field it measures what the
    reduction lost.
(b) :func:`leave_one_out` — novel-view prediction: for each camera c, froxelize the light field without c,
    render c's pose and compare with c's captured image; the DIBR baseline forward-warps the remaining
    views into the same pose, so every number has a comparison.

The workflows of ``froxwarp eval`` and ``froxwarp demo`` build on them: :func:`reduce_modes` (one field per
reduction mode), :func:`round_trip_table` and :func:`leave_one_out_table` (summary rows per field or method).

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
from ._device import StageTimer
from .dibr import DibrRenderer
from .field import FroxelField
from .transform import froxelize
from .grid import FroxelGrid
from .lightfield import LightField
from .rendering import HOLE, Renderer, RenderResult, capture_time

__all__ = [
    "Evaluation",
    "ViewScore",
    "central_camera",
    "evaluation_row",
    "leave_one_out",
    "leave_one_out_table",
    "reduce_modes",
    "round_trip",
    "round_trip_table",
    "score_view",
]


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
        cam, t = field.cameras[k], capture_time(field, k, frame)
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


# -- workflows: summary rows over reduction modes and methods ------------------------------------------
def central_camera(cameras) -> int:
    """The camera nearest the array centre (ties: the lowest index)."""
    d = np.linalg.norm(cameras.positions - cameras.positions.mean(axis=0), axis=1)
    return int(np.argmin(d))


def evaluation_row(ev: Evaluation, **extra) -> dict[str, Any]:
    """``ev`` as one summary row: means and minima over the views (SSIM, PSNR dB, coverage), per-view scores."""
    seconds = [s.seconds for s in ev.scores if s.seconds is not None]
    return {
        **extra,
        "views": len(ev.scores),
        "ssim_mean": ev.mean_ssim, "ssim_min": ev.min_ssim,
        "psnr_mean": ev.mean_psnr, "psnr_min": ev.min_psnr,
        "coverage_mean": float(np.mean([s.coverage for s in ev.scores])) if ev.scores else float("nan"),
        "holes": ev.total_holes,
        "render_seconds_per_view": float(np.mean(seconds)) if seconds else None,
        "per_view": [dataclasses.asdict(s) for s in ev.scores],
    }


def reduce_modes(field: FroxelField, modes: Sequence[str], classification=None, *,
                 stages: StageTimer | None = None) -> dict[str, FroxelField]:
    """``{"full": field, mode: reduced field, ...}``; ``classification`` serves the modes that need one."""
    from .reduction import NEEDS_CLASSES, reduce

    stages = stages or StageTimer(enabled=False)
    fields = {"full": field}
    with stages.stage("reduce", f"reducing ({', '.join(modes)})" if modes else None):
        for m in modes:
            fields[m] = reduce(field, m, classification=classification if m in NEEDS_CLASSES else None)
    return fields


def round_trip_table(fields: dict[str, FroxelField], lightfield: LightField, views: Sequence[int], *,
                     frame: int = 0, stages: StageTimer | None = None) -> dict[str, dict[str, Any]]:
    """:func:`round_trip` of every field of :func:`reduce_modes`: one :func:`evaluation_row` each, plus rays
    and bytes kept and reduce seconds."""
    stages = stages or StageTimer(enabled=False)
    full = fields["full"]
    rows: dict[str, dict[str, Any]] = {}
    with stages.progress(desc=f"round trip ({len(views)} views per field)", total=len(fields), unit="field") as bar:
        for name, f in fields.items():
            ev = round_trip(f, lightfield, frame=frame, cameras=views, method=name)
            rows[name] = evaluation_row(
                ev, mode=name, rays=f.num_rays, froxels=f.num_froxels,
                kept_fraction=f.num_rays / max(1, full.num_rays),
                kept_fraction_of_capture=f.num_rays / max(1, full.input_rays),
                bytes=f.nbytes, reduce_seconds=f.info.get("reduction", {}).get("seconds", 0.0))
            bar.update(1)
    return rows


def leave_one_out_table(
    lightfield: LightField,
    holdouts: Sequence[int],
    *,
    modes: Sequence[str] = ("adaptive",),
    classify_options: dict[str, Any] | None = None,
    device=None,
    keep: Callable[[str, RenderResult], None] | None = None,
    stages: StageTimer | None = None,
) -> dict[str, Any]:
    """:func:`leave_one_out` for the full field, each of ``modes`` (classified with ``classify_options``) and
    DIBR from the 4 nearest views: one row per method (SSIM, PSNR dB, coverage, rays used, render seconds).

    ``keep(method, RenderResult)`` receives the renders of the first held-out camera (for report images).
    """
    from .reduction import NEEDS_CLASSES
    from .reduction import reduce as reduce_field

    n = lightfield.num_cameras
    if n < 2:
        raise ValueError("leave-one-out needs at least 2 cameras")
    bad = [k for k in holdouts if not 0 <= k < n]
    if bad:
        raise ValueError(f"holdout camera {bad[0]}: the light field has cameras 0..{n - 1}")
    stages = stages or StageTimer(enabled=False)
    holdouts = list(holdouts)
    first = holdouts[0]
    options = dict(classify_options or {})
    out: dict[str, Any] = {"camera": first, "cameras": holdouts,
                           "position": lightfield.cameras[first].position.tolist(), "methods": {}}

    def recorder(name: str, mode: str | None):
        order = iter(holdouts)
        rays: list[int] = []

        def fn(f):
            k = next(order)
            if mode is not None:
                f = reduce_field(f, mode, **(options if mode in NEEDS_CLASSES else {}))
            rays.append(f.num_rays)
            if keep is not None and k == first:
                keep(name, Renderer(f).render(lightfield.cameras[k]))
            return f

        fn.__name__ = mode or "full"
        return fn, rays

    with stages.stage("holdout", f"leave-one-out: camera(s) {', '.join(map(str, holdouts))}"):
        with stages.progress(desc="leave-one-out", total=1 + len(modes), unit="method") as bar:
            for i, mode in enumerate([None, *modes]):
                name = f"froxels ({mode or 'full'})"
                fn, rays = recorder(name, mode)
                evs = leave_one_out(lightfield, cameras=holdouts, reduce=fn, device=device, baseline=i == 0)
                out["methods"][name] = _loo_row(evs["froxwarp"], rays=int(round(float(np.mean(rays)))))
                if i == 0:
                    dibr_row = _loo_row(evs["dibr"], rays=lightfield.num_rays * (n - 1) // n)
                bar.update(1)
        out["methods"]["DIBR (4 views)"] = dibr_row
        if keep is not None:
            keep("DIBR (4 views)", DibrRenderer(lightfield, device=device).render(lightfield.cameras[first],
                                                                                  exclude=[first]))
    return out


def _loo_row(ev: Evaluation, *, rays: int) -> dict[str, Any]:
    row = evaluation_row(ev, rays=rays)
    row.update(ssim=row["ssim_mean"], psnr=row["psnr_mean"], coverage=row["coverage_mean"],
               render_seconds=row["render_seconds_per_view"])
    return row
