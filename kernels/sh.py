"""Spherical-harmonic colour per froxel, fitted to its rays by least squares over their directions
(host: :mod:`froxwarp.gaussians`).

The basis, its order and constants are the original 3D Gaussian splatting's (``eval_sh``, also gsplat's):
``colour(d) = Σ_k f_k · Y_k(d) + 0.5`` on the 0–1 display scale, for the unit direction ``d`` from the camera
centre to the point, degrees 0–3 (1, 4, 9, 16 coefficients per channel). A ray's direction comes from its
capture camera (planar array: identity rotation): ``((u − c_x)/f_x, (v − c_y)/f_y, 1)`` normalised.

One thread per froxel: the normal equations ``(BᵀB + λ·n·P) f = Bᵀ(c − 0.5)`` (``P`` = identity without the DC
term, so the ridge ``λ`` damps only the view-dependent terms, scaled by the ray count ``n``) in float64,
solved by Cholesky (a coefficient the rays cannot determine — a degenerate pivot — is dropped and 0); the
residual RMS over the froxel's rays is returned with the coefficients.
"""

from typing import Any

import warp as wp

from .display import Display, ray_value

wp.set_module_options({"enable_backward": False})

MAX_COEFFS = 16
mat16d = wp.types.matrix(shape=(16, 16), dtype=wp.float64)
vec16d = wp.types.vector(length=16, dtype=wp.float64)

SH_C0 = wp.constant(wp.float64(0.28209479177387814))
SH_C1 = wp.constant(wp.float64(0.4886025119029199))
SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)
SH_C3 = (-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658,
         1.445305721320277, -0.5900435899266435)
_C2 = wp.constant(wp.types.vector(length=5, dtype=wp.float64)(*SH_C2))
_C3 = wp.constant(wp.types.vector(length=7, dtype=wp.float64)(*SH_C3))


@wp.func
def sh_basis(d: wp.vec3d) -> vec16d:
    """The 16 real SH basis values of unit direction ``d`` in 3DGS order (degree 0, 1, 2, 3)."""
    x = d[0]
    y = d[1]
    z = d[2]
    xx = x * x
    yy = y * y
    zz = z * z
    b = vec16d()
    b[0] = SH_C0
    b[1] = -SH_C1 * y
    b[2] = SH_C1 * z
    b[3] = -SH_C1 * x
    b[4] = _C2[0] * x * y
    b[5] = _C2[1] * y * z
    b[6] = _C2[2] * (wp.float64(2.0) * zz - xx - yy)
    b[7] = _C2[3] * x * z
    b[8] = _C2[4] * (xx - yy)
    b[9] = _C3[0] * y * (wp.float64(3.0) * xx - yy)
    b[10] = _C3[1] * x * y * z
    b[11] = _C3[2] * y * (wp.float64(4.0) * zz - xx - yy)
    b[12] = _C3[3] * z * (wp.float64(2.0) * zz - wp.float64(3.0) * xx - wp.float64(3.0) * yy)
    b[13] = _C3[4] * x * (wp.float64(4.0) * zz - xx - yy)
    b[14] = _C3[5] * z * (xx - yy)
    b[15] = _C3[6] * x * (xx - wp.float64(3.0) * yy)
    return b


@wp.struct
class RayGeometry:
    """Per capture camera: pinhole intrinsics in pixels (the array's cameras share one orientation)."""

    fx: wp.array(dtype=wp.float64)
    fy: wp.array(dtype=wp.float64)
    cx: wp.array(dtype=wp.float64)
    cy: wp.array(dtype=wp.float64)


@wp.func
def ray_direction(geometry: RayGeometry, cam: wp.int32, pixel: wp.vec2i) -> wp.vec3d:
    d = wp.vec3d((wp.float64(pixel[0]) - geometry.cx[cam]) / geometry.fx[cam],
                 (wp.float64(pixel[1]) - geometry.cy[cam]) / geometry.fy[cam], wp.float64(1.0))
    return wp.normalize(d)


