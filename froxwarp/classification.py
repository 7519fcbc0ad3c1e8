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

``"model"`` (per-froxel model choice under measured noise; :mod:`froxwarp.model_select`)
    Nested weighted least squares per froxel — constant, + hit position inside the froxel (texture, linear then
    quadratic), + ray direction (linear, then quadratic) — with a per-ray noise variance measured from the
    capture per colour channel and intensity (Poisson-Gaussian noise grows with the signal) and per camera.
    A direction term the hit positions explain is dropped (texture first; its rank is reported). LAMBERTIAN
    when the position model fits within ``tolerance`` plus the noise, or within τσ with no significant
    direction term (χ² test); else OUTLIER when a few rays' standardized residuals exceed τz times their
    robust scale and the rest fit, else NON_LAMBERTIAN. ``Classification.degree`` is the model chosen (the
    SH degree :mod:`froxwarp.gaussians` exports).

How accurate each method is, on rasterised scenes with sensor noise and on path-traced renders, is
measured by ``benchmarks/reduction_table.py`` and ``benchmarks/cycles_classification.py`` (results in
``benchmarks/results/``); :class:`froxwarp.accuracy.MaterialConfusion` defines the score.

Thresholds default to the paper's τσ = 2.0 and τz = 4.0.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import Any

import numpy as np
import warp as wp

from ._device import synchronize_stream
from ._launch import display_of, new_outputs, tally_threads, thresholds_of
from .aware import AwareOptions, check_full_field, estimate_noise, normal_quantile, run_aware
from .field import FroxelField
from .kernels import classify as _k
from .kernels import model_select as _km
from .model_select import ModelOptions, estimate_noise_profile, run_model
from .kernels import tally as _tally_k

