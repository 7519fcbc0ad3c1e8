"""Froxel splatting: view-dependent selection of rays, projection, footprint and the packed z-buffer (the general
kernels; their shared pieces: :mod:`froxwarp.kernels.splat_pieces`, the raster's: :mod:`froxwarp.kernels.project`).

One thread per froxel of the selected time window (host side: :mod:`froxwarp.rendering`). The same kernel
runs twice: pass 0 writes the z-buffer, pass 1 (soft depth test) accumulates colour on the front
surface; pass 1 recomputes everything pass 0 did instead of storing per-splat data.

1. **Candidates.** The froxel's real rays are grouped by capture camera (CSR order within a froxel is
   (camera, v, u), so a camera's rays are consecutive). Each group is scored by the distance, in the
   array plane z = 0, between its camera centre and the point ``s`` where the line from the froxel
   through the target camera centre crosses that plane (the two-plane (s, t) coordinate of the target
   ray; ``s`` is the target centre itself for targets in the array plane). Synthetic rays (camera −1,
   made by reduction) form one more candidate that stands for every capture camera without a kept real
   ray in the froxel: its score is the distance to the nearest such camera.
2. **Weights.** The ``K`` best candidates get unstructured-lumigraph weights
   ``w_i = max(0, 1 − d_i / d_K) / d_i`` (``d_K``: the (K+1)-th best score; a weight vanishes as its
   candidate leaves the set, so blends are continuous in the target pose). A score ≤ ``exact_eps`` (the
   target sits on that camera's ray) takes that candidate alone. In froxel mode a froxel of synthetic *and*
   real rays (an adaptive reduction's outlier froxel) takes the target's camera weights instead, as ray mode
   does: its synthetic candidate stands for several cameras, which one ranked slot cannot weigh.
3. **Splats.** ``mode = 0`` (froxels): one splat per froxel at the weighted mean of the candidates'
   scene points with their weighted mean colour; footprint = the projected lateral cell (``s_lat``
   reference pixels at the froxel's depth). ``mode = 1`` (rays): every ray of the chosen candidates is
   its own splat at its exact scene point, with its own colour and the candidate's weight; footprint =
   its capture pixel projected into the target. Footprints are bounding boxes of the projected quad,
   at least ``min_radius`` (1/2: one pixel); the z-buffer pass adds a ``margin`` ring that only
   fills pixels no footprint covers (cracks), see :mod:`froxwarp.kernels.project`.
   A synthetic candidate sits at the froxel's anchor (lateral cell centre or centroid, centroid inverse
   depth) with a cell-sized footprint.
4. **Own rays.** When the target *is* capture camera ``exact_camera``, that camera's real rays are also
   written to their recorded pixels with the priority bit: the camera's own measurement of a pixel beats
   any splat, so the round trip of a full field is exact. Where the field holds enough of that camera's rays
   to cover the target, :func:`splat_own_rays` draws them first (and the splat kernels get ``exact_camera``
   −1); when they cover every pixel, nothing else is drawn.
"""

from typing import Any

import warp as wp

from .project import FALLBACK_FLAG, vec5
from .splat_pieces import (
    NO_FLAGS,
    NO_SCORE,
    FieldArrays,
    SplatBuffers,
    SplatView,
    array_plane_crossing,
    blend_candidates,
    camera_weight,
    candidate_weights,
    cell_splat,
    draw_fallback_layer,
    draw_froxel,
    draw_own_ray,
    draw_splat,
    draw_synthetic_rays,
    froxel_anchor,
    pixel_splat,
    project_splat,
    ray_ref_point,
    ray_rgb,
    sw_total,
)
from .ulr import distance_squared, ulr_threshold

wp.set_module_options({"enable_backward": False})

__all__ = ["FieldArrays", "SplatBuffers", "SplatView", "list_camera_rays", "splat_froxels", "splat_own_rays",
           "splat_single_ray_froxels"]


@wp.kernel
def list_camera_rays(ray_camera: wp.array(dtype=wp.int32), camera: wp.int32, chunk: wp.int32,
                     count: wp.array(dtype=wp.int32), rays: wp.array(dtype=wp.int32)):
    """The rays of capture camera ``camera`` (``rays[:count[0]]``; ``chunk`` contiguous rays per thread, in ray
    order on the CPU, in any order on CUDA): the own rays :func:`splat_own_rays` draws."""
    lo = wp.tid() * chunk
    hi = wp.min(lo + chunk, ray_camera.shape[0])
    q = lo
    while q < hi:  # a while loop: Warp's range() iterator costs several cycles per step on the CPU
        if ray_camera[q] == camera:
            i = wp.atomic_add(count, 0, 1)
            if i < rays.shape[0]:  # a camera has at most one ray per pixel and frame (the host checks the count)
                rays[i] = q
        q += 1


