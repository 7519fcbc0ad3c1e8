"""Per-froxel surface classification (one thread per froxel) and the majority material of a froxel.

Colours are read on the 8-bit scale: ``value · to8`` with ``to8 = 255 / color_scale``. All sums are
float64 and two-pass (mean first, then squared deviations), so HDR colours far above 1.0 with tiny
spreads keep their precision (the naive Σx² − (Σx)²/n cancels there). Threads read their own CSR
segment ``[begin, end)`` and write only their own froxel's outputs and their own rays' flags, so the
results are identical run to run and on every device.

Classes (``froxwarp.classify.FroxelClass``): 0 undetermined, 1 lambertian, 2 outlier, 3 non-lambertian.
``ray_outlier[q] = 1`` marks the outlier rays of OUTLIER froxels (0 everywhere else).
"""

from typing import Any

import warp as wp

from .select import heap_sort, segment_median

wp.set_module_options({"enable_backward": False})

UNDETERMINED = wp.constant(0)
LAMBERTIAN = wp.constant(1)
OUTLIER = wp.constant(2)
NON_LAMBERTIAN = wp.constant(3)

#: 1 / Φ⁻¹(3/4): MAD → standard deviation of a normal distribution.
MAD_TO_SIGMA = wp.constant(wp.float64(1.482602218505602))


@wp.func
def ray_value(ray_color: wp.array2d(dtype=Any), q: wp.int32, to8: wp.float64) -> wp.vec3d:
    return wp.vec3d(wp.float64(ray_color[q, 0]), wp.float64(ray_color[q, 1]), wp.float64(ray_color[q, 2])) * to8


@wp.func
def vmax(v: wp.vec3d) -> wp.float64:
    return wp.max(v[0], wp.max(v[1], v[2]))


@wp.func
def vabs(v: wp.vec3d) -> wp.vec3d:
    return wp.vec3d(wp.abs(v[0]), wp.abs(v[1]), wp.abs(v[2]))


@wp.func
def included(ray_outlier: wp.array(dtype=wp.uint8), q: wp.int32, use_mask: wp.int32) -> wp.bool:
    return use_mask == 0 or ray_outlier[q] == wp.uint8(0)


@wp.func
def moments(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    to8: wp.float64,
    ray_outlier: wp.array(dtype=wp.uint8),
    use_mask: wp.int32,
):
    """(mean, population variance per channel, rays used) over the rays not flagged (all if use_mask = 0)."""
    s = wp.vec3d()
    m = wp.int32(0)
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            s += ray_value(ray_color, q, to8)
            m += 1
    mean = s / wp.float64(wp.max(m, 1))
    ss = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            d = ray_value(ray_color, q, to8) - mean
            ss += wp.cw_mul(d, d)
    return mean, ss / wp.float64(wp.max(m, 1)), m


@wp.func
def few_rays(n: wp.int32, fraction: wp.float64) -> wp.int32:
    """"A few" of n rays: max(1, floor(fraction · n))."""
    return wp.max(1, wp.int32(wp.floor(fraction * wp.float64(n))))


@wp.func
def clear_flags(ray_outlier: wp.array(dtype=wp.uint8), begin: wp.int32, end: wp.int32):
    for q in range(begin, end):
        ray_outlier[q] = wp.uint8(0)


@wp.kernel
def classify_paper(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    to8: wp.float64,
    tau_sigma: wp.float64,
    tau_z: wp.float64,
    max_outlier_fraction: wp.float64,
    classes: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    outlier_counts: wp.array(dtype=wp.int32),
    ray_outlier: wp.array(dtype=wp.uint8),
):
    """The paper's rule: σ = max-channel population std; z_q = max-channel |c_q − μ| / s (s = sample std)."""
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    n = end - begin
    outlier_counts[f] = 0
    if n < 2:
        classes[f] = UNDETERMINED
        sigma[f] = wp.float32(0.0)
        return
    mean, var, m = moments(ray_color, begin, end, to8, ray_outlier, 0)
    sig = wp.sqrt(vmax(var))
    sigma[f] = wp.float32(sig)
    if sig <= tau_sigma:
        classes[f] = LAMBERTIAN
        return
    s = sig * wp.sqrt(wp.float64(n) / wp.float64(n - 1))
    k = wp.int32(0)
    for q in range(begin, end):
        dev = vmax(vabs(ray_value(ray_color, q, to8) - mean))
        if dev > tau_z * s:
            ray_outlier[q] = wp.uint8(1)
            k += 1
    if k >= 1 and k <= few_rays(n, max_outlier_fraction) and n - k >= 2:
        mean_in, var_in, m_in = moments(ray_color, begin, end, to8, ray_outlier, 1)
        if wp.sqrt(vmax(var_in)) <= tau_sigma:
            classes[f] = OUTLIER
            outlier_counts[f] = k
            return
    clear_flags(ray_outlier, begin, end)
    classes[f] = NON_LAMBERTIAN


