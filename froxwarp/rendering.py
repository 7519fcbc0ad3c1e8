"""View synthesis from a :class:`~froxwarp.field.FroxelField` by splatting (paper section 2).

A view is rendered by selecting the froxels of the requested time window, projecting their rays onto
the target's sensor and resolving visibility with a deterministic z-buffer, all in Warp kernels
(:mod:`froxwarp.kernels.splat`, :mod:`froxwarp.kernels.project`). Works for any pinhole target: the
capture cameras themselves, novel positions in and outside the array plane, other orientations,
intrinsics and resolutions. CPU and CUDA give the same images (integer atomics only).

Stages (``RenderResult.timings`` when ``time_stages=True``):

``select``   time window → contiguous froxel range (keys are sorted time-major; cached per window).
``clear``    reset the z-buffer (and the soft-blend accumulator).
``splat``    one thread per froxel: choose the rays to show, project them, ``atomic_min`` packed
             (flags | depth | id) keys over each footprint.
``soft``     soft depth test: the same kernel again; every splat within ``soft_depth`` depth slices of a
             pixel's front surface adds its colour with a tent weight (int64 fixed point, deterministic).
``resolve``  key → colour, planar depth, coverage mask.
``holes``    optional background-biased disocclusion filling (mask value 2).

Design decisions (see also the kernel docstrings):

* **Modes.** ``mode="rays"`` (default, quality): every ray of the chosen cameras is its own splat at
  its exact scene point (recorded pixel and depth, back-projected), weighted by its camera's
  unstructured-lumigraph weight for the target (the K = ``blend`` capture cameras nearest to where the
  target ray crosses the array plane); with the soft depth test this is a proper reconstruction filter
  (linear interpolation between samples). Froxels that none of these cameras sees (disocclusions) draw
  their own nearest cameras' rays as a *fallback* layer that only shows where the weighted cameras leave
  a hole — the froxels know what the nearest views miss. ``mode="froxels"`` (fast, the paper's scheme):
  one splat per froxel at the weighted mean of its K nearest cameras' scene points with their weighted
  mean colour (view-dependent); with the same soft depth test by default (measured on the glossy planes of
  ``tests/test_render_floors.py``: leave-one-out 31.7 dB soft vs 30.4 dB with ``soft_depth=None``, the paper's
  hard z-buffer — one splat pass instead of two, the faster choice).
* **Points** (``mode="points"``, the fastest preview, :mod:`froxwarp.kernels.splat_points`): each froxel is one
  point, its ray centroid with the mean colour of its rays (one-ray froxels: their ray's colour), drawn to the one
  target pixel nearest its projection under a hard z-buffer (nearest wins, ties to the lower froxel id); an empty
  pixel then takes the front-most of its drawn 3 × 3 neighbours (mask 2; ``Renderer.point_fill``). No footprint,
  no soft depth test, no camera weights, no own rays: on the HCI-style 9×9 × 512² scene's one-ray field about a
  third of froxel mode's time at nearly its SSIM (docs/DEVELOPING.md). Time windows as the other modes.
* **Geometry.** Points live in reference coordinates ``(u_ref, v_ref, w = 1/z)``; one 3×4 matrix maps
  the homogeneous ``(u_ref, v_ref, 1, w)`` to the target's pixel, so background froxels (w = 0) project
  as directions with no ``inf`` arithmetic.
* **Half-pixel convention.** Pixel centres are integers; a splat of half-size r at c covers the pixels p
  with c − r ≤ p < c + r. A real ray projected into its own camera lands exactly on its pixel centre. A
  reduced froxel (synthetic rays only) sits at its ray centroid (``anchor="centroid"``, default) or its
  lateral cell centre (``anchor="cell"``, reference pixel ``(i, j)·s_lat``; cells are centred on reference
  pixel centres) at the centroid's inverse depth; with ``anchor="cell"`` a fronto-parallel surface at an
  original camera shows, at every pixel, exactly the colour of that pixel's froxel.
* **Footprint.** The projected lateral cell (froxel mode, synthetic rays) or capture pixel (ray mode),
  never smaller than one target pixel: a closer or higher-resolution target gets larger splats, not holes.
  A ``footprint_margin`` ring (default ½ pixel) around it fills sampling cracks at lower priority than
  any footprint proper, so it never fattens silhouettes.
* **Own rays.** When the target coincides with capture camera ``c`` (same pose, intrinsics and size),
  ``c``'s recorded rays are written to their own pixels with priority over every splat (``own_rays``):
  the camera's measurement of its pixel is the ground truth, so a full field's round trip (the
  back-transform to the two-plane parameterisation, :func:`to_lightfield`) is exact.
* **Time (5D).** ``time`` is in frames of the recording (a window of a streamed video starts at its
  ``first_frame``); the selected slice is ``t = floor((time − first_frame) · n_sub)``. With
  ``hold=True`` (default) the window is the last ``n_sub`` slices ending at ``t`` (clamped to the
  recording), i.e. every camera group's *latest* capture at or before ``time`` (before a group's first
  trigger: its first capture) — sample-and-hold for the columns that did not trigger at that sub-frame.
  ``hold="latest"`` (default) renders slice ``t`` first and lets the held slices fill only the pixels it
  leaves uncovered: a moving object is drawn where the latest cameras saw it, without the trail of the
  groups' older positions. ``hold=True`` draws the whole held window alike; ``hold=False`` renders slice
  ``t`` alone (only the cameras that triggered then). Synchronous capture (one slice per frame): all equal.
  A 5D-reduced field's window layer (points static over the window, stored once:
  :func:`froxwarp.temporal_reduction.reduce_temporal`) is drawn at every time.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import numpy as np
import warp as wp

from ._device import StageTimer, resolve_device
from ._launch import tally_threads
from .cameras import Camera
from .color import to_uint8
from .field import FroxelField
from .kernels import image as image_kernels
from .kernels import keys as key_kernels
from .kernels import project as project_kernels
from .kernels import splat as splat_kernels
from .kernels import splat_fast as fast_kernels
from .kernels import splat_groups as group_kernels
from .kernels import splat_points as point_kernels
from .kernels import splat_resolve as resolve_kernels
from .kernels import tally as tally_kernels
from .kernels import ulr as ulr_kernels
from .lightfield import LightField
from .raster import RasterOptions, empty_images, flat_images

__all__ = [
    "FILLED",
    "HOLE",
    "MODES",
    "SPLATTED",
    "RenderResult",
    "Renderer",
    "capture_time",
    "homogeneous_projection",
    "render",
    "render_views",
    "to_lightfield",
]

#: The render modes (:meth:`Renderer.render`): exact rays, one splat per froxel, one pixel per froxel (preview).
MODES = ("rays", "froxels", "points")
#: Froxels (and pixels) per thread of the points kernels on the CPU (CUDA: one).
_POINT_CHUNK = 4096
#: One-ray froxels per thread of the lean splat kernels on the CPU (CUDA: one).
_ONE_RAY_CHUNK = 1024
#: Coverage mask values.
HOLE, SPLATTED, FILLED = 0, 1, 2

_FIXED_SCALE = float(1 << 30)  # soft-blend fixed point: weights ≤ 1 → 2^30 steps (colours up to ~10^6)
#: Weight factor of rays drawn only where none of the target's nearest cameras sees a froxel.
FALLBACK_WEIGHT = 1e-3
_EYE3 = np.eye(3)
#: Output image sets (and own-ray lists) a Renderer keeps for reuse.
_POOL_SIZE = 3


def ulr_weights(distances: np.ndarray, k: int, *, eps: float, device=None) -> tuple[np.ndarray, np.ndarray]:
    """Unstructured-lumigraph weights of cameras at ``distances`` (metres) from a target, by the splatting
    kernels' rule (:mod:`froxwarp.kernels.ulr`): ((threshold, Σ, nearest distance), normalised weight per
    camera, zero outside the ``k`` nearest; a distance ≤ ``eps`` takes that camera alone)."""
    dev = resolve_device(device)
    d = np.asarray(distances, dtype=np.float32).reshape(-1)
    global_w = wp.empty(1, dtype=wp.vec3, device=dev)
    weights = wp.empty(max(1, d.size), dtype=wp.float32, device=dev)
    wp.launch(ulr_kernels.weights_of_distances, dim=1,
              inputs=[wp.array(d, dtype=wp.float32, device=dev), int(k), float(eps)], outputs=[global_w, weights],
              device=dev)
    return global_w.numpy()[0], weights.numpy()[: d.size]


@dataclasses.dataclass(eq=False)
class RenderResult:
    """One rendered view. Arrays stay on the render device; the numpy properties copy once and cache.

    Attributes:
        camera: the target camera.
        color_array: (H, W) ``wp.vec3`` colour on the 0–1 scale of the source (HDR may exceed 1).
        depth_array: (H, W) float32 planar depth in metres along the target's axis; ``inf`` where
            uncovered or background.
        mask_array: (H, W) uint8 coverage: 0 hole, 1 splatted, 2 hole-filled.
        timings: seconds per stage (``time_stages=True``) plus ``total``; None otherwise.
        info: froxel range, time window, matched capture camera, options.
    """

    camera: Camera
    color_array: wp.array
    depth_array: wp.array
    mask_array: wp.array
    timings: dict[str, float] | None = None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    _cache: dict[str, np.ndarray] = dataclasses.field(default_factory=dict, repr=False)

    def _np(self, name: str) -> np.ndarray:
        if name not in self._cache:
            self._cache[name] = getattr(self, name + "_array").numpy()
        return self._cache[name]

    @property
    def color(self) -> np.ndarray:
        """(H, W, 3) float32."""
        return self._np("color")

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 metres (inf: uncovered or background)."""
        return self._np("depth")

    @property
    def mask(self) -> np.ndarray:
        """(H, W) uint8: 0 hole, 1 splatted, 2 hole-filled."""
        return self._np("mask")

    @property
    def coverage(self) -> float:
        """Fraction of pixels splatted or filled."""
        return float(np.count_nonzero(self.mask)) / self.mask.size

    @property
    def num_holes(self) -> int:
        return int(np.count_nonzero(self.mask == HOLE))

    def color_uint8(self) -> np.ndarray:
        """Colour as 8-bit (rounded, clipped to 0–255)."""
        return to_uint8(self.color)

    @classmethod
    def of(cls, camera: Camera, images, stages: StageTimer, info: dict[str, Any]) -> RenderResult:
        """The result of a render into ``images`` (:class:`froxwarp.kernels.image.ImageArrays`)."""
        return cls(camera, images.color, images.depth, images.mask, timings=stages.marked_seconds(), info=info)


