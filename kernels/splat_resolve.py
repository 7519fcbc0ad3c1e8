"""The splatted z-buffer resolved into an image: colour, planar depth and coverage per target pixel.

Host side: :mod:`froxwarp.rendering` (after the splat kernels of :mod:`froxwarp.kernels.splat` and its family). One
kernel, specialised at compile time for a render with or without the soft pass (:func:`resolve_kernel`), on bare
arrays (the image flat: pixel ``y · W + x``).
"""

from typing import Any

import warp as wp

from .project import SPLAT_FLAG, inverse_to_depth, key_id, key_inverse_depth, mark_coverage, vec4l
from .splat_pieces import ray_rgb

wp.set_module_options({"enable_backward": False})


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
    """Pixel ``i`` (flat) with front key ``key``: empty → a hole; the priority key → the own ray's colour and recorded
    depth (both return 0: done); a splat key → covered, its depth in the target (returns 1: the colour is the
    caller's)."""
    if mark_coverage(key, i, color, depth, mask) == 0:
        return 0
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


def resolve_kernel(soft: int):
    """The resolve of a render without (``soft`` 0) or with (1) the soft pass: empty → hole (colour 0, depth inf, mask
    0); priority key → the own ray's colour and recorded depth; splat key → the soft blend's colour (where a splat
    added to the pixel's sums, which it leaves zeroed: the next render needs no clearing pass) or the front splat's
    own colour, and the front's depth in the target."""

    @wp.kernel(name=f"resolve_soft{soft}")
    def kernel(
        zbuffer: wp.array(dtype=wp.uint64),
        rows: wp.array(dtype=vec4l),  # the soft-blend sums, one 4-vector per pixel (soft 1; not read otherwise)
        froxel_color: wp.array(dtype=wp.vec3),
        ray_color: wp.array(dtype=Any),
        ray_depth: wp.array(dtype=wp.float32),
        color_scale_inv: wp.float32,
        mode: wp.int32,  # 1: splat ids are rays, 0: render slots of froxel_color
        color: wp.array(dtype=wp.vec3),
        depth: wp.array(dtype=wp.float32),
        mask: wp.array(dtype=wp.uint8),
    ):
        i = wp.tid()
        key = zbuffer[i]
        if resolve_key(key, i, ray_color, ray_depth, color_scale_inv, color, depth, mask) == 0:
            return
        if wp.static(soft != 0):
            sums = rows[i]
            rows[i] = vec4l(wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))
            if sums[3] > wp.int64(0):
                inv_w = wp.float32(1.0) / wp.float32(sums[3])
                color[i] = wp.vec3(wp.float32(sums[0]) * inv_w, wp.float32(sums[1]) * inv_w, wp.float32(sums[2]) * inv_w)
                return
        color[i] = front_color(key, mode, froxel_color, ray_color, color_scale_inv)

    return kernel


#: soft (0, 1) → the resolve kernel.
RESOLVE_KERNELS = {soft: resolve_kernel(soft) for soft in (0, 1)}
