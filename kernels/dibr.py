"""Depth-image-based rendering (the baseline): forward-warp captured views with their depth.

Every source pixel ``(x, y)`` with depth ``z`` is the homogeneous point ``(x, y, 1, 1/z)`` of its camera;
one 3×4 matrix per source maps it to the target (see :mod:`froxwarp.kernels.project`). Each pixel is
splatted over its projected footprint (the bounding box of the pixel at its depth under the projection's
Jacobian, at least one target pixel) into a packed (depth | source pixel) z-buffer; then, when blending, every source pixel
within the depth tolerance of a target pixel's front surface adds its colour with its view weight and a
tent weight of support twice its footprint (linear interpolation between neighbouring samples) in int64 fixed point (deterministic).
"""

from typing import Any

import warp as wp

from .project import (
    EMPTY,
    depth_bits,
    footprint,
    inverse_to_depth,
    key_id,
    key_inverse_depth,
    span_first,
    span_last,
    tent_weight,
    zbuffer_splat,
)

wp.set_module_options({"enable_backward": False})


@wp.struct
class DibrSource:
    m0: wp.vec4  # source homogeneous (x, y, 1, 1/z) → target homogeneous pixel, rows 0..2
    m1: wp.vec4
    m2: wp.vec4
    weight: wp.float32  # view blend weight (normalised over the sources)


@wp.struct
class DibrTarget:
    width: wp.int32
    height: wp.int32
    min_radius: wp.float32
    margin: wp.float32
    max_radius: wp.float32
    max_inv_depth: wp.float32
    filter_scale: wp.float32  # blend: tent support in footprint half-sizes (2: linear interpolation)


@wp.func
def warp_pixel(src: DibrSource, target: DibrTarget, x: wp.int32, y: wp.int32, z: wp.float32) -> wp.vec4:
    """(u, v, r_u, r_v) of a source pixel in the target (r without the margin); r_u < 0 when not drawn."""
    if not (z > wp.float32(0.0)):
        return wp.vec4(0.0, 0.0, -1.0, -1.0)
    w = wp.float32(1.0) / z
    h = wp.vec4(wp.float32(x), wp.float32(y), 1.0, w)
    p2 = wp.dot(src.m2, h)
    if p2 <= wp.float32(0.0):
        return wp.vec4(0.0, 0.0, -1.0, -1.0)
    if w / p2 > target.max_inv_depth:
        return wp.vec4(0.0, 0.0, -1.0, -1.0)
    inv_p2 = wp.float32(1.0) / p2
    u = wp.dot(src.m0, h) * inv_p2
    v = wp.dot(src.m1, h) * inv_p2
    r = footprint(src.m0, src.m1, src.m2, u, v, inv_p2, wp.float32(0.5), wp.float32(0.5))
    ru = wp.min(wp.max(r[0], target.min_radius), target.max_radius)
    rv = wp.min(wp.max(r[1], target.min_radius), target.max_radius)
    return wp.vec4(u, v, ru, rv)


@wp.kernel
def warp_views(
    sources: wp.array(dtype=DibrSource),
    target: DibrTarget,
    depth: wp.array3d(dtype=wp.float32),
    zbuffer: wp.array2d(dtype=wp.uint64),
):
    s, y, x = wp.tid()
    z = depth[s, y, x]
    sp = warp_pixel(sources[s], target, x, y, z)
    if sp[2] < wp.float32(0.0):
        return
    inv = (wp.float32(1.0) / z) / wp.dot(sources[s].m2, wp.vec4(wp.float32(x), wp.float32(y), 1.0, wp.float32(1.0) / z))
    pixel = (s * depth.shape[1] + y) * depth.shape[2] + x
    key = depth_bits(inv) | wp.uint64(pixel)
    zbuffer_splat(zbuffer, sp[0], sp[1], sp[2], sp[3], target.margin, key)


