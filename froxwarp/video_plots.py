"""Figures of light-field video (paper section 4): point timelines (fig. 9), synchronous vs sub-framed
capture (fig. 10) and the sub-framing trade. Matplotlib figures made without pyplot (save them with
:func:`froxwarp.plots.save_figure`); colours on the 0–1 display scale.

* :func:`plot_point_timelines` — for chosen scene points, the colour of every ray per camera over time
  (time slices, in frames), with the point's temporal class in the title (paper fig. 9).
* :func:`plot_capture_comparison` — the same moment rendered from captures with different trigger patterns,
  next to the truth, cropped around a moving object (paper fig. 10).
* :func:`plot_subframing_trade` — moving-object position error against rays per froxel per time slice,
  one point per trigger pattern.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .field import FroxelField
from .plots import SERIES_COLORS, paper_style, subplots
from .temporal import TEMPORAL_CLASS_NAMES, TemporalClassification

__all__ = ["example_points", "plot_capture_comparison", "plot_point_timelines", "plot_subframing_trade"]


def example_points(field: FroxelField, temporal: TemporalClassification, video) -> dict[str, int]:
    """Scene points of the animated classroom for :func:`plot_point_timelines` (the paper's fig. 9 choice): a
    static back-wall point, a changing colour-disk point and a changing globe point, each the one with the most
    rays. ``field`` must carry the material ids as labels (``video.labelled_lightfield()``)."""
    from .temporal import TemporalState

    if field.majority_label is None:
        raise ValueError("example_points needs a field with labels (froxelize video.labelled_lightfield())")
    label = field.numpy("majority_label")
    counts = field.numpy("counts")
    point = temporal.froxel_point.numpy()
    state = temporal.point_state.numpy()[point]
    chosen = {}
    for name, material, want in (("back wall", "wall_back", TemporalState.STATIC),
                                 ("colour disk", "color_disk", TemporalState.CHANGING),
                                 ("globe", "globe", TemporalState.CHANGING)):
        sel = np.flatnonzero((label == video.material_id(material)) & (state == want))
        if sel.size:
            chosen[name] = int(point[sel[np.argmax(counts[sel])]])
    return chosen


def plot_point_timelines(field: FroxelField, temporal: TemporalClassification, points: Mapping[str, int], *,
                         width: float = 7.0) -> Figure:
    """Ray colours per camera over time for the scene points ``points`` (``{label: point id}``), one panel each.

    Each dot is one ray at its time slice's time (frames: ``first_frame + t / subdivisions``), in its own
    colour, placed in a column per camera; a changing point's colours move over time, a static one's stay.
    """
    if not points:
        raise ValueError("points is empty: pass {label: point id}")
    begin, froxels = temporal.point_begin.numpy(), temporal.point_froxels.numpy()
    classes = temporal.classes.numpy()
    t_slice = field.ijkt()[3]
    n_sub = field.grid.time_subdivisions
    offsets = field.numpy("offsets")
    color = field.numpy("ray_color").astype(np.float32) / np.float32(field.color_scale)
    camera = field.numpy("ray_camera")
    n_cams = field.cameras.num_cameras
    with paper_style():
        fig, axes = subplots(1, len(points), figsize=(width, 2.3), squeeze=False)
        for ax, (label, p) in zip(axes[0], points.items()):
            if not 0 <= p < temporal.num_points:
                raise IndexError(f"point {p} ({label!r}) outside the {temporal.num_points} scene points")
            members = froxels[begin[p]:begin[p + 1]]
            for f in members:
                rays = slice(offsets[f], offsets[f + 1])
                time = field.first_frame + t_slice[f] / n_sub
                ax.scatter(np.full(rays.stop - rays.start, time), camera[rays], c=np.clip(color[rays], 0, 1), s=14,
                           edgecolors="0.3", linewidths=0.3)
            cls = TEMPORAL_CLASS_NAMES[classes[members[0]]] if len(members) else "—"
            ax.set_title(f"{label}: {cls}")
            ax.set_xlabel("time (frames)")
            ax.set_ylim(-0.5, n_cams - 0.5)
        axes[0][0].set_ylabel("camera")
        fig.tight_layout()
    return fig


def plot_capture_comparison(images: Mapping[str, np.ndarray], *, crop: tuple[slice, slice] | None = None,
                            errors: Mapping[str, str] | None = None, width: float = 7.0) -> Figure:
    """Images side by side (``{title: (H, W, 3) 0–1}``, e.g. truth, synchronous, columns), cropped to ``crop``
    ``(rows, cols)``, each titled with its entry of ``errors`` when given."""
    if not images:
        raise ValueError("images is empty")
    with paper_style():
        fig, axes = subplots(1, len(images), figsize=(width, width / len(images) * 0.8), squeeze=False)
        for ax, (title, image) in zip(axes[0], images.items()):
            shown = np.clip(np.asarray(image, np.float32), 0, 1)
            ax.imshow(shown if crop is None else shown[crop], interpolation="nearest")
            ax.set_title(title + (f"\n{errors[title]}" if errors and title in errors else ""))
            ax.set_xticks([])
            ax.set_yticks([])
        fig.tight_layout()
    return fig


def plot_subframing_trade(rows: Sequence[Mapping[str, Any]], *, width: float = 3.6) -> Figure:
    """Moving-object centroid error (pixels) against rays per froxel per time slice, one point per row
    (``pattern``, ``rays_per_froxel``, ``centroid_px`` and optionally ``centroid_px_hold``: the same with
    ``hold=True``), labelled with the pattern and its time slices per frame."""
    with paper_style():
        fig, ax = subplots(figsize=(width, 2.6))
        for i, row in enumerate(rows):
            colour = SERIES_COLORS[i % len(SERIES_COLORS)]
            ax.scatter(row["rays_per_froxel"], row["centroid_px"], color=colour, s=28, zorder=3)
            ax.annotate(f"{row['pattern']} ({row['slices_per_frame']}/frame)", (row["rays_per_froxel"], row["centroid_px"]),
                        textcoords="offset points", xytext=(4, 4), fontsize=7)
            if row.get("centroid_px_hold") is not None:
                ax.scatter(row["rays_per_froxel"], row["centroid_px_hold"], facecolors="none", edgecolors=colour, s=28)
        ax.set_xlabel("rays per froxel per time slice")
        ax.set_ylabel("moving object's centroid error (px)")
        ax.set_ylim(bottom=0)
        ax.set_title("Sub-framing: temporal resolution vs rays per slice\n(filled: hold='latest', open: hold=True)")
        fig.tight_layout()
    return fig