def homogeneous_projection(K_src: np.ndarray, R_src: np.ndarray, C_src: np.ndarray, target: Camera) -> np.ndarray:
    """3×4 matrix taking a source pinhole's homogeneous point ``(u, v, 1, 1/z)`` to the target's
    homogeneous pixel ``p`` (``u_t = p0/p2``, ``v_t = p1/p2``, ``1/z_t = (1/z)/p2``); float64.

    ``K_src, R_src, C_src``: source intrinsics, camera-to-world rotation and centre.
    """
    a = np.hstack([np.asarray(R_src, np.float64) @ np.linalg.inv(K_src),
                   (np.asarray(C_src, np.float64) - target.position)[:, None]])
    return target.K @ target.rotation.T @ a


def color_rows(ray_color: wp.array) -> wp.array:
    """A field's (rays, 3) colours as one 3-vector per ray, sharing their memory (a contiguous copy when they are
    not contiguous): the splat and resolve kernels read a ray's colour with one index."""
    vec = wp.types.vector(3, ray_color.dtype)
    if ray_color.shape[0] == 0:
        return wp.empty(0, dtype=vec, device=ray_color.device)
    if not ray_color.is_contiguous:
        ray_color = wp.clone(ray_color)
    rows = wp.array(ptr=ray_color.ptr, dtype=vec, shape=(ray_color.shape[0],), device=ray_color.device, copy=False)
    rows._ref = ray_color  # the view does not own its memory: keep the colours alive with it
    return rows


def _reference_counts(images) -> tuple[int, ...]:
    """Reference counts of an image set and its arrays (a caller holding the set, a result, or a view of one, adds
    to them)."""
    return tuple(sys.getrefcount(a) for a in (images, images.color, images.depth, images.mask))


