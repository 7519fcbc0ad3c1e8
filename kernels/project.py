"""Projection, splat footprints and the packed z-buffer key shared by the froxel renderer and DIBR.

Points are homogeneous 4-vectors ``h = (u, v, 1, w)`` of a *source* pinhole (the reference camera for
froxels, a capture camera for DIBR): pixel ``(u, v)`` at inverse planar depth ``w = 1/z`` (``w = 0`` is a
point at infinity, a direction). A 3×4 matrix with rows ``m0, m1, m2`` maps ``h`` linearly to the target's
homogeneous pixel ``p = (m0·h, m1·h, m2·h)``; ``p2 = w · z_target``, so

    u_t = p0 / p2,   v_t = p1 / p2,   1 / z_target = w / p2

— finite for background points (w = 0), never an ``inf`` in the arithmetic.

Z-buffer key (uint64, smaller wins with ``atomic_min``; deterministic and exact)::

    bit  63      0 = priority (a target camera's own recorded ray), 1 = ordinary splat
    bit  62      0 = the splat's footprint proper, 1 = its margin ring (crack filling: a pixel that some
                 footprint covers never shows a margin, so margins cannot fatten silhouettes)
    bit  61      0 = primary splat, 1 = fallback (drawn only where the primary samples leave a hole)
    bits 32..60  (0x7FFFFFFF − float32 bits of 1/z_target) >> 2   (nearer = larger 1/z = smaller key;
                 non-negative floats order like their bit patterns; two ulps dropped)
    bits  0..31  splat id (froxel slot, ray index or source pixel)

Pixel coverage convention: pixel centres sit at integers; a splat centred at ``c`` with half-size ``r``
covers the pixels ``p`` with ``c − r ≤ p < c + r``; with ``r = 1/2`` exactly the pixel ``floor(c + 1/2)``.

Both renderers draw through the same functions: :class:`Raster` (the target and its limits),
:func:`splat_box` (footprint of a projected point), :func:`zbuffer_splat` (the z-buffer pass),
:func:`blend_splat` (the soft depth test), :func:`resolve_coverage` / :func:`resolve_front` (key → pixel).
"""

import warp as wp

from .image import FlatImage

wp.set_module_options({"enable_backward": False})

EMPTY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))
SPLAT_FLAG = wp.constant(wp.uint64(0x8000000000000000))
RING_FLAG = wp.constant(wp.uint64(0x4000000000000000))
FALLBACK_FLAG = wp.constant(wp.uint64(0x2000000000000000))
ID_MASK = wp.constant(wp.uint64(0xFFFFFFFF))
DEPTH_FIELD = wp.constant(wp.uint64(0x1FFFFFFF))
DEPTH_MAX = wp.constant(wp.uint32(0x7FFFFFFF))
_SHIFT = wp.constant(wp.uint64(32))
_DROP = wp.constant(wp.uint32(2))
_LOW = wp.constant(wp.uint32(3))

#: A projected splat: (u, v, r_u, r_v, 1/z_target) in target pixels; r_u < 0 when culled.
vec5 = wp.types.vector(length=5, dtype=wp.float32)
#: A pixel's soft-blend sums (Σ w·r, Σ w·g, Σ w·b, Σ w in int64 fixed point) as one vector.
vec4l = wp.types.vector(length=4, dtype=wp.int64)


@wp.struct
class Raster:
    """The target raster of one render, froxel splatting and DIBR alike."""

    width: wp.int32
    height: wp.int32
    min_radius: wp.float32  # smallest footprint half-size (1/2: one pixel)
    margin: wp.float32  # crack-filling ring around every footprint (pixels)
    max_radius: wp.float32  # largest footprint half-size (pixels)
    max_inv_depth: wp.float32  # 1 / near
    filter_scale: wp.float32  # soft blend: tent support in footprint half-sizes (2: linear interpolation)
    inv_factor: wp.float32  # soft blend: relative front band, 1 / (1 + depth tolerance) (1: none)
    inv_delta: wp.float32  # soft blend: absolute front band in inverse depth (1/m)
    fixed_scale: wp.float32  # soft blend: fixed-point scale of the weights


