"""The aware classifier's colour model over a froxel's footprint: a ridge fit of each ray's colour on its
scene point's position inside the froxel (plane, and quadratic terms where the froxel has enough rays).

A ray's position is its scene point in reference-camera pixels (``froxwarp.grid.FroxelGrid.camera_coefficients``);
where the camera positions explain a position component (planar arrays: sub-pixel offset ≈ linear in the
camera), that component's camera-explained part is left out, so a colour change linear in the camera
position (view dependence) is not absorbed as texture. Host side: :mod:`froxwarp.classification`.
"""

from typing import Any

import warp as wp

from .display import Display, ray_value
from .linalg import cholesky5, cholesky5_solve, inverse22, mat55d, vec5d
from .segment import included

wp.set_module_options({"enable_backward": False})


@wp.struct
class RayGeometry:
    """Where each ray sits: its camera, pixel and depth, per-camera reference-pixel coefficients
    (``froxwarp.grid.FroxelGrid.camera_coefficients``) and camera positions in the array plane."""

    coef_u: wp.array(dtype=wp.vec3d)
    coef_v: wp.array(dtype=wp.vec3d)
    cam_xy: wp.array(dtype=wp.vec2d)
    ray_camera: wp.array(dtype=wp.int32)
    ray_pixel: wp.array(dtype=wp.vec2i)
    ray_depth: wp.array(dtype=wp.float32)


@wp.struct
class AwareParams:
    """``aware`` only: noise variance σ_n², normal quantile z of 1 − α/3, and the position-fit settings."""

    noise_var: wp.float64
    z_alpha: wp.float64
    fit_min_rays: wp.int32
    quadratic_min_rays: wp.int32
    ridge: wp.float64
    min_r2: wp.float64


@wp.func
def ray_position(geom: RayGeometry, q: wp.int32) -> wp.vec2d:
    """The ray's scene point in reference-camera pixels (u_ref, v_ref) (see kernels/stats.py)."""
    c = geom.ray_camera[q]
    px = geom.ray_pixel[q]
    w = wp.float64(1.0) / wp.float64(geom.ray_depth[q])
    cu = geom.coef_u[c]
    cv = geom.coef_v[c]
    return wp.vec2d(cu[0] * wp.float64(px[0]) + cu[1] + cu[2] * w, cv[0] * wp.float64(px[1]) + cv[1] + cv[2] * w)


@wp.func
def ray_camera_xy(geom: RayGeometry, q: wp.int32) -> wp.vec2d:
    return geom.cam_xy[geom.ray_camera[q]]


@wp.struct
class PositionFit:
    """Per-channel colour model of a froxel: ``x = mean + bu · p⊥[0] + bv · p⊥[1]`` (linear), plus
    ``buu · (p⊥[0]² − q̄[0]) + buv · (p⊥[0]·p⊥[1] − q̄[1]) + bvv · (p⊥[1]² − q̄[2])`` (quadratic fit;
    zero coefficients otherwise).

    ``p⊥ = (p − p̄) − proj · (c − c̄)`` is the ray's position inside the froxel (p, reference pixels).
    Where the camera positions (c) explain at least ``min_r2`` of a position component's variance,
    that component is ambiguous (a colour change along it could be texture or view) and its
    camera-explained part is removed (that row of ``proj``), so the slope cannot absorb a colour change
    linear in the camera position there; elsewhere ``proj`` is 0 and the full position is used.
    """

    mean: wp.vec3d
    p_mean: wp.vec2d
    c_mean: wp.vec2d
    proj: wp.mat22d
    bu: wp.vec3d
    bv: wp.vec3d
    q_mean: wp.vec3d
    buu: wp.vec3d
    buv: wp.vec3d
    bvv: wp.vec3d
    m: wp.int32
    npar: wp.float64


@wp.struct
class Fitted:
    """Residuals of ``aware``: a ray's colour (8-bit scale) minus the froxel's position fit at the ray."""

    display: Display
    geom: RayGeometry
    fit: PositionFit


@wp.func
def perp_position(fit: PositionFit, p: wp.vec2d, c: wp.vec2d) -> wp.vec2d:
    return (p - fit.p_mean) - fit.proj * (c - fit.c_mean)


@wp.func
def quadratic_terms(pp: wp.vec2d) -> wp.vec3d:
    return wp.vec3d(pp[0] * pp[0], pp[0] * pp[1], pp[1] * pp[1])


