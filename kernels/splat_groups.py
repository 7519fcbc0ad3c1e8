"""Camera groups of a field's froxels, and froxel mode's splat kernel that ranks a froxel's groups, not its rays.

A froxel's rays are in (camera, v, u) order, so each capture camera's rays in it are one run: a *group*. The
group table (built once per field: :func:`count_groups`, :func:`fill_groups`) lists every froxel's groups, their
first rays and cameras. For a target in the array plane (z = 0) the point ``s`` where a froxel's target ray
crosses the plane is the target's centre for every froxel, so the candidates of every froxel rank as the capture
cameras do by their distance to the target (ties: the lower camera id first, the order in which
:func:`~froxwarp.kernels.splat.splat_froxels` finds them): :func:`splat_froxels_grouped` walks a froxel's groups
once, keeps the five of lowest rank and goes on as :func:`~froxwarp.kernels.splat.splat_froxels` does in froxel mode
(a field without synthetic rays, no own rays), reading only the chosen groups' rays. A froxel of many groups
finds them by walking the cameras in rank order through its camera mask instead (at most 128 cameras). Host side:
:meth:`froxwarp.rendering.Renderer.render`; ``tests/test_render_fast_paths.py`` compares the images.
"""

from typing import Any

import warp as wp

from .splat_pieces import (
    FieldArrays,
    SplatBuffers,
    SplatView,
    array_plane_crossing,
    blend_candidates,
    camera_weight,
    candidate_weights,
    cell_splat,
    draw_froxel,
    draw_fallback_layer,
    draw_own_ray,
    draw_ray_run,
    froxel_anchor,
    vec5,
)
from .ulr import distance_squared

wp.set_module_options({"enable_backward": False})

_NO_RANK = wp.constant(2147483647)
_NO_SCORE = wp.constant(1.0e30)
_NO_FLAGS = wp.constant(wp.uint64(0))
vec5i = wp.types.vector(length=5, dtype=wp.int32)
vec2u64 = wp.types.vector(length=2, dtype=wp.uint64)
#: Most capture cameras a field may have for the grouped kernel (its camera masks' bits).
MAX_CAMERAS = 128


@wp.kernel
def count_groups(offsets: wp.array(dtype=wp.int32), ray_camera: wp.array(dtype=wp.int32),
                 counts: wp.array(dtype=wp.int32), synthetic: wp.array(dtype=wp.int32)):
    """Per froxel: how many camera groups its rays form (``counts``); ``synthetic[0]`` counts the froxels of more
    than one ray holding a synthetic ray (camera −1): the grouped kernels draw only the others."""
    f = wp.tid()
    q = offsets[f]
    end = offsets[f + 1]
    n = int(0)
    prev = int(-2)
    has_synthetic = int(0)
    while q < end:  # a while loop: Warp's range() costs several cycles per step on the CPU
        c = ray_camera[q]
        if c != prev:
            n += 1
            prev = c
        if c < 0:
            has_synthetic = 1
        q += 1
    counts[f] = n
    if has_synthetic != 0 and end - offsets[f] > 1:
        wp.atomic_add(synthetic, 0, 1)


@wp.kernel
def fill_groups(offsets: wp.array(dtype=wp.int32), ray_camera: wp.array(dtype=wp.int32),
                group_offsets: wp.array(dtype=wp.int32), group_first: wp.array(dtype=wp.int32),
                group_camera: wp.array(dtype=wp.int32), masks: wp.array(dtype=vec2u64)):
    """Froxel f's groups ``[group_offsets[f], group_offsets[f + 1])``: first ray and camera of each (a group ends
    where the next begins: ``group_first`` has one entry more, the ray count), and the bit mask of its cameras
    (cameras 0–63, 64–127; fields of at most 128 cameras)."""
    f = wp.tid()
    q = offsets[f]
    end = offsets[f + 1]
    g = group_offsets[f]
    prev = int(-2)
    lo = wp.uint64(0)
    hi = wp.uint64(0)
    one = wp.uint64(1)
    while q < end:
        c = ray_camera[q]
        if c != prev:
            group_first[g] = q
            group_camera[g] = c
            g += 1
            prev = c
            if c < 64:
                lo = lo | (one << wp.uint64(c))
            else:
                hi = hi | (one << wp.uint64(c - 64))
        q += 1
    masks[f] = vec2u64(lo, hi)