@wp.func
def depth_bits(inv_depth: wp.float32) -> wp.uint64:
    """The depth field of a key (already shifted): nearer points (larger 1/z) give smaller keys."""
    return wp.uint64((DEPTH_MAX - wp.cast(inv_depth, wp.uint32)) >> _DROP) << _SHIFT


@wp.func
def key_inverse_depth(key: wp.uint64) -> wp.float32:
    """1/z_target stored in a key: within three ulps below (0, the background, exactly)."""
    bits = DEPTH_MAX - ((wp.uint32((key >> _SHIFT) & DEPTH_FIELD) << _DROP) | _LOW)
    return wp.cast(bits, wp.float32)


@wp.func
def key_id(key: wp.uint64) -> wp.int32:
    return wp.int32(key & ID_MASK)


@wp.func
def inverse_to_depth(inv_depth: wp.float32) -> wp.float32:
    """Planar depth from inverse depth: +inf for 0 (background or uncovered)."""
    if inv_depth > wp.float32(0.0):
        return wp.float32(1.0) / inv_depth
    return wp.float32(wp.inf)


@wp.func
def footprint(
    m0: wp.vec4, m1: wp.vec4, m2: wp.vec4, u: wp.float32, v: wp.float32, inv_p2: wp.float32,
    half_u: wp.float32, half_v: wp.float32,
) -> wp.vec2:
    """Half-size (r_u, r_v) in target pixels of the projected quad ``h ± (half_u, 0, 0, 0) ± (0, half_v, 0, 0)``
    around a point projecting to ``(u, v)`` with ``inv_p2 = 1 / p2``: the bounding box of the quad under
    the projection's Jacobian there (exact for the affine part; splats are a few pixels at most)."""
    a = wp.abs((m0[0] - u * m2[0]) * half_u) + wp.abs((m0[1] - u * m2[1]) * half_v)
    b = wp.abs((m1[0] - v * m2[0]) * half_u) + wp.abs((m1[1] - v * m2[1]) * half_v)
    return wp.vec2(a * inv_p2, b * inv_p2)


@wp.func
def culled() -> vec5:
    """The splat of a point not drawn (behind the target or nearer than its near plane)."""
    return vec5(0.0, 0.0, -1.0, -1.0, 0.0)


@wp.func
def splat_box(
    raster: Raster, m0: wp.vec4, m1: wp.vec4, m2: wp.vec4, h: wp.vec4, inv_p2: wp.float32, inv_depth: wp.float32,
    half_u: wp.float32, half_v: wp.float32,
) -> vec5:
    """The splat of the point ``h`` (not culled: ``inv_p2 = 1 / p2 > 0``) with footprint ``± half_u, ± half_v``
    source pixels: its target pixel, its :func:`footprint` clamped to the raster's radii and ``inv_depth``."""
    u = wp.dot(m0, h) * inv_p2
    v = wp.dot(m1, h) * inv_p2
    r = footprint(m0, m1, m2, u, v, inv_p2, half_u, half_v)
    ru = wp.min(wp.max(r[0], raster.min_radius), raster.max_radius)
    rv = wp.min(wp.max(r[1], raster.min_radius), raster.max_radius)
    return vec5(u, v, ru, rv, inv_depth)


@wp.func
def affine_splat_box(
    raster: Raster, m0: wp.vec4, m1: wp.vec4, h: wp.vec4, inv_depth: wp.float32, half_u: wp.float32, half_v: wp.float32
) -> vec5:
    """:func:`splat_box` of a projection whose third row is ``(0, 0, 1, 0)`` (a target in the source's plane
    z = 0, facing +z): ``p2 = 1``, so the same numbers without the division and the Jacobian's ``u · m2`` terms
    (exactly zero there)."""
    u = wp.dot(m0, h)
    v = wp.dot(m1, h)
    a = wp.abs(m0[0] * half_u) + wp.abs(m0[1] * half_v)
    b = wp.abs(m1[0] * half_u) + wp.abs(m1[1] * half_v)
    ru = wp.min(wp.max(a, raster.min_radius), raster.max_radius)
    rv = wp.min(wp.max(b, raster.min_radius), raster.max_radius)
    return vec5(u, v, ru, rv, inv_depth)


