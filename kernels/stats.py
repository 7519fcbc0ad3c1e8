"""Per-froxel finalisation: canonical ray order, the rays' data in CSR order, and the froxel statistics.

One thread per froxel (fused, so every ray is read from the source once): sort the froxel's segment of
ray indices (:func:`~froxwarp.kernels.csr.sort_segment`), then walk it, copying each ray's colour,
depth, camera and pixel into CSR position and summing colour and position in float64; a second pass
over the copied colours sums squared deviations from the mean (two-pass variance, stable for HDR values
where Σx² − (Σx)²/n cancels catastrophically). The fixed ray order makes every result bit-identical run
to run, with no float atomics.
"""

from typing import Any

import warp as wp

from .csr import sort_segment

wp.set_module_options({"enable_backward": False})


@wp.kernel
def gather_and_summarize(
    local_offsets: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    color: wp.array2d(dtype=Any),
    depth: wp.array(dtype=wp.float32),
    width: wp.int32,
    height: wp.int32,
    base: wp.int32,
    color_scale: wp.float64,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    camera_counts: wp.array(dtype=wp.int32),
    mean_color: wp.array(dtype=wp.vec3f),
    spread: wp.array(dtype=wp.vec3f),
    centroid_ref: wp.array(dtype=wp.vec3f),
    depth_range: wp.array(dtype=wp.vec2f),
):
    """Froxel ``f`` of one frame: its rays ``order[local_offsets[f]:local_offsets[f+1]]`` (frame ray
    indices ``(camera · H + v) · W + u``) go to field positions ``base + local``.

    Colours are read as ``value / color_scale`` (0–1); ``spread`` is the per-channel population std.
    ``centroid_ref`` = mean (u_ref, v_ref, 1/z) of the rays' scene points in reference-camera pixels and
    inverse metres (finite for background rays, where 1/z = 0). ``depth_range`` = (min z, max z) metres.
    """
    f = wp.tid()
    begin = local_offsets[f]
    end = local_offsets[f + 1]
    sort_segment(order, begin, end)
    n = wp.float64(end - begin)
    inv_scale = wp.float64(1.0) / color_scale
    pix = width * height
    sum_c = wp.vec3d()
    sum_p = wp.vec3d()
    z_min = wp.float32(wp.inf)
    z_max = wp.float32(0.0)
    cameras = wp.int32(0)
    last_camera = wp.int32(-1)
    for p in range(begin, end):
        r = order[p]
        q = base + p
        c = r / pix
        rem = r - c * pix
        v = rem / width
        u = rem - v * width
        c0 = color[r, 0]
        c1 = color[r, 1]
        c2 = color[r, 2]
        z = depth[r]
        ray_color[q, 0] = c0
        ray_color[q, 1] = c1
        ray_color[q, 2] = c2
        ray_depth[q] = z
        ray_camera[q] = c
        ray_pixel[q] = wp.vec2i(u, v)
        sum_c += wp.vec3d(wp.float64(c0), wp.float64(c1), wp.float64(c2)) * inv_scale
        w = wp.float64(1.0) / wp.float64(z)
        cu = coef_u[c]
        cv = coef_v[c]
        sum_p += wp.vec3d(cu[0] * wp.float64(u) + cu[1] + cu[2] * w, cv[0] * wp.float64(v) + cv[1] + cv[2] * w, w)
        z_min = wp.min(z_min, z)
        z_max = wp.max(z_max, z)
        if c != last_camera:
            cameras += 1
            last_camera = c
    mean = sum_c / n
    sum_sq = wp.vec3d()
    for p in range(begin, end):
        q = base + p
        col = wp.vec3d(wp.float64(ray_color[q, 0]), wp.float64(ray_color[q, 1]), wp.float64(ray_color[q, 2]))
        d = col * inv_scale - mean
        sum_sq += wp.cw_mul(d, d)
    var = sum_sq / n
    camera_counts[f] = cameras
    mean_color[f] = wp.vec3f(wp.float32(mean[0]), wp.float32(mean[1]), wp.float32(mean[2]))
    spread[f] = wp.vec3f(wp.float32(wp.sqrt(var[0])), wp.float32(wp.sqrt(var[1])), wp.float32(wp.sqrt(var[2])))
    centroid = sum_p / n
    centroid_ref[f] = wp.vec3f(wp.float32(centroid[0]), wp.float32(centroid[1]), wp.float32(centroid[2]))
    depth_range[f] = wp.vec2f(z_min, z_max)
