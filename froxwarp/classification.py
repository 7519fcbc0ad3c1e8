"""Surface classification of froxels (paper sections 3–4) and its measured accuracy.

Every froxel gets one :class:`FroxelClass` from the colours of its rays, on the **8-bit sRGB display
scale** the paper's thresholds are defined on (0–1 display values × 255, whatever the source dtype),
computed by Warp kernels (one thread per froxel, :mod:`froxwarp.kernels.classify`):

* sources encoded ``srgb`` (8-bit PNG, pyrender, HCI) are compared as stored: ``255 · value / color_scale``;
* sources encoded ``linear`` (EXR renders, scene-referred) are first sRGB-encoded per channel,
  ``255 · srgb(value)`` with the IEC 61966-2-1 curve ``12.92·x`` (x ≤ 0.0031308), else
  ``1.055·x^(1/2.4) − 0.055``, continued as that power law above 1: HDR values (> 1) stay ordered and
  distinct (1.0 → 255, 2.0 → 345, 10 → 688) instead of clipping to one white. Comparing linear values × 255
  directly would make a noisy mid-grey wall look several times noisier in its shadows and flatter in its
  highlights than the same render in sRGB. The result's ``params["color_encoding"]`` names the encoding used.

* ``UNDETERMINED`` (0): fewer than 2 rays — nothing to compare.
* ``LAMBERTIAN`` (1): the colour spread σ is within the std threshold τσ.
* ``OUTLIER`` (2): σ > τσ, but only *a few* rays — at least 1 and at most ``max(1, ⌊f·n⌋)`` of the
  n rays (f = ``max_outlier_fraction``, default 25 %) — lie beyond the z-score threshold τz, at least
  2 rays remain, and the remaining rays on their own pass the lambertian test.
* ``NON_LAMBERTIAN`` (3): everything else.

Definitions, shared by all methods:

* **σ for RGB** is the largest per-channel spread: ``σ = max_c std_c`` (a froxel is lambertian only
  if every channel is). ``paper`` and ``robust`` use the population std (ddof 0, as ``field.spread``).
* **z-score for RGB** (``paper``): ``z_q = max_c |x_qc − μ_c| / s`` with ``s = max_c s_c`` the largest
  per-channel *sample* std (ddof 1). Each channel obeys Shiffler's bound |z| ≤ (n−1)/√n and dividing by
  the largest channel's s keeps it, so **τz can never fire for n rays when (n−1)/√n ≤ τz**: for τz = 4
  that is every froxel with n ≤ 17 rays — all froxels of a 4×4 array seen once per camera. A single
  outlier also inflates s itself (masking). :func:`classify` reports how many froxels this affects.

Methods:

``"paper"``
    The paper's rule as above.
``"robust"``
    Same lambertian test; outliers by median / MAD, which a few outliers cannot mask: ray q is an
    outlier if ``max_c |x_qc − med_c| > max(τz · 1.4826 · max_c MAD_c, τσ)`` (the τσ floor keeps
    rays within the lambertian tolerance of the median from counting as outliers when MAD = 0).
    No (n−1)/√n bound.
``"aware"`` (noise- and sub-froxel-position-aware; this project's rule)
    Real captures and path-traced renders carry noise, and a froxel on a texture edge mixes colours
    that rays sample at different sub-pixel positions. Per froxel and channel the kernel fits
    ``x = a + b_u·(u − ū) + b_v·(v − v̄)`` by least squares, where (u, v) is each ray's scene point in
    reference-camera pixels (its position inside the froxel: a texture gradient is a function of
    position, a view-dependent highlight a function of the camera); froxels of at least
    ``quadratic_min_rays`` (12) rays also fit the quadratic terms (u², u·v, v²), since a texture edge
    or a pixel filter curves across the footprint. On a planar array the two can
    coincide — a ray's sub-pixel offset is the camera's disparity modulo one pixel, often nearly linear
    in the camera position — so where the camera positions explain ≥ ``camera_r2`` (0.9) of a position
    component's variance, only the part of it that the cameras do not explain enters the fit. The
    unbiased residual variance s²_c (dof = m − effective parameters, ≤ 3; with fewer than
    ``fit_min_rays`` rays no slope is fitted and dof = m − 1) is tested per channel against
    ``τσ² + σ_n² · χ²_dof(1 − α/3) / dof``: the paper's tolerance plus what sensor noise of σ_n (8-bit)
    produces with probability 1 − α. σ_n is given (``noise_sigma``) or estimated from the field
    (``"auto"``: a low quantile of the froxels' residual variances, :func:`estimate_noise_sigma`); with
    σ_n = 0 and no slope the test is the paper's with ddof 1. Outliers are found on the fit residuals
    with median / MAD as in ``robust`` (scale at least σ_n), and the outlier test refits without them.

How accurate each method is, on rasterised scenes with sensor noise and on path-traced renders, is
measured by ``benchmarks/reduction_table.py`` and ``benchmarks/cycles_classification.py`` (results in
``benchmarks/results/``); :class:`froxwarp.accuracy.MaterialConfusion` defines the score.

Thresholds default to the paper's τσ = 2.0 and τz = 4.0.
"""