@wp.func
def span_first(f0: wp.float32, n: wp.float32) -> wp.int32:
    """First pixel index of a span whose :func:`ceil_box` lower bound is ``f0``, on an axis of ``n`` pixels (clamped to
    0; a NaN bound gives 0). Nothing out of range becomes an integer."""
    return wp.int32(wp.min(wp.max(f0, wp.float32(0.0)), n))


@wp.func
def span_last(f1: wp.float32, n: wp.float32) -> wp.int32:
    """Last pixel index of a span whose :func:`ceil_box` upper bound is ``f1`` (clamped to n − 1; < first when nothing
    is covered, a NaN bound included)."""
    return wp.int32(wp.min(wp.max(f1, wp.float32(0.0)), n)) - 1


@wp.func
def tent_weight(px: wp.float32, c: wp.float32, support: wp.float32) -> wp.float32:
    """Linear fall-off ``1 − |px − c| / support`` (≤ 0 outside the support)."""
    return wp.float32(1.0) - wp.abs(px - c) / support


@wp.func
def in_span(p: wp.float32, lo: wp.float32, hi: wp.float32) -> wp.bool:
    """``lo ≤ p < hi``: pixel ``p`` lies in a footprint (the test of :func:`ceil_box`'s spans, in floats)."""
    return p >= lo and p < hi


@wp.func
def quad_core(x0: wp.float32, y0: wp.float32, sp: vec5):
    """Footprint piece: which pixels of the 2 × 2 block with top-left pixel ``(x0, y0)`` lie in the splat's footprint
    proper (the rest of the block is its margin ring): columns ``x0``, ``x0 + 1``, rows ``y0``, ``y0 + 1``."""
    u_lo = sp[0] - sp[2]
    u_hi = sp[0] + sp[2]
    v_lo = sp[1] - sp[3]
    v_hi = sp[1] + sp[3]
    return (in_span(x0, u_lo, u_hi), in_span(x0 + wp.float32(1.0), u_lo, u_hi), in_span(y0, v_lo, v_hi),
            in_span(y0 + wp.float32(1.0), v_lo, v_hi))


@wp.func
def quad_tent(x0: wp.float32, y0: wp.float32, sp: vec5, big_u: wp.float32, big_v: wp.float32):
    """Weight piece: the tent factors of the 2 × 2 block with top-left pixel ``(x0, y0)`` (columns, then rows)."""
    return (tent_weight(x0, sp[0], big_u), tent_weight(x0 + wp.float32(1.0), sp[0], big_u), tent_weight(y0, sp[1], big_v),
            tent_weight(y0 + wp.float32(1.0), sp[1], big_v))


@wp.func
def ceil_box(u: wp.float32, v: wp.float32, r_u: wp.float32, r_v: wp.float32):
    """Footprint piece: ``ceil`` of the box ``[u ± r_u) × [v ± r_v)``'s bounds in floats (the first pixel and one past
    the last of each span before :func:`span_first` / :func:`span_last` clamp them; the CPU backend inlines ``ceil``
    as one rounding instruction)."""
    return wp.ceil(u - r_u), wp.ceil(u + r_u), wp.ceil(v - r_v), wp.ceil(v + r_v)


@wp.func
def box_is_quad(fx0: wp.float32, fx1: wp.float32, fy0: wp.float32, fy1: wp.float32, w: wp.float32, h: wp.float32
                ) -> wp.bool:
    """The :func:`ceil_box` bounds span exactly 2 × 2 pixels inside a ``w`` × ``h`` image (the common case)."""
    return fx0 >= wp.float32(0.0) and fx1 <= w and fy0 >= wp.float32(0.0) and fy1 <= h and fx1 - fx0 == wp.float32(2.0) and fy1 - fy0 == wp.float32(2.0)


