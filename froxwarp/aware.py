"""The ``aware`` classification rule on the host: its options, the sensor-noise estimate and the fit residuals.

The rule itself (a ridge fit of each froxel's ray colours on their positions inside the froxel, tested
against the paper's tolerance plus what sensor noise produces) is described in
:mod:`froxwarp.classification`; its kernels are :mod:`froxwarp.kernels.position_fit` and
:func:`froxwarp.kernels.classify.classify_aware`. Colours are on the 8-bit sRGB display scale.
"""

from __future__ import annotations

import dataclasses
import statistics
from typing import Any

import numpy as np
import warp as wp

from ._launch import display_of, new_outputs, ray_geometry, tally_threads, thresholds_of, warp_struct
from .field import FroxelField
from .kernels import classify as _k

__all__ = ["AwareOptions", "FitResiduals", "QUADRATIC_MIN_RAYS", "estimate_noise", "estimate_noise_sigma", "fit_residuals",
           "normal_quantile"]

#: Froxels with at least this many rays also fit the quadratic position terms (6 parameters).
QUADRATIC_MIN_RAYS = 12


@dataclasses.dataclass(frozen=True)
class AwareOptions:
    """Options of ``classify(method="aware")`` (colours on the 8-bit sRGB display scale).

    Attributes:
        noise_sigma: sensor noise σ_n per ray, ``"auto"`` to estimate it from the field
            (:func:`estimate_noise_sigma`), or None / 0 for none.
        alpha: false-alarm rate per lambertian froxel of the noise allowance.
        fit_min_rays: rays needed to fit the sub-froxel colour slope (≥ 5).
        quadratic_min_rays: rays needed to also fit the quadratic position terms (u², u·v, v²: curvature
            of a texture or pixel filter across the footprint; ≥ 8).
        ridge: ridge term of the position fit, px² per ray.
        camera_r2: a position component whose variance the camera positions explain to at least this
            share is ambiguous (texture or view?): its camera-explained part is left out of the fit, so a
            colour change linear in the camera stays visible (> 1: never; every position fitted as texture).
    """

    noise_sigma: float | str | None = "auto"
    alpha: float = 1e-3
    fit_min_rays: int = 6
    quadratic_min_rays: int = QUADRATIC_MIN_RAYS
    ridge: float = 1e-3
    camera_r2: float = 0.9

    def __post_init__(self):
        if isinstance(self.noise_sigma, str):
            if self.noise_sigma != "auto":
                raise ValueError(f"noise_sigma must be a number, 'auto' or None, got {self.noise_sigma!r}")
        elif self.noise_sigma is not None and not (np.isfinite(self.noise_sigma) and self.noise_sigma >= 0):
            raise ValueError(f"noise_sigma must be >= 0 (8-bit scale), got {self.noise_sigma}")
        if int(self.fit_min_rays) < 5:
            raise ValueError(f"fit_min_rays must be >= 5 (3 parameters and at least 2 residual dof), got "
                             f"{self.fit_min_rays}")
        if int(self.quadratic_min_rays) < 8:
            raise ValueError(f"quadratic_min_rays must be >= 8 (6 parameters and at least 2 residual dof), got "
                             f"{self.quadratic_min_rays}")
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {self.alpha}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def normal_quantile(p: float) -> float:
    """Φ⁻¹(p) of the standard normal distribution."""
    return statistics.NormalDist().inv_cdf(p)


def check_full_field(field: FroxelField) -> None:
    """Classification needs observations: a reduced field's synthetic rays are summaries."""
    if field.reduction is not None:
        raise ValueError(
            f"classify needs a full field; this one was reduced by {field.reduction!r} (its synthetic rays "
            "are summaries, not observations). Classify the field before reducing it."
        )


@dataclasses.dataclass(frozen=True)
class FitResiduals:
    """Per froxel, from the ``aware`` position fit (on the field's device): the channel-mean unbiased residual
    variance (8-bit levels², float32) and its degrees of freedom (the noise estimator's input), and the
    largest channel's variance and the dof in float64 (what the lambertian test reads: a classification of the
    same field given them does not fit again)."""

    resid_var: wp.array
    resid_dof: wp.array
    s2_max: wp.array
    dof: wp.array


