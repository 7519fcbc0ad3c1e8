"""Froxel splatting: view-dependent selection of rays, projection, footprint and the packed z-buffer.

One thread per froxel of the selected time window (host side: :mod:`froxwarp.render`). The same kernel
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
   target sits on that camera's ray) takes that candidate alone.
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
   any splat, so the round trip of a full field is exact.
"""

from typing import Any

import warp as wp

from .keys import IJ_BIAS, IJ_BITS, K_BITS
from .project import (
    EMPTY,
    FALLBACK_FLAG,
    SPLAT_FLAG,
    depth_bits,
    footprint,
    inverse_to_depth,
    key_id,
    key_inverse_depth,
    span_first,
    span_last,
    tent_weight,
    zbuffer_splat,
)

wp.set_module_options({"enable_backward": False})

vec5 = wp.types.vector(length=5, dtype=wp.float32)

_I_SHIFT = wp.constant(wp.uint64(K_BITS))
_J_SHIFT = wp.constant(wp.uint64(K_BITS + IJ_BITS))
_IJ_MASK = wp.constant(wp.uint64((1 << IJ_BITS) - 1))
_IJ_BIAS = wp.constant(IJ_BIAS)
_T_SHIFT = wp.constant(wp.uint64(K_BITS + 2 * IJ_BITS))
_NO_SCORE = wp.constant(1.0e30)
_NO_FLAGS = wp.constant(wp.uint64(0))


@wp.struct
class SplatView:
    """Target view parameters for one render (see :mod:`froxwarp.kernels.project` for the geometry)."""

    m0: wp.vec4  # reference homogeneous (u_ref, v_ref, 1, w) → target homogeneous pixel, rows 0..2
    m1: wp.vec4
    m2: wp.vec4
    width: wp.int32
    height: wp.int32
    ref_ax: wp.vec3  # world x·w = ref_ax · (u_ref, 1, w)  (= (u_ref − cx)/fx + x_ref·w)
    ref_ay: wp.vec3  # world y·w = ref_ay · (v_ref, 1, w)
    target_xy: wp.vec2  # target camera centre x, y (metres)
    target_z: wp.float32  # target camera centre z (metres; 0 in the array plane)
    half_cell: wp.float32  # s_lat / 2 (reference pixels)
    lateral_scale: wp.float32  # s_lat
    min_radius: wp.float32
    margin: wp.float32
    max_radius: wp.float32
    max_inv_depth: wp.float32  # 1 / near
    exact_camera: wp.int32  # capture camera the target coincides with, or −1
    exact_eps: wp.float32  # score (metres) at or below which one candidate is taken alone
    blend: wp.int32  # K, 1..4
    anchor: wp.int32  # 0: cell centre, 1: centroid (position of synthetic candidates)
    mode: wp.int32  # 0: one splat per froxel, 1: one splat per chosen ray
    color_scale_inv: wp.float32  # 1 / (stored value that means 1.0)
    inv_delta: wp.float32  # soft depth test: absolute inverse-depth tolerance (1/m)
    global_weights: wp.vec3  # (threshold, weight sum, nearest distance) of the target's K nearest cameras
    fallback_weight: wp.float32  # weight factor of rays used only where no weighted camera sees a froxel
    fixed_scale: wp.float32  # soft depth test: fixed-point scale of the weights
    filter_scale: wp.float32  # soft depth test: tent support in footprint half-sizes (2: linear interpolation)
    split_single: wp.int32  # 1: one-ray froxels are left to splat_single_ray_froxels


@wp.func
def ray_ref_point(
    q: wp.int32,
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    coef_u: wp.array(dtype=wp.vec3),
    coef_v: wp.array(dtype=wp.vec3),
) -> wp.vec3:
    """Scene point of a real ray in reference coordinates (u_ref, v_ref, w = 1/z)."""
    c = ray_camera[q]
    px = ray_pixel[q]
    w = wp.float32(1.0) / ray_depth[q]
    cu = coef_u[c]
    cv = coef_v[c]
    return wp.vec3(cu[0] * wp.float32(px[0]) + cu[1] + cu[2] * w, cv[0] * wp.float32(px[1]) + cv[1] + cv[2] * w, w)


