"""The ``model`` classification rule on the host: its options, the measured noise model and the launch.

Per froxel the kernel (:mod:`froxwarp.kernels.model_select`) compares nested colour models of its rays —
constant, + hit position inside the froxel (texture: linear, quadratic, tensor-product quadratic), + ray direction
(linear, then quadratic) — by weighted least squares under a noise model measured from the capture itself:

* **intensity**: path tracing and sensors are Poisson-Gaussian, the variance depends on the signal. Per
  colour channel and 16-level bin of the channel's value (8-bit display scale; the last bin open for HDR)
  the noise variance is a low ``quantile`` (default 5 %) of the froxels' position-model residual variances,
  divided by the same quantile of χ²_ν / ν (a lambertian froxel's residual variance is σ² χ²_ν / ν; view
  dependence only adds to it). Froxels with fewer than ``min_dof`` residual dof and channels outside
  [8, 247] on sRGB sources (clipped: no noise left) are left out; bins with fewer than ``min_bin_froxels``
  samples take their nearest filled neighbour's value.
* **camera**: each camera's gain is the median of its rays' squared residuals over their expected value,
  relative to the median camera (rays the fit follows, leverage > 0.8, left out; froxels whose residuals exceed
  4x the table's noise left out; two passes, the second weighted by the first's gains); rays are weighted by
  1 / gain. The estimate is biased low for a camera far noisier than the rest (4x the variance is measured as
  3.1x in ``tests/test_model_select.py``: its noisiest froxels fail the 4x selection; one pass gives 2.0x).

The hit position is a covariate before the direction (texture first): a colour that depends on where a ray
hits the froxel is texture, and only what the positions cannot explain may be called view-dependent; a
direction term the positions (or the other direction terms) explain to ``collinear_r2`` is dropped, so a
froxel seen from one camera row has a direction model of rank ≤ 1 (flagged and counted in the warnings).
Colours are on the 8-bit sRGB display scale (linear sources sRGB-encoded, continued above 1).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import warp as wp

from ._launch import display_of, new_outputs, ray_geometry, thresholds_of, warp_struct
from .aware import normal_quantile
from .field import FroxelField
from .kernels import model_select as _k

__all__ = ["ModelOptions", "ModelResult", "NoiseProfile", "estimate_noise_profile", "run_model"]


@dataclasses.dataclass(frozen=True)
class ModelOptions:
    """Options of ``classify(method="model")`` (8-bit sRGB display scale). ``tolerance``, ``alpha``,
    ``alpha_direction``, ``collinear_r2`` and ``quantile`` were chosen on the Cycles lab scene
    (``benchmarks/cycles_classification.py``, 256 spp); the ray counts of the position terms and the
    tensor-product terms with all three of its scenes in view (none of them is held out).

    Attributes:
        tolerance: colour variation (std, levels) the position model may leave beyond the noise and still be
            lambertian; between it and the paper's τσ only a significant direction term makes the froxel
            view-dependent.
        alpha: false-alarm rate of the fit test per lambertian froxel (over the three channels).
        alpha_direction: false-alarm rate of the χ² test of the direction terms.
        fit_min_rays: rays needed for the linear position terms (≥ 4; the fit test counts the dof it leaves).
        quadratic_min_rays: rays needed for the quadratic position terms (≥ 7). Measured on the three Cycles
            scenes: 4 / 8 against 6 / 12 raises balanced accuracy on lab 0.877 → 0.887 and room 0.795 → 0.803
            and lowers the texture scene's false view dependence 22.8 % → 16.1 %; cubic terms (u³, v³ from 14
            rays) made all three worse (0.880, 0.800, 18.5 %) and are not fitted.
        biquadratic_min_rays: rays needed for the tensor-product terms u²·v, u·v², u²·v² (≥ 10): a texture edge
            crossing the footprint diagonally; measured (12 against never): texture scene 16.1 % → 8.6 % called
            view-dependent, lab 0.887 → 0.884, room 0.803 → 0.797.
        min_dof: residual dof a direction model must leave (≥ 1).
        collinear_r2: a regressor whose variance the earlier ones explain to this share is dropped.
        noise: ``"auto"`` (measured from the field) or a :class:`NoiseProfile` (e.g. of another capture).
        quantile: the noise estimator's quantile of the residual variances.
        min_bin_froxels: samples an intensity bin needs to be estimated on its own.
        per_intensity: measure the noise per intensity bin (False: one level per channel, pooled).
        per_camera: measure a gain per camera (False: every camera alike).
        noise_froxels: the noise is measured on at most this many froxels (every ⌈n / noise_froxels⌉-th of a
            larger field: the profile is a global statistic, and its fits are 3 of the method's 4 per froxel).
    """

    tolerance: float = 1.0
    alpha: float = 1e-2
    alpha_direction: float = 1e-3
    fit_min_rays: int = 4
    quadratic_min_rays: int = 8
    biquadratic_min_rays: int = 12
    min_dof: int = 2
    collinear_r2: float = 0.999
    noise: Any = "auto"
    quantile: float = 0.05
    min_bin_froxels: int = 30
    per_intensity: bool = True
    per_camera: bool = True
    noise_froxels: int = 1 << 18

    def __post_init__(self):
        if not (np.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"tolerance must be a finite number >= 0 (8-bit levels), got {self.tolerance!r}")
        for name in ("alpha", "alpha_direction", "quantile"):
            value = getattr(self, name)
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {value!r}")
        if int(self.fit_min_rays) < 4:
            raise ValueError(f"fit_min_rays must be >= 4 (3 parameters and 1 residual dof), got {self.fit_min_rays}")
        if int(self.quadratic_min_rays) < 7:
            raise ValueError(f"quadratic_min_rays must be >= 7 (6 parameters and 1 residual dof), got "
                             f"{self.quadratic_min_rays}")
        if int(self.biquadratic_min_rays) < 10:
            raise ValueError(f"biquadratic_min_rays must be >= 10 (9 parameters and 1 residual dof), got "
                             f"{self.biquadratic_min_rays}")
        if int(self.min_dof) < 1:
            raise ValueError(f"min_dof must be >= 1, got {self.min_dof}")
        if not 0.0 < self.collinear_r2 < 1.0:
            raise ValueError(f"collinear_r2 must be in (0, 1), got {self.collinear_r2!r}")
        if not (self.noise == "auto" or isinstance(self.noise, NoiseProfile)):
            raise ValueError(f"noise must be 'auto' or a NoiseProfile, got {self.noise!r}")
        if int(self.noise_froxels) < 1:
            raise ValueError(f"noise_froxels must be >= 1, got {self.noise_froxels}")
        if int(self.min_bin_froxels) < 1:
            raise ValueError(f"min_bin_froxels must be >= 1, got {self.min_bin_froxels}")

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["noise"] = "auto" if self.noise == "auto" else "given"
        return d


@dataclasses.dataclass(frozen=True)
class NoiseProfile:
    """A measured noise model: per-ray variance ``gain[camera] · table[channel](value)`` (8-bit levels²).

    Attributes:
        table: float64 (3, 16): variance per channel at the centres of 16-level bins of the channel's value
            (8-bit display scale; the last bin also holds HDR values above it).
        gain: float64 (cameras,): each camera's variance relative to the median camera.
        info: how it was measured (froxels used, bins filled from neighbours, warnings).
    """

    table: np.ndarray
    gain: np.ndarray
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        table = np.asarray(self.table, dtype=np.float64)
        gain = np.asarray(self.gain, dtype=np.float64)
        if table.shape != (3, _k.NOISE_BINS) or not np.all(np.isfinite(table)) or np.any(table < 0):
            raise ValueError(f"noise table must be finite, >= 0, of shape (3, {_k.NOISE_BINS}); got {table.shape}")
        if gain.ndim != 1 or not np.all(np.isfinite(gain)) or np.any(gain <= 0):
            raise ValueError("noise gains must be a finite 1-D array > 0 (one per camera)")
        object.__setattr__(self, "table", table)
        object.__setattr__(self, "gain", gain)

    def std_at(self, value: float, channel: int = 1) -> float:
        """Noise std (8-bit levels, gain 1) of ``channel`` at display ``value``."""
        centres = (np.arange(_k.NOISE_BINS) + 0.5) * float(_k.NOISE_BIN_WIDTH)
        return float(np.sqrt(np.interp(value, centres, self.table[channel])))

    def to_dict(self) -> dict[str, Any]:
        return {"table": self.table.round(4).tolist(), "gain": self.gain.round(4).tolist(), **self.info}


@dataclasses.dataclass(frozen=True)
class ModelResult:
    """What :func:`run_model` returns besides the class outputs: per froxel ``degree`` (int32, the colour model
    chosen: 0 constant, 1/2 direction linear/quadratic, 3 none fits, −1 no direction model), ``flags`` (int32
    bits ``kernels.model_select.FLAG_*``) and ``noise_std`` (float32, 8-bit levels), on the field's device."""

    degree: wp.array
    flags: wp.array
    noise_std: wp.array


def _params(options: ModelOptions) -> Any:
    return warp_struct(_k.ModelParams, fit_min_rays=int(min(options.fit_min_rays, 2**31 - 1)),
                       quadratic_min_rays=int(min(options.quadratic_min_rays, 2**31 - 1)),
                       biquadratic_min_rays=int(min(options.biquadratic_min_rays, 2**31 - 1)),
                       min_dof=int(options.min_dof),
                       collinear_r2=float(options.collinear_r2), tolerance=float(options.tolerance),
                       z_fit=normal_quantile(1.0 - options.alpha / 3.0),
                       z_direction=normal_quantile(1.0 - options.alpha_direction))


def _noise_struct(profile: NoiseProfile, device) -> Any:
    return warp_struct(_k.NoiseModel, table=wp.array(profile.table, dtype=wp.float64, device=device),
                       gain=wp.array(profile.gain, dtype=wp.float64, device=device))


def _log_bin_value(b: float) -> float:
    return float(2.0 ** ((b + 0.5) / float(_k.LOG_PER_OCTAVE) + float(_k.LOG_LOWEST)))


def _histogram_quantile(counts: np.ndarray, q: float) -> float:
    """The ``q`` quantile of a log2-binned sample (bin centre), from its counts."""
    cum = np.cumsum(counts)
    return _log_bin_value(int(np.searchsorted(cum, q * cum[-1], side="left")))


def estimate_noise_profile(field: FroxelField, *, options: ModelOptions = ModelOptions()) -> NoiseProfile:
    """Measure the per-channel, per-intensity noise table and the per-camera gains of ``field`` (see the module
    docstring). A field with too few usable froxels gets a flat table from whatever is there (or zeros), and
    says so in ``info["warnings"]``."""
    dev = field.device
    nf = field.num_froxels
    ncam = field.cameras.num_cameras
    geom = ray_geometry(field)
    params = _params(options)
    unit = NoiseProfile(np.ones((3, _k.NOISE_BINS)), np.ones(ncam))
    noise = _noise_struct(unit, dev)
    no_flags = field.per_ray(wp.uint8, zeros=True)
    stride = max(1, -(-nf // int(options.noise_froxels)))  # every stride-th froxel: at most noise_froxels
    ns = -(-nf // stride) if nf else 0
    s2 = wp.empty(ns, dtype=wp.vec3f, device=dev)
    dof = wp.empty(ns, dtype=wp.float32, device=dev)
    mean = wp.empty(ns, dtype=wp.vec3f, device=dev)
    warnings: list[str] = []
    srgb = field.color_encoding != "linear"
    lo, hi = (8.0, 247.0) if srgb else (0.0, float("inf"))
    hist = wp.zeros((3, _k.NOISE_BINS, _k.LOG_BINS), dtype=wp.int32, device=dev)
    log_edges = wp.array(_k.log_bin_edges(), dtype=wp.float64, device=dev)
    if nf:
        wp.launch(_k.model_residuals, dim=ns, inputs=[field.offsets, field.ray_color, display_of(field), geom, noise,
                                                       params, no_flags, stride], outputs=[s2, dof, mean], device=dev)
        wp.launch(_k.noise_histogram, dim=ns, inputs=[s2, dof, mean, float(3), lo, hi,
                                                       normal_quantile(options.quantile), log_edges],
                  outputs=[hist], device=dev)
    counts = hist.numpy()
    relaxed = False
    if counts.sum() < 3 * options.min_bin_froxels and nf:  # no well-observed froxel: any froxel with a fit
        relaxed = True
        hist.zero_()
        wp.launch(_k.noise_histogram, dim=ns, inputs=[s2, dof, mean, float(1), -1.0, float("inf"),
                                                       normal_quantile(options.quantile), log_edges],
                  outputs=[hist], device=dev)
        counts = hist.numpy()
    table = np.zeros((3, _k.NOISE_BINS))
    filled = 0
    for c in range(3):
        per_bin = counts[c].sum(axis=1)
        idx = np.flatnonzero(per_bin >= options.min_bin_froxels)
        if not idx.size or not options.per_intensity:  # the channel's pooled samples for every bin
            table[c] = _histogram_quantile(counts[c].sum(axis=0), options.quantile) if per_bin.sum() else 0.0
            filled += _k.NOISE_BINS if per_bin.sum() else 0
            continue
        for b in range(_k.NOISE_BINS):
            source = b if per_bin[b] >= options.min_bin_froxels else int(idx[np.argmin(np.abs(idx - b))])
            table[c, b] = _histogram_quantile(counts[c, source], options.quantile)
            filled += int(source != b)
    used = int(counts.sum())
    if used == 0:
        warnings.append("no froxel had residual degrees of freedom to measure the noise: noise taken as 0 "
                        "(every variation beyond the tolerance counts)")
    elif relaxed:
        warnings.append(f"noise measured from only {used} channel samples of froxels with few rays (none had "
                        ">= 3 residual dof within [8, 247]): the estimate is rough")
    gain = np.ones(ncam)
    for _ in range(2 if used and nf and options.per_camera else 0):  # pass 2 weights the fit by pass 1's gains
        profile = NoiseProfile(np.maximum(table, 1e-6), gain)
        cam_hist = wp.zeros((ncam, _k.LOG_BINS), dtype=wp.int32, device=dev)
        wp.launch(_k.camera_histogram, dim=ns, inputs=[field.offsets, field.ray_color, display_of(field), geom,
                                                        _noise_struct(profile, dev), params, no_flags, 3, stride,
                                                        log_edges],
                  outputs=[cam_hist], device=dev)
        ch = cam_hist.numpy()
        med = np.array([_histogram_quantile(ch[k], 0.5) if ch[k].sum() >= options.min_bin_froxels else np.nan
                        for k in range(ncam)])
        if not np.isfinite(med).any():
            break
        ratio = np.where(np.isfinite(med), med, np.nanmedian(med))  # measures the gain itself (not relative)
        gain = ratio / float(np.median(ratio))
    info = {"froxel_channel_samples": used, "froxels_sampled": ns, "bins_from_neighbours": filled, "relaxed": relaxed,
            "quantile": options.quantile, "warnings": warnings}
    return NoiseProfile(table, gain, info)


def run_model(field: FroxelField, options: ModelOptions, noise: NoiseProfile, *, tau_sigma: float, tau_z: float,
              fraction: float) -> tuple[Any, ModelResult]:
    """Launch :func:`froxwarp.kernels.model_select.classify_model`: (class outputs, :class:`ModelResult`)."""
    dev = field.device
    if noise.gain.shape[0] != field.cameras.num_cameras:
        raise ValueError(f"noise profile has {noise.gain.shape[0]} camera gains for {field.cameras.num_cameras} "
                         "cameras")
    out = new_outputs(field)
    result = ModelResult(field.per_froxel(wp.int32), field.per_froxel(wp.int32), field.per_froxel(wp.float32))
    if field.num_froxels:
        table = np.maximum(noise.table, 1e-6)  # a zero variance would make every χ² infinite
        wp.launch(_k.classify_model, dim=field.num_froxels,
                  inputs=[field.offsets, field.ray_color, display_of(field), ray_geometry(field),
                          _noise_struct(NoiseProfile(table, noise.gain), dev),
                          thresholds_of(tau_sigma, tau_z, fraction), _params(options), field.per_ray(wp.float32)],
                  outputs=[out, result.degree, result.flags, result.noise_std], device=dev)
    return out, result