def _match_capture_camera(camera: Camera, cameras) -> int:
    """Index of the capture camera the target coincides with (pose, intrinsics, size), else −1; of several at one
    pose (duplicate positions), the target's own ``index`` when it is one of them."""
    if camera.width != cameras.width or camera.height != cameras.height:
        return -1
    if float(np.abs(camera.rotation - _EYE3).max()) > 1e-12:
        return -1
    tol = 1e-9 * max(1.0, float(np.abs(cameras.positions).max(initial=0.0)))
    d = np.abs(cameras.positions - camera.position).max(axis=1)
    matches = []
    for k in np.flatnonzero(d <= tol):
        intr = np.array([cameras.fx[k], cameras.fy[k], cameras.cx[k], cameras.cy[k]])
        mine = np.array([camera.fx, camera.fy, camera.cx, camera.cy])
        if np.all(np.abs(intr - mine) <= 1e-9 * np.maximum(1.0, np.abs(intr))):
            matches.append(int(k))
    return camera.index if camera.index in matches else (matches[0] if matches else -1)


class Renderer:
    """Renders views of one field; keeps per-field constants and scratch buffers between calls.

    Use :func:`render` for a single view; keep a ``Renderer`` to render many (benchmarks, video).
    Renders run on ``field.device``.
    """

    #: The shortcuts that give the same images with less work (tests compare both ways, bit for bit): the affine
    #: projection of targets in the array plane facing +z; own rays drawn first (splats skipped where they cover the
    #: view); the lean kernels of one-ray froxels drawn as cell splats of weight 1 (kernels/splat_fast.py: froxel
    #: mode, and ray mode's synthetic ones), with ray ids as splat ids where no multi-ray froxel is drawn; for targets
    #: in the array plane, multi-ray froxels ranking their camera groups (kernels/splat_groups.py); the resolves on
    #: bare arrays (kernels/splat_resolve.py).
    fast_paths = True
    #: ``mode="points"``: an empty pixel takes the front-most of its set 3 × 3 neighbours (off: the bare one-pixel
    #: splat, for measurements).
    point_fill = True

    def __init__(self, field: FroxelField):
        if not isinstance(field, FroxelField):
            raise TypeError(f"Renderer needs a FroxelField, got {type(field).__name__}")
        self.field = field
        self.device = field.device
        grid, cams = field.grid, field.cameras
        coef_u, coef_v = grid.camera_coefficients(cams)
        self._coef_u = wp.array(coef_u.astype(np.float32), dtype=wp.vec3, device=self.device)
        self._coef_v = wp.array(coef_v.astype(np.float32), dtype=wp.vec3, device=self.device)
        self._camera_xy = wp.array(cams.positions[:, :2].astype(np.float32), dtype=wp.vec2, device=self.device)
        arrays = splat_kernels.FieldArrays()
        arrays.keys, arrays.offsets, arrays.centroid_ref = field.keys, field.offsets, field.centroid_ref
        arrays.ray_depth, arrays.ray_camera, arrays.ray_pixel = field.ray_depth, field.ray_camera, field.ray_pixel
        arrays.coef_u, arrays.coef_v, arrays.camera_xy = self._coef_u, self._coef_v, self._camera_xy
        self._arrays = arrays
        self._ranges: dict[tuple[int, int], tuple[int, int]] = {}
        self._window_layer = self._find_window_layer()
        self._zbuffer: wp.array | None = None
        self._accum: wp.array | None = None
        self._froxel_color: wp.array | None = None
        self._no_accum = wp.empty((1, 1, 4), dtype=wp.int64, device=self.device)
        self._no_accum_rows = wp.empty(1, dtype=project_kernels.vec4l, device=self.device)
        self._accum_rows: wp.array | None = None
        self._zbuffer_flat: wp.array | None = None
        self._accum_dirty = False  # the soft pass ran but its resolve (which clears the sums it reads) did not
        self._global_ulr = wp.empty(1, dtype=wp.vec3, device=self.device)  # per render: the target's ULR threshold
        self._camera_weights = wp.empty(len(cams), dtype=wp.float32, device=self.device)
        self._ulr_key: tuple | None = None  # (target x, y, blend) of the ULR weights in _global_ulr
        self._pool: list[list] = []  # [shape, ImageArrays, FlatImage, baseline reference counts]
        self._own_lists: dict[int, wp.array] = {}  # capture camera → its rays in the field (own rays first)
        self._ray_spans: dict[tuple[int, int], tuple[int, int]] = {}  # froxel range → its rays
        self._count = wp.zeros(1, dtype=wp.int64, device=self.device)
        self.own_rays_cover = False  # the last draw's own rays covered every pixel (no splats drawn)
        counts = field.numpy("counts")  # one host copy per field: which froxels each splat kernel draws
        single = np.flatnonzero(counts == 1).astype(np.int32)
        multi = np.flatnonzero(counts > 1).astype(np.int32)
        synthetic = field.numpy("ray_camera")[field.numpy("offsets")[single]] < 0 if single.size else np.zeros(0, bool)
        # multi-ray froxels, one-ray froxels, and the one-ray froxels of a synthetic / a real ray (ray mode draws the
        # synthetic ones with the lean kernels: cell splats of weight 1, as froxel mode draws every one-ray froxel)
        self._froxel_lists = [(ids, wp.array(ids, dtype=wp.int32, device=self.device))
                              for ids in (multi, single, single[synthetic], single[~synthetic])]
        self._list_spans: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {}
        self._has_multi = multi.size > 0
        # per-field constants of the projection and the splat view (set once; the per-render fields in _view)
        self._k_ref = np.array([[grid.fx_ref, 0, grid.cx_ref], [0, grid.fy_ref, grid.cy_ref], [0, 0, 1]], np.float64)
        self._c_ref = np.array([grid.x_ref, grid.y_ref, 0.0])
        self._exact_eps = 1e-6 * max(grid.baseline, 1e-3)
        self._order_dummy = wp.zeros(len(cams), dtype=wp.int32, device=self.device)
        view = splat_kernels.SplatView()
        view.ref_ax = wp.vec3(1.0 / grid.fx_ref, -grid.cx_ref / grid.fx_ref, grid.x_ref)
        view.ref_ay = wp.vec3(1.0 / grid.fy_ref, -grid.cy_ref / grid.fy_ref, grid.y_ref)
        view.half_cell = 0.5 * grid.lateral_scale
        view.lateral_scale = grid.lateral_scale
        view.exact_eps = self._exact_eps
        view.color_scale_inv = 1.0 / field.color_scale
        view.fallback_weight = FALLBACK_WEIGHT
        view.global_ulr = self._global_ulr
        self._view = view
        # the generic kernels specialised once for the field's colour dtype (a generic launch infers and hashes
        # the argument types on every call)
        self._ray_rgb = color_rows(field.ray_color)
        colors = {"ray_color": wp.array(dtype=self._ray_rgb.dtype)}
        self._splat_multi = wp.overload(splat_kernels.splat_froxels, colors)
        self._splat_single = wp.overload(splat_kernels.splat_single_ray_froxels, colors)
        self._one_ray = {key: wp.overload(k, colors) for key, k in fast_kernels.ONE_RAY_KERNELS.items()}
        self._splat_grouped = wp.overload(group_kernels.splat_froxels_grouped, colors)
        self._splat_rays_grouped = wp.overload(group_kernels.splat_rays_grouped, colors)
        self._weighted: wp.array | None = None  # the cameras of non-zero ULR weight for the target (ray mode, grouped)
        self._groups: tuple[wp.array, ...] | None | bool = None  # the field's camera groups (lazy)
        self._rank_key: tuple | None = None
        self._camera_rank = wp.empty(len(cams), dtype=wp.int32, device=self.device)
        self._camera_rank_order = wp.empty(len(cams), dtype=wp.int32, device=self.device)
        self._resolve = {soft: wp.overload(k, colors) for soft, k in resolve_kernels.RESOLVE_KERNELS.items()}
        self._point_colors_kernel = wp.overload(point_kernels.point_colors, colors)
        # mode "points": (resolve, fill) of the froxels' mean colours [0] or, in a field of one-ray froxels, of the
        # ray colours [1]
        self._resolve_points = [tuple(wp.overload(k, {"point_color": c}) for k in (point_kernels.resolve_points,
                                                                                  point_kernels.fill_points))
                                for c in (wp.array(dtype=wp.vec3), colors["ray_color"])]
        self._point_color: wp.array | None = None  # per froxel, the mean colour of its rays (mode "points", lazy)
        self._ref_rotation = _EYE3 @ np.linalg.inv(self._k_ref)  # homogeneous_projection's source part, once
        self._raster_key: tuple | None = None
        self._raster = None

    # -- time -------------------------------------------------------------------------------------
    def time_window(self, time: float | None, hold: bool | str = True) -> tuple[int, int]:
        """Inclusive time-slice window ``(t_lo, t_hi)`` rendered for ``time`` (recording frames; None: the
        field's first frame); see the module doc. ``hold="latest"`` gives the held window (its fill)."""
        n = self.field.grid.time_subdivisions
        frames = self.field.num_frames
        t_max = frames * n - 1
        t = float(self.field.first_frame) if time is None else float(time)
        if not math.isfinite(t):
            raise ValueError(f"time must be a finite number of frames, got {time}")
        t_sel = int(min(max(math.floor((t - self.field.first_frame) * n + 1e-6), 0), t_max))
        if hold is False:
            return t_sel, t_sel
        lo = min(max(t_sel - (n - 1), 0), (frames - 1) * n)
        return lo, lo + n - 1

    def froxel_range(self, window: tuple[int, int]) -> tuple[int, int]:
        """Froxel ids ``[begin, end)`` of the time slices ``window`` (inclusive)."""
        f = self.field
        if window in self._ranges:
            return self._ranges[window]
        if f.num_frames == 1 and f.grid.time_subdivisions == 1 and self._window_layer is None:
            rng = (0, f.num_froxels)
        else:
            rng = self._find_slices(int(window[0]), int(window[1]))
        self._ranges[window] = rng
        return rng

    def froxel_ranges(self, window: tuple[int, int]) -> list[tuple[int, int]]:
        """The froxel ranges drawn for ``window``: its time slices, then the window layer (if any)."""
        ranges = [self.froxel_range(window)]
        if self._window_layer is not None:
            ranges.append(self._window_layer)
        return ranges

    def _find_slices(self, t_lo: int, t_hi: int) -> tuple[int, int]:
        out = wp.zeros(2, dtype=wp.int32, device=self.device)
        wp.launch(key_kernels.find_slice_range, dim=1, inputs=[self.field.keys, t_lo, t_hi], outputs=[out],
                  device=self.device)
        b, e = (int(x) for x in out.numpy())
        return b, e

    def _find_window_layer(self) -> tuple[int, int] | None:
        """Froxel range of the window slice (:data:`froxwarp.kernels.keys.WINDOW_SLICE`), None when empty."""
        n = self.field.num_froxels
        if n == 0 or self.field.reduction is None:
            return None
        last_t = int(self.field.grid.unpack(self.field.keys[n - 1 : n].numpy())[3][0])
        return self._find_slices(key_kernels.WINDOW_SLICE, key_kernels.WINDOW_SLICE) if last_t == key_kernels.WINDOW_SLICE else None

    # -- scratch ----------------------------------------------------------------------------------
    def _buffers(self, height: int, width: int, count: int, soft: bool):
        dev = self.device
        if self._zbuffer is None or self._zbuffer.shape != (height, width):
            self._zbuffer = wp.empty((height, width), dtype=wp.uint64, device=dev)
            self._zbuffer_flat = self._zbuffer.flatten()
            self._accum = self._accum_rows = None
        if soft and self._accum is None:
            # zeroed once: every render's resolve clears the sums it reads (kernels.project.resolve_front)
            self._accum = wp.zeros((height, width, 4), dtype=wp.int64, device=dev)
            self._accum_rows = wp.array(ptr=self._accum.ptr, dtype=project_kernels.vec4l, shape=(height * width,),
                                        device=dev, copy=False)  # a view: _accum owns the memory
            self._accum_dirty = False
        if soft and self._accum_dirty:  # an earlier soft pass was not resolved (an error in between)
            self._accum.zero_()
            self._accum_dirty = False
        if self._froxel_color is None or self._froxel_color.shape[0] < max(1, count):
            self._froxel_color = wp.empty(max(1, count), dtype=wp.vec3, device=dev)

    def _camera_rays(self, camera: int) -> wp.array:
        """The field's rays of capture camera ``camera`` (all frames; listed once per camera and kept)."""
        if camera not in self._own_lists:
            field, dev = self.field, self.device
            n = field.ray_camera.shape[0]
            count = wp.zeros(1, dtype=wp.int32, device=dev)
            rays = wp.empty(max(1, min(n, field.num_frames * field.cameras.width * field.cameras.height)),
                            dtype=wp.int32, device=dev)
            chunk = 1 if dev.is_cuda else 1 << 16
            if n:
                wp.launch(splat_kernels.list_camera_rays, dim=(n + chunk - 1) // chunk,
                          inputs=[field.ray_camera, int(camera), chunk], outputs=[count, rays], device=dev)
            if len(self._own_lists) >= _POOL_SIZE:  # a few cameras (≤ 4 bytes per ray each)
                self._own_lists.pop(next(iter(self._own_lists)))
            n_listed = int(count.numpy()[0])
            # more rays than pixels × frames cannot happen in a valid field; then no list (own rays in the splats)
            self._own_lists[camera] = rays[:n_listed] if n_listed <= rays.shape[0] else rays[:0]
        return self._own_lists[camera]

    def _list_span(self, froxels: tuple[int, int]) -> tuple[tuple[int, int], ...]:
        """The positions ``[lo, hi)`` of the froxels ``froxels`` in each froxel list (multi-ray, one-ray, one-ray
        synthetic, one-ray real; cached per range)."""
        if froxels not in self._list_spans:
            self._list_spans[froxels] = tuple(
                (int(np.searchsorted(ids, froxels[0])), int(np.searchsorted(ids, froxels[1]))) for ids, _ in self._froxel_lists)
        return self._list_spans[froxels]

    def _ray_span(self, froxels: tuple[int, int]) -> tuple[int, int]:
        """Rays ``[begin, end)`` of the froxels ``froxels`` (CSR offsets; cached per range)."""
        if froxels not in self._ray_spans:
            b, e = froxels
            offsets = self.field.offsets
            self._ray_spans[froxels] = (int(offsets[b : b + 1].numpy()[0]), int(offsets[e : e + 1].numpy()[0]))
        return self._ray_spans[froxels]

    def _draw_own_rays(self, view, ranges, height: int, width: int) -> bool:
        """Capture camera ``view.exact_camera``'s rays of ``ranges`` into the z-buffer first; True when they cover
        every pixel (own rays beat every splat, and the soft pass blends only over splats: nothing else can
        show)."""
        dev = self.device
        rays = self._camera_rays(view.exact_camera)
        for begin, end in ranges:
            if end > begin and rays.shape[0]:
                rb, re = self._ray_span((begin, end))
                wp.launch(splat_kernels.splat_own_rays, dim=rays.shape[0], inputs=[view, self._arrays, rays, rb, re],
                          outputs=[self._zbuffer], device=dev)
        self._count.zero_()
        n = height * width
        threads = tally_threads(n, dev)
        wp.launch(tally_kernels.count_priority_keys, dim=threads, inputs=[self._zbuffer_flat, threads],
                  outputs=[self._count], device=dev)
        return int(self._count.numpy()[0]) == n

    def _images(self, height: int, width: int):
        """New (ImageArrays, FlatImage) for a draw: a set of an earlier render that nobody holds any more (its
        arrays back at their reference counts when made), else a new one (kept, up to ``_POOL_SIZE``). Reusing
        spares the fresh pages a new image costs the operating system on every render."""
        shape = (height, width)
        for entry in self._pool:
            if entry[0] == shape and _reference_counts(entry[1]) == entry[3]:
                return entry[1], entry[2]
        entry = [shape, empty_images(shape, self.device), None, None]
        entry[2] = flat_images(entry[1])
        entry[3] = _reference_counts(entry[1])  # counted as above: no other name holds the set
        if len(self._pool) >= _POOL_SIZE:
            self._pool.pop(0)
        self._pool.append(entry)
        return entry[1], entry[2]

    def _camera_groups(self) -> tuple[wp.array, ...] | None:
        """The field's camera groups (:mod:`froxwarp.kernels.splat_groups`: per froxel, its groups' first rays and
        cameras, each froxel's camera mask), built once; None when a froxel holds a synthetic ray (the grouped kernel
        ranks real groups only) or the field has more than 128 cameras."""
        if self._groups is None:
            field, dev = self.field, self.device
            nf = field.num_froxels
            counts = wp.zeros(nf + 1, dtype=wp.int32, device=dev)
            synthetic = wp.zeros(1, dtype=wp.int32, device=dev)
            wp.launch(group_kernels.count_groups, dim=nf, inputs=[field.offsets, field.ray_camera],
                      outputs=[counts[1:], synthetic], device=dev)
            self._groups = False
            if int(synthetic.numpy()[0]) == 0 and len(field.cameras) <= group_kernels.MAX_CAMERAS:
                group_offsets = wp.zeros(nf + 1, dtype=wp.int32, device=dev)
                wp.utils.array_scan(counts[1:], group_offsets[1:], inclusive=True)
                n_groups = int(group_offsets[nf : nf + 1].numpy()[0])
                first = wp.empty(n_groups + 1, dtype=wp.int32, device=dev)
                first[n_groups : n_groups + 1].fill_(field.ray_camera.shape[0])  # the last group's end
                camera = wp.empty(max(1, n_groups), dtype=wp.int32, device=dev)
                masks = wp.empty(nf, dtype=group_kernels.vec2u64, device=dev)
                wp.launch(group_kernels.fill_groups, dim=nf, inputs=[field.offsets, field.ray_camera, group_offsets],
                          outputs=[first, camera, masks], device=dev)
                self._groups = (group_offsets, first, camera, masks)
        return self._groups or None

    def _rank_cameras(self, target_xy: tuple[float, float]) -> tuple[wp.array, wp.array]:
        """Per capture camera its place in the order by (squared distance to the array-plane point ``target_xy`` as
        the splat kernels compute it, camera id), and the cameras in that order: the grouped kernel's ranking."""
        if self._rank_key != target_xy:
            dev = self.device
            d = wp.empty(len(self.field.cameras), dtype=wp.float32, device=dev)
            wp.launch(group_kernels.camera_distances, dim=d.shape[0], inputs=[self._camera_xy, wp.vec2(*target_xy)],
                      outputs=[d], device=dev)
            order = np.lexsort((np.arange(d.shape[0]), d.numpy()))
            rank = np.empty(d.shape[0], np.int32)
            rank[order] = np.arange(d.shape[0], dtype=np.int32)
            self._camera_rank.assign(wp.array(rank, dtype=wp.int32, device=dev))
            self._camera_rank_order.assign(wp.array(order.astype(np.int32), dtype=wp.int32, device=dev))
            self._rank_key = target_xy
        return self._camera_rank, self._camera_rank_order

    # -- rendering --------------------------------------------------------------------------------
    def render(
        self,
        camera: Camera,
        *,
        time: float | None = None,
        hold: bool | str = "latest",
        mode: str = "rays",
        blend: int = 4,
        own_rays: bool = True,
        anchor: str = "centroid",
        soft_depth: float | None = 2.0,
        raster: RasterOptions | None = None,
        time_stages: bool = False,
    ) -> RenderResult:
        """Render ``camera``'s view of the field.

        Args:
            camera: any pinhole :class:`Camera` (pose, intrinsics and resolution free).
            time: recording frames (float) for light-field video; None = the field's first frame. See the
                module doc.
            hold: ``"latest"`` (default): the slice of ``time`` first, the held captures of the other camera
                groups only where it leaves holes; ``True``: sample-and-hold all of them alike; ``False``: only
                the slice of ``time``. Measured on the animated classroom (``benchmarks/results/subframing_cpu.md``):
                ``"latest"`` puts a moving object 3–5× closer to the truth at sub-frame times.
            mode: ``"rays"`` (quality), ``"froxels"`` (one view-dependent splat per froxel) or ``"points"`` (the
                fastest preview: each froxel one pixel, see the module doc; ``blend``, ``own_rays``, ``anchor`` and
                ``soft_depth`` do not apply to it).
            blend: K, how many capture cameras (with rays in a froxel) are blended, 1–4.
            own_rays: at a capture camera, its recorded rays take their own pixels (exact round trip).
            anchor: lateral position of synthetic (reduced) rays: ``"cell"`` centre or ``"centroid"``.
            soft_depth: tolerance of the soft depth test in depth slices of the field's raster (one slice =
                one pixel of disparity across the baseline, in inverse depth), both modes; None = hard z-buffer
                (one splat pass: faster, the paper's scheme, ~1 dB lower leave-one-out PSNR measured).

            raster: the target raster's options (:class:`~froxwarp.raster.RasterOptions`: hole filling,
                footprint margin, near plane, …; default ``RasterOptions()``).
            time_stages: record seconds per stage in ``RenderResult.timings``.
        """
        opts = raster or RasterOptions()
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
        if not 1 <= int(blend) <= 4:
            raise ValueError(f"blend must be 1..4 cameras, got {blend}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(map(repr, MODES))}, got {mode!r}")
        if anchor not in ("cell", "centroid"):
            raise ValueError(f"anchor must be 'cell' or 'centroid', got {anchor!r}")
        if soft_depth is not None and not (soft_depth >= 0.0):
            raise ValueError(f"soft_depth must be a relative tolerance >= 0, got {soft_depth}")
        if hold not in (True, False, "latest"):
            raise ValueError(f"hold must be True, False or 'latest', got {hold!r}")
        dev = self.device
        stages = StageTimer(dev, time_stages)
        window = self.time_window(time, hold)
        exact = _match_capture_camera(camera, self.field.cameras) if own_rays and mode != "points" else -1
        matched = exact if own_rays else _match_capture_camera(camera, self.field.cameras)
        options = dict(mode=mode, blend=int(blend), exact=exact, anchor=anchor, soft_depth=soft_depth, raster=opts)
        latest = self.time_window(time, False)
        if hold == "latest" and latest != window:
            fresh, ranges = self._draw(camera, latest, stages, **options)
            held, _ = self._draw(camera, window, stages, **options)
            images = empty_images((camera.height, camera.width), dev)
            wp.launch(image_kernels.composite_over, dim=(camera.height, camera.width), inputs=[fresh, held],
                      outputs=[images], device=dev)
            stages.mark("composite")
        else:
            images, ranges = self._draw(camera, window, stages, **options)
        images = opts.fill(images, stages, dev)
        info = {
            "froxels": sum(e - b for b, e in ranges), "froxel_range": ranges[0], "froxel_ranges": ranges,
            "time_window": window, "hold": hold, "capture_camera": matched,
            "own_rays": exact >= 0, "blend": int(blend), "soft_depth": soft_depth, "fill_holes": opts.fill_holes,
            "anchor": anchor, "mode": mode, "device": str(dev), "own_rays_cover": self.own_rays_cover,
        }
        return RenderResult.of(camera, images, stages, info)

    def _draw(self, camera: Camera, window: tuple[int, int], stages: StageTimer, *, mode: str, blend: int, exact: int,
              anchor: str, soft_depth: float | None, raster: RasterOptions):
        """Splat and resolve the froxels of ``window`` (and the window layer) into new, unfilled images;
        returns them with the froxel ranges drawn."""
        if mode == "points":
            return self._draw_points(camera, window, stages, raster)
        field, dev = self.field, self.device
        grid, cams = field.grid, field.cameras
        height, width = camera.height, camera.width
        soft = soft_depth is not None
        ranges = self.froxel_ranges(window)
        count = sum(e - b for b, e in ranges)
        stages.mark("select")

        self._buffers(height, width, count, soft)
        self._zbuffer.fill_(np.uint64(0xFFFFFFFFFFFFFFFF))
        stages.mark("clear")

        view = self._view
        m = self._projection(camera)
        view.m0, view.m1, view.m2 = (wp.vec4(*row) for row in m)
        view.affine = 1 if self.fast_paths and tuple(m[2]) == (0.0, 0.0, 1.0, 0.0) else 0
        inv_delta = 0.0 if not soft else float(soft_depth) * grid.depth_scale / (grid.fx_ref * grid.baseline)
        raster_key = (raster, camera.width, camera.height, inv_delta)
        if self._raster_key != raster_key:
            self._raster = raster.raster(camera, inv_delta=inv_delta, fixed_scale=_FIXED_SCALE)
            self._raster_key = raster_key
        view.raster = self._raster
        target_xy = (float(camera.position[0]), float(camera.position[1]))
        view.target_xy = wp.vec2(*target_xy)
        view.target_z = float(camera.position[2])
        view.exact_camera = exact
        view.blend = blend
        view.anchor = 0 if anchor == "cell" else 1
        view.mode = 1 if mode == "rays" else 0
        if self._ulr_key != (target_xy, blend):
            wp.launch(ulr_kernels.weights_at_point, dim=1,
                      inputs=[self._camera_xy, wp.vec2(*target_xy), blend, self._exact_eps],
                      outputs=[self._global_ulr, self._camera_weights], device=dev)
            self._ulr_key = (target_xy, blend)
            self._weighted = None
        camera_order = self._order_dummy
        if self._has_multi:  # only splat_froxels ranks the cameras without rays (synthetic candidates)
            order = np.argsort(np.linalg.norm(cams.positions - camera.position, axis=1), kind="stable")
            camera_order = wp.array(order.astype(np.int32), dtype=wp.int32, device=dev)
        buffers = splat_kernels.SplatBuffers()
        buffers.zbuffer, buffers.froxel_color = self._zbuffer, self._froxel_color
        buffers.accum = self._accum if soft else self._no_accum
        buffers.zbuffer_flat = self._zbuffer_flat
        buffers.accum_rows = self._accum_rows if soft else self._no_accum_rows
        covered = False
        if exact >= 0 and self.fast_paths and self._camera_rays(exact).shape[0] >= height * width:
            # enough of the target camera's own rays to cover it (a full field's original view): draw them first
            covered = self._draw_own_rays(view, ranges, height, width)
            view.exact_camera = -1  # drawn: the splat kernels skip them
            stages.mark("own")
        self.own_rays_cover = covered
        if soft and not covered:
            self._accum_dirty = True
        # one-ray froxels drawn as cell splats of weight 1 (froxel mode: all; ray mode: the synthetic ones) take the lean
        # kernels (list 1 or 2), the others the general one (list 1, or 3: ray mode's real ones); with no multi-ray
        # froxel drawn, froxel mode's keys carry ray ids too and its resolve reads ray colours (none stored per froxel)
        lean, general = ((1, None) if mode == "froxels" else (2, 3)) if self.fast_paths else (None, 1)
        ray_ids = mode == "rays" or (lean is not None and all(sp[0][1] == sp[0][0] for sp in map(self._list_span, ranges)))
        lists = [ids for _, ids in self._froxel_lists]
        # a target in the array plane: multi-ray froxels rank their camera groups (froxel mode without own rays, ray mode;
        # not where own rays cover the view: nothing else is drawn)
        grouped = None
        if (not covered and self.fast_paths and view.target_z == 0.0 and self._has_multi
                and (mode == "rays" or view.exact_camera < 0)):
            grouped = self._camera_groups()
        if grouped is not None:
            if mode == "rays" and self._weighted is None:
                weighted = np.flatnonzero(self._camera_weights.numpy() > 0.0).astype(np.int32)
                self._weighted = wp.array(weighted, dtype=wp.int32, device=dev)
            grouped = (*grouped, *self._rank_cameras(target_xy),
                       self._weighted if mode == "rays" else self._order_dummy)  # (froxel mode: not read)
        for pass_index in (0, 1) if soft else (0,):
            slot_base = 0
            for begin, end in () if covered else ranges:
                view.slot_base = slot_base
                slot_base += end - begin
                if end == begin:
                    continue
                spans = self._list_span((begin, end))
                (m_lo, m_hi) = spans[0]
                if m_hi > m_lo and grouped is not None:
                    wp.launch(self._splat_rays_grouped if mode == "rays" else self._splat_grouped, dim=m_hi - m_lo,
                              inputs=[view, self._arrays, self._ray_rgb, *grouped, lists[0], m_lo, begin, pass_index],
                              outputs=[buffers], device=dev)
                elif m_hi > m_lo:
                    wp.launch(self._splat_multi, dim=m_hi - m_lo,
                              inputs=[view, self._arrays, self._ray_rgb, camera_order, lists[0], m_lo, begin, pass_index],
                              outputs=[buffers], device=dev)
                if lean is not None and spans[lean][1] > spans[lean][0]:
                    # ray mode's list (2) holds only synthetic rays: for an affine view, kernels without the rest
                    special = int(lean == 2 and view.affine == 1)
                    kernel = self._one_ray[(pass_index, special, special)]
                    for first, threads, size in self._chunks(*spans[lean]):
                        wp.launch(kernel, dim=threads,
                                  inputs=[view, self._arrays, self._ray_rgb, lists[lean], first, size, begin,
                                          int(ray_ids)], outputs=[buffers], device=dev)
                if general is not None and spans[general][1] > spans[general][0]:
                    lo, hi = spans[general]
                    wp.launch(self._splat_single, dim=hi - lo,
                              inputs=[view, self._arrays, self._ray_rgb, lists[general], lo, begin, pass_index],
                              outputs=[buffers], device=dev)
            stages.mark("splat" if pass_index == 0 else "soft")

        images, flat = self._images(height, width)
        resolve_mode = 1 if ray_ids else 0
        wp.launch(self._resolve[int(soft)], dim=height * width,
                  inputs=[self._zbuffer_flat, self._accum_rows if soft else self._no_accum_rows, self._froxel_color,
                          self._ray_rgb, field.ray_depth, 1.0 / field.color_scale, resolve_mode],
                  outputs=[flat.color, flat.depth, flat.mask], device=dev)
        if soft:
            self._accum_dirty = False
        stages.mark("resolve")
        return images, ranges

    def _chunks(self, lo: int, hi: int) -> tuple[tuple[int, int, int], ...]:
        """The launches ``(first, threads, size)`` of a chunked kernel over the list entries ``[lo, hi)``: whole
        chunks of ``size`` entries per thread, then the rest in one thread (CUDA: one entry per thread)."""
        chunk = 1 if self.device.is_cuda else _ONE_RAY_CHUNK
        full = (hi - lo) // chunk
        return tuple(c for c in ((lo, full, chunk), (lo + full * chunk, 1, hi - lo - full * chunk)) if c[1] and c[2])

    def _projection(self, camera: Camera) -> np.ndarray:
        """(3, 4) float32: reference homogeneous ``(u_ref, v_ref, 1, w)`` → ``camera``'s homogeneous pixel
        (= :func:`homogeneous_projection` of the reference camera)."""
        a = np.hstack([self._ref_rotation, (self._c_ref - camera.position)[:, None]])
        return (camera.K @ camera.rotation.T @ a).astype(np.float32)

    def _point_colors(self) -> tuple[wp.array, float]:
        """Per froxel its point's colour and the factor to 0–1 (``mode="points"``): a field of one-ray froxels has
        ``offsets[f] = f``, so its ray colours as they are; else the mean colour of each froxel's rays (made once)."""
        if not self._has_multi and self.field.num_froxels:  # (the resolve reads a colour for every pixel: never none)
            return self._ray_rgb, 1.0 / self.field.color_scale
        if self._point_color is None:
            nf = self.field.num_froxels
            self._point_color = wp.empty(max(1, nf), dtype=wp.vec3, device=self.device)
            if nf:
                wp.launch(self._point_colors_kernel, dim=nf,
                          inputs=[self.field.offsets, self._ray_rgb, 1.0 / self.field.color_scale],
                          outputs=[self._point_color], device=self.device)
        return self._point_color, 1.0

    def _draw_points(self, camera: Camera, window: tuple[int, int], stages: StageTimer, raster: RasterOptions):
        """``mode="points"`` (:mod:`froxwarp.kernels.splat_points`): every froxel of ``window`` (and the window
        layer) to its nearest pixel under a hard z-buffer, then the resolve with its crack fill."""
        dev = self.device
        height, width = camera.height, camera.width
        ranges = self.froxel_ranges(window)
        stages.mark("select")
        self._buffers(height, width, 0, False)
        self._zbuffer.fill_(np.uint64(0xFFFFFFFFFFFFFFFF))
        stages.mark("clear")
        m0, m1, m2 = (wp.vec4(*row) for row in self._projection(camera))
        chunk = 1 if dev.is_cuda else _POINT_CHUNK
        kernel = point_kernels.ZBUFFER_POINTS[int(self.fast_paths and tuple(m2) == (0.0, 0.0, 1.0, 0.0))]
        inputs = [self.field.centroid_ref, m0, m1, m2, width, height, 1.0 / raster.near]
        for begin, end in ranges:  # whole chunks, then the rest in one thread
            full = (end - begin) // chunk
            for first, threads, size in ((begin, full, chunk), (begin + full * chunk, 1, end - begin - full * chunk)):
                if threads and size:
                    wp.launch(kernel, dim=threads, inputs=[*inputs, first, size], outputs=[self._zbuffer_flat],
                              device=dev)
        stages.mark("splat")
        images, flat = self._images(height, width)
        colors, scale_inv = self._point_colors()
        resolve, fill = self._resolve_points[colors is self._ray_rgb]
        row = 1 if dev.is_cuda else width  # pixels per thread
        outputs = [flat.color, flat.depth, flat.mask]
        wp.launch(resolve, dim=height * width // row, inputs=[self._zbuffer_flat, colors, scale_inv, row],
                  outputs=outputs, device=dev)
        wp.launch(fill, dim=height * width // row,
                  inputs=[self._zbuffer_flat, colors, scale_inv, width, height, row, int(self.point_fill)],
                  outputs=outputs, device=dev)
        stages.mark("resolve")
        return images, ranges


