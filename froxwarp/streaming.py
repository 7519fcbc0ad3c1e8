"""Windows of a light-field video staged onto the device ahead of the compute that uses them.

:class:`WindowStager` is the front of :func:`froxwarp.video.stream`: a thread reads window w + 1 from the
:class:`~froxwarp.video.VideoSource` (a camera driver's iterator, a file reader) while the caller's thread
computes window w; it copies the frames into a **slot** of a ring of ``slots`` pre-allocated windows (pinned,
page-locked host memory on CUDA, so the host → device copy runs at the bus's speed and asynchronously) and
uploads them on a **copy stream** of their own, which the compute stream never waits for except through the
slot's event. Nothing is allocated per window once the ring exists: the slots, their device twins and the
transform's scratch arrays (one workspace cache for all windows) are reused.

Order of one slot's life (events make the device side safe; a queue of free slots the host side)::

    producer: read window → wait for a free slot → copy frames into its host memory → copy stream: wait until
              the slot's last window was consumed on the device, upload, count invalid rays, record ``uploaded``
    consumer: host waits ``uploaded`` (invalid counts known) → froxelize from the slot's device arrays →
              :meth:`StagedWindow.release` records ``consumed`` on the compute stream and frees the slot

The copy stream is created non-blocking on CUDA: Warp's own streams synchronise with the legacy default
stream, which every ``array.numpy()`` read-back uses, so a blocking copy stream would make each read-back of
the compute wait for the next window's upload. The CPU runs the same code with plain memory and no streams.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
import queue
import threading
import time
from collections.abc import Iterator

import numpy as np
import warp as wp

from ._device import warp_color_dtype
from .kernels import keys as key_kernels
from .lightfield import LightField
from .transform import DeviceLightField
from .video_source import window_parts, window_ranges

__all__ = ["StagedWindow", "WindowStager", "nonblocking_stream"]

_COUNT_CHUNK_CUDA = 4  # pixels per thread of the invalid-ray count on CUDA: a warp reads 512 contiguous bytes a step


@dataclasses.dataclass(eq=False)
class _Slot:
    """One window's worth of staging memory: host (pinned on CUDA) and device twins, flat per ray."""

    index: int
    host_color: wp.array  # (F · N · H · W · 3,) source dtype (flat: wp.copy counts scalars of a 2-D array)
    host_depth: wp.array  # (F · N · H · W,) float32 metres
    device_color: wp.array  # the same on the device (the host arrays themselves on the CPU)
    device_depth: wp.array
    invalid: wp.array  # (F · N,) int64 on the device: invalid rays per (frame, camera) of the staged window
    host_invalid: wp.array  # its host copy
    uploaded: wp.Event | None = None  # copy stream: upload and count done
    upload_begin: wp.Event | None = None  # copy stream: upload begins (timing)
    consumed: wp.Event | None = None  # compute stream: the window's transform has read the device arrays


@dataclasses.dataclass(eq=False)
class StagedWindow:
    """A window staged in a slot of a :class:`WindowStager`.

    Attributes:
        frames: the recording frames of the window.
        lightfield: the window as a :class:`LightField` over the slot's host memory (its arrays are valid until
            :meth:`release`, its metadata after it).
        resident: the window on the device (:class:`~froxwarp.transform.DeviceLightField` over the slot's device
            arrays; its transforms share one workspace cache across windows).
        arrived: ``time.perf_counter()`` when the window's last frame had been read from the source.
        seconds: ``read`` (source read), ``stage`` (copy into the slot's host memory), ``upload`` (host → device
            copy, GPU time by CUDA events; 0 on the CPU), ``wait`` (the consumer waiting for the window).
        slot: the ring slot (0 … slots − 1).
    """

    frames: range
    lightfield: LightField
    resident: DeviceLightField | None  # None before the upload is waited for and after release
    arrived: float
    seconds: dict[str, float]
    slot: int
    _stager: WindowStager = dataclasses.field(repr=False)
    _released: bool = dataclasses.field(default=False, repr=False)

    def release(self, *, keep_lightfield: bool = False) -> LightField | None:
        """Give the slot back once the device work that reads it is enqueued (after the transform). With
        ``keep_lightfield`` the window's light field is copied out of the slot first and returned."""
        if self._released:
            raise RuntimeError(f"window {self.frames.start}..{self.frames.stop - 1} was already released")
        kept = None
        if keep_lightfield:
            lf = self.lightfield
            kept = lf.restaged(lf.color.copy(), lf.depth.copy(), labels=lf.labels, first_frame=lf.first_frame)
            kept.set_invalid_counts(lf.invalid_counts())
        self._released = True
        self.resident = None  # its arrays are the slot's, refilled from now on
        if not self._stager._closed:
            self._stager._give_back(self._stager._slots[self.slot])
        return kept


