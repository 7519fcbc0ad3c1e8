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
"""

import warp as wp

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
def ceil_int(x: wp.float32) -> wp.int32:
    """ceil(x) for x ≥ −1 (truncation plus a compare: cheaper than a libm ceil on the CPU backend)."""
    t = wp.int32(x)
    if wp.float32(t) < x:
        t = t + 1
    return t


@wp.func
def span_first(c: wp.float32, r: wp.float32, n: wp.int32) -> wp.int32:
    """First pixel index covered by [c − r, c + r) on an axis of n pixels (clamped to 0)."""
    x = wp.min(wp.max(c - r, wp.float32(-1.0)), wp.float32(n))
    return wp.max(ceil_int(x), 0)


@wp.func
def span_last(c: wp.float32, r: wp.float32, n: wp.int32) -> wp.int32:
    """Last pixel index covered by [c − r, c + r) (clamped to n − 1; < first when nothing is covered)."""
    x = wp.min(wp.max(c + r, wp.float32(-1.0)), wp.float32(n + 1))
    return wp.min(ceil_int(x) - 1, n - 1)


@wp.func
def tent_weight(px: wp.float32, c: wp.float32, support: wp.float32) -> wp.float32:
    """Linear fall-off ``1 − |px − c| / support`` (≤ 0 outside the support)."""
    return wp.float32(1.0) - wp.abs(px - c) / support


@wp.func
def zbuffer_splat(
    zbuffer: wp.array2d(dtype=wp.uint64), u: wp.float32, v: wp.float32, ru: wp.float32, rv: wp.float32,
    margin: wp.float32, key: wp.uint64,
) -> wp.int32:
    """``atomic_min(key)`` over the footprint ``[u ± ru) × [v ± rv)`` and ``key | RING_FLAG`` over the
    margin ring around it. Returns 1 when any pixel was touched."""
    height = zbuffer.shape[0]
    width = zbuffer.shape[1]
    x0 = span_first(u, ru + margin, width)
    x1 = span_last(u, ru + margin, width)
    y0 = span_first(v, rv + margin, height)
    y1 = span_last(v, rv + margin, height)
    if x0 > x1 or y0 > y1:
        return 0
    ring = key | RING_FLAG
    u_lo = u - ru
    u_hi = u + ru
    v_lo = v - rv
    v_hi = v + rv
    if x1 - x0 <= 1 and y1 - y0 <= 1:
        # at most 2 × 2 pixels (a one-pixel splat and its ring): unrolled, no loops
        fx0 = wp.float32(x0)
        fx1 = wp.float32(x1)
        fy0 = wp.float32(y0)
        fy1 = wp.float32(y1)
        cx0 = fx0 >= u_lo and fx0 < u_hi
        cx1 = fx1 >= u_lo and fx1 < u_hi
        cy0 = fy0 >= v_lo and fy0 < v_hi
        cy1 = fy1 >= v_lo and fy1 < v_hi
        k00 = ring
        if cx0 and cy0:
            k00 = key
        wp.atomic_min(zbuffer, y0, x0, k00)
        if x1 > x0:
            k10 = ring
            if cx1 and cy0:
                k10 = key
            wp.atomic_min(zbuffer, y0, x1, k10)
        if y1 > y0:
            k01 = ring
            if cx0 and cy1:
                k01 = key
            wp.atomic_min(zbuffer, y1, x0, k01)
            if x1 > x0:
                k11 = ring
                if cx1 and cy1:
                    k11 = key
                wp.atomic_min(zbuffer, y1, x1, k11)
        return 1
    for y in range(y0, y1 + 1):
        fy = wp.float32(y)
        core_row = fy >= v_lo and fy < v_hi  # the same test as span_first / span_last, in floats
        for x in range(x0, x1 + 1):
            fx = wp.float32(x)
            k = ring
            if core_row and fx >= u_lo and fx < u_hi:
                k = key
            wp.atomic_min(zbuffer, y, x, k)
    return 1
