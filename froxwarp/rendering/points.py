"""``mode="points"``, the fastest preview (:mod:`froxwarp.kernels.splat_points`): every froxel of the drawn ranges to
its nearest target pixel under a hard z-buffer, then the branch-free resolve and its 3 × 3 crack fill."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..field import FroxelField
from .buffers import RenderBuffers
from .paths import POINT_CHUNK, SplatKernels, chunk_launches

__all__ = ["PointsMode"]


class PointsMode:
    """Points of one field: their colours (made once) and the draw."""

    def __init__(self, field: FroxelField, ray_rgb: wp.array, kernels: SplatKernels, has_multi: bool):
        self.field = field
        self.ray_rgb = ray_rgb
        self.kernels = kernels
        self.has_multi = has_multi
        self._point_color: wp.array | None = None  # per froxel, the mean colour of its rays (lazy)

    def colors(self) -> tuple[wp.array, float]:
        """Per froxel its point's colour and the factor to 0–1: a field of one-ray froxels has ``offsets[f] = f``, so
        its ray colours as they are; else the mean colour of each froxel's rays (made once)."""
        field = self.field
        if not self.has_multi and field.num_froxels:  # (the resolve reads a colour for every pixel: never none)
            return self.ray_rgb, 1.0 / field.color_scale
        if self._point_color is None:
            nf = field.num_froxels
            self._point_color = wp.empty(max(1, nf), dtype=wp.vec3, device=field.device)
            if nf:
                wp.launch(self.kernels.point_colors, dim=nf, inputs=[field.offsets, self.ray_rgb, 1.0 / field.color_scale],
                          outputs=[self._point_color], device=field.device)
        return self._point_color, 1.0

    def draw(self, buffers: RenderBuffers, ranges, projection: np.ndarray, width: int, height: int, near: float, *,
             affine: bool, fill: bool, stages):
        """Splat the froxels of ``ranges`` (projection: the target's 3 × 4 matrix; ``affine``: take the affine kernel)
        into the cleared z-buffer and resolve it into a new image set; returns it."""
        dev = self.field.device
        m0, m1, m2 = (wp.vec4(*row) for row in projection)
        kernel = self.kernels.points_zbuffer[int(affine)]
        inputs = [self.field.centroid_ref, m0, m1, m2, width, height, 1.0 / near]
        chunk = 1 if dev.is_cuda else POINT_CHUNK
        for begin, end in ranges:
            for first, threads, size in chunk_launches(begin, end, chunk):
                wp.launch(kernel, dim=threads, inputs=[*inputs, first, size], outputs=[buffers.zbuffer_flat], device=dev)
        stages.mark("splat")
        images, flat = buffers.images(height, width)
        colors, scale_inv = self.colors()
        resolve, fill_kernel = self.kernels.points_resolve[colors is self.ray_rgb]
        row = 1 if dev.is_cuda else width  # pixels per thread
        outputs = [flat.color, flat.depth, flat.mask]
        wp.launch(resolve, dim=height * width // row, inputs=[buffers.zbuffer_flat, colors, scale_inv, row],
                  outputs=outputs, device=dev)
        wp.launch(fill_kernel, dim=height * width // row,
                  inputs=[buffers.zbuffer_flat, colors, scale_inv, width, height, row, int(fill)], outputs=outputs,
                  device=dev)
        stages.mark("resolve")
        return images