@wp.kernel
def splat_own_rays(view: SplatView, field: FieldArrays, rays: wp.array(dtype=wp.int32), ray_begin: wp.int32,
                   ray_end: wp.int32, zbuffer: wp.array2d(dtype=wp.uint64)):
    """The target is capture camera ``view.exact_camera``: its rays (``rays``, :func:`list_camera_rays`) among
    ``[ray_begin, ray_end)`` (one froxel range's rays) to their own pixels with the priority key, before any
    splat (the z-buffer's minimum does not depend on the order). When they cover every pixel no splat can show
    and the splat passes are skipped (:meth:`froxwarp.rendering.Renderer.render`: a full field's original views,
    the back-transform)."""
    q = rays[wp.tid()]
    if q >= ray_begin and q < ray_end:
        draw_own_ray(view, field, q, zbuffer)


@wp.func
def synthetic_score(
    field: FieldArrays, camera_order: wp.array(dtype=wp.int32), begin: wp.int32, end: wp.int32, num_real: wp.int32,
    s: wp.vec2,
) -> wp.float32:
    """Squared score of a froxel's synthetic candidate, which stands for the capture cameras without a kept
    real ray in the froxel: the distance to the nearest of them (``camera_order``: the cameras nearest to
    the target first); 0 without real rays, ``NO_SCORE`` (none) when every camera has one."""
    d = wp.float32(0.0)
    if num_real > 0:
        d = wp.float32(NO_SCORE)
        for n in range(camera_order.shape[0]):
            cc = camera_order[n]
            found = int(0)
            for q in range(begin, end):
                if field.ray_camera[q] == cc:
                    found = 1
            if found == 0:
                d = distance_squared(field.camera_xy[cc], s)
                break
    return d


@wp.kernel
def splat_froxels(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    camera_order: wp.array(dtype=wp.int32),  # capture cameras, nearest to the target first
    froxel_ids: wp.array(dtype=wp.int32),  # the field's froxels of more than one ray, ascending
    first: wp.int32,  # froxel_ids[first + tid] is this thread's froxel
    froxel_begin: wp.int32,  # the first froxel of the drawn range (render slot = froxel − froxel_begin)
    pass_index: wp.int32,
    buffers: SplatBuffers,
):
    """One thread per froxel of more than one ray in the window (see the module docstring; one-ray froxels:
    :func:`splat_single_ray_froxels`)."""
    f = froxel_ids[first + wp.tid()]
    slot = f - froxel_begin
    # Warp 1.19 codegen: a wp.constant referenced in both arms of an if/else becomes a branch-merged value
    # that is undefined after an enclosing early return; bind the flags to locals before any branch.
    no_flags = NO_FLAGS
    no_score = wp.float32(NO_SCORE)
    begin = field.offsets[f]
    end = field.offsets[f + 1]

    anchor = froxel_anchor(view, field, f)
    s = array_plane_crossing(view, anchor)
    g = view.global_ulr[0]
    if view.mode == 1 and view.target_z != wp.float32(0.0):
        g = ulr_threshold(field.camera_xy, s, view.blend)

    # 1. candidates: the K best camera groups (5 scores kept: the 5th is the ULR threshold), ranked in the
    # order found: each group of real rays as it closes, then the synthetic candidate (one pass more).
    # Ranked in place, in the loop itself: vectors a helper returned would be copied on every ray.
    score = vec5(no_score, no_score, no_score, no_score, no_score)
    gb = wp.vec4i(0, 0, 0, 0)
    ge = wp.vec4i(0, 0, 0, 0)
    num_candidates = int(0)
    num_real = int(0)
    synth = wp.vec3(0.0, 0.0, 0.0)
    num_synth = int(0)
    group_cam = int(-1)
    group_begin = begin
    q = begin
    while q < end + 2:  # a while loop: Warp's range() costs several cycles per step on the CPU
        d = no_score  # the candidate found at q (squared until ranked), if any
        b = int(-1)
        e = int(-1)
        if q <= end:
            cam = int(-2)
            if q < end:
                cam = field.ray_camera[q]
                if cam < 0:
                    synth += ray_rgb(ray_color, q, view.color_scale_inv)
                    num_synth += 1
                elif cam == view.exact_camera and pass_index == 0:
                    draw_own_ray(view, field, q, buffers.zbuffer)
            if cam != group_cam:
                if group_cam >= 0:  # close the group [group_begin, q)
                    num_real += 1
                    num_candidates += 1
                    d = distance_squared(field.camera_xy[group_cam], s)
                    b = group_begin
                    e = q
                group_cam = cam
                group_begin = q
        elif num_synth > 0:
            num_candidates += 1
            d = synthetic_score(field, camera_order, begin, end, num_real, s)
        if d < score[4]:
            j = int(4)
            while j > 0:
                if score[j - 1] > d:
                    score[j] = score[j - 1]
                    if j < 4:
                        gb[j] = gb[j - 1]
                        ge[j] = ge[j - 1]
                    j -= 1
                else:
                    break
            score[j] = d
            if j < 4:
                gb[j] = b
                ge[j] = e
        q += 1

    if num_candidates == 0:
        return

    # 2. weights (unstructured lumigraph)
    k = wp.min(view.blend, num_candidates)
    weights, total = candidate_weights(view, score, k)

    # 3a. one splat per ray, weighted by the target's nearest capture cameras overall
    if view.mode == 1:
        real_weight = wp.float32(0.0)
        group_cam = int(-1)
        gw = wp.float32(0.0)
        q = begin
        while q < end:  # a while loop: Warp's range() costs several cycles per step on the CPU
            cam = field.ray_camera[q]
            if cam >= 0:
                if cam != group_cam:
                    group_cam = cam
                    gw = camera_weight(view, field, cam, s, g)
                    real_weight += gw
                if gw > wp.float32(0.0):
                    sp = pixel_splat(view, field, cam, ray_ref_point(field, q))
                    draw_splat(view, pass_index, sp, wp.uint64(q), no_flags,
                               ray_rgb(ray_color, q, view.color_scale_inv), gw, buffers)
            q += 1
        if num_synth > 0:
            # the synthetic rays stand in for every weighted camera without a real ray here
            sw = sw_total(num_synth, real_weight)
            if sw > wp.float32(0.0):
                draw_synthetic_rays(view, pass_index, field, ray_color, begin, end, cell_splat(view, anchor), no_flags,
                                    sw, buffers)
        draw_fallback_layer(view, pass_index, field, ray_color, weights, total, k, gb, ge, s, g, begin, end, anchor,
                            num_synth, real_weight, 1, buffers)
        return

    # 3b. one splat per froxel: blended colour and position. A froxel of synthetic and real rays (adaptive
    # reduction: an outlier froxel's inlier median plus its outlier rays): the synthetic candidate stands for
    # every camera without a kept real ray, which one candidate slot cannot rank, so the weights are the
    # target's camera weights, as in ray mode: each real group its camera's, the synthetic rays the rest.
    if num_synth > 0 and num_real > 0 and score[0] > view.exact_eps:
        if view.target_z != wp.float32(0.0):
            g = ulr_threshold(field.camera_xy, s, view.blend)
        real_weight = wp.float32(0.0)
        for i in range(k):
            if gb[i] >= 0:
                weights[i] = camera_weight(view, field, field.ray_camera[gb[i]], s, g)
                real_weight += weights[i]
        total = real_weight
        for i in range(k):
            if gb[i] < 0:
                weights[i] = sw_total(num_synth, real_weight)
                total += weights[i]
    color, point = blend_candidates(view, field, ray_color, weights, total, k, gb, ge, synth, num_synth, anchor)
    draw_froxel(view, pass_index, slot, cell_splat(view, point), color, buffers)


