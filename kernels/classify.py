"""Per-froxel surface classification (one thread per froxel).

Colours are read on the 8-bit sRGB display scale the thresholds are defined on
(:mod:`froxwarp.kernels.display`). All sums are float64 and two-pass (mean first, then squared deviations), so HDR colours far above 1.0 with tiny
spreads keep their precision (the naive Σx² − (Σx)²/n cancels there). Threads read their own CSR
segment ``[begin, end)`` and write only their own froxel's outputs and their own rays' flags, so the
results are identical run to run and on every device.

Classes (``froxwarp.classification.FroxelClass``): 0 undetermined, 1 lambertian, 2 outlier, 3 non-lambertian.
``ray_outlier[q] = 1`` marks the outlier rays of OUTLIER froxels (0 everywhere else).

The three methods share their steps: a spread test, outlier flagging on per-ray *residuals*
(``paper``/``robust``: the colour itself, :class:`Observed`; ``aware``: the colour minus the froxel's
position fit, :class:`froxwarp.kernels.position_fit.Fitted`), and the verdict on the flagged rays (:func:`settle_outliers`).
"""

from typing import Any

import warp as wp

from .display import Display, encode_display, ray_value
from .position_fit import (
    AwareParams,
    Fitted,
    RayGeometry,
    perp_position,
    position_fit,
    quadratic_terms,
    ray_camera_xy,
    ray_position,
)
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
def within_noise(s2_max: wp.float64, dof: wp.float64, tau_sigma: wp.float64, params: AwareParams) -> wp.bool:
    """``aware`` lambertian test: every channel's s² (their largest, ``s2_max``) ≤ τσ² + σ_n² · χ²_dof(1 − α/3) / dof."""
    return s2_max <= tau_sigma * tau_sigma + params.noise_var * chi2_ratio(dof, params.z_alpha)


#: ``mode`` of :func:`classify_aware`.
AWARE_FULL = wp.constant(0)  # fit, test, classify
AWARE_ESTIMATE = wp.constant(1)  # fit only: residual variances for the noise estimator, and the fit's s²_max, dof
AWARE_FROM_FIT = wp.constant(2)  # classify with the s²_max, dof of an earlier AWARE_ESTIMATE launch on this field


@wp.kernel
def classify_aware(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    geom: RayGeometry,
    th: Thresholds,
    params: AwareParams,
    mode: wp.int32,
    scratch: wp.array(dtype=wp.float32),
    out: Outputs,
    resid_var: wp.array(dtype=wp.float32),
    resid_dof: wp.array(dtype=wp.float32),
    fit_s2_max: wp.array(dtype=wp.float64),
    fit_dof: wp.array(dtype=wp.float64),
):
    """Residual spread after the sub-froxel position fit, tested per channel against
    τσ² + σ_n² · χ²_dof(1 − α/3) / dof (z_alpha = Φ⁻¹(1 − α/3)).

    ``resid_var`` = channel-mean unbiased residual variance and ``resid_dof`` its (effective) degrees of
    freedom, for the noise estimator. ``mode`` :data:`AWARE_ESTIMATE` stops there and also keeps the fit's
    largest channel s² and dof in ``fit_s2_max`` / ``fit_dof``; :data:`AWARE_FROM_FIT` reads them back
    instead of fitting again (the fit does not depend on σ_n, so the result is the same bit for bit) and
    refits only froxels that fail the test. ``fit_*`` may be empty in :data:`AWARE_FULL` mode.
    """
    f = wp.tid()
    begin, end = segment(offsets, f)
    n = end - begin
    if undetermined(f, n, out):
        if mode != AWARE_FROM_FIT:
            resid_var[f] = wp.float32(0.0)
            resid_dof[f] = wp.float32(0.0)
        return
    s2_max = wp.float64(0.0)
    dof = wp.float64(0.0)
    if mode == AWARE_FROM_FIT:
        s2_max = fit_s2_max[f]
        dof = fit_dof[f]
    else:
        fitted = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, False, params, True)
        s2, dof_fit = residual_spread(ray_color, begin, end, fitted, out.ray_outlier, False)
        s2_max = vmax(s2)
        dof = dof_fit
        resid_var[f] = wp.float32((s2[0] + s2[1] + s2[2]) / wp.float64(3.0))
        resid_dof[f] = wp.float32(dof)
        if mode == AWARE_ESTIMATE:
            fit_s2_max[f] = s2_max
            fit_dof[f] = dof
    out.sigma[f] = wp.float32(wp.sqrt(s2_max))
    if mode == AWARE_ESTIMATE:
        return
    if within_noise(s2_max, dof, th.tau_sigma, params):
        out.classes[f] = LAMBERTIAN
        return
    # outliers are flagged on the residuals of the linear fit: curvature terms could bend towards a lone
    # bright ray where the rays' positions take few distinct values; the refit without them may curve again
    # (below quadratic_min_rays rays the first fit was linear already: this is the same fit)
    model = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, False, params, False)
    med, mad = median_mad(ray_color, begin, end, model, scratch)
    scale = wp.max(MAD_TO_SIGMA * mad, wp.sqrt(params.noise_var))
    k = flag_outliers(ray_color, begin, end, model, med, wp.max(th.tau_z * scale, th.tau_sigma), out.ray_outlier)
    accepted = False
    if few_outliers(k, n, th.max_outlier_fraction):
        model_in = position_fit(ray_color, begin, end, display, geom, out.ray_outlier, True, params, True)
        s2_in, dof_in = residual_spread(ray_color, begin, end, model_in, out.ray_outlier, True)
        accepted = dof_in > wp.float64(0.5) and within_noise(vmax(s2_in), dof_in, th.tau_sigma, params)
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

