"""Temporal analysis of a light-field video per scene point: static or changing (paper section 4, fig. 9).

A scene point is one spatial froxel cell (i, j, k); its froxels in the field's time slices t hold what the
cameras saw of it over time. Each time slice's lambertian representative is the mean colour of its
non-outlier rays (8-bit sRGB display scale, as the classifier's thresholds). A point is **changing** when
its slice means of one trigger phase (sub-frame: the same cameras, frame after frame) scatter more than a
static point's would: more than the tolerance ``tau_change`` plus what
the per-ray noise — the larger of σ_n (the aware rule's sensor noise) and the pooled within-slice spread —
lets a mean of ``n_t`` rays wander with probability 1 − α (the rule: :mod:`froxwarp.kernels.temporal`).

A point whose occupancy changes — some trigger phase sees it in some frames but not in all (it appears,
vanishes, or is hidden for a while) — is changing too (``occupancy=True``, the default; the reason is
kept per point in ``point_flags``), so that a store-once reduction never draws it where it was not.

Combined with each froxel's surface class this gives the paper's fig. 9 classes (lambertian-static,
lambertian-changing, non-lambertian-static, non-lambertian-changing; ``outlier`` froxels count as lambertian).
Points seen in fewer than ``min_slices`` time slices of any one trigger phase, or with fewer than
``min_slices`` slices of at least ``min_rays`` usable rays in every phase, are **undetermined** — counted and reported in ``warnings``, never guessed.
Everything runs as Warp kernels on the field's device; the grouping is a radix sort, deterministic.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

import numpy as np
import warp as wp

from ._launch import display_of, tally_threads, warp_struct
from .aware import check_full_field, normal_quantile
from .classification import Classification
from .field import FroxelField
from .kernels import temporal as _k

__all__ = ["COLOR_CHANGED", "OCCUPANCY_CHANGED", "TEMPORAL_CLASS_NAMES", "TemporalClass", "TemporalClassification",
           "TemporalState", "classify_temporal"]

#: Bits of :attr:`TemporalClassification.point_flags` (the kernels' values).
COLOR_CHANGED = int(_k.COLOR_CHANGED)
OCCUPANCY_CHANGED = int(_k.OCCUPANCY_CHANGED)


class TemporalState(enum.IntEnum):
    """Per-point temporal state (the kernels' values, :mod:`froxwarp.kernels.temporal`)."""

    TOO_FEW_SLICES = _k.TOO_FEW_SLICES
    TOO_FEW_RAYS = _k.TOO_FEW_RAYS
    STATIC = _k.STATIC
    CHANGING = _k.CHANGING


class TemporalClass(enum.IntEnum):
    """Per-froxel class of the paper's fig. 9 (the kernels' values)."""

    UNDETERMINED = _k.UNDETERMINED
    LAMBERTIAN_STATIC = _k.LAMBERTIAN_STATIC
    LAMBERTIAN_CHANGING = _k.LAMBERTIAN_CHANGING
    NON_LAMBERTIAN_STATIC = _k.NON_LAMBERTIAN_STATIC
    NON_LAMBERTIAN_CHANGING = _k.NON_LAMBERTIAN_CHANGING


def _names(enum_cls: type[enum.IntEnum]) -> tuple[str, ...]:
    return tuple(c.name.lower().replace("_", "-") for c in enum_cls)


#: Fig. 9 class names in class-value order.
TEMPORAL_CLASS_NAMES = _names(TemporalClass)
_STATE_NAMES = _names(TemporalState)


@dataclasses.dataclass(eq=False)
class TemporalClassification:
    """Result of :func:`classify_temporal` (arrays on the field's device).

    Attributes:
        classes: int32 per froxel, :class:`TemporalClass` values.
        froxel_point: int32 per froxel, its scene point (points are numbered in spatial key order).
        point_state: int32 per point, :class:`TemporalState` values.
        point_slices: int32 per point, usable time slices (≥ ``min_rays`` rays) of the trigger phases that
            decided it (0 where undetermined).
        point_change: float32 per point, RMS change of its slice means over time (8-bit levels, max over
            channels; 0 where undetermined).
        point_flags: int32 per point, why it changes: bit 0 its colour (:data:`COLOR_CHANGED`), bit 1 its
            occupancy (:data:`OCCUPANCY_CHANGED`).
        point_begin, point_froxels: the grouping — point p's froxels are ``point_froxels[point_begin[p] :
            point_begin[p + 1]]``, in time-slice order (int32, P + 1 and F entries).
        counts: froxels per fig. 9 class name; point_counts: points per state name.
        params: the rule's parameters (tolerance and σ_n on the 8-bit scale, α, minimum counts).
        warnings: one line per undetermined group.
    """

    classes: wp.array
    froxel_point: wp.array
    point_state: wp.array
    point_slices: wp.array
    point_change: wp.array
    point_flags: wp.array
    point_begin: wp.array
    point_froxels: wp.array
    counts: dict[str, int]
    point_counts: dict[str, int]
    params: dict[str, Any]
    warnings: list[str]

    @property
    def num_points(self) -> int:
        return int(self.point_state.shape[0])

    @property
    def num_froxels(self) -> int:
        return int(self.classes.shape[0])

    def changed_by(self) -> dict[str, int]:
        """Changing points by reason: colour only, occupancy only, both."""
        flags = self.point_flags.numpy()
        return {"color": int(np.count_nonzero(flags == COLOR_CHANGED)),
                "occupancy": int(np.count_nonzero(flags == OCCUPANCY_CHANGED)),
                "both": int(np.count_nonzero(flags == COLOR_CHANGED | OCCUPANCY_CHANGED))}

    @property
    def num_undetermined_points(self) -> int:
        return self.point_counts["too-few-slices"] + self.point_counts["too-few-rays"]

    def fraction(self, state: TemporalState | str) -> float:
        """Share of the *determined* points (static + changing) in ``state`` (``"static"`` or ``"changing"``)."""
        name = state if isinstance(state, str) else _STATE_NAMES[int(state)]
        if name not in ("static", "changing"):
            raise ValueError(f"fraction is of determined points: 'static' or 'changing', not {name!r}")
        determined = self.point_counts["static"] + self.point_counts["changing"]
        return self.point_counts[name] / max(1, determined)

    def to_dict(self) -> dict[str, Any]:
        return {"froxels": self.num_froxels, "points": self.num_points, "counts": dict(self.counts),
                "point_counts": dict(self.point_counts), "changed_by": self.changed_by(), "params": dict(self.params),
                "warnings": list(self.warnings)}

    def __repr__(self) -> str:
        points = ", ".join(f"{k} {v}" for k, v in self.point_counts.items())
        return f"TemporalClassification({self.num_points} points: {points})"


def classify_temporal(
    field: FroxelField,
    classification: Classification,
    *,
    tau_change: float = 2.0,
    noise_sigma: float | None = None,
    alpha: float = 1e-3,
    min_rays: int = 2,
    min_slices: int = 2,
    occupancy: bool = True,
) -> TemporalClassification:
    """Decide static vs changing for every scene point of a (full) field and combine with the surface classes.

    Args:
        field: a 4D or 5D froxel field (a 4D one has one time slice: every point is undetermined).
        classification: ``fw.classify(field, ...)`` of this field (its classes and outlier rays are used).
        tau_change: tolerated RMS change of a point's slice means over time, 8-bit levels.
        noise_sigma: per-ray sensor noise σ_n, 8-bit levels; None: the classification's (the aware rule's
            estimate; 0 for ``paper`` / ``robust``).
        alpha: false-alarm rate per static point of the noise allowance.
        min_rays: usable (non-outlier) rays a time slice needs to count (≥ 1).
        min_slices: usable time slices of one trigger phase a point needs to be decided (≥ 2; with
            sub-framed capture that means as many frames).
        occupancy: a point that a trigger phase sees in some but not all of the field's frames (at least
            ``min_slices`` of them) is changing.
    """
    check_full_field(field)
    if classification.num_froxels != field.num_froxels:
        raise ValueError(f"classification has {classification.num_froxels} froxels, the field {field.num_froxels}")
    if not (np.isfinite(tau_change) and tau_change >= 0):
        raise ValueError(f"tau_change must be a finite number >= 0 (8-bit levels), got {tau_change}")
    sigma = classification.noise_sigma if noise_sigma is None else float(noise_sigma)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"noise_sigma must be >= 0 (8-bit levels), got {noise_sigma}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if int(min_rays) < 1:
        raise ValueError(f"min_rays must be >= 1, got {min_rays}")
    if int(min_slices) < 2:
        raise ValueError(f"min_slices must be >= 2 (a change needs two times), got {min_slices}")
    dev = field.device
    nf = field.num_froxels
    froxel_point = wp.empty(nf, dtype=wp.int32, device=dev)
    point_begin, order, sort_keys = _group_points(field.keys, froxel_point)
    num_points = int(point_begin.shape[0]) - 1
    point_state = wp.empty(num_points, dtype=wp.int32, device=dev)
    point_slices = wp.empty(num_points, dtype=wp.int32, device=dev)
    point_change = wp.empty(num_points, dtype=wp.float32, device=dev)
    point_flags = wp.zeros(num_points, dtype=wp.int32, device=dev)
    classes = wp.empty(nf, dtype=wp.int32, device=dev)
    params = {"tau_change": float(tau_change), "noise_sigma": sigma, "alpha": float(alpha),
              "z_alpha": normal_quantile(1.0 - alpha / 3.0), "min_rays": int(min_rays),
              "min_slices": int(min_slices), "occupancy": bool(occupancy), "scale": "8-bit sRGB display values"}
    if nf:
        kparams = warp_struct(_k.TemporalParams, tau2=float(tau_change) ** 2, noise_var=sigma**2,
                              z_alpha=params["z_alpha"], min_rays=int(min_rays), min_slices=int(min_slices),
                              subdivisions=int(field.grid.time_subdivisions), frames=int(field.num_frames),
                              occupancy=int(bool(occupancy)))
        means, variances = field.per_froxel(wp.vec3d), field.per_froxel(wp.vec3d)
        used_rays = field.per_froxel(wp.int32)
        wp.launch(_k.froxel_moments, dim=nf,
                  inputs=[field.offsets, field.ray_color, display_of(field), classification.ray_outlier],
                  outputs=[means, variances, used_rays], device=dev)
        wp.launch(_k.classify_points, dim=num_points,
                  inputs=[point_begin, order, sort_keys, means, variances, used_rays, kparams],
                  outputs=[point_state, point_slices, point_change, point_flags], device=dev)
        means = variances = used_rays = None
        wp.launch(_k.froxel_classes, dim=nf, inputs=[froxel_point, point_state, classification.classes],
                  outputs=[classes], device=dev)
    counts = dict(zip(TEMPORAL_CLASS_NAMES, _histogram(classes, _k.NUM_CLASSES)))
    point_counts = dict(zip(_STATE_NAMES, _histogram(point_state, _k.NUM_STATES)))
    return TemporalClassification(
        classes=classes, froxel_point=froxel_point, point_state=point_state, point_slices=point_slices,
        point_change=point_change, point_flags=point_flags, point_begin=point_begin, point_froxels=order,
        counts=counts, point_counts=point_counts, params=params,
        warnings=_undetermined_warnings(point_counts, num_points, field.grid.time_subdivisions * field.num_frames,
                                        field.grid.time_subdivisions, int(min_rays), int(min_slices)),
    )


def _sorted_order(keys: wp.array) -> tuple[wp.array, wp.array]:
    """Froxel ids ordered by (spatial cell, time slice) and their rotated keys, radix-sorted on the device
    (arrays twice the froxel count: the sort's scratch)."""
    n = int(keys.shape[0])
    sort_keys = wp.empty(2 * n, dtype=wp.int64, device=keys.device)
    order = wp.empty(2 * n, dtype=wp.int32, device=keys.device)
    wp.launch(_k.rotated_keys, dim=n, inputs=[keys], outputs=[sort_keys, order], device=keys.device)
    wp.utils.radix_sort_pairs(sort_keys, order, n)
    return order, sort_keys


def _group_points(keys: wp.array, froxel_point: wp.array) -> tuple[wp.array, wp.array, wp.array]:
    """Number the scene points and fill ``froxel_point``; returns each point's first sorted position (P + 1),
    the froxels in sorted order and their rotated keys."""
    n = int(keys.shape[0])
    dev = keys.device
    if not n:
        return (wp.zeros(1, dtype=wp.int32, device=dev), wp.empty(0, dtype=wp.int32, device=dev),
                wp.empty(0, dtype=wp.int64, device=dev))
    order, sort_keys = _sorted_order(keys)
    marks = wp.empty(n, dtype=wp.int32, device=dev)
    wp.launch(_k.point_marks, dim=n, inputs=[sort_keys[:n]], outputs=[marks], device=dev)
    point_ids = wp.empty(n, dtype=wp.int32, device=dev)
    wp.utils.array_scan(marks, point_ids, inclusive=True)
    num_points = int(point_ids[n - 1 : n].numpy()[0])
    point_begin = wp.empty(num_points + 1, dtype=wp.int32, device=dev)
    wp.launch(_k.scatter_points, dim=n, inputs=[marks, point_ids, order[:n]], outputs=[point_begin, froxel_point],
              device=dev)
    return point_begin, order[:n], sort_keys[:n]


def _histogram(values: wp.array, size: int) -> list[int]:
    """Counts of the values 0 … size − 1 (all values must lie there), reduced on the device."""
    out = wp.zeros(_k.HISTOGRAM_BINS, dtype=wp.int64, device=values.device)
    n = int(values.shape[0])
    if n:
        # a grid stride of threads on CUDA; one sequential pass on the CPU (a stride there reads a new cache line per value)
        threads = tally_threads(n, values.device)
        wp.launch(_k.histogram, dim=threads, inputs=[values, threads], outputs=[out], device=values.device)
    counts = [int(v) for v in out.numpy()]
    if sum(counts[:size]) != n:
        raise AssertionError(f"histogram: {n} values, {sum(counts[:size])} counted in bins 0..{size - 1}")
    return counts[:size]


def _undetermined_warnings(point_counts: dict[str, int], num_points: int, time_slices: int, subdivisions: int,
                           min_rays: int, min_slices: int) -> list[str]:
    warnings = []
    few_slices, few_rays = point_counts["too-few-slices"], point_counts["too-few-rays"]
    if few_slices:
        warnings.append(
            f"{few_slices} of {num_points} scene points ({100.0 * few_slices / max(1, num_points):.1f} %) are seen in "
            f"fewer than {min_slices} time slices of any one trigger phase (the field has {time_slices} time slices in "
            f"{subdivisions} phases): undetermined (static or changing)")
    if few_rays:
        warnings.append(
            f"{few_rays} of {num_points} scene points ({100.0 * few_rays / max(1, num_points):.1f} %) have fewer than "
            f"{min_slices} time slices with >= {min_rays} usable rays in every trigger phase: undetermined (static or changing)")
    return warnings