from __future__ import annotations

import dataclasses
import enum
import statistics
import time
from typing import Any

import numpy as np
import warp as wp

from .field import FroxelField
from .kernels import classify as _k
from .kernels import tally as _tally_k

__all__ = [
    "CLASS_NAMES",
    "METHODS",
    "Classification",
    "FroxelClass",
    "QUADRATIC_MIN_RAYS",
    "class_tally",
    "classify",
    "estimate_noise_sigma",
    "max_z_score",
    "tally_by_class",
    "unreachable_z_max_rays",
]


class FroxelClass(enum.IntEnum):
    """Per-froxel surface class (stored as int32 in ``FroxelField.classes``); the values are the
    kernels' (:mod:`froxwarp.kernels.classify`), defined there once."""

    UNDETERMINED = _k.UNDETERMINED
    LAMBERTIAN = _k.LAMBERTIAN
    OUTLIER = _k.OUTLIER
    NON_LAMBERTIAN = _k.NON_LAMBERTIAN


#: Class names in class-value order (``CLASS_NAMES[FroxelClass.OUTLIER] == "outlier"``).
CLASS_NAMES = tuple(c.name.lower().replace("_", "-") for c in FroxelClass)
#: Classification methods.
METHODS = ("paper", "robust", "aware")


def max_z_score(n: int | np.ndarray) -> np.ndarray | float:
    """Largest |z| any of n samples can reach with the sample std (ddof 1): (n − 1) / √n (Shiffler 1988)."""
    n = np.asarray(n, dtype=np.float64)
    out = np.where(n >= 2, (n - 1.0) / np.sqrt(np.maximum(n, 1.0)), 0.0)
    return float(out) if out.ndim == 0 else out


def unreachable_z_max_rays(z_threshold: float) -> int:
    """Largest ray count n for which z > ``z_threshold`` is impossible ((n − 1)/√n ≤ τz); 1 if none."""
    n = 1
    while max_z_score(n + 1) <= z_threshold:
        n += 1
    return n


