"""The splat kernel family's shared per-splat pieces (the kernels: :mod:`froxwarp.kernels.splat`, ``splat_fast``,
``splat_groups``; below them the raster pieces of :mod:`froxwarp.kernels.project`): the structs a render hands every
kernel, a ray's scene point and colour, a froxel's anchor, a splat's projection and footprint, the z-buffer / soft
pass draw of one splat, of a froxel, of a camera group's rays, of the synthetic rays and of an own ray, the ULR weights
of the candidates and of the target's cameras, and ray mode's fallback layer."""

from typing import Any

import warp as wp

from .keys import key_lateral_cell
from .project import (
    FALLBACK_FLAG,
    SPLAT_FLAG,
    Raster,
    affine_splat_box,
    blend_splat,
    culled,
    depth_bits,
    splat_box,
    vec4l,
    vec5,
    zbuffer_splat,
)
from .ulr import distance_squared, ulr_weight

wp.set_module_options({"enable_backward": False})

NO_SCORE = wp.constant(1.0e30)
NO_FLAGS = wp.constant(wp.uint64(0))


@wp.struct
class SplatView:
    """Target view parameters for one render (see :mod:`froxwarp.kernels.project` for the geometry)."""

    m0: wp.vec4  # reference homogeneous (u_ref, v_ref, 1, w) → target homogeneous pixel, rows 0..2
    m1: wp.vec4
    m2: wp.vec4
    affine: wp.int32  # 1: m2 = (0, 0, 1, 0) exactly (target in the array plane, facing +z): p2 = 1, no division
    raster: Raster  # target size, footprint limits, soft depth test
    ref_ax: wp.vec3  # world x·w = ref_ax · (u_ref, 1, w)  (= (u_ref − cx)/fx + x_ref·w)
    ref_ay: wp.vec3  # world y·w = ref_ay · (v_ref, 1, w)
    target_xy: wp.vec2  # target camera centre x, y (metres)
    target_z: wp.float32  # target camera centre z (metres; 0 in the array plane)
    half_cell: wp.float32  # s_lat / 2 (reference pixels)
    lateral_scale: wp.float32  # s_lat
    exact_camera: wp.int32  # capture camera the target coincides with, or −1
    exact_eps: wp.float32  # score (metres) at or below which one candidate is taken alone
    blend: wp.int32  # K, 1..4
    anchor: wp.int32  # 0: cell centre, 1: centroid (position of synthetic candidates)
    mode: wp.int32  # 0: one splat per froxel, 1: one splat per chosen ray
    color_scale_inv: wp.float32  # 1 / (stored value that means 1.0)
    global_ulr: wp.array(dtype=wp.vec3)  # [0]: kernels.ulr.global_weights of the target (threshold, Σ, nearest)
    fallback_weight: wp.float32  # weight factor of rays used only where no weighted camera sees a froxel
    slot_base: wp.int32  # froxel-mode splat id of this launch's first froxel (renders of several froxel ranges)


@wp.struct
class FieldArrays:
    """The froxel field's arrays the splat kernels read (ray colours apart: their dtype varies), with the
    per-capture-camera constants."""

    keys: wp.array(dtype=wp.uint64)  # sorted froxel keys
    offsets: wp.array(dtype=wp.int32)  # CSR: froxel f's rays are [offsets[f], offsets[f + 1])
    centroid_ref: wp.array(dtype=wp.vec3)  # per froxel: ray centroid (u_ref, v_ref, w)
    ray_depth: wp.array(dtype=wp.float32)  # per ray: planar depth in its capture camera
    ray_camera: wp.array(dtype=wp.int32)  # per ray: capture camera (−1: synthetic)
    ray_pixel: wp.array(dtype=wp.vec2i)  # per ray: capture pixel (u, v)
    coef_u: wp.array(dtype=wp.vec3)  # per camera: u_ref = coef_u · (u, 1, w)
    coef_v: wp.array(dtype=wp.vec3)  # per camera: v_ref = coef_v · (v, 1, w)
    camera_xy: wp.array(dtype=wp.vec2)  # per camera: centre x, y (metres)


