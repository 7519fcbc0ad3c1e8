"""Froxel keys: ray back-projection into the froxel raster and uint64 key packing.

Key layout (bit 63 is always 0, so keys order the same as uint64 and as int64)::

    bits  0..15  k   disparity slice, 0 .. 2^16 - 2            (0 = farthest, contains depth = inf)
    bits 16..34  i   reference-pixel column + 2^18, 0 .. 2^19 - 2
    bits 35..53  j   reference-pixel row    + 2^18, 0 .. 2^19 - 2
    bits 54..62  t   time slice (frame · subdivisions + sub-frame), 0 .. 2^9 - 3; 2^9 - 2 is the
                     window slice: a 5D-reduced field's points stored once for all its time slices

Sorting by key therefore orders froxels by (t, j, i, k): time-major, then reference-image rows,
columns, then depth slices from far to near (k grows with inverse depth).

The closed form uses inverse depth ``w = 1/z`` so that ``z = inf`` is exact (``w = 0``)::

    u_ref = a_u[c] · u + b_u[c] + g_u[c] · w          (reference-camera column of the scene point)
    i     = floor(u_ref / s_lat + 1/2)                 (cells centred on reference pixel centres)
    k     = floor(f_ref · B · w / s_dep)               (one pixel of disparity across the baseline B)
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

EMPTY_KEY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))  # empty hash slot / ray with invalid depth
RANGE_KEY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFE))  # ray whose froxel does not fit the key

K_BITS = 16
IJ_BITS = 19
T_BITS = 9
IJ_BIAS = 1 << (IJ_BITS - 1)
K_LIMIT = (1 << K_BITS) - 1  # exclusive upper bound of valid values
IJ_LIMIT = (1 << IJ_BITS) - 1
T_LIMIT = (1 << T_BITS) - 1
#: The time slice of a 5D reduction's window layer (points static over the window, stored once); captured
#: rays have t < WINDOW_SLICE.
WINDOW_SLICE = T_LIMIT - 1

_K_SHIFT = wp.constant(wp.uint64(0))
_I_SHIFT = wp.constant(wp.uint64(K_BITS))
_J_SHIFT = wp.constant(wp.uint64(K_BITS + IJ_BITS))
_T_SHIFT = wp.constant(wp.uint64(K_BITS + 2 * IJ_BITS))
_IJ_BIAS = wp.constant(wp.float64(IJ_BIAS))
_IJ_LIMIT = wp.constant(wp.float64(IJ_LIMIT))
_K_LIMIT = wp.constant(wp.float64(K_LIMIT))


@wp.func
def pack_key(i_biased: wp.int64, j_biased: wp.int64, k: wp.int64, t: wp.int64) -> wp.uint64:
    return (
        (wp.uint64(t) << _T_SHIFT)
        | (wp.uint64(j_biased) << _J_SHIFT)
        | (wp.uint64(i_biased) << _I_SHIFT)
        | (wp.uint64(k) << _K_SHIFT)
    )


_IJ_MASK = wp.constant(wp.uint64(IJ_LIMIT))
_IJ_BIAS_INT = wp.constant(IJ_BIAS)


@wp.func
def key_lateral_cell(key: wp.uint64) -> wp.vec2i:
    """The key's lateral cell (i, j), bias removed (reference-pixel columns and rows at lateral scale 1)."""
    i = wp.int32((key >> _I_SHIFT) & _IJ_MASK) - _IJ_BIAS_INT
    j = wp.int32((key >> _J_SHIFT) & _IJ_MASK) - _IJ_BIAS_INT
    return wp.vec2i(i, j)


_SPATIAL_MASK = wp.constant(wp.uint64((1 << (K_BITS + 2 * IJ_BITS)) - 1))


@wp.func
def with_time_slice(key: wp.uint64, t: wp.int64) -> wp.uint64:
    """``key`` moved to time slice ``t`` (its spatial cell kept)."""
    return (key & _SPATIAL_MASK) | (wp.uint64(t) << _T_SHIFT)


@wp.func
def key_time_slice(key: wp.uint64) -> wp.int64:
    """The key's time slice t."""
    return wp.int64(key >> _T_SHIFT)


@wp.func
def time_slice_bound(t: wp.int64) -> wp.uint64:
    """The smallest key of time slice ``t`` (keys sort time slice first)."""
    return wp.uint64(t) << _T_SHIFT


@wp.struct
class RasterParams:
    """Per-frame raster parameters shared by every ray of one launch."""

    width: wp.int32
    height: wp.int32
    num_cameras: wp.int32
    rows_interleaved: wp.bool  # thread order (v, camera, u) instead of (camera, v, u): see row_of_thread
    rows_descending: wp.bool  # interleaved rows from the bottom up (when v decreases with the camera index)
    inv_lateral_scale: wp.float64  # 1 / s_lat
    disparity_per_w: wp.float64  # f_ref · B / s_dep  (slices per unit inverse depth)


@wp.func
def valid_depth(z: wp.float32) -> bool:
    """Whether a ray of planar depth ``z`` (metres) is valid: z > 0, +inf (background) included; NaN, −inf and
    z ≤ 0 are invalid (:meth:`froxwarp.LightField.invalid_counts` is the same rule on the host)."""
    return z > wp.float32(0.0)


