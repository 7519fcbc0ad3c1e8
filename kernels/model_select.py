"""Per-froxel model choice (``classify(method="model")``): constant colour, texture (the ray's hit position
inside the froxel) and view dependence (the ray's direction, linear then quadratic), under a measured noise
model. Host side: :mod:`froxwarp.model_select`.

Colours are on the 8-bit sRGB display scale (:mod:`froxwarp.kernels.display`). Per froxel (one thread) the
regressors are, in this order, the hit position p = (u, v) in reference-camera pixels (linear, then its
quadratic terms u², u·v, v², then u²·v, u·v², u²·v²) and the ray direction, represented by its camera's
position d = (x, y) in the array plane in baselines (a froxel's ray directions are ``(X − d) / Z``: linear
in d; the tests below do not depend on the regressors' scale), linear then quadratic. One weighted Gram matrix
of the centred regressors and the three colour channels (16 × 16, float64) is factored by an ordered Cholesky
that **drops** a regressor whose variance the earlier ones explain to ``collinear_r2`` (or that the ray count does
not allow): the direction terms keep only what the hit positions cannot explain (texture first), and the
number of direction terms kept is the direction model's rank (cameras on one line: at most 1). The
residual sums of squares of every nested model — constant, position, position + direction (linear),
position + direction (quadratic) — fall out of the same factor (sequential sums of squares).

Noise (:class:`NoiseModel`): per-ray variance ``gain[camera] · table[channel](intensity)`` (8-bit levels²),
measured from the capture by :mod:`froxwarp.model_select`; rays are weighted by 1 / gain.
"""

from typing import Any

import warp as wp

from .classify import LAMBERTIAN, Outputs, Thresholds, chi2_ratio, few_outliers, settle_outliers
from .classify import undetermined, vmax
from .display import Display, ray_value
from .position_fit import RayGeometry, ray_camera_xy, ray_position
from .segment import included, segment
from .select import segment_median

# No FMA contraction (CUDA's NVRTC fuses a·b + c by default, Warp's CPU build only within a header expression): every
# product and sum is rounded on its own, and + − × ÷ √ are correctly rounded IEEE float64 on both backends, so the
# fits below give the same bits on every device. They must: the noise profile is a discrete function of them
# (the exact-fit test, histogram bins, quantiles, χ² and leverage thresholds), and one sample that moves across
# an edge moves a table entry a whole log bin (9 %), hence every camera gain and σ (issue 29: the noisy planes
# field, an exact fit whose residual cancelled to 0 on the CPU and to rounding noise > 0 under CUDA's FMA).
# The functions these kernels call from other modules are compiled into this module, with this option.
wp.set_module_options({"enable_backward": False, "fuse_fp": False})

#: regressors: u, v (0, 1), u², u·v, v² (2–4), u²·v, u·v², u²·v² (5–7: the tensor-product quadratic, fine
#: texture across the footprint), x, y (8, 9), x², x·y, y² (10–12); colour channels 13–15.
NREG = 13
NAUG = 16
Y0 = wp.constant(13)
vec16d = wp.types.vector(length=16, dtype=wp.float64)
mat16d = wp.types.matrix(shape=(16, 16), dtype=wp.float64)
vec7l = wp.types.vector(length=7, dtype=wp.int64)
#: last regressor (exclusive) of each nested model.
END_LINEAR = wp.constant(2)
END_POSITION = wp.constant(8)
END_DIRECTION1 = wp.constant(10)
END_DIRECTION2 = wp.constant(13)

#: ``degree`` output: the colour model chosen (SH degree ``froxwarp.gaussians`` exports): 0 constant
#: (lambertian), 1 linear and 2 quadratic in the direction, 3 none of them fits; -1 direction model not
#: available (too few rays or rank 0): the class's default degree.
DEGREE_NONE = wp.constant(-1)
#: ``flags`` output bits.
FLAG_RANK_DEFICIENT = wp.constant(1)  # (froxels the position model does not explain) the linear direction model had
# rank < 2 though the ray count allowed 2
FLAG_NO_DIRECTION = wp.constant(2)  # no direction term at all (one camera, or directions = hit positions)
#: median of max(|z1|, |z2|, |z3|) for three standard normals: (2Φ(t) − 1)³ = 1/2.
MAX3_MEDIAN = wp.constant(wp.float64(1.2646))
#: intensity bins of the noise table: width in 8-bit levels (the last bin is open above: HDR).
NOISE_BIN_WIDTH = wp.constant(wp.float64(16.0))
NOISE_BINS = 16
#: log2 histogram of noise samples: bins per octave and the log2 of the lowest bin.
LOG_BINS = 256
LOG_PER_OCTAVE = wp.constant(wp.float64(8.0))
LOG_LOWEST = wp.constant(wp.float64(-20.0))


