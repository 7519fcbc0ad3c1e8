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
    position, a view-dependent highlight a function of the camera). On a planar array the two can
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

Measured on the classroom scene (``benchmarks/reduction_table.py``): with sensor noise of σ = 3 the
paper's rule calls 96 % of the diffuse froxels non-lambertian (balanced accuracy 0.52), ``aware``
reaches 0.90 (0.95 without noise). See :class:`MaterialConfusion` for how accuracy is defined.

Thresholds default to the paper's τσ = 2.0 and τz = 4.0.
"""

from __future__ import annotations

import dataclasses
import enum
import statistics
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import warp as wp

from .field import FroxelField
from .kernels import classify as _k
from .kernels import labels as _label_k
from .kernels import tally as _tally_k

__all__ = [
    "CLASS_NAMES",
    "METHODS",
    "Classification",
    "FroxelClass",
    "MaterialConfusion",
    "classify",
    "estimate_noise_sigma",
    "froxel_materials",
    "material_confusion",
    "view_dependence_reference",
    "max_z_score",
    "unreachable_z_max_rays",
]


class FroxelClass(enum.IntEnum):
    """Per-froxel surface class (stored as int32 in ``FroxelField.classes``)."""

    UNDETERMINED = 0
    LAMBERTIAN = 1
    OUTLIER = 2
    NON_LAMBERTIAN = 3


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


def _per_froxel(field: FroxelField, dtype) -> wp.array:
    return wp.empty(field.num_froxels, dtype=dtype, device=field.device)


def _per_ray(field: FroxelField, dtype, *, zeros: bool = False) -> wp.array:
    """One value per ray, at least one (kernel scratch, outlier flags)."""
    return (wp.zeros if zeros else wp.empty)(max(1, field.num_rays), dtype=dtype, device=field.device)


def _struct(cls, **fields):
    """An instance of the Warp struct ``cls`` with ``fields`` set."""
    instance = cls()
    for name, value in fields.items():
        setattr(instance, name, value)
    return instance


def _outputs(field: FroxelField) -> _k.Outputs:
    """Fresh outputs of a classification kernel (outlier flags zeroed)."""
    return _struct(_k.Outputs, classes=_per_froxel(field, wp.int32), sigma=_per_froxel(field, wp.float32),
                   outlier_counts=_per_froxel(field, wp.int32), ray_outlier=_per_ray(field, wp.uint8, zeros=True))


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


def _per_class(tally: np.ndarray, start: int) -> dict[str, int]:
    """Four tally entries from ``start`` as {class name: value}."""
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
    resid_var = _per_froxel(field, wp.float32)
    resid_dof = _per_froxel(field, wp.float32)
    if field.num_froxels:
        wp.launch(
            _k.classify_aware, dim=field.num_froxels,
            inputs=[field.offsets, field.ray_color, _display(field), geom, _thresholds(tau_sigma, tau_z, fraction),
                    params, int(estimate_only), _per_ray(field, wp.float32)],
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
    assign: bool = True,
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
        assign: also store the classes in ``field.classes``.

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
            wp.launch(_k.classify_robust, dim=nf, inputs=common + [_per_ray(field, wp.float32)], outputs=[out],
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
        counts=_per_class(tally, _tally_k.FROXELS), ray_counts=_per_class(tally, _tally_k.RAYS), warnings=warnings,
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


# -- accuracy against per-pixel material ids -------------------------------------------------------------


@dataclasses.dataclass
class MaterialConfusion:
    """Per-material class counts and the binary view-(in)dependence score of one classification.

    The binary task: is a froxel's surface **view-dependent**? Ground truth: the kind of the froxel's
    majority material (the most frequent material id among its rays, looked up at each ray's frame,
    camera and pixel): ``view_dependent`` kinds (default glossy, metal) are positives,
    ``view_independent`` kinds (default diffuse) negatives; other kinds (emissive, background) and
    froxels whose majority share is below ``min_purity`` are not scored. Prediction: LAMBERTIAN →
    view-independent; OUTLIER and NON_LAMBERTIAN → view-dependent (an outlier froxel cannot be kept as
    one colour either); UNDETERMINED froxels (< 2 rays) are not scored and counted in ``undetermined``.

    A material label is not the whole truth for a rasterised render: a glossy or metal surface changes
    colour with the view only inside its highlights (with point lights and no environment map, most
    of a metal rail is as view-independent as a wall). With ``view_dependent_truth`` (per froxel,
    e.g. :func:`view_dependence_reference` of a noise- and texture-free render of the same scene) the
    positives are only the view-dependent-kind froxels that really change colour across their rays;
    the others are not scored and counted in ``view_independent_positives``. Negatives stay all
    froxels of view-independent kinds, unless ``truth_for_negatives`` also leaves out those the truth
    calls view-dependent (counted in ``view_dependent_negatives``).

    ``tpr`` = TP / (TP + FN) (view-dependent froxels found), ``tnr`` = TN / (TN + FP) (diffuse
    froxels called lambertian), ``balanced_accuracy`` = (tpr + tnr) / 2: 0.5 for a constant answer,
    1.0 for a perfect one, independent of how many froxels each side has. ``*_rays`` weight every
    froxel by its ray count instead of 1.
    """

    label: str
    view_dependent: tuple[str, ...]
    view_independent: tuple[str, ...]
    min_purity: float
    materials: list[dict[str, Any]]
    kinds: dict[str, dict[str, int]]
    tp: int
    fn: int
    tn: int
    fp: int
    undetermined: int
    unscored: int
    view_independent_positives: int
    view_dependent_negatives: int
    tpr: float
    tnr: float
    balanced_accuracy: float
    tpr_rays: float
    tnr_rays: float
    balanced_accuracy_rays: float

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def table(self) -> str:
        """Per-material rows as a markdown table (froxels and % per class)."""
        head = "| material | kind | froxels | " + " | ".join(CLASS_NAMES) + " |"
        rows = [head, "|" + "---|" * (3 + len(CLASS_NAMES))]
        for m in self.materials:
            tot = max(1, m["froxels"])
            rows.append(f"| {m['name']} | {m['kind']} | {m['froxels']} | "
                        + " | ".join(f"{100.0 * m['classes'][c] / tot:.1f} %" for c in CLASS_NAMES) + " |")
        return "\n".join(rows)


def view_dependence_reference(
    reference: FroxelField, field: FroxelField | None = None, *, std_threshold: float = 2.0
) -> np.ndarray:
    """Per-froxel "really view-dependent" flags from a clean reference field.

    ``reference`` is the same scene and cameras rendered without noise and without textures (same
    depth, hence the same froxels): what still differs between its rays is view-dependent shading
    (or a mix of surfaces). A froxel is view-dependent when the paper's rule at ``std_threshold``
    calls it OUTLIER or NON_LAMBERTIAN there. Pass ``field`` to check that the froxels match.
    """
    if field is not None and (reference.num_froxels != field.num_froxels
                              or not np.array_equal(reference.numpy("keys"), field.numpy("keys"))):
        raise ValueError("reference and field do not have the same froxels (render them with the same depth)")
    c = classify(reference, method="paper", std_threshold=std_threshold, assign=False)
    return c.numpy() >= FroxelClass.OUTLIER


def froxel_materials(field: FroxelField, material_ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(majority material id, its share of the froxel's rays) per froxel, by a Warp kernel.

    ``material_ids`` is (T, N, H, W) (or (N, H, W) for 4D) integer ids per frame, camera and pixel; without
    it, the field's own label summary (``majority_label``, ``label_purity``, from the light field's
    labels) is returned.
    """
    if material_ids is None:
        if not field.has_labels:
            raise ValueError("the field has no labels (its light field had none): pass material_ids")
        return field.numpy("majority_label"), field.numpy("label_purity")
    ids = np.asarray(material_ids)
    if ids.ndim == 3:
        ids = ids[None]
    want = (field.num_frames, field.cameras.num_cameras, field.cameras.height, field.cameras.width)
    if ids.shape != want:
        raise ValueError(f"material_ids must have shape (T, N, H, W) = {want}, got {ids.shape}")
    if ids.dtype not in (np.uint8, np.uint16, np.int32):
        if ids.size and (ids.min() < np.iinfo(np.int32).min or ids.max() > np.iinfo(np.int32).max):
            raise ValueError("material ids do not fit int32")
        ids = ids.astype(np.int32)
    wdtype = {np.dtype(np.uint8): wp.uint8, np.dtype(np.uint16): wp.uint16, np.dtype(np.int32): wp.int32}[ids.dtype]
    dev = field.device
    material = _per_froxel(field, wp.int32)
    purity = _per_froxel(field, wp.float32)
    scratch = _per_ray(field, wp.int32)
    # froxels are sorted by key, time slice first: each frame's froxels are one contiguous range
    bounds = np.searchsorted(field.froxel_frame(), np.arange(field.num_frames + 1))
    for frame, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if b > a:
            wp.launch(_label_k.majority_label, dim=int(b - a),
                      inputs=[field.offsets[a : b + 1], field.ray_camera, field.ray_pixel,
                              wp.array(np.ascontiguousarray(ids[frame]), dtype=wdtype, device=dev), scratch, 0],
                      outputs=[material[a:b], purity[a:b]], device=dev)
    return material.numpy(), purity.numpy()


