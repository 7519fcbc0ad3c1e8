"""Compressed ray lists (CSR): dense froxel ids, offsets, and the rays of each froxel in canonical order.

Rays are first scattered into their froxel's segment at the rank the hash insert's atomic count gave
them (order depends on thread timing on CUDA), then each segment is sorted by ray index, so the CSR lists are identical run to run
and device to device. Within a froxel, rays are ordered by (camera, v, u).
"""

from typing import Any

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def map_slots_to_froxels(
    sorted_slots: wp.array(dtype=wp.int32),
    slot_counts: wp.array(dtype=wp.int32),
    slot_to_froxel: wp.array(dtype=wp.int32),
    counts: wp.array(dtype=wp.int32),
):
    f = wp.tid()
    s = sorted_slots[f]
    slot_to_froxel[s] = f
    counts[f] = slot_counts[s]


@wp.kernel
def scatter_rays(
    ray_slot: wp.array(dtype=wp.int32),
    ray_rank: wp.array(dtype=wp.int32),
    slot_to_froxel: wp.array(dtype=wp.int32),
    offsets: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
):
    """``order[p]`` = ray index of CSR position ``p`` (in arrival order within a froxel; sorted next)."""
    r = wp.tid()
    s = ray_slot[r]
    if s < 0:
        return
    order[offsets[slot_to_froxel[s]] + ray_rank[r]] = r


@wp.kernel
def sort_segments(offsets: wp.array(dtype=wp.int32), order: wp.array(dtype=wp.int32)):
    """Insertion-sort each froxel's ray indices (linear for already-sorted CPU output)."""
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    for a in range(begin + 1, end):
        value = order[a]
        b = a - 1
        while b >= begin and order[b] > value:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = value


@wp.kernel
def gather_rays(
    order: wp.array(dtype=wp.int32),
    color: wp.array2d(dtype=Any),
    depth: wp.array(dtype=wp.float32),
    width: wp.int32,
    height: wp.int32,
    base: wp.int32,
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
):
    """Copy each ray's colour (source dtype), planar depth, camera and pixel into CSR position ``base + p``."""
    p = wp.tid()
    r = order[p]
    q = base + p
    pix = width * height
    c = r / pix
    rem = r - c * pix
    v = rem / width
    ray_color[q, 0] = color[r, 0]
    ray_color[q, 1] = color[r, 1]
    ray_color[q, 2] = color[r, 2]
    ray_depth[q] = depth[r]
    ray_camera[q] = c
    ray_pixel[q] = wp.vec2i(rem - v * width, v)


@wp.kernel
def shift_offsets(src: wp.array(dtype=wp.int32), shift: wp.int32, dst: wp.array(dtype=wp.int32)):
    i = wp.tid()
    dst[i] = src[i] + shift
