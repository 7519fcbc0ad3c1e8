"""Lean kernels for the common cases of :mod:`froxwarp.kernels.splat`, bit for bit its images (the renderer uses
them where ``Renderer.fast_paths`` is on; ``tests/test_render_fast_paths.py`` compares both ways).

On the CPU backend a thread's cost is its instructions: every branch of a general kernel that a case never takes
still costs its tests, and a colour stored per froxel costs a write per froxel. These kernels keep only what
their case needs.
"""

from typing import Any

import warp as wp

from .project import SPLAT_FLAG, affine_splat_box, culled, blend_splat_fast, depth_bits, vec5, zbuffer_splat_fast
from .splat_pieces import (FieldArrays, SplatBuffers, SplatView, draw_own_ray, froxel_anchor, project_splat, ray_ref_point,
                           ray_rgb)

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
    """Froxel f's cell splat into the z-buffer (the pass-0 kernels of :func:`one_ray_kernel`)."""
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


@wp.func
def blend_one_ray(view: SplatView, field: FieldArrays, ray_color: wp.array(dtype=Any), f: wp.int32,
                  buffers: SplatBuffers, synthetic: wp.int32, affine: wp.int32):
    """Froxel f's cell splat into the soft sums (the pass-1 kernels of :func:`one_ray_kernel`)."""
    q = field.offsets[f]
    sp = cell_splat_of(view, field, f, q, 0, buffers.zbuffer, synthetic, affine)
    if sp[2] < wp.float32(0.0):
        return
    blend_splat_fast(view.raster, buffers.zbuffer, sp, SPLAT_FLAG, ray_rgb(ray_color, q, view.color_scale_inv),
                     wp.float32(1.0), buffers.accum, buffers.zbuffer_flat, buffers.accum_rows)


def one_ray_kernel(pass_index: int, synthetic: int, affine: int):
    """The lean kernel of one-ray froxels drawn as cell splats of weight 1, specialised at compile time: ``pass_index``
    0 (the z-buffer, :func:`zbuffer_one_ray`) or 1 (the soft sums, :func:`blend_one_ray`); ``synthetic`` 1 where
    every froxel drawn holds a synthetic ray and ``affine`` 1 where the view is affine (ray mode's synthetic one-ray
    froxels for targets in the array plane: compiled without the ray's camera, own rays and the projective path).
    One key per variant (``ONE_RAY_KERNELS`` holds the variants the renderer launches)."""

    @wp.kernel(name=f"one_ray_froxels_p{pass_index}_s{synthetic}_a{affine}")
    def kernel(
        view: SplatView,
        field: FieldArrays,
        ray_color: wp.array(dtype=Any),
        froxel_ids: wp.array(dtype=wp.int32),  # the field's one-ray froxels drawn (ascending)
        first: wp.int32,  # froxel_ids[first + tid · chunk + j], j < chunk, are this thread's froxels
        chunk: wp.int32,  # froxels per thread (CPU: a loop of fixed trip count in memory order; CUDA: 1)
        froxel_begin: wp.int32,  # the first froxel of the drawn range (render slot = froxel − froxel_begin; pass 0)
        ray_ids: wp.int32,  # pass 0: 1 where key ids are ray indices and no froxel colour is stored
        buffers: SplatBuffers,
    ):
        """Froxel mode's passes over one-ray froxels (:func:`~froxwarp.kernels.splat.splat_single_ray_froxels` with
        ``mode = 0``), and ray mode's over its synthetic ones. With ``ray_ids`` the key's id is the froxel's ray (its
        index grows with the render slot: the same ties) and the resolve reads the ray's colour instead of a stored
        one."""
        i = first + wp.tid() * chunk
        stop = i + chunk
        while i < stop:
            if wp.static(pass_index == 0):
                zbuffer_one_ray(view, field, ray_color, froxel_ids[i], froxel_begin, ray_ids, buffers,
                                wp.static(synthetic), wp.static(affine))
            else:
                blend_one_ray(view, field, ray_color, froxel_ids[i], buffers, wp.static(synthetic), wp.static(affine))
            i += 1

    return kernel


#: (pass, synthetic, affine) → kernel: every one-ray froxel in froxel mode (any view), ray mode's synthetic ones
#: (an affine view: the synthetic-affine variants; otherwise the general one-ray variants).
ONE_RAY_KERNELS = {(p, syn, aff): one_ray_kernel(p, syn, aff) for p in (0, 1) for syn, aff in ((0, 0), (1, 1))}