@wp.struct
class SplatBuffers:
    """A render's scratch: the packed z-buffer, the colour each froxel drew (froxel mode) and the soft
    depth test's accumulator (Σ weight × colour, Σ weight in int64 fixed point)."""

    zbuffer: wp.array2d(dtype=wp.uint64)
    froxel_color: wp.array(dtype=wp.vec3)
    accum: wp.array3d(dtype=wp.int64)
    zbuffer_flat: wp.array(dtype=wp.uint64)  # the same z-buffer, pixel y · W + x (the lean kernels' one index)
    accum_rows: wp.array(dtype=vec4l)  # the same sums, one 4-vector per pixel


@wp.func
def ray_ref_point(field: FieldArrays, q: wp.int32) -> wp.vec3:
    """Scene point of a real ray in reference coordinates (u_ref, v_ref, w = 1/z)."""
    c = field.ray_camera[q]
    px = field.ray_pixel[q]
    w = wp.float32(1.0) / field.ray_depth[q]
    cu = field.coef_u[c]
    cv = field.coef_v[c]
    return wp.vec3(cu[0] * wp.float32(px[0]) + cu[1] + cu[2] * w, cv[0] * wp.float32(px[1]) + cv[1] + cv[2] * w, w)


@wp.func
def ray_rgb(ray_color: wp.array(dtype=Any), q: wp.int32, scale_inv: wp.float32) -> wp.vec3:
    """Ray q's colour on 0–1; ``ray_color``: the field's (rays, 3) colours viewed as one 3-vector per ray (one
    index instead of three: :func:`froxwarp.rendering.color_rows`)."""
    c = ray_color[q]
    return wp.vec3(wp.float32(c[0]) * scale_inv, wp.float32(c[1]) * scale_inv, wp.float32(c[2]) * scale_inv)


@wp.func
def froxel_anchor(view: SplatView, field: FieldArrays, f: wp.int32) -> wp.vec3:
    """Position of froxel f's synthetic rays: its lateral cell centre (or its centroid) at the centroid's
    inverse depth."""
    cen = field.centroid_ref[f]
    au = cen[0]
    av = cen[1]
    if view.anchor == 0:
        key = field.keys[f]
        cell = key_lateral_cell(key)
        au = wp.float32(cell[0]) * view.lateral_scale
        av = wp.float32(cell[1]) * view.lateral_scale
    return wp.vec3(au, av, cen[2])


@wp.func
def array_plane_crossing(view: SplatView, point: wp.vec3) -> wp.vec2:
    """The point s where the line from ``point`` (reference coordinates) through the target camera centre
    crosses the array plane z = 0 (x·w, y·w are linear in the reference coordinates)."""
    xw = view.ref_ax[0] * point[0] + view.ref_ax[1] + view.ref_ax[2] * point[2]
    yw = view.ref_ay[0] * point[1] + view.ref_ay[1] + view.ref_ay[2] * point[2]
    den = wp.max(wp.float32(1.0) - point[2] * view.target_z, wp.float32(1.0e-6))  # ≤ 0: behind, culled later
    return wp.vec2((view.target_xy[0] - xw * view.target_z) / den, (view.target_xy[1] - yw * view.target_z) / den)


@wp.func
def project_splat(view: SplatView, point: wp.vec3, half_u: wp.float32, half_v: wp.float32) -> vec5:
    """(u, v, r_u, r_v, 1/z) in the target of a point (u_ref, v_ref, w) whose footprint is
    ``± half_u, ± half_v`` reference pixels; r_u < 0 when culled (behind, nearer than the near plane)."""
    h = wp.vec4(point[0], point[1], 1.0, point[2])
    if view.affine != 0:  # p2 = 1 exactly: no division (targets in the array plane facing +z, original views)
        if point[2] > view.raster.max_inv_depth:
            return culled()
        return affine_splat_box(view.raster, view.m0, view.m1, h, point[2], half_u, half_v)
    p2 = wp.dot(view.m2, h)
    if p2 <= wp.float32(0.0):
        return culled()
    inv_p2 = wp.float32(1.0) / p2
    inv = point[2] * inv_p2
    if inv > view.raster.max_inv_depth:
        return culled()
    return splat_box(view.raster, view.m0, view.m1, view.m2, h, inv_p2, inv, half_u, half_v)


