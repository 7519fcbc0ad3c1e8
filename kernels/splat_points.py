"""``mode="points"``: the fastest preview. Every froxel is one point (its ray centroid, its rays' mean colour)
drawn to ONE target pixel, the nearest one, under a hard z-buffer; the resolve fills one-pixel cracks.

Host side: :meth:`froxwarp.rendering.Renderer.render` with ``mode="points"``.

* :func:`zbuffer_points_kernel`: one thread per ``chunk`` froxels in memory order (a whole run of them on the CPU, one
  on CUDA), a ``while`` loop and one branch per froxel (the ``affine`` variant for targets in the array plane): project the centroid ``(u_ref, v_ref, 1, w)`` with the
  render's 3×4 matrix, take the pixel ``(floor(u + ½), floor(v + ½))`` and ``atomic_min`` the packed key
  ``SPLAT_FLAG | depth bits of 1/z_target | froxel id`` (:mod:`froxwarp.kernels.project`: nearer wins, ties to the
  lower froxel) into the flat z-buffer. Points behind the target or nearer than its near plane are not drawn.
* :func:`resolve_points`: per pixel, its key's froxel colour and planar depth (mask 1), no branch; then
  :func:`fill_points`: an empty pixel takes the front-most key among its set 3 × 3 neighbours (mask 2; read from
  the z-buffer, so a fill never feeds another) when ``fill`` is on, else it is a hole (colour 0, depth inf,
  mask 0). Two passes: the branch for the rare empty pixel cost the one-pass resolve more than the second
  pass's read of the z-buffer.
* :func:`point_colors`: the per-froxel mean colour on 0–1 (once per field).
"""

from typing import Any

import warp as wp

from .project import EMPTY, SPLAT_FLAG, depth_bits, key_id, key_inverse_depth

wp.set_module_options({"enable_backward": False})


@wp.kernel
def point_colors(
    offsets: wp.array(dtype=wp.int32),  # CSR: froxel f's rays are [offsets[f], offsets[f + 1])
    ray_color: wp.array(dtype=Any),  # one 3-vector per ray (froxwarp.rendering.color_rows)
    scale_inv: wp.float32,  # 1 / (stored value that means 1.0)
    out: wp.array(dtype=wp.vec3),  # per froxel: mean colour of its rays on 0–1
):
    """The mean colour of each froxel's rays (the colour its point shows)."""
    f = wp.tid()
    q = offsets[f]
    end = offsets[f + 1]
    s = wp.vec3(0.0, 0.0, 0.0)
    while q < end:
        c = ray_color[q]
        s += wp.vec3(wp.float32(c[0]), wp.float32(c[1]), wp.float32(c[2]))
        q += 1
    out[f] = s * (scale_inv / wp.float32(end - offsets[f]))


def zbuffer_points_kernel(affine: int):
    """The points z-buffer kernel, specialised at compile time: ``affine`` 0 for any target, 1 for a target whose third
    row is ``(0, 0, 1, 0)`` (in the array plane, facing +z; every capture camera): ``p2 = 1``, so no division, and the
    pixel test as one ``min`` (the values are finite there), bit for bit the general kernel's pixels."""

    @wp.kernel(name=f"zbuffer_points_affine{affine}")
    def kernel(
        centroid: wp.array(dtype=wp.vec3),  # per froxel: (u_ref, v_ref, w = 1/z) in the reference camera
        m0: wp.vec4,  # reference homogeneous (u_ref, v_ref, 1, w) → target homogeneous pixel, rows 0..2
        m1: wp.vec4,
        m2: wp.vec4,  # (not read by the affine kernel)
        width: wp.int32,  # target pixels
        height: wp.int32,
        max_inv_depth: wp.float32,  # 1 / near plane (1/m)
        first: wp.int32,  # thread t draws the froxels [first + t · chunk, first + (t + 1) · chunk)
        chunk: wp.int32,
        zbuffer: wp.array(dtype=wp.uint64),  # flat: pixel y · width + x
    ):
        """Each froxel of the thread's chunk to its nearest target pixel, nearest froxel first (module docstring; a
        loop bound of ``min(…, end)`` measured slower than this fixed trip count, one froxel per thread 1.4× slower)."""
        flag = SPLAT_FLAG
        w_max = wp.float32(width)
        h_max = wp.float32(height)
        x_max = wp.float32(width - 1)
        y_max = wp.float32(height - 1)
        f = first + wp.tid() * chunk
        stop = f + chunk
        while f < stop:
            p = centroid[f]
            h = wp.vec4(p[0], p[1], 1.0, p[2])
            if wp.static(affine != 0):
                x = wp.floor(wp.dot(m0, h) + wp.float32(0.5))
                y = wp.floor(wp.dot(m1, h) + wp.float32(0.5))
                if wp.min(wp.min(x, x_max - x), wp.min(y, y_max - y)) >= wp.float32(0.0) and p[2] <= max_inv_depth:
                    wp.atomic_min(zbuffer, wp.int32(y) * width + wp.int32(x), flag | depth_bits(p[2]) | wp.uint64(f))
            else:
                p2 = wp.dot(m2, h)
                inv_p2 = wp.float32(1.0) / p2
                inv = p[2] * inv_p2
                x = wp.floor(wp.dot(m0, h) * inv_p2 + wp.float32(0.5))
                y = wp.floor(wp.dot(m1, h) * inv_p2 + wp.float32(0.5))
                # (comparisons: false for a NaN of a point on the target's plane)
                if p2 > wp.float32(0.0) and inv <= max_inv_depth and x >= wp.float32(0.0) and x < w_max and y >= wp.float32(0.0) and y < h_max:
                    wp.atomic_min(zbuffer, wp.int32(y) * width + wp.int32(x), flag | depth_bits(inv) | wp.uint64(f))
            f += 1

    return kernel