@wp.func
def box_is_off(fx0: wp.float32, fx1: wp.float32, fy0: wp.float32, fy1: wp.float32, w: wp.float32, h: wp.float32
               ) -> wp.bool:
    """The :func:`ceil_box` bounds cover no pixel of a ``w`` × ``h`` image (every span would be empty)."""
    return fx1 <= wp.float32(0.0) or fx0 >= w or fy1 <= wp.float32(0.0) or fy0 >= h


@wp.func
def quad_base(fx0: wp.float32, fy0: wp.float32, width: wp.int32) -> wp.int32:
    """Flat index of the 2 × 2 block's top-left pixel (``width`` ≥ 0 and the index ≥ 0 as every index after it: no
    negative-index wrap compiled)."""
    return wp.max(wp.int32(fy0) * width + wp.int32(fx0), 0)


@wp.func
def min_key(zbuffer: wp.array2d(dtype=wp.uint64), y: wp.int32, x: wp.int32, core: wp.bool, key: wp.uint64,
            ring: wp.uint64):
    """``atomic_min`` of ``key`` (footprint proper, ``core``) or ``ring`` (margin) into pixel (x, y)."""
    k = ring
    if core:
        k = key
    wp.atomic_min(zbuffer, y, x, k)


@wp.func
def min_key_flat(flat: wp.array(dtype=wp.uint64), i: wp.int32, core: wp.bool, key: wp.uint64, ring: wp.uint64):
    """:func:`min_key` on the flat z-buffer (pixel ``i = y · W + x``)."""
    k = ring
    if core:
        k = key
    wp.atomic_min(flat, i, k)


@wp.func
def soft_z_test(raster: Raster, front: wp.uint64, need: wp.uint64, inv_depth: wp.float32) -> wp.bool:
    """Z-test piece of the soft pass: a splat at ``inv_depth`` blends into a pixel whose front key ``front`` has every
    bit of ``need`` (never an uncovered pixel) when it lies within the raster's band of that front surface."""
    if (front & need) == need and front != EMPTY:
        return inv_depth >= raster.inv_factor * key_inverse_depth(front) - raster.inv_delta
    return False


@wp.func
def blend_weight(raster: Raster, weight: wp.float32, wy: wp.float32, wx: wp.float32) -> wp.float32:
    """Weight piece of the soft pass: a splat's ``weight`` times its tent factors, in fixed-point steps."""
    return weight * wy * wx * raster.fixed_scale


@wp.func
def accumulate(accum: wp.array3d(dtype=wp.int64), y: wp.int32, x: wp.int32, color: wp.vec3, wgt: wp.float32):
    """Accumulate piece: ``wgt`` × colour and ``wgt`` into pixel (x, y)'s int64 sums (deterministic in any order)."""
    wp.atomic_add(accum, y, x, 0, wp.int64(color[0] * wgt))
    wp.atomic_add(accum, y, x, 1, wp.int64(color[1] * wgt))
    wp.atomic_add(accum, y, x, 2, wp.int64(color[2] * wgt))
    wp.atomic_add(accum, y, x, 3, wp.int64(wgt))


@wp.func
def accumulate_row(rows: wp.array(dtype=vec4l), i: wp.int32, color: wp.vec3, wgt: wp.float32):
    """:func:`accumulate` into the flat sums (one 4-vector per pixel ``i = y · W + x``): the same numbers."""
    wp.atomic_add(rows, i, vec4l(wp.int64(color[0] * wgt), wp.int64(color[1] * wgt), wp.int64(color[2] * wgt),
                                 wp.int64(wgt)))


