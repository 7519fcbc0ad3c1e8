"""Light-field video streamed in windows: memory bounded by the window, not the video's length.

A :class:`VideoSource` hands out frames of a light-field video (a file or folder, a light field in memory, an
iterator of frames) and :func:`windows` cuts it into windows of ``window`` frames every ``step`` frames (``step <
window``: overlapping; ``step == window``: abutting, the default); both live in :mod:`froxwarp.video_source`
(below this module and the stager, :mod:`froxwarp.streaming`) and are re-exported here.
Each window is a light field whose ``first_frame`` is its recording frame, so times stay those of the
recording (``fw.render(field, camera, time=t)``).

:func:`stream` runs the video pipeline per window — froxelize, classify, temporal classes, 5D reduction
(:func:`froxwarp.reduce_temporal`) — and yields a :class:`WindowResult` per window, whose ``report`` holds
rays kept (5D against the 4D reduction frame by frame), seconds per stage and bytes per stage. A video without
depth (a real capture: colour only) streams with ``depth="estimate"``: each window's depth is estimated
(:func:`froxwarp.estimate_depth`, frame by frame) with the last frame of the window before as its prior. A window's
working set is released before the next window is read, so memory is bounded by the window, not the video:

* the light field: 7 bytes per ray (uint8 RGB + float32 depth; 15 with float32 colour; +4 with labels);
* the field: 19 bytes per stored ray (uint8 colour 3, depth 4, camera 4, pixel 8) and 64 bytes per froxel
  (72 with labels; :data:`froxwarp.field.FIELD_SCHEMA`), plus the transform's scratch while it runs (hash table, CSR);
* classification, temporal classes and the 5D reduction: per-ray flags and per-froxel arrays, and the
  reduced field itself.

Measured peak memory against video length (flat in the window, not the frame count):
``benchmarks/results/video_cpu.md`` (``python -m benchmarks.run --suite video``).

:class:`WindowedVideo` keeps the reduced windows (what a player needs) and renders any (pose, time); it lives in
:mod:`froxwarp.playback` (below this module and the stores) and is re-exported here.
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Iterator
from typing import Any

import numpy as np
import warp as wp

from ._device import resolve_device, synchronize_stream
from .classification import Classification, classify
from .field import FroxelField
from .lightfield import LightField
from .playback import WindowedVideo
from .temporal import TemporalClassification, classify_temporal
from .temporal_reduction import reduce_temporal
from .transform import froxelize
from .video_source import VideoSource, open_video, window_parts, window_ranges, windows

__all__ = ["VideoSource", "WindowResult", "WindowedVideo", "open_video", "stream", "window_parts", "window_ranges",
           "windows"]


@dataclasses.dataclass(eq=False)
class WindowResult:
    """One window of :func:`stream`: its fields (on the device) and report (JSON-ready); ``lightfield`` is the
    window's input when asked for (``keep_lightfield=True``)."""

    frames: range
    field: FroxelField | None
    classification: Classification | None
    temporal: TemporalClassification | None
    reduced: FroxelField
    report: dict[str, Any]
    lightfield: LightField | None = None


