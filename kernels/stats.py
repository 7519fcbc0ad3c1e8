"""Per-froxel statistics over the canonical CSR ray lists.

One thread per froxel walks its (sorted) rays once, summing in float64 the position and the colour's
deviations from the froxel's first ray, d = x − x₀: mean = x₀ + Σd/n, variance = (Σd² − (Σd)²/n)/n
(the "shifted data" one-pass variance: x₀ lies within the froxel's colours, so the cancellation that
ruins Σx² − (Σx)²/n for HDR values far from 0 does not happen; one read of the colours instead of
two). The fixed ray order makes every result bit-identical run to run, with no float atomics.
"""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def _color(ray_color: wp.array2d(dtype=Any), q: wp.int32, inv_scale: wp.float64) -> wp.vec3d:
    """Colour of CSR ray ``q`` on 0–1 (source value / colour scale) in float64."""
    return wp.vec3d(wp.float64(ray_color[q, 0]), wp.float64(ray_color[q, 1]), wp.float64(ray_color[q, 2])) * inv_scale


@wp.kernel
def froxel_statistics(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    color_scale: wp.float64,
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    camera_counts: wp.array(dtype=wp.int32),
    mean_color: wp.array(dtype=wp.vec3f),
    spread: wp.array(dtype=wp.vec3f),
    centroid_ref: wp.array(dtype=wp.vec3f),
    depth_range: wp.array(dtype=wp.vec2f),
):
    """Colours are read as ``value / color_scale`` (0–1); ``spread`` is the per-channel population std.

    ``centroid_ref`` = mean (u_ref, v_ref, 1/z) of the rays' scene points in reference-camera pixels and
    inverse metres (finite for background rays, where 1/z = 0). ``depth_range`` = (min z, max z) metres.
    """
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    n = wp.float64(end - begin)
    inv_scale = wp.float64(1.0) / color_scale
    shift = _color(ray_color, begin, inv_scale)
    sum_d = wp.vec3d()
    sum_sq = wp.vec3d()
    sum_p = wp.vec3d()
    z_min = wp.float32(wp.inf)
    z_max = wp.float32(0.0)
    cameras = wp.int32(0)
    last_camera = wp.int32(-1)
    q = begin
    while q < end:
        d = _color(ray_color, q, inv_scale) - shift
        sum_d += d
        sum_sq += wp.cw_mul(d, d)
        z = ray_depth[q]
        w = wp.float64(1.0) / wp.float64(z)
        c = ray_camera[q]
        px = ray_pixel[q]
        cu = coef_u[c]
        cv = coef_v[c]
        sum_p += wp.vec3d(
            cu[0] * wp.float64(px[0]) + cu[1] + cu[2] * w,
            cv[0] * wp.float64(px[1]) + cv[1] + cv[2] * w,
            w,
        )
        z_min = wp.min(z_min, z)
        z_max = wp.max(z_max, z)
        if c != last_camera:
            cameras += 1
            last_camera = c
        q += 1
    mean_d = sum_d / n
    mean = shift + mean_d
    var = sum_sq / n - wp.cw_mul(mean_d, mean_d)
    camera_counts[f] = cameras
    mean_color[f] = wp.vec3f(wp.float32(mean[0]), wp.float32(mean[1]), wp.float32(mean[2]))
    spread[f] = wp.vec3f(
        wp.float32(wp.sqrt(wp.max(var[0], wp.float64(0.0)))),
        wp.float32(wp.sqrt(wp.max(var[1], wp.float64(0.0)))),
        wp.float32(wp.sqrt(wp.max(var[2], wp.float64(0.0)))),
    )
    centroid = sum_p / n
    centroid_ref[f] = wp.vec3f(wp.float32(centroid[0]), wp.float32(centroid[1]), wp.float32(centroid[2]))
    depth_range[f] = wp.vec2f(z_min, z_max)