@wp.kernel
def splat_single_ray_froxels(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    froxel_ids: wp.array(dtype=wp.int32),  # the field's froxels of one ray, ascending
    first: wp.int32,  # froxel_ids[first + tid] is this thread's froxel
    froxel_begin: wp.int32,  # the first froxel of the drawn range (render slot = froxel − froxel_begin)
    pass_index: wp.int32,
    buffers: SplatBuffers,
):
    """The froxels that hold exactly one ray (all froxels of a one-ray-per-froxel reduction): nothing to
    choose, so a lean kernel (a small frame per thread is what the CPU backend pays for) draws them with
    the same splats as :func:`splat_froxels`: a synthetic ray at the froxel's anchor with a cell
    footprint; a real ray at its scene point (froxel mode: cell footprint; ray mode: its pixel's, weighted
    by its camera's weight for the target, or as a fallback). One draw site: the branches only choose the
    splat's point, footprint, id, flags and weight."""
    f = froxel_ids[first + wp.tid()]
    slot = f - froxel_begin
    q = field.offsets[f]
    no_flags = NO_FLAGS
    fallback_flag = FALLBACK_FLAG
    cam = field.ray_camera[q]
    half_u = view.half_cell
    half_v = view.half_cell
    flags = no_flags
    weight = wp.float32(1.0)
    point = wp.vec3(0.0, 0.0, 0.0)
    if cam < 0:
        point = froxel_anchor(view, field, f)
    else:
        if cam == view.exact_camera and pass_index == 0:
            draw_own_ray(view, field, q, buffers.zbuffer)
        point = ray_ref_point(field, q)
        if view.mode == 1:
            s = array_plane_crossing(view, point)
            g = view.global_ulr[0]
            if view.target_z != wp.float32(0.0):
                g = ulr_threshold(field.camera_xy, s, view.blend)
            weight = camera_weight(view, field, cam, s, g)
            if weight <= wp.float32(0.0):
                flags = fallback_flag
                weight = view.fallback_weight
            half_u = wp.float32(0.5) * field.coef_u[cam][0]
            half_v = wp.float32(0.5) * field.coef_v[cam][0]
    sp = project_splat(view, point, half_u, half_v)
    if view.mode == 1:
        draw_splat(view, pass_index, sp, wp.uint64(q), flags, ray_rgb(ray_color, q, view.color_scale_inv), weight,
                   buffers)
        return
    draw_froxel(view, pass_index, slot, sp, ray_rgb(ray_color, q, view.color_scale_inv), buffers)
