"""Lean kernels for the common cases of :mod:`froxwarp.kernels.splat`, bit for bit its images (the renderer uses
them where ``Renderer.fast_paths`` is on; ``tests/test_render_fast_paths.py`` compares both ways).

On the CPU backend a thread's cost is its instructions: every branch of a general kernel that a case never takes
still costs its tests, and a colour stored per froxel costs a write per froxel. These kernels keep only what
their case needs.
"""

from typing import Any

import warp as wp

from .project import SPLAT_FLAG, affine_splat_box, culled, blend_splat_fast, depth_bits, vec5, zbuffer_splat_fast
from .splat import FieldArrays, SplatBuffers, SplatView, draw_own_ray, froxel_anchor, project_splat, ray_ref_point, ray_rgb

wp.set_module_options({"enable_backward": False})


@wp.func
def cell_splat_of(view: SplatView, field: FieldArrays, f: wp.int32, q: wp.int32, own: wp.int32,
                  zbuffer: wp.array2d(dtype=wp.uint64), synthetic: wp.int32, affine: wp.int32) -> vec5:
    """The cell-footprint splat of one-ray froxel f (its ray q): a synthetic ray at the froxel's anchor, a real one at
    its scene point (with ``own``, also drawn to its own pixel when the target is its camera: the z-buffer pass).
    ``synthetic``, ``affine`` (literal constants of the calling kernel, folded away by the compiler): 1 where every
    froxel drawn holds a synthetic ray (its camera not read), and where the view is affine (no projective path)."""
    point = wp.vec3(0.0, 0.0, 0.0)
    if synthetic != 0:
        point = froxel_anchor(view, field, f)
    else:
        cam = field.ray_camera[q]
        if cam < 0:
            point = froxel_anchor(view, field, f)
        else:
            if cam == view.exact_camera and own != 0:
                draw_own_ray(view, field, q, zbuffer)
            point = ray_ref_point(field, q)
    if affine != 0:  # = project_splat of an affine view
        if point[2] > view.raster.max_inv_depth:
            return culled()
        return affine_splat_box(view.raster, view.m0, view.m1, wp.vec4(point[0], point[1], 1.0, point[2]), point[2],
                                view.half_cell, view.half_cell)
    return project_splat(view, point, view.half_cell, view.half_cell)


@wp.func
def zbuffer_one_ray(view: SplatView, field: FieldArrays, ray_color: wp.array(dtype=Any), f: wp.int32,
                    froxel_begin: wp.int32, ray_ids: wp.int32, buffers: SplatBuffers, synthetic: wp.int32,
                    affine: wp.int32):
    """Froxel f's cell splat into the z-buffer (:func:`zbuffer_one_ray_froxels`)."""
    q = field.offsets[f]
    sp = cell_splat_of(view, field, f, q, 1, buffers.zbuffer, synthetic, affine)
    if sp[2] < wp.float32(0.0):
        return
    slot = view.slot_base + f - froxel_begin
    splat_id = slot
    if ray_ids != 0:
        splat_id = q
    key = SPLAT_FLAG | depth_bits(sp[4]) | wp.uint64(splat_id)
    if zbuffer_splat_fast(buffers.zbuffer, buffers.zbuffer_flat, sp, view.raster.margin, key) != 0 and ray_ids == 0:
        buffers.froxel_color[slot] = ray_rgb(ray_color, q, view.color_scale_inv)


@wp.kernel
def zbuffer_one_ray_froxels(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    froxel_ids: wp.array(dtype=wp.int32),  # the field's froxels of one ray, ascending
    first: wp.int32,  # froxel_ids[first + tid · chunk + j], j < chunk, are this thread's froxels
    chunk: wp.int32,  # froxels per thread (CPU: a loop of fixed trip count in memory order; CUDA: 1)
    froxel_begin: wp.int32,  # the first froxel of the drawn range (render slot = froxel − froxel_begin)
    ray_ids: wp.int32,  # 1: key ids are ray indices and no froxel colour is stored (no multi-ray froxel drawn)
    buffers: SplatBuffers,
):
    """Froxel mode's z-buffer pass (pass 0) over one-ray froxels: :func:`~froxwarp.kernels.splat.splat_single_ray_froxels`
    with ``mode = 0``, ``pass_index = 0``. With ``ray_ids`` the key's id is the froxel's ray (its index grows with
    the render slot: the same ties) and the resolve reads the ray's colour (mode 1) instead of a stored one."""
    i = first + wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        zbuffer_one_ray(view, field, ray_color, froxel_ids[i], froxel_begin, ray_ids, buffers, 0, 0)
        i += 1


@wp.func
def blend_one_ray(view: SplatView, field: FieldArrays, ray_color: wp.array(dtype=Any), f: wp.int32,
                  buffers: SplatBuffers, synthetic: wp.int32, affine: wp.int32):
    """Froxel f's cell splat into the soft sums (:func:`blend_one_ray_froxels`)."""
    q = field.offsets[f]
    sp = cell_splat_of(view, field, f, q, 0, buffers.zbuffer, synthetic, affine)
    if sp[2] < wp.float32(0.0):
        return
    blend_splat_fast(view.raster, buffers.zbuffer, sp, SPLAT_FLAG, ray_rgb(ray_color, q, view.color_scale_inv),
                     wp.float32(1.0), buffers.accum, buffers.zbuffer_flat, buffers.accum_rows)


@wp.kernel
def blend_one_ray_froxels(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    froxel_ids: wp.array(dtype=wp.int32),  # one-ray froxels drawn as cell splats of weight 1 (see the host)
    first: wp.int32,  # froxel_ids[first + tid · chunk + j], j < chunk, are this thread's froxels
    chunk: wp.int32,  # froxels per thread (as zbuffer_one_ray_froxels)
    buffers: SplatBuffers,
):
    """The soft pass (pass 1) of the splats :func:`zbuffer_one_ray_froxels` drew: each adds its ray's colour with
    weight 1 on splat keys (:func:`~froxwarp.kernels.splat.splat_single_ray_froxels` with ``pass_index = 1`` for
    froxel mode, and for ray mode's synthetic one-ray froxels)."""
    i = first + wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        blend_one_ray(view, field, ray_color, froxel_ids[i], buffers, 0, 0)
        i += 1


@wp.kernel
def zbuffer_synthetic_froxels_affine(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    froxel_ids: wp.array(dtype=wp.int32),  # one-ray froxels of a synthetic ray (ray mode's list), ascending
    first: wp.int32,
    chunk: wp.int32,
    froxel_begin: wp.int32,
    ray_ids: wp.int32,
    buffers: SplatBuffers,
):
    """:func:`zbuffer_one_ray_froxels` of froxels of a synthetic ray for an affine view (``view.affine``): the same
    splats, compiled without the ray's camera, own rays and the projective path."""
    i = first + wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        zbuffer_one_ray(view, field, ray_color, froxel_ids[i], froxel_begin, ray_ids, buffers, 1, 1)
        i += 1


@wp.kernel
def blend_synthetic_froxels_affine(
    view: SplatView,
    field: FieldArrays,
    ray_color: wp.array(dtype=Any),
    froxel_ids: wp.array(dtype=wp.int32),
    first: wp.int32,
    chunk: wp.int32,
    buffers: SplatBuffers,
):
    """:func:`blend_one_ray_froxels` of froxels of a synthetic ray for an affine view (as
    :func:`zbuffer_synthetic_froxels_affine`)."""
    i = first + wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        blend_one_ray(view, field, ray_color, froxel_ids[i], buffers, 1, 1)
        i += 1