def render(field: FroxelField, camera: Camera, *, time: float | None = None, **options) -> RenderResult:
    """Render one view of ``field`` from ``camera`` (any pinhole); options as :meth:`Renderer.render`."""
    return Renderer(field).render(camera, time=time, **options)


def capture_time(field: FroxelField, camera: int, frame: int) -> float:
    """A time (recording frames) whose slice is the one camera ``camera`` captured in recording frame ``frame``."""
    n = field.grid.time_subdivisions
    sub = int(np.floor(field.cameras.trigger_offsets[camera] * n + 1e-6))
    return (frame * n + sub + 0.5) / n


def render_views(
    field: FroxelField, *, frame: int | None = None, cameras=None, renderer: Renderer | None = None, **options
) -> list[RenderResult]:
    """Render the field's original views (capture cameras ``cameras``, default all) at recording frame ``frame``
    (default: the field's first frame).

    Each camera is rendered at its own capture time of that frame (sub-framed arrays: its trigger slice,
    with the other groups held). Options as :meth:`Renderer.render`.
    """
    renderer = renderer or Renderer(field)
    first = field.first_frame
    frame = first if frame is None else int(frame)
    if not first <= frame < first + field.num_frames:
        raise IndexError(f"frame {frame} out of range (field holds frames {first}..{first + field.num_frames - 1})")
    ids = range(len(field.cameras)) if cameras is None else cameras
    return [
        renderer.render(field.cameras[k], time=capture_time(field, k, frame), **options) for k in ids
    ]


