"""A field's tables a renderer makes once (on first use) and keeps: which froxels each splat path draws, the rays
of a capture camera (own rays), the camera groups of the grouped kernels and the capture cameras' ranking for a
target in the array plane."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..field import FroxelField
from ..kernels import splat as splat_kernels
from ..kernels import splat_groups as group_kernels

__all__ = ["FieldTables"]

#: Capture cameras whose own-ray lists a renderer keeps (≤ 4 bytes per ray each).
OWN_LISTS = 3


class FieldTables:
    """Per-field tables of one renderer (host and device arrays)."""

    def __init__(self, field: FroxelField, camera_xy: wp.array):
        self.field = field
        self.device = field.device
        self.camera_xy = camera_xy
        counts = field.numpy("counts")  # one host copy per field: which froxels each splat kernel draws
        single = np.flatnonzero(counts == 1).astype(np.int32)
        multi = np.flatnonzero(counts > 1).astype(np.int32)
        synthetic = field.numpy("ray_camera")[field.numpy("offsets")[single]] < 0 if single.size else np.zeros(0, bool)
        #: (host ids, device ids) per froxel list of :data:`~froxwarp.rendering.paths.FROXEL_LISTS`: multi-ray
        #: froxels, one-ray froxels, and the one-ray froxels of a synthetic / a real ray
        self.froxel_lists = [(ids, wp.array(ids, dtype=wp.int32, device=self.device))
                             for ids in (multi, single, single[synthetic], single[~synthetic])]
        self.has_multi = multi.size > 0
        self._list_spans: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {}
        self._own_lists: dict[int, wp.array] = {}  # capture camera → its rays in the field (own rays first)
        self._ray_spans: dict[tuple[int, int], tuple[int, int]] = {}  # froxel range → its rays
        self._groups: tuple[wp.array, ...] | None | bool = None  # the field's camera groups (lazy)
        self._rank_key: tuple | None = None
        self._camera_rank = wp.empty(len(field.cameras), dtype=wp.int32, device=self.device)
        self._camera_rank_order = wp.empty(len(field.cameras), dtype=wp.int32, device=self.device)

    def camera_rays(self, camera: int) -> wp.array:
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
            if len(self._own_lists) >= OWN_LISTS:  # a few cameras (≤ 4 bytes per ray each)
                self._own_lists.pop(next(iter(self._own_lists)))
            n_listed = int(count.numpy()[0])
            # more rays than pixels × frames cannot happen in a valid field; then no list (own rays in the splats)
            self._own_lists[camera] = rays[:n_listed] if n_listed <= rays.shape[0] else rays[:0]
        return self._own_lists[camera]

    def list_span(self, froxels: tuple[int, int]) -> tuple[tuple[int, int], ...]:
        """The positions ``[lo, hi)`` of the froxels ``froxels`` in each froxel list (multi-ray, one-ray, one-ray
        synthetic, one-ray real; cached per range)."""
        if froxels not in self._list_spans:
            self._list_spans[froxels] = tuple(
                (int(np.searchsorted(ids, froxels[0])), int(np.searchsorted(ids, froxels[1]))) for ids, _ in self.froxel_lists)
        return self._list_spans[froxels]

    def ray_span(self, froxels: tuple[int, int]) -> tuple[int, int]:
        """Rays ``[begin, end)`` of the froxels ``froxels`` (CSR offsets; cached per range)."""
        if froxels not in self._ray_spans:
            b, e = froxels
            offsets = self.field.offsets
            self._ray_spans[froxels] = (int(offsets[b : b + 1].numpy()[0]), int(offsets[e : e + 1].numpy()[0]))
        return self._ray_spans[froxels]

    def camera_groups(self) -> tuple[wp.array, ...] | None:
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

    def rank_cameras(self, target_xy: tuple[float, float]) -> tuple[wp.array, wp.array]:
        """Per capture camera its place in the order by (squared distance to the array-plane point ``target_xy`` as
        the splat kernels compute it, camera id), and the cameras in that order: the grouped kernel's ranking."""
        if self._rank_key != target_xy:
            dev = self.device
            d = wp.empty(len(self.field.cameras), dtype=wp.float32, device=dev)
            wp.launch(group_kernels.camera_distances, dim=d.shape[0], inputs=[self.camera_xy, wp.vec2(*target_xy)],
                      outputs=[d], device=dev)
            order = np.lexsort((np.arange(d.shape[0]), d.numpy()))
            rank = np.empty(d.shape[0], np.int32)
            rank[order] = np.arange(d.shape[0], dtype=np.int32)
            self._camera_rank.assign(wp.array(rank, dtype=wp.int32, device=dev))
            self._camera_rank_order.assign(wp.array(order.astype(np.int32), dtype=wp.int32, device=dev))
            self._rank_key = target_xy
        return self._camera_rank, self._camera_rank_order
