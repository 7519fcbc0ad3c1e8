"""Cross-view depth consistency: find, flag and repair rays whose estimated depth the other views refute.

Depth from stereo or a NeRF is noisy and view-inconsistent; a ray whose depth is a few slices off lands
in the wrong froxel (one slice = one pixel of disparity across the baseline B, see
:mod:`froxwarp.grid`). On a planar array every ray's scene point can be checked against the K nearest
cameras: project it there and compare with their own depth (:mod:`froxwarp.kernels.depth_consistency`
explains the geometry and the visibility logic: a neighbour that sees something *farther* at the
reprojected pixel contradicts the ray, one that sees something *nearer* is occlusion, no evidence).

* :func:`check_depth` — per-ray votes and status, and a repaired :class:`~froxwarp.LightField`:
  ``mode="flag"`` turns contradicted rays into invalid depth (NaN: counted and reported by
  :func:`~froxwarp.froxelize`, never binned); ``mode="rebin"`` replaces them by the cross-view
  consensus (median of the neighbours' inverse depths, iterated, kept only when it verifies, else
  NaN); ``mode="denoise"`` does the same and also replaces every consistent ray's inverse depth by the
  median of its own and its agreeing neighbours' values.
* :func:`estimate_depth_noise` — the depth noise σ in slices from cross-view disagreement alone (no
  ground truth): the robust spread of ``Δ`` between each ray and its neighbours' depth, / √2.
* :func:`suggest_depth_scale` — the alternative remedy, a coarser depth raster ``s_dep`` chosen from
  that σ, for ``froxelize(lf, FroxelGrid.from_cameras(cams, depth_scale=s_dep))``.

Depths are planar metres; tolerances and noise are in slices of the native raster (``s_dep = 1``)
unless a ``grid`` is given. All per-ray work runs in Warp kernels (CPU and CUDA), deterministic run to
run. Measured on the classroom scene: ``benchmarks/results/depth_noise_cpu.md``, ``docs/DEPTH_NOISE.md``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
import warp as wp

from ._device import resolve_device, to_device
from .cameras import CameraArray
from .grid import FroxelGrid
from .kernels import depth_consistency as _k
from .lightfield import LightField

__all__ = [
    "MODES",
    "STATUS_NAMES",
    "DepthCheck",
    "check_depth",
    "estimate_depth_noise",
    "neighbour_cameras",
    "suggest_depth_scale",
]

#: Repair modes of :func:`check_depth`.
MODES = ("flag", "rebin", "denoise")
#: Ray status names in status-value order (``DepthCheck.status`` values).
STATUS_NAMES = ("consistent", "contradicted", "occluded", "no-votes", "invalid", "rebinned")
_MODE_IDS = {"flag": 0, "rebin": 1, "denoise": 2}
_TALLY_THREADS = 4096
_HIST_BIN = 0.01  # slices
_HIST_BINS = 6401  # 0 … 64 slices, then one overflow bin


@dataclasses.dataclass(eq=False)
class DepthCheck:
    """Result of :func:`check_depth`.

    Attributes:
        lightfield: the repaired light field (same colours and cameras; depth in metres, NaN = flagged).
        status: uint8 (T, N, H, W), :data:`STATUS_NAMES` index of every ray (of the input depth;
            ``rebinned`` where a repair verified).
        votes: uint8 (T, N, H, W, 3), the (agree, occluded, contradict) neighbour votes on the input depth.
        counts: rays per status name.
        mode, tolerance (slices), sigma (the noise estimate used for ``tolerance="auto"``, or None),
        neighbours (camera indices, (N, K)), min_agree, seconds (kernel wall time).
    """

    lightfield: LightField
    status: np.ndarray
    votes: np.ndarray
    counts: dict[str, int]
    mode: str
    tolerance: float
    sigma: float | None
    neighbours: np.ndarray
    min_agree: int
    seconds: float

    @property
    def flagged(self) -> int:
        """Rays turned invalid by the check (valid on input, NaN on output)."""
        return int(self.lightfield.num_invalid_rays - self.counts["invalid"])

    def consistency(self) -> np.ndarray:
        """Per-ray score in [0, 1]: agreeing votes over all votes (NaN where no neighbour voted)."""
        v = self.votes.astype(np.float32)
        total = v.sum(axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, v[..., 0] / total, np.nan).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        rays = int(self.status.size)
        return {"mode": self.mode, "tolerance_slices": self.tolerance, "sigma_slices": self.sigma,
                "min_agree": self.min_agree, "neighbours": int(self.neighbours.shape[1]), "rays": rays,
                "counts": dict(self.counts), "flagged": self.flagged, "flagged_fraction": self.flagged / max(1, rays),
                "seconds": self.seconds}


def neighbour_cameras(cameras: CameraArray, count: int) -> np.ndarray:
    """The ``count`` nearest other cameras of every camera by centre distance, (N, count) int32.

    Ties go to the lower index; ``count`` is capped at N − 1.
    """
    n = cameras.num_cameras
    if n < 2:
        raise ValueError(f"depth consistency needs at least 2 cameras, the array has {n}")
    if int(count) < 1:
        raise ValueError(f"neighbours must be >= 1, got {count}")
    k = min(int(count), n - 1)
    pos = cameras.positions[:, :2]
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    d2[np.arange(n), np.arange(n)] = np.inf
    order = np.lexsort((np.broadcast_to(np.arange(n), (n, n)), d2), axis=1)
    return np.ascontiguousarray(order[:, :k].astype(np.int32))


class _Setup:
    """Device arrays and launch parameters shared by the kernels of one light field."""

    def __init__(self, lightfield: LightField, *, grid: FroxelGrid | None, neighbours: int, tolerance: float,
                 min_agree: int, device):
        if not isinstance(lightfield, LightField):
            raise TypeError(f"lightfield must be a LightField, got {type(lightfield).__name__}")
        lightfield.require_depth("the depth check")  # NoDepthError: it checks depth, it cannot make any
        cams = lightfield.cameras
        grid = grid or FroxelGrid.from_cameras(cams)
        self.device = resolve_device(device)
        self.neighbours = neighbour_cameras(cams, neighbours)
        self.slices_per_w = grid.fx_ref * grid.baseline / grid.depth_scale
        self.lightfield = lightfield
        dev = self.device
        intr = np.stack([cams.fx, cams.fy, cams.cx, cams.cy], axis=1).astype(np.float32)
        self.intr = wp.array(intr, dtype=wp.vec4, device=dev)
        self.xy = wp.array(cams.positions[:, :2].astype(np.float32), dtype=wp.vec2, device=dev)
        self.nb = wp.array(self.neighbours, dtype=wp.int32, device=dev)
        depth = np.ascontiguousarray(lightfield.depth.reshape(-1))
        self.depth = to_device(depth, wp.float32, dev)
        p = _k.ArrayParams()
        p.width, p.height, p.num_cameras = lightfield.width, lightfield.height, lightfield.num_cameras
        p.num_neighbours = int(self.neighbours.shape[1])
        p.slices_per_w = float(self.slices_per_w)
        p.tolerance = float(tolerance)
        p.min_agree = int(min_agree)
        self.params = p
        self.rays_per_frame = lightfield.num_cameras * lightfield.height * lightfield.width

    def views(self) -> _k.Views:
        """The kernels' view of the light field (depth, raster parameters, cameras, neighbours)."""
        views = _k.Views()
        views.depth, views.params, views.intr, views.xy, views.neighbours = (
            self.depth, self.params, self.intr, self.xy, self.nb)
        return views