@wp.func
def bits_below(mask: vec2u64, c: wp.int32) -> wp.int32:
    """How many cameras below camera ``c`` the mask holds (= the group index of ``c`` in its froxel)."""
    one = wp.uint64(1)
    if c < 64:
        return wp.int32(wp.bit_count(mask[0] & ((one << wp.uint64(c)) - one)))
    return wp.int32(wp.bit_count(mask[0])) + wp.int32(wp.bit_count(mask[1] & ((one << wp.uint64(c - 64)) - one)))


@wp.func
def holds(mask: vec2u64, c: wp.int32) -> wp.bool:
    """The mask holds camera ``c``."""
    one = wp.uint64(1)
    if c < 64:
        return (mask[0] & (one << wp.uint64(c))) != wp.uint64(0)
    return (mask[1] & (one << wp.uint64(c - 64))) != wp.uint64(0)


@wp.kernel
def camera_distances(camera_xy: wp.array(dtype=wp.vec2), s: wp.vec2, out: wp.array(dtype=wp.float32)):
    """Squared distance of each capture camera to the array-plane point ``s`` (metres², the splat kernels' scores)."""
    c = wp.tid()
    out[c] = distance_squared(camera_xy[c], s)


@wp.func
def ranked_groups(
    f: wp.int32,
    s: wp.vec2,
    field: FieldArrays,
    group_offsets: wp.array(dtype=wp.int32),
    group_first: wp.array(dtype=wp.int32),
    group_camera: wp.array(dtype=wp.int32),
    mask: vec2u64,
    camera_rank: wp.array(dtype=wp.int32),
    camera_order: wp.array(dtype=wp.int32),
):
    """Froxel f's five best candidates as :func:`~froxwarp.kernels.splat.splat_froxels` ranks them: their squared
    scores (ascending, ``_NO_SCORE`` where none), the first four's rays ``[gb, ge)`` and the number of """
    g0 = group_offsets[f]
    g1 = group_offsets[f + 1]
    no_rank = int(_NO_RANK)
    rank = vec5i(no_rank, no_rank, no_rank, no_rank, no_rank)  # the five lowest ranks, ascending, and their groups
    chosen = vec5i(0, 0, 0, 0, 0)
    n = g1 - g0
    if n * n <= 5 * camera_order.shape[0]:  # few groups: rank each (n steps)
        g = g0
        while g < g1:  # a while loop: Warp's range() costs several cycles per step on the CPU
            r = camera_rank[group_camera[g]]
            if r < rank[4]:
                j = int(4)
                while j > 0:
                    if rank[j - 1] > r:
                        rank[j] = rank[j - 1]
                        chosen[j] = chosen[j - 1]
                        j -= 1
                    else:
                        break
                rank[j] = r
                chosen[j] = g
            g += 1
    else:  # many: the cameras in rank order until five are the froxel's (about 5 · cameras / n steps)
        found = int(0)
        idx = int(0)
        while found < 5:
            c = camera_order[idx]
            if holds(mask, c):
                chosen[found] = g0 + bits_below(mask, c)
                found += 1
            idx += 1
    no_score = wp.float32(_NO_SCORE)
    score = vec5(no_score, no_score, no_score, no_score, no_score)
    gb = wp.vec4i(0, 0, 0, 0)
    ge = wp.vec4i(0, 0, 0, 0)
    for i in range(5):
        if i < n:
            gi = chosen[i]
            score[i] = distance_squared(field.camera_xy[group_camera[gi]], s)
            if i < 4:
                gb[i] = group_first[gi]
                ge[i] = group_first[gi + 1]
    return score, gb, ge, n


