"""The froxel transform: LightField (two-plane P(s,t,u,v) + depth) → FroxelField, all in Warp kernels.

Stages per frame (frames are independent: their time slices differ, so their froxels never mix):

1. ``insert``   back-project every ray (camera, pixel, depth) to its froxel key (invalid depth is counted)
                and insert the key into an open-addressing hash table (atomic CAS), fused in one pass;
                grow ×4 and repeat on overflow.
2. ``compact``  gather occupied slots and radix-sort them by key → dense froxel ids in canonical order.
3. ``csr``      scan the per-froxel counts to offsets, scatter ray ids at their insert rank, sort each
                segment by ray index.
4. ``gather``   copy ray colour / depth / camera / pixel into CSR order.
5. ``stats``    per-froxel count, distinct cameras, mean colour, two-pass spread, centroid, depth range.

The invariants (every valid ray in exactly one froxel, Σ counts = valid rays, canonical key order) are
checked after every transform.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import warp as wp

from ._device import StageTimer, resolve_device, to_device, warp_color_dtype
from .field import FroxelField
from .grid import FroxelGrid, KeyRangeError
from .kernels import csr as csr_kernels
from .kernels import hashtable as hash_kernels
from .kernels import keys as key_kernels
from .kernels import stats as stats_kernels
from .lightfield import LightField

__all__ = ["froxelize", "upload", "DeviceLightField", "HashTableError"]


class HashTableError(RuntimeError):
    """The hash table could not hold the froxels even after growing to its maximum size."""


_MAX_CAPACITY = 1 << 31  # slots are int32


def _next_pow2(n: int) -> int:
    return 1 << max(0, int(n - 1).bit_length())


def _default_capacity(valid_rays: int, num_cameras: int) -> int:
    # Typical scenes hold a few rays per froxel per 4 cameras; aim for a load factor well below 1/2.
    return _next_pow2(max(1024, 2 * valid_rays // max(1, num_cameras // 2)))


@dataclasses.dataclass(frozen=True)
class DeviceLightField:
    """A light field's colour and depth resident on a Warp device, one flat array pair per frame.

    Made by :func:`upload`; lets repeated transforms (and GPU benchmarks) skip the host→device copy.
    On the CPU device the arrays are zero-copy views of the LightField's numpy arrays.
    """

    lightfield: LightField
    device: wp.context.Device
    depth: tuple[wp.array, ...]  # per frame, (N·H·W,) float32 metres
    color: tuple[wp.array, ...]  # per frame, (N·H·W, 3) source dtype


def upload(lightfield: LightField, device: str | wp.context.Device | None = None) -> DeviceLightField:
    """Copy a light field to a Warp device (no copy on the CPU)."""
    device = resolve_device(device)
    color_dtype = warp_color_dtype(lightfield.color.dtype)
    return DeviceLightField(
        lightfield=lightfield,
        device=device,
        depth=tuple(to_device(lightfield.depth[f].reshape(-1), wp.float32, device) for f in range(lightfield.num_frames)),
        color=tuple(to_device(lightfield.color[f].reshape(-1, 3), color_dtype, device)
                    for f in range(lightfield.num_frames)),
    )


def froxelize(
    lightfield: LightField | DeviceLightField,
    grid: FroxelGrid | None = None,
    *,
    device: str | wp.context.Device | None = None,
    hash_capacity: int | None = None,
    max_probes: int = 128,
    time_stages: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> FroxelField:
    """Transform a light field into its froxel-centred representation.

    Args:
        lightfield: colour + planar depth of a planar camera array (4D or 5D), or its :func:`upload`.
        grid: the froxel raster; default: native raster of ``lightfield.cameras``.
        device: Warp device (``"cpu"``, ``"cuda:0"``); default CUDA when present, else CPU.
        hash_capacity: initial hash-table slots (rounded up to a power of two); the table grows by 4×
            whenever an insert fails, so a tiny value is slow but never loses a ray.
        max_probes: linear-probing bound per insert before the table is grown.
        time_stages: synchronise after each stage and record seconds per stage in ``field.info["timings"]``.
        progress: called as ``progress(frames_done, num_frames)`` after each frame (e.g. a progress bar).

    Raises:
        KeyRangeError: a ray's froxel does not fit the key (names the camera, pixel and depth).
        HashTableError: the table would exceed 2^31 slots.
    """
    if isinstance(lightfield, DeviceLightField):
        if device is not None and resolve_device(device) != lightfield.device:
            raise ValueError(f"light field was uploaded to {lightfield.device}, not {device}")
        resident, lightfield = lightfield, lightfield.lightfield
        device = resident.device
    else:
        device = resolve_device(device)
        resident = None
    grid = grid or FroxelGrid.from_cameras(lightfield.cameras)
    cams = lightfield.cameras
    timer = StageTimer(device, time_stages)
    coef_u_np, coef_v_np = grid.camera_coefficients(cams)
    coef_u = wp.array(coef_u_np, dtype=wp.vec3d, device=device)
    coef_v = wp.array(coef_v_np, dtype=wp.vec3d, device=device)
    params = key_kernels.RasterParams()
    params.width, params.height = lightfield.width, lightfield.height
    params.inv_lateral_scale = 1.0 / grid.lateral_scale
    params.disparity_per_w = grid.fx_ref * grid.baseline / grid.depth_scale

    invalid = lightfield.invalid_counts()
    valid_total = lightfield.num_rays - int(invalid.sum())
    rays_per_frame = lightfield.num_cameras * lightfield.height * lightfield.width
    if rays_per_frame >= 2**31:
        raise ValueError(
            f"one frame has {rays_per_frame} rays; at most 2^31 - 1 per frame are supported (use fewer cameras "
            "or a smaller resolution per froxelize call)"
        )
    if valid_total >= 2**31:
        raise ValueError(f"{valid_total} valid rays exceed 2^31 - 1; froxelize fewer frames at once")
    color_dtype = warp_color_dtype(lightfield.color.dtype)
    ray_color = wp.empty((valid_total, 3), dtype=color_dtype, device=device)
    ray_depth = wp.empty(valid_total, dtype=wp.float32, device=device)
    ray_camera = wp.empty(valid_total, dtype=wp.int32, device=device)
    ray_pixel = wp.empty(valid_total, dtype=wp.vec2i, device=device)

    capacity = _next_pow2(hash_capacity) if hash_capacity else None
    # locality-preserving hash layout: groups of lines per lateral cell, `pitch` groups per cell row
    pitch = _next_pow2(int(np.ceil(lightfield.width / grid.lateral_scale)) + 1)
    cell_rows = _next_pow2(int(np.ceil(lightfield.height / grid.lateral_scale)) + 1)
    frame_parts: list[dict[str, wp.array]] = []
    growths = 0
    ray_base = 0
    for frame in range(lightfield.num_frames):
        with timer.stage("upload"):
            if resident is not None:
                depth, color = resident.depth[frame], resident.color[frame]
            else:
                depth = to_device(lightfield.depth[frame].reshape(-1), wp.float32, device)
                color = to_device(lightfield.color[frame].reshape(-1, 3), color_dtype, device)
            camera_time = wp.array(grid.camera_time_slices(cams, frame), dtype=wp.int32, device=device)

        # 1. keys and hash insert (one fused pass; the table grows and the pass repeats on overflow)
        with timer.stage("insert"):
            if capacity is None:
                capacity = _default_capacity(rays_per_frame - int(invalid[frame].sum()), lightfield.num_cameras)
            while True:
                table = wp.full(capacity, value=np.uint64(0xFFFFFFFFFFFFFFFF), dtype=wp.uint64, device=device)
                slot_counts = wp.zeros(capacity, dtype=wp.int32, device=device)
                ray_slot = wp.empty(rays_per_frame, dtype=wp.int32, device=device)
                ray_rank = wp.empty(rays_per_frame, dtype=wp.int32, device=device)
                diagnostics = wp.array(np.array([0, 0, np.iinfo(np.int64).max, 0], dtype=np.int64), device=device)
                wp.launch(hash_kernels.insert_rays, dim=rays_per_frame,
                          inputs=[depth, params, coef_u, coef_v, camera_time, table, wp.uint64(pitch),
                                  wp.uint64(max(0, (capacity // (8 * pitch * cell_rows)).bit_length() - 1)),
                                  wp.uint64(capacity - 1), int(min(max_probes, capacity))],
                          outputs=[slot_counts, ray_slot, ray_rank, diagnostics], device=device)
                n_invalid, n_range, first_bad, n_failed = (int(x) for x in diagnostics.numpy())
                if n_range:
                    _raise_key_range(lightfield, grid, frame, first_bad, n_range)
                if n_failed == 0:
                    break
                if capacity * 4 > _MAX_CAPACITY:
                    raise HashTableError(f"hash table cannot grow beyond {capacity} slots for frame {frame}")
                capacity *= 4
                growths += 1
        if n_invalid != int(invalid[frame].sum()):
            raise AssertionError(f"frame {frame}: kernel counted {n_invalid} invalid rays, host {invalid[frame].sum()}")
        valid = rays_per_frame - n_invalid

        # 2. compact + canonical order
        with timer.stage("compact"):
            occupied = wp.empty(capacity, dtype=wp.int32, device=device)
            wp.launch(hash_kernels.mark_occupied, dim=capacity, inputs=[table], outputs=[occupied], device=device)
            wp.utils.array_scan(occupied, occupied, inclusive=True)
            num_froxels = int(occupied[capacity - 1 : capacity].numpy()[0])
            unique_keys = wp.empty(2 * max(1, num_froxels), dtype=wp.uint64, device=device)
            unique_slots = wp.empty(2 * max(1, num_froxels), dtype=wp.int32, device=device)
            wp.launch(hash_kernels.compact_slots, dim=capacity, inputs=[table, occupied],
                      outputs=[unique_keys, unique_slots], device=device)
            wp.utils.radix_sort_pairs(unique_keys, unique_slots, num_froxels, 0, 63)

        # 3. CSR offsets and canonical ray order
        with timer.stage("csr"):
            slot_to_froxel = wp.empty(capacity, dtype=wp.int32, device=device)
            counts = wp.empty(num_froxels, dtype=wp.int32, device=device)
            wp.launch(csr_kernels.map_slots_to_froxels, dim=num_froxels, inputs=[unique_slots, slot_counts],
                      outputs=[slot_to_froxel, counts], device=device)
            local_offsets = wp.zeros(num_froxels + 1, dtype=wp.int32, device=device)
            if num_froxels:
                wp.utils.array_scan(counts, local_offsets[1:], inclusive=True)
            order = wp.empty(max(1, valid), dtype=wp.int32, device=device)
            wp.launch(csr_kernels.scatter_rays, dim=rays_per_frame,
                      inputs=[ray_slot, ray_rank, slot_to_froxel, local_offsets], outputs=[order], device=device)
            wp.launch(csr_kernels.sort_segments, dim=num_froxels, inputs=[local_offsets], outputs=[order],
                      device=device)

        # 4. gather rays into CSR order
        with timer.stage("gather"):
            wp.launch(csr_kernels.gather_rays, dim=valid,
                      inputs=[order, color, depth, lightfield.width, lightfield.height, ray_base],
                      outputs=[ray_color, ray_depth, ray_camera, ray_pixel], device=device)
            offsets = wp.empty(num_froxels + 1, dtype=wp.int32, device=device)
            wp.launch(csr_kernels.shift_offsets, dim=num_froxels + 1, inputs=[local_offsets, ray_base],
                      outputs=[offsets], device=device)

        # 5. statistics
        with timer.stage("stats"):
            part = {
                "keys": unique_keys[:num_froxels],
                "counts": counts,
                "offsets": offsets,
                "camera_counts": wp.empty(num_froxels, dtype=wp.int32, device=device),
                "mean_color": wp.empty(num_froxels, dtype=wp.vec3f, device=device),
                "spread": wp.empty(num_froxels, dtype=wp.vec3f, device=device),
                "centroid_ref": wp.empty(num_froxels, dtype=wp.vec3f, device=device),
                "depth_range": wp.empty(num_froxels, dtype=wp.vec2f, device=device),
            }
            wp.launch(stats_kernels.froxel_statistics, dim=num_froxels,
                      inputs=[offsets, ray_color, wp.float64(lightfield.color_scale), ray_depth, ray_camera, ray_pixel,
                              coef_u, coef_v],
                      outputs=[part["camera_counts"], part["mean_color"], part["spread"], part["centroid_ref"],
                               part["depth_range"]], device=device)
        frame_parts.append(part)
        ray_base += valid
        if progress is not None:
            progress(frame + 1, lightfield.num_frames)

    with timer.stage("concat"):
        froxel_arrays = _concat_frames(frame_parts, device)
    field = FroxelField(
        grid=grid,
        cameras=cams,
        num_frames=lightfield.num_frames,
        frame_rate=lightfield.frame_rate,
        color_scale=float(lightfield.color_scale),
        input_rays=lightfield.num_rays,
        invalid_rays=invalid.copy(),
        ray_color=ray_color,
        ray_depth=ray_depth,
        ray_camera=ray_camera,
        ray_pixel=ray_pixel,
        info={"hash_capacity": capacity, "hash_growths": growths},
        **froxel_arrays,
    )
    with timer.stage("check"):
        field.check_invariants(full=False)
    if time_stages:
        field.info["timings"] = dict(timer.seconds)
    return field


def _concat_frames(parts: list[dict[str, wp.array]], device) -> dict[str, wp.array]:
    """Concatenate per-frame froxel arrays (keys stay sorted: frames occupy increasing time slices)."""
    if len(parts) == 1:
        return parts[0]
    out = {}
    for name in parts[0]:
        pieces = [p[name][:-1] if name == "offsets" else p[name] for p in parts]
        total = sum(p.shape[0] for p in pieces) + (1 if name == "offsets" else 0)
        dest = wp.empty(total, dtype=pieces[0].dtype, device=device)
        at = 0
        for piece in pieces:
            if piece.shape[0]:
                wp.copy(dest, piece, dest_offset=at, count=piece.shape[0])
            at += piece.shape[0]
        if name == "offsets":
            last = parts[-1]["offsets"]
            wp.copy(dest, last, dest_offset=at, src_offset=last.shape[0] - 1, count=1)
        out[name] = dest
    return out


def _raise_key_range(lightfield: LightField, grid: FroxelGrid, frame: int, ray: int, n_bad: int) -> None:
    h, w = lightfield.height, lightfield.width
    cam, rem = divmod(ray, h * w)
    v, u = divmod(rem, w)
    z = float(lightfield.depth[frame, cam, v, u])
    raise KeyRangeError(
        f"{n_bad} ray(s) fall outside the froxel key's range; first: frame {frame}, camera {cam}, pixel "
        f"(u={u}, v={v}), depth {z!r} m (disparity limit {grid.disparity_limit_depth:.4g} m; the key holds "
        f"{2**grid.K_BITS - 1} depth slices and lateral cells within ±{grid.IJ_BIAS - 1}). Depths this close to "
        "the cameras need a coarser depth_scale, or mark them invalid (NaN)."
    )