@wp.func
def zbuffer_span(zbuffer: wp.array2d(dtype=wp.uint64), sp: vec5, margin: wp.float32, key: wp.uint64) -> wp.int32:
    """The rare case of :func:`zbuffer_splat_of`: its footprint ``[u ± r_u) × [v ± r_v)`` (and margin ring) of any size,
    clamped to the image, pixel by pixel (its :func:`ceil_box` the same expressions as the caller's: inlined, one
    computation). Returns 1 when any pixel was touched."""
    u = sp[0]
    v = sp[1]
    ru = sp[2]
    rv = sp[3]
    fx0, fx1, fy0, fy1 = ceil_box(u, v, ru + margin, rv + margin)
    w = wp.float32(zbuffer.shape[1])
    h = wp.float32(zbuffer.shape[0])
    x0 = span_first(fx0, w)
    x1 = span_last(fx1, w)
    y0 = span_first(fy0, h)
    y1 = span_last(fy1, h)
    if x0 > x1 or y0 > y1:
        return 0
    ring = key | RING_FLAG
    u_lo = u - ru
    u_hi = u + ru
    v_lo = v - rv
    v_hi = v + rv
    for y in range(y0, y1 + 1):
        core_row = in_span(wp.float32(y), v_lo, v_hi)
        for x in range(x0, x1 + 1):
            min_key(zbuffer, y, x, core_row and in_span(wp.float32(x), u_lo, u_hi), key, ring)
    return 1


@wp.func(inline=False)
def zbuffer_span_call(zbuffer: wp.array2d(dtype=wp.uint64), sp: vec5, margin: wp.float32, key: wp.uint64) -> wp.int32:
    """:func:`zbuffer_span` as a call, not inlined: the rare case stays out of the 2 × 2 hot path (on the CPU the
    inlined general case, or a call keeping the box's bounds live, cost the common one its registers)."""
    return zbuffer_span(zbuffer, sp, margin, key)


@wp.func(inline=True)
def min_key_pixel(zbuffer: wp.array2d(dtype=wp.uint64), index: wp.array2d(dtype=wp.uint64), i: wp.int32, y: wp.int32,
                  x: wp.int32, core: wp.bool, key: wp.uint64, ring: wp.uint64):
    """Indexing piece of :func:`zbuffer_splat_of` (2-D): :func:`min_key` at pixel (x, y) (``index`` and ``i`` unused)."""
    min_key(zbuffer, y, x, core, key, ring)


@wp.func(inline=True)
def min_key_index(zbuffer: wp.array2d(dtype=wp.uint64), index: wp.array(dtype=wp.uint64), i: wp.int32, y: wp.int32,
                  x: wp.int32, core: wp.bool, key: wp.uint64, ring: wp.uint64):
    """Indexing piece of :func:`zbuffer_splat_of` (flat): :func:`min_key_flat` at pixel ``i = y · W + x`` of the flat
    view ``index`` (``x``, ``y`` unused)."""
    min_key_flat(index, i, core, key, ring)


def zbuffer_splat_of(flat: int):
    """The z-buffer pass of one splat, one body specialised at compile time by its indexing: ``flat`` 0 writes the
    2 × 2 case through the 2-D z-buffer (``index`` is the same array), 1 through its flat view ``index`` (one index per
    pixel, y · W + x). ``atomic_min(key)`` over the footprint ``[u ± r_u) × [v ± r_v)`` of the splat ``sp`` and
    ``key | RING_FLAG`` over the margin ring around it, its common case first: a footprint of 2 × 2 pixels inside the
    image (a one-pixel splat and its ring; :func:`ceil_box`), then its early out (a splat off the image); anything else
    calls :func:`zbuffer_span`. Returns 1 when any pixel was touched. On the CPU every test counts:
    tests/test_render_fast_paths.py compares the two variants' images."""
    index_type = wp.array(dtype=wp.uint64) if flat else wp.array2d(dtype=wp.uint64)
    min_key_at = min_key_index if flat else min_key_pixel
    rest = zbuffer_span_call if flat else zbuffer_span  # the rare case: a call from the lean kernels, inlined in the others

    @wp.func(name=f"zbuffer_splat_flat{flat}", inline=True if flat else None)
    def zbuffer_splat_variant(zbuffer: wp.array2d(dtype=wp.uint64), index: index_type, sp: vec5, margin: wp.float32,
                              key: wp.uint64) -> wp.int32:
        fx0, fx1, fy0, fy1 = ceil_box(sp[0], sp[1], sp[2] + margin, sp[3] + margin)
        w = wp.float32(zbuffer.shape[1])
        h = wp.float32(zbuffer.shape[0])
        if box_is_quad(fx0, fx1, fy0, fy1, w, h):
            width = wp.max(zbuffer.shape[1], 0)
            i = quad_base(fx0, fy0, width)
            x = wp.int32(fx0)
            y = wp.int32(fy0)
            ring = key | RING_FLAG
            cx0, cx1, cy0, cy1 = quad_core(fx0, fy0, sp)
            wp.static(min_key_at)(zbuffer, index, i, y, x, cx0 and cy0, key, ring)
            wp.static(min_key_at)(zbuffer, index, i + 1, y, x + 1, cx1 and cy0, key, ring)
            wp.static(min_key_at)(zbuffer, index, i + width, y + 1, x, cx0 and cy1, key, ring)
            wp.static(min_key_at)(zbuffer, index, i + width + 1, y + 1, x + 1, cx1 and cy1, key, ring)
            return 1
        if box_is_off(fx0, fx1, fy0, fy1, w, h):
            return 0  # every span would be empty: u + r_u <= 0 or u - r_u > width - 1 (or the same in v)
        return wp.static(rest)(zbuffer, sp, margin, key)

    return zbuffer_splat_variant