@dataclasses.dataclass(eq=False)
class Classification:
    """Result of :func:`classify`.

    Attributes:
        method: ``paper``, ``robust`` or ``aware``.
        classes: int32 per froxel (:class:`FroxelClass` values), Warp array on the field's device.
        ray_outlier: uint8 per ray: 1 for the outlier rays of OUTLIER froxels, else 0.
        sigma: float32 per froxel, the spread (8-bit scale) the lambertian test compared with its limit
            (``paper``/``robust``: max-channel population std; ``aware``: max-channel residual std).
        outlier_counts: int32 per froxel, outlier rays of OUTLIER froxels (0 elsewhere).
        std_threshold, z_threshold, max_outlier_fraction: the parameters used.
        noise_sigma: σ_n used by ``aware`` (8-bit scale; 0 for the other methods).
        params: any further parameters (``alpha``, ``fit_min_rays``, how σ_n was obtained, …).
        counts: froxels per class name; ray_counts: rays held by the froxels of each class.
        warnings: thresholds that cannot fire and similar, as sentences.
        seconds: wall time of the kernels (synchronised).
    """

    method: str
    classes: wp.array
    ray_outlier: wp.array
    sigma: wp.array
    outlier_counts: wp.array
    std_threshold: float
    z_threshold: float
    max_outlier_fraction: float
    noise_sigma: float
    params: dict[str, Any]
    counts: dict[str, int]
    ray_counts: dict[str, int]
    warnings: list[str]
    seconds: float = 0.0

    def numpy(self) -> np.ndarray:
        """Per-froxel classes as an int32 numpy array."""
        return self.classes.numpy()

    @property
    def num_froxels(self) -> int:
        return int(self.classes.shape[0])

    def fraction(self, cls: FroxelClass | str) -> float:
        """Fraction of froxels in ``cls``."""
        name = cls if isinstance(cls, str) else CLASS_NAMES[int(cls)]
        return self.counts[name] / max(1, self.num_froxels)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "std_threshold": self.std_threshold,
            "z_threshold": self.z_threshold,
            "max_outlier_fraction": self.max_outlier_fraction,
            "noise_sigma": self.noise_sigma,
            "params": dict(self.params),
            "froxels": self.num_froxels,
            "counts": dict(self.counts),
            "ray_counts": dict(self.ray_counts),
            "warnings": list(self.warnings),
            "seconds": self.seconds,
        }

    def __repr__(self) -> str:
        parts = ", ".join(f"{k} {v}" for k, v in self.counts.items())
        encoding = self.params.get("color_encoding", "srgb")
        return (f"Classification({self.method}, τσ={self.std_threshold}, τz={self.z_threshold} on the 8-bit sRGB "
                f"scale{' (linear colour encoded)' if encoding == 'linear' else ''}: {parts})")


_MIN_R2 = 0.9
#: ``aware``: froxels with at least this many rays also fit the quadratic position terms (6 parameters).
QUADRATIC_MIN_RAYS = 12


def _display(field: FroxelField) -> _k.Display:
    """How the kernels bring the field's ray colours to the 8-bit sRGB display scale of the thresholds."""
    scale = float(field.color_scale)
    return _struct(_k.Display, to8=255.0 / scale, to_unit=1.0 / scale, linear=int(field.color_encoding == "linear"))


def _struct(cls, **fields):
    """An instance of the Warp struct ``cls`` with ``fields`` set."""
    instance = cls()
    for name, value in fields.items():
        setattr(instance, name, value)
    return instance


def _outputs(field: FroxelField) -> _k.Outputs:
    """Fresh outputs of a classification kernel (outlier flags zeroed)."""
    return _struct(_k.Outputs, classes=field.per_froxel(wp.int32), sigma=field.per_froxel(wp.float32),
                   outlier_counts=field.per_froxel(wp.int32), ray_outlier=field.per_ray(wp.uint8, zeros=True))


def _thresholds(tau_sigma: float, tau_z: float, fraction: float) -> _k.Thresholds:
    return _struct(_k.Thresholds, tau_sigma=float(tau_sigma), tau_z=float(tau_z), max_outlier_fraction=float(fraction))


#: Froxels with at least this many rays judge whether the std threshold sits below the noise floor.
_WELL_OBSERVED_RAYS = 8


