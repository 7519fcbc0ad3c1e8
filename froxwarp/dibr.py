"""The baseline: depth-image-based rendering (DIBR) by forward-warping captured views.

What a user without froxels would reach for: take the capture views nearest to the target, warp every
pixel with its depth into the target (splatting its projected footprint, at least one pixel, plus the
same crack-filling margin ring as the froxel renderer) through a packed (depth | source pixel)
``atomic_min`` z-buffer, and blend the views' colours on the front surface. Same output structure as
:func:`froxwarp.rendering.render` (colour, depth, coverage mask), all in Warp kernels
(:mod:`froxwarp.kernels.dibr`) on CPU or CUDA.

Defaults are chosen to make the baseline strong and comparable: 4 views with unstructured-lumigraph
weights of the camera-centre distances (the 5th nearest sets the threshold; a target at a capture camera
uses that view alone), the same front-surface band as the froxel renderer's soft depth test (2 pixels of
disparity across the array baseline; a relative band ``depth_tolerance`` is available too) and the same
tent reconstruction filter (linear interpolation between neighbouring samples). With ``blend=False`` the
front pixel's colour is taken as it is.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._device import StageTimer, resolve_device, warp_color_dtype
from .cameras import Camera
from .kernels import dibr as dibr_kernels
from .lightfield import LightField
from .raster import RasterOptions, empty_images, flat_images
from .rendering import RenderResult, homogeneous_projection, ulr_weights

__all__ = ["DibrRenderer", "dibr", "view_weights"]

_FIXED_SCALE = float(1 << 20)


def view_weights(distances: np.ndarray, k: int, *, eps: float = 1e-9, device=None) -> tuple[np.ndarray, np.ndarray]:
    """(indices, weights) of the views to warp: the ``k`` nearest by ``distances`` (metres) with the
    splatting kernels' unstructured-lumigraph weights (:func:`froxwarp.rendering.ulr_weights`: ties, and a
    view within ``eps`` taking the target alone, as the renderer treats them), nearest first."""
    _, w = ulr_weights(distances, k, eps=eps, device=device)
    order = np.argsort(np.asarray(distances, np.float64), kind="stable")
    sel = order[w[order] > 0]
    return sel, w[sel].astype(np.float64) / float(w[sel].sum())


class DibrRenderer:
    """Forward-warps views of one light field; uploads each (frame, camera) view once and keeps it."""

    def __init__(self, lightfield: LightField, *, device=None):
        if not isinstance(lightfield, LightField):
            raise TypeError(f"DibrRenderer needs a LightField, got {type(lightfield).__name__}")
        lightfield.require_depth("DIBR")  # NoDepthError: views are warped with their depth
        self.lightfield = lightfield
        self.device = resolve_device(device)
        self._color_dtype = warp_color_dtype(lightfield.color.dtype)
        self._views: dict[tuple[int, tuple[int, ...]], tuple[wp.array, wp.array]] = {}

    def _stack(self, frame: int, ids: tuple[int, ...]):
        key = (frame, ids)
        if key not in self._views:
            lf = self.lightfield
            color = np.ascontiguousarray(lf.color[frame, list(ids)])
            depth = np.ascontiguousarray(lf.depth[frame, list(ids)])
            self._views[key] = (
                wp.array(color, dtype=self._color_dtype, device=self.device),
                wp.array(depth, dtype=wp.float32, device=self.device),
            )
        return self._views[key]

    def render(
        self,
        camera: Camera,
        *,
        frame: int = 0,
        views: int = 4,
        exclude=(),
        blend: bool = True,
        depth_tolerance: float = 0.0,
        disparity_tolerance: float = 2.0,
        raster: RasterOptions | None = None,
        time_stages: bool = False,
    ) -> RenderResult:
        """Render ``camera`` from the ``views`` nearest capture views (not in ``exclude``) of ``frame``.

        Args:
            views: number of source views, 1–N (the baseline's usual setting: 1–4).
            exclude: capture cameras not to use (leave-one-out: the target's own camera).
            blend: blend the views on the front surface; else take the nearest surface only.
            depth_tolerance: relative depth band of the blend (0.02: 2 % behind the front surface).
            disparity_tolerance: additional band in pixels of disparity across the array baseline
                (inverse depth ``disparity_tolerance / (f · B)``), the froxel raster's depth unit.
            raster: the target raster's options (:class:`~froxwarp.raster.RasterOptions`), as for the renderer.
            time_stages: record seconds per stage in ``RenderResult.timings``.
        """
        opts = raster or RasterOptions()
        lf, dev = self.lightfield, self.device
        cams = lf.cameras
        if not 0 <= frame < lf.num_frames:
            raise IndexError(f"frame {frame} out of range (light field has {lf.num_frames})")
        excluded = {int(e) for e in exclude}
        candidates = np.array([k for k in range(len(cams)) if k not in excluded], dtype=np.int64)
        if candidates.size == 0:
            raise ValueError("DIBR needs at least one source view")
        if not 1 <= views:
            raise ValueError(f"views must be >= 1, got {views}")
        dist = np.linalg.norm(cams.positions[candidates] - camera.position, axis=1)
        sel, weights = view_weights(dist, int(views), eps=1e-9 * max(1.0, cams.baseline), device=dev)
        ids = tuple(int(candidates[i]) for i in sel)
        stages = StageTimer(dev, time_stages)

        color_src, depth_src = self._stack(frame, ids)
        sources = []
        for k, wgt in zip(ids, weights):
            cam = cams[k]
            m = homogeneous_projection(cam.K, cam.rotation, cam.position, camera).astype(np.float32)
            s = dibr_kernels.DibrSource()
            s.m0, s.m1, s.m2 = (wp.vec4(*row) for row in m)
            s.weight = float(wgt)
            sources.append(s)
        src = wp.array(sources, dtype=dibr_kernels.DibrSource, device=dev)
        inv_delta = float(disparity_tolerance) / (float(cams.fx.mean()) * max(cams.baseline, 1e-12))
        raster = opts.raster(camera, inv_factor=1.0 / (1.0 + float(depth_tolerance)), inv_delta=inv_delta,
                             fixed_scale=_FIXED_SCALE)
        stages.mark("select")

        h, w = camera.height, camera.width
        zbuffer = wp.full((h, w), value=np.uint64(0xFFFFFFFFFFFFFFFF), dtype=wp.uint64, device=dev)
        accum = wp.zeros((h, w, 4) if blend else (1, 1, 4), dtype=wp.int64, device=dev)
        stages.mark("clear")
        dims = (len(ids), lf.height, lf.width)
        wp.launch(dibr_kernels.warp_views, dim=dims, inputs=[src, raster, depth_src], outputs=[zbuffer], device=dev)
        stages.mark("warp")
        scale_inv = 1.0 / lf.color_scale
        if blend:
            wp.launch(dibr_kernels.blend_views, dim=dims,
                      inputs=[src, raster, depth_src, color_src, scale_inv, zbuffer], outputs=[accum], device=dev)
            stages.mark("blend")
        images = empty_images((h, w), dev)
        wp.launch(dibr_kernels.resolve_views, dim=h * w,
                  inputs=[zbuffer.flatten(), accum.reshape((accum.shape[0] * accum.shape[1], 4)), 1 if blend else 0, color_src, scale_inv],
                  outputs=[flat_images(images)], device=dev)
        stages.mark("resolve")
        images = opts.fill(images, stages, dev)
        info = {"views": ids, "weights": weights.tolist(), "blend": blend, "depth_tolerance": depth_tolerance,
                "fill_holes": opts.fill_holes, "device": str(dev)}
        return RenderResult.of(camera, images, stages, info)


def dibr(lightfield: LightField, camera: Camera, *, device=None, **options) -> RenderResult:
    """Render ``camera`` by forward-warping the nearest captured views; options as
    :meth:`DibrRenderer.render` (``views``, ``exclude``, ``blend``, ``frame``, ...)."""
    return DibrRenderer(lightfield, device=device).render(camera, **options)