zbuffer_splat_grid = zbuffer_splat_of(0)
#: :func:`zbuffer_splat` through the flat view ``flat`` of the same z-buffer: ``(zbuffer, flat, sp, margin, key)``.
zbuffer_splat_fast = zbuffer_splat_of(1)


@wp.func
def zbuffer_splat(zbuffer: wp.array2d(dtype=wp.uint64), sp: vec5, margin: wp.float32, key: wp.uint64) -> wp.int32:
    """:func:`zbuffer_splat_of`'s 2-D variant (the general kernels, DIBR)."""
    return zbuffer_splat_grid(zbuffer, zbuffer, sp, margin, key)


@wp.func
def blend_pixel(
    raster: Raster,
    zbuffer: wp.array2d(dtype=wp.uint64),
    y: wp.int32,
    x: wp.int32,
    wy: wp.float32,
    wx: wp.float32,
    inv_depth: wp.float32,
    need: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    accum: wp.array3d(dtype=wp.int64),
):
    """One pixel of :func:`blend_splat` with tent factors ``wy``, ``wx``: the z-test, weight and accumulate pieces."""
    if wy > wp.float32(0.0) and wx > wp.float32(0.0):
        if soft_z_test(raster, zbuffer[y, x], need, inv_depth):
            accumulate(accum, y, x, color, blend_weight(raster, weight, wy, wx))


@wp.func
def blend_pixel_flat(
    raster: Raster,
    flat: wp.array(dtype=wp.uint64),
    i: wp.int32,
    wy: wp.float32,
    wx: wp.float32,
    inv_depth: wp.float32,
    need: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    rows: wp.array(dtype=vec4l),
):
    """:func:`blend_pixel` on the flat z-buffer and sums (pixel ``i = y · W + x``): the same pieces and numbers."""
    if wy > wp.float32(0.0) and wx > wp.float32(0.0):
        if soft_z_test(raster, flat[i], need, inv_depth):
            accumulate_row(rows, i, color, blend_weight(raster, weight, wy, wx))


@wp.func
def blend_span(
    raster: Raster,
    zbuffer: wp.array2d(dtype=wp.uint64),
    sp: vec5,
    need: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    accum: wp.array3d(dtype=wp.int64),
):
    """The rare case of :func:`blend_splat_of`: a tent of any size, clamped to the image, pixel by pixel (its
    :func:`ceil_box` the same expressions as the caller's)."""
    big_u = raster.filter_scale * sp[2]
    big_v = raster.filter_scale * sp[3]
    fx0, fx1, fy0, fy1 = ceil_box(sp[0], sp[1], big_u, big_v)
    w = wp.float32(raster.width)
    h = wp.float32(raster.height)
    x0 = span_first(fx0, w)
    x1 = span_last(fx1, w)
    y0 = span_first(fy0, h)
    y1 = span_last(fy1, h)
    for y in range(y0, y1 + 1):
        wy = tent_weight(wp.float32(y), sp[1], big_v)
        if wy > wp.float32(0.0):
            for x in range(x0, x1 + 1):
                blend_pixel(raster, zbuffer, y, x, wy, tent_weight(wp.float32(x), sp[0], big_u), sp[4], need, color,
                            weight, accum)


