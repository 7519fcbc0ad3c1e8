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

from . import project
from .image import FlatImage

wp.set_module_options({"enable_backward": False})


@wp.struct
class DibrSource:
    m0: wp.vec4  # source homogeneous (x, y, 1, 1/z) → target homogeneous pixel, rows 0..2
    m1: wp.vec4
    m2: wp.vec4
    weight: wp.float32  # view blend weight (normalised over the sources)


@wp.func
def warp_pixel(src: DibrSource, raster: project.Raster, x: wp.int32, y: wp.int32, z: wp.float32) -> project.vec5:
    """The splat (u, v, r_u, r_v, 1/z_target) of a source pixel in the target (r without the margin); r_u < 0
    when not drawn."""
    if not (z > wp.float32(0.0)):
        return project.culled()
    w = wp.float32(1.0) / z
    h = wp.vec4(wp.float32(x), wp.float32(y), 1.0, w)
    p2 = wp.dot(src.m2, h)
    if p2 <= wp.float32(0.0):
        return project.culled()
    inv = w / p2
    if inv > raster.max_inv_depth:
        return project.culled()
    half = wp.float32(0.5)  # footprint: the source pixel
    return project.splat_box(raster, src.m0, src.m1, src.m2, h, wp.float32(1.0) / p2, inv, half, half)


@wp.func
def source_rgb(color: wp.array4d(dtype=Any), s: wp.int32, y: wp.int32, x: wp.int32, scale_inv: wp.float32) -> wp.vec3:
    return wp.vec3(
        wp.float32(color[s, y, x, 0]) * scale_inv,
        wp.float32(color[s, y, x, 1]) * scale_inv,
        wp.float32(color[s, y, x, 2]) * scale_inv,
    )


@wp.kernel
def warp_views(
    sources: wp.array(dtype=DibrSource),
    raster: project.Raster,
    depth: wp.array3d(dtype=wp.float32),
    zbuffer: wp.array2d(dtype=wp.uint64),
):
    s, y, x = wp.tid()
    sp = warp_pixel(sources[s], raster, x, y, depth[s, y, x])
    if sp[2] < wp.float32(0.0):
        return
    pixel = (s * depth.shape[1] + y) * depth.shape[2] + x
    project.zbuffer_splat(zbuffer, sp, raster.margin, project.depth_bits(sp[4]) | wp.uint64(pixel))


@wp.kernel
def blend_views(
    sources: wp.array(dtype=DibrSource),
    raster: project.Raster,
    depth: wp.array3d(dtype=wp.float32),
    color: wp.array4d(dtype=Any),
    color_scale_inv: wp.float32,
    zbuffer: wp.array2d(dtype=wp.uint64),
    accum: wp.array3d(dtype=wp.int64),
):
    s, y, x = wp.tid()
    src = sources[s]
    sp = warp_pixel(src, raster, x, y, depth[s, y, x])
    if sp[2] < wp.float32(0.0):
        return
    rgb = source_rgb(color, s, y, x, color_scale_inv)
    project.blend_splat(raster, zbuffer, sp, wp.uint64(0), rgb, src.weight, accum)


@wp.kernel
def resolve_views(
    zbuffer: wp.array(dtype=wp.uint64),
    accum: wp.array2d(dtype=wp.int64),
    blend: wp.int32,
    color: wp.array4d(dtype=Any),
    color_scale_inv: wp.float32,
    out: FlatImage,
):
    """Blend: accumulated colour / weight; nearest (no blend): the front source pixel's colour (flat pixels, as
    :func:`froxwarp.kernels.splat_resolve.resolve_kernel`)."""
    i = wp.tid()
    key = zbuffer[i]
    if project.resolve_coverage(key, i, out) == 0:
        return
    if project.resolve_front(key, blend, accum, i, out) == 0:
        return
    pixel = project.key_id(key)
    hw = color.shape[1] * color.shape[2]
    s = pixel / hw
    rem = pixel - s * hw
    sy = rem / color.shape[2]
    out.color[i] = source_rgb(color, s, sy, rem - sy * color.shape[2], color_scale_inv)
