"""Per-froxel surface classification (one thread per froxel).

Colours are read on the 8-bit sRGB display scale the thresholds are defined on (:class:`Display`):
``255 · value / color_scale`` for display-encoded (sRGB) sources, and ``255 · srgb(value / color_scale)``
for linear sources, with the sRGB transfer curve extended above 1 (the same power law, so HDR values stay
ordered and distinct instead of clipping to 255). All sums are
float64 and two-pass (mean first, then squared deviations), so HDR colours far above 1.0 with tiny
spreads keep their precision (the naive Σx² − (Σx)²/n cancels there). Threads read their own CSR
segment ``[begin, end)`` and write only their own froxel's outputs and their own rays' flags, so the
results are identical run to run and on every device.

Classes (``froxwarp.classification.FroxelClass``): 0 undetermined, 1 lambertian, 2 outlier, 3 non-lambertian.
``ray_outlier[q] = 1`` marks the outlier rays of OUTLIER froxels (0 everywhere else).

The three methods share their steps: a spread test, outlier flagging on per-ray *residuals*
(``paper``/``robust``: the colour itself, :class:`Observed`; ``aware``: the colour minus the froxel's
position fit, :class:`Fitted`), and the verdict on the flagged rays (:func:`settle_outliers`).
"""

from typing import Any

import warp as wp

from .segment import clear_flags, included, segment
from .select import segment_median

wp.set_module_options({"enable_backward": False})

UNDETERMINED = wp.constant(0)
LAMBERTIAN = wp.constant(1)
OUTLIER = wp.constant(2)
NON_LAMBERTIAN = wp.constant(3)

#: 1 / Φ⁻¹(3/4): MAD → standard deviation of a normal distribution.
MAD_TO_SIGMA = wp.constant(wp.float64(1.482602218505602))


@wp.struct
class Thresholds:
    """The paper's parameters, shared by every method: τσ, τz (8-bit scale) and "a few" outliers."""

    tau_sigma: wp.float64
    tau_z: wp.float64
    max_outlier_fraction: wp.float64


@wp.struct
class Outputs:
    """What every classification kernel writes (see ``froxwarp.classification.Classification``)."""

    classes: wp.array(dtype=wp.int32)
    sigma: wp.array(dtype=wp.float32)
    outlier_counts: wp.array(dtype=wp.int32)
    ray_outlier: wp.array(dtype=wp.uint8)


@wp.struct
class Display:
    """How stored ray colours map to the 8-bit sRGB display scale (0–255) of the thresholds."""

    to8: wp.float64  # 255 / color_scale: a display-encoded stored value → 8-bit scale (exact for uint8)
    to_unit: wp.float64  # 1 / color_scale: a linear stored value → 0–1
    linear: wp.int32  # 1: linear radiance, sRGB-encoded (extended above 1) before scaling to 255


@wp.func
def srgb_encode(x: wp.float64) -> wp.float64:
    """The sRGB transfer function (IEC 61966-2-1) of a linear value ≥ 0, continued as its power law above 1."""
    if x <= wp.float64(0.0031308):
        return wp.float64(12.92) * x
    return wp.float64(1.055) * wp.pow(x, wp.float64(1.0 / 2.4)) - wp.float64(0.055)


@wp.func
def encode_display(v: wp.vec3d, linear: wp.int32) -> wp.vec3d:
    """A 0–1 colour on the 8-bit display scale (sRGB-encoded first when ``linear``)."""
    if linear != 0:
        return wp.vec3d(srgb_encode(v[0]), srgb_encode(v[1]), srgb_encode(v[2])) * wp.float64(255.0)
    return v * wp.float64(255.0)


@wp.func
def ray_value(ray_color: wp.array2d(dtype=Any), q: wp.int32, display: Display) -> wp.vec3d:
    raw = wp.vec3d(wp.float64(ray_color[q, 0]), wp.float64(ray_color[q, 1]), wp.float64(ray_color[q, 2]))
    if display.linear != 0:
        return encode_display(raw * display.to_unit, 1)
    return raw * display.to8


