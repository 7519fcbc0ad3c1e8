"""The froxel transform: LightField (two-plane P(s,t,u,v) + depth) → FroxelField, all in Warp kernels.

Stages per frame (frames are independent: their time slices differ, so their froxels never mix):

1. ``insert``    back-project every ray (camera, pixel, depth) to its froxel key (invalid depth is counted)
                 and insert the key into an open-addressing hash table (atomic CAS) in one fused pass;
                 tally and scan the occupied slots; one read-back checks the pass (grow ×4 and repeat on
                 overflow; Σ rays in the table = valid rays) and sizes what follows.
2. ``compact``   gather occupied slots and radix-sort them by key → dense froxel ids in canonical order.
3. ``csr``       scan the froxels' counts to offsets, scatter ray ids into their segments (a cursor per slot).
4. ``gather``    sort each froxel's ray ids (canonical order), copy the rays' colour / depth / camera /
                 pixel into CSR order.
5. ``stats``     per froxel: count, distinct cameras, mean colour, one-pass shifted spread, centroid, depth range;
                 with a label image, the majority label and its purity (:mod:`froxwarp.kernels.labels`).

The invariants (every valid ray in exactly one froxel, Σ counts = valid rays, canonical key order) are
checked on every transform. A transform of an :func:`upload`-ed light field keeps its device constants
and scratch arrays on the :class:`DeviceLightField` for the next call (:meth:`DeviceLightField.release`
frees them). The workspace that holds them, the tuning choices and the hash table's sizing (default, stash,
sizes learned by earlier transforms) live in :mod:`froxwarp.transform_workspace`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np
import warp as wp

from . import _device
from ._device import StageTimer, empty, resolve_device, to_device, warp_color_dtype
from .field import FIELD_SCHEMA, RAY_ARRAYS, FroxelField
from .grid import FroxelGrid, KeyRangeError
from .kernels import csr as csr_kernels
from .kernels import hashtable as hash_kernels
from .kernels import labels as label_kernels
from .kernels import stats as stats_kernels
from .lightfield import LightField
from .transform_workspace import (SEGMENT_SORTS, THREAD_ORDERS, Workspace, default_capacity, forget_learned_capacities,
                                  learn_capacity, learned_capacity, next_pow2, stash_slots, tuning)

__all__ = ["froxelize", "upload", "memory_floor", "DeviceLightField", "HashTableError", "SEGMENT_SORTS", "THREAD_ORDERS",
           "forget_learned_capacities"]


class HashTableError(RuntimeError):
    """The hash table could not hold the froxels even after growing to its maximum size."""


_MAX_CAPACITY = 1 << 30  # main-table slots; with the stash below 2^31 (slots are int32)


@dataclasses.dataclass(frozen=True)
class DeviceLightField:
    """A light field's colour and depth resident on a Warp device, one flat array pair per frame.

    Made by :func:`upload`; lets repeated transforms (and GPU benchmarks) skip the host→device copy.
    On the CPU device the arrays are zero-copy views of the LightField's numpy arrays. Transforms of it
    keep their device constants and scratch arrays here (about 4 bytes per ray plus 24 per hash slot)
    for the next call; :meth:`release` frees them.
    """

    lightfield: LightField
    device: wp.context.Device
    depth: tuple[wp.array, ...]  # per frame, (N·H·W,) float32 metres
    color: tuple[wp.array, ...]  # per frame, (N·H·W, 3) source dtype
    #: transform workspaces by (grid, tuning); light fields of one layout may share one dict (the windows of a
    #: video: :mod:`froxwarp.streaming`), as their transforms run in stream order
    workspaces: dict = dataclasses.field(default_factory=dict, repr=False, compare=False, kw_only=True)
    #: replay fixed launch sequences of the transform as CUDA graphs
    #: (:meth:`~froxwarp.transform_workspace.Workspace.run_graphed`); for light fields whose device arrays are
    #: refilled and transformed again (a stream's slots)
    graphs: bool = dataclasses.field(default=False, kw_only=True)

    @functools.cached_property
    def native_grid(self) -> FroxelGrid:
        """The native froxel raster of the light field's cameras (the transform's default grid)."""
        return FroxelGrid.from_cameras(self.lightfield.cameras)

    def workspace(self, grid: FroxelGrid, *, thread_order: str = "rows", segment_sort: str | None = None
                  ) -> Workspace:
        """The cached constants and scratch arrays of transforms on ``grid`` with these tuning choices."""
        key = (grid, *tuning(self.device, thread_order, segment_sort))
        ws = self.workspaces.get(key)
        if ws is None:
            ws = self.workspaces[key] = Workspace(self.lightfield, grid, self.device, thread_order=key[1],
                                                  segment_sort=key[2])
        ws.cover_frames(self.lightfield.num_frames)
        if self.graphs and ws.graphs is None and ws.graph_error is None:
            ws.graphs = {}
        return ws

    @property
    def scratch_bytes(self) -> int:
        """Device bytes held by the cached transform scratch arrays."""
        return sum(ws.nbytes for ws in self.workspaces.values())

    def release(self) -> None:
        """Free the cached transform scratch arrays (the next transform allocates them again)."""
        self.workspaces.clear()


def upload(lightfield: LightField, device: str | wp.context.Device | None = None) -> DeviceLightField:
    """Copy a light field to a Warp device (no copy on the CPU); :class:`~froxwarp.lightfield.NoDepthError` for
    one without depth."""
    lightfield.require_depth("upload")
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
    thread_order: str = "rows",
    segment_sort: str | None = None,
    time_stages: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> FroxelField:
    """Transform a light field into its froxel-centred representation.

    Args:
        lightfield: colour + planar depth of a planar camera array (4D or 5D), or its :func:`upload`.
        grid: the froxel raster; default: native raster of ``lightfield.cameras``.
        device: Warp device (``"cpu"``, ``"cuda:0"``); default CUDA when present, else CPU.
        hash_capacity: initial hash-table slots (rounded up to a power of two; a stash of 1/16 more takes
            the keys of crowded patches); the table grows by 4× whenever an insert fails in both, so a
            tiny value is slow but never loses a ray. Default: 3 slots per camera's worth of valid rays,
            or the size an earlier default transform of this image size, camera count, grid and device
            had to grow to (kept in this process; :func:`forget_learned_capacities` clears it).
        max_probes: linear-probing bound per insert, in the main table and again in the stash, before
            the table is grown.
        thread_order: how per-ray kernels walk the rays, one of :data:`THREAD_ORDERS` (same field, other speed).
        segment_sort: how each froxel's rays are put in canonical order, one of :data:`SEGMENT_SORTS`;
            None: the device's default (insertion on the CPU, Shell on CUDA). Same field, other speed.
        time_stages: synchronise after each stage and record seconds per stage in ``field.info["timings"]``.
        progress: called as ``progress(frames_done, num_frames)`` after each frame (e.g. a progress bar).

    Raises:
        KeyRangeError: a ray's froxel does not fit the key (names the camera, pixel and depth).
        HashTableError: the table would exceed 2^30 slots (plus its stash).
        ValueError: one frame of 2^31 rays or more, 2^31 valid rays or more in all (Warp's int32 indices), or a
            ``hash_capacity`` / ``max_probes`` that is not a positive integer (``hash_capacity`` at most 2^30).
        MemoryError: an allocation failed on the device (one line naming the light field's size).
        NoDepthError: the light field has no depth (a ``ValueError`` saying to estimate it first with
            :func:`froxwarp.estimate_depth`).
    """
    if isinstance(lightfield, LightField):
        lightfield.require_depth("froxelize")
    if isinstance(lightfield, DeviceLightField):
        if device is not None and resolve_device(device) != lightfield.device:
            raise ValueError(f"light field was uploaded to {lightfield.device}, not {device}")
        resident, lightfield = lightfield, lightfield.lightfield
        device = resident.device
    else:
        device = resolve_device(device)
        resident = None
    for name, value, low, high in (("hash_capacity", hash_capacity, 1, _MAX_CAPACITY), ("max_probes", max_probes, 1, None)):
        if value is None and name == "hash_capacity":
            continue
        if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low
                or (high is not None and value > high)):
            bound = f"{low}..{high}" if high is not None else f">= {low}"
            raise ValueError(f"froxelize: {name} must be an integer {bound}, got {value!r}")
    rays_per_frame = lightfield.num_cameras * lightfield.height * lightfield.width
    if rays_per_frame >= 2**31:
        raise ValueError(
            f"one frame has {rays_per_frame} rays; at most 2^31 - 1 per frame are supported (use fewer cameras "
            "or a smaller resolution per froxelize call)"
        )
    invalid = lightfield.invalid_counts()
    valid_total = lightfield.num_rays - int(invalid.sum())
    if valid_total >= 2**31:
        raise ValueError(f"{valid_total} valid rays exceed 2^31 - 1; froxelize fewer frames at once")
    _check_memory_floor(lightfield, valid_total, device, uploaded=resident is not None)
    grid = grid or (resident.native_grid if resident is not None else FroxelGrid.from_cameras(lightfield.cameras))
    if resident is not None:
        ws = resident.workspace(grid, thread_order=thread_order, segment_sort=segment_sort)
    else:
        order, sort = tuning(device, thread_order, segment_sort)
        ws = Workspace(lightfield, grid, device, thread_order=order, segment_sort=sort)
    with ws.lock:
        try:
            return _transform(lightfield, grid, ws, resident, invalid, valid_total, hash_capacity=hash_capacity,
                              max_probes=max_probes, timer=StageTimer(device, time_stages), progress=progress)
        except RuntimeError as exc:  # Warp's "Failed to allocate N bytes on device ...": out of memory, not a bug
            if "Failed to allocate" not in str(exc):
                raise
            raise MemoryError(
                f"froxelize: out of memory on {device} ({exc}) for {lightfield.num_frames} frame(s) of "
                f"{lightfield.num_cameras} views of {lightfield.width}x{lightfield.height} px ({valid_total} valid "
                "rays); froxelize fewer frames or cameras at once, or a smaller resolution"
            ) from None


def memory_floor(lightfield: LightField, valid_rays: int, device: wp.context.Device, *, uploaded: bool) -> int:
    """Bytes a transform of ``lightfield`` surely allocates on ``device``: the field's per-ray arrays for
    ``valid_rays`` rays (:data:`FIELD_SCHEMA`), the per-ray scratch of one frame (4 bytes a ray) and, on CUDA
    for a light field not :func:`upload`-ed, one frame's colour and depth. A lower bound: the froxels, the hash
    table and the sort scratch come on top (their sizes are known only during the transform)."""
    color_bytes = np.dtype(lightfield.color.dtype).itemsize
    per_ray = 0
    for name in RAY_ARRAYS:
        spec = FIELD_SCHEMA[name]
        item = color_bytes if name == "ray_color" else min(np.dtype(d).itemsize for d in spec.dtypes)
        per_ray += item * int(np.prod(spec.shape, dtype=np.int64))
    rays_per_frame = lightfield.num_cameras * lightfield.height * lightfield.width
    need = valid_rays * per_ray + 4 * rays_per_frame
    if device.is_cuda and not uploaded:
        need += rays_per_frame * (4 + 3 * color_bytes)
    return int(need)


def _check_memory_floor(lightfield: LightField, valid_rays: int, device: wp.context.Device, *, uploaded: bool) -> None:
    """MemoryError before any work when even :func:`memory_floor` exceeds the memory the device has free (on
    Linux an over-committed allocation may be granted and the process killed when its pages are touched)."""
    need = memory_floor(lightfield, valid_rays, device, uploaded=uploaded)
    have = _device.available_memory(device)
    if have is not None and need > have:
        raise MemoryError(
            f"froxelize: {lightfield.num_frames} frame(s) of {lightfield.num_cameras} views of {lightfield.width}x"
            f"{lightfield.height} px ({valid_rays} valid rays) need at least {need / 2**30:.2f} GiB on {device}, "
            f"which has {have / 2**30:.2f} GiB available; froxelize fewer frames or cameras at once, or a smaller "
            "resolution")


def _transform(
    lightfield: LightField,
    grid: FroxelGrid,
    ws: Workspace,
    resident: DeviceLightField | None,
    invalid: np.ndarray,
    valid_total: int,
    *,
    hash_capacity: int | None,
    max_probes: int,
    timer: StageTimer,
    progress: Callable[[int, int], None] | None,
) -> FroxelField:
    """The stages of :func:`froxelize` (module docstring) for every frame, then the field and its check."""
    device = ws.device
    color_dtype = warp_color_dtype(lightfield.color.dtype)
    ray_color = None  # the field's ray arrays (colour, depth, camera, pixel), made during the first insert
    rays_per_frame = ws.ray_slot.shape[0]
    capacity = next_pow2(hash_capacity) if hash_capacity else None
    replays_before = ws.graph_replays
    frame_parts: list[dict[str, wp.array]] = []
    growths = 0
    stashed = 0
    ray_base = 0
    for frame in range(lightfield.num_frames):
        with timer.stage("upload"):
            if resident is not None:
                depth, color = resident.depth[frame], resident.color[frame]
            else:
                depth = to_device(lightfield.depth[frame].reshape(-1), wp.float32, device)
                color = to_device(lightfield.color[frame].reshape(-1, 3), color_dtype, device)
        frame_invalid = int(invalid[frame].sum())
        frame_valid = rays_per_frame - frame_invalid

        # 1. keys, hash insert and slot tally; one read-back (the table grows and the pass repeats on overflow)
        with timer.stage("insert"):
            if capacity is None:
                capacity = max(default_capacity(frame_valid, lightfield.num_cameras), ws.default_capacity,
                               learned_capacity((*ws.layout, max_probes)))
            while True:
                stash = stash_slots(capacity)
                slots = capacity + stash
                ws.table(slots)
                ws.run_graphed((depth.ptr, depth.shape, frame, capacity, max_probes),
                               functools.partial(_insert_stage, ws, depth, frame, capacity, stash, max_probes),
                               keep_alive=(depth,))
                if ray_color is None:  # allocated here so that the host work overlaps the first insert
                    ray_color, ray_depth, ray_camera, ray_pixel = _new_ray_arrays(valid_total, color_dtype, device)
                n_invalid, n_range, first_bad, n_failed, num_froxels, n_inserted, n_stashed = (
                    int(x) for x in ws.diagnostics.numpy())
                if n_range:
                    _raise_key_range(lightfield, grid, frame, first_bad, n_range)
                if n_failed == 0:
                    stashed += n_stashed
                    break
                if capacity * 4 > _MAX_CAPACITY:
                    raise HashTableError(f"hash table cannot grow beyond {capacity} slots for frame {frame}")
                capacity *= 4
                growths += 1
        if n_invalid != frame_invalid:
            raise AssertionError(f"frame {frame}: kernel counted {n_invalid} invalid rays, host {frame_invalid}")
        if n_inserted != frame_valid:
            raise AssertionError(f"frame {frame}: {n_inserted} rays in the hash table, {frame_valid} valid rays")

        # 2. compact + canonical order
        with timer.stage("compact"):
            ws.froxels(num_froxels)
            wp.launch(hash_kernels.compact_slots, dim=slots, inputs=[ws.keys, ws.tally],
                      outputs=[ws.sort_keys, ws.sort_slots], device=device)
            wp.utils.radix_sort_pairs(ws.sort_keys, ws.sort_slots, num_froxels, 0, 63)
            sorted_slots = ws.sort_slots[:num_froxels]

        # 3. CSR offsets and the scatter of ray ids (into the frame's part of ray_camera: the gather reads each
        # ray id there before it writes that ray's camera over it)
        order = ray_camera[ray_base: ray_base + frame_valid] if frame_valid else ray_camera  # (Warp: no empty slices)
        with timer.stage("csr"):
            counts = empty(num_froxels, wp.int32, device)
            offsets = empty(num_froxels + 1, wp.int32, device)
            wp.launch(csr_kernels.froxel_counts, dim=num_froxels, inputs=[sorted_slots, ws.slot_counts],
                      outputs=[counts], device=device)
            local_offsets = ws.local_offsets[: num_froxels + 1]
            if num_froxels:
                wp.utils.array_scan(counts, local_offsets[1:], inclusive=True)
            wp.launch(csr_kernels.place_segments, dim=num_froxels + 1, inputs=[sorted_slots, local_offsets, ray_base],
                      outputs=[ws.slot_base, offsets], device=device)
            wp.launch(csr_kernels.scatter_rays, dim=ws.run_threads,
                      inputs=[ws.params, ws.chunk, ws.ray_slot, ws.slot_base],
                      outputs=[order], device=device)

        # 4. canonical ray order within each froxel, rays into CSR order
        with timer.stage("gather"):
            wp.launch(csr_kernels.sort_segments, dim=num_froxels,
                      inputs=[local_offsets, SEGMENT_SORTS[ws.segment_sort]], outputs=[order], device=device)
            wp.launch(csr_kernels.gather_rays, dim=-(-frame_valid // ws.gather_chunk),
                      inputs=[order, frame_valid, ws.gather_chunk, color, depth, lightfield.width, lightfield.height, ray_base],
                      outputs=[ray_color, ray_depth, ray_camera, ray_pixel], device=device)

        # 5. statistics
        with timer.stage("stats"):
            part = {
                "keys": wp.clone(ws.sort_keys[:num_froxels]),
                "counts": counts,
                "offsets": offsets,
                "camera_counts": empty(num_froxels, wp.int32, device),
                "mean_color": empty(num_froxels, wp.vec3f, device),
                "spread": empty(num_froxels, wp.vec3f, device),
                "centroid_ref": empty(num_froxels, wp.vec3f, device),
                "depth_range": empty(num_froxels, wp.vec2f, device),
            }
            wp.launch(stats_kernels.froxel_statistics, dim=num_froxels,
                      inputs=[offsets, ray_color, wp.float64(lightfield.color_scale), ray_depth, ray_camera, ray_pixel,
                              ws.coef_u, ws.coef_v],
                      outputs=[part["camera_counts"], part["mean_color"], part["spread"], part["centroid_ref"],
                               part["depth_range"]], device=device)
            if lightfield.labels is not None:
                part["majority_label"] = empty(num_froxels, wp.int32, device)
                part["label_purity"] = empty(num_froxels, wp.float32, device)
                wp.launch(label_kernels.majority_label, dim=num_froxels,
                          inputs=[offsets, ray_camera, ray_pixel, to_device(lightfield.labels[frame], wp.int32, device),
                                  empty(frame_valid, wp.int32, device), ray_base],
                          outputs=[part["majority_label"], part["label_purity"]], device=device)
        frame_parts.append(part)
        if hash_capacity is None:  # later default transforms start from the table this one needed
            ws.default_capacity = max(ws.default_capacity, capacity)
            if growths:
                learn_capacity((*ws.layout, max_probes), capacity)
        ray_base += frame_valid
        if progress is not None:
            progress(frame + 1, lightfield.num_frames)

    with timer.stage("concat"):
        froxel_arrays = _concat_frames(frame_parts, device)
    field = FroxelField(
        grid=grid,
        cameras=lightfield.cameras,
        num_frames=lightfield.num_frames,
        frame_rate=lightfield.frame_rate,
        first_frame=lightfield.first_frame,
        color_scale=float(lightfield.color_scale),
        input_rays=lightfield.num_rays,
        invalid_rays=invalid.copy(),
        color_encoding=lightfield.color_encoding,
        ray_color=ray_color,
        ray_depth=ray_depth,
        ray_camera=ray_camera,
        ray_pixel=ray_pixel,
        # growths during this call; rays that found their froxel in the stash (kernels/hashtable.py)
        info={"hash_capacity": capacity, "hash_growths": growths, "hash_stash_rays": stashed,
              "graph_replays": ws.graph_replays - replays_before,
              **({"graph_error": ws.graph_error} if ws.graph_error else {})},
        **froxel_arrays,
    )
    with timer.stage("check"):
        field.check_invariants(full=False)
    if timer.enabled:
        field.info["timings"] = dict(timer.seconds)
    return field


def _insert_stage(ws: Workspace, depth: wp.array, frame: int, capacity: int, stash: int, max_probes: int) -> None:
    """Stage 1's launches (module docstring) for one frame: a fixed sequence over fixed arrays (a CUDA graph
    of :meth:`~froxwarp.transform_workspace.Workspace.run_graphed`)."""
    device = ws.device
    slots = capacity + stash
    wp.launch(hash_kernels.clear_table, dim=slots, inputs=[ws.keys, ws.slot_counts, ws.diagnostics], device=device)
    wp.launch(hash_kernels.insert_rays, dim=ws.run_threads,
              inputs=[depth, ws.params, ws.chunk, ws.coef_u, ws.coef_v, ws.camera_time[frame], ws.keys,
                      wp.uint64(ws.i0), wp.uint64(ws.j0), wp.uint64(ws.pitch), wp.uint64(ws.line_mul(capacity)),
                      wp.uint64(capacity - 1), wp.uint64(stash - 1), int(min(max_probes, slots))],
              outputs=[ws.slot_counts, ws.ray_slot, ws.diagnostics], device=device)
    wp.launch(hash_kernels.tally_slots, dim=slots, inputs=[ws.keys, ws.slot_counts], outputs=[ws.tally], device=device)
    wp.utils.array_scan(ws.tally, ws.tally, inclusive=True)
    wp.launch(hash_kernels.collect_totals, dim=1, inputs=[ws.tally], outputs=[ws.diagnostics], device=device)


def _new_ray_arrays(rays: int, color_dtype, device) -> tuple[wp.array, wp.array, wp.array, wp.array]:
    """The field's per-ray arrays: colour (source dtype, (rays, 3)), depth (m), camera, pixel (u, v)."""
    return (empty((rays, 3), color_dtype, device), empty(rays, wp.float32, device),
            empty(rays, wp.int32, device), empty(rays, wp.vec2i, device))


def _concat_frames(parts: list[dict[str, wp.array]], device) -> dict[str, wp.array]:
    """Concatenate per-frame froxel arrays (keys stay sorted: frames occupy increasing time slices)."""
    if len(parts) == 1:
        return parts[0]
    out = {}
    for name in parts[0]:
        pieces = [p[name][:-1] if name == "offsets" else p[name] for p in parts]
        total = sum(p.shape[0] for p in pieces) + (1 if name == "offsets" else 0)
        dest = empty(total, pieces[0].dtype, device)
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
