"""5D reduction kernels (host: :mod:`froxwarp.temporal_reduction`).

Input: a full field, its 4D reduction (same froxels, fewer rays) and the temporal grouping (point p's
froxels are ``point_froxels[point_begin[p] : point_begin[p + 1]]``, :mod:`froxwarp.kernels.temporal`).
A point is *merged* — stored once for the window — when it is static (any surface class). The output
holds first the other froxels unchanged (in key order, their 4D-reduced rays), then one froxel per merged
point in the window slice (:data:`froxwarp.kernels.keys.WINDOW_SLICE`), in spatial key order, so keys stay
strictly increasing. A merged point whose froxels were each summarised by one synthetic ray gets one (the
mean of those rays, weighted by the froxels' ray counts before reduction, and their weighted harmonic-mean
depth: an inverse-depth mean, so ``inf`` stays exact); any other merged point keeps the 4D-reduced rays of
one frame: per trigger phase, those of its first froxel of that phase (a static point shows every frame the
same).

A merged froxel's statistics describe all its point's rays before reduction, as :mod:`froxwarp.field`
defines them for any froxel: ``mean_color`` and ``centroid_ref`` are the froxels' means weighted by their ray
counts, ``spread`` the population std of all the rays (pooled: Σ n_f (σ_f² + (μ_f − μ)²) / Σ n_f, so a point
whose trigger phases see it in different colours keeps that spread), ``camera_counts`` the distinct cameras of
all the rays (each froxel's rays are sorted by camera; with sub-framed capture a point's phases hold
different cameras), ``depth_range`` the union; its class and label are those of the froxel with the most rays
(lambertian when every froxel is). One thread per point or froxel, sums in float64: identical run to run and on
every device.
"""

from typing import Any

import warp as wp

from .classify import LAMBERTIAN
from .keys import WINDOW_SLICE, key_time_slice, with_time_slice
from .reduce import store_color
from .temporal import STATIC

wp.set_module_options({"enable_backward": False})

#: How a merged point's rays are stored in the window layer.
MEAN_RAY = wp.constant(1)
ONE_FRAME = wp.constant(2)


@wp.func
def first_of_phase(point_froxels: wp.array(dtype=wp.int32), first: wp.int32, s: wp.int32,
                   keys: wp.array(dtype=wp.uint64), subdivisions: wp.int32) -> wp.bool:
    """Whether sorted position ``s`` is its point's first froxel of its trigger phase (t mod subdivisions)."""
    phase = wp.int32(key_time_slice(keys[point_froxels[s]])) % subdivisions
    for r in range(first, s):
        if wp.int32(key_time_slice(keys[point_froxels[r]])) % subdivisions == phase:
            return False
    return True


@wp.kernel
def merged_points(
    point_begin: wp.array(dtype=wp.int32),
    point_froxels: wp.array(dtype=wp.int32),
    point_state: wp.array(dtype=wp.int32),
    keys: wp.array(dtype=wp.uint64),
    full_counts: wp.array(dtype=wp.int32),
    reduced_counts: wp.array(dtype=wp.int32),
    subdivisions: wp.int32,
    merged: wp.array(dtype=wp.int32),
    window_mode: wp.array(dtype=wp.int32),
    window_rays: wp.array(dtype=wp.int32),
):
    """merged[p] = 1 where point p is stored once for the window, with window_mode[p] = MEAN_RAY (each of its
    froxels was summarised by one synthetic ray: one mean ray) or ONE_FRAME (its first froxel of each phase's
    rays, real rays of one-ray froxels included), and window_rays[p] the rays it keeps there."""
    p = wp.tid()
    first = point_begin[p]
    last = point_begin[p + 1]
    ok = int(0)
    mode = int(0)
    rays = int(0)
    if point_state[p] == STATIC:
        ok = int(1)
        mode = MEAN_RAY
        for s in range(first, last):
            f = point_froxels[s]
            if reduced_counts[f] != 1 or full_counts[f] == 1:
                mode = ONE_FRAME
        if mode == MEAN_RAY:
            rays = int(1)
        else:
            for s in range(first, last):
                if first_of_phase(point_froxels, first, s, keys, subdivisions):
                    rays += reduced_counts[point_froxels[s]]
    merged[p] = ok
    window_mode[p] = mode
    window_rays[p] = rays