@wp.func
def ray_rgb(ray_color: wp.array2d(dtype=Any), q: wp.int32, scale_inv: wp.float32) -> wp.vec3:
    return wp.vec3(
        wp.float32(ray_color[q, 0]) * scale_inv,
        wp.float32(ray_color[q, 1]) * scale_inv,
        wp.float32(ray_color[q, 2]) * scale_inv,
    )


@wp.func
def project_splat(view: SplatView, point: wp.vec3, half_u: wp.float32, half_v: wp.float32) -> vec5:
    """(u, v, r_u, r_v, 1/z) in the target of a point (u_ref, v_ref, w) whose footprint is
    ``± half_u, ± half_v`` reference pixels; r_u < 0 when culled (behind, nearer than the near plane)."""
    h = wp.vec4(point[0], point[1], 1.0, point[2])
    p2 = wp.dot(view.m2, h)
    if p2 <= wp.float32(0.0):
        return vec5(0.0, 0.0, -1.0, -1.0, 0.0)
    inv_p2 = wp.float32(1.0) / p2
    inv = point[2] * inv_p2
    if inv > view.max_inv_depth:
        return vec5(0.0, 0.0, -1.0, -1.0, 0.0)
    u = wp.dot(view.m0, h) * inv_p2
    v = wp.dot(view.m1, h) * inv_p2
    r = footprint(view.m0, view.m1, view.m2, u, v, inv_p2, half_u, half_v)
    ru = wp.min(wp.max(r[0], view.min_radius), view.max_radius)
    rv = wp.min(wp.max(r[1], view.min_radius), view.max_radius)
    return vec5(u, v, ru, rv, inv)


@wp.func
def draw_splat(
    view: SplatView,
    pass_index: wp.int32,
    sp: vec5,
    key_id_bits: wp.uint64,
    key_flags: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    zbuffer: wp.array2d(dtype=wp.uint64),
    accum: wp.array3d(dtype=wp.int64),
) -> wp.int32:
    """Pass 0: ``atomic_min`` over the footprint, and over its margin ring with the ring flag. Pass 1: add ``weight`` × tent ×
    colour (fixed point) wherever the splat lies within the depth tolerance of the front surface; the
    tent's support is twice the footprint, so neighbouring samples one footprint apart interpolate
    linearly and a sample on a pixel centre owns it. Returns 1 when the splat touched the image."""
    if sp[2] < wp.float32(0.0):
        return 0
    if pass_index == 0:
        return zbuffer_splat(zbuffer, sp[0], sp[1], sp[2], sp[3], view.margin, SPLAT_FLAG | key_flags | depth_bits(sp[4]) | key_id_bits)
    big_u = view.filter_scale * sp[2]
    big_v = view.filter_scale * sp[3]
    x0 = span_first(sp[0], big_u, view.width)
    x1 = span_last(sp[0], big_u, view.width)
    y0 = span_first(sp[1], big_v, view.height)
    y1 = span_last(sp[1], big_v, view.height)
    for y in range(y0, y1 + 1):
        wy = tent_weight(wp.float32(y), sp[1], big_v)
        if wy > wp.float32(0.0):
            for x in range(x0, x1 + 1):
                wx = tent_weight(wp.float32(x), sp[0], big_u)
                if wx > wp.float32(0.0):
                    front = zbuffer[y, x]
                    # own rays keep their pixels; fallback rays only blend where a fallback is in front
                    usable = (front & SPLAT_FLAG) != wp.uint64(0)
                    if (key_flags & FALLBACK_FLAG) != wp.uint64(0) and (front & FALLBACK_FLAG) == wp.uint64(0):
                        usable = False
                    if usable:
                        if sp[4] >= key_inverse_depth(front) - view.inv_delta:
                            wgt = weight * wy * wx * view.fixed_scale
                            wp.atomic_add(accum, y, x, 0, wp.int64(color[0] * wgt))
                            wp.atomic_add(accum, y, x, 1, wp.int64(color[1] * wgt))
                            wp.atomic_add(accum, y, x, 2, wp.int64(color[2] * wgt))
                            wp.atomic_add(accum, y, x, 3, wp.int64(wgt))
    return 1