def class_tally(
    classes: wp.array,
    counts: wp.array,
    *,
    counts_after: wp.array | None = None,
    sigma: wp.array | None = None,
    z_max_rays: int = 0,
    std_threshold: float = 0.0,
) -> np.ndarray:
    """Per-class froxel and ray totals and the threshold-reachability counts, reduced on the device.

    Returns int64 ``(kernels.tally.TALLY_SIZE,)`` in the layout of :mod:`froxwarp.kernels.tally`.
    """
    nf = int(counts.shape[0])
    for name, array in (("classes", classes), ("counts_after", counts_after), ("sigma", sigma)):
        if array is not None and array.shape[0] < nf:
            raise ValueError(f"{name} has {array.shape[0]} entries for {nf} froxels")
    dev = classes.device
    out = wp.zeros(_tally_k.TALLY_SIZE, dtype=wp.int64, device=dev)
    empty_i = wp.empty(0, dtype=wp.int32, device=dev)
    if nf:
        threads = min(nf, _tally_k.THREADS)
        no_sigma = wp.empty(0, dtype=wp.float32, device=dev)
        wp.launch(_tally_k.class_tally, dim=threads,
                  inputs=[classes, counts, counts_after if counts_after is not None else empty_i,
                          sigma if sigma is not None else no_sigma, nf, threads, int(z_max_rays),
                          _WELL_OBSERVED_RAYS, float(std_threshold)],
                  outputs=[out], device=dev)
    return out.numpy()


def tally_by_class(tally: np.ndarray, start: int) -> dict[str, int]:
    """Four entries of a :func:`class_tally` result from ``start`` (``kernels.tally.FROXELS``, ``RAYS``, …) as
    {class name: value}."""
    return {CLASS_NAMES[c]: int(tally[start + c]) for c in FroxelClass}


def _camera_coefficients(field: FroxelField) -> tuple[wp.array, wp.array]:
    cu, cv = field.grid.camera_coefficients(field.cameras)
    dev = field.device
    return wp.array(cu, dtype=wp.vec3d, device=dev), wp.array(cv, dtype=wp.vec3d, device=dev)


def _normal_quantile(p: float) -> float:
    return statistics.NormalDist().inv_cdf(p)


def _check_field(field: FroxelField) -> None:
    if field.reduction is not None:
        raise ValueError(
            f"classify needs a full field; this one was reduced by {field.reduction!r} (its synthetic rays "
            "are summaries, not observations). Classify the field before reducing it."
        )


def _aware_launch(field, *, tau_sigma, tau_z, fraction, noise_var, z_alpha, fit_min_rays, ridge, estimate_only,
                  min_r2=None, quadratic_min_rays=None):
    """Run the ``aware`` kernel: (outputs, resid_var, resid_dof)."""
    dev = field.device
    coef_u, coef_v = _camera_coefficients(field)
    cams = field.cameras
    cam_xy = wp.array((cams.positions[:, :2] - cams.positions[:, :2].mean(axis=0)) / max(cams.baseline, 1e-12),
                      dtype=wp.vec2d, device=dev)
    geom = _struct(_k.RayGeometry, coef_u=coef_u, coef_v=coef_v, cam_xy=cam_xy, ray_camera=field.ray_camera,
                   ray_pixel=field.ray_pixel, ray_depth=field.ray_depth)
    quadratic = QUADRATIC_MIN_RAYS if quadratic_min_rays is None else int(quadratic_min_rays)
    params = _struct(_k.AwareParams, noise_var=float(noise_var), z_alpha=float(z_alpha), fit_min_rays=int(fit_min_rays),
                     quadratic_min_rays=min(quadratic, 2**31 - 1),
                     ridge=float(ridge), min_r2=float(_MIN_R2 if min_r2 is None else min_r2))
    out = _outputs(field)
    resid_var = field.per_froxel(wp.float32)
    resid_dof = field.per_froxel(wp.float32)
    if field.num_froxels:
        wp.launch(
            _k.classify_aware, dim=field.num_froxels,
            inputs=[field.offsets, field.ray_color, _display(field), geom, _thresholds(tau_sigma, tau_z, fraction),
                    params, int(estimate_only), field.per_ray(wp.float32)],
            outputs=[out, resid_var, resid_dof], device=dev,
        )
    return out, resid_var, resid_dof


