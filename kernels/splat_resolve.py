"""The splatted z-buffer resolved into an image: colour, planar depth and coverage per target pixel.

Host side: :mod:`froxwarp.rendering` (after :func:`froxwarp.kernels.splat.splat_froxels`).
"""

from typing import Any

import warp as wp

from .image import FlatImage
from .project import SPLAT_FLAG, key_id, resolve_coverage, resolve_front
from .splat import ray_rgb

wp.set_module_options({"enable_backward": False})


@wp.kernel
def resolve_froxels(
    zbuffer: wp.array(dtype=wp.uint64),
    accum: wp.array2d(dtype=wp.int64),
    froxel_color: wp.array(dtype=wp.vec3),
    ray_color: wp.array2d(dtype=Any),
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
