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
    if key == EMPTY:
        color[i] = wp.vec3(0.0, 0.0, 0.0)
        depth[i] = wp.float32(wp.inf)
        mask[i] = wp.uint8(0)
        return
    mask[i] = wp.uint8(1)
    q = key_id(key)
    if (key & SPLAT_FLAG) == wp.uint64(0):
        color[i] = ray_rgb(ray_color, q, color_scale_inv)
        depth[i] = ray_depth[q]
        return
    depth[i] = inverse_to_depth(key_inverse_depth(key))
    if mode == 1:
        color[i] = ray_rgb(ray_color, q, color_scale_inv)
    else:
        color[i] = froxel_color[q]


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
    if key == EMPTY:
        color[i] = wp.vec3(0.0, 0.0, 0.0)
        depth[i] = wp.float32(wp.inf)
        mask[i] = wp.uint8(0)
        return
    mask[i] = wp.uint8(1)
    q = key_id(key)
    if (key & SPLAT_FLAG) == wp.uint64(0):
        color[i] = ray_rgb(ray_color, q, color_scale_inv)
        depth[i] = ray_depth[q]
        return
    depth[i] = inverse_to_depth(key_inverse_depth(key))
    sums = rows[i]
    rows[i] = vec4l(wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
    if sums[3] > wp.int64(0):
        inv_w = wp.float32(1.0) / wp.float32(sums[3])
        color[i] = wp.vec3(wp.float32(sums[0]) * inv_w, wp.float32(sums[1]) * inv_w, wp.float32(sums[2]) * inv_w)
    elif mode == 1:
        color[i] = ray_rgb(ray_color, q, color_scale_inv)
    else:
        color[i] = froxel_color[q]