@wp.func
def channel_median(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    to8: wp.float64,
    ch: wp.int32,
    center: wp.float64,
    absolute: wp.int32,
    scratch: wp.array(dtype=wp.float32),
) -> wp.float64:
    """Median of channel ``ch`` (absolute = 0) or of |channel − center| (absolute = 1) over the segment."""
    for q in range(begin, end):
        v = wp.float64(ray_color[q, ch]) * to8
        if absolute != 0:
            v = wp.abs(v - center)
        scratch[q] = wp.float32(v)
    return segment_median(scratch, begin, end - begin)


@wp.kernel
def classify_robust(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    to8: wp.float64,
    tau_sigma: wp.float64,
    tau_z: wp.float64,
    max_outlier_fraction: wp.float64,
    scratch: wp.array(dtype=wp.float32),
    classes: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    outlier_counts: wp.array(dtype=wp.int32),
    ray_outlier: wp.array(dtype=wp.uint8),
):
    """Lambertian test as the paper; outliers by median/MAD: dev_q = max-channel |c_q − median| >
    max(τz · 1.4826 · max-channel MAD, τσ) (no masking, no (n−1)/√n bound)."""
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    n = end - begin
    outlier_counts[f] = 0
    if n < 2:
        classes[f] = UNDETERMINED
        sigma[f] = wp.float32(0.0)
        return
    mean, var, m = moments(ray_color, begin, end, to8, ray_outlier, 0)
    sig = wp.sqrt(vmax(var))
    sigma[f] = wp.float32(sig)
    if sig <= tau_sigma:
        classes[f] = LAMBERTIAN
        return
    med0 = channel_median(ray_color, begin, end, to8, 0, wp.float64(0.0), 0, scratch)
    med1 = channel_median(ray_color, begin, end, to8, 1, wp.float64(0.0), 0, scratch)
    med2 = channel_median(ray_color, begin, end, to8, 2, wp.float64(0.0), 0, scratch)
    mad0 = channel_median(ray_color, begin, end, to8, 0, med0, 1, scratch)
    mad1 = channel_median(ray_color, begin, end, to8, 1, med1, 1, scratch)
    mad2 = channel_median(ray_color, begin, end, to8, 2, med2, 1, scratch)
    med = wp.vec3d(med0, med1, med2)
    scale = MAD_TO_SIGMA * wp.max(mad0, wp.max(mad1, mad2))
    threshold = wp.max(tau_z * scale, tau_sigma)
    k = wp.int32(0)
    for q in range(begin, end):
        dev = vmax(vabs(ray_value(ray_color, q, to8) - med))
        if dev > threshold:
            ray_outlier[q] = wp.uint8(1)
            k += 1
    if k >= 1 and k <= few_rays(n, max_outlier_fraction) and n - k >= 2:
        mean_in, var_in, m_in = moments(ray_color, begin, end, to8, ray_outlier, 1)
        if wp.sqrt(vmax(var_in)) <= tau_sigma:
            classes[f] = OUTLIER
            outlier_counts[f] = k
            return
    clear_flags(ray_outlier, begin, end)
    classes[f] = NON_LAMBERTIAN


# -- noise- and position-aware ("aware") ---------------------------------------------------------------


@wp.func
def ray_position(
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    q: wp.int32,
) -> wp.vec2d:
    """The ray's scene point in reference-camera pixels (u_ref, v_ref) (see kernels/stats.py)."""
    c = ray_camera[q]
    px = ray_pixel[q]
    w = wp.float64(1.0) / wp.float64(ray_depth[q])
    cu = coef_u[c]
    cv = coef_v[c]
    return wp.vec2d(cu[0] * wp.float64(px[0]) + cu[1] + cu[2] * w, cv[0] * wp.float64(px[1]) + cv[1] + cv[2] * w)