@wp.func
def vmax(v: wp.vec3d) -> wp.float64:
    return wp.max(v[0], wp.max(v[1], v[2]))


@wp.func
def vabs(v: wp.vec3d) -> wp.vec3d:
    return wp.vec3d(wp.abs(v[0]), wp.abs(v[1]), wp.abs(v[2]))


@wp.func
def moments(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    ray_outlier: wp.array(dtype=wp.uint8),
    skip_flagged: wp.bool,
):
    """(mean, population variance per channel, rays used) over the rays not flagged (all if not skip_flagged)."""
    s = wp.vec3d()
    m = wp.int32(0)
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            s += ray_value(ray_color, q, display)
            m += 1
    mean = s / wp.float64(wp.max(m, 1))
    ss = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            d = ray_value(ray_color, q, display) - mean
            ss += wp.cw_mul(d, d)
    return mean, ss / wp.float64(wp.max(m, 1)), m


# -- steps shared by the methods -------------------------------------------------------------------------


@wp.func
def undetermined(f: wp.int32, n: wp.int32, out: Outputs) -> wp.bool:
    """Start froxel ``f`` (no outliers yet); one of fewer than 2 rays is UNDETERMINED with σ = 0."""
    out.outlier_counts[f] = 0
    if n < 2:
        out.classes[f] = UNDETERMINED
        out.sigma[f] = wp.float32(0.0)
        return True
    return False


@wp.func
def spread_test(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    tau_sigma: wp.float64,
    f: wp.int32,
    out: Outputs,
):
    """``paper``/``robust`` lambertian test, σ = max-channel population std ≤ τσ (σ is stored).

    Returns (mean colour, σ, decided): decided when the froxel is UNDETERMINED or LAMBERTIAN.
    """
    if undetermined(f, end - begin, out):
        return wp.vec3d(), wp.float64(0.0), True
    mean, var, m = moments(ray_color, begin, end, display, out.ray_outlier, False)
    sig = wp.sqrt(vmax(var))
    out.sigma[f] = wp.float32(sig)
    if sig <= tau_sigma:
        out.classes[f] = LAMBERTIAN
        return mean, sig, True
    return mean, sig, False


@wp.func
def few_outliers(k: wp.int32, n: wp.int32, fraction: wp.float64) -> wp.bool:
    """k flagged of n rays are "a few": 1 ≤ k ≤ max(1, ⌊fraction · n⌋), and at least 2 rays remain."""
    return k >= 1 and k <= wp.max(1, wp.int32(wp.floor(fraction * wp.float64(n)))) and n - k >= 2


@wp.func
def settle_outliers(f: wp.int32, begin: wp.int32, end: wp.int32, k: wp.int32, accepted: wp.bool, out: Outputs):
    """OUTLIER with its k flagged rays when the remaining rays passed, else NON_LAMBERTIAN (flags cleared)."""
    if accepted:
        out.classes[f] = OUTLIER
        out.outlier_counts[f] = k
        return
    clear_flags(out.ray_outlier, begin, end)
    out.classes[f] = NON_LAMBERTIAN


@wp.struct
class Observed:
    """Residuals of ``paper``/``robust``: a ray's colour as observed (8-bit scale)."""

    display: Display


@wp.func
def residual(ray_color: wp.array2d(dtype=Any), q: wp.int32, model: Observed) -> wp.vec3d:
    return ray_value(ray_color, q, model.display)


@wp.func
def residual_median(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    model: Any,
    ch: wp.int32,
    center: wp.float64,
    absolute: wp.bool,
    scratch: wp.array(dtype=wp.float32),
) -> wp.float64:
    """Median of residual channel ``ch``, or with ``absolute`` of |residual channel − center|, over the segment."""
    for q in range(begin, end):
        r = residual(ray_color, q, model)[ch]
        if absolute:
            r = wp.abs(r - center)
        scratch[q] = wp.float32(r)
    return segment_median(scratch, begin, end - begin)


