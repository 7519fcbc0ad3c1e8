"""The splatted z-buffer resolved into an image: colour, planar depth and coverage per target pixel.

Host side: :mod:`froxwarp.rendering` (after :func:`froxwarp.kernels.splat.splat_froxels`).
"""

from typing import Any

import warp as wp

from .image import ImageArrays
from .project import SPLAT_FLAG, key_id, resolve_coverage, resolve_front
from .splat import SplatBuffers, ray_rgb

wp.set_module_options({"enable_backward": False})


@wp.kernel
def resolve_froxels(
    buffers: SplatBuffers,
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    mode: wp.int32,
    soft: wp.int32,
    out: ImageArrays,
):
    """Per pixel: empty → hole (colour 0, depth inf, mask 0); priority key → the own ray's colour and
    recorded depth; splat key → the soft blend (or the front froxel's / ray's colour) and the front's
    depth in the target."""
    y, x = wp.tid()
    key = buffers.zbuffer[y, x]
    if resolve_coverage(key, y, x, out) == 0:
        return
    if (key & SPLAT_FLAG) == wp.uint64(0):
        q = key_id(key)
        out.color[y, x] = ray_rgb(ray_color, q, color_scale_inv)
        out.depth[y, x] = ray_depth[q]
        return
    if resolve_front(key, soft, buffers.accum, y, x, out) == 0:
        return
    if mode == 1:
        out.color[y, x] = ray_rgb(ray_color, key_id(key), color_scale_inv)
    else:
        out.color[y, x] = buffers.froxel_color[key_id(key)]