@wp.func(inline=False)
def blend_span_call(raster: Raster, zbuffer: wp.array2d(dtype=wp.uint64), sp: vec5, need: wp.uint64, color: wp.vec3,
                    weight: wp.float32, accum: wp.array3d(dtype=wp.int64)):
    """:func:`blend_span` as a call, not inlined (the rare case of :func:`blend_splat_of`'s flat variant)."""
    blend_span(raster, zbuffer, sp, need, color, weight, accum)


@wp.func(inline=True)
def blend_pixel_at(raster: Raster, zbuffer: wp.array2d(dtype=wp.uint64), index: wp.array2d(dtype=wp.uint64),
                   sums: wp.array3d(dtype=wp.int64), i: wp.int32, y: wp.int32, x: wp.int32, wy: wp.float32,
                   wx: wp.float32, inv_depth: wp.float32, need: wp.uint64, color: wp.vec3, weight: wp.float32):
    """Indexing piece of :func:`blend_splat_of` (2-D): :func:`blend_pixel` at pixel (x, y) of ``index`` (the z-buffer)
    and ``sums`` (``i`` unused)."""
    blend_pixel(raster, index, y, x, wy, wx, inv_depth, need, color, weight, sums)


@wp.func(inline=True)
def blend_index_at(raster: Raster, zbuffer: wp.array2d(dtype=wp.uint64), index: wp.array(dtype=wp.uint64),
                   sums: wp.array(dtype=vec4l), i: wp.int32, y: wp.int32, x: wp.int32, wy: wp.float32, wx: wp.float32,
                   inv_depth: wp.float32, need: wp.uint64, color: wp.vec3, weight: wp.float32):
    """Indexing piece of :func:`blend_splat_of` (flat): :func:`blend_pixel_flat` at pixel ``i = y · W + x`` of the
    flat z-buffer ``index`` and sums ``sums`` (``x``, ``y`` unused)."""
    blend_pixel_flat(raster, index, i, wy, wx, inv_depth, need, color, weight, sums)


def blend_splat_of(flat: int):
    """The soft pass of one splat, one body specialised at compile time by its indexing: ``flat`` 0 adds the 2 × 2 case
    through the 2-D z-buffer and (H, W, 4) sums (``index``, ``sums``: the same arrays), 1 through their flat views
    (``index``: pixel y · W + x, ``sums``: one int64 4-vector per pixel). Soft depth test: add ``weight`` × tent ×
    colour (int64 fixed point; channel 3: the weight) wherever the splat ``sp`` lies within the raster's band of the
    front surface and the front key has every bit of ``need`` (never an uncovered pixel: the resolve reads only
    covered pixels' sums). The tent's support is ``filter_scale`` footprints (2: neighbouring samples one footprint
    apart interpolate linearly, and a sample on a pixel centre owns it). Its common case first: a tent of 2 × 2 pixels
    inside the image (:func:`ceil_box`), then a splat off the image (nothing to add); anything else calls
    :func:`blend_span`."""
    index_type = wp.array(dtype=wp.uint64) if flat else wp.array2d(dtype=wp.uint64)
    sums_type = wp.array(dtype=vec4l) if flat else wp.array3d(dtype=wp.int64)
    blend_at = blend_index_at if flat else blend_pixel_at
    rest = blend_span_call if flat else blend_span  # the rare case: a call from the lean kernels, inlined in the others

    @wp.func(name=f"blend_splat_flat{flat}", inline=True if flat else None)
    def blend_splat_variant(raster: Raster, zbuffer: wp.array2d(dtype=wp.uint64), sp: vec5, need: wp.uint64,
                            color: wp.vec3, weight: wp.float32, accum: wp.array3d(dtype=wp.int64), index: index_type,
                            sums: sums_type):
        big_u = raster.filter_scale * sp[2]
        big_v = raster.filter_scale * sp[3]
        fx0, fx1, fy0, fy1 = ceil_box(sp[0], sp[1], big_u, big_v)
        w = wp.float32(raster.width)
        h = wp.float32(raster.height)
        if box_is_quad(fx0, fx1, fy0, fy1, w, h):
            width = wp.max(raster.width, 0)
            i = quad_base(fx0, fy0, width)
            x = wp.int32(fx0)
            y = wp.int32(fy0)
            wx0, wx1, wy0, wy1 = quad_tent(fx0, fy0, sp, big_u, big_v)
            wp.static(blend_at)(raster, zbuffer, index, sums, i, y, x, wy0, wx0, sp[4], need, color, weight)
            wp.static(blend_at)(raster, zbuffer, index, sums, i + 1, y, x + 1, wy0, wx1, sp[4], need, color, weight)
            wp.static(blend_at)(raster, zbuffer, index, sums, i + width, y + 1, x, wy1, wx0, sp[4], need, color, weight)
            wp.static(blend_at)(raster, zbuffer, index, sums, i + width + 1, y + 1, x + 1, wy1, wx1, sp[4], need, color,
                                weight)
            return
        if box_is_off(fx0, fx1, fy0, fy1, w, h):
            return  # every span would be empty
        wp.static(rest)(raster, zbuffer, sp, need, color, weight, accum)

    return blend_splat_variant


