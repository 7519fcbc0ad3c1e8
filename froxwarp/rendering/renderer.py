"""The renderer: one field's constants and scratch, the target's view, the splat passes its path table names
(:mod:`froxwarp.rendering.paths`) and the resolve."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .._device import StageTimer
from .._launch import tally_threads
from ..cameras import Camera
from ..field import FroxelField
from ..kernels import image as image_kernels
from ..kernels import keys as key_kernels
from ..kernels import splat as splat_kernels
from ..kernels import tally as tally_kernels
from ..kernels import ulr as ulr_kernels
from ..raster import RasterOptions, empty_images
from .buffers import FIXED_SCALE, RenderBuffers
from .paths import FALLBACK_WEIGHT, FROXEL_LISTS, ONE_RAY_CHUNK, SplatKernels, chunk_launches, keys_are_rays, splat_paths
from .points import PointsMode
from .result import EYE3, MODES, RenderResult, color_rows, match_capture_camera
from .tables import FieldTables

__all__ = ["Renderer"]

_MULTI = FROXEL_LISTS.index("multi-ray")


class Renderer:
    """Renders views of one field; keeps per-field constants and scratch buffers between calls.

    Use :func:`~froxwarp.rendering.render` for a single view; keep a ``Renderer`` to render many (benchmarks,
    video). Renders run on ``field.device``.
    """

    #: The shortcuts that give the same images with less work (tests compare both ways, bit for bit; the rows of
    #: :data:`~froxwarp.rendering.paths.SPLAT_PATHS` marked ``fast``): the affine projection of targets in the array
    #: plane facing +z; own rays drawn first (splats skipped where they cover the view); the lean kernels of one-ray
    #: froxels drawn as cell splats of weight 1 (kernels/splat_fast.py: froxel mode, and ray mode's synthetic ones),
    #: with ray ids as splat ids where no multi-ray froxel is drawn; for targets in the array plane, multi-ray froxels
    #: ranking their camera groups (kernels/splat_groups.py).
    fast_paths = True
    #: ``mode="points"``: an empty pixel takes the front-most of its set 3 × 3 neighbours (off: the bare one-pixel
    #: splat, for measurements).
    point_fill = True

    def __init__(self, field: FroxelField):
        if not isinstance(field, FroxelField):
            raise TypeError(f"Renderer needs a FroxelField, got {type(field).__name__}")
        self.field = field
        self.device = dev = field.device
        grid, cams = field.grid, field.cameras
        coef_u, coef_v = grid.camera_coefficients(cams)
        self._coef_u = wp.array(coef_u.astype(np.float32), dtype=wp.vec3, device=dev)
        self._coef_v = wp.array(coef_v.astype(np.float32), dtype=wp.vec3, device=dev)
        self._camera_xy = wp.array(cams.positions[:, :2].astype(np.float32), dtype=wp.vec2, device=dev)
        arrays = splat_kernels.FieldArrays()
        arrays.keys, arrays.offsets, arrays.centroid_ref = field.keys, field.offsets, field.centroid_ref
        arrays.ray_depth, arrays.ray_camera, arrays.ray_pixel = field.ray_depth, field.ray_camera, field.ray_pixel
        arrays.coef_u, arrays.coef_v, arrays.camera_xy = self._coef_u, self._coef_v, self._camera_xy
        self._arrays = arrays
        self._ranges: dict[tuple[int, int], tuple[int, int]] = {}
        self._window_layer = self._find_window_layer()
        self.buffers = RenderBuffers(dev)
        self.tables = FieldTables(field, self._camera_xy)
        self._global_ulr = wp.empty(1, dtype=wp.vec3, device=dev)  # per render: the target's ULR threshold
        self._camera_weights = wp.empty(len(cams), dtype=wp.float32, device=dev)
        self._ulr_key: tuple | None = None  # (target x, y, blend) of the ULR weights in _global_ulr
        self._weighted: wp.array | None = None  # the cameras of non-zero ULR weight for the target (ray mode, grouped)
        self._count = wp.zeros(1, dtype=wp.int64, device=dev)
        self.own_rays_cover = False  # the last draw's own rays covered every pixel (no splats drawn)
        self.drawn_paths: list[str] = []  # the last render's paths (own rays, table rows, resolve), in order
        # per-field constants of the projection and the splat view (set once; the per-render fields in _view)
        self._k_ref = np.array([[grid.fx_ref, 0, grid.cx_ref], [0, grid.fy_ref, grid.cy_ref], [0, 0, 1]], np.float64)
        self._c_ref = np.array([grid.x_ref, grid.y_ref, 0.0])
        self._ref_rotation = EYE3 @ np.linalg.inv(self._k_ref)  # homogeneous_projection's source part, once
        self._order_dummy = wp.zeros(len(cams), dtype=wp.int32, device=dev)
        view = splat_kernels.SplatView()
        view.ref_ax = wp.vec3(1.0 / grid.fx_ref, -grid.cx_ref / grid.fx_ref, grid.x_ref)
        view.ref_ay = wp.vec3(1.0 / grid.fy_ref, -grid.cy_ref / grid.fy_ref, grid.y_ref)
        view.half_cell = 0.5 * grid.lateral_scale
        view.lateral_scale = grid.lateral_scale
        view.exact_eps = self._exact_eps = 1e-6 * max(grid.baseline, 1e-3)
        view.color_scale_inv = 1.0 / field.color_scale
        view.fallback_weight = FALLBACK_WEIGHT
        view.global_ulr = self._global_ulr
        self._view = view
        self._ray_rgb = color_rows(field.ray_color)
        self.kernels = SplatKernels(self._ray_rgb.dtype)
        self.points = PointsMode(field, self._ray_rgb, self.kernels, self.tables.has_multi)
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
        self.drawn_paths = []
        window = self.time_window(time, hold)
        exact = match_capture_camera(camera, self.field.cameras) if own_rays and mode != "points" else -1
        matched = exact if own_rays else match_capture_camera(camera, self.field.cameras)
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
            "paths": tuple(dict.fromkeys(self.drawn_paths)),
        }
        return RenderResult.of(camera, images, stages, info)

    def _draw(self, camera: Camera, window: tuple[int, int], stages: StageTimer, *, mode: str, blend: int, exact: int,
              anchor: str, soft_depth: float | None, raster: RasterOptions):
        """Splat and resolve the froxels of ``window`` (and the window layer) into new, unfilled images; returns them
        with the froxel ranges drawn."""
        field, dev, buffers, tables = self.field, self.device, self.buffers, self.tables
        height, width = camera.height, camera.width
        soft = soft_depth is not None and mode != "points"
        ranges = self.froxel_ranges(window)
        stages.mark("select")
        buffers.prepare(height, width, 0 if mode == "points" else sum(e - b for b, e in ranges), soft)
        buffers.clear()
        stages.mark("clear")
        m = self._projection(camera)
        affine = self.fast_paths and tuple(m[2]) == (0.0, 0.0, 1.0, 0.0)
        if mode == "points":
            self.drawn_paths.append("points affine" if affine else "points")
            images = self.points.draw(buffers, ranges, m, width, height, raster.near, affine=affine,
                                      fill=self.point_fill, stages=stages)
            return images, ranges
        view = self._target_view(camera, m, affine, soft_depth, raster, blend=blend, anchor=anchor, mode=mode,
                                 exact=exact)
        splat_buffers = buffers.splat_buffers(soft)
        covered = False
        if exact >= 0 and self.fast_paths and tables.camera_rays(exact).shape[0] >= height * width:
            # enough of the target camera's own rays to cover it (a full field's original view): draw them first
            covered = self._draw_own_rays(view, ranges, height, width)
            view.exact_camera = -1  # drawn: the splat kernels skip them
            self.drawn_paths.append("own rays")
            stages.mark("own")
        self.own_rays_cover = covered
        if soft and not covered:
            buffers.accum_dirty = True
        # the path table's row for each froxel list (kernels/: one family, the fast rows bit for bit the plain ones)
        grouped = None
        if (not covered and self.fast_paths and view.target_z == 0.0 and tables.has_multi
                and (mode == "rays" or view.exact_camera < 0)):
            grouped = tables.camera_groups()
        conditions = frozenset((("fast",) if self.fast_paths else ("plain",)) + (("grouped",) if grouped else ())
                               + (("affine",) if view.affine == 1 else ()))
        paths = splat_paths(mode, conditions)
        spans = [tables.list_span(r) for r in ranges]
        ray_ids = keys_are_rays(mode, paths, any(s[_MULTI][1] > s[_MULTI][0] for s in spans))
        extra = {"": [], "camera order": [self._camera_order(camera)] if paths[_MULTI].inputs == "camera order" else []}
        if grouped is not None:
            if mode == "rays" and self._weighted is None:
                weighted = np.flatnonzero(self._camera_weights.numpy() > 0.0).astype(np.int32)
                self._weighted = wp.array(weighted, dtype=wp.int32, device=dev)
            extra["groups"] = [*grouped, *tables.rank_cameras((float(camera.position[0]), float(camera.position[1]))),
                               self._weighted if mode == "rays" else self._order_dummy]  # (froxel mode: not read)
        chunk = 1 if dev.is_cuda else ONE_RAY_CHUNK
        for pass_index in (0, 1) if soft else (0,):
            slot_base = 0
            for (begin, end), span in zip(() if covered else ranges, spans):
                view.slot_base = slot_base
                slot_base += end - begin
                for path, (lo, hi), (_, ids) in zip(paths, span, tables.froxel_lists):
                    if path is None or hi <= lo:
                        continue
                    kernel = self.kernels.splat(path, pass_index)
                    self.drawn_paths.append(f"{path.froxels}: {path.kernel}")
                    head = [view, self._arrays, self._ray_rgb, *extra[path.inputs], ids]
                    if path.chunked:
                        for first, threads, size in chunk_launches(lo, hi, chunk):
                            wp.launch(kernel, dim=threads, inputs=[*head, first, size, begin, int(ray_ids)],
                                      outputs=[splat_buffers], device=dev)
                    else:
                        wp.launch(kernel, dim=hi - lo, inputs=[*head, lo, begin, pass_index], outputs=[splat_buffers],
                                  device=dev)
            stages.mark("splat" if pass_index == 0 else "soft")

        images, flat = buffers.images(height, width)
        self.drawn_paths.append("resolve soft" if soft else "resolve")
        wp.launch(self.kernels.resolve[int(soft)], dim=height * width,
                  inputs=[buffers.zbuffer_flat, buffers.accum_rows if soft else buffers.no_accum_rows,
                          buffers.froxel_color, self._ray_rgb, field.ray_depth, 1.0 / field.color_scale, int(ray_ids)],
                  outputs=[flat.color, flat.depth, flat.mask], device=dev)
        if soft:
            buffers.accum_dirty = False
        stages.mark("resolve")
        return images, ranges

    def _target_view(self, camera: Camera, m: np.ndarray, affine: bool, soft_depth: float | None,
                     raster: RasterOptions, *, blend: int, anchor: str, mode: str, exact: int):
        """The splat kernels' view of ``camera`` (projection ``m``), with its raster and ULR weights."""
        grid = self.field.grid
        view = self._view
        view.m0, view.m1, view.m2 = (wp.vec4(*row) for row in m)
        view.affine = 1 if affine else 0
        inv_delta = 0.0 if soft_depth is None else float(soft_depth) * grid.depth_scale / (grid.fx_ref * grid.baseline)
        raster_key = (raster, camera.width, camera.height, inv_delta)
        if self._raster_key != raster_key:
            self._raster = raster.raster(camera, inv_delta=inv_delta, fixed_scale=FIXED_SCALE)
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
                      outputs=[self._global_ulr, self._camera_weights], device=self.device)
            self._ulr_key = (target_xy, blend)
            self._weighted = None
        return view

    def _camera_order(self, camera: Camera) -> wp.array:
        """The capture cameras nearest to ``camera`` first (the general kernel ranks synthetic candidates by it; a
        field without multi-ray froxels does not read it)."""
        if not self.tables.has_multi:
            return self._order_dummy
        order = np.argsort(np.linalg.norm(self.field.cameras.positions - camera.position, axis=1), kind="stable")
        return wp.array(order.astype(np.int32), dtype=wp.int32, device=self.device)

    def _draw_own_rays(self, view, ranges, height: int, width: int) -> bool:
        """Capture camera ``view.exact_camera``'s rays of ``ranges`` into the z-buffer first; True when they cover
        every pixel (own rays beat every splat, and the soft pass blends only over splats: nothing else can
        show)."""
        dev = self.device
        rays = self.tables.camera_rays(view.exact_camera)
        for begin, end in ranges:
            if end > begin and rays.shape[0]:
                rb, re = self.tables.ray_span((begin, end))
                wp.launch(splat_kernels.splat_own_rays, dim=rays.shape[0], inputs=[view, self._arrays, rays, rb, re],
                          outputs=[self.buffers.zbuffer], device=dev)
        self._count.zero_()
        n = height * width
        threads = tally_threads(n, dev)
        wp.launch(tally_kernels.count_priority_keys, dim=threads, inputs=[self.buffers.zbuffer_flat, threads],
                  outputs=[self._count], device=dev)
        return int(self._count.numpy()[0]) == n

    def _projection(self, camera: Camera) -> np.ndarray:
        """(3, 4) float32: reference homogeneous ``(u_ref, v_ref, 1, w)`` → ``camera``'s homogeneous pixel
        (= :func:`homogeneous_projection` of the reference camera)."""
        a = np.hstack([self._ref_rotation, (self._c_ref - camera.position)[:, None]])
        return (camera.K @ camera.rotation.T @ a).astype(np.float32)
