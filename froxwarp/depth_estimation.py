"""Depth from the light field's colour: a multi-view plane sweep over the froxel raster's depth slices.

A real camera array delivers colour only; :func:`estimate_depth` makes the per-view planar depth the
transform needs, for every camera and frame::

    colour ─prepare→ display-scale RGB, luminance, gradients, exposure gains (per frame)
           ─sweep→   cost volume (B, H, W, K) of a batch of reference cameras       kernels/stereo_cost.py
           ─aggregate→ semi-global (4 paths, edge-aware P2) / box / none            kernels/stereo_aggregate.py
           ─select→  best slice, sub-slice parabola, confidence
           ─check→   cross-view consistency (contradicted rays → NaN)             kernels/depth_consistency.py
           ─finalize→ NaN where unreliable (low confidence, blank views, bounds of the sweep)

The sweep's slices are the raster's own (:class:`~froxwarp.grid.FroxelGrid`): uniform in inverse depth, one
pixel of disparity across the array's largest baseline per native slice. ``depth_range=None`` finds the
range from a coarse sweep of a few cameras; a scene whose farthest surfaces have (near) zero disparity gets
``inf`` (background) there. Depth is planar metres; NaN marks what the estimate cannot tell (the transform
counts those rays invalid instead of binning them wrongly).

Colours are read on the display scale 0–1 (sRGB; linear EXR colour is encoded first), so the cost
thresholds mean the same for 8-bit and HDR captures.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings as _warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import warp as wp

from ._device import available_memory, resolve_device, warp_color_dtype
from .cameras import CameraArray
from .depth_consistency import neighbour_cameras
from .grid import FroxelGrid
from .kernels import depth_consistency as _kc
from .kernels import stereo_aggregate as _ka
from .kernels import stereo_cost as _ks
from .lightfield import LightField

__all__ = ["AGGREGATIONS", "REFINEMENTS", "DepthEstimate", "DepthEstimationWarning", "DepthOptions", "VIEW_SETS", "estimate_depth",
           "matching_views"]

#: View sets a reference camera is matched against (``sub<K>``: the K × K sub-array around it, K odd ≥ 3).
VIEW_SETS = ("all", "cross", "sub3", "sub5", "sub7")
#: Cost aggregations: semi-global matching (edge-aware), a box filter, none.
AGGREGATIONS = ("sgm", "box", "none")
#: Sub-slice refinements of :class:`DepthOptions`.
REFINEMENTS = ("fine", "parabola", "none")

_COARSE_SLICES = 96          # slices of the range-finding sweep
_COARSE_CAMERAS = 5          # reference cameras of the range-finding sweep (centre and four around it)
_BLANK_FRACTION = 0.98       # a view this clipped (black or saturated) carries no texture
_END_WARN_FRACTION = 0.01    # of the rays at a sweep's end slice before a warning
_AUTO_SMOOTH_NOISE = 1.0     # 8-bit noise sigma (Immerkaer) from which views are pre-filtered
_AUTO_SMOOTH_SIGMA = 1.0     # pixels
_NOISE_SAMPLES = 1 << 20      # pixels the noise estimate looks at
_RANGE_SAMPLES = 1 << 21      # slices the range-finding percentiles look at
_FLAT_COST = 0.1             # matching cost (0-1) below which a cost curve's gap says little (confidence)
_SGM_LANES = 32               # CUDA threads sharing one SGM scan line's slices
_MEMORY_SHARE = 0.4          # of the available memory, for one batch's cost volumes


class DepthEstimationWarning(UserWarning):
    """A capture the estimator handles with a reduced method (one row of cameras, blank views, …)."""


@dataclass(frozen=True)
class DepthOptions:
    """How :func:`estimate_depth` works; every field is keyword-overridable in the call.

    Matching:
        views: the cameras each reference is matched against (:data:`VIEW_SETS`): ``"all"`` others, the
            ``"cross"`` of its row and column, or the ``"sub3"`` / ``"sub5"`` / ``"sub7"`` sub-array around it.
        depth_range: ``(near_m, far_m)`` planar metres to sweep (``far_m`` may be ``inf``); None: found by a
            coarse sweep. Surfaces outside it come out NaN (the sweep's end slices are bounds, not estimates).
        slice_step: native raster slices per sweep slice (1: one pixel of disparity across the baseline).
        max_slices: cap on the sweep's slices (a wider range gets a coarser ``slice_step``).
        alpha: weight of the gradient term of the cost (0: colour only).
        tau_color, tau_grad: truncation of the colour (mean |ΔRGB| on 0–1) and gradient differences.
        occlusion: score a point against the half of the array (left/right/top/bottom) that matches it best
            where that half's cost is lower than all views' by more than ``occlusion_margin`` (cost units,
            0–1), so a camera that cannot see it does not count.
        exposure: compensate per-camera exposure gains (mean luminance), beyond ``exposure_tolerance``.
        nearest: sample the views at the nearest pixel (the plain sweep) instead of bilinearly.
        smooth_sigma: Gaussian pre-filter of every view before matching (pixels; 0: none; None: 1 px where the
            views' noise, :meth:`noise_level`, is 1 or more on the 8-bit scale). Sensor noise in the reference
            pixel shifts every view's match the same way, which no number of views averages out; on clean
            views the filter only blurs depth edges.
        min_seen: share (0–1) of a half-array's views (without ``occlusion``: of all views) that must see a
            point inside their image for it to be scored there (else the slice costs the maximum, 1).
    Aggregation and selection:
        aggregation: :data:`AGGREGATIONS`; ``sgm_p1`` / ``sgm_p2`` the semi-global penalties (cost units per
            pixel) for a one-slice step and a jump, ``sgm_edge`` the luminance step that halves P2;
            ``box_radius`` the box filter's radius in pixels.
        refine: :data:`REFINEMENTS`; ``"fine"``: a fine sweep of ``refine_subdivisions`` steps per slice
            around the winner, its cost averaged over a colour-weighted ``refine_radius`` window of the pixels on the
            same surface (colour L1 difference on 0–1 scaled by ``refine_sigma``), then a parabola;
            ``"parabola"``: the parabola through the aggregated cost of the winner's neighbours alone;
            ``"none"``: whole slices (``True`` / ``False`` mean ``"fine"`` / ``"none"``).
        consistency: cross-view check (:mod:`froxwarp.depth_consistency`, flag mode) with
            ``consistency_tolerance`` native slices and ``consistency_neighbours`` voting cameras.
        min_confidence: depth with a lower confidence (0–1) becomes NaN.
    Video:
        reuse_previous: frame t pays ``prior_weight`` per pixel for leaving frame t − 1's slice by
            ``prior_slices`` or more (a temporal prior; the first frame of a call uses ``previous=``).
    Resources:
        max_batch: reference cameras per cost volume (None: as many as fit in memory).
    """

    views: str = "all"
    depth_range: tuple[float, float] | None = None
    slice_step: int = 1
    max_slices: int = 256
    alpha: float = 0.6
    tau_color: float = 0.08
    tau_grad: float = 0.04
    occlusion: bool = True
    occlusion_margin: float = 0.02
    exposure: bool = True
    exposure_tolerance: float = 0.02
    nearest: bool = False
    smooth_sigma: float | None = None
    min_seen: float = 0.5
    aggregation: str = "sgm"
    sgm_p1: float = 0.03
    sgm_p2: float = 0.4
    sgm_edge: float = 0.05
    box_radius: int = 2
    refine: str = "fine"
    refine_subdivisions: int = 3
    refine_radius: int = 2
    refine_sigma: float = 0.2
    consistency: bool = True
    consistency_tolerance: float = 1.5
    consistency_neighbours: int = 8
    min_confidence: float = 0.0
    reuse_previous: bool = True
    prior_weight: float = 0.02
    prior_slices: float = 4.0
    max_batch: int | None = None

    def __post_init__(self):
        if isinstance(self.refine, (bool, np.bool_)):
            object.__setattr__(self, "refine", "fine" if self.refine else "none")
        if self.refine not in REFINEMENTS:
            raise ValueError(f"refine must be one of {REFINEMENTS}, got {self.refine!r}")
        if self.views not in VIEW_SETS:
            raise ValueError(f"views must be one of {VIEW_SETS}, got {self.views!r}")
        if self.aggregation not in AGGREGATIONS:
            raise ValueError(f"aggregation must be one of {AGGREGATIONS}, got {self.aggregation!r}")
        if self.depth_range is not None:
            try:
                near, far = (float(x) for x in self.depth_range)
            except (TypeError, ValueError):
                raise ValueError(f"depth_range must be (near_m, far_m), got {self.depth_range!r}") from None
            if not (math.isfinite(near) and near > 0 and far > near):
                raise ValueError(f"depth_range must be (near_m, far_m) with 0 < near < far (far may be inf), got "
                                 f"{self.depth_range!r}")
            object.__setattr__(self, "depth_range", (near, far))
        for name in ("slice_step", "max_slices", "consistency_neighbours", "refine_subdivisions"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
        if self.refine_subdivisions > _ka.MAX_SUBDIVISIONS:
            raise ValueError(f"refine_subdivisions must be <= {_ka.MAX_SUBDIVISIONS}, got {self.refine_subdivisions}")
        if self.max_slices < 3:
            raise ValueError(f"max_slices must be >= 3, got {self.max_slices}")
        for name in ("box_radius", "refine_radius"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be a whole number >= 0, got {value!r}")
        if self.max_batch is not None and (not isinstance(self.max_batch, (int, np.integer)) or self.max_batch < 1):
            raise ValueError(f"max_batch must be a whole number >= 1 or None, got {self.max_batch!r}")
        for name in ("alpha", "min_confidence", "min_seen"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        for name in ("tau_color", "tau_grad", "sgm_edge", "prior_slices", "refine_sigma"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.smooth_sigma is not None and not (isinstance(self.smooth_sigma, (int, float))
                                                  and math.isfinite(self.smooth_sigma) and self.smooth_sigma >= 0):
            raise ValueError(f"smooth_sigma must be None (auto) or a finite number >= 0, got {self.smooth_sigma!r}")
        for name in ("occlusion_margin", "sgm_p1", "sgm_p2", "prior_weight", "exposure_tolerance", "consistency_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def plain(cls, **changes) -> DepthOptions:
        """The plain one-pixel plane sweep: colour differences at the nearest pixel, mean over all views,
        no gradient term, exposure, occlusion handling, aggregation, refinement or consistency check."""
        base = dict(views="all", alpha=0.0, tau_color=1.0, occlusion=False, exposure=False, nearest=True, smooth_sigma=0.0, min_seen=0.0,
                    aggregation="none", refine="none", consistency=False, reuse_previous=False)
        return cls(**{**base, **changes})

    def replace(self, **changes) -> DepthOptions:
        """A copy with some fields changed (checked as by the constructor)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if d["depth_range"] is not None:
            d["depth_range"] = list(d["depth_range"])
        return d


@dataclass
class DepthEstimate:
    """What :func:`estimate_depth` made.

    Attributes:
        depth: (T, N, H, W) float32 planar metres; ``inf`` = background, NaN = unreliable (no estimate).
        confidence: (T, N, H, W) float32 in [0, 1] (0 where depth is NaN): the matching cost's gap between the
            chosen slice and the best one more than two slices away, relative to the latter (at least 0.1): ~0
            in plain regions that match at every depth, near 1 on texture.
        lightfield: the input light field with this depth (shares its colour).
        options: the options used.
        info: sweep range (``w0``, ``dw`` inverse metres, ``num_slices``, ``depth_range_m``), views per camera,
            excluded cameras, NaN share, ``seconds`` (wall, device synchronised), ``seconds_per_frame``.
        warnings: the reduced-method notes also issued as :class:`DepthEstimationWarning`.
    """

    depth: np.ndarray
    confidence: np.ndarray
    lightfield: LightField
    options: DepthOptions
    info: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    last_slices: np.ndarray | None = field(default=None, repr=False)  # (N, H, W) sweep slices of the last frame

    @property
    def valid_fraction(self) -> float:
        """Share of rays with an estimate (not NaN)."""
        return float(np.count_nonzero(~np.isnan(self.depth))) / max(1, self.depth.size)


# -- which views each camera is matched against ------------------------------------------------------------


def matching_views(cameras: CameraArray, views: str, *, exclude: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each camera's matching views as CSR lists: ``(start (N + 1), camera, halves)`` int32.

    ``halves`` is a bit mask of the half-arrays of the reference the view lies in (1 left, 2 right, 4 above,
    8 below, by centre position). Rows, columns and the ``subK`` windows are those of the centres on the
    array's grid (its pitch), so a subset of an array keeps its neighbourhoods. Views at the reference's own position (zero baseline) and ``exclude``\\ d
    cameras are left out.
    """
    if views not in VIEW_SETS:
        raise ValueError(f"views must be one of {VIEW_SETS}, got {views!r}")
    n = cameras.num_cameras
    pos = cameras.positions[:, :2]
    scale = max(cameras.baseline, 1e-300)
    # grid rows / columns from the centres (not the index: a subset of an array, e.g. leave-one-out's
    # 1 x (N - 1) one, keeps its cameras' places), in units of the array's pitch
    pitch = np.where(np.asarray(cameras.spacing, np.float64) > 0, cameras.spacing, scale)
    rc = np.rint((pos[:, ::-1] - pos[:, ::-1].min(axis=0)) / pitch[::-1]).astype(np.int64)
    grid_rows, grid_cols = int(rc[:, 0].max()) + 1, int(rc[:, 1].max()) + 1
    excluded = np.zeros(n, bool) if exclude is None else np.asarray(exclude, bool)
    half = int(views[3:]) // 2 if views.startswith("sub") else 0
    start, cams, halves = [0], [], []
    for r in range(n):
        rr, cr = rc[r]
        if views == "all":
            members = np.ones(n, bool)
        elif views == "cross":
            members = (rc[:, 0] == rr) | (rc[:, 1] == cr)
        else:  # the K x K window around r, shifted inwards at the array's border
            r0 = int(np.clip(rr - half, 0, max(0, grid_rows - 2 * half - 1)))
            c0 = int(np.clip(cr - half, 0, max(0, grid_cols - 2 * half - 1)))
            members = ((rc[:, 0] >= r0) & (rc[:, 0] <= r0 + 2 * half) & (rc[:, 1] >= c0) & (rc[:, 1] <= c0 + 2 * half))
        d = pos - pos[r]
        members &= ~excluded & (np.abs(d).max(axis=1) > 1e-9 * scale)
        for c in np.flatnonzero(members):
            eps = 1e-9 * scale
            mask = (1 if d[c, 0] < -eps else 0) | (2 if d[c, 0] > eps else 0) | (4 if d[c, 1] < -eps else 0) \
                | (8 if d[c, 1] > eps else 0)
            cams.append(c)
            halves.append(mask)
        start.append(len(cams))
    return (np.asarray(start, np.int32), np.asarray(cams, np.int32), np.asarray(halves, np.int32))


# -- the estimator ---------------------------------------------------------------------------------------


class _Estimator:
    """Device arrays of one light field's estimate (one frame at a time) and the launches on them."""

    def __init__(self, lf: LightField, opts: DepthOptions, device: wp.context.Device):
        self.lf, self.opts, self.device = lf, opts, device
        cams = lf.cameras
        self.grid = FroxelGrid.from_cameras(cams)
        self.native_dw = 1.0 / (self.grid.fx_ref * self.grid.baseline)  # inverse metres per native slice
        self.n, self.h, self.w = lf.num_cameras, lf.height, lf.width
        self.plane = self.h * self.w
        dev = device
        intr = np.stack([cams.fx, cams.fy, cams.cx, cams.cy], axis=1).astype(np.float32)
        self.intr = wp.array(intr, dtype=wp.vec4, device=dev)
        self.xy = wp.array(cams.positions[:, :2].astype(np.float32), dtype=wp.vec2, device=dev)
        rays = self.n * self.plane
        self.rgb = wp.empty(rays, dtype=wp.vec3, device=dev)
        self.lum = wp.empty(rays, dtype=wp.float32, device=dev)
        self.grad = wp.empty(rays, dtype=wp.vec2, device=dev)
        self.frame_depth = wp.empty(rays, dtype=wp.float32, device=dev)
        self.frame_conf = wp.empty(rays, dtype=wp.float32, device=dev)
        self.frame_slice = wp.empty(rays, dtype=wp.float32, device=dev)
        self.checked = wp.empty(rays, dtype=wp.float32, device=dev)
        self.color_dtype = warp_color_dtype(lf.color.dtype)
        self.gains = np.ones(self.n, np.float32)
        self.excluded = np.zeros(self.n, bool)
        self.fine_slices = 2 * (2 * opts.refine_subdivisions + 1) + 1

    # -- per frame: colour to display scale, gradients, gains
    def prepare(self, frame: int) -> dict[str, Any]:
        lf, dev = self.lf, self.device
        color = wp.array(np.ascontiguousarray(lf.color[frame]).reshape(-1), dtype=self.color_dtype, device=dev)
        rays = self.n * self.plane
        wp.launch(_ks.prepare_views, dim=rays,
                  inputs=[color, 1.0 / float(lf.color_scale), int(lf.color_encoding == "linear")],
                  outputs=[self.rgb, self.lum], device=dev)
        sigma = self.opts.smooth_sigma
        noise = self.noise_level(rays)
        if sigma is None:
            sigma = _AUTO_SMOOTH_SIGMA if noise >= _AUTO_SMOOTH_NOISE else 0.0
        self.smooth_sigma = float(sigma)
        if sigma > 0:
            r = max(1, int(math.ceil(2.5 * sigma)))
            x = np.arange(-r, r + 1, dtype=np.float64)
            taps = np.exp(-0.5 * (x / sigma) ** 2)
            taps = wp.array((taps / taps.sum()).astype(np.float32), dtype=wp.float32, device=dev)
            temp = wp.empty_like(self.rgb)
            wp.launch(_ks.blur, dim=rays, inputs=[self.rgb, self.w, self.h, taps, 0], outputs=[temp, self.lum],
                      device=dev)
            wp.launch(_ks.blur, dim=rays, inputs=[temp, self.w, self.h, taps, 1], outputs=[self.rgb, self.lum],
                      device=dev)
        wp.launch(_ks.gradients, dim=rays, inputs=[self.lum, self.w, self.h], outputs=[self.grad], device=dev)
        sums = wp.zeros(3 * self.n, dtype=wp.float64, device=dev)
        wp.launch(_ks.camera_statistics, dim=(self.n, self.h), inputs=[self.lum, self.w, self.h], outputs=[sums],
                  device=dev)
        s = sums.numpy().reshape(self.n, 3)
        mean = s[:, 0] / self.plane
        clipped = s[:, 2] / self.plane
        self.excluded = clipped >= _BLANK_FRACTION
        gains = np.ones(self.n, np.float32)
        ok = ~self.excluded & (mean > 0)
        if self.opts.exposure and ok.any():
            ref = float(np.median(mean[ok]))
            g = np.where(ok, ref / np.where(ok, mean, 1.0), 1.0)
            gains = np.where(np.abs(g - 1.0) > self.opts.exposure_tolerance, g, 1.0).astype(np.float32)
        self.gains = gains
        return {"mean_luminance": mean.tolist(), "gains": gains.tolist(), "noise_level": noise,
                "smooth_sigma": self.smooth_sigma,
                "excluded": np.flatnonzero(self.excluded).tolist()}

    def noise_level(self, rays: int) -> float:
        """Sensor noise σ of the frame on the 8-bit scale: the robust (median) Laplacian estimate of
        Immerkær (CVIU 1996) over every view's luminance (at most ~1 M pixels, evenly strided); texture and
        edges barely move a median."""
        stride = max(1, rays // _NOISE_SAMPLES) | 1  # odd: the samples walk over columns and views
        count = (rays + stride - 1) // stride
        lap = wp.empty(count, dtype=wp.float32, device=self.device)
        wp.launch(_ks.noise_laplacian, dim=count, inputs=[self.lum, self.w, self.h, stride], outputs=[lap],
                  device=self.device)
        values = lap.numpy()
        values = values[values >= 0]
        if values.size == 0:
            return 0.0
        return float(255.0 * 1.4826 * np.median(values) / 6.0)

    def cameras_struct(self, views: str, *, gains: bool) -> _ks.Cameras:
        start, cams, halves = matching_views(self.lf.cameras, views, exclude=self.excluded)
        c = _ks.Cameras()
        c.intr, c.xy = self.intr, self.xy
        c.gain = wp.array(self.gains if gains else np.ones(self.n, np.float32), dtype=wp.float32, device=self.device)
        c.view_start = wp.array(start, dtype=wp.int32, device=self.device)
        c.view_camera = wp.array(cams if cams.size else np.zeros(1, np.int32), dtype=wp.int32, device=self.device)
        c.view_halves = wp.array(halves if halves.size else np.zeros(1, np.int32), dtype=wp.int32, device=self.device)
        return c

    def batch_size(self, num_slices: int, aggregation: str) -> int:
        volumes = {"sgm": 2, "box": 3, "none": 1}[aggregation]
        fine = self.fine_slices if self.opts.refine == "fine" else 0
        per_camera = (volumes * num_slices + fine) * self.plane * 4 + (2 * max(self.w, self.h) * num_slices * 4)
        budget = available_memory(self.device)
        budget = int(_MEMORY_SHARE * budget) if budget else 1 << 30
        b = max(1, budget // max(1, per_camera))
        # the kernels index volumes with int32: one batch's volume stays below 2^31 cells
        b = min(b, max(1, (2**31 - 1) // (self.plane * max(num_slices, self.fine_slices))))
        if self.opts.max_batch is not None:
            b = min(b, int(self.opts.max_batch))
        return int(min(b, self.n))

    def sweep_struct(self, opts: DepthOptions, *, w0: float, dw: float, num_slices: int, prior: bool,
                     centred: bool) -> _ks.Sweep:
        """The constants of one sweep launch: the coarse sweep over ``num_slices`` slices from ``w0``, or
        (``centred``) the fine sweep around each pixel's coarse winner."""
        s = _ks.Sweep()
        s.width, s.height, s.num_slices, s.w0, s.dw = self.w, self.h, int(num_slices), float(w0), float(dw)
        s.alpha, s.tau_color, s.tau_grad = float(opts.alpha), float(opts.tau_color), float(opts.tau_grad)
        s.occlusion, s.nearest = int(opts.occlusion), int(opts.nearest)
        s.prior_weight = float(opts.prior_weight) if prior else 0.0
        s.prior_slices = float(opts.prior_slices)
        s.min_seen = float(opts.min_seen)
        s.occlusion_margin = float(opts.occlusion_margin)
        s.centred, s.subdiv = int(centred), int(opts.refine_subdivisions)
        return s

    def sweep(self, refs: np.ndarray, cams: _ks.Cameras, *, w0: float, dw: float, num_slices: int,
              opts: DepthOptions, aggregation: str, prior: np.ndarray | None, far_bound: bool,
              batch: int) -> None:
        """Depth, confidence and slice of the cameras ``refs`` into the frame arrays, ``batch`` at a time."""
        dev, w, h, k = self.device, self.w, self.h, num_slices
        s = self.sweep_struct(opts, w0=w0, dw=dw, num_slices=k, prior=prior is not None, centred=False)
        fine = None
        if opts.refine == "fine":
            f = self.sweep_struct(opts, w0=w0, dw=dw, num_slices=self.fine_slices, prior=False, centred=True)
            fine = (f, wp.empty(batch * self.plane * self.fine_slices, dtype=wp.float32, device=dev),
                    wp.empty_like(self.frame_slice))
        cells = batch * self.plane * k
        cost = wp.empty(cells, dtype=wp.float32, device=dev)
        total = wp.empty(cells, dtype=wp.float32, device=dev) if aggregation != "none" else cost
        temp = wp.empty(cells, dtype=wp.float32, device=dev) if aggregation == "box" else None
        scratch = (wp.empty(batch * max(w, h) * 2 * k, dtype=wp.float32, device=dev) if aggregation == "sgm"
                   else None)
        prior_dev = wp.empty(batch * self.plane, dtype=wp.float32, device=dev)
        infinity_w = 0.5 * self.native_dw if w0 <= 0.0 else -1.0
        for lo in range(0, len(refs), batch):
            chunk = np.ascontiguousarray(refs[lo:lo + batch], dtype=np.int32)
            b = len(chunk)
            refs_dev = wp.array(chunk, dtype=wp.int32, device=dev)
            if prior is not None:
                prior_dev.assign(np.ascontiguousarray(prior[chunk].reshape(-1), dtype=np.float32)
                                 if b == batch else np.concatenate([prior[chunk].reshape(-1),
                                                                    np.full((batch - b) * self.plane, -1, np.float32)]))
            else:
                prior_dev.fill_(-1.0)
            wp.launch(_ks.sweep_cost, dim=(b, h, w),
                      inputs=[s, cams, refs_dev, self.rgb, self.grad, prior_dev, self.frame_slice],
                      outputs=[cost], device=dev)
            vol = _ka.Volume()
            vol.batch, vol.width, vol.height, vol.num_slices = b, w, h, k
            if aggregation == "sgm":
                lanes = _SGM_LANES if dev.is_cuda else 1
                for direction in range(4):
                    wp.launch_tiled(_ka.sgm_path, dim=(b, max(w, h)),
                                    inputs=[vol, direction, float(opts.sgm_p1), float(opts.sgm_p2),
                                            float(opts.sgm_edge), refs_dev, self.rgb, cost, scratch,
                                            int(direction == 0), lanes],
                                    outputs=[total], block_dim=lanes, device=dev)
            elif aggregation == "box":
                wp.launch(_ka.box_filter, dim=(b, h, w), inputs=[vol, 0, int(opts.box_radius), cost], outputs=[temp],
                          device=dev)
                wp.launch(_ka.box_filter, dim=(b, h, w), inputs=[vol, 2, int(opts.box_radius), temp], outputs=[total],
                          device=dev)
            wp.launch(_ka.select_slices, dim=(b, h, w),
                      inputs=[vol, refs_dev, total, cost, _FLAT_COST, int(opts.refine != "none"), float(w0), float(dw),
                              float(infinity_w), int(far_bound)],
                      outputs=[self.frame_depth, self.frame_conf, self.frame_slice], device=dev)
            if fine is not None:
                f, fine_cost, coarse = fine
                wp.launch(_ks.sweep_cost, dim=(b, h, w),
                          inputs=[f, cams, refs_dev, self.rgb, self.grad, prior_dev, self.frame_slice],
                          outputs=[fine_cost], device=dev)
                wp.copy(coarse, self.frame_slice)
                fvol = _ka.Volume()
                fvol.batch, fvol.width, fvol.height, fvol.num_slices = b, w, h, self.fine_slices
                wp.launch(_ka.refine_slices, dim=(b, h, w),
                          inputs=[fvol, refs_dev, fine_cost, self.rgb, int(opts.refine_radius),
                                  float(opts.refine_sigma), int(opts.refine_subdivisions), float(w0), float(dw),
                                  float(infinity_w), int(k), coarse],
                          outputs=[self.frame_depth, self.frame_slice], device=dev)

    def check(self, opts: DepthOptions) -> None:
        """Cross-view consistency of the frame's depth (flag mode: contradicted → NaN) into ``checked``."""
        dev = self.device
        rays = self.n * self.plane
        for c in np.flatnonzero(self.excluded):  # a blank view's sweep depth must not vote
            self.frame_depth[int(c) * self.plane:(int(c) + 1) * self.plane].fill_(float("nan"))
        if not opts.consistency or self.n < 2:
            wp.copy(self.checked, self.frame_depth)
            return
        nb = neighbour_cameras(self.lf.cameras, opts.consistency_neighbours)
        p = _kc.ArrayParams()
        p.width, p.height, p.num_cameras = self.w, self.h, self.n
        p.num_neighbours = int(nb.shape[1])
        p.slices_per_w = float(1.0 / self.native_dw)
        p.tolerance = float(opts.consistency_tolerance)
        p.min_agree = 1
        views = _kc.Views()
        views.depth, views.params, views.intr, views.xy = self.frame_depth, p, self.intr, self.xy
        views.neighbours = wp.array(nb, dtype=wp.int32, device=dev)
        scratch = wp.empty(rays * (p.num_neighbours + 1), dtype=wp.float32, device=dev)
        status = wp.empty(rays, dtype=wp.uint8, device=dev)
        votes = wp.empty(rays, dtype=wp.vec3ub, device=dev)
        wp.launch(_kc.check_rays, dim=rays, inputs=[views, 0, _kc.MODE_FLAG, 0, 1, scratch],
                  outputs=[self.checked, status, votes], device=dev)

    def finalize(self, opts: DepthOptions) -> None:
        ok = wp.array((~self.excluded).astype(np.int32), dtype=wp.int32, device=self.device)
        near, far = opts.depth_range if opts.depth_range is not None else (0.0, math.inf)
        wp.launch(_ka.finalize, dim=self.n * self.plane,
                  inputs=[self.checked, float(opts.min_confidence), ok, self.plane, float(near), float(far),
                          self.frame_conf],
                  outputs=[self.frame_depth], device=self.device)

    # -- the sweep's range
    def auto_range(self) -> tuple[float, float, bool]:
        """(w_lo, w_hi, background) of the scene in inverse metres, from a coarse sweep of a few cameras
        against the cross of their row and column (the range needs no more views)."""
        lf = self.lf
        cams_all = self.cameras_struct("cross", gains=self.opts.exposure)
        # the nearest a point can be and still be seen by a matching view: half the image of disparity
        # across the closest view
        pos = lf.cameras.positions[:, :2]
        start = cams_all.view_start.numpy()
        others = cams_all.view_camera.numpy()
        closest = np.inf
        for r in range(self.n):
            v = others[start[r]:start[r + 1]]
            if v.size:
                closest = min(closest, float(np.abs(pos[v] - pos[r]).max(axis=1).min()))
        fx = float(lf.cameras.fx.min())
        w_max = 0.5 * max(self.w, self.h) / (fx * closest)
        k = _COARSE_SLICES
        dw = w_max / (k - 1)
        refs = self._range_cameras()
        coarse = self.opts.replace(aggregation="box", box_radius=3, refine="none", nearest=False, occlusion=True)
        self.sweep(refs, cams_all, w0=0.0, dw=dw, num_slices=k, opts=coarse, aggregation="box", prior=None,
                   far_bound=False, batch=self.batch_size(k, "box"))
        slices = self.frame_slice.numpy().reshape(self.n, self.plane)[refs]
        conf = self.frame_conf.numpy().reshape(self.n, self.plane)[refs]
        good = (slices >= 0) & (conf > 0.2)
        near_hit = float(np.mean(slices < 0))
        if not good.any():
            return 0.0, w_max, True
        found = slices[good]
        lo_s, hi_s = np.percentile(found[::max(1, found.size // _RANGE_SAMPLES)], [0.5, 99.5])
        w_lo = max(0.0, (lo_s - 1.5) * dw)
        w_hi = min(w_max, (hi_s + 1.5) * dw) if near_hit < 0.02 else w_max
        return w_lo, max(w_hi, w_lo + 3 * self.native_dw), lo_s < 1.0

    def _range_cameras(self) -> np.ndarray:
        cams = self.lf.cameras
        rows, cols = cams.rows, cams.cols
        picks = {(rows // 2, cols // 2), (rows // 4, cols // 4), (rows // 4, (3 * cols) // 4),
                 ((3 * rows) // 4, cols // 4), ((3 * rows) // 4, (3 * cols) // 4)}
        refs = sorted({cams.index(min(r, rows - 1), min(c, cols - 1)) for r, c in picks})[:_COARSE_CAMERAS]
        return np.asarray([r for r in refs if not self.excluded[r]] or refs, np.int32)


def _check_capture(lf: LightField) -> list[str]:
    """Errors for captures the method cannot handle; the reduced-method notes for ones it handles partly."""
    cams = lf.cameras
    if cams.num_cameras < 2:
        raise ValueError(f"estimate_depth needs at least 2 cameras, the light field has {cams.num_cameras}: one "
                         "view has no parallax to match")
    if not (math.isfinite(cams.baseline) and cams.baseline > 0):
        raise ValueError(f"estimate_depth needs cameras at different positions: the array's baseline is "
                         f"{cams.baseline} m (every camera at the same centre)")
    notes = []
    ext = cams.positions[:, :2].max(axis=0) - cams.positions[:, :2].min(axis=0)
    if min(ext) <= 1e-9 * cams.baseline:
        axis = "row" if ext[1] <= ext[0] else "column"
        notes.append(f"one {axis} of cameras: disparity along one direction only (edges parallel to the {axis} "
                     "are ambiguous; occlusion handling uses the two sides of that direction)")
    return notes


def estimate_depth(
    lightfield: LightField,
    *,
    device: str | wp.context.Device | None = None,
    options: DepthOptions | None = None,
    previous: DepthEstimate | None = None,
    **overrides,
) -> DepthEstimate:
    """Per-view planar depth of every camera and frame of ``lightfield``, estimated from its colour.

    Args:
        lightfield: a planar-array light field (its depth, if any, is ignored); 8-bit sRGB or linear colour.
        device: Warp device (default: CUDA when present).
        options: :class:`DepthOptions` (default: the full method); ``overrides`` change some of its fields.
        previous: the estimate of the frames before these (a streamed video's last window): its sweep range
            and, with ``reuse_previous``, its last frame's slices as the first frame's prior.

    Returns:
        a :class:`DepthEstimate` (depth in metres, NaN = unreliable; ``.lightfield`` the input with it).

    Raises:
        ValueError: one camera, cameras all at one position, a bad option; TypeError: not a LightField.
    """
    if not isinstance(lightfield, LightField):
        raise TypeError(f"estimate_depth needs a LightField, got {type(lightfield).__name__}")
    opts = (options or DepthOptions()).replace(**overrides) if overrides else (options or DepthOptions())
    if not isinstance(opts, DepthOptions):
        raise TypeError(f"options must be a DepthOptions, got {type(opts).__name__}")
    if previous is not None and not isinstance(previous, DepthEstimate):
        raise TypeError(f"previous must be a DepthEstimate, got {type(previous).__name__}")
    if previous is not None and previous.depth.shape[1:] != lightfield.shape[1:]:
        raise ValueError(f"previous estimate has views {previous.depth.shape[1:]}, the light field "
                         f"{lightfield.shape[1:]}")
    notes = _check_capture(lightfield)
    dev = resolve_device(device)
    est = _Estimator(lightfield, opts, dev)
    t_frames, n, h, w = lightfield.shape
    depth = np.empty((t_frames, n, h, w), np.float32)
    conf = np.empty((t_frames, n, h, w), np.float32)
    wp.synchronize_device(dev)
    start_time = time.perf_counter()
    prior = None
    if previous is not None and opts.reuse_previous and previous.last_slices is not None:
        prior = previous.last_slices
    sweep_range = previous.info.get("sweep") if previous is not None else None
    frame_info, excluded_any, end_hits = [], set(), 0
    all_refs = np.arange(n, dtype=np.int32)
    for t in range(t_frames):
        prep = est.prepare(t)
        excluded_any.update(prep["excluded"])
        if len(prep["excluded"]) > n - 2:
            raise ValueError(f"estimate_depth: frame {t} has {len(prep['excluded'])} of {n} views blank "
                             "(black or saturated); at least 2 views need texture")
        cams = est.cameras_struct(opts.views, gains=opts.exposure)
        if sweep_range is None:
            sweep_range = _sweep_range(est, opts)
        w0, dw, k, far_bound = (sweep_range[key] for key in ("w0", "dw", "num_slices", "far_bound"))
        batch = est.batch_size(k, opts.aggregation)
        used_prior = prior is not None and opts.reuse_previous
        est.sweep(all_refs, cams, w0=w0, dw=dw, num_slices=k, opts=opts, aggregation=opts.aggregation,
                  prior=prior if opts.reuse_previous else None, far_bound=far_bound, batch=batch)
        slices = est.frame_slice.numpy().reshape(n, h, w)
        end_hits += int(np.count_nonzero(slices[~est.excluded] < 0))
        est.check(opts)
        est.finalize(opts)
        depth[t] = est.frame_depth.numpy().reshape(n, h, w)
        conf[t] = est.frame_conf.numpy().reshape(n, h, w)
        if opts.reuse_previous or t == t_frames - 1:
            prior = np.where(np.isnan(depth[t]), -1.0, slices).astype(np.float32)
        frame_info.append({"gains": prep["gains"], "excluded": prep["excluded"], "noise_level": prep["noise_level"],
                           "smooth_sigma": prep["smooth_sigma"], "prior": used_prior,
                           "batch": batch})
    wp.synchronize_device(dev)
    seconds = time.perf_counter() - start_time
    if excluded_any:
        notes.append(f"camera(s) {sorted(int(c) for c in excluded_any)} have blank views (black or saturated): "
                     "not matched against, their depth is NaN")
    end_share = end_hits / max(1, depth.size)
    if end_share > _END_WARN_FRACTION:
        where = f"depth_range {opts.depth_range} m" if opts.depth_range is not None else "the range the coarse sweep found"
        notes.append(f"{100 * end_share:.1f} % of the rays match an end slice of the sweep: surfaces outside "
                     f"{where} come out NaN")
    for note in notes:
        _warnings.warn(note, DepthEstimationWarning, stacklevel=2)
    info = {
        "sweep": sweep_range,
        "depth_range_m": [1.0 / (sweep_range["w0"] + (sweep_range["num_slices"] - 1) * sweep_range["dw"]),
                          math.inf if sweep_range["w0"] <= 0 else 1.0 / sweep_range["w0"]],
        "native_slices_per_sweep_slice": sweep_range["dw"] / est.native_dw,
        "views_per_camera": np.diff(cams.view_start.numpy()).tolist(),
        "device": str(dev),
        "frames": frame_info,
        "nan_fraction": float(np.mean(np.isnan(depth))),
        "end_slice_fraction": end_share,
        "seconds": seconds,
        "seconds_per_frame": seconds / t_frames,
    }
    return DepthEstimate(depth=depth, confidence=conf, lightfield=lightfield.replace(depth=depth), options=opts,
                         info=info, warnings=notes, last_slices=prior)


def _sweep_range(est: _Estimator, opts: DepthOptions) -> dict[str, Any]:
    """The sweep's first inverse depth ``w0``, step ``dw`` (inverse metres) and slice count."""
    native = est.native_dw
    if opts.depth_range is not None:
        near, far = opts.depth_range
        w_lo, w_hi, far_bound = (0.0 if math.isinf(far) else 1.0 / far), 1.0 / near, not math.isinf(far)
    else:
        # the sweep always reaches infinity: background seen through a window or above a horizon is often
        # too plain for the coarse sweep to be sure of, and the slices out to it are few where disparities
        # are small (one per pixel of disparity across the largest baseline)
        _, w_hi, _ = est.auto_range()
        w_lo, far_bound = 0.0, False
    step = int(opts.slice_step)
    span = (w_hi - w_lo) / native
    step = max(step, int(math.ceil(span / (opts.max_slices - 1))))
    dw = step * native
    k = max(3, int(math.ceil((w_hi - w_lo) / dw)) + 1)
    return {"w0": float(w_lo), "dw": float(dw), "num_slices": int(k), "far_bound": bool(far_bound and w_lo > 0)}