@wp.func
def median_mad(
    ray_color: wp.array2d(dtype=Any), begin: wp.int32, end: wp.int32, model: Any, scratch: wp.array(dtype=wp.float32)
):
    """(per-channel median of the residuals, largest per-channel MAD about it)."""
    med = wp.vec3d()
    mad = wp.vec3d()
    for ch in range(3):
        med[ch] = residual_median(ray_color, begin, end, model, ch, wp.float64(0.0), False, scratch)
        mad[ch] = residual_median(ray_color, begin, end, model, ch, med[ch], True, scratch)
    return med, vmax(mad)


@wp.func
def flag_outliers(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    model: Any,
    center: wp.vec3d,
    threshold: wp.float64,
    ray_outlier: wp.array(dtype=wp.uint8),
) -> wp.int32:
    """Flag the rays whose max-channel |residual − center| exceeds ``threshold``; returns how many."""
    k = wp.int32(0)
    for q in range(begin, end):
        if vmax(vabs(residual(ray_color, q, model) - center)) > threshold:
            ray_outlier[q] = wp.uint8(1)
            k += 1
    return k


@wp.func
def color_outlier_test(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    center: wp.vec3d,
    threshold: wp.float64,
    th: Thresholds,
    f: wp.int32,
    out: Outputs,
):
    """``paper``/``robust`` outlier test: the colours beyond ``threshold`` of ``center`` are OUTLIER rays if
    they are a few and the remaining rays pass the spread test on their own."""
    k = flag_outliers(ray_color, begin, end, Observed(display=display), center, threshold, out.ray_outlier)
    accepted = False
    if few_outliers(k, end - begin, th.max_outlier_fraction):
        mean_in, var_in, m_in = moments(ray_color, begin, end, display, out.ray_outlier, True)
        accepted = wp.sqrt(vmax(var_in)) <= th.tau_sigma
    settle_outliers(f, begin, end, k, accepted, out)


# -- paper and robust ------------------------------------------------------------------------------------


@wp.kernel
def classify_paper(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    th: Thresholds,
    out: Outputs,
):
    """The paper's rule: σ = max-channel population std; z_q = max-channel |c_q − μ| / s (s = sample std)."""
    f = wp.tid()
    begin, end = segment(offsets, f)
    mean, sig, decided = spread_test(ray_color, begin, end, display, th.tau_sigma, f, out)
    if decided:
        return
    n = end - begin
    s = sig * wp.sqrt(wp.float64(n) / wp.float64(n - 1))
    color_outlier_test(ray_color, begin, end, display, mean, th.tau_z * s, th, f, out)


@wp.kernel
def classify_robust(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    th: Thresholds,
    scratch: wp.array(dtype=wp.float32),
    out: Outputs,
):
    """Lambertian test as the paper; outliers by median/MAD: dev_q = max-channel |c_q − median| >
    max(τz · 1.4826 · max-channel MAD, τσ) (no masking, no (n−1)/√n bound)."""
    f = wp.tid()
    begin, end = segment(offsets, f)
    mean, sig, decided = spread_test(ray_color, begin, end, display, th.tau_sigma, f, out)
    if decided:
        return
    med, mad = median_mad(ray_color, begin, end, Observed(display=display), scratch)
    threshold = wp.max(th.tau_z * (MAD_TO_SIGMA * mad), th.tau_sigma)
    color_outlier_test(ray_color, begin, end, display, med, threshold, th, f, out)


# -- noise- and position-aware ("aware") ---------------------------------------------------------------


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


#: The quadratic fit's regressors (u, v, u², u·v, v²) and their normal matrix.
vec5d = wp.types.vector(length=5, dtype=wp.float64)
mat55d = wp.types.matrix(shape=(5, 5), dtype=wp.float64)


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
def inverse22(a: wp.mat22d) -> wp.mat22d:
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    inv = wp.float64(1.0) / det
    return wp.mat22d(a[1, 1] * inv, -a[0, 1] * inv, -a[1, 0] * inv, a[0, 0] * inv)


@wp.func
def perp_position(fit: PositionFit, p: wp.vec2d, c: wp.vec2d) -> wp.vec2d:
    return (p - fit.p_mean) - fit.proj * (c - fit.c_mean)