def to_lightfield(field: FroxelField, *, frames=None, **options) -> LightField:
    """Back-transform to the two-plane parameterisation P(s, t, u, v): all original views, all frames (or the
    recording frames ``frames``).

    Colour comes back in the field's colour dtype (uint8 rounded from the 0–1 render) and encoding; depth is the
    rendered planar depth, NaN where a pixel was not covered (marks it as an invalid ray). For a full
    field every valid ray returns to its own pixel with its own colour and depth (lossless).
    """
    renderer = Renderer(field)
    frames = range(field.first_frame, field.first_frame + field.num_frames) if frames is None else list(frames)
    dtype = {wp.uint8: np.uint8, wp.float16: np.float16}.get(field.ray_color.dtype, np.float32)
    cams = field.cameras
    color = np.zeros((len(frames), len(cams), cams.height, cams.width, 3), dtype=dtype)
    depth = np.full((len(frames), len(cams), cams.height, cams.width), np.nan, dtype=np.float32)
    for a, frame in enumerate(frames):
        for k, res in enumerate(render_views(field, frame=frame, renderer=renderer, **options)):
            covered = res.mask != HOLE
            if dtype == np.uint8:
                color[a, k] = res.color_uint8()
            else:
                color[a, k] = np.maximum(res.color, 0).astype(dtype)
            color[a, k][~covered] = 0
            depth[a, k][covered] = res.depth[covered]
    return LightField(cams, color, depth, color_encoding=field.color_encoding, frame_rate=field.frame_rate,
                      first_frame=frames[0] if len(frames) else 0, name="two-plane from froxels")
