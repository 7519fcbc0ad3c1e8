"""Surface-aware ray reduction: a new :class:`FroxelField` that stores only what each froxel's class needs.

Modes (paper section 4, fig. 7):

=====================  =========================================================================
``mean-all``           every froxel → one synthetic ray, the mean colour (fig. 7c)
``median-all``         every froxel → one synthetic ray, the per-channel median colour
``median-lambertian``  LAMBERTIAN → one median ray; all other froxels keep every ray (fig. 7d)
``adaptive``           LAMBERTIAN → one median ray; OUTLIER → the median of its inlier rays plus its
                       outlier rays unchanged; NON_LAMBERTIAN and UNDETERMINED keep every ray
=====================  =========================================================================

"Model only what a scene requires": a lambertian froxel needs one colour, an outlier froxel one colour
plus the few rays that deviate, only a non-lambertian froxel needs its full ray set.

A synthetic ray has ``ray_camera = −1``, ``ray_pixel = (−1, −1)``, the summary colour in the source
dtype (rounded to nearest for uint8) and ``ray_depth`` = the median depth of the rays it summarises;
it comes first in its froxel, followed by any kept real rays in their original order. Real rays are
copied unchanged; a froxel of one ray always keeps its real ray. The per-froxel statistics
(``camera_counts``, ``mean_color``, ``spread``, ``centroid_ref``, ``depth_range``, ``keys``) still
describe the froxel before reduction and are shared with the source field (treat them as read-only).
All work runs in Warp kernels (:mod:`froxwarp.kernels.reduce`), deterministic run to run.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import warp as wp

from ._device import synchronize_stream
from ._launch import tally_threads
from .classification import Classification, class_tally, classify, tally_by_class
from .field import FroxelField
from .kernels import reduce as _k
from .kernels import tally as _tally_k

__all__ = ["MODES", "NEEDS_CLASSES", "reduce", "reduction_report"]

#: Reduction modes (names of :data:`froxwarp.kernels.reduce.MODE_IDS`).
MODES = tuple(_k.MODE_IDS)
#: The modes that need a classification (the others reduce every froxel alike).
NEEDS_CLASSES = _k.MODES_NEEDING_CLASSES


def reduce(
    field: FroxelField,
    mode: str,
    *,
    classification: Classification | None = None,
    **classify_kwargs: Any,
) -> FroxelField:
    """Reduce the rays of a full field.

    Args:
        field: an unreduced field.
        mode: one of :data:`MODES`.
        classification: the froxel classes to use; when None, the modes that need classes run
            :func:`~froxwarp.classification.classify` with ``classify_kwargs`` (default: the paper's rule,
            τσ = 2, τz = 4). ``mean-all`` / ``median-all`` need none, but store the classes when given.

    Returns:
        a new field with ``reduction = mode``, ``classes`` set when known, and
        ``info["reduction"]`` = :func:`reduction_report` of the two fields.
    """
    if mode not in MODES:
        raise ValueError(f"unknown reduction mode {mode!r}; choose from {MODES}")
    if field.reduction is not None:
        raise ValueError(f"field is already reduced ({field.reduction!r}); reduce the full field")
    if classification is not None:
        if classification.num_froxels != field.num_froxels:
            raise ValueError("classification does not belong to this field (froxel counts differ)")
        if classification.ray_outlier.shape[0] != max(1, field.num_rays):
            raise ValueError("classification does not belong to this field (ray counts differ)")
    elif mode in NEEDS_CLASSES:
        classification = classify(field, assign=False, **classify_kwargs)
    elif classify_kwargs:
        raise TypeError(f"mode {mode!r} needs no classification; unexpected arguments {sorted(classify_kwargs)}")

    dev = field.device
    nf = field.num_froxels
    synchronize_stream(dev)
    start = time.perf_counter()
    if classification is not None:
        classes = classification.classes
        ray_outlier = classification.ray_outlier
    else:
        classes = wp.zeros(max(1, nf), dtype=wp.int32, device=dev)
        ray_outlier = wp.zeros(1, dtype=wp.uint8, device=dev)
    mode_id = _k.MODE_IDS[mode]
    kept = wp.empty(max(1, nf), dtype=wp.int32, device=dev)
    new_offsets = wp.zeros(nf + 1, dtype=wp.int32, device=dev)
    if nf:
        wp.launch(_k.count_kept, dim=nf, inputs=[field.offsets, classes, ray_outlier, mode_id], outputs=[kept],
                  device=dev)
        wp.utils.array_scan(kept[:nf], new_offsets[1:], inclusive=True)
    total = int(new_offsets[nf : nf + 1].numpy()[0])
    out_color = wp.empty((total, 3), dtype=field.ray_color.dtype, device=dev)
    out_depth = wp.empty(total, dtype=wp.float32, device=dev)
    out_camera = wp.empty(total, dtype=wp.int32, device=dev)
    out_pixel = wp.empty(total, dtype=wp.vec2i, device=dev)
    if nf:
        round_to_int = int(field.ray_color.dtype in (wp.uint8, wp.uint16, wp.int32))
        wp.launch(_k.fill_reduced, dim=nf,
                  inputs=[field.offsets, new_offsets, classes, ray_outlier, mode_id, round_to_int, field.ray_color,
                          field.ray_depth, field.ray_camera, field.ray_pixel, field.per_ray(wp.float32)],
                  outputs=[out_color, out_depth, out_camera, out_pixel], device=dev)
    synchronize_stream(dev)
    seconds = time.perf_counter() - start
    reduced = dataclasses.replace(
        field,
        counts=kept[:nf] if nf else wp.zeros(0, dtype=wp.int32, device=dev),
        offsets=new_offsets,
        ray_color=out_color,
        ray_depth=out_depth,
        ray_camera=out_camera,
        ray_pixel=out_pixel,
        reduction=mode,
        classes=classification.classes if classification is not None else field.classes,
        info={k: v for k, v in field.info.items() if k != "timings"},
    )
    reduced.info["reduction"] = reduction_report(field, reduced, classification=classification, seconds=seconds)
    reduced.check_invariants(full=False)
    return reduced


def _count_negative(values: wp.array) -> int:
    out = wp.zeros(1, dtype=wp.int64, device=values.device)
    if values.shape[0]:
        threads = tally_threads(values.shape[0], values.device)
        wp.launch(_tally_k.count_negative, dim=threads, inputs=[values, threads], outputs=[out], device=values.device)
    return int(out.numpy()[0])


def reduction_report(
    full: FroxelField, reduced: FroxelField, *, classification: Classification | None = None, seconds: float = 0.0
) -> dict[str, Any]:
    """Rays before and after, as counts and as fractions of the stored rays and of the capture
    (rows × cols × W × H × frames), plus rays per class before / after when classes are known."""
    before, after = full.num_rays, reduced.num_rays
    report: dict[str, Any] = {
        "mode": reduced.reduction,
        "froxels": full.num_froxels,
        "rays_before": before,
        "rays_after": after,
        "kept_fraction": after / max(1, before),
        "captured_rays": full.input_rays,
        "kept_fraction_of_capture": after / max(1, full.input_rays),
        "synthetic_rays": _count_negative(reduced.ray_camera),
        "bytes_before": full.nbytes,
        "bytes_after": reduced.nbytes,
        "seconds": seconds,
    }
    if classification is not None:
        if classification.num_froxels != full.num_froxels:
            raise ValueError(f"classification has {classification.num_froxels} froxels, the field {full.num_froxels}")
        tally = class_tally(classification.classes, full.counts, counts_after=reduced.counts)
        b, a = tally_by_class(tally, _tally_k.RAYS), tally_by_class(tally, _tally_k.RAYS_AFTER)
        report["classification"] = classification.method
        report["rays_by_class"] = {name: {"before": b[name], "after": a[name]} for name in b}
    return report