@wp.func
def cell_splat(view: SplatView, point: wp.vec3) -> vec5:
    """The splat of a froxel-sized sample at ``point``: footprint = the lateral cell."""
    return project_splat(view, point, view.half_cell, view.half_cell)


@wp.func
def pixel_splat(view: SplatView, field: FieldArrays, cam: wp.int32, point: wp.vec3) -> vec5:
    """The splat of a ray of capture camera ``cam`` at ``point``: footprint = its capture pixel."""
    cu = field.coef_u[cam]
    cv = field.coef_v[cam]
    return project_splat(view, point, wp.float32(0.5) * cu[0], wp.float32(0.5) * cv[0])


@wp.func
def draw_splat(
    view: SplatView,
    pass_index: wp.int32,
    sp: vec5,
    key_id_bits: wp.uint64,
    key_flags: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    buffers: SplatBuffers,
) -> wp.int32:
    """Pass 0: ``atomic_min`` over the footprint, and over its margin ring with the ring flag. Pass 1: the
    soft depth test (:func:`froxwarp.kernels.project.blend_splat`) on splat keys only — own rays keep their
    pixels — and for a fallback only where a fallback is in front. Returns 1 when the splat touched the
    image."""
    splat_flag = SPLAT_FLAG  # bound before the branches (see splat_froxels)
    fallback_flag = FALLBACK_FLAG
    if sp[2] < wp.float32(0.0):
        return 0
    if pass_index == 0:
        key = splat_flag | key_flags | depth_bits(sp[4]) | key_id_bits
        return zbuffer_splat(buffers.zbuffer, sp, view.raster.margin, key)
    need = splat_flag | (key_flags & fallback_flag)
    blend_splat(view.raster, buffers.zbuffer, sp, need, color, weight, buffers.accum)
    return 1


@wp.func
def draw_froxel(
    view: SplatView,
    pass_index: wp.int32,
    slot: wp.int32,
    sp: vec5,
    color: wp.vec3,
    buffers: SplatBuffers,
):
    """Froxel mode: the froxel's one splat (id = its slot in the render, weight 1); pass 0 records its colour."""
    render_slot = view.slot_base + slot
    if draw_splat(view, pass_index, sp, wp.uint64(render_slot), wp.uint64(0), color, wp.float32(1.0), buffers) != 0:
        if pass_index == 0:
            buffers.froxel_color[render_slot] = color


@wp.func
def draw_synthetic_rays(
    view: SplatView,
    pass_index: wp.int32,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    sp: vec5,
    key_flags: wp.uint64,
    weight: wp.float32,
    buffers: SplatBuffers,
):
    """Ray mode: every synthetic ray of [begin, end) with its own colour at the shared splat ``sp``."""
    for q in range(begin, end):
        if field.ray_camera[q] < 0:
            draw_splat(view, pass_index, sp, wp.uint64(q), key_flags, ray_rgb(ray_color, q, view.color_scale_inv),
                       weight, buffers)


@wp.func(inline=True)
def draw_ray_run(
    view: SplatView,
    pass_index: wp.int32,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    cam: wp.int32,
    begin: wp.int32,
    end: wp.int32,
    key_flags: wp.uint64,
    weight: wp.float32,
    buffers: SplatBuffers,
):
    """Ray mode: the rays ``[begin, end)`` of capture camera ``cam`` (one group of a froxel), each its own splat at its
    scene point with its capture pixel's footprint, its colour and ``weight``."""
    q = begin
    while q < end:  # a while loop: Warp's range() costs several cycles per step on the CPU
        draw_splat(view, pass_index, pixel_splat(view, field, cam, ray_ref_point(field, q)), wp.uint64(q), key_flags,
                   ray_rgb(ray_color, q, view.color_scale_inv), weight, buffers)
        q += 1


@wp.func
def draw_own_ray(view: SplatView, field: FieldArrays, q: wp.int32, zbuffer: wp.array2d(dtype=wp.uint64)):
    """The target is ray q's capture camera: its recorded pixel with the priority key (no splat flag)."""
    px = field.ray_pixel[q]
    if px[0] >= 0 and px[0] < view.raster.width and px[1] >= 0 and px[1] < view.raster.height:
        wp.atomic_min(zbuffer, px[1], px[0], depth_bits(wp.float32(1.0) / field.ray_depth[q]) | wp.uint64(q))