__all__ = [
    "CLASS_NAMES",
    "METHODS",
    "AwareOptions",
    "Classification",
    "FroxelClass",
    "ModelOptions",
    "class_tally",
    "classify",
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
METHODS = ("paper", "robust", "aware", "model")


def max_z_score(n: int | np.ndarray) -> np.ndarray | float:
    """Largest |z| any of n samples can reach with the sample std (ddof 1): (n − 1) / √n (Shiffler 1988)."""
    n = np.asarray(n, dtype=np.float64)
    out = np.where(n >= 2, (n - 1.0) / np.sqrt(np.maximum(n, 1.0)), 0.0)
    return float(out) if out.ndim == 0 else out


def unreachable_z_max_rays(z_threshold: float) -> int:
    """Largest ray count n for which z > ``z_threshold`` is impossible ((n − 1)/√n ≤ τz); 1 if none; at most
    2^31 − 1 (a froxel's ray count is int32). Closed form √n ≤ (τz + √(τz² + 4)) / 2, then checked exactly."""
    limit = 2**31 - 1
    root = (z_threshold + np.sqrt(z_threshold * z_threshold + 4.0)) / 2.0
    if not root * root < limit:
        return limit
    n = max(1, int(root * root))
    while n > 1 and max_z_score(n) > z_threshold:
        n -= 1
    while n < limit and max_z_score(n + 1) <= z_threshold:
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
        degree: ``model`` only: int32 per froxel, the colour model chosen (0 constant, 1 / 2 linear /
            quadratic in the ray direction, 3 none of them fits, −1 no direction model: the class's default);
            ``froxwarp.gaussians`` exports it as the SH degree. None for the other methods.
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
    degree: wp.array | None = None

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
        threads = tally_threads(nf, dev)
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


def classify(
    field: FroxelField,
    *,
    method: str = "paper",
    std_threshold: float = 2.0,
    z_threshold: float = 4.0,
    max_outlier_fraction: float = 0.25,
    aware: AwareOptions | None = None,
    model: ModelOptions | None = None,
    assign: bool = False,
) -> Classification:
    """Classify every froxel of a (full, unreduced) field; see the module docstring for the rules.

    Args:
        field: the froxel field (any device; the kernels run there).
        method: ``"paper"``, ``"robust"`` (median/MAD outliers) or ``"aware"`` (noise- and
            position-aware).
        std_threshold: τσ on the 8-bit sRGB display scale (paper: 2.0).
        z_threshold: τz (paper: 4.0).
        max_outlier_fraction: "a few" outliers = at most ``max(1, ⌊fraction · n⌋)`` of n rays.
        aware: the options of ``method="aware"`` (:class:`~froxwarp.aware.AwareOptions`; default: noise
            estimated from the field); an error with another method.
        model: the options of ``method="model"`` (:class:`~froxwarp.model_select.ModelOptions`); an error
            with another method.
        assign: also store the classes in ``field.classes`` (saved with the field, exported to PLY);
            by default the field is left as it was.

    Returns:
        a :class:`Classification` (classes on the field's device, counts, warnings).
    """
    check_full_field(field)
    if method not in METHODS:
        raise ValueError(f"unknown classification method {method!r}; choose from {METHODS}")
    if aware is not None and method != "aware":
        raise ValueError(f"aware options are for method='aware', not {method!r}")
    if model is not None and method != "model":
        raise ValueError(f"model options are for method='model', not {method!r}")
    for name, value in (("std_threshold", std_threshold), ("z_threshold", z_threshold)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 (8-bit scale), got {value!r}")
    if not 0.0 <= max_outlier_fraction < 1.0:
        raise ValueError(f"max_outlier_fraction must be in [0, 1), got {max_outlier_fraction}")
    dev = field.device
    nf = field.num_froxels
    params: dict[str, Any] = {"color_encoding": field.color_encoding,
                              "threshold_scale": "8-bit sRGB display values" + (
                                  " (linear colour sRGB-encoded first)" if field.color_encoding == "linear" else "")}
    warnings: list[str] = []
    used_noise = 0.0
    degree = None
    synchronize_stream(dev)
    start = time.perf_counter()
    if method in ("paper", "robust"):
        out = new_outputs(field)
        common = [field.offsets, field.ray_color, display_of(field),
                  thresholds_of(std_threshold, z_threshold, max_outlier_fraction)]
        if nf and method == "paper":
            wp.launch(_k.classify_paper, dim=nf, inputs=common, outputs=[out], device=dev)
        elif nf:
            wp.launch(_k.classify_robust, dim=nf, inputs=common + [field.per_ray(wp.float32)], outputs=[out],
                      device=dev)
    elif method == "model":
        options_m = model or ModelOptions()
        profile = estimate_noise_profile(field, options=options_m) if options_m.noise == "auto" else options_m.noise
        warnings.extend(profile.info.get("warnings", []))
        params.update(options_m.to_dict(), noise_profile=profile.to_dict())
        out, extra = run_model(field, options_m, profile, tau_sigma=std_threshold, tau_z=z_threshold,
                               fraction=max_outlier_fraction)
        degree = extra.degree
        used_noise = profile.std_at(128.0)
        warnings.extend(_model_warnings(extra, nf, params))
    else:
        options = aware or AwareOptions()
        fit = None
        if options.noise_sigma == "auto":
            used_noise, info, fit = estimate_noise(field, options=options)
            params["noise_source"] = "estimated"
            params["noise_estimate"] = info
            if info["froxels_used"] < 100:
                warnings.append(
                    f"noise level estimated from only {info['froxels_used']} froxels (σ_n = {used_noise:.3g}); "
                    "pass AwareOptions(noise_sigma=...) for a field this small")
        else:
            used_noise = 0.0 if options.noise_sigma is None else float(options.noise_sigma)
            params["noise_source"] = "given"
        params.update(options.to_dict(), z_alpha=normal_quantile(1.0 - options.alpha / 3.0))
        out, _ = run_aware(field, options, tau_sigma=std_threshold, tau_z=z_threshold,
                           fraction=max_outlier_fraction, noise_var=used_noise**2, fit=fit)
    synchronize_stream(dev)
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
        seconds=seconds, degree=degree,
    )
    if assign:
        field.classes = out.classes
    return result


def _model_warnings(extra, nf: int, params: dict[str, Any]) -> list[str]:
    """``model``: the degree histogram into ``params`` and a warning where the direction model fell back."""
    if not nf:
        return []
    out = wp.zeros(7, dtype=wp.int64, device=extra.flags.device)
    threads = tally_threads(nf, extra.flags.device)
    wp.launch(_km.flag_tally, dim=threads, inputs=[extra.flags, extra.degree, nf, threads], outputs=[out],
              device=extra.flags.device)
    t = out.numpy()
    params["degree_counts"] = {str(d): int(t[3 + d]) for d in range(-1, 4)}
    params["rank_deficient_froxels"] = int(t[0])
    params["no_direction_froxels"] = int(t[1])
    if not t[0]:
        return []
    return [f"{int(t[0])} of the {nf} froxels have rays the position model does not explain and a rank-deficient "
            f"direction model (their cameras lie on one line, or the hit positions explain the directions; {int(t[1])} "
            "without any direction term): the model choice there used the direction terms it could fit (degree -1 "
            "where none)"]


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
    out = wp.zeros(1, dtype=wp.int64, device=field.device)
    threads = tally_threads(field.num_froxels, field.device)
    wp.launch(_tally_k.count_brighter, dim=threads, inputs=[field.mean_color, 1.0, threads], outputs=[out],
              device=field.device)
    bright = int(out.numpy()[0])  # counted on the device: one number read back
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
    if n_aff == 0:  # no froxel that reached the z test was too small for it: nothing to say ("0 of the 0")
        return []
    return [
        f"z threshold {z_threshold:g} unreachable for froxels with n <= {n_max} rays (max z = (n-1)/sqrt(n) = "
        f"{max_z_score(n_max):.3f} at n = {n_max}): {n_aff} of the {n_tested} froxels that failed the std test "
        f"({100.0 * n_aff / max(1, n_tested):.1f} %) can never be outliers ({all_small} froxels in all have "
        f"2..{n_max} rays); method='robust' has no such bound"
    ]