def log_bin_edges():
    """Lower edges of the noise samples' log2 bins, 2^(LOG_LOWEST + k / LOG_PER_OCTAVE) (float64, host): the
    kernels bin a sample by comparing it with these (:func:`log_bin`), not through ``log2`` — a transcendental
    whose last bit differs between the CPU's and CUDA's maths libraries."""
    import numpy as np

    k = np.arange(LOG_BINS, dtype=np.float64)
    return np.exp2(float(LOG_LOWEST) + k / float(LOG_PER_OCTAVE))


@wp.struct
class NoiseModel:
    """Per-ray noise variance (8-bit levels²): ``gain[camera] · table[channel, bin](intensity)``, the table
    interpolated linearly between bin centres (bins of ``NOISE_BIN_WIDTH`` levels of the channel's value)."""

    table: wp.array2d(dtype=wp.float64)
    gain: wp.array(dtype=wp.float64)


@wp.struct
class ModelParams:
    """Settings of the model choice (8-bit scale; z values are normal quantiles for ``chi2_ratio``)."""

    fit_min_rays: wp.int32
    quadratic_min_rays: wp.int32
    biquadratic_min_rays: wp.int32
    min_dof: wp.int32
    collinear_r2: wp.float64
    tolerance: wp.float64
    z_fit: wp.float64
    z_direction: wp.float64


@wp.struct
class Coefficients:
    """Per-channel regression coefficients of a nested model (zero beyond its columns and where dropped)."""

    b0: vec16d
    b1: vec16d
    b2: vec16d


@wp.func
def nested_coefficients(lo: mat16d, kept: vec16d, end: wp.int32) -> Coefficients:
    """The coefficients of the model of the first ``end`` regressors: L_PPᵀ β = L_yPᵀ over its kept columns (the
    leading block of the ordered Cholesky factor is the nested model's own factor)."""
    b0 = vec16d()
    b1 = vec16d()
    b2 = vec16d()
    for r in range(end):
        j = end - 1 - r
        if kept[j] != wp.float64(0.0):
            t0 = lo[Y0, j]
            t1 = lo[Y0 + 1, j]
            t2 = lo[Y0 + 2, j]
            for i in range(j + 1, end):
                t0 -= lo[i, j] * b0[i]
                t1 -= lo[i, j] * b1[i]
                t2 -= lo[i, j] * b2[i]
            b0[j] = t0 / lo[j, j]
            b1[j] = t1 / lo[j, j]
            b2[j] = t2 / lo[j, j]
    return Coefficients(b0=b0, b1=b1, b2=b2)


@wp.struct
class ModelFit:
    """One froxel's nested fits: residual sums of squares per channel (weighted by 1 / gain) of the constant,
    position, +linear direction and +quadratic direction models, their parameter counts (with the
    constant), the direction ranks, the noise variance per channel at the froxel's colour, and what the
    position model's residuals need (origin, means, coefficients)."""

    m: wp.int32
    rss_c: wp.vec3d
    rss_p: wp.vec3d
    rss_d1: wp.vec3d
    rss_d2: wp.vec3d
    k_p: wp.int32
    k_d1: wp.int32
    k_d2: wp.int32
    allowed_d: wp.int32
    var: wp.vec3d
    p0: wp.vec2d
    c0: wp.vec2d
    mean: vec16d
    beta: Coefficients
    beta_linear: Coefficients
    lo: mat16d
    kept: vec16d