def stream(
    source: VideoSource,
    *,
    window: int,
    step: int | None = None,
    frames: range | None = None,
    device: str | wp.context.Device | None = None,
    grid=None,
    classify_options: dict[str, Any] | None = None,
    temporal_options: dict[str, Any] | None = None,
    mode: str = "median-lambertian",
    keep_full: bool = False,
    keep_lightfield: bool = False,
    depth: str = "given",
    depth_options=None,
    staging: bool = True,
    read_ahead: bool = True,
    slots: int = 2,
    graphs: bool = True,
) -> Iterator[WindowResult]:
    """The video pipeline per window: [estimate depth →] froxelize → classify → classify_temporal →
    reduce_temporal.

    Args:
        source: from :func:`open_video`.
        window, step, frames: the windows (:func:`window_ranges`).
        device: Warp device; grid: the froxel raster (default native).
        classify_options: keywords of :func:`froxwarp.classify` (default ``method="aware"``).
        temporal_options: keywords of :func:`froxwarp.classify_temporal`.
        mode: the 4D reduction inside the 5D one.
        keep_full: keep each window's full field, classification and temporal classes in its result (more
            memory); by default only the reduced field and the report stay.
        keep_lightfield: keep each window's input light field in its result (to score renders against it; with
            ``depth="estimate"`` it carries the estimated depth).
        depth: ``"given"`` (the source's own depth; a window without depth raises
            :class:`~froxwarp.lightfield.NoDepthError`) or ``"estimate"`` (:func:`froxwarp.estimate_depth` per
            window, any given depth ignored; the window before passes its last frame as ``previous=``: sweep
            range and, with ``reuse_previous``, the temporal prior). The report's ``depth`` says which, with the
            estimate's seconds, unreliable (NaN) share and warnings.
        depth_options: a :class:`froxwarp.DepthOptions` for ``depth="estimate"`` (default: the estimator's).
        staging, read_ahead, slots: with given depth and ``staging`` (the default), windows are staged ahead by
            a :class:`froxwarp.streaming.WindowStager` — read in a thread (``read_ahead``) into a ring of
            ``slots`` pre-allocated windows (pinned host memory on CUDA) and uploaded on a copy stream while the
            window before computes. The report's ``seconds``
            then hold ``read``, ``stage``, ``upload`` and ``wait`` beside the stages, and ``latency``: the time
            from the arrival of the window's last frame to its reduced field. ``staging=False`` reads each window
            in the caller's thread and uploads it from pageable memory inside the transform (the path before
            staging; kept for comparison and for hosts short of pinned memory). ``graphs``: on CUDA the staged
            transform replays its fixed launch sequences as CUDA graphs.
    """
    if depth not in ("given", "estimate"):
        raise ValueError(f"depth = {depth!r}: expected 'given' or 'estimate'")
    dev = resolve_device(device)
    options = dict(grid=grid, classify_options={"method": "aware", **(classify_options or {})},
                   temporal_options=temporal_options or {}, mode=mode, keep_full=keep_full,
                   keep_lightfield=keep_lightfield)
    if depth == "given" and staging:
        yield from _stream_staged(source, dev, window=window, step=step, frames=frames, read_ahead=read_ahead,
                                  slots=slots, graphs=graphs, options=options)
        return
    it = windows(source, window=window, step=step, frames=frames)
    previous = None  # the last frame of the window before's depth estimate
    while (lf := next(it, None)) is not None:
        estimate = None
        if depth == "estimate":
            from .depth_estimation import estimate_depth

            t0 = _time.perf_counter()
            estimate = estimate_depth(lf.without_depth(), device=dev, options=depth_options, previous=previous)
            estimate.info["wall_seconds"] = _time.perf_counter() - t0
            estimate.info["previous_window"] = previous is not None
            lf, previous = estimate.lightfield, _last_frame(estimate)
        result = _run_window(lf, dev, estimate=estimate, **options)
        lf = estimate = None  # release this window's light field before the next one is read
        yield result
        result = None
        if not dev.is_cuda:
            _return_freed_memory()


def _stream_staged(source: VideoSource, dev, *, window, step, frames, read_ahead, slots, graphs, options
                   ) -> Iterator[WindowResult]:
    """:func:`stream` with given depth: windows staged ahead (:class:`~froxwarp.streaming.WindowStager`)."""
    from .streaming import WindowStager

    with WindowStager(source, window=window, step=step, frames=frames, device=dev, slots=slots,
                      read_ahead=read_ahead, graphs=graphs) as stager:
        for staged in stager:
            result = _run_window(staged.lightfield, dev, staged=staged, **options)
            staged = None
            yield result
            result = None
            if not dev.is_cuda:
                _return_freed_memory()


