"""Per-froxel majority label (one thread per froxel): what a froxel's rays see, by a per-pixel label image.

Labels are integers per (camera, v, u) of one frame — Blender's Object Index or Material Index pass, a
material id map of a synthetic scene, any segmentation. A froxel's *majority label* is the most frequent
label among its real rays (ties → the lowest label); its *purity* is that label's share of the rays.
Synthetic rays (camera −1, made by reduction) carry no pixel and are skipped; a froxel without a real ray
gets label −1 and purity 0. Each thread sorts its own rays' labels in ``scratch[begin − scratch_base :
end − scratch_base]`` and writes only its own froxel, so results are identical run to run and on every
device.
"""

from typing import Any

import warp as wp

from .segment import segment
from .select import heap_sort

wp.set_module_options({"enable_backward": False})

#: Label of a froxel with no real ray.
NO_LABEL = wp.constant(-1)


@wp.kernel
def majority_label(
    offsets: wp.array(dtype=wp.int32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    labels: wp.array3d(dtype=Any),
    scratch: wp.array(dtype=wp.int32),
    scratch_base: wp.int32,
    label: wp.array(dtype=wp.int32),
    purity: wp.array(dtype=wp.float32),
):
    """``labels`` is (N, H, W) of the froxels' frame; ``offsets`` index rays of the whole field."""
    f = wp.tid()
    begin, end = segment(offsets, f)
    lo = begin - scratch_base
    m = wp.int32(0)
    for q in range(begin, end):
        c = ray_camera[q]
        if c >= 0:
            px = ray_pixel[q]
            scratch[lo + m] = wp.int32(labels[c, px[1], px[0]])
            m += 1
    if m == 0:
        label[f] = NO_LABEL
        purity[f] = wp.float32(0.0)
        return
    heap_sort(scratch, lo, m)
    best = scratch[lo]
    best_run = wp.int32(0)
    run = wp.int32(0)
    prev = scratch[lo]
    for p in range(lo, lo + m):
        v = scratch[p]
        if v == prev:
            run += 1
        else:
            run = 1
            prev = v
        if run > best_run:
            best_run = run
            best = v
    label[f] = best
    purity[f] = wp.float32(wp.float64(best_run) / wp.float64(m))
