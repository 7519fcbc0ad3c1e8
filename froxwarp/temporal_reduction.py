"""5D reduction of a light-field video: points static over the window stored once, the rest per time slice.

:func:`reduce_temporal` first applies a 4D reduction (:func:`froxwarp.reduce`, ``mode``) to every froxel,
then stores each scene point that is **static over the field's frames** (:func:`froxwarp.classify_temporal`,
occupancy rule on) **once**, in the window slice (:data:`froxwarp.kernels.keys.WINDOW_SLICE`): a point whose
froxels were each summarised by one synthetic ray (lambertian, or any point in ``mean-all`` /
``median-all``) as one synthetic ray, the mean of the slices' rays weighted by their ray counts; any other
static point (non-lambertian, outlier, one-ray froxels) with the 4D-reduced rays of one frame, since every
frame shows it the same. Changing
and undetermined points keep their 4D-reduced rays in each time slice. A static scene over T frames thus
reduces to the froxels of one frame. The renderer draws the window layer at every time of the window
(:mod:`froxwarp.rendering`).

The result is a :class:`~froxwarp.field.FroxelField` with ``reduction = "temporal-<mode>"``; its
``info["reduction"]`` reports rays before, after the 4D reduction (frame by frame) and after the 5D one.
All work runs in Warp kernels (:mod:`froxwarp.kernels.temporal_reduce`), deterministic run to run.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import warp as wp

from .classification import Classification
from .field import FroxelField
from .kernels import temporal_reduce as _k
from .reduction import MODES, reduce, reduction_report
from .temporal import TemporalClassification

__all__ = ["TEMPORAL_PREFIX", "reduce_temporal"]

#: ``FroxelField.reduction`` of a 5D-reduced field: this prefix and the 4D mode.
TEMPORAL_PREFIX = "temporal-"


def reduce_temporal(
    field: FroxelField,
    temporal: TemporalClassification,
    classification: Classification,
    *,
    mode: str = "median-lambertian",
) -> FroxelField:
    """Reduce a full (5D) field over its time window.

    Args:
        field: an unreduced field of one window (all its frames).
        temporal: ``fw.classify_temporal(field, classification)`` (with ``occupancy=True``).
        classification: the froxel classes used by ``temporal`` (and by the 4D reduction).
        mode: the 4D reduction applied per froxel first (:data:`froxwarp.reduction.MODES`).

    Returns:
        the reduced field; ``info["reduction"]`` adds ``rays_4d`` (rays after the 4D reduction alone),
        ``window_froxels`` (froxels in the window layer) and ``merged_froxels`` (froxels they replace).
    """
    if mode not in MODES:
        raise ValueError(f"unknown reduction mode {mode!r}; choose from {MODES}")
    if field.reduction is not None:
        raise ValueError(f"field is already reduced ({field.reduction!r}); reduce the full field")
    if temporal.num_froxels != field.num_froxels or classification.num_froxels != field.num_froxels:
        raise ValueError(f"temporal ({temporal.num_froxels} froxels) and classification "
                         f"({classification.num_froxels}) must belong to this field ({field.num_froxels} froxels)")
    if not temporal.params.get("occupancy", False):
        raise ValueError("reduce_temporal needs the occupancy rule (classify_temporal(..., occupancy=True)): a point "
                         "that vanishes must not be stored for the whole window")
    flat = reduce(field, mode, classification=classification)
    dev = field.device
    nf, np_ = field.num_froxels, temporal.num_points
    subdivisions = int(field.grid.time_subdivisions)
    merged, window_mode, window_rays = (wp.zeros(max(1, np_), dtype=wp.int32, device=dev) for _ in range(3))
    kept = wp.zeros(max(1, nf), dtype=wp.int32, device=dev)
    if nf:
        wp.launch(_k.merged_points, dim=np_,
                  inputs=[temporal.point_begin, temporal.point_froxels, temporal.point_state, field.keys, field.counts,
                          flat.counts, subdivisions], outputs=[merged, window_mode, window_rays], device=dev)
        wp.launch(_k.kept_froxels, dim=nf, inputs=[temporal.froxel_point, merged], outputs=[kept], device=dev)
    kept_index, num_kept = _exclusive_scan(kept, nf)
    merged_index, num_window = _exclusive_scan(merged, np_)
    total = num_kept + num_window

    labels = field.majority_label is not None
    src = _froxel_arrays(flat, classification.classes)
    out = {name: wp.empty(max(1, total), dtype=getattr(src, name).dtype, device=dev)
           for name in ("keys", "counts", "camera_counts", "mean_color", "spread", "centroid_ref", "depth_range",
                        "classes")}
    out["majority_label"] = wp.empty(max(1, total) if labels else 1, dtype=wp.int32, device=dev)
    out["label_purity"] = wp.empty(max(1, total) if labels else 1, dtype=wp.float32, device=dev)
    dst = _k.FroxelArrays()
    for name, array in out.items():
        setattr(dst, name, array)
    if nf:
        wp.launch(_k.fill_kept_froxels, dim=nf, inputs=[kept, kept_index, src, int(labels)], outputs=[dst], device=dev)
        wp.launch(_k.fill_window_froxels, dim=np_,
                  inputs=[merged, merged_index, num_kept, temporal.point_begin, temporal.point_froxels, field.counts,
                          field.offsets, field.ray_camera, subdivisions, window_rays, src, int(labels)],
                  outputs=[dst], device=dev)
    offsets = wp.zeros(total + 1, dtype=wp.int32, device=dev)
    if total:
        wp.utils.array_scan(out["counts"][:total], offsets[1:], inclusive=True)
    num_rays = int(offsets[total : total + 1].numpy()[0])
    rays = {"ray_color": wp.empty((num_rays, 3), dtype=field.ray_color.dtype, device=dev),
            "ray_depth": wp.empty(num_rays, dtype=wp.float32, device=dev),
            "ray_camera": wp.empty(num_rays, dtype=wp.int32, device=dev),
            "ray_pixel": wp.empty(num_rays, dtype=wp.vec2i, device=dev)}
    if nf:
        wp.launch(_k.copy_kept_rays, dim=nf,
                  inputs=[kept, kept_index, flat.offsets, offsets, flat.ray_color, flat.ray_depth, flat.ray_camera,
                          flat.ray_pixel], outputs=list(rays.values()), device=dev)
        round_to_int = int(field.ray_color.dtype == wp.uint8)
        wp.launch(_k.write_window_rays, dim=np_,
                  inputs=[merged, window_mode, merged_index, num_kept, temporal.point_begin, temporal.point_froxels,
                          field.counts, field.keys, subdivisions, flat.offsets, flat.ray_color, flat.ray_depth,
                          flat.ray_camera, flat.ray_pixel, offsets, round_to_int],
                  outputs=list(rays.values()), device=dev)
    froxels = {name: out[name][:total] for name in ("keys", "counts", "camera_counts", "mean_color", "spread",
                                                    "centroid_ref", "depth_range")}
    result = dataclasses.replace(
        field, **froxels, **rays, offsets=offsets, reduction=TEMPORAL_PREFIX + mode, classes=out["classes"][:total],
        majority_label=out["majority_label"][:total] if labels else None,
        label_purity=out["label_purity"][:total] if labels else None,
        info={k: v for k, v in field.info.items() if k not in ("timings", "reduction")},
    )
    report: dict[str, Any] = reduction_report(field, result)
    report.update(froxels=field.num_froxels, froxels_after=total, rays_4d=flat.num_rays, window_froxels=num_window,
                  merged_froxels=nf - num_kept, kept_fraction_4d=flat.num_rays / max(1, field.num_rays),
                  mode_4d=mode, frames=field.num_frames)
    result.info["reduction"] = report
    result.check_invariants(full=False)
    return result


def _exclusive_scan(flags: wp.array, n: int) -> tuple[wp.array, int]:
    """Exclusive scan of the first ``n`` flags and their sum."""
    index = wp.zeros(max(1, n), dtype=wp.int32, device=flags.device)
    if not n:
        return index, 0
    wp.utils.array_scan(flags[:n], index[:n], inclusive=False)
    last = index[n - 1 : n].numpy()[0] + flags[n - 1 : n].numpy()[0]
    return index, int(last)


def _froxel_arrays(flat: FroxelField, classes: wp.array) -> Any:
    arrays = _k.FroxelArrays()
    for name in ("keys", "counts", "camera_counts", "mean_color", "spread", "centroid_ref", "depth_range"):
        setattr(arrays, name, getattr(flat, name))
    arrays.classes = classes
    dev = flat.device
    arrays.majority_label = flat.majority_label if flat.majority_label is not None else wp.zeros(1, dtype=wp.int32,
                                                                                                    device=dev)
    arrays.label_purity = flat.label_purity if flat.label_purity is not None else wp.zeros(1, dtype=wp.float32,
                                                                                              device=dev)
    return arrays
