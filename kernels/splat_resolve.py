"""The splatted z-buffer resolved into an image: colour, planar depth and coverage per target pixel.

Host side: :mod:`froxwarp.rendering` (after :func:`froxwarp.kernels.splat.splat_froxels`).
"""

from typing import Any

import warp as wp

from .image import FlatImage
from .project import EMPTY, SPLAT_FLAG, vec4l, key_id, key_inverse_depth, inverse_to_depth, resolve_coverage, resolve_front
from .splat import ray_rgb

wp.set_module_options({"enable_backward": False})


@wp.kernel
def resolve_froxels(
    zbuffer: wp.array(dtype=wp.uint64),
    accum: wp.array2d(dtype=wp.int64),
    froxel_color: wp.array(dtype=wp.vec3),
    ray_color: wp.array(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    mode: wp.int32,
    soft: wp.int32,
    out: FlatImage,
):
    """Per pixel (flat: ``zbuffer`` and ``out`` viewed as H·W, ``accum`` as (H·W, 4)): empty → hole (colour 0,
    depth inf, mask 0); priority key → the own ray's colour and recorded depth; splat key → the soft blend (or
    the front froxel's / ray's colour) and the front's depth in the target."""
    i = wp.tid()
    key = zbuffer[i]
    if resolve_coverage(key, i, out) == 0:
        return
    if (key & SPLAT_FLAG) == wp.uint64(0):
        q = key_id(key)
        out.color[i] = ray_rgb(ray_color, q, color_scale_inv)
        out.depth[i] = ray_depth[q]
        return
    if resolve_front(key, soft, accum, i, out) == 0:
        return
    if mode == 1:
        out.color[i] = ray_rgb(ray_color, key_id(key), color_scale_inv)
    else:
        out.color[i] = froxel_color[key_id(key)]


@wp.func
def resolve_key(
    key: wp.uint64,
    i: wp.int32,
    ray_color: wp.array(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=wp.float32),
    mask: wp.array(dtype=wp.uint8),
) -> wp.int32:
    """Pixel ``i`` (flat) with front key ``key``, as :func:`resolve_froxels`: empty → a hole; the priority key → the
    own ray's colour and recorded depth (both return 0: done); a splat key → covered, its depth (returns 1: the
    colour is the caller's)."""
    if key == EMPTY:
        color[i] = wp.vec3(0.0, 0.0, 0.0)
        depth[i] = wp.float32(wp.inf)
        mask[i] = wp.uint8(0)
        return 0
    mask[i] = wp.uint8(1)
    if (key & SPLAT_FLAG) == wp.uint64(0):
        q = key_id(key)
        color[i] = ray_rgb(ray_color, q, color_scale_inv)
        depth[i] = ray_depth[q]
        return 0
    depth[i] = inverse_to_depth(key_inverse_depth(key))
    return 1


@wp.func
def front_color(key: wp.uint64, mode: wp.int32, froxel_color: wp.array(dtype=wp.vec3), ray_color: wp.array(dtype=Any),
                color_scale_inv: wp.float32) -> wp.vec3:
    """The front splat's own colour: its ray's (mode 1: the key's id is a ray) or its froxel's (mode 0: a slot)."""
    if mode == 1:
        return ray_rgb(ray_color, key_id(key), color_scale_inv)
    return froxel_color[key_id(key)]


@wp.kernel
def resolve_hard(
    zbuffer: wp.array(dtype=wp.uint64),
    froxel_color: wp.array(dtype=wp.vec3),
    ray_color: wp.array(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    mode: wp.int32,
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=wp.float32),
    mask: wp.array(dtype=wp.uint8),
):
    """:func:`resolve_froxels` of a render without the soft pass (``soft = 0``), bit for bit, on bare arrays (the
    image flat: pixel ``y · W + x``): one test per pixel fewer, and no struct of arrays to unpack."""
    i = wp.tid()
    key = zbuffer[i]
    if resolve_key(key, i, ray_color, ray_depth, color_scale_inv, color, depth, mask) != 0:
        color[i] = front_color(key, mode, froxel_color, ray_color, color_scale_inv)


@wp.kernel
def resolve_soft(
    zbuffer: wp.array(dtype=wp.uint64),
    rows: wp.array(dtype=vec4l),
    froxel_color: wp.array(dtype=wp.vec3),
    ray_color: wp.array(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    mode: wp.int32,
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=wp.float32),
    mask: wp.array(dtype=wp.uint8),
):
    """:func:`resolve_froxels` of a render with the soft pass (``soft = 1``), bit for bit, on bare arrays (``rows``:
    the soft-blend sums, one 4-vector per pixel, left zeroed where read)."""
    i = wp.tid()
    key = zbuffer[i]
    if resolve_key(key, i, ray_color, ray_depth, color_scale_inv, color, depth, mask) == 0:
        return
    sums = rows[i]
    rows[i] = vec4l(wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
    if sums[3] > wp.int64(0):
        inv_w = wp.float32(1.0) / wp.float32(sums[3])
        color[i] = wp.vec3(wp.float32(sums[0]) * inv_w, wp.float32(sums[1]) * inv_w, wp.float32(sums[2]) * inv_w)
    else:
        color[i] = front_color(key, mode, froxel_color, ray_color, color_scale_inv)