@wp.func
def inverse_depth(z: wp.float32) -> wp.float64:
    """1/z for planar depth z in metres (0 for +inf); caller guarantees z > 0."""
    return wp.float64(1.0) / wp.float64(z)


@wp.func
def pixel_key(
    z: wp.float32,
    u: wp.int32,
    v_ref_row: wp.float64,
    cu: wp.vec3d,
    cv: wp.vec3d,
    t: wp.int32,
    params: RasterParams,
) -> wp.uint64:
    """Froxel key of the ray through pixel column ``u`` of a camera row with planar depth ``z``.

    ``cu`` / ``cv`` are the camera's coefficients, ``v_ref_row`` = ``cv[0] · v + cv[1]`` (the row's part of
    v_ref, the same for every ray of the row), ``t`` its time slice. Returns ``EMPTY_KEY`` for invalid depth
    (NaN, <= 0) and ``RANGE_KEY`` for a froxel outside the key's bit fields; neither is ever a valid key.
    """
    if not valid_depth(z):
        return EMPTY_KEY
    w = inverse_depth(z)
    i_f = (cu[0] * wp.float64(u) + cu[1] + cu[2] * w) * params.inv_lateral_scale + wp.float64(0.5) + _IJ_BIAS
    j_f = (v_ref_row + cv[2] * w) * params.inv_lateral_scale + wp.float64(0.5) + _IJ_BIAS
    k_f = params.disparity_per_w * w
    ok = (
        i_f >= wp.float64(0.0) and i_f < _IJ_LIMIT
        and j_f >= wp.float64(0.0) and j_f < _IJ_LIMIT
        and k_f < _K_LIMIT
    )
    if not ok:
        return RANGE_KEY
    return pack_key(wp.int64(wp.floor(i_f)), wp.int64(wp.floor(j_f)), wp.int64(wp.floor(k_f)), wp.int64(t))


@wp.func
def row_of_thread(tid: wp.int32, chunk: wp.int32, params: RasterParams) -> wp.vec3i:
    """(first ray, rays, camera) of the run of ``chunk`` consecutive pixels of one camera row that thread
    ``tid`` of a per-run launch handles (``cameras · height · ceil(width / chunk)`` threads; the last run of a
    row may be shorter).

    One thread per ray for ``chunk = 1`` (CUDA), a loop along the row for a long chunk (the CPU backend, where
    a thread's fixed cost is large next to one ray's work). Walking the threads in order visits the rays
    camera-major (ray index order), or with ``rows_interleaved`` (the default) row v of every camera before
    the next row, so the rays that meet in one froxel (same scene point, different cameras) are processed
    close together in time and their hash slots and CSR positions stay in cache (measured on CPU and CUDA:
    docs/DEVELOPING.md). ``rows_descending`` walks the rows bottom-up where a scene point's row v decreases
    with the camera index at the light field's typical depth (the host decides), so that most froxels receive
    their rays in camera order (on the CPU backend the segment sort then only reads them).
    """
    runs = (params.width + chunk - 1) / chunk
    row = tid / runs
    u0 = (tid - row * runs) * chunk
    c = int(0)
    v = int(0)
    if params.rows_interleaved:
        v = row / params.num_cameras
        c = row - v * params.num_cameras
        if params.rows_descending:
            v = params.height - 1 - v
    else:
        c = row / params.height
        v = row - c * params.height
    return wp.vec3i((c * params.height + v) * params.width + u0, wp.min(chunk, params.width - u0), c)


@wp.kernel
def find_slice_range(keys: wp.array(dtype=wp.uint64), t_lo: wp.int64, t_hi: wp.int64, out: wp.array(dtype=wp.int32)):
    """Binary search of the sorted keys: out = [first froxel with t ≥ t_lo, first froxel with t > t_hi)."""
    n = keys.shape[0]
    for which in range(2):
        bound = time_slice_bound(t_lo)
        if which == 1:
            bound = time_slice_bound(t_hi + wp.int64(1))
        lo = int(0)
        hi = n
        while lo < hi:
            mid = (lo + hi) / 2
            if keys[mid] < bound:
                lo = mid + 1
            else:
                hi = mid
        out[which] = lo


@wp.kernel
def count_invalid_rays(depth: wp.array(dtype=wp.float32), width: wp.int32, chunk: wp.int32, rows_per_camera: wp.int32,
                       counts: wp.array(dtype=wp.int64)):
    """``counts[c] +=`` the invalid rays (:func:`valid_depth`) of camera c in one frame's depth (camera-major
    (N · H · W,)); ``counts`` zeroed by the caller. Thread = a run of ``chunk`` pixels of one image row
    (``N · H · ceil(W / chunk)`` threads: a few pixels each on CUDA, whole rows on the CPU); one atomic per
    run that holds an invalid ray."""
    tid = wp.tid()
    runs = (width + chunk - 1) / chunk
    row = tid / runs
    u0 = (tid - row * runs) * chunk
    u1 = wp.min(u0 + chunk, width)
    base = row * width
    n = wp.int64(0)
    for u in range(u0, u1):
        if not valid_depth(depth[base + u]):
            n += wp.int64(1)
    if n > wp.int64(0):
        wp.atomic_add(counts, row / rows_per_camera, n)
