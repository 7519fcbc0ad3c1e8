"""A renderer's scratch, kept between renders: the packed z-buffer (and its flat view), the soft pass's int64 sums
(left zeroed by the resolve that reads them), the colour each froxel drew, and a pool of output image sets."""

from __future__ import annotations

import sys

import numpy as np
import warp as wp

from ..kernels.project import vec4l
from ..kernels.splat import SplatBuffers
from ..raster import empty_images, flat_images

__all__ = ["FIXED_SCALE", "POOL_SIZE", "RenderBuffers", "reference_counts"]

#: Soft-blend fixed point: weights ≤ 1 → 2^30 steps (colours up to ~10^6).
FIXED_SCALE = float(1 << 30)
#: Output image sets (and own-ray lists) a Renderer keeps for reuse.
POOL_SIZE = 3


def reference_counts(images) -> tuple[int, ...]:
    """Reference counts of an image set and its arrays (a caller holding the set, a result, or a view of one, adds
    to them)."""
    return tuple(sys.getrefcount(a) for a in (images, images.color, images.depth, images.mask))


class RenderBuffers:
    """The scratch of one renderer on ``device`` (sized by the first render of each target size)."""

    def __init__(self, device):
        self.device = device
        self.zbuffer: wp.array | None = None
        self.zbuffer_flat: wp.array | None = None
        self.accum: wp.array | None = None
        self.accum_rows: wp.array | None = None
        self.froxel_color: wp.array | None = None
        self.no_accum = wp.empty((1, 1, 4), dtype=wp.int64, device=device)
        self.no_accum_rows = wp.empty(1, dtype=vec4l, device=device)
        self.accum_dirty = False  # the soft pass ran but its resolve (which clears the sums it reads) did not
        self.pool: list[list] = []  # [shape, ImageArrays, FlatImage, baseline reference counts]

    def prepare(self, height: int, width: int, count: int, soft: bool):
        """Buffers for a render of height × width pixels drawing ``count`` froxels (the soft sums with ``soft``)."""
        dev = self.device
        if self.zbuffer is None or self.zbuffer.shape != (height, width):
            self.zbuffer = wp.empty((height, width), dtype=wp.uint64, device=dev)
            self.zbuffer_flat = self.zbuffer.flatten()
            self.accum = self.accum_rows = None
        if soft and self.accum is None:
            # zeroed once: every render's resolve clears the sums it reads (kernels.splat_resolve.resolve_kernel)
            self.accum = wp.zeros((height, width, 4), dtype=wp.int64, device=dev)
            self.accum_rows = wp.array(ptr=self.accum.ptr, dtype=vec4l, shape=(height * width,),
                                        device=dev, copy=False)  # a view: accum owns the memory
            self.accum_dirty = False
        if soft and self.accum_dirty:  # an earlier soft pass was not resolved (an error in between)
            self.accum.zero_()
            self.accum_dirty = False
        if self.froxel_color is None or self.froxel_color.shape[0] < max(1, count):
            self.froxel_color = wp.empty(max(1, count), dtype=wp.vec3, device=dev)

    def images(self, height: int, width: int):
        """New (ImageArrays, FlatImage) for a draw: a set of an earlier render that nobody holds any more (its
        arrays back at their reference counts when made), else a new one (kept, up to ``POOL_SIZE``). Reusing
        spares the fresh pages a new image costs the operating system on every render."""
        shape = (height, width)
        for entry in self.pool:
            if entry[0] == shape and reference_counts(entry[1]) == entry[3]:
                return entry[1], entry[2]
        entry = [shape, empty_images(shape, self.device), None, None]
        entry[2] = flat_images(entry[1])
        entry[3] = reference_counts(entry[1])  # counted as above: no other name holds the set
        if len(self.pool) >= POOL_SIZE:
            self.pool.pop(0)
        self.pool.append(entry)
        return entry[1], entry[2]

    def clear(self):
        """Every z-buffer pixel empty."""
        self.zbuffer.fill_(np.uint64(0xFFFFFFFFFFFFFFFF))

    def splat_buffers(self, soft: bool) -> SplatBuffers:
        """The splat kernels' view of the scratch (the soft sums only with ``soft``)."""
        buffers = SplatBuffers()
        buffers.zbuffer, buffers.froxel_color = self.zbuffer, self.froxel_color
        buffers.accum = self.accum if soft else self.no_accum
        buffers.zbuffer_flat = self.zbuffer_flat
        buffers.accum_rows = self.accum_rows if soft else self.no_accum_rows
        return buffers
