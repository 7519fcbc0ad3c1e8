"""Compressed ray lists (CSR): dense froxel ids, offsets, and the rays of each froxel in canonical order.

After the hash insert every ray knows its slot. The froxels' counts are scanned to offsets in key order,
each slot learns where its froxel's segment starts, rays are scattered into their segment through a cursor
per slot (arrival order: timing-dependent on CUDA), :func:`sort_segments` then orders each
segment by ray index, so the CSR lists are identical run to run and device to device (within a froxel,
rays are ordered by (camera, v, u)), and :func:`gather_rays` copies the rays' data into that order
(one thread per ray: coalesced writes; a thread per froxel writing its segment measured 2.5× slower on
an H200).
"""

from typing import Any

import warp as wp

from .keys import RasterParams, row_of_thread

wp.set_module_options({"enable_backward": False})


@wp.kernel
def froxel_counts(
    sorted_slots: wp.array(dtype=wp.int32),
    slot_counts: wp.array(dtype=wp.int32),
    counts: wp.array(dtype=wp.int32),
):
    """``counts[f]`` = rays of froxel ``f`` (froxels in key order, ``sorted_slots[f]`` its hash slot)."""
    f = wp.tid()
    counts[f] = slot_counts[sorted_slots[f]]


@wp.kernel
def place_segments(
    sorted_slots: wp.array(dtype=wp.int32),
    local_offsets: wp.array(dtype=wp.int32),
    base: wp.int32,
    slot_base: wp.array(dtype=wp.int32),
    offsets: wp.array(dtype=wp.int32),
):
    """``offsets[f]`` = ``base`` + this frame's offset (one thread per entry, ``num_froxels + 1``), and
    ``slot_base[slot]`` = the frame-local start of the slot's segment (the scatter's cursor)."""
    f = wp.tid()
    local = local_offsets[f]
    offsets[f] = base + local
    if f < sorted_slots.shape[0]:
        slot_base[sorted_slots[f]] = local


@wp.kernel
def scatter_rays(
    params: RasterParams,
    chunk: wp.int32,
    ray_slot: wp.array(dtype=wp.int32),
    slot_base: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
):
    """``order[p]`` = frame ray index at frame-local CSR position ``p``: each ray takes the next position of
    its slot's segment (``slot_base`` is the cursor, left at the segment ends), so within a froxel the rays
    lie in arrival order. Threads walk runs of ``chunk`` pixels in the insert's order
    (:func:`~froxwarp.kernels.keys.row_of_thread`), so the writes into one froxel's segment cluster."""
    run = row_of_thread(wp.tid(), chunk, params)
    r = run[0]
    end = r + run[1]
    while r < end:
        s = ray_slot[r]
        if s >= 0:
            order[wp.atomic_add(slot_base, s, 1)] = r
        r += 1


#: Ciura's Shell-sort gaps, largest first, ending in 1 (an insertion sort).
_GAPS = wp.constant(wp.types.vector(length=8, dtype=wp.int32)(701, 301, 132, 57, 23, 10, 4, 1))

#: Segments up to this many rays get a straight insertion sort (see :func:`sort_segment`).
INSERTION_SORT_MAX = 32


@wp.func
def sort_segment(order: wp.array(dtype=wp.int32), begin: wp.int32, end: wp.int32, shell_above: wp.int32):
    """Sort ``order[begin:end]`` ascending in place.

    Segments of at most ``shell_above`` rays get a straight insertion sort, which on sorted input (the
    CPU backend's arrival order) is one read pass with no writes; longer ones first get Shell passes
    with Ciura's gaps below their length (``shell_above = 0``: every segment; the better choice on CUDA,
    where most froxels receive their rays out of order). Unlike the heap sort of
    :mod:`froxwarp.kernels.select`, both profit from whatever order the segments already have.
    """
    n = end - begin
    gaps = _GAPS
    for g in range(8):
        gap = gaps[g]
        if gap < n and (gap == 1 or n > shell_above):
            a = begin + gap
            while a < end:
                value = order[a]
                b = a - gap
                if order[b] > value:
                    while b >= begin and order[b] > value:
                        order[b + gap] = order[b]
                        b -= gap
                    order[b + gap] = value
                a += 1


@wp.kernel
def sort_segments(local_offsets: wp.array(dtype=wp.int32), shell_above: wp.int32, order: wp.array(dtype=wp.int32)):
    """Sort each froxel's ray indices (one thread per froxel; ``shell_above``: :func:`sort_segment`)."""
    f = wp.tid()
    sort_segment(order, local_offsets[f], local_offsets[f + 1], shell_above)


@wp.kernel
def gather_rays(
    order: wp.array(dtype=wp.int32),
    rays: wp.int32,
    chunk: wp.int32,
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
    """Copy each ray's colour (source dtype), planar depth, camera and pixel into field position
    ``base + p`` (``order[p]`` = frame ray index ``(camera · H + v) · W + u``) for the ``chunk`` positions
    ``p`` of each thread (``ceil(rays / chunk)`` threads; 1 on CUDA, long on the CPU)."""
    p = wp.tid() * chunk
    end = wp.min(p + chunk, rays)
    pix = width * height
    while p < end:
        r = order[p]
        q = base + p
        c = r / pix
        rem = r - c * pix
        v = rem / width
        ray_color[q, 0] = color[r, 0]
        ray_color[q, 1] = color[r, 1]
        ray_color[q, 2] = color[r, 2]
        ray_depth[q] = depth[r]
        ray_camera[q] = c
        ray_pixel[q] = wp.vec2i(rem - v * width, v)
        p += 1