@wp.kernel
def kept_froxels(froxel_point: wp.array(dtype=wp.int32), merged: wp.array(dtype=wp.int32),
                 kept: wp.array(dtype=wp.int32)):
    """kept[f] = 1 where froxel f stays in its time slice (its point is not merged)."""
    f = wp.tid()
    kept[f] = 1 - merged[froxel_point[f]]


@wp.struct
class FroxelArrays:
    """The per-froxel arrays of a field (optional ones: length-1 placeholders when absent)."""

    keys: wp.array(dtype=wp.uint64)
    counts: wp.array(dtype=wp.int32)  # rays stored (the 4D-reduced field's: its ray counts)
    camera_counts: wp.array(dtype=wp.int32)
    mean_color: wp.array(dtype=wp.vec3f)
    spread: wp.array(dtype=wp.vec3f)
    centroid_ref: wp.array(dtype=wp.vec3f)
    depth_range: wp.array(dtype=wp.vec2f)
    classes: wp.array(dtype=wp.int32)
    majority_label: wp.array(dtype=wp.int32)
    label_purity: wp.array(dtype=wp.float32)


@wp.func
def copy_froxel(src: FroxelArrays, f: wp.int32, dst: FroxelArrays, g: wp.int32, labels: wp.int32):
    dst.keys[g] = src.keys[f]
    dst.counts[g] = src.counts[f]
    dst.camera_counts[g] = src.camera_counts[f]
    dst.mean_color[g] = src.mean_color[f]
    dst.spread[g] = src.spread[f]
    dst.centroid_ref[g] = src.centroid_ref[f]
    dst.depth_range[g] = src.depth_range[f]
    dst.classes[g] = src.classes[f]
    if labels != 0:
        dst.majority_label[g] = src.majority_label[f]
        dst.label_purity[g] = src.label_purity[f]


@wp.kernel
def fill_kept_froxels(
    kept: wp.array(dtype=wp.int32),
    kept_index: wp.array(dtype=wp.int32),  # exclusive scan of kept
    src: FroxelArrays,
    labels: wp.int32,
    dst: FroxelArrays,
):
    f = wp.tid()
    if kept[f] != 0:
        copy_froxel(src, f, dst, kept_index[f], labels)


@wp.func
def holds_camera(ray_camera: wp.array(dtype=wp.int32), begin: wp.int32, end: wp.int32, c: wp.int32) -> wp.bool:
    """Whether the rays ``[begin, end)`` (sorted by camera) hold camera ``c``."""
    for q in range(begin, end):
        k = ray_camera[q]
        if k >= c:
            return k == c
    return False


@wp.func
def same_cameras(ray_camera: wp.array(dtype=wp.int32), a: wp.int32, a_end: wp.int32, b: wp.int32,
                 b_end: wp.int32) -> wp.bool:
    """Whether rays ``[a, a_end)`` and ``[b, b_end)`` come from the same cameras, one for one."""
    if a_end - a != b_end - b:
        return False
    for i in range(a_end - a):
        if ray_camera[a + i] != ray_camera[b + i]:
            return False
    return True


