"""Structural similarity (SSIM) and squared error of two images, in float64 (host: :mod:`froxwarp.metrics`).

The definition is scikit-image's ``structural_similarity`` with its defaults: a ``(2r + 1)²`` uniform
window with ``reflect`` borders (half-sample symmetric, as ``scipy.ndimage.uniform_filter``: index −1
reads 0, n reads n − 1), sample covariance (``cov_norm`` = N / (N − 1)) and the constants
``c1 = (K1 · L)²``, ``c2 = (K2 · L)²`` computed by the host. Images are ``(H, W, C)`` float64 arrays on
any value scale; launch dimensions are ``(H, W, C)`` except for :func:`column_sums` (one thread per
column, rows added in order: deterministic on every device).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def reflect(i: wp.int32, n: wp.int32) -> wp.int32:
    """Index ``i`` folded into [0, n) with half-sample symmetry (valid while the window radius is < n)."""
    if i < 0:
        return -i - 1
    if i >= n:
        return 2 * n - i - 1
    return i


#: Window sums of (x, y, x², y², x·y) at one pixel and channel.
moments = wp.types.vector(length=5, dtype=wp.float64)


@wp.kernel
def window_rows(
    x: wp.array3d(dtype=wp.float64), y: wp.array3d(dtype=wp.float64), radius: wp.int32,
    sums: wp.array3d(dtype=moments),
):
    """Horizontal window sums of x, y, x², y² and x·y (the first pass of the separable filter)."""
    i, j, c = wp.tid()
    w = x.shape[1]
    acc = moments()
    for d in range(-radius, radius + 1):
        jj = reflect(j + d, w)
        a = x[i, jj, c]
        b = y[i, jj, c]
        acc += moments(a, b, a * a, b * b, a * b)
    sums[i, j, c] = acc


@wp.kernel
def ssim_map(
    sums: wp.array3d(dtype=moments), radius: wp.int32, cov_norm: wp.float64, c1: wp.float64, c2: wp.float64,
    out: wp.array3d(dtype=wp.float64),
):
    """Vertical pass over the row sums, then the SSIM of the window centred on each pixel."""
    i, j, c = wp.tid()
    h = sums.shape[0]
    acc = moments()
    for d in range(-radius, radius + 1):
        acc += sums[reflect(i + d, h), j, c]
    side = wp.float64(2 * radius + 1)
    m = acc / (side * side)
    ux = m[0]
    uy = m[1]
    vx = cov_norm * (m[2] - ux * ux)
    vy = cov_norm * (m[3] - uy * uy)
    vxy = cov_norm * (m[4] - ux * uy)
    two = wp.float64(2.0)
    out[i, j, c] = ((two * ux * uy + c1) * (two * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))


@wp.kernel
def column_sums(
    ssim: wp.array3d(dtype=wp.float64), x: wp.array3d(dtype=wp.float64), y: wp.array3d(dtype=wp.float64),
    mask: wp.array2d(dtype=wp.uint8), crop: wp.int32,
    ssim_sum: wp.array2d(dtype=wp.float64), ssim_n: wp.array(dtype=wp.float64),
    sq_sum: wp.array2d(dtype=wp.float64), sq_n: wp.array(dtype=wp.float64),
):
    """Per column j: Σ SSIM over the valid pixels ``crop`` or more pixels from every border, and
    Σ (x − y)² over all valid pixels, per channel, with the pixel counts (mask 0 = left out)."""
    j = wp.tid()
    h = ssim.shape[0]
    w = ssim.shape[1]
    inside_columns = j >= crop and j < w - crop
    n = wp.float64(0.0)
    nq = wp.float64(0.0)
    for c in range(ssim.shape[2]):
        ssim_sum[j, c] = wp.float64(0.0)
        sq_sum[j, c] = wp.float64(0.0)
    for i in range(h):
        if mask[i, j] != wp.uint8(0):
            nq += wp.float64(1.0)
            inside = inside_columns and i >= crop and i < h - crop
            if inside:
                n += wp.float64(1.0)
            for c in range(ssim.shape[2]):
                d = x[i, j, c] - y[i, j, c]
                sq_sum[j, c] = sq_sum[j, c] + d * d
                if inside:
                    ssim_sum[j, c] = ssim_sum[j, c] + ssim[i, j, c]
    ssim_n[j] = n
    sq_n[j] = nq


@wp.kernel
def unit_from_uint8(image: wp.array2d(dtype=wp.vec3ub), out: wp.array3d(dtype=wp.float64)):
    """8-bit colour → 0–1 float64, rounded through float32 as ``LightField.color_float`` does."""
    i, j, c = wp.tid()
    out[i, j, c] = wp.float64(wp.float32(image[i, j][c]) / wp.float32(255.0))


@wp.kernel
def clipped_unit(image: wp.array2d(dtype=wp.vec3), out: wp.array3d(dtype=wp.float64)):
    """float32 colour clipped to [0, 1] → float64 (renders may overshoot the display range)."""
    i, j, c = wp.tid()
    out[i, j, c] = wp.float64(wp.clamp(image[i, j][c], 0.0, 1.0))