@wp.func
def features(geom: RayGeometry, q: wp.int32, p0: wp.vec2d, c0: wp.vec2d, x: wp.vec3d) -> vec16d:
    p = ray_position(geom, q) - p0
    c = ray_camera_xy(geom, q) - c0
    return vec16d(p[0], p[1], p[0] * p[0], p[0] * p[1], p[1] * p[1], p[0] * p[0] * p[1], p[0] * p[1] * p[1],
                  p[0] * p[0] * p[1] * p[1], c[0], c[1], c[0] * c[0], c[0] * c[1], c[1] * c[1], x[0], x[1], x[2])


@wp.func
def log_bin(value: wp.float64, edges: wp.array(dtype=wp.float64)) -> wp.int32:
    """The log2 bin of ``value`` > 0: the last k with ``edges[k] <= value`` (0 below ``edges[0]``, the last bin
    open above): comparisons only, so the same bin on every device (:func:`log_bin_edges`)."""
    lo = wp.int32(0)
    hi = wp.int32(LOG_BINS)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if value >= edges[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@wp.func
def noise_at(noise: NoiseModel, ch: wp.int32, value: wp.float64) -> wp.float64:
    """Table variance of channel ``ch`` at ``value`` (8-bit levels), linear between bin centres."""
    t = value / NOISE_BIN_WIDTH - wp.float64(0.5)
    t = wp.min(wp.max(t, wp.float64(0.0)), wp.float64(NOISE_BINS - 1))
    b = wp.min(wp.int32(wp.floor(t)), NOISE_BINS - 2)
    w = t - wp.float64(b)
    return noise.table[ch, b] * (wp.float64(1.0) - w) + noise.table[ch, b + 1] * w


@wp.func
def ray_gain(noise: NoiseModel, geom: RayGeometry, q: wp.int32) -> wp.float64:
    return noise.gain[geom.ray_camera[q]]


@wp.func
def allowed_regressors(m: wp.int32, params: ModelParams) -> wp.vec2i:
    """(end of the position columns, end of the direction columns) the ray count allows: position linear from
    ``fit_min_rays``, quadratic from ``quadratic_min_rays``, tensor-product quadratic from ``biquadratic_min_rays``
    (end 0, 2, 5 or 8); direction terms while ``min_dof`` residual dof remain (end 8 = none, 10 = linear,
    13 = quadratic)."""
    k = 0
    if m >= params.fit_min_rays:
        k = 2
    if m >= params.quadratic_min_rays:
        k = 5
    if m >= params.biquadratic_min_rays:
        k = 8
    d = END_POSITION
    if m >= 1 + k + 2 + params.min_dof:
        d = END_DIRECTION1
        if m >= 1 + k + 5 + params.min_dof:
            d = END_DIRECTION2
    return wp.vec2i(k, d)


@wp.func
def fit_models(
    ray_color: wp.array2d(dtype=Any),
    begin: wp.int32,
    end: wp.int32,
    display: Display,
    geom: RayGeometry,
    noise: NoiseModel,
    params: ModelParams,
    ray_outlier: wp.array(dtype=wp.uint8),
    skip_flagged: wp.bool,
    directions: wp.bool,
) -> ModelFit:
    """Weighted nested least squares over the (unflagged) rays; see the module docstring. Without
    ``directions`` only the position models are fitted (their sums of squares and coefficients are the same:
    the models are nested, position first) and the direction fields hold the position model's."""
    fit = ModelFit()
    zero = wp.float64(0.0)
    sp = wp.vec2d()
    sc = wp.vec2d()
    m = wp.int32(0)
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            sp += ray_position(geom, q)
            sc += ray_camera_xy(geom, q)
            m += 1
    fit.m = m
    inv_m = wp.float64(1.0) / wp.float64(wp.max(m, 1))
    fit.p0 = sp * inv_m
    fit.c0 = sc * inv_m
    sw = zero
    sz = vec16d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            w = wp.float64(1.0) / ray_gain(noise, geom, q)
            sz += w * features(geom, q, fit.p0, fit.c0, ray_value(ray_color, q, display))
            sw += w
    fit.mean = sz / wp.max(sw, wp.float64(1e-300))
    g = mat16d()
    for q in range(begin, end):
        if included(ray_outlier, q, skip_flagged):
            w = wp.float64(1.0) / ray_gain(noise, geom, q)
            z = features(geom, q, fit.p0, fit.c0, ray_value(ray_color, q, display)) - fit.mean
            for i in range(NAUG):  # the lower triangle only: all the factorisation reads
                if directions or i < END_POSITION or i >= Y0:
                    wz = w * z[i]
                    for j in range(i + 1):
                        if directions or j < END_POSITION or j >= Y0:
                            g[i, j] += wz * z[j]
    for ch in range(3):
        fit.var[ch] = noise_at(noise, ch, fit.mean[Y0 + ch])
    allowed = allowed_regressors(m, params)
    if not directions:
        allowed = wp.vec2i(allowed[0], END_POSITION)
    fit.allowed_d = allowed[1] - END_POSITION
    # ordered Cholesky of the regressor block with dropping; rows 10-12 (colours) carried along
    lo = mat16d()
    kept = vec16d()
    # a regressor must keep a spread of its own (1e-4 in its units: px², px⁴ …, baselines², baselines⁴)
    min_spread = wp.float64(1e-4) * wp.max(sw, wp.float64(1e-300))
    for j in range(NREG):
        d = g[j, j]
        for k in range(j):
            d -= lo[j, k] * lo[j, k]
        allowed_j = j < allowed[0] or (j >= END_POSITION and j < allowed[1])
        if allowed_j and d > wp.max((wp.float64(1.0) - params.collinear_r2) * g[j, j], min_spread):
            r = wp.sqrt(d)
            lo[j, j] = r
            kept[j] = wp.float64(1.0)
            for i in range(j + 1, NAUG):
                t = g[i, j]
                for k in range(j):
                    t -= lo[i, k] * lo[j, k]
                lo[i, j] = t / r
    rss = wp.vec3d(g[Y0, Y0], g[Y0 + 1, Y0 + 1], g[Y0 + 2, Y0 + 2])
    fit.rss_c = rss
    k_count = wp.int32(1)
    for j in range(NREG):
        if kept[j] != zero:
            rss -= wp.vec3d(lo[Y0, j] * lo[Y0, j], lo[Y0 + 1, j] * lo[Y0 + 1, j], lo[Y0 + 2, j] * lo[Y0 + 2, j])
            k_count += 1
        if j == END_POSITION - 1:
            fit.rss_p = rss
            fit.k_p = k_count
        if j == END_DIRECTION1 - 1:
            fit.rss_d1 = rss
            fit.k_d1 = k_count
    fit.rss_d2 = rss
    fit.k_d2 = k_count
    fit.beta = nested_coefficients(lo, kept, END_POSITION)
    fit.beta_linear = nested_coefficients(lo, kept, END_LINEAR)
    fit.lo = lo
    fit.kept = kept
    return fit


@wp.func
def position_leverage(geom: RayGeometry, q: wp.int32, w: wp.float64, z: vec16d, fit: ModelFit) -> wp.float64:
    """The ray's leverage in the position model, w · ‖L_PP⁻¹ z_P‖² (1 − leverage: its residual's share)."""
    y = vec16d()
    h = wp.float64(0.0)
    for j in range(END_POSITION):
        if fit.kept[j] != wp.float64(0.0):
            t = z[j]
            for k in range(j):
                t -= fit.lo[j, k] * y[k]
            y[j] = t / fit.lo[j, j]
            h += y[j] * y[j]
    return w * h


@wp.func
def position_residual(ray_color: wp.array2d(dtype=Any), q: wp.int32, display: Display, geom: RayGeometry,
                      fit: ModelFit, beta: Coefficients) -> wp.vec3d:
    """A ray's colour minus a position model (``fit.beta`` or ``fit.beta_linear``) at its hit position (8-bit
    levels)."""
    z = features(geom, q, fit.p0, fit.c0, ray_value(ray_color, q, display)) - fit.mean
    r = wp.vec3d(z[Y0], z[Y0 + 1], z[Y0 + 2])
    for j in range(END_POSITION):
        r -= wp.vec3d(beta.b0[j], beta.b1[j], beta.b2[j]) * z[j]
    return r


@wp.func
def fits_within(rss: wp.vec3d, m: wp.int32, k: wp.int32, var: wp.vec3d, tol: wp.float64, z: wp.float64) -> wp.bool:
    """Every channel's unbiased residual variance ≤ tol² + var_c · χ²_dof(z) / dof (dof = m − k ≥ 1)."""
    dof = wp.float64(m - k)
    if dof < wp.float64(1.0):
        return False
    ratio = chi2_ratio(dof, z)
    ok = True
    for ch in range(3):
        if rss[ch] / dof > tol * tol + var[ch] * ratio:
            ok = False
    return ok


@wp.func
def direction_significant(rss_a: wp.vec3d, rss_b: wp.vec3d, terms: wp.int32, var: wp.vec3d,
                          z: wp.float64) -> wp.bool:
    """The χ² test of ``terms`` added direction terms: Σ_c (RSS_a − RSS_b)_c / var_c > χ²_{3·terms}(z)."""
    if terms < 1:
        return False
    delta = wp.float64(0.0)
    for ch in range(3):
        delta += (rss_a[ch] - rss_b[ch]) / wp.max(var[ch], wp.float64(1e-12))
    nu = wp.float64(3 * terms)
    return delta > nu * chi2_ratio(nu, z)


@wp.func
def model_sigma(fit: ModelFit) -> wp.float64:
    dof = wp.float64(wp.max(fit.m - fit.k_p, 1))
    return wp.sqrt(wp.max(vmax(fit.rss_p) / dof, wp.float64(0.0)))


@wp.kernel
def model_residuals(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    geom: RayGeometry,
    noise: NoiseModel,
    params: ModelParams,
    no_flags: wp.array(dtype=wp.uint8),
    stride: wp.int32,
    s2: wp.array(dtype=wp.vec3f),
    dof: wp.array(dtype=wp.float32),
    mean: wp.array(dtype=wp.vec3f),
):
    """The noise estimator's input for froxel ``tid · stride`` (a regular sample of the field), at ``tid``: the
    position model's unbiased residual variance per channel, its dof (m − k_p; 0 below 2 rays) and the
    froxel's weighted mean colour (8-bit levels)."""
    t = wp.tid()
    begin, end = segment(offsets, t * stride)
    if end - begin < 2:
        dof[t] = wp.float32(0.0)
        s2[t] = wp.vec3f()
        mean[t] = wp.vec3f()
        return
    fit = fit_models(ray_color, begin, end, display, geom, noise, params, no_flags, False, False)
    nu = wp.float64(fit.m - fit.k_p)
    dof[t] = wp.float32(nu)
    s2[t] = wp.vec3f(wp.float32(fit.rss_p[0] / wp.max(nu, wp.float64(1.0))),
                     wp.float32(fit.rss_p[1] / wp.max(nu, wp.float64(1.0))),
                     wp.float32(fit.rss_p[2] / wp.max(nu, wp.float64(1.0))))
    mean[t] = wp.vec3f(wp.float32(fit.mean[Y0]), wp.float32(fit.mean[Y0 + 1]), wp.float32(fit.mean[Y0 + 2]))


@wp.kernel
def noise_histogram(
    s2: wp.array(dtype=wp.vec3f),
    dof: wp.array(dtype=wp.float32),
    mean: wp.array(dtype=wp.vec3f),
    min_dof: wp.float32,
    lo: wp.float32,
    hi: wp.float32,
    z_quantile: wp.float64,
    log_edges: wp.array(dtype=wp.float64),
    hist: wp.array3d(dtype=wp.int32),
):
    """Histogram (channel, intensity bin, log2 bin) of the noise samples s²_c / q_ν (q_ν: the estimator's
    quantile of χ²_ν / ν, Wilson–Hilferty), of froxels with ``dof >= min_dof`` whose channel mean lies in
    [lo, hi] (8-bit levels: clipped channels carry no noise)."""
    f = wp.tid()
    nu = dof[f]
    if nu < min_dof:
        return
    a = wp.float64(2.0) / (wp.float64(9.0) * wp.float64(nu))
    q = wp.max(wp.float64(1.0) - a + z_quantile * wp.sqrt(a), wp.float64(1e-3))
    q = q * q * q
    for ch in range(3):
        c = mean[f][ch]
        # an exact fit (quantised flat) says nothing; a non-flat exact fit (rays at as many distinct hit positions
        # as the position model has terms) leaves g_yy − Σ L_yj² cancelled to 0 or to rounding noise: which one
        # is the same bits on every device only because this module's arithmetic is (fuse_fp off, above)
        if c >= lo and c <= hi and s2[f][ch] > wp.float32(0.0):
            value = wp.float64(s2[f][ch]) / q
            b = wp.min(wp.max(wp.int32(wp.floor(wp.float64(c) / NOISE_BIN_WIDTH)), 0), NOISE_BINS - 1)
            wp.atomic_add(hist, ch, b, log_bin(value, log_edges), 1)  # integer counts: any order, same sums


@wp.kernel
def camera_histogram(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    geom: RayGeometry,
    noise: NoiseModel,
    params: ModelParams,
    no_flags: wp.array(dtype=wp.uint8),
    min_dof: wp.int32,
    stride: wp.int32,
    log_edges: wp.array(dtype=wp.float64),
    hist: wp.array2d(dtype=wp.int32),
):
    """Histogram (camera, log2 bin) of each ray's squared position-model residual over its expected value
    (Σ_c r_c² / var_c / 3 over 1 − leverage; rays of leverage > 0.8 left out), for froxels with at least
    ``min_dof`` residual dof whose residuals 4x the table's noise explains: the per-camera gain is its median
    relative to the median camera's. Froxel ``tid · stride`` (the sample ``model_residuals`` measured)."""
    begin, end = segment(offsets, wp.tid() * stride)
    if end - begin < 2:
        return
    fit = fit_models(ray_color, begin, end, display, geom, noise, params, no_flags, False, False)
    nu = fit.m - fit.k_p
    if nu < min_dof or not fits_within(fit.rss_p, fit.m, fit.k_p, fit.var * wp.float64(4.0), wp.float64(0.0),
                                       params.z_fit):
        return  # too few dof, or far more than noise at the table's level: not a sample of the cameras' noise
    for q in range(begin, end):
        w = wp.float64(1.0) / ray_gain(noise, geom, q)
        z = features(geom, q, fit.p0, fit.c0, ray_value(ray_color, q, display)) - fit.mean
        share = wp.float64(1.0) - position_leverage(geom, q, w, z, fit)
        if share < wp.float64(0.2):  # the fit follows this ray: its residual says little about its noise
            continue
        r = position_residual(ray_color, q, display, geom, fit, fit.beta)
        ratio = wp.float64(0.0)
        for ch in range(3):
            ratio += r[ch] * r[ch] / wp.max(fit.var[ch], wp.float64(1e-12))
        value = wp.max(ratio / (wp.float64(3.0) * share), wp.float64(1e-30))
        wp.atomic_add(hist, geom.ray_camera[q], log_bin(value, log_edges), 1)


@wp.func
def standardized(ray_color: wp.array2d(dtype=Any), q: wp.int32, display: Display, geom: RayGeometry,
                 noise: NoiseModel, fit: ModelFit) -> wp.float64:
    """max_c |residual_c| / noise std of the ray (gain · table), of the linear position model: the curvature terms
    could bend towards a lone bright ray where the positions take few distinct values."""
    r = position_residual(ray_color, q, display, geom, fit, fit.beta_linear)
    g = ray_gain(noise, geom, q)
    out = wp.float64(0.0)
    for ch in range(3):
        out = wp.max(out, wp.abs(r[ch]) / wp.sqrt(wp.max(g * fit.var[ch], wp.float64(1e-12))))
    return out


@wp.kernel
def classify_model(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    geom: RayGeometry,
    noise: NoiseModel,
    th: Thresholds,
    params: ModelParams,
    scratch: wp.array(dtype=wp.float32),
    out: Outputs,
    degree: wp.array(dtype=wp.int32),
    flags: wp.array(dtype=wp.int32),
    noise_std: wp.array(dtype=wp.float32),
):
    """Class, colour-model degree and flags per froxel.

    LAMBERTIAN when the position model (constant + hit position) fits within ``tolerance`` plus the noise
    (χ² at ``z_fit``), or when its misfit stays within the paper's τσ and no direction term is significant
    (χ² test of the direction terms at ``z_direction``). Otherwise the froxel is view-dependent: OUTLIER when a
    few rays' standardized position residuals exceed τz times their robust scale and the other rays pass the
    lambertian test, else NON_LAMBERTIAN. ``degree``: 0 lambertian / outlier, else 1 or 2 for the lowest
    significant direction model that fits, 3 if none fits, −1 if no direction model was available.
    ``sigma``: max-channel residual std of the position model (8-bit levels); ``noise_std``: the froxel's
    max-channel noise std at gain 1.
    """
    f = wp.tid()
    begin, end = segment(offsets, f)
    n = end - begin
    flags[f] = 0
    degree[f] = 0
    noise_std[f] = wp.float32(0.0)
    if undetermined(f, n, out):
        return
    fit = fit_models(ray_color, begin, end, display, geom, noise, params, out.ray_outlier, False, False)
    out.sigma[f] = wp.float32(model_sigma(fit))
    noise_std[f] = wp.float32(wp.sqrt(vmax(fit.var)))
    if fits_within(fit.rss_p, fit.m, fit.k_p, fit.var, params.tolerance, params.z_fit):
        out.classes[f] = LAMBERTIAN  # the position model fits: no direction model needed
        return
    fit = fit_models(ray_color, begin, end, display, geom, noise, params, out.ray_outlier, False, True)
    r1 = fit.k_d1 - fit.k_p
    r2 = fit.k_d2 - fit.k_d1
    flag = wp.int32(0)
    if fit.allowed_d >= 2 and r1 < 2:
        flag = FLAG_RANK_DEFICIENT
    if fit.allowed_d > 0 and r1 + r2 == 0:
        flag = flag | FLAG_NO_DIRECTION
    flags[f] = flag
    sig1 = direction_significant(fit.rss_p, fit.rss_d1, r1, fit.var, params.z_direction)
    sig2 = direction_significant(fit.rss_d1, fit.rss_d2, r2, fit.var, params.z_direction)
    if not (sig1 or sig2) and fits_within(fit.rss_p, fit.m, fit.k_p, fit.var, th.tau_sigma, params.z_fit):
        out.classes[f] = LAMBERTIAN
        return
    deg = wp.int32(3)
    if r1 + r2 == 0:
        deg = DEGREE_NONE
    elif sig1 and fits_within(fit.rss_d1, fit.m, fit.k_d1, fit.var, params.tolerance, params.z_fit):
        deg = 1
    elif (sig1 or sig2) and fits_within(fit.rss_d2, fit.m, fit.k_d2, fit.var, params.tolerance, params.z_fit):
        deg = 2
    # outliers on robust standardized residuals of the linear position model
    for q in range(begin, end):
        scratch[q] = wp.float32(standardized(ray_color, q, display, geom, noise, fit))
    scale = wp.max(segment_median(scratch, begin, n) / MAX3_MEDIAN, wp.float64(1.0))
    k = wp.int32(0)
    for q in range(begin, end):
        if standardized(ray_color, q, display, geom, noise, fit) > th.tau_z * scale:
            out.ray_outlier[q] = wp.uint8(1)
            k += 1
    accepted = False
    if few_outliers(k, n, th.max_outlier_fraction):
        inner = fit_models(ray_color, begin, end, display, geom, noise, params, out.ray_outlier, True, False)
        accepted = fits_within(inner.rss_p, inner.m, inner.k_p, inner.var, params.tolerance, params.z_fit)
    settle_outliers(f, begin, end, k, accepted, out)
    if not accepted:
        degree[f] = deg


@wp.kernel
def flag_tally(flags: wp.array(dtype=wp.int32), degree: wp.array(dtype=wp.int32), num_froxels: wp.int32,
               threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """Grid-stride tally: ``out[0]`` rank-deficient froxels, ``out[1]`` without a direction term,
    ``out[3 + d]`` froxels of degree d (−1 … 3)."""
    t = wp.tid()
    acc = vec7l()
    for f in range(t, num_froxels, threads):
        if (flags[f] & FLAG_RANK_DEFICIENT) != 0:
            acc[0] += wp.int64(1)
        if (flags[f] & FLAG_NO_DIRECTION) != 0:
            acc[1] += wp.int64(1)
        d = wp.min(wp.max(degree[f], -1), 3)
        acc[3 + d] += wp.int64(1)
    for i in range(7):
        if acc[i] != wp.int64(0):
            wp.atomic_add(out, i, acc[i])