@wp.struct
class PositionFit:
    """Per-channel colour model of a froxel: ``x = mean + bu · p⊥[0] + bv · p⊥[1]``.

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
    m: wp.int32
    npar: wp.float64


@wp.func
def inverse22(a: wp.mat22d) -> wp.mat22d:
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    inv = wp.float64(1.0) / det
    return wp.mat22d(a[1, 1] * inv, -a[0, 1] * inv, -a[1, 0] * inv, a[0, 0] * inv)


@wp.func
def perp_position(fit: PositionFit, p: wp.vec2d, c: wp.vec2d) -> wp.vec2d:
    return (p - fit.p_mean) - fit.proj * (c - fit.c_mean)


@wp.func
def position_fit(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    to8: wp.float64,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    cam_xy: wp.array(dtype=wp.vec2d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    ray_outlier: wp.array(dtype=wp.uint8),
    use_mask: wp.int32,
    fit_min_rays: wp.int32,
    ridge: wp.float64,
    min_r2: wp.float64,
) -> PositionFit:
    """Least-squares :class:`PositionFit` over the (unflagged) rays.

    With fewer than ``fit_min_rays`` rays no slope is fitted (npar = 1). Otherwise the slopes are a
    ridge regression on p⊥ (``ridge · m`` px² added to the 2×2 normal matrix), and npar = 1 +
    tr(S (S + λ)⁻¹), its effective number of parameters (3 for well-spread positions, → 1 when the
    positions are fully explained by the camera positions).
    """
    fit = PositionFit()
    zero = wp.float64(0.0)
    sc = wp.vec3d()
    sp = wp.vec2d()
    scam = wp.vec2d()
    m = wp.int32(0)
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            sc += ray_value(ray_color, q, to8)
            sp += ray_position(coef_u, coef_v, ray_camera, ray_pixel, ray_depth, q)
            scam += cam_xy[ray_camera[q]]
            m += 1
    inv_m = wp.float64(1.0) / wp.float64(wp.max(m, 1))
    fit.mean = sc * inv_m
    fit.p_mean = sp * inv_m
    fit.c_mean = scam * inv_m
    fit.proj = wp.mat22d(zero, zero, zero, zero)
    fit.bu = wp.vec3d()
    fit.bv = wp.vec3d()
    fit.m = m
    fit.npar = wp.float64(1.0)
    if m < fit_min_rays:
        return fit
    # position explained by camera position: proj = S_pc (S_cc + ε)⁻¹
    s_pc = wp.mat22d(zero, zero, zero, zero)
    s_cc = wp.mat22d(zero, zero, zero, zero)
    s_pp0 = wp.mat22d(zero, zero, zero, zero)
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            dp = ray_position(coef_u, coef_v, ray_camera, ray_pixel, ray_depth, q) - fit.p_mean
            dc = cam_xy[ray_camera[q]] - fit.c_mean
            s_pc += wp.outer(dp, dc)
            s_cc += wp.outer(dc, dc)
            s_pp0 += wp.outer(dp, dp)
    eps = wp.float64(1e-9) * wp.float64(m)
    proj = s_pc * inverse22(s_cc + wp.mat22d(eps, zero, zero, eps))
    explained = proj * wp.transpose(s_pc)  # diagonal: variance of each position component the cameras explain
    keep_u = wp.float64(0.0)
    keep_v = wp.float64(0.0)
    if explained[0, 0] >= min_r2 * s_pp0[0, 0]:
        keep_u = wp.float64(1.0)
    if explained[1, 1] >= min_r2 * s_pp0[1, 1]:
        keep_v = wp.float64(1.0)
    fit.proj = wp.mat22d(proj[0, 0] * keep_u, proj[0, 1] * keep_u, proj[1, 0] * keep_v, proj[1, 1] * keep_v)
    # colour slopes on p⊥
    s_pp = wp.mat22d(zero, zero, zero, zero)
    suc = wp.vec3d()
    svc = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            pp = perp_position(fit, ray_position(coef_u, coef_v, ray_camera, ray_pixel, ray_depth, q),
                               cam_xy[ray_camera[q]])
            d = ray_value(ray_color, q, to8) - fit.mean
            s_pp += wp.outer(pp, pp)
            suc += d * pp[0]
            svc += d * pp[1]
    lam = ridge * wp.float64(m)
    inv = inverse22(s_pp + wp.mat22d(lam, zero, zero, lam))
    fit.bu = suc * inv[0, 0] + svc * inv[0, 1]
    fit.bv = suc * inv[1, 0] + svc * inv[1, 1]
    t = s_pp * inv
    fit.npar = wp.float64(1.0) + t[0, 0] + t[1, 1]
    return fit


@wp.func
def fit_residual(
    ray_color: wp.array2d(dtype=Any),
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    cam_xy: wp.array(dtype=wp.vec2d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    q: wp.int32,
    to8: wp.float64,
    fit: PositionFit,
) -> wp.vec3d:
    pp = perp_position(fit, ray_position(coef_u, coef_v, ray_camera, ray_pixel, ray_depth, q), cam_xy[ray_camera[q]])
    return ray_value(ray_color, q, to8) - fit.mean - fit.bu * pp[0] - fit.bv * pp[1]


@wp.func
def residual_sum_sq(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    to8: wp.float64,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    cam_xy: wp.array(dtype=wp.vec2d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    ray_outlier: wp.array(dtype=wp.uint8),
    use_mask: wp.int32,
    fit: PositionFit,
) -> wp.vec3d:
    rss = wp.vec3d()
    for q in range(begin, end):
        if included(ray_outlier, q, use_mask):
            r = fit_residual(ray_color, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth, q, to8, fit)
            rss += wp.cw_mul(r, r)
    return rss


@wp.func
def chi2_ratio(dof: wp.float64, z: wp.float64) -> wp.float64:
    """χ²_dof quantile / dof at the normal quantile z (Wilson–Hilferty approximation)."""
    a = wp.float64(2.0) / (wp.float64(9.0) * dof)
    t = wp.float64(1.0) - a + z * wp.sqrt(a)
    t = wp.max(t, wp.float64(0.0))
    return t * t * t


@wp.func
def residual_channel_median(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    to8: wp.float64,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    cam_xy: wp.array(dtype=wp.vec2d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    fit: PositionFit,
    ch: wp.int32,
    center: wp.float64,
    absolute: wp.int32,
    scratch: wp.array(dtype=wp.float32),
) -> wp.float64:
    for q in range(begin, end):
        r = fit_residual(ray_color, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth, q, to8, fit)[ch]
        if absolute != 0:
            r = wp.abs(r - center)
        scratch[q] = wp.float32(r)
    return segment_median(scratch, begin, end - begin)


@wp.kernel
def classify_aware(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    to8: wp.float64,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    cam_xy: wp.array(dtype=wp.vec2d),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    ray_depth: wp.array(dtype=wp.float32),
    tau_sigma: wp.float64,
    tau_z: wp.float64,
    max_outlier_fraction: wp.float64,
    noise_var: wp.float64,
    z_alpha: wp.float64,
    fit_min_rays: wp.int32,
    ridge: wp.float64,
    min_r2: wp.float64,
    estimate_only: wp.int32,
    scratch: wp.array(dtype=wp.float32),
    classes: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    outlier_counts: wp.array(dtype=wp.int32),
    ray_outlier: wp.array(dtype=wp.uint8),
    resid_var: wp.array(dtype=wp.float32),
    resid_dof: wp.array(dtype=wp.float32),
):
    """Residual spread after the sub-froxel position fit, tested per channel against
    τσ² + σ_n² · χ²_dof(1 − α/3) / dof (z_alpha = Φ⁻¹(1 − α/3)).

    ``resid_var`` = channel-mean unbiased residual variance and ``resid_dof`` its (effective) degrees of
    freedom, for the noise estimator; with ``estimate_only`` the kernel stops there.
    """
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    n = end - begin
    outlier_counts[f] = 0
    if n < 2:
        classes[f] = UNDETERMINED
        sigma[f] = wp.float32(0.0)
        resid_var[f] = wp.float32(0.0)
        resid_dof[f] = wp.float32(0.0)
        return
    fit = position_fit(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth,
                       ray_outlier, 0, fit_min_rays, ridge, min_r2)
    rss = residual_sum_sq(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth,
                          ray_outlier, 0, fit)
    dof = wp.float64(fit.m) - fit.npar
    s2 = rss / dof
    resid_var[f] = wp.float32((s2[0] + s2[1] + s2[2]) / wp.float64(3.0))
    resid_dof[f] = wp.float32(dof)
    sigma[f] = wp.float32(wp.sqrt(vmax(s2)))
    if estimate_only != 0:
        return
    limit = tau_sigma * tau_sigma + noise_var * chi2_ratio(dof, z_alpha)
    if vmax(s2) <= limit:
        classes[f] = LAMBERTIAN
        return
    zero = wp.float64(0.0)
    med0 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 0, zero, 0, scratch)
    med1 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 1, zero, 0, scratch)
    med2 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 2, zero, 0, scratch)
    mad0 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 0, med0, 1, scratch)
    mad1 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 1, med1, 1, scratch)
    mad2 = residual_channel_median(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                   ray_depth, fit, 2, med2, 1, scratch)
    med = wp.vec3d(med0, med1, med2)
    scale = wp.max(MAD_TO_SIGMA * wp.max(mad0, wp.max(mad1, mad2)), wp.sqrt(noise_var))
    threshold = wp.max(tau_z * scale, tau_sigma)
    k = wp.int32(0)
    for q in range(begin, end):
        r = fit_residual(ray_color, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth, q, to8, fit)
        if vmax(vabs(r - med)) > threshold:
            ray_outlier[q] = wp.uint8(1)
            k += 1
    if k >= 1 and k <= few_rays(n, max_outlier_fraction) and n - k >= 2:
        fit_i = position_fit(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel, ray_depth,
                             ray_outlier, 1, fit_min_rays, ridge, min_r2)
        dof_i = wp.float64(fit_i.m) - fit_i.npar
        if dof_i > wp.float64(0.5):
            rss_i = residual_sum_sq(ray_color, begin, end, to8, coef_u, coef_v, cam_xy, ray_camera, ray_pixel,
                                    ray_depth, ray_outlier, 1, fit_i)
            limit_i = tau_sigma * tau_sigma + noise_var * chi2_ratio(dof_i, z_alpha)
            if vmax(rss_i / dof_i) <= limit_i:
                classes[f] = OUTLIER
                outlier_counts[f] = k
                return
    clear_flags(ray_outlier, begin, end)
    classes[f] = NON_LAMBERTIAN


# -- evaluation: majority material -----------------------------------------------------------------------


@wp.kernel
def majority_material(
    offsets: wp.array(dtype=wp.int32),
    ray_camera: wp.array(dtype=wp.int32),
    ray_pixel: wp.array(dtype=wp.vec2i),
    froxel_frame: wp.array(dtype=wp.int32),
    material_ids: wp.array4d(dtype=Any),
    scratch: wp.array(dtype=wp.int32),
    material: wp.array(dtype=wp.int32),
    purity: wp.array(dtype=wp.float32),
):
    """Most frequent material id of a froxel's rays (looked up at (frame, camera, v, u)); ties → lowest id.

    Synthetic rays (camera −1) are skipped; a froxel without real rays gets material −1, purity 0.
    """
    f = wp.tid()
    begin = offsets[f]
    end = offsets[f + 1]
    fr = froxel_frame[f]
    m = wp.int32(0)
    for q in range(begin, end):
        c = ray_camera[q]
        if c >= 0:
            px = ray_pixel[q]
            scratch[begin + m] = wp.int32(material_ids[fr, c, px[1], px[0]])
            m += 1
    if m == 0:
        material[f] = -1
        purity[f] = wp.float32(0.0)
        return
    heap_sort(scratch, begin, m)
    best = scratch[begin]
    best_run = wp.int32(0)
    run = wp.int32(0)
    prev = scratch[begin]
    for p in range(begin, begin + m):
        v = scratch[p]
        if v == prev:
            run += 1
        else:
            run = 1
            prev = v
        if run > best_run:
            best_run = run
            best = v
    material[f] = best
    purity[f] = wp.float32(wp.float64(best_run) / wp.float64(m))