def estimate_depth_noise(
    lightfield: LightField,
    *,
    grid: FroxelGrid | None = None,
    neighbours: int = 4,
    stride: int = 1,
    device: str | wp.context.Device | None = None,
    return_info: bool = False,
):
    """Depth noise σ in slices, estimated from how the views disagree (no ground truth needed).

    For every ``stride``-th ray of each frame, the inverse depth of each of the ``neighbours`` nearest
    cameras at the ray's reprojected (nearest) pixel is compared with the ray's own; ``Δ`` in slices
    (of ``grid``, default the native raster) is histogrammed by a Warp kernel (0.01-slice bins). With
    independent noise of σ per view, ``Δ ~ N(0, 2σ²)``, so σ = median|Δ| / (0.6745 · √2). Occlusions
    and outlier spikes only add to the tail, which the median ignores while they stay well below half
    of the pairs. Exact depth gives a floor of a few hundredths of a slice (pixel sampling of slanted
    surfaces).

    Returns σ (slices), or (σ, info) with ``return_info`` (pairs, quantiles of |Δ|, the share of pairs
    beyond 1 and 5 slices).
    """
    if int(stride) < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    s = _Setup(lightfield, grid=grid, neighbours=neighbours, tolerance=0.0, min_agree=1, device=device)
    hist = wp.zeros(_HIST_BINS, dtype=wp.int64, device=s.device)
    threads = (s.rays_per_frame + int(stride) - 1) // int(stride)
    for frame in range(lightfield.num_frames):
        wp.launch(_k.disagreement_histogram, dim=threads,
                  inputs=[s.views(), frame, int(stride), float(_HIST_BIN)],
                  outputs=[hist], device=s.device)
    h = hist.numpy()
    total = int(h.sum())
    if total == 0:
        raise ValueError("estimate_depth_noise: no ray has a valid neighbour depth to compare with")
    cdf = np.cumsum(h)

    def quantile(qt: float) -> float:
        k = int(np.searchsorted(cdf, qt * total))
        return (k + 0.5) * _HIST_BIN if k < _HIST_BINS - 1 else math.inf

    med = quantile(0.5)
    sigma = med / (0.6744897501960817 * math.sqrt(2.0))
    info = {"pairs": total, "median_abs_delta": med, "q90_abs_delta": quantile(0.9),
            "beyond_1_slice": float(h[int(1.0 / _HIST_BIN):].sum() / total),
            "beyond_5_slices": float(h[int(5.0 / _HIST_BIN):].sum() / total),
            "neighbours": int(s.neighbours.shape[1]), "stride": int(stride)}
    return (sigma, info) if return_info else sigma