@wp.func
def tie_limit(d: wp.float32) -> wp.float32:
    """Distances up to this count as equal to d (float32 rounding of the same geometric distance)."""
    return d * wp.float32(1.0001) + wp.float32(1.0e-7)


@wp.func
def ulr_threshold(camera_xy: wp.array(dtype=wp.vec2), sx: wp.float32, sy: wp.float32, k: wp.int32) -> wp.vec3:
    """(threshold = (K+1)-th nearest distance, Σ ULR weights of the K nearest, nearest distance) of all
    capture cameras to the array-plane point s."""
    d = vec5(_NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE)
    for c in range(camera_xy.shape[0]):
        cxy = camera_xy[c]
        dc = wp.sqrt((cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy))
        if dc < d[4]:
            j = int(4)
            while j > 0:
                if d[j - 1] > dc:
                    d[j] = d[j - 1]
                    j -= 1
                else:
                    break
            d[j] = dc
    thr = d[k]
    wsum = wp.float32(0.0)
    ties = wp.float32(0.0)
    for i in range(k):
        if d[i] < _NO_SCORE:
            wsum += wp.max(wp.float32(1.0) - d[i] / thr, wp.float32(0.0)) / wp.max(d[i], wp.float32(1.0e-30))
    for i in range(5):
        if d[i] <= tie_limit(d[0]):
            ties += wp.float32(1.0)
    if wsum <= wp.float32(0.0):
        wsum = -ties  # the K nearest tie with the threshold: equal weights on the nearest (see ulr_weight)
    return wp.vec3(thr, wsum, d[0])


@wp.func
def ulr_weight(d: wp.float32, g: wp.vec3, eps: wp.float32) -> wp.float32:
    """Normalised unstructured-lumigraph weight of a camera at distance d (see :func:`ulr_threshold`); a
    target on a camera's ray (nearest distance ≤ eps) weights that camera alone."""
    if g[2] <= eps:
        if d <= eps:
            return wp.float32(1.0)
        return wp.float32(0.0)
    if g[1] < wp.float32(0.0):  # the K nearest tie with the threshold: equal weights on the nearest
        if d <= tie_limit(g[2]):
            return wp.float32(-1.0) / g[1]
        return wp.float32(0.0)
    return wp.max(wp.float32(1.0) - d / g[0], wp.float32(0.0)) / d / g[1]


@wp.func
def sw_total(num_synth: wp.int32, real_weight: wp.float32) -> wp.float32:
    """Weight of a froxel's synthetic rays: what its real rays leave of the target's camera weights."""
    if num_synth == 0:
        return wp.float32(0.0)
    return wp.max(wp.float32(1.0) - real_weight, wp.float32(0.0))