@wp.func
def point_cameras(point_froxels: wp.array(dtype=wp.int32), first: wp.int32, last: wp.int32,
                  keys: wp.array(dtype=wp.uint64), subdivisions: wp.int32, offsets: wp.array(dtype=wp.int32),
                  ray_camera: wp.array(dtype=wp.int32)) -> wp.int32:
    """Distinct cameras of the rays of a point's froxels (each froxel's rays sorted by camera): a camera counts
    at its first run in the first froxel that holds it. A froxel whose cameras are those of its phase's
    previous froxel (a static point, frame after frame) adds none and is skipped after one comparison."""
    n = wp.int32(0)
    for s in range(first, last):
        f = point_froxels[s]
        begin = offsets[f]
        end = offsets[f + 1]
        phase = wp.int32(key_time_slice(keys[f])) % subdivisions
        prev = wp.int32(-1)
        r = s - 1
        while r >= first and prev < 0:
            g = point_froxels[r]
            if wp.int32(key_time_slice(keys[g])) % subdivisions == phase:
                prev = g
            r -= 1
        if prev >= 0 and same_cameras(ray_camera, offsets[prev], offsets[prev + 1], begin, end):
            continue
        for q in range(begin, end):
            c = ray_camera[q]
            if q == begin or ray_camera[q - 1] != c:
                new = wp.bool(True)
                for r2 in range(first, s):
                    g2 = point_froxels[r2]
                    if holds_camera(ray_camera, offsets[g2], offsets[g2 + 1], c):
                        new = False
                        break
                if new:
                    n += 1
    return n


@wp.kernel
def fill_window_froxels(
    merged: wp.array(dtype=wp.int32),
    merged_index: wp.array(dtype=wp.int32),  # exclusive scan of merged
    first_window: wp.int32,  # output id of the first window-layer froxel (= kept froxels)
    point_begin: wp.array(dtype=wp.int32),
    point_froxels: wp.array(dtype=wp.int32),
    full_counts: wp.array(dtype=wp.int32),  # rays per froxel before reduction (the weights)
    full_offsets: wp.array(dtype=wp.int32),  # the full field's
    full_ray_camera: wp.array(dtype=wp.int32),
    subdivisions: wp.int32,
    window_rays: wp.array(dtype=wp.int32),
    src: FroxelArrays,
    labels: wp.int32,
    dst: FroxelArrays,
):
    """One froxel per merged point: its statistics combined over the point's froxels (module docstring)."""
    p = wp.tid()
    if merged[p] == 0:
        return
    g = first_window + merged_index[p]
    first = point_begin[p]
    last = point_begin[p + 1]
    f0 = point_froxels[first]
    total = wp.float64(0.0)
    mean = wp.vec3d()
    centroid = wp.vec3d()
    z_lo = src.depth_range[f0][0]
    z_hi = src.depth_range[f0][1]
    best = f0
    all_lambertian = int(1)
    for s in range(first, last):
        f = point_froxels[s]
        w = wp.float64(full_counts[f])
        total += w
        mean += w * wp.vec3d(src.mean_color[f])
        centroid += w * wp.vec3d(src.centroid_ref[f])
        z_lo = wp.min(z_lo, src.depth_range[f][0])
        z_hi = wp.max(z_hi, src.depth_range[f][1])
        if full_counts[f] > full_counts[best]:
            best = f
        if src.classes[f] != LAMBERTIAN:
            all_lambertian = int(0)
    mean = mean / total
    var = wp.vec3d()
    for s in range(first, last):
        f = point_froxels[s]
        d = wp.vec3d(src.mean_color[f]) - mean
        sf = wp.vec3d(src.spread[f])
        var += wp.float64(full_counts[f]) * (wp.cw_mul(sf, sf) + wp.cw_mul(d, d))
    var = var / total
    dst.keys[g] = with_time_slice(src.keys[f0], wp.int64(WINDOW_SLICE))
    dst.counts[g] = window_rays[p]
    dst.camera_counts[g] = point_cameras(point_froxels, first, last, src.keys, subdivisions, full_offsets,
                                          full_ray_camera)
    dst.mean_color[g] = wp.vec3f(mean)
    dst.spread[g] = wp.vec3f(wp.float32(wp.sqrt(var[0])), wp.float32(wp.sqrt(var[1])), wp.float32(wp.sqrt(var[2])))
    dst.centroid_ref[g] = wp.vec3f(centroid / total)
    dst.depth_range[g] = wp.vec2f(z_lo, z_hi)
    cls = src.classes[best]
    if all_lambertian == 1:
        cls = LAMBERTIAN
    dst.classes[g] = cls
    if labels != 0:
        dst.majority_label[g] = src.majority_label[best]
        dst.label_purity[g] = src.label_purity[best]