def material_confusion(
    field: FroxelField,
    classes: Classification | wp.array | np.ndarray | None,
    scene_render: Any = None,
    *,
    material_ids: np.ndarray | None = None,
    materials: Mapping[int, Any] | None = None,
    view_dependent: Sequence[str] = ("glossy", "metal"),
    view_independent: Sequence[str] = ("diffuse",),
    min_purity: float = 0.0,
    label: str | None = None,
    froxel_material: tuple[np.ndarray, np.ndarray] | None = None,
    view_dependent_truth: np.ndarray | None = None,
    truth_for_negatives: bool = False,
) -> MaterialConfusion:
    """Per-material confusion and balanced accuracy of a classification (see :class:`MaterialConfusion`).

    Args:
        field: the classified (full) field.
        classes: a :class:`Classification`, per-froxel classes, or None for ``field.classes``.
        scene_render: anything with ``material_ids`` (T, N, H, W) and ``materials`` {id: info with
            ``.name`` and ``.kind``} (``froxwarp.scenes`` renders); or pass both keywords instead. A field
            froxelized from a light field with labels needs only ``materials`` (its labels are the ids).
        min_purity: score only froxels whose majority material holds at least this share of their rays.
        froxel_material: a precomputed :func:`froxel_materials` result (to score several
            classifications of one field without repeating the lookup).
        view_dependent_truth: optional bool per froxel: which froxels really are view-dependent
            (restricts the positives, see :class:`MaterialConfusion`).
        truth_for_negatives: with ``view_dependent_truth``, also leave out of the negatives the froxels
            of view-independent kinds that the truth calls view-dependent (a diffuse froxel whose clean
            rays still differ — a shadow edge, an occlusion boundary — is not a clean lambertian
            example either way); they are counted in ``view_dependent_negatives``.
    """
    if classes is None:
        if field.classes is None:
            raise ValueError("field is not classified: pass classes or run classify() first")
        classes = field.classes
    if isinstance(classes, Classification):
        label = label or classes.method
        cls_np = classes.numpy()
    elif isinstance(classes, wp.array):
        cls_np = classes.numpy()
    else:
        cls_np = np.asarray(classes)
    if cls_np.shape != (field.num_froxels,):
        raise ValueError(f"classes must have one entry per froxel ({field.num_froxels}), got shape {cls_np.shape}")
    if scene_render is not None:
        material_ids = scene_render.material_ids if material_ids is None else material_ids
        materials = scene_render.materials if materials is None else materials
    if materials is None or (material_ids is None and froxel_material is None and not field.has_labels):
        raise ValueError("material_confusion needs materials and material ids (a scene render, both keywords, or a "
                         "field froxelized from a light field with labels)")
    mat, purity = froxel_material if froxel_material is not None else froxel_materials(field, material_ids)
    counts = field.numpy("counts").astype(np.int64)
    kind_of = {int(i): getattr(info, "kind", None) or info["kind"] for i, info in materials.items()}
    name_of = {int(i): getattr(info, "name", None) or info["name"] for i, info in materials.items()}
    n_cls = len(FroxelClass)

    ids_present = np.unique(mat[mat >= 0])
    per_mat = []
    kinds: dict[str, dict[str, int]] = {}
    for mid in ids_present:
        sel = mat == mid
        hist = np.bincount(cls_np[sel], minlength=n_cls)
        kind = kind_of.get(int(mid), "unknown")
        entry = {"id": int(mid), "name": name_of.get(int(mid), f"material {mid}"), "kind": kind,
                 "froxels": int(sel.sum()), "rays": int(counts[sel].sum()),
                 "classes": {CLASS_NAMES[c]: int(hist[c]) for c in range(n_cls)}}
        per_mat.append(entry)
        k = kinds.setdefault(kind, {CLASS_NAMES[c]: 0 for c in range(n_cls)})
        for c in range(n_cls):
            k[CLASS_NAMES[c]] += int(hist[c])

    top = int(max(ids_present.max(initial=0), max(kind_of, default=0))) + 2
    lut_pos = np.zeros(top, dtype=bool)  # index: material id + 1 (id −1 = no real ray → index 0)
    lut_neg = np.zeros(top, dtype=bool)
    for mid, kind in kind_of.items():
        if 0 <= mid < top - 1:
            lut_pos[mid + 1] = kind in view_dependent
            lut_neg[mid + 1] = kind in view_independent
    is_pos = lut_pos[mat + 1]
    is_neg = lut_neg[mat + 1]
    pure = purity >= min_purity
    vi_pos = np.zeros(is_pos.shape, dtype=bool)
    vd_neg = np.zeros(is_pos.shape, dtype=bool)
    if view_dependent_truth is not None:
        truth = np.asarray(view_dependent_truth, dtype=bool)
        if truth.shape != is_pos.shape:
            raise ValueError(f"view_dependent_truth must have one entry per froxel ({is_pos.size}), got {truth.shape}")
        vi_pos = is_pos & ~truth
        if truth_for_negatives:
            vd_neg = is_neg & truth
            is_neg = is_neg & ~truth
        is_pos = is_pos & truth
    determined = cls_np != FroxelClass.UNDETERMINED
    scored = (is_pos | is_neg) & pure & determined
    pred_pos = cls_np >= FroxelClass.OUTLIER

    def rates(weights):
        tp = float(weights[scored & is_pos & pred_pos].sum())
        fn = float(weights[scored & is_pos & ~pred_pos].sum())
        tn = float(weights[scored & is_neg & ~pred_pos].sum())
        fp = float(weights[scored & is_neg & pred_pos].sum())
        tpr = tp / (tp + fn) if tp + fn else float("nan")
        tnr = tn / (tn + fp) if tn + fp else float("nan")
        return tp, fn, tn, fp, tpr, tnr

    tp, fn, tn, fp, tpr, tnr = rates(np.ones(cls_np.shape, dtype=np.float64))
    _, _, _, _, tpr_r, tnr_r = rates(counts.astype(np.float64))
    return MaterialConfusion(
        label=label or "classification",
        view_dependent=tuple(view_dependent), view_independent=tuple(view_independent), min_purity=float(min_purity),
        materials=per_mat, kinds=kinds, tp=int(tp), fn=int(fn), tn=int(tn), fp=int(fp),
        undetermined=int(((is_pos | is_neg) & pure & ~determined).sum()),
        unscored=int((~scored).sum()),
        view_independent_positives=int((vi_pos & pure & determined).sum()),
        view_dependent_negatives=int((vd_neg & pure & determined).sum()),
        tpr=tpr, tnr=tnr, balanced_accuracy=0.5 * (tpr + tnr),
        tpr_rays=tpr_r, tnr_rays=tnr_r, balanced_accuracy_rays=0.5 * (tpr_r + tnr_r),
    )