def run_aware(field: FroxelField, options: AwareOptions, *, tau_sigma: float = 0.0, tau_z: float = 0.0,
              fraction: float = 0.0, noise_var: float = 0.0, estimate_only: bool = False,
              fit: FitResiduals | None = None):
    """Launch the ``aware`` kernel: (outputs, FitResiduals), per froxel on the device. ``estimate_only``: fit
    only; ``fit``: the FitResiduals of an earlier ``estimate_only`` run on this field (skips the first fit)."""
    dev = field.device
    geom = ray_geometry(field)
    params = warp_struct(_k.AwareParams, noise_var=float(noise_var),
                         z_alpha=0.0 if estimate_only else normal_quantile(1.0 - options.alpha / 3.0),
                         fit_min_rays=int(min(options.fit_min_rays, 2**31 - 1)),
                         quadratic_min_rays=int(min(options.quadratic_min_rays, 2**31 - 1)),
                         ridge=float(options.ridge), min_r2=float(options.camera_r2))
    out = new_outputs(field)
    if fit is None:
        none64 = wp.empty(0, dtype=wp.float64, device=dev)
        fit = FitResiduals(field.per_froxel(wp.float32), field.per_froxel(wp.float32),
                           field.per_froxel(wp.float64) if estimate_only else none64,
                           field.per_froxel(wp.float64) if estimate_only else none64)
        mode = _k.AWARE_ESTIMATE if estimate_only else _k.AWARE_FULL
    elif estimate_only:
        raise ValueError("run_aware: estimate_only with fit= would fit again what fit already holds")
    else:
        if fit.s2_max.shape[0] != field.num_froxels:
            raise ValueError(f"run_aware: fit residuals of {fit.s2_max.shape[0]} froxels for a field of "
                             f"{field.num_froxels}")
        mode = _k.AWARE_FROM_FIT
    if field.num_froxels:
        wp.launch(
            _k.classify_aware, dim=field.num_froxels,
            inputs=[field.offsets, field.ray_color, display_of(field), geom, thresholds_of(tau_sigma, tau_z, fraction),
                    params, int(mode), field.per_ray(wp.float32)],
            outputs=[out, fit.resid_var, fit.resid_dof, fit.s2_max, fit.dof], device=dev,
        )
    return out, fit


def fit_residuals(field: FroxelField, options: AwareOptions = AwareOptions()) -> tuple[wp.array, wp.array]:
    """Per froxel: the channel-mean unbiased residual variance of the aware position fit (8-bit levels²) and
    its effective degrees of freedom (rays − fitted parameters), on the field's device."""
    check_full_field(field)
    _, fit = run_aware(field, options, estimate_only=True)
    return fit.resid_var, fit.resid_dof


def estimate_noise_sigma(
    field: FroxelField,
    *,
    options: AwareOptions = AwareOptions(),
    quantile: float = 0.2,
    min_dof: int = 3,
    return_info: bool = False,
):
    """σ_n of :func:`estimate_noise` (and its info dict with ``return_info``)."""
    sigma, info, _ = estimate_noise(field, options=options, quantile=quantile, min_dof=min_dof)
    return (sigma, info) if return_info else sigma


def estimate_noise(
    field: FroxelField,
    *,
    options: AwareOptions = AwareOptions(),
    quantile: float = 0.2,
    min_dof: int = 3,
) -> tuple[float, dict[str, Any], FitResiduals]:
    """Estimate the per-ray colour noise σ_n (8-bit scale) of a field from its froxels.

    The aware position fit's residual variance s² (:func:`fit_residuals`) is, for a lambertian froxel
    with noise σ_n, distributed as σ_n² · χ²_ν / ν with ν = 3 · dof. View-dependent froxels only add
    variance, so the estimate uses a *low* quantile: σ_n² = the ``quantile`` (default 20 %) quantile of
    s² / q_ν, where q_ν is the same quantile of χ²_ν / ν (Wilson–Hilferty). It stays close to σ_n as long
    as well over ``quantile`` of the froxels are lambertian. Froxels with fewer than ``min_dof`` degrees of
    freedom or a mean colour near clipping (any channel outside [8, 247] on the display scale; sRGB sources
    only, linear ones are not clipped at white) are left out. The result includes 8-bit quantisation
    (1/12 level²) and any shading the fit does not model.

    Returns (σ_n, info dict, the fit's :class:`FitResiduals` — a classification of the field passes them to
    :func:`run_aware` instead of fitting again).
    """
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must be in (0, 1), got {quantile}")
    check_full_field(field)
    _, fit = run_aware(field, options, estimate_only=True)
    resid_var, resid_dof = fit.resid_var, fit.resid_dof
    nf = field.num_froxels
    dev = field.device
    samples = wp.empty(2 * max(1, nf), dtype=wp.float64, device=dev)  # the sort's scratch: twice the room
    used = wp.zeros(1, dtype=wp.int64, device=dev)
    n_used = 0
    if nf:
        threads = tally_threads(nf, dev)
        for relaxed in (False, True):  # no froxel qualifies: fall back to every froxel with a fit
            wp.launch(_k.noise_samples, dim=threads,
                      inputs=[resid_var, resid_dof, field.mean_color, display_of(field), float(min_dof),
                              normal_quantile(quantile), relaxed, nf, threads], outputs=[samples, used], device=dev)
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
    return sigma, info, fit


def _lerp(a: float, b: float, t: float) -> float:
    """numpy's interpolation between two order statistics (``numpy.lib._function_base_impl._lerp``)."""
    diff = b - a
    return b - diff * (1.0 - t) if t >= 0.5 else a + diff * t