def estimate_noise_sigma(
    field: FroxelField,
    *,
    quantile: float = 0.2,
    fit_min_rays: int = 6,
    quadratic_min_rays: int = QUADRATIC_MIN_RAYS,
    ridge: float = 1e-3,
    camera_r2: float = _MIN_R2,
    min_dof: int = 3,
    return_info: bool = False,
):
    """Estimate the per-ray colour noise σ_n (8-bit scale) of a field from its froxels.

    The ``aware`` kernel's position-fit residual variance s² (unbiased, mean of the 3 channels) is, for
    a lambertian froxel with noise σ_n, distributed as σ_n² · χ²_ν / ν with ν = 3 · dof. View-dependent
    froxels only add variance, so the estimate uses a *low* quantile: σ_n² = the ``quantile``
    (default 20 %) quantile of s² / q_ν, where q_ν is the same quantile of χ²_ν / ν (Wilson–Hilferty).
    It stays close to σ_n as long as well over ``quantile`` of the froxels are lambertian. Froxels with
    fewer than ``min_dof`` degrees of freedom or a mean colour near clipping (any channel outside
    [8, 247] on the 8-bit scale: noise is cut off at black and white) are left out. The result includes
    8-bit quantisation (1/12 level²) and any shading the linear fit does not model.

    Returns σ_n, or (σ_n, info dict) with ``return_info``.
    """
    _check_field(field)
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must be in (0, 1), got {quantile}")
    _, resid_var, resid_dof = _aware_launch(
        field, tau_sigma=0.0, tau_z=0.0, fraction=0.0, noise_var=0.0, z_alpha=0.0, fit_min_rays=fit_min_rays,
        ridge=ridge, estimate_only=True, min_r2=camera_r2, quadratic_min_rays=quadratic_min_rays)
    nf = field.num_froxels
    dev = field.device
    samples = wp.empty(2 * max(1, nf), dtype=wp.float64, device=dev)  # the sort's scratch: twice the room
    used = wp.zeros(1, dtype=wp.int64, device=dev)
    n_used = 0
    if nf:
        threads = min(nf, _tally_k.THREADS)
        for relaxed in (False, True):  # no froxel qualifies: fall back to every froxel with a fit
            wp.launch(_k.noise_samples, dim=threads,
                      inputs=[resid_var, resid_dof, field.mean_color, _display(field), float(min_dof), _normal_quantile(quantile),
                              relaxed, nf, threads], outputs=[samples, used], device=dev)
            n_used = int(used.numpy()[0])
            if n_used:
                break
    sigma = 0.0
    if n_used:
        wp.utils.radix_sort_pairs(samples, wp.empty(2 * nf, dtype=wp.int32, device=dev), nf)  # +inf sorts last
        position = (n_used - 1) * quantile  # numpy's default ("linear") quantile of the n_used samples
        below = int(np.floor(position))
        pair = samples[below : min(below + 2, n_used)].numpy()
        sigma = float(np.sqrt(_lerp(pair[0], pair[-1], position - below)))
    info = {"froxels_used": n_used, "froxels": nf, "min_dof": min_dof, "quantile": quantile}
    return (sigma, info) if return_info else sigma


def _lerp(a: float, b: float, t: float) -> float:
    """numpy's interpolation between two order statistics (``numpy.lib._function_base_impl._lerp``)."""
    diff = b - a
    return b - diff * (1.0 - t) if t >= 0.5 else a + diff * t