@wp.kernel
def splat_froxels(
    view: SplatView,
    pass_index: wp.int32,
    froxel_begin: wp.int32,
    keys: wp.array(dtype=wp.uint64),
    offsets: wp.array(dtype=wp.int32),
    centroid_ref: wp.array(dtype=wp.vec3),
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    coef_u: wp.array(dtype=wp.vec3),
    coef_v: wp.array(dtype=wp.vec3),
    camera_xy: wp.array(dtype=wp.vec2),
    camera_order: wp.array(dtype=wp.int32),
    zbuffer: wp.array2d(dtype=wp.uint64),
    froxel_color: wp.array(dtype=wp.vec3),
    accum: wp.array3d(dtype=wp.int64),
):
    slot = wp.tid()
    # Warp 1.19 codegen: a wp.constant referenced in both arms of an if/else becomes a branch-merged value
    # that is undefined after an enclosing early return; bind the flags to locals before any branch.
    no_flags = _NO_FLAGS
    fallback_flag = FALLBACK_FLAG
    f = froxel_begin + slot
    begin = offsets[f]
    end = offsets[f + 1]

    # anchor: lateral cell centre (or centroid) at the centroid's inverse depth
    cen = centroid_ref[f]
    au = cen[0]
    av = cen[1]
    if view.anchor == 0:
        key = keys[f]
        au = wp.float32(wp.int32((key >> _I_SHIFT) & _IJ_MASK) - _IJ_BIAS) * view.lateral_scale
        av = wp.float32(wp.int32((key >> _J_SHIFT) & _IJ_MASK) - _IJ_BIAS) * view.lateral_scale
    aw = cen[2]

    # array-plane crossing s of the line froxel → target centre (x·w, y·w are linear in the ref coords)
    xw = view.ref_ax[0] * au + view.ref_ax[1] + view.ref_ax[2] * aw
    yw = view.ref_ay[0] * av + view.ref_ay[1] + view.ref_ay[2] * aw
    den = wp.max(wp.float32(1.0) - aw * view.target_z, wp.float32(1.0e-6))  # ≤ 0: behind, culled below
    sx = (view.target_xy[0] - xw * view.target_z) / den
    sy = (view.target_xy[1] - yw * view.target_z) / den
    anchor = wp.vec3(au, av, aw)
    g = view.global_weights
    if view.mode == 1 and view.target_z != wp.float32(0.0):
        g = ulr_threshold(camera_xy, sx, sy, view.blend)

    if end - begin == 1 and view.split_single != 0:
        return  # drawn by splat_single_ray_froxels

    # 1. candidates: the K best camera groups (5 scores kept: the 5th is the ULR threshold)
    score = vec5(_NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE, _NO_SCORE)
    gb = wp.vec4i(0, 0, 0, 0)
    ge = wp.vec4i(0, 0, 0, 0)
    num_candidates = int(0)
    num_real = int(0)
    synth = wp.vec3(0.0, 0.0, 0.0)
    num_synth = int(0)
    group_cam = int(-1)
    group_begin = begin
    for q in range(begin, end + 1):
        cam = int(-2)
        if q < end:
            cam = ray_camera[q]
            if cam < 0:
                synth += ray_rgb(ray_color, q, view.color_scale_inv)
                num_synth += 1
            elif cam == view.exact_camera and pass_index == 0:
                px = ray_pixel[q]
                if px[0] >= 0 and px[0] < view.width and px[1] >= 0 and px[1] < view.height:
                    wp.atomic_min(zbuffer, px[1], px[0], depth_bits(wp.float32(1.0) / ray_depth[q]) | wp.uint64(q))
        if cam != group_cam:
            if group_cam >= 0:  # close the group [group_begin, q)
                num_real += 1
                num_candidates += 1
                cxy = camera_xy[group_cam]
                d = (cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy)  # squared until ranked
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
                        gb[j] = group_begin
                        ge[j] = q
            group_cam = cam
            group_begin = q

    if num_synth > 0:
        # synthetic candidate: stands for the capture cameras without a kept real ray here
        d = wp.float32(0.0)
        if num_real > 0:
            d = wp.float32(_NO_SCORE)
            for n in range(camera_order.shape[0]):
                cc = camera_order[n]
                found = int(0)
                for q in range(begin, end):
                    if ray_camera[q] == cc:
                        found = 1
                if found == 0:
                    cxy = camera_xy[cc]
                    d = (cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy)
                    break
        num_candidates += 1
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
                gb[j] = -1
                ge[j] = -1

    if num_candidates == 0:
        return

    for i in range(5):
        if score[i] < _NO_SCORE:
            score[i] = wp.sqrt(score[i])

    # 2. weights (unstructured lumigraph)
    k = wp.min(view.blend, num_candidates)
    threshold = score[k]
    weights = wp.vec4(0.0, 0.0, 0.0, 0.0)
    total = wp.float32(0.0)
    if score[0] <= view.exact_eps:
        weights[0] = wp.float32(1.0)
        total = wp.float32(1.0)
    else:
        for i in range(k):
            wi = wp.max(wp.float32(1.0) - score[i] / threshold, wp.float32(0.0)) / score[i]
            weights[i] = wi
            total += wi
        if total <= wp.float32(0.0):  # every selected candidate ties with the threshold
            for i in range(k):
                if score[i] <= score[0]:
                    weights[i] = wp.float32(1.0)
                    total += wp.float32(1.0)

    # 3a. one splat per ray, weighted by the target's nearest capture cameras overall
    if view.mode == 1:
        real_weight = wp.float32(0.0)
        group_cam = int(-1)
        gw = wp.float32(0.0)
        for q in range(begin, end):
            cam = ray_camera[q]
            if cam >= 0:
                if cam != group_cam:
                    group_cam = cam
                    cxy = camera_xy[cam]
                    gw = ulr_weight(wp.sqrt((cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy)), g,
                                    view.exact_eps)
                    real_weight += gw
                if gw > wp.float32(0.0):
                    cu = coef_u[cam]
                    cv = coef_v[cam]
                    sp = project_splat(view, ray_ref_point(q, ray_depth, ray_camera, ray_pixel, coef_u, coef_v),
                                       wp.float32(0.5) * cu[0], wp.float32(0.5) * cv[0])
                    draw_splat(view, pass_index, sp, wp.uint64(q), no_flags,
                               ray_rgb(ray_color, q, view.color_scale_inv), gw, zbuffer, accum)
        if num_synth > 0:
            # the synthetic rays stand in for every weighted camera without a real ray here
            sw = sw_total(num_synth, real_weight)
            if sw > wp.float32(0.0):
                sp = project_splat(view, anchor, view.half_cell, view.half_cell)
                for q in range(begin, end):
                    if ray_camera[q] < 0:
                        draw_splat(view, pass_index, sp, wp.uint64(q), no_flags,
                                   ray_rgb(ray_color, q, view.color_scale_inv), sw, zbuffer, accum)
        # fallback layer: the froxel's own nearest cameras that carry no weight for this target, flagged so
        # that they only show where the weighted cameras leave a hole (disocclusions), with a small weight
        for i in range(k):
            wi = view.fallback_weight * weights[i] / total
            if wi > wp.float32(0.0):
                b = gb[i]
                if b < 0:
                    if sw_total(num_synth, real_weight) <= wp.float32(0.0):
                        sp = project_splat(view, anchor, view.half_cell, view.half_cell)
                        for q in range(begin, end):
                            if ray_camera[q] < 0:
                                draw_splat(view, pass_index, sp, wp.uint64(q), fallback_flag,
                                           ray_rgb(ray_color, q, view.color_scale_inv), wi, zbuffer, accum)
                else:
                    cam = ray_camera[b]
                    cxy = camera_xy[cam]
                    gw = ulr_weight(wp.sqrt((cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy)), g,
                                    view.exact_eps)
                    if gw <= wp.float32(0.0):
                        cu = coef_u[cam]
                        cv = coef_v[cam]
                        for q in range(b, ge[i]):
                            sp = project_splat(view, ray_ref_point(q, ray_depth, ray_camera, ray_pixel, coef_u,
                                                                   coef_v),
                                               wp.float32(0.5) * cu[0], wp.float32(0.5) * cv[0])
                            draw_splat(view, pass_index, sp, wp.uint64(q), fallback_flag,
                                       ray_rgb(ray_color, q, view.color_scale_inv), wi, zbuffer, accum)
        return

    # 3b. one splat per froxel: blended colour and position
    color = wp.vec3(0.0, 0.0, 0.0)
    point = wp.vec3(0.0, 0.0, 0.0)
    for i in range(k):
        wi = weights[i] / total
        if wi > wp.float32(0.0):
            b = gb[i]
            if b < 0:
                color += synth * (wi / wp.float32(num_synth))
                point += anchor * wi
            else:
                e = ge[i]
                c_sum = wp.vec3(0.0, 0.0, 0.0)
                p_sum = wp.vec3(0.0, 0.0, 0.0)
                for q in range(b, e):
                    c_sum += ray_rgb(ray_color, q, view.color_scale_inv)
                    p_sum += ray_ref_point(q, ray_depth, ray_camera, ray_pixel, coef_u, coef_v)
                scale = wi / wp.float32(e - b)
                color += c_sum * scale
                point += p_sum * scale
    sp = project_splat(view, point, view.half_cell, view.half_cell)
    if draw_splat(view, pass_index, sp, wp.uint64(slot), no_flags, color, wp.float32(1.0), zbuffer, accum) != 0:
        if pass_index == 0:
            froxel_color[slot] = color


