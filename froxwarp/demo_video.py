"""The light-field video part of ``froxwarp demo --frames N``: temporal classes, the 5D reduction and the
sub-framing comparison on the animated classroom (a section of the demo report).

The classroom video is captured by the demo's array with column-group sub-framing (and, for the comparison,
synchronously), streamed in windows (:func:`froxwarp.video.stream`), classified static / changing per scene
point, reduced over each window, and its original views rendered at every frame; the moving globe's
position at sub-frame times is measured against pyrender's truth for both captures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import report as rep
from ._device import StageTimer
from .io.images import save_png

__all__ = ["VIDEO_FRAME_RATE", "run_video_demo"]

#: Frames per second of the demo's animation (the globe moves visibly from frame to frame).
VIDEO_FRAME_RATE = 12.0


def run_video_demo(out: Path, *, frames: int, rows: int, cols: int, width: int, height: int, spacing: float,
                   hfov_deg: float, seed: int, cache: bool, classify_options: dict[str, Any], device,
                   stages: StageTimer) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the video section into ``out`` (figures under ``out/video``); returns (report data, image paths)."""
    from . import video as fv
    from .motion import moving_object_errors
    from .plots import save_plot
    from .rendering import capture_time
    from .scenes import render_classroom_video
    from .metrics import ssim
    from .rendering import Renderer, render
    from .transform import froxelize
    from .video_plots import example_points, plot_capture_comparison, plot_point_timelines

    if frames < 2:
        raise ValueError(f"frames must be >= 2 for the video demo, got {frames}")
    array = dict(rows=rows, cols=cols, width=width, height=height, spacing=spacing, hfov_deg=hfov_deg, seed=seed,
                 cache=cache, progress=stages.stream is not None)
    captures = {}
    with stages.stage("video_scene", f"rendering the animated classroom ({frames} frames, columns and sync)"):
        for pattern in ("columns", "sync"):
            captures[pattern] = render_classroom_video(frames=frames, frame_rate=VIDEO_FRAME_RATE,
                                                       trigger_offsets=pattern, **array)
    video = captures["columns"]
    window = min(frames, 4)
    windows, ssims, timeline = [], [], None
    with stages.stage("video_pipeline", f"streaming {frames} frames in windows of {window}"):
        source = fv.open_video(video.labelled_lightfield())
        for result in fv.stream(source, window=window, device=device, classify_options=classify_options,
                                keep_full=timeline is None, keep_lightfield=True):
            if result.field is not None and timeline is None:
                timeline = (result.field, result.temporal)
            renderer = Renderer(result.reduced)
            for frame in result.frames:
                for view in _views(rows, cols):
                    image = renderer.render(result.reduced.cameras[view], time=capture_time(result.reduced, view, frame))
                    ssims.append(ssim(image.color, result.lightfield.color_float(frame - result.frames.start, view)))
            windows.append(result.report)
    images: dict[str, Any] = {}
    if timeline is not None:
        points = example_points(*timeline, video)
        if points:
            fig = plot_point_timelines(*timeline, points)
            images["timelines"] = rep.relpath(save_plot(fig, out / "video" / "timelines.png"), out)
    times = [1.0 + (j + 0.5) / 4 for j in range(4)]
    target = video.cameras.reference.with_(position=np.zeros(3))
    comparison: dict[str, Any] = {}
    with stages.stage("video_subframing", "sub-framed vs synchronous capture at sub-frame times"):
        truth_color, _, truth_ids = video.truth(target, times)
        shown = {"truth": truth_color[1].astype(np.float32) / 255.0}
        for pattern, capture in captures.items():
            errs = moving_object_errors(capture, ["globe"], target, times, device=device)["latest"]
            comparison[pattern] = {"centroid_px": float(np.mean([e["centroid_px"] for e in errs])),
                                   "iou": float(np.mean([e["iou"] for e in errs]))}
            shown[pattern] = render(froxelize(capture.lightfield, device=device), target, time=times[1]).color
        ys, xs = np.nonzero(truth_ids[1] == video.material_id("globe"))
        crop = None if not ys.size else (slice(max(0, ys.min() - 8), ys.max() + 8),
                                         slice(max(0, xs.min() - 8), xs.max() + 8))
        fig = plot_capture_comparison(shown, crop=crop, errors={p: f"{v['centroid_px']:.2f} px"
                                                                  for p, v in comparison.items()})
        images["comparison"] = rep.relpath(save_plot(fig, out / "video" / "subframing.png"), out)
        images["truth"] = rep.relpath(save_png(out / "video" / "truth.png", truth_color[1]), out)
    data = {
        "frames": frames, "frame_rate": VIDEO_FRAME_RATE, "window": window, "pattern": "columns",
        "rays": sum(w["rays"] for w in windows), "rays_4d": sum(w["rays_4d"] for w in windows),
        "rays_5d": sum(w["rays_5d"] for w in windows),
        "points": {k: sum(w["points"][k] for w in windows) for k in windows[0]["points"]},
        "classes": {k: sum(w["classes"][k] for w in windows) for k in windows[0]["classes"]},
        "ssim_original_views": {"min": float(np.min(ssims)), "mean": float(np.mean(ssims)), "count": len(ssims)},
        "subframing": {"times": times, "object": "globe", "target": "array centre", **comparison},
        "windows": windows,
    }
    return data, images


def _views(rows: int, cols: int) -> list[int]:
    """The corner cameras and the one nearest the centre (what the demo scores at every frame)."""
    n = rows * cols
    return sorted({0, cols - 1, n - cols, n - 1, (rows // 2) * cols + cols // 2})