def classify(
    field: FroxelField,
    *,
    std_threshold: float = 2.0,
    z_threshold: float = 4.0,
    method: str = "paper",
    max_outlier_fraction: float = 0.25,
    noise_sigma: float | str | None = "auto",
    alpha: float = 1e-3,
    fit_min_rays: int = 6,
    quadratic_min_rays: int = QUADRATIC_MIN_RAYS,
    ridge: float = 1e-3,
    camera_r2: float = _MIN_R2,
    assign: bool = False,
) -> Classification:
    """Classify every froxel of a (full, unreduced) field; see the module docstring for the rules.

    Args:
        field: the froxel field (any device; the kernels run there).
        std_threshold: τσ on the 8-bit scale (paper: 2.0).
        z_threshold: τz (paper: 4.0).
        method: ``"paper"``, ``"robust"`` (median/MAD outliers) or ``"aware"`` (noise- and
            position-aware).
        max_outlier_fraction: "a few" outliers = at most ``max(1, ⌊fraction · n⌋)`` of n rays.
        noise_sigma: ``aware`` only: sensor noise σ_n on the 8-bit scale, ``"auto"`` to estimate it from
            the field (:func:`estimate_noise_sigma`), or None / 0 for none.
        alpha: ``aware`` only: false-alarm rate per lambertian froxel of the noise allowance.
        fit_min_rays: ``aware`` only: rays needed to fit the sub-froxel colour slope (≥ 5).
        quadratic_min_rays: ``aware`` only: rays needed to also fit the quadratic position terms
            (u², u·v, v²: curvature of a texture or pixel filter across the footprint; ≥ 8; a froxel also
            needs ``fit_min_rays`` for any slope).
        ridge: ``aware`` only: ridge term of the slope fit, px² per ray.
        camera_r2: ``aware`` only: a position component whose variance the camera positions explain
            to at least this share is treated as ambiguous (texture or view?): its camera-explained
            part is left out of the slope fit, so a colour change linear in the camera stays visible.
        assign: also store the classes in ``field.classes`` (saved with the field, exported to PLY);
            by default the field is left as it was.

    Returns:
        a :class:`Classification` (classes on the field's device, counts, warnings).
    """
    _check_field(field)
    if method not in METHODS:
        raise ValueError(f"unknown classification method {method!r}; choose from {METHODS}")
    for name, value in (("std_threshold", std_threshold), ("z_threshold", z_threshold)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 (8-bit scale), got {value}")
    if not 0.0 <= max_outlier_fraction < 1.0:
        raise ValueError(f"max_outlier_fraction must be in [0, 1), got {max_outlier_fraction}")
    dev = field.device
    nf = field.num_froxels
    params: dict[str, Any] = {"color_encoding": field.color_encoding,
                              "threshold_scale": "8-bit sRGB display values" + (
                                  " (linear colour sRGB-encoded first)" if field.color_encoding == "linear" else "")}
    warnings: list[str] = []
    used_noise = 0.0
    wp.synchronize_device(dev)
    start = time.perf_counter()
    if method in ("paper", "robust"):
        out = _outputs(field)
        common = [field.offsets, field.ray_color, _display(field),
                  _thresholds(std_threshold, z_threshold, max_outlier_fraction)]
        if nf and method == "paper":
            wp.launch(_k.classify_paper, dim=nf, inputs=common, outputs=[out], device=dev)
        elif nf:
            wp.launch(_k.classify_robust, dim=nf, inputs=common + [field.per_ray(wp.float32)], outputs=[out],
                      device=dev)
    else:
        if int(fit_min_rays) < 5:
            raise ValueError(f"fit_min_rays must be >= 5 (3 parameters and at least 2 residual dof), got {fit_min_rays}")
        if int(quadratic_min_rays) < 8:
            raise ValueError(f"quadratic_min_rays must be >= 8 (6 parameters and at least 2 residual dof), got "
                             f"{quadratic_min_rays}")
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {alpha}")
        if isinstance(noise_sigma, str):
            if noise_sigma != "auto":
                raise ValueError(f"noise_sigma must be a number, 'auto' or None, got {noise_sigma!r}")
            used_noise, info = estimate_noise_sigma(field, fit_min_rays=fit_min_rays,
                                                    quadratic_min_rays=quadratic_min_rays, ridge=ridge, camera_r2=camera_r2,
                                                    return_info=True)
            params["noise_source"] = "estimated"
            params["noise_estimate"] = info
            if info["froxels_used"] < 100:
                warnings.append(
                    f"noise level estimated from only {info['froxels_used']} froxels (σ_n = {used_noise:.3g}); "
                    "pass noise_sigma explicitly for a field this small")
        else:
            used_noise = 0.0 if noise_sigma is None else float(noise_sigma)
            if not (np.isfinite(used_noise) and used_noise >= 0):
                raise ValueError(f"noise_sigma must be >= 0 (8-bit scale), got {noise_sigma}")
            params["noise_source"] = "given"
        z_alpha = _normal_quantile(1.0 - alpha / 3.0)
        params.update(alpha=alpha, z_alpha=z_alpha, fit_min_rays=int(fit_min_rays),
                      quadratic_min_rays=int(quadratic_min_rays), ridge=ridge, camera_r2=camera_r2)
        out, _, _ = _aware_launch(
            field, tau_sigma=std_threshold, tau_z=z_threshold, fraction=max_outlier_fraction,
            noise_var=used_noise**2, z_alpha=z_alpha, fit_min_rays=fit_min_rays, ridge=ridge, estimate_only=False,
            min_r2=camera_r2, quadratic_min_rays=quadratic_min_rays)
    wp.synchronize_device(dev)
    seconds = time.perf_counter() - start

    z_max_rays = unreachable_z_max_rays(z_threshold) if method == "paper" else 0
    tally = class_tally(out.classes, field.counts, sigma=out.sigma, z_max_rays=z_max_rays, std_threshold=std_threshold)
    if method == "paper":
        warnings.extend(_z_reachability_warnings(tally, z_max_rays, z_threshold))
    if method in ("paper", "robust"):
        warnings.extend(_noise_floor_warnings(tally, out.sigma, field.counts, std_threshold))
    warnings.extend(_hdr_warnings(field))
    result = Classification(
        method=method, classes=out.classes, ray_outlier=out.ray_outlier, sigma=out.sigma,
        outlier_counts=out.outlier_counts, std_threshold=float(std_threshold), z_threshold=float(z_threshold),
        max_outlier_fraction=float(max_outlier_fraction), noise_sigma=float(used_noise), params=params,
        counts=tally_by_class(tally, _tally_k.FROXELS), ray_counts=tally_by_class(tally, _tally_k.RAYS), warnings=warnings,
        seconds=seconds,
    )
    if assign:
        field.classes = out.classes
    return result


def _noise_floor_warnings(tally: np.ndarray, sigma: wp.array, counts: wp.array, std_threshold: float) -> list[str]:
    """Warn when the std threshold sits below the typical (median) spread of well-observed froxels (sensor
    noise). The device tally decides; the median itself is computed on the host only for the message."""
    n_sel = int(tally[_tally_k.WELL_OBSERVED])
    if n_sel < 100 or 2 * int(tally[_tally_k.ABOVE_STD]) < n_sel:  # fewer than half above: median <= threshold
        return []
    sigma_np = sigma.numpy()
    typical = float(np.median(sigma_np[counts.numpy() >= _WELL_OBSERVED_RAYS]))
    if typical <= std_threshold:
        return []
    return [
        f"std threshold {std_threshold:g} is below the median spread of the froxels with >= {_WELL_OBSERVED_RAYS} "
        f"rays (sigma = {typical:.2f} on the 8-bit scale): most of them fail the lambertian test, which suggests "
        "sensor noise; method='aware' accounts for it"
    ]


def _hdr_warnings(field: FroxelField) -> list[str]:
    """Linear fields with froxels brighter than display white: say how they were compared."""
    if field.color_encoding != "linear" or not field.num_froxels:
        return []
    bright = int(np.count_nonzero(field.numpy("mean_color").max(axis=1) > 1.0))
    if not bright:
        return []
    return [f"{bright} of {field.num_froxels} froxels are brighter than display white (linear colour > 1); they "
            "are compared on the sRGB curve continued above 1 (1.0 → 255, 2.0 → 345), not clipped"]


def _z_reachability_warnings(tally: np.ndarray, n_max: int, z_threshold: float) -> list[str]:
    if n_max < 2:
        return []
    n_tested = int(tally[_tally_k.TESTED])
    n_aff = int(tally[_tally_k.UNREACHABLE])
    all_small = int(tally[_tally_k.SMALL])
    return [
        f"z threshold {z_threshold:g} unreachable for froxels with n <= {n_max} rays (max z = (n-1)/sqrt(n) = "
        f"{max_z_score(n_max):.3f} at n = {n_max}): {n_aff} of the {n_tested} froxels that failed the std test "
        f"({100.0 * n_aff / max(1, n_tested):.1f} %) can never be outliers ({all_small} froxels in all have "
        f"2..{n_max} rays); method='robust' has no such bound"
    ]