@wp.func
def copy_rays(
    begin: wp.int32,
    end: wp.int32,
    o: wp.int32,
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    out_color: wp.array2d(dtype=Any),
    out_depth: wp.array(dtype=wp.float32),
    out_camera: wp.array(dtype=wp.int32),
    out_pixel: wp.array(dtype=wp.vec2i),
) -> wp.int32:
    """Rays ``[begin, end)`` copied unchanged to positions ``o …``; returns the next free position."""
    out = o
    for q in range(begin, end):
        for c in range(3):
            out_color[out, c] = ray_color[q, c]
        out_depth[out] = ray_depth[q]
        out_camera[out] = ray_camera[q]
        out_pixel[out] = ray_pixel[q]
        out += 1
    return out


@wp.kernel
def copy_kept_rays(
    kept: wp.array(dtype=wp.int32),
    kept_index: wp.array(dtype=wp.int32),
    src_offsets: wp.array(dtype=wp.int32),
    dst_offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    out_color: wp.array2d(dtype=Any),
    out_depth: wp.array(dtype=wp.float32),
    out_camera: wp.array(dtype=wp.int32),
    out_pixel: wp.array(dtype=wp.vec2i),
):
    """The rays of every kept froxel, unchanged (one thread per source froxel)."""
    f = wp.tid()
    if kept[f] == 0:
        return
    copy_rays(src_offsets[f], src_offsets[f + 1], dst_offsets[kept_index[f]], ray_color, ray_depth, ray_camera,
              ray_pixel, out_color, out_depth, out_camera, out_pixel)


@wp.kernel
def write_window_rays(
    merged: wp.array(dtype=wp.int32),
    window_mode: wp.array(dtype=wp.int32),
    merged_index: wp.array(dtype=wp.int32),
    first_window: wp.int32,
    point_begin: wp.array(dtype=wp.int32),
    point_froxels: wp.array(dtype=wp.int32),
    full_counts: wp.array(dtype=wp.int32),
    keys: wp.array(dtype=wp.uint64),
    subdivisions: wp.int32,
    src_offsets: wp.array(dtype=wp.int32),  # the 4D-reduced field's
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    dst_offsets: wp.array(dtype=wp.int32),
    round_to_int: wp.int32,
    out_color: wp.array2d(dtype=Any),
    out_depth: wp.array(dtype=wp.float32),
    out_camera: wp.array(dtype=wp.int32),
    out_pixel: wp.array(dtype=wp.vec2i),
):
    """The rays of every merged point (module docstring): one synthetic mean ray, or one frame's rays."""
    p = wp.tid()
    if merged[p] == 0:
        return
    first = point_begin[p]
    last = point_begin[p + 1]
    g = first_window + merged_index[p]
    o = dst_offsets[g]
    if window_mode[p] == ONE_FRAME:
        for s in range(first, last):
            f = point_froxels[s]
            if first_of_phase(point_froxels, first, s, keys, subdivisions):
                o = copy_rays(src_offsets[f], src_offsets[f + 1], o, ray_color, ray_depth, ray_camera, ray_pixel,
                              out_color, out_depth, out_camera, out_pixel)
        return
    total = wp.float64(0.0)
    color = wp.vec3d()
    inv_depth = wp.float64(0.0)
    for s in range(first, last):
        f = point_froxels[s]
        q = src_offsets[f]
        w = wp.float64(full_counts[f])
        total += w
        for c in range(3):
            color[c] += w * wp.float64(ray_color[q, c])
        inv_depth += w / wp.float64(ray_depth[q])
    for c in range(3):
        store_color(out_color, o, c, color[c] / total, round_to_int)
    depth = wp.float32(wp.inf)  # every ray from the background
    if inv_depth > wp.float64(0.0):
        depth = wp.float32(total / inv_depth)
    out_depth[o] = depth
    out_camera[o] = -1
    out_pixel[o] = wp.vec2i(-1, -1)