@wp.kernel
def splat_single_ray_froxels(
    view: SplatView,
    pass_index: wp.int32,
    froxel_begin: wp.int32,
    offsets: wp.array(dtype=wp.int32),
    keys: wp.array(dtype=wp.uint64),
    centroid_ref: wp.array(dtype=wp.vec3),
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    coef_u: wp.array(dtype=wp.vec3),
    coef_v: wp.array(dtype=wp.vec3),
    camera_xy: wp.array(dtype=wp.vec2),
    zbuffer: wp.array2d(dtype=wp.uint64),
    froxel_color: wp.array(dtype=wp.vec3),
    accum: wp.array3d(dtype=wp.int64),
):
    """The froxels that hold exactly one ray (all froxels of a one-ray-per-froxel reduction): nothing to
    choose, so a lean kernel (a small frame per thread is what the CPU backend pays for) draws them with
    the same splats as :func:`splat_froxels`: a synthetic ray at the froxel's anchor with a cell
    footprint; a real ray at its scene point (froxel mode: cell footprint; ray mode: its pixel's, weighted
    by its camera's weight for the target, or as a fallback)."""
    slot = wp.tid()
    f = froxel_begin + slot
    q = offsets[f]
    if offsets[f + 1] - q != 1:
        return
    no_flags = _NO_FLAGS
    cam = ray_camera[q]
    color = ray_rgb(ray_color, q, view.color_scale_inv)
    if cam < 0:
        cen = centroid_ref[f]
        au = cen[0]
        av = cen[1]
        if view.anchor == 0:
            key = keys[f]
            au = wp.float32(wp.int32((key >> _I_SHIFT) & _IJ_MASK) - _IJ_BIAS) * view.lateral_scale
            av = wp.float32(wp.int32((key >> _J_SHIFT) & _IJ_MASK) - _IJ_BIAS) * view.lateral_scale
        sp = project_splat(view, wp.vec3(au, av, cen[2]), view.half_cell, view.half_cell)
        if view.mode == 1:
            draw_splat(view, pass_index, sp, wp.uint64(q), no_flags, color, wp.float32(1.0), zbuffer, accum)
            return
        if draw_splat(view, pass_index, sp, wp.uint64(slot), no_flags, color, wp.float32(1.0), zbuffer, accum) != 0:
            if pass_index == 0:
                froxel_color[slot] = color
        return
    if cam == view.exact_camera and pass_index == 0:
        px = ray_pixel[q]
        if px[0] >= 0 and px[0] < view.width and px[1] >= 0 and px[1] < view.height:
            wp.atomic_min(zbuffer, px[1], px[0], depth_bits(wp.float32(1.0) / ray_depth[q]) | wp.uint64(q))
    point = ray_ref_point(q, ray_depth, ray_camera, ray_pixel, coef_u, coef_v)
    if view.mode == 0:
        sp = project_splat(view, point, view.half_cell, view.half_cell)
        if draw_splat(view, pass_index, sp, wp.uint64(slot), no_flags, color, wp.float32(1.0), zbuffer, accum) != 0:
            if pass_index == 0:
                froxel_color[slot] = color
        return
    g = view.global_weights
    xw = view.ref_ax[0] * point[0] + view.ref_ax[1] + view.ref_ax[2] * point[2]
    yw = view.ref_ay[0] * point[1] + view.ref_ay[1] + view.ref_ay[2] * point[2]
    den = wp.max(wp.float32(1.0) - point[2] * view.target_z, wp.float32(1.0e-6))
    sx = (view.target_xy[0] - xw * view.target_z) / den
    sy = (view.target_xy[1] - yw * view.target_z) / den
    if view.target_z != wp.float32(0.0):
        g = ulr_threshold(camera_xy, sx, sy, view.blend)
    cxy = camera_xy[cam]
    gw = ulr_weight(wp.sqrt((cxy[0] - sx) * (cxy[0] - sx) + (cxy[1] - sy) * (cxy[1] - sy)), g, view.exact_eps)
    flags = no_flags
    if gw <= wp.float32(0.0):
        flags = FALLBACK_FLAG
        gw = view.fallback_weight
    cu = coef_u[cam]
    cv = coef_v[cam]
    sp = project_splat(view, point, wp.float32(0.5) * cu[0], wp.float32(0.5) * cv[0])
    draw_splat(view, pass_index, sp, wp.uint64(q), flags, color, gw, zbuffer, accum)