@wp.func
def position_fit(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    geom: RayGeometry,
    ray_outlier: wp.array(dtype=wp.uint8),
    skip_flagged: wp.bool,
    params: AwareParams,
    allow_quadratic: wp.bool,
) -> Fitted:
    """Least-squares :class:`PositionFit` over the (unflagged) rays, as a :class:`Fitted` residual model.

    With fewer than ``fit_min_rays`` rays no slope is fitted (npar = 1). Otherwise the slopes are a
    ridge regression on p⊥ (``ridge · m`` px² added to the 2×2 normal matrix), and npar = 1 +
    tr(S (S + λ)⁻¹), its effective number of parameters (3 for well-spread positions, → 1 when the
    positions are fully explained by the camera positions). With at least ``quadratic_min_rays`` rays
    (and ``allow_quadratic``) the regression also has the centred quadratic terms of p⊥ (u², u·v, v²;
    a 5×5 ridge system solved by Cholesky, npar up to 6): a texture edge or a pixel filter's curvature across the froxel's
    footprint is a function of position too, and a straight plane leaves it in the residual.
    """
    fit = PositionFit()
    zero = wp.float64(0.0)
    sc = wp.vec3d()
    sp = wp.vec2d()
    scam = wp.vec2d()
    m = wp.int32(0)
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            sc += ray_value(ray_color, q, display)
            sp += ray_position(geom, q)
            scam += ray_camera_xy(geom, q)
            m += 1
    inv_m = wp.float64(1.0) / wp.float64(wp.max(m, 1))
    fit.mean = sc * inv_m
    fit.p_mean = sp * inv_m
    fit.c_mean = scam * inv_m
    fit.proj = wp.mat22d(zero, zero, zero, zero)
    fit.bu = wp.vec3d()
    fit.bv = wp.vec3d()
    fit.q_mean = wp.vec3d()
    fit.buu = wp.vec3d()
    fit.buv = wp.vec3d()
    fit.bvv = wp.vec3d()
    fit.m = m
    fit.npar = wp.float64(1.0)
    if m < params.fit_min_rays:
        return Fitted(display=display, geom=geom, fit=fit)
    # position explained by camera position: proj = S_pc (S_cc + ε)⁻¹
    s_pc = wp.mat22d(zero, zero, zero, zero)
    s_cc = wp.mat22d(zero, zero, zero, zero)
    s_pp0 = wp.mat22d(zero, zero, zero, zero)
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            dp = ray_position(geom, q) - fit.p_mean
            dc = ray_camera_xy(geom, q) - fit.c_mean
            s_pc += wp.outer(dp, dc)
            s_cc += wp.outer(dc, dc)
            s_pp0 += wp.outer(dp, dp)
    eps = wp.float64(1e-9) * wp.float64(m)
    proj = s_pc * inverse22(s_cc + wp.mat22d(eps, zero, zero, eps))
    explained = proj * wp.transpose(s_pc)  # diagonal: variance of each position component the cameras explain
    keep_u = wp.float64(0.0)
    keep_v = wp.float64(0.0)
    if explained[0, 0] >= params.min_r2 * s_pp0[0, 0]:
        keep_u = wp.float64(1.0)
    if explained[1, 1] >= params.min_r2 * s_pp0[1, 1]:
        keep_v = wp.float64(1.0)
    fit.proj = wp.mat22d(proj[0, 0] * keep_u, proj[0, 1] * keep_u, proj[1, 0] * keep_v, proj[1, 1] * keep_v)
    lam = params.ridge * wp.float64(m)
    if allow_quadratic and m >= params.quadratic_min_rays:
        fit = fit_quadratic(fit, ray_color, begin, end, display, geom, ray_outlier, skip_flagged, lam)
        return Fitted(display=display, geom=geom, fit=fit)
    # colour slopes on p⊥
    s_pp = wp.mat22d(zero, zero, zero, zero)
    suc = wp.vec3d()
    svc = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            pp = perp_position(fit, ray_position(geom, q), ray_camera_xy(geom, q))
            d = ray_value(ray_color, q, display) - fit.mean
            s_pp += wp.outer(pp, pp)
            suc += d * pp[0]
            svc += d * pp[1]
    inv = inverse22(s_pp + wp.mat22d(lam, zero, zero, lam))
    fit.bu = suc * inv[0, 0] + svc * inv[0, 1]
    fit.bv = suc * inv[1, 0] + svc * inv[1, 1]
    t = s_pp * inv
    fit.npar = wp.float64(1.0) + t[0, 0] + t[1, 1]
    return Fitted(display=display, geom=geom, fit=fit)


@wp.func
def fit_quadratic(
    fit: PositionFit,
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    geom: RayGeometry,
    ray_outlier: wp.array(dtype=wp.uint8),
    skip_flagged: wp.bool,
    lam: wp.float64,
) -> PositionFit:
    """``fit`` with the ridge regression of the colour on (p⊥, centred quadratic terms of p⊥)."""
    sq = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            sq += quadratic_terms(perp_position(fit, ray_position(geom, q), ray_camera_xy(geom, q)))
    fit.q_mean = sq / wp.float64(fit.m)
    s = mat55d()
    b0 = vec5d()
    b1 = vec5d()
    b2 = vec5d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            pp = perp_position(fit, ray_position(geom, q), ray_camera_xy(geom, q))
            qq = quadratic_terms(pp) - fit.q_mean
            z = vec5d(pp[0], pp[1], qq[0], qq[1], qq[2])
            d = ray_value(ray_color, q, display) - fit.mean
            s += wp.outer(z, z)
            b0 += z * d[0]
            b1 += z * d[1]
            b2 += z * d[2]
    lo = cholesky5(s + wp.identity(n=5, dtype=wp.float64) * lam)
    x0 = cholesky5_solve(lo, b0)
    x1 = cholesky5_solve(lo, b1)
    x2 = cholesky5_solve(lo, b2)
    fit.bu = wp.vec3d(x0[0], x1[0], x2[0])
    fit.bv = wp.vec3d(x0[1], x1[1], x2[1])
    fit.buu = wp.vec3d(x0[2], x1[2], x2[2])
    fit.buv = wp.vec3d(x0[3], x1[3], x2[3])
    fit.bvv = wp.vec3d(x0[4], x1[4], x2[4])
    trace = wp.float64(0.0)  # tr(S (S + λ)⁻¹) = Σ_i ((S + λ)⁻¹ S)_ii
    for i in range(5):
        col = vec5d()
        for j in range(5):
            col[j] = s[j, i]
        trace += cholesky5_solve(lo, col)[i]
    fit.npar = wp.float64(1.0) + trace
    return fit