@wp.func
def quadratic_terms(pp: wp.vec2d) -> wp.vec3d:
    return wp.vec3d(pp[0] * pp[0], pp[0] * pp[1], pp[1] * pp[1])


@wp.func
def cholesky5(a: mat55d) -> mat55d:
    """Lower Cholesky factor of a symmetric positive definite 5×5 matrix."""
    lo = mat55d()
    for j in range(5):
        d = a[j, j]
        for k in range(j):
            d -= lo[j, k] * lo[j, k]
        d = wp.sqrt(d)
        lo[j, j] = d
        for i in range(j + 1, 5):
            t = a[i, j]
            for k in range(j):
                t -= lo[i, k] * lo[j, k]
            lo[i, j] = t / d
    return lo


@wp.func
def cholesky5_solve(lo: mat55d, b: vec5d) -> vec5d:
    """x with (lo loᵀ) x = b."""
    y = vec5d()
    for i in range(5):
        t = b[i]
        for k in range(i):
            t -= lo[i, k] * y[k]
        y[i] = t / lo[i, i]
    x = vec5d()
    for r in range(5):
        i = 4 - r
        t = y[i]
        for k in range(i + 1, 5):
            t -= lo[k, i] * x[k]
        x[i] = t / lo[i, i]
    return x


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


@wp.func
def residual(ray_color: wp.array2d(dtype=Any), q: wp.int32, model: Fitted) -> wp.vec3d:
    fit = model.fit
    pp = perp_position(fit, ray_position(model.geom, q), ray_camera_xy(model.geom, q))
    qq = quadratic_terms(pp) - fit.q_mean
    return (ray_value(ray_color, q, model.display) - fit.mean - fit.bu * pp[0] - fit.bv * pp[1]
            - fit.buu * qq[0] - fit.buv * qq[1] - fit.bvv * qq[2])


@wp.func
def residual_spread(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    model: Fitted,
    ray_outlier: wp.array(dtype=wp.uint8),
    skip_flagged: wp.bool,
):
    """(unbiased residual variance s² per channel, its degrees of freedom m − npar) over the rays the
    model was fitted to."""
    rss = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            r = residual(ray_color, q, model)
            rss += wp.cw_mul(r, r)
    dof = wp.float64(model.fit.m) - model.fit.npar
    return rss / dof, dof


@wp.func
def chi2_ratio(dof: wp.float64, z: wp.float64) -> wp.float64:
    """χ²_dof quantile / dof at the normal quantile z (Wilson–Hilferty approximation)."""
    a = wp.float64(2.0) / (wp.float64(9.0) * dof)
    t = wp.float64(1.0) - a + z * wp.sqrt(a)
    t = wp.max(t, wp.float64(0.0))
    return t * t * t


@wp.func
def within_noise(s2: wp.vec3d, dof: wp.float64, tau_sigma: wp.float64, params: AwareParams) -> wp.bool:
    """``aware`` lambertian test: every channel's s² ≤ τσ² + σ_n² · χ²_dof(1 − α/3) / dof."""
    return vmax(s2) <= tau_sigma * tau_sigma + params.noise_var * chi2_ratio(dof, params.z_alpha)