@wp.func
def cholesky_solve(lo: mat16d, keep: vec16d, rhs: vec16d, n: wp.int32) -> vec16d:
    """x with (L Lᵀ) x = rhs for the lower factor ``lo`` of the leading n×n block; coefficients with
    ``keep[i] = 0`` (dropped as degenerate by the factorisation) are 0."""
    y = vec16d()
    for i in range(n):
        if keep[i] != wp.float64(0.0):
            s = rhs[i]
            for k in range(i):
                s -= lo[i, k] * y[k]
            y[i] = s / lo[i, i]
    x = vec16d()
    for ii in range(n):
        i = n - 1 - ii
        if keep[i] != wp.float64(0.0):
            s = y[i]
            for k in range(i + 1, n):
                s -= lo[k, i] * x[k]
            x[i] = s / lo[i, i]
    return x


@wp.func
def ray_basis(geometry: RayGeometry, cam: wp.int32, pixel: wp.vec2i, n: int) -> vec16d:
    """The SH basis of a ray's direction for ``n`` coefficients; the constant term alone for degree 0 or a
    synthetic ray (camera < 0: no direction)."""
    if n > 1 and cam >= 0:
        return sh_basis(ray_direction(geometry, cam, pixel))
    b = vec16d()
    b[0] = SH_C0
    return b


@wp.kernel
def fit_sh(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    display: Display,
    geometry: RayGeometry,
    degree: wp.array(dtype=wp.int32),  # per froxel, 0..3
    ridge: wp.float64,
    coeffs: wp.array3d(dtype=wp.float32),  # (F, 16, 3); unused coefficients written as 0
    rms: wp.array(dtype=wp.float32),  # residual RMS over the froxel's rays, 0–1 scale
):
    f = wp.tid()
    n = (degree[f] + 1) * (degree[f] + 1)
    a = mat16d()
    rhs_r = vec16d()
    rhs_g = vec16d()
    rhs_b = vec16d()
    count = wp.float64(0.0)
    for q in range(offsets[f], offsets[f + 1]):
        c = ray_value(ray_color, q, display) / wp.float64(255.0) - wp.vec3d(0.5, 0.5, 0.5)
        b = ray_basis(geometry, ray_camera[q], ray_pixel[q], n)
        for i in range(n):
            rhs_r[i] += b[i] * c[0]
            rhs_g[i] += b[i] * c[1]
            rhs_b[i] += b[i] * c[2]
            for j in range(n):
                a[i, j] += b[i] * b[j]
        count += wp.float64(1.0)
    for i in range(1, n):
        a[i, i] += ridge * count
    # Cholesky a = L Lᵀ (in place, lower triangle), then the three solves. A pivot that the earlier
    # coefficients already explain (≤ 1e-9 of its diagonal: e.g. cameras on one line cannot tell a
    # horizontal from a vertical gradient) drops its coefficient (set to 0) instead of dividing by ~0.
    keep = vec16d()
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if s > wp.float64(1e-9) * a[j, j] and s > wp.float64(0.0):
            keep[j] = wp.float64(1.0)
            s = wp.sqrt(s)
            a[j, j] = s
            for i in range(j + 1, n):
                t = a[i, j]
                for k in range(j):
                    t -= a[i, k] * a[j, k]
                a[i, j] = t / s
        else:
            a[j, j] = wp.float64(1.0)
            for i in range(j + 1, n):
                a[i, j] = wp.float64(0.0)
    sol_r = cholesky_solve(a, keep, rhs_r, n)
    sol_g = cholesky_solve(a, keep, rhs_g, n)
    sol_b = cholesky_solve(a, keep, rhs_b, n)
    for i in range(MAX_COEFFS):
        coeffs[f, i, 0] = wp.float32(sol_r[i])
        coeffs[f, i, 1] = wp.float32(sol_g[i])
        coeffs[f, i, 2] = wp.float32(sol_b[i])
    err = wp.float64(0.0)
    for q in range(offsets[f], offsets[f + 1]):
        c = ray_value(ray_color, q, display) / wp.float64(255.0) - wp.vec3d(0.5, 0.5, 0.5)
        b = ray_basis(geometry, ray_camera[q], ray_pixel[q], n)
        p = wp.vec3d()
        for i in range(n):
            p += b[i] * wp.vec3d(sol_r[i], sol_g[i], sol_b[i])
        r = c - p
        err += wp.dot(r, r)
    rms[f] = wp.float32(wp.sqrt(err / wp.max(wp.float64(3.0) * count, wp.float64(1.0))))