blend_splat_grid = blend_splat_of(0)
#: :func:`blend_splat` through the flat views of the same z-buffer and sums:
#: ``(raster, zbuffer, sp, need, color, weight, accum, flat, rows)``.
blend_splat_fast = blend_splat_of(1)


@wp.func
def blend_splat(
    raster: Raster,
    zbuffer: wp.array2d(dtype=wp.uint64),
    sp: vec5,
    need: wp.uint64,
    color: wp.vec3,
    weight: wp.float32,
    accum: wp.array3d(dtype=wp.int64),
):
    """:func:`blend_splat_of`'s 2-D variant (the general kernels, DIBR)."""
    blend_splat_grid(raster, zbuffer, sp, need, color, weight, accum, zbuffer, accum)


@wp.func
def mark_coverage(key: wp.uint64, i: wp.int32, color: wp.array(dtype=wp.vec3), depth: wp.array(dtype=wp.float32),
                  mask: wp.array(dtype=wp.uint8)) -> wp.int32:
    """Resolve piece: pixel ``i`` (flat index) with front key ``key``: EMPTY is a hole (colour 0, depth inf, mask 0;
    returns 0), anything else is covered (mask 1; returns 1, colour and depth are the caller's)."""
    if key == EMPTY:
        color[i] = wp.vec3(0.0, 0.0, 0.0)
        depth[i] = wp.float32(wp.inf)
        mask[i] = wp.uint8(0)
        return 0
    mask[i] = wp.uint8(1)
    return 1


@wp.func
def resolve_coverage(key: wp.uint64, i: wp.int32, out: FlatImage) -> wp.int32:
    """:func:`mark_coverage` into a :class:`~froxwarp.kernels.image.FlatImage` (DIBR's resolve)."""
    return mark_coverage(key, i, out.color, out.depth, out.mask)


@wp.func
def resolve_front(key: wp.uint64, blend: wp.int32, accum: wp.array2d(dtype=wp.int64), i: wp.int32, out: FlatImage
                  ) -> wp.int32:
    """DIBR's covered pixel ``i`` (flat index; ``accum`` is (pixels, 4), zeroed for each render) with front splat key
    ``key``: depth = the front's depth in the target; with ``blend``, colour = accumulated colour / weight of the
    soft blend. Returns 1 when the colour is still the caller's to write (no blend, or no splat reached the pixel)."""
    out.depth[i] = inverse_to_depth(key_inverse_depth(key))
    if blend != 0:
        wsum = accum[i, 3]
        if wsum > wp.int64(0):
            inv_w = wp.float32(1.0) / wp.float32(wsum)
            out.color[i] = wp.vec3(wp.float32(accum[i, 0]) * inv_w, wp.float32(accum[i, 1]) * inv_w,
                                   wp.float32(accum[i, 2]) * inv_w)
            return 0
    return 1