@wp.func
def camera_weight(view: SplatView, field: FieldArrays, cam: wp.int32, s: wp.vec2, g: wp.vec3) -> wp.float32:
    """:func:`ulr_weight` of capture camera ``cam`` for the target ray through the array-plane point s."""
    return ulr_weight(wp.sqrt(distance_squared(field.camera_xy[cam], s)), g, view.exact_eps)


@wp.func
def sw_total(num_synth: wp.int32, real_weight: wp.float32) -> wp.float32:
    """Weight of a froxel's synthetic rays: what its real rays leave of the target's camera weights."""
    if num_synth == 0:
        return wp.float32(0.0)
    return wp.max(wp.float32(1.0) - real_weight, wp.float32(0.0))


@wp.func
def candidate_weights(view: SplatView, squared: vec5, k: wp.int32):
    """Unstructured-lumigraph weights of the ``k`` best candidates (``squared``: the 5 best squared scores, ascending,
    ``NO_SCORE`` where none) and their sum: ``w_i = max(0, 1 − d_i / d_k) / d_i``; a score ≤ ``exact_eps`` takes the
    first candidate alone; if every one ties with the threshold, the tied ones equally."""
    score = squared
    for i in range(5):
        if score[i] < wp.float32(NO_SCORE):
            score[i] = wp.sqrt(score[i])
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
    return weights, total


@wp.func
def blend_candidates(
    view: SplatView, field: FieldArrays, ray_color: wp.array(dtype=Any), weights: wp.vec4, total: wp.float32,
    k: wp.int32, gb: wp.vec4i, ge: wp.vec4i, synth: wp.vec3, num_synth: wp.int32, anchor: wp.vec3,
):
    """Froxel mode: the weighted mean colour and scene point of the chosen candidates (real groups: rays
    ``[gb[i], ge[i])``; ``gb[i] < 0``: the synthetic rays, colour sum ``synth``, at ``anchor``)."""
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
                q = b
                while q < e:  # a while loop: Warp's range() costs several cycles per step on the CPU
                    c_sum += ray_rgb(ray_color, q, view.color_scale_inv)
                    p_sum += ray_ref_point(field, q)
                    q += 1
                scale = wi / wp.float32(e - b)
                color += c_sum * scale
                point += p_sum * scale
    return color, point


@wp.func(inline=True)
def draw_fallback_layer(
    view: SplatView,
    pass_index: wp.int32,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    weights: wp.vec4,
    total: wp.float32,
    k: wp.int32,
    gb: wp.vec4i,
    ge: wp.vec4i,
    s: wp.vec2,
    g: wp.vec3,
    begin: wp.int32,
    end: wp.int32,
    anchor: wp.vec3,
    num_synth: wp.int32,
    real_weight: wp.float32,
    synthetic: wp.int32,
    buffers: SplatBuffers,
):
    """Ray mode's fallback layer: the froxel's own ``k`` best candidates that carry no weight for this target, flagged
    so that they only show where the weighted cameras leave a hole (disocclusions), with a small weight. ``synthetic``
    (a literal of the caller, folded by the compiler): 0 where no candidate is the synthetic one (``gb[i] ≥ 0``)."""
    fallback_flag = FALLBACK_FLAG  # bound before the branches (see splat_froxels)
    for i in range(k):
        wi = view.fallback_weight * weights[i] / total
        if wi > wp.float32(0.0):
            b = gb[i]
            if synthetic != 0 and b < 0:
                if sw_total(num_synth, real_weight) <= wp.float32(0.0):
                    draw_synthetic_rays(view, pass_index, field, ray_color, begin, end, cell_splat(view, anchor),
                                        fallback_flag, wi, buffers)
            else:
                cam = field.ray_camera[b]
                if camera_weight(view, field, cam, s, g) <= wp.float32(0.0):
                    draw_ray_run(view, pass_index, field, ray_color, cam, b, ge[i], fallback_flag, wi, buffers)
