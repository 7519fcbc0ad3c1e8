"""The target raster shared by the froxel renderer and the DIBR baseline: its options, image arrays, holes.

:class:`RasterOptions` are the keyword options of :meth:`froxwarp.rendering.Renderer.render` and
:meth:`froxwarp.dibr.DibrRenderer.render` that describe the target image rather than the method
(footprint margin, hole filling, near plane, stage timing); both renderers resolve into the same
:class:`froxwarp.kernels.image.ImageArrays` (colour 0–1, planar depth in metres, coverage mask).
"""

from __future__ import annotations

import dataclasses
import warp as wp

from ._device import StageTimer
from .cameras import Camera
from .kernels import image as image_kernels
from .kernels import project as project_kernels

__all__ = ["RasterOptions", "empty_images", "fill_holes", "flat_images"]


@dataclasses.dataclass(frozen=True)
class RasterOptions:
    """Options of the target raster, shared by :meth:`froxwarp.rendering.Renderer.render` and the DIBR
    baseline (:meth:`froxwarp.dibr.DibrRenderer.render`): ``render(..., raster=RasterOptions(fill_holes=True))``.

    Attributes:
        fill_holes: fill disocclusions (mask 2) from the farthest surrounding surface.
        hole_radius, hole_depth_tolerance: search radius in pixels and relative depth band of the fill.
        footprint_margin: pixels added to every splat's half-size (0: exactly the projected cell).
        filter_scale: support of the soft blend's tent in footprint half-sizes (2: linear interpolation).
        max_splat_radius: cap on a splat's half-size in pixels (froxels very close to the target).
        near: near plane in metres; froxels closer to the target are skipped.
    """

    fill_holes: bool = False
    hole_radius: int = 16
    hole_depth_tolerance: float = 0.05
    footprint_margin: float = 0.5
    filter_scale: float = 2.0
    max_splat_radius: float = 32.0
    near: float = 1e-3

    def __post_init__(self):
        if not self.near > 0.0:
            raise ValueError(f"near must be > 0 metres, got {self.near}")

    def raster(self, camera: Camera, *, inv_delta: float, fixed_scale: float, inv_factor: float = 1.0):
        """The kernels' :class:`froxwarp.kernels.project.Raster` for ``camera`` with these options and the
        soft blend's band (``inv_factor``, ``inv_delta``) and fixed-point scale."""
        raster = project_kernels.Raster()
        raster.width, raster.height = camera.width, camera.height
        raster.min_radius = 0.5
        raster.margin = float(self.footprint_margin)
        raster.max_radius = float(self.max_splat_radius)
        raster.max_inv_depth = 1.0 / float(self.near)
        raster.filter_scale = float(self.filter_scale)
        raster.inv_factor = float(inv_factor)
        raster.inv_delta = float(inv_delta)
        raster.fixed_scale = float(fixed_scale)
        return raster

    def fill(self, images, stages: StageTimer, device):
        """The resolved view (:class:`froxwarp.kernels.image.ImageArrays`), hole-filled when ``fill_holes``
        (stage ``holes``)."""
        if not self.fill_holes:
            return images
        images = fill_holes(images, self.hole_radius, self.hole_depth_tolerance, device)
        stages.mark("holes")
        return images


def empty_images(shape: tuple[int, int], device):
    """A rendered view's uninitialised arrays (:class:`froxwarp.kernels.image.ImageArrays`)."""
    images = image_kernels.ImageArrays()
    images.color = wp.empty(shape, dtype=wp.vec3, device=device)
    images.depth = wp.empty(shape, dtype=wp.float32, device=device)
    images.mask = wp.empty(shape, dtype=wp.uint8, device=device)
    return images


def flat_images(images):
    """Flat views (pixel ``y · W + x``) of a view's arrays (:class:`froxwarp.kernels.image.FlatImage`), for the
    per-pixel resolve kernels."""
    flat = image_kernels.FlatImage()
    flat.color, flat.depth, flat.mask = images.color.flatten(), images.depth.flatten(), images.mask.flatten()
    return flat


def fill_holes(images, radius: int, tolerance: float, device):
    """Disocclusions (mask 2) filled from the farthest surrounding surface within ``radius`` pixels and a
    relative depth band ``tolerance`` (:func:`froxwarp.kernels.image.fill_holes`), as new arrays."""
    shape = images.mask.shape
    out = empty_images(shape, device)
    wp.launch(image_kernels.fill_holes, dim=shape, inputs=[images, int(radius), float(tolerance)], outputs=[out],
              device=device)
    return out