def auto_tolerance(sigma: float, *, floor: float = 1.0, factor: float = 3.0) -> float:
    """Vote tolerance in slices for depth noise σ: max(floor, factor · σ)."""
    return max(float(floor), float(factor) * float(sigma))


def check_depth(
    lightfield: LightField,
    *,
    mode: str = "flag",
    tolerance: float | str = "auto",
    neighbours: int = 8,
    min_agree: int = 2,
    flag_occluded: bool = False,
    iterations: int = 3,
    grid: FroxelGrid | None = None,
    device: str | wp.context.Device | None = None,
) -> DepthCheck:
    """Check every ray's depth against its neighbour views and repair the light field.

    Args:
        lightfield: colour + planar depth (metres) of a planar array (any frames; views of one frame
            are compared with each other).
        mode: ``"flag"``, ``"rebin"`` or ``"denoise"`` (see the module docstring).
        tolerance: agreement tolerance in slices (of ``grid``), or ``"auto"``: ``max(1, 3 σ)`` with σ
            from :func:`estimate_depth_noise`.
        neighbours: K, the nearest cameras that vote (capped at N − 1; 8 = the ring around an inner
            camera of a grid).
        min_agree: agreeing votes that make a ray consistent whatever the other votes (fewer make it
            consistent only when every vote agrees).
        flag_occluded: also flag rays that every voting neighbour sees something nearer for (only
            occlusion votes): depths pushed too far back, but also true disocclusion strips.
        iterations: consensus iterations of ``rebin`` / ``denoise`` (each re-projects with the last median).
        grid: the raster whose slices measure tolerance (default: the native raster of the cameras).
        device: Warp device (default: CUDA when present).

    Returns:
        a :class:`DepthCheck`; its ``lightfield`` shares the colour array of the input.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if int(min_agree) < 1:
        raise ValueError(f"min_agree must be >= 1, got {min_agree}")
    if int(iterations) < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    sigma = None
    if isinstance(tolerance, str):
        if tolerance != "auto":
            raise ValueError(f"tolerance must be a number of slices or 'auto', got {tolerance!r}")
        sigma = estimate_depth_noise(lightfield, grid=grid, device=device)
        tol = auto_tolerance(sigma)
    else:
        tol = float(tolerance)
        if not (math.isfinite(tol) and tol >= 0):
            raise ValueError(f"tolerance must be a finite number of slices >= 0, got {tolerance}")
    s = _Setup(lightfield, grid=grid, neighbours=neighbours, tolerance=tol, min_agree=min_agree, device=device)
    dev = s.device
    rays = lightfield.num_rays
    k1 = s.params.num_neighbours + 1
    scratch = wp.empty(s.rays_per_frame * k1, dtype=wp.float32, device=dev)
    out_depth = wp.empty(rays, dtype=wp.float32, device=dev)
    out_status = wp.empty(rays, dtype=wp.uint8, device=dev)
    out_votes = wp.empty(rays, dtype=wp.vec3ub, device=dev)
    wp.synchronize_device(dev)
    start = time.perf_counter()
    for frame in range(lightfield.num_frames):
        wp.launch(_k.check_rays, dim=s.rays_per_frame,
                  inputs=[s.views(), frame, _MODE_IDS[mode], int(bool(flag_occluded)),
                          int(iterations), scratch],
                  outputs=[out_depth, out_status, out_votes], device=dev)
    tally = wp.zeros(len(STATUS_NAMES), dtype=wp.int64, device=dev)
    threads = max(1, min(rays, _TALLY_THREADS))
    wp.launch(_k.status_tally, dim=threads, inputs=[out_status, rays, threads], outputs=[tally], device=dev)
    counts = tally.numpy()
    wp.synchronize_device(dev)
    seconds = time.perf_counter() - start
    shape = lightfield.depth.shape
    repaired = lightfield.replace(depth=out_depth.numpy().reshape(shape))
    return DepthCheck(
        lightfield=repaired, status=out_status.numpy().reshape(shape), votes=out_votes.numpy().reshape(shape + (3,)),
        counts={name: int(c) for name, c in zip(STATUS_NAMES, counts)}, mode=mode, tolerance=tol, sigma=sigma,
        neighbours=s.neighbours, min_agree=int(min_agree), seconds=seconds,
    )


def suggest_depth_scale(sigma: float, *, factor: float = 2.0, max_scale: float = 16.0) -> float:
    """A coarser depth raster for depth noise σ slices: ``s_dep = clip(factor · σ, 1, max_scale)``
    rounded to the nearest power of two in log scale (1 for exact depth). Pass it as ``FroxelGrid.from_cameras(cams,
    depth_scale=s_dep)``; it trades depth resolution (and rays kept) for rays staying in one froxel."""
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma must be a finite number of slices >= 0, got {sigma}")
    raw = min(max(float(factor) * float(sigma), 1.0), float(max_scale))
    return float(min(2.0 ** round(math.log2(raw)), float(max_scale)))
