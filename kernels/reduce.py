"""Ray reduction (one thread per froxel): how many rays a froxel keeps, then the kept rays themselves.

Modes (``froxwarp.reduce``): 0 mean-all, 1 median-all, 2 median-lambertian, 3 adaptive.

A froxel either keeps all its rays unchanged, or keeps one *synthetic* ray (camera −1, pixel (−1, −1),
colour = mean or per-channel median of the rays it summarises, depth = their median depth) followed,
for OUTLIER froxels in adaptive mode, by its outlier rays unchanged. Single-ray froxels always keep
their real ray. Synthetic colours are written in the source dtype (rounded to nearest for uint8).
"""

from typing import Any

import warp as wp

from .classify import LAMBERTIAN, OUTLIER
from .segment import flagged_count, included, segment
from .select import segment_median

wp.set_module_options({"enable_backward": False})

MEAN_ALL = wp.constant(0)
MEDIAN_ALL = wp.constant(1)
MEDIAN_LAMBERTIAN = wp.constant(2)
ADAPTIVE = wp.constant(3)
#: Reduction mode names (the host API's ``mode=``) → the kernels' mode ids above.
MODE_IDS = {"mean-all": MEAN_ALL, "median-all": MEDIAN_ALL, "median-lambertian": MEDIAN_LAMBERTIAN,
            "adaptive": ADAPTIVE}
#: Modes that need the froxels' classes.
MODES_NEEDING_CLASSES = ("median-lambertian", "adaptive")


@wp.func
def summarises(mode: wp.int32, cls: wp.int32, n: wp.int32) -> wp.bool:
    """Whether the froxel is replaced by a synthetic ray (plus, in adaptive mode, its outliers)."""
    if n <= 1:
        return False
    if mode == MEAN_ALL or mode == MEDIAN_ALL:
        return True
    if cls == LAMBERTIAN:
        return True
    return mode == ADAPTIVE and cls == OUTLIER


@wp.func
def keeps_outliers(mode: wp.int32, cls: wp.int32) -> wp.bool:
    return mode == ADAPTIVE and cls == OUTLIER


@wp.kernel
def count_kept(
    offsets: wp.array(dtype=wp.int32),
    classes: wp.array(dtype=wp.int32),
    ray_outlier: wp.array(dtype=wp.uint8),
    mode: wp.int32,
    kept: wp.array(dtype=wp.int32),
):
    f = wp.tid()
    begin, end = segment(offsets, f)
    cls = classes[f]
    if not summarises(mode, cls, end - begin):
        kept[f] = end - begin
    elif keeps_outliers(mode, cls):
        kept[f] = 1 + flagged_count(ray_outlier, begin, end)
    else:
        kept[f] = 1


@wp.func
def summary_value(
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_outlier: wp.array(dtype=wp.uint8),
    begin: wp.int32,
    end: wp.int32,
    ch: wp.int32,
    skip_outliers: wp.bool,
    median: wp.bool,
    scratch: wp.array(dtype=wp.float32),
) -> wp.float64:
    """Mean or median of channel ``ch`` (0–2) or of the depth (ch = 3) over the summarised rays."""
    m = wp.int32(0)
    total = wp.float64(0.0)
    for q in range(begin, end):
        if included(ray_outlier, q, skip_outliers):
            v = wp.float32(0.0)
            if ch < 3:
                v = wp.float32(ray_color[q, ch])
            else:
                v = ray_depth[q]
            scratch[begin + m] = v
            total += wp.float64(v)
            m += 1
    if median or ch == 3:
        return segment_median(scratch, begin, m)
    return total / wp.float64(m)


@wp.func
def store_color(out: wp.array2d(dtype=Any), p: wp.int32, ch: wp.int32, v: wp.float64, round_to_int: wp.int32):
    if round_to_int != 0:
        v = wp.round(v)
    out[p, ch] = out.dtype(v)


@wp.kernel
def fill_reduced(
    offsets: wp.array(dtype=wp.int32),
    new_offsets: wp.array(dtype=wp.int32),
    classes: wp.array(dtype=wp.int32),
    ray_outlier: wp.array(dtype=wp.uint8),
    mode: wp.int32,
    round_to_int: wp.int32,
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    scratch: wp.array(dtype=wp.float32),
    out_color: wp.array2d(dtype=Any),
    out_depth: wp.array(dtype=wp.float32),
    out_camera: wp.array(dtype=wp.int32),
    out_pixel: wp.array(dtype=wp.vec2i),
):
    """A froxel's kept rays from ``new_offsets[f]`` on: the synthetic ray when it is summarised, then the
    real rays it keeps unchanged, in order (all of them, or after a summary only its outliers, if any)."""
    f = wp.tid()
    begin, end = segment(offsets, f)
    cls = classes[f]
    p = new_offsets[f]
    summary = summarises(mode, cls, end - begin)
    skip = keeps_outliers(mode, cls)
    if summary:
        median = mode != MEAN_ALL
        for ch in range(3):
            c = summary_value(ray_color, ray_depth, ray_outlier, begin, end, ch, skip, median, scratch)
            store_color(out_color, p, ch, c, round_to_int)
        z = summary_value(ray_color, ray_depth, ray_outlier, begin, end, 3, skip, median, scratch)
        out_depth[p] = wp.float32(z)
        out_camera[p] = -1
        out_pixel[p] = wp.vec2i(-1, -1)
        p += 1
    if summary and not skip:
        return
    for q in range(begin, end):
        if not summary or ray_outlier[q] != wp.uint8(0):
            for ch in range(3):
                out_color[p, ch] = ray_color[q, ch]
            out_depth[p] = ray_depth[q]
            out_camera[p] = ray_camera[q]
            out_pixel[p] = ray_pixel[q]
            p += 1