@wp.kernel
def splat_froxels_grouped(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    # the field's camera groups (arrays passed one by one: a kernel's own array arguments compile with their
    # contiguous strides, arrays in a struct do not — measured slower on the CPU)
    group_offsets: wp.array(dtype=wp.int32),  # froxel f's groups are [group_offsets[f], group_offsets[f + 1])
    group_first: wp.array(dtype=wp.int32),  # per group: its first ray (one entry more: the ray count)
    group_camera: wp.array(dtype=wp.int32),  # per group: its capture camera
    masks: wp.array(dtype=vec2u64),  # per froxel: its cameras
    camera_rank: wp.array(dtype=wp.int32),  # per camera: its place in the order by (distance to the target, id)
    camera_order: wp.array(dtype=wp.int32),  # the cameras in that order
    weighted: wp.array(dtype=wp.int32),  # ray mode: the cameras of non-zero weight for the target, ascending
    froxel_ids: wp.array(dtype=wp.int32),  # the field's froxels of more than one ray, ascending
    first: wp.int32,  # froxel_ids[first + tid] is this thread's froxel
    froxel_begin: wp.int32,  # the first froxel of the drawn range (render slot = froxel − froxel_begin)
    pass_index: wp.int32,
    buffers: SplatBuffers,
):
    """:func:`~froxwarp.kernels.splat.splat_froxels` in froxel mode for a target in the array plane (module
    docstring): the five candidates of lowest camera rank, then the same weights, colour, point and splat."""
    f = froxel_ids[first + wp.tid()]
    anchor = froxel_anchor(view, field, f)
    s = array_plane_crossing(view, anchor)  # the target's centre (in the array plane)
    score, gb, ge, n = ranked_groups(f, s, field, group_offsets, group_first, group_camera, masks[f],
                                     camera_rank, camera_order)
    k = wp.min(view.blend, n)
    weights, total = candidate_weights(view, score, k)
    color, point = blend_candidates(view, field, ray_color, weights, total, k, gb, ge, wp.vec3(0.0, 0.0, 0.0), 0,
                                    anchor)
    draw_froxel(view, pass_index, f - froxel_begin, cell_splat(view, point), color, buffers)


@wp.kernel
def splat_rays_grouped(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    group_offsets: wp.array(dtype=wp.int32),
    group_first: wp.array(dtype=wp.int32),
    group_camera: wp.array(dtype=wp.int32),
    masks: wp.array(dtype=vec2u64),
    camera_rank: wp.array(dtype=wp.int32),
    camera_order: wp.array(dtype=wp.int32),
    weighted: wp.array(dtype=wp.int32),
    froxel_ids: wp.array(dtype=wp.int32),
    first: wp.int32,
    froxel_begin: wp.int32,  # (unused: ray mode's splat ids are rays)
    pass_index: wp.int32,
    buffers: SplatBuffers,
):
    """:func:`~froxwarp.kernels.splat.splat_froxels` in ray mode for a target in the array plane: own rays (pass 0),
    every ray of the target's weighted cameras that the froxel holds (found through its camera mask, not by reading
    every ray), then the fallback layer of its own candidates of zero weight."""
    f = froxel_ids[first + wp.tid()]
    anchor = froxel_anchor(view, field, f)
    s = array_plane_crossing(view, anchor)
    g = view.global_ulr[0]
    mask = masks[f]
    g0 = group_offsets[f]
    no_flags = _NO_FLAGS
    own = view.exact_camera
    if own >= 0 and pass_index == 0:
        if holds(mask, own):
            gi = g0 + bits_below(mask, own)
            q = group_first[gi]
            while q < group_first[gi + 1]:
                draw_own_ray(view, field, q, buffers.zbuffer)
                q += 1
    i = int(0)
    while i < weighted.shape[0]:
        cam = weighted[i]
        if holds(mask, cam):
            gi = g0 + bits_below(mask, cam)
            gw = camera_weight(view, field, cam, s, g)  # > 0: the list holds the cameras of non-zero weight at s
            draw_ray_run(view, pass_index, field, ray_color, cam, group_first[gi], group_first[gi + 1],
                         no_flags, gw, buffers)
        i += 1
    # the fallback layer draws nothing where the froxel's best candidate (the held camera of lowest rank) lies on the
    # target ray and has a weight: it takes that candidate alone (a target that is a capture camera: original views)
    c0 = camera_order[0]
    if holds(mask, c0):
        if wp.sqrt(distance_squared(field.camera_xy[c0], s)) <= view.exact_eps:
            if camera_weight(view, field, c0, s, g) > wp.float32(0.0):
                return
    score, gb, ge, n = ranked_groups(f, s, field, group_offsets, group_first, group_camera, mask, camera_rank,
                                     camera_order)
    k = wp.min(view.blend, n)
    weights, total = candidate_weights(view, score, k)
    draw_fallback_layer(view, pass_index, field, ray_color, weights, total, k, gb, ge, s, g, 0, 0, anchor, 0,
                        wp.float32(0.0), 0, buffers)