@wp.kernel
def classify_aware(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    geom: RayGeometry,
    th: Thresholds,
    params: AwareParams,
    estimate_only: wp.int32,
    scratch: wp.array(dtype=wp.float32),
    out: Outputs,
    resid_var: wp.array(dtype=wp.float32),
    resid_dof: wp.array(dtype=wp.float32),
):
    """Residual spread after the sub-froxel position fit, tested per channel against
    τσ² + σ_n² · χ²_dof(1 − α/3) / dof (z_alpha = Φ⁻¹(1 − α/3)).

    ``resid_var`` = channel-mean unbiased residual variance and ``resid_dof`` its (effective) degrees of
    freedom, for the noise estimator; with ``estimate_only`` the kernel stops there.
    """
    f = wp.tid()
    begin, end = segment(offsets, f)
    n = end - begin
    if undetermined(f, n, out):
        resid_var[f] = wp.float32(0.0)
        resid_dof[f] = wp.float32(0.0)
        return
    model = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, False, params, True)
    s2, dof = residual_spread(ray_color, begin, end, model, out.ray_outlier, False)
    resid_var[f] = wp.float32((s2[0] + s2[1] + s2[2]) / wp.float64(3.0))
    resid_dof[f] = wp.float32(dof)
    out.sigma[f] = wp.float32(wp.sqrt(vmax(s2)))
    if estimate_only != 0:
        return
    if within_noise(s2, dof, th.tau_sigma, params):
        out.classes[f] = LAMBERTIAN
        return
    # outliers are flagged on the residuals of the linear fit: curvature terms could bend towards a lone
    # bright ray where the rays' positions take few distinct values; the refit without them may curve again
    if n >= params.quadratic_min_rays:
        model = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, False, params, False)
    med, mad = median_mad(ray_color, begin, end, model, scratch)
    scale = wp.max(MAD_TO_SIGMA * mad, wp.sqrt(params.noise_var))
    k = flag_outliers(ray_color, begin, end, model, med, wp.max(th.tau_z * scale, th.tau_sigma), out.ray_outlier)
    accepted = False
    if few_outliers(k, n, th.max_outlier_fraction):
        model_in = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, True, params, True)
        s2_in, dof_in = residual_spread(ray_color, begin, end, model_in, out.ray_outlier, True)
        accepted = dof_in > wp.float64(0.5) and within_noise(s2_in, dof_in, th.tau_sigma, params)
    settle_outliers(f, begin, end, k, accepted, out)


@wp.kernel
def noise_samples(
    resid_var: wp.array(dtype=wp.float32),
    resid_dof: wp.array(dtype=wp.float32),
    mean_color: wp.array(dtype=wp.vec3f),
    display: Display,
    min_dof: wp.float32,
    z_quantile: wp.float64,
    relaxed: wp.bool,
    num_froxels: wp.int32,
    threads: wp.int32,
    samples: wp.array(dtype=wp.float64),
    used: wp.array(dtype=wp.int64),
):
    """Per-froxel noise samples s² / q_ν of :func:`froxwarp.classification.estimate_noise_sigma` (+inf where a
    froxel is left out; grid-stride over ``num_froxels``, ``used[0]`` += the samples kept).

    Kept: ``resid_dof >= min_dof`` and every mean channel within [8, 247] on the 8-bit display scale (no
    upper bound for linear sources: scene-referred values are not clipped at white), or with
    ``relaxed`` any froxel with ``resid_dof >= 1``. q_ν = Wilson–Hilferty quantile of χ²_ν / ν, ν = 3 dof.
    """
    t = wp.tid()
    kept = wp.int64(0)
    lo = wp.float64(8.0)
    hi = wp.float64(247.0)
    if display.linear != 0:
        hi = wp.float64(wp.inf)
    for f in range(t, num_froxels, threads):
        dof = resid_dof[f]
        ok = dof >= wp.float32(1.0)
        if not relaxed:
            c = mean_color[f]
            m = encode_display(wp.vec3d(wp.float64(c[0]), wp.float64(c[1]), wp.float64(c[2])), display.linear)
            m0 = m[0]
            m1 = m[1]
            m2 = m[2]
            ok = (dof >= min_dof and m0 >= lo and m0 <= hi and m1 >= lo and m1 <= hi and m2 >= lo and m2 <= hi)
        value = wp.float64(wp.inf)
        if ok:
            nu = wp.float64(3.0) * wp.float64(dof)
            a = wp.float64(2.0) / (wp.float64(9.0) * nu)
            q = wp.max(wp.float64(1.0) - a + z_quantile * wp.sqrt(a), wp.float64(1e-3))
            value = wp.float64(resid_var[f]) / (q * q * q)
            kept += wp.int64(1)
        samples[f] = value
    if kept != wp.int64(0):
        wp.atomic_add(used, 0, kept)