@wp.kernel
def blend_views(
    sources: wp.array(dtype=DibrSource),
    target: DibrTarget,
    depth: wp.array3d(dtype=wp.float32),
    color: wp.array4d(dtype=Any),
    color_scale_inv: wp.float32,
    zbuffer: wp.array2d(dtype=wp.uint64),
    inv_factor: wp.float32,
    inv_delta: wp.float32,
    fixed_scale: wp.float32,
    accum: wp.array3d(dtype=wp.int64),
):
    s, y, x = wp.tid()
    z = depth[s, y, x]
    src = sources[s]
    sp = warp_pixel(src, target, x, y, z)
    if sp[2] < wp.float32(0.0):
        return
    inv = (wp.float32(1.0) / z) / wp.dot(src.m2, wp.vec4(wp.float32(x), wp.float32(y), 1.0, wp.float32(1.0) / z))
    c0 = wp.float32(color[s, y, x, 0]) * color_scale_inv
    c1 = wp.float32(color[s, y, x, 1]) * color_scale_inv
    c2 = wp.float32(color[s, y, x, 2]) * color_scale_inv
    big_u = target.filter_scale * sp[2]
    big_v = target.filter_scale * sp[3]
    for yy in range(span_first(sp[1], big_v, target.height), span_last(sp[1], big_v, target.height) + 1):
        wy = tent_weight(wp.float32(yy), sp[1], big_v)
        if wy > wp.float32(0.0):
            for xx in range(span_first(sp[0], big_u, target.width), span_last(sp[0], big_u, target.width) + 1):
                wx = tent_weight(wp.float32(xx), sp[0], big_u)
                if wx > wp.float32(0.0):
                    front = zbuffer[yy, xx]
                    if inv >= inv_factor * key_inverse_depth(front) - inv_delta:
                        wgt = src.weight * wy * wx * fixed_scale
                        wp.atomic_add(accum, yy, xx, 0, wp.int64(c0 * wgt))
                        wp.atomic_add(accum, yy, xx, 1, wp.int64(c1 * wgt))
                        wp.atomic_add(accum, yy, xx, 2, wp.int64(c2 * wgt))
                        wp.atomic_add(accum, yy, xx, 3, wp.int64(wgt))


@wp.kernel
def resolve_views(
    zbuffer: wp.array2d(dtype=wp.uint64),
    accum: wp.array3d(dtype=wp.int64),
    blend: wp.int32,
    color: wp.array4d(dtype=Any),
    color_scale_inv: wp.float32,
    out_color: wp.array2d(dtype=wp.vec3),
    out_depth: wp.array2d(dtype=wp.float32),
    out_mask: wp.array2d(dtype=wp.uint8),
):
    """Blend: accumulated colour / weight; nearest (no blend): the front source pixel's colour."""
    y, x = wp.tid()
    key = zbuffer[y, x]
    if key == EMPTY:
        out_color[y, x] = wp.vec3(0.0, 0.0, 0.0)
        out_depth[y, x] = wp.float32(wp.inf)
        out_mask[y, x] = wp.uint8(0)
        return
    out_mask[y, x] = wp.uint8(1)
    out_depth[y, x] = inverse_to_depth(key_inverse_depth(key))
    if blend != 0:
        wsum = accum[y, x, 3]
        if wsum > wp.int64(0):
            inv_w = wp.float32(1.0) / wp.float32(wsum)
            out_color[y, x] = wp.vec3(
                wp.float32(accum[y, x, 0]) * inv_w, wp.float32(accum[y, x, 1]) * inv_w, wp.float32(accum[y, x, 2]) * inv_w
            )
            return
    pixel = key_id(key)
    hw = color.shape[1] * color.shape[2]
    s = pixel / hw
    rem = pixel - s * hw
    sy = rem / color.shape[2]
    sx = rem - sy * color.shape[2]
    out_color[y, x] = wp.vec3(
        wp.float32(color[s, sy, sx, 0]) * color_scale_inv,
        wp.float32(color[s, sy, sx, 1]) * color_scale_inv,
        wp.float32(color[s, sy, sx, 2]) * color_scale_inv,
    )