class _Failure:
    def __init__(self, exc: BaseException):
        self.exc = exc


_END = object()
_STOP = object()


class WindowStager:
    """Reads a video's windows ahead into a ring of pre-allocated slots and uploads them on a copy stream.

    Iterate it once for :class:`StagedWindow` objects, in window order; release each
    (:meth:`StagedWindow.release`) once its transform is enqueued, or the producer stops when the ring is full.
    The iteration's end — its last window, an error, or the iterator closed or dropped — closes the stager, as
    do :meth:`close` and the end of a ``with`` block: the producer thread stops and the slots are freed.

    Args:
        source: a :class:`~froxwarp.video.VideoSource`.
        window, step, frames: the windows (:func:`froxwarp.video.window_ranges`).
        device: the Warp device.
        slots: windows staged at once (2: window w + 1 uploads while window w computes).
        read_ahead: read and stage in a producer thread (False: in the caller's thread, when it asks for the
            next window; the upload still runs on the copy stream).
        copy_threads: host threads that copy frames into the slots (default: up to 8, the CPUs there are).
        graphs: on CUDA, replay the transform's fixed launch sequences (per slot and frame) as CUDA graphs.
    """

    def __init__(self, source, *, window: int, step: int | None = None, frames: range | None = None,
                 device: wp.context.Device, slots: int = 2, read_ahead: bool = True, copy_threads: int | None = None,
                 graphs: bool = True):
        if slots < 1:
            raise ValueError(f"slots = {slots}: a stager needs at least one slot")
        self.device = device
        self.cameras = source.cameras
        if source.num_frames is not None:  # no more slots than windows (a one-window stream stages one)
            slots = min(slots, len(window_ranges(source.num_frames, window=window, step=step, frames=frames)))
        self.num_slots = int(slots)
        self.graphs = bool(graphs)
        self.compute_stream = wp.get_stream(device) if device.is_cuda else None  # the caller's, where transforms run
        self._window_frames = 0  # frames a slot holds: the first window's (no later window is longer)
        self._parts = window_parts(source, window=window, step=step, frames=frames)
        self._slots: list[_Slot] = []
        self._layout: tuple | None = None  # (colour dtype, labels?) of the first window; later ones must match
        self._free: queue.Queue = queue.Queue()
        self._ready: queue.Queue = queue.Queue()
        self._workspaces: dict = {}  # one transform workspace cache for every window (DeviceLightField)
        self._closed = False
        self._copy_pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=copy_threads or max(1, min(8, os.cpu_count() or 1)), thread_name_prefix="froxwarp-stage")
        self.copy_stream = nonblocking_stream(device) if device.is_cuda else None
        self._thread = None
        if read_ahead:
            self._thread = threading.Thread(target=self._produce, name="froxwarp-read-ahead", daemon=True)
            self._thread.start()

    # -- producer -----------------------------------------------------------------------------------
    def _produce(self) -> None:
        try:
            while True:
                item = self._stage_next()
                self._ready.put(item)
                if item is _END:
                    return
        except BaseException as exc:  # handed to the consumer, which raises it
            self._ready.put(_Failure(exc))

    def _stage_next(self):
        """Read, stage and upload the next window (or _END). After the first window a free slot is taken
        before the read, so at most ``slots`` windows are held and a closed stager stops reading."""
        slot = None
        if self._slots:
            if self._thread is None and self._free.empty():
                raise RuntimeError(f"all {self.num_slots} slot(s) are held: release a window before asking for the "
                                   "next (read_ahead=False reads in the caller's thread)")
            slot = self._free.get()
            if slot is _STOP or self._closed:
                return _END
        t0 = time.perf_counter()
        nxt = next(self._parts, None)
        if nxt is None:
            if slot is not None:
                self._free.put(slot)
            return _END
        rng, parts = nxt
        arrived = time.perf_counter()
        self._check_layout(parts, rng)
        if slot is None:
            slot = self._free.get()
        t1 = time.perf_counter()
        lightfield = self._stage_host(slot, rng, parts)
        t2 = time.perf_counter()
        self._upload(slot, len(rng))
        return StagedWindow(rng, lightfield, None, arrived, {"read": arrived - t0, "stage": t2 - t1}, slot.index,
                            self)

    def _check_layout(self, parts: list[LightField], rng: range) -> None:
        """The first window fixes the layout and makes the slots; later windows must keep it."""
        if self._layout is None:
            self._layout = (np.dtype(parts[0].color.dtype), parts[0].labels is not None)
            self._window_frames = len(rng)
            for index in range(self.num_slots):
                self._slots.append(self._new_slot(index, parts[0].color.dtype))
                self._free.put(self._slots[-1])
        if len(rng) > self._window_frames:
            raise AssertionError(f"window {rng} is longer than the first ({self._window_frames} frames)")
        for part in parts:
            layout = (np.dtype(part.color.dtype), part.labels is not None)
            if layout != self._layout:
                raise ValueError(f"frames {part.first_frame}..: colour dtype {layout[0]} / labels {layout[1]} differ "
                                 f"from the first window's {self._layout[0]} / {self._layout[1]}; a video keeps one "
                                 "layout")

    def _new_slot(self, index: int, color_dtype) -> _Slot:
        cams = self.cameras
        rays = self._window_frames * len(cams) * cams.height * cams.width
        dtype = warp_color_dtype(color_dtype)
        dev = self.device
        pinned = dev.is_cuda
        host_color = wp.empty(rays * 3, dtype=dtype, device="cpu", pinned=pinned)
        host_depth = wp.empty(rays, dtype=wp.float32, device="cpu", pinned=pinned)
        host_invalid = wp.zeros(self._window_frames * len(cams), dtype=wp.int64, device="cpu", pinned=pinned)
        if dev.is_cuda:
            slot = _Slot(index, host_color, host_depth, wp.empty_like(host_color, device=dev),
                         wp.empty_like(host_depth, device=dev), wp.zeros_like(host_invalid, device=dev), host_invalid)
            slot.uploaded = wp.Event(dev, enable_timing=True)
            slot.upload_begin = wp.Event(dev, enable_timing=True)
            slot.consumed = wp.Event(dev)
            self.compute_stream.record_event(slot.consumed)  # nothing to wait for yet
            return slot
        return _Slot(index, host_color, host_depth, host_color, host_depth, host_invalid, host_invalid)

    def _stage_host(self, slot: _Slot, rng: range, parts: list[LightField]) -> LightField:
        """Copy the window's frames into the slot's host memory (by camera images, on the copy threads); the
        window as a LightField over that memory."""
        cams = self.cameras
        f_total = len(rng)
        rays = f_total * len(cams) * cams.height * cams.width
        color = slot.host_color.numpy()[:rays * 3].reshape(f_total, len(cams), cams.height, cams.width, 3)
        depth = slot.host_depth.numpy()[:rays].reshape(f_total, len(cams), cams.height, cams.width)
        jobs = []
        at = 0
        for part in parts:
            part_depth = part.require_depth(f"window of frames {rng.start}..{rng.stop - 1}")
            for f in range(part.num_frames):
                for c in range(part.num_cameras):
                    jobs.append((color[at + f, c], part.color[f, c]))
                    jobs.append((depth[at + f, c], part_depth[f, c]))
            at += part.num_frames
        if at != f_total:
            raise AssertionError(f"window {rng}: the source gave {at} frames")
        for _ in self._copy_pool.map(lambda job: np.copyto(job[0], job[1]), jobs):
            pass
        labels = None
        if self._layout[1]:
            labels = parts[0].labels if len(parts) == 1 else np.concatenate([p.labels for p in parts])
        return parts[0].restaged(color, depth, labels=labels, first_frame=rng.start)

    def _upload(self, slot: _Slot, frames: int) -> None:
        """The slot's host memory to the device on the copy stream, and its invalid rays counted there."""
        cams = self.cameras
        per_frame = len(cams) * cams.height * cams.width
        rays = frames * per_frame
        dev = self.device
        stream = self.copy_stream
        if stream is not None:
            stream.wait_event(slot.consumed)  # the slot's last window has been read by its transform
            stream.record_event(slot.upload_begin)
            wp.copy(slot.device_color, slot.host_color, count=rays * 3, stream=stream)
            wp.copy(slot.device_depth, slot.host_depth, count=rays, stream=stream)
        wp.launch(_zero_int64, dim=slot.invalid.shape[0], inputs=[slot.invalid], device=dev, stream=stream)
        chunk = _COUNT_CHUNK_CUDA if dev.is_cuda else cams.width
        threads = len(cams) * cams.height * -(-cams.width // chunk)
        for f in range(frames):
            wp.launch(key_kernels.count_invalid_rays, dim=threads,
                      inputs=[slot.device_depth[f * per_frame:(f + 1) * per_frame], cams.width, chunk, cams.height],
                      outputs=[slot.invalid[f * len(cams):(f + 1) * len(cams)]], device=dev, stream=stream)
        if stream is not None:
            wp.copy(slot.host_invalid, slot.invalid, stream=stream)
            stream.record_event(slot.uploaded)

    def _give_back(self, slot: _Slot) -> None:
        if slot.consumed is not None:
            self.compute_stream.record_event(slot.consumed)
        self._free.put(slot)

    # -- consumer -----------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[StagedWindow]:
        try:
            while True:
                t0 = time.perf_counter()
                item = self._ready.get() if self._thread is not None else self._stage_next()
                if item is _END:
                    return
                if isinstance(item, _Failure):
                    raise item.exc
                yield self._resident(item, time.perf_counter() - t0)
        finally:
            self.close()

    def _resident(self, staged: StagedWindow, waited: float) -> StagedWindow:
        """Wait for the window's upload on the host (its invalid counts are needed to size the transform) and
        on the compute stream; attach the device view."""
        slot = self._slots[staged.slot]
        dev = self.device
        lf = staged.lightfield
        if slot.uploaded is not None:
            wp.synchronize_event(slot.uploaded)
            self.compute_stream.wait_event(slot.uploaded)
            staged.seconds["upload"] = wp.get_event_elapsed_time(slot.upload_begin, slot.uploaded) / 1000.0
        else:
            staged.seconds["upload"] = 0.0
        staged.seconds["wait"] = waited
        counts = slot.host_invalid.numpy()[: lf.num_frames * lf.num_cameras].reshape(lf.num_frames, lf.num_cameras)
        lf.set_invalid_counts(counts.astype(np.int64))
        per_frame = lf.num_cameras * lf.height * lf.width
        frames = range(lf.num_frames)
        staged.resident = DeviceLightField(
            lightfield=lf, device=dev,
            depth=tuple(slot.device_depth[f * per_frame:(f + 1) * per_frame] for f in frames),
            color=tuple(slot.device_color[3 * f * per_frame:3 * (f + 1) * per_frame].reshape((per_frame, 3))
                        for f in frames),
            workspaces=self._workspaces, graphs=self.graphs)
        return staged

    # -- lifetime -----------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the producer (after the read it is in, if any), and free the threads, the slots (pinned and
        device memory), the shared transform workspaces and their CUDA graphs, and the source's reader."""
        if self._closed:
            return
        self._closed = True
        for _ in range(self.num_slots + 1):
            self._free.put(_STOP)
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        self._copy_pool.shutdown(wait=True)
        if self.copy_stream is not None:
            wp.synchronize_stream(self.copy_stream)
        if self.compute_stream is not None:
            wp.synchronize_stream(self.compute_stream)  # nothing in flight reads the slots any more
        self._slots.clear()
        self._workspaces.clear()
        for q in (self._free, self._ready):
            while not q.empty():
                q.get_nowait()
        self._parts.close()

    def __enter__(self) -> WindowStager:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@wp.kernel
def _zero_int64(a: wp.array(dtype=wp.int64)):
    a[wp.tid()] = wp.int64(0)


def nonblocking_stream(device: wp.context.Device) -> wp.Stream:
    """A CUDA stream that does not synchronise with the legacy default stream (``CU_STREAM_NON_BLOCKING``),
    made through the driver API and wrapped for Warp; Warp's own ``wp.Stream`` is blocking (see the module
    docstring). Falls back to a Warp stream where the driver library cannot be loaded."""
    import ctypes

    try:
        cuda = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return wp.Stream(device)
    handle = ctypes.c_void_p()
    ctx = ctypes.c_void_p(device.context)
    if cuda.cuCtxPushCurrent_v2(ctx) != 0:
        return wp.Stream(device)
    try:
        if cuda.cuStreamCreate(ctypes.byref(handle), 1) != 0:  # CU_STREAM_NON_BLOCKING
            return wp.Stream(device)
    finally:
        cuda.cuCtxPopCurrent_v2(ctypes.byref(ctypes.c_void_p()))
    stream = wp.Stream(device, cuda_stream=handle.value)
    stream.owner = True  # made here, so Warp destroys it with the object (it keeps foreign streams alive)
    return stream