#: affine (0, 1) → the points z-buffer kernel.
ZBUFFER_POINTS = {affine: zbuffer_points_kernel(affine) for affine in (0, 1)}


@wp.func
def point_rgb(point_color: wp.array(dtype=Any), key: wp.uint64, scale_inv: wp.float32) -> wp.vec3:
    """The colour on 0–1 of the froxel a key names (``point_color``: one 3-vector per froxel, times ``scale_inv``)."""
    c = point_color[key_id(key)]
    return wp.vec3(wp.float32(c[0]) * scale_inv, wp.float32(c[1]) * scale_inv, wp.float32(c[2]) * scale_inv)


@wp.func
def front_neighbour(zbuffer: wp.array(dtype=wp.uint64), i: wp.int32, width: wp.int32, height: wp.int32) -> wp.uint64:
    """The smallest (front-most) key of pixel ``i``'s 3 × 3 neighbourhood (EMPTY when none is set)."""
    y = i / width
    x = i - y * width
    y1 = wp.min(y + 1, height - 1)
    x0 = wp.max(x - 1, 0)
    x1 = wp.min(x + 1, width - 1)
    best = EMPTY
    yy = wp.max(y - 1, 0)
    while yy <= y1:
        xx = x0
        while xx <= x1:
            best = wp.min(best, zbuffer[yy * width + xx])
            xx += 1
        yy += 1
    return best


@wp.kernel
def resolve_points(
    zbuffer: wp.array(dtype=wp.uint64),  # flat
    point_color: wp.array(dtype=Any),  # per froxel: its colour as a 3-vector, times ``scale_inv`` on 0–1
    scale_inv: wp.float32,
    chunk: wp.int32,  # pixels per thread (the image holds a whole number of chunks)
    color: wp.array(dtype=wp.vec3),  # flat outputs
    depth: wp.array(dtype=wp.float32),  # planar metres, inf where nothing
    mask: wp.array(dtype=wp.uint8),  # 0 hole, 1 drawn, 2 filled
):
    """The z-buffer of :func:`zbuffer_points` → colour, planar depth and mask 1 at every pixel, without a branch
    (an empty pixel gets a wrong colour here: :func:`fill_points` rewrites it)."""
    i = wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        key = zbuffer[i]
        color[i] = point_rgb(point_color, key, scale_inv)  # EMPTY's id is −1: the last froxel's colour (an index wraps)
        depth[i] = wp.float32(1.0) / key_inverse_depth(key)  # 1/0 = inf: EMPTY and the background
        mask[i] = wp.uint8(1)
        i += 1


@wp.kernel
def fill_points(
    zbuffer: wp.array(dtype=wp.uint64),  # flat
    point_color: wp.array(dtype=Any),  # as resolve_points
    scale_inv: wp.float32,
    width: wp.int32,
    height: wp.int32,
    chunk: wp.int32,  # pixels per thread (the image holds a whole number of chunks)
    fill: wp.int32,  # 1: an empty pixel takes its front-most set neighbour (mask 2), 0: it stays a hole
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=wp.float32),
    mask: wp.array(dtype=wp.uint8),
):
    """After :func:`resolve_points`: every empty pixel becomes a hole (colour 0, depth inf, mask 0) or, with
    ``fill``, shows the front-most key of its 3 × 3 neighbourhood (read from the z-buffer: a fill never feeds
    another)."""
    empty = EMPTY
    i = wp.tid() * chunk
    stop = i + chunk
    while i < stop:
        if zbuffer[i] == empty:
            key = empty
            if fill != 0:
                key = front_neighbour(zbuffer, i, width, height)
            if key == empty:
                color[i] = wp.vec3(0.0, 0.0, 0.0)
                mask[i] = wp.uint8(0)
            else:
                color[i] = point_rgb(point_color, key, scale_inv)
                depth[i] = wp.float32(1.0) / key_inverse_depth(key)
                mask[i] = wp.uint8(2)
        i += 1