@wp.kernel
def resolve_froxels(
    zbuffer: wp.array2d(dtype=wp.uint64),
    froxel_color: wp.array(dtype=wp.vec3),
    ray_color: wp.array2d(dtype=Any),
    ray_depth: wp.array(dtype=wp.float32),
    color_scale_inv: wp.float32,
    mode: wp.int32,
    soft: wp.int32,
    accum: wp.array3d(dtype=wp.int64),
    out_color: wp.array2d(dtype=wp.vec3),
    out_depth: wp.array2d(dtype=wp.float32),
    out_mask: wp.array2d(dtype=wp.uint8),
):
    """Per pixel: empty → hole (colour 0, depth inf, mask 0); priority key → the own ray's colour and
    recorded depth; splat key → the soft blend (or the front froxel's / ray's colour) and the front's
    depth in the target."""
    y, x = wp.tid()
    key = zbuffer[y, x]
    if key == EMPTY:
        out_color[y, x] = wp.vec3(0.0, 0.0, 0.0)
        out_depth[y, x] = wp.float32(wp.inf)
        out_mask[y, x] = wp.uint8(0)
        return
    out_mask[y, x] = wp.uint8(1)
    if (key & SPLAT_FLAG) == wp.uint64(0):
        q = key_id(key)
        out_color[y, x] = ray_rgb(ray_color, q, color_scale_inv)
        out_depth[y, x] = ray_depth[q]
        return
    out_depth[y, x] = inverse_to_depth(key_inverse_depth(key))
    if soft != 0:
        wsum = accum[y, x, 3]
        if wsum > wp.int64(0):
            inv_w = wp.float32(1.0) / wp.float32(wsum)
            out_color[y, x] = wp.vec3(
                wp.float32(accum[y, x, 0]) * inv_w, wp.float32(accum[y, x, 1]) * inv_w, wp.float32(accum[y, x, 2]) * inv_w
            )
            return
    if mode == 1:
        out_color[y, x] = ray_rgb(ray_color, key_id(key), color_scale_inv)
    else:
        out_color[y, x] = froxel_color[key_id(key)]


@wp.kernel
def find_slice_range(keys: wp.array(dtype=wp.uint64), t_lo: wp.int64, t_hi: wp.int64, out: wp.array(dtype=wp.int32)):
    """Binary search of the sorted keys: out = [first froxel with t ≥ t_lo, first froxel with t > t_hi)."""
    n = keys.shape[0]
    shift = _T_SHIFT
    for which in range(2):
        bound = wp.uint64(t_lo) << shift
        if which == 1:
            bound = wp.uint64(t_hi + wp.int64(1)) << shift
        lo = int(0)
        hi = n
        while lo < hi:
            mid = (lo + hi) / 2
            if keys[mid] < bound:
                lo = mid + 1
            else:
                hi = mid
        out[which] = lo