def _return_freed_memory() -> None:
    """Hand the heap's freed pages back to the OS (glibc ``malloc_trim``): without it glibc keeps the high-water
    mark of earlier windows mapped and the resident set creeps up (measured: 532 → 771 MiB over 8 windows of
    4×4 × 320×200 × 4 frames, flat at ~260 MiB with it). A no-op where there is no glibc."""
    global _MALLOC_TRIM
    if _MALLOC_TRIM is None:
        try:
            import ctypes

            _MALLOC_TRIM = ctypes.CDLL("libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _MALLOC_TRIM = False
    if _MALLOC_TRIM:
        _MALLOC_TRIM(0)


_MALLOC_TRIM = None


def _last_frame(estimate):
    """``estimate`` cut to its last frame (copies), which is all the next window's ``previous=`` reads: the
    window's colour and depth are not kept alive for the next window."""
    last = estimate.depth.shape[0] - 1
    lf = estimate.lightfield.frames(slice(last, last + 1))
    lf = lf.replace(color=lf.color.copy(), depth=lf.depth.copy(),
                    labels=None if lf.labels is None else lf.labels.copy())
    return dataclasses.replace(estimate, depth=lf.depth, confidence=estimate.confidence[last:].copy(), lightfield=lf)


def _run_window(lf: LightField, dev, *, grid, classify_options, temporal_options, mode, keep_full,
                keep_lightfield, estimate=None, staged=None) -> WindowResult:
    """One window through the pipeline; only what the result keeps outlives the call. A ``staged`` window
    (:class:`~froxwarp.streaming.StagedWindow`) is transformed from its device slot, which is given back as
    soon as the transform is enqueued."""
    seconds: dict[str, float] = {}
    if estimate is not None:
        seconds["depth"] = float(estimate.info.get("wall_seconds", estimate.info.get("seconds", 0.0)))
    else:
        lf.require_depth(f"window of frames {lf.first_frame}..{lf.first_frame + lf.num_frames - 1}")

    def timed(name, fn, *args, **kwargs):
        # the compute stream only: a device-wide synchronisation would wait for the next window's upload
        synchronize_stream(dev)
        t0 = _time.perf_counter()
        out = fn(*args, **kwargs)
        synchronize_stream(dev)
        seconds[name] = _time.perf_counter() - t0
        return out

    if staged is not None:
        seconds.update(staged.seconds)
        field = timed("transform", froxelize, staged.resident, grid, device=dev)
        kept = staged.release(keep_lightfield=keep_lightfield)
        lf = staged.lightfield  # metadata only from here on (its memory may be refilled)
    else:
        field = timed("transform", froxelize, lf, grid, device=dev)
        kept = lf if keep_lightfield else None
    classes = timed("classify", classify, field, assign=False, **classify_options)
    temporal = timed("temporal", classify_temporal, field, classes, **temporal_options)
    reduced = timed("reduce", reduce_temporal, field, temporal, classes, mode=mode)
    rng = range(lf.first_frame, lf.first_frame + lf.num_frames)
    red = reduced.info["reduction"]
    report = {
        "frames": [rng.start, rng.stop - 1], "rays": lf.num_rays, "valid_rays": field.num_rays,
        "froxels": field.num_froxels, "rays_4d": red["rays_4d"], "rays_5d": reduced.num_rays,
        "froxels_5d": reduced.num_froxels, "window_froxels": red["window_froxels"],
        "kept_5d_vs_4d": reduced.num_rays / max(1, red["rays_4d"]),
        "points": temporal.point_counts, "classes": temporal.counts, "changed_by": temporal.changed_by(),
        "seconds": seconds,
        "graph_replays": int(field.info.get("graph_replays", 0)),
        "bytes": {"lightfield": lf.nbytes, "field": field.nbytes, "reduced": reduced.nbytes},
        "depth": {"source": "given"} if estimate is None else {
            "source": "estimate", "seconds": seconds["depth"], "warnings": list(estimate.warnings),
            "unreliable_fraction": float(np.count_nonzero(np.isnan(estimate.depth))) / max(1, estimate.depth.size),
            "previous_window": bool(estimate.info.get("previous_window", False))},
    }
    if staged is not None:
        seconds["latency"] = _time.perf_counter() - staged.arrived
    if keep_full:
        return WindowResult(rng, field, classes, temporal, reduced, report, kept)
    return WindowResult(rng, None, None, None, reduced, report, kept)
