"""Warp device selection, dtype mapping, stage timing and the machine description shared by the host modules."""

from __future__ import annotations

import contextlib
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable, Iterable
from typing import Any, TextIO

import numpy as np
import warp as wp

_WARP_COLOR_DTYPES = {np.dtype(np.uint8): wp.uint8, np.dtype(np.float16): wp.float16, np.dtype(np.float32): wp.float32}


def resolve_device(device: str | wp.context.Device | None) -> wp.context.Device:
    """A Warp device: the given one, or CUDA when present, else the CPU."""
    wp.init()
    if device is None:
        return wp.get_device("cuda:0" if wp.get_cuda_device_count() > 0 else "cpu")
    try:
        return wp.get_device(device)
    except Exception as exc:  # Warp raises several types for unknown devices
        raise ValueError(f"unknown or unavailable Warp device {device!r}: {exc}") from exc


def warp_color_dtype(dtype: np.dtype):
    try:
        return _WARP_COLOR_DTYPES[np.dtype(dtype)]
    except KeyError:
        raise ValueError(f"unsupported colour dtype {dtype}; use uint8, float16 or float32") from None


#: CPU arrays of at least this many bytes are advised onto transparent huge pages (:func:`empty`).
HUGE_PAGE_MIN_BYTES = 4 << 20
_MADV_HUGEPAGE = 14  # Linux <sys/mman.h>
_PAGE = 4096
_MADVISE = None


def _advise_huge_pages(ptr: int, nbytes: int) -> None:
    """``madvise(MADV_HUGEPAGE)`` over the whole pages of ``[ptr, ptr + nbytes)``; a no-op where there is no
    Linux libc (or transparent huge pages are off: the call then fails and nothing changes)."""
    global _MADVISE
    if _MADVISE is None:
        try:
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
            _MADVISE = libc.madvise
        except (OSError, AttributeError):
            _MADVISE = False
    begin = -(-ptr // _PAGE) * _PAGE
    end = (ptr + nbytes) // _PAGE * _PAGE
    if _MADVISE and end > begin:
        _MADVISE(begin, end - begin, _MADV_HUGEPAGE)


def empty(shape, dtype, device: wp.context.Device) -> wp.array:
    """``wp.empty`` that puts a large CPU array on transparent huge pages (Linux ``madvise``): the first touch
    of a fresh 4 KiB-paged array costs a page fault per page, which made up a third of a CPU transform's
    time (docs/DEVELOPING.md). Contents are undefined, as with ``wp.empty``."""
    array = wp.empty(shape, dtype=dtype, device=device)
    if device.is_cpu and array.capacity >= HUGE_PAGE_MIN_BYTES:
        _advise_huge_pages(array.ptr, array.capacity)
    return array


def available_memory(device: wp.context.Device | None = None) -> int | None:
    """Bytes the job may still allocate: free memory of a CUDA device, else the host's ``MemAvailable``
    (Linux), else None (unknown: no check)."""
    if device is not None and getattr(device, "is_cuda", False):
        try:
            return int(device.free_memory) or None
        except Exception:  # noqa: BLE001 - a driver that cannot tell
            return None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def synchronize_stream(device: wp.context.Device) -> None:
    """Wait for the work on ``device``'s current stream (a no-op on the CPU). Unlike
    ``wp.synchronize_device`` it does not wait for other streams — e.g. the copy stream uploading the next
    window of a video (:mod:`froxwarp.streaming`) while this one computes."""
    if device.is_cuda:
        wp.synchronize_stream(wp.get_stream(device))


def to_device(array: np.ndarray, dtype, device: wp.context.Device) -> wp.array:
    """A Warp view of ``array`` (zero-copy on the CPU device, one upload on CUDA)."""
    array = np.ascontiguousarray(array)
    if device.is_cpu:
        return wp.array(array, dtype=dtype, device=device, copy=False)
    return wp.array(array, dtype=dtype, device=device)


class StageTimer:
    """Seconds per pipeline stage, two ways (both off unless ``enabled``):

    * :meth:`stage` — a context manager timing wall seconds, the device synchronised at both ends (host
      pipelines: transform, CLI stages); results in :attr:`seconds`.
    * :meth:`mark` — a mark at the end of each stage, without synchronising: a CUDA event on a GPU, the
      wall clock on the CPU (where launches are synchronous); :meth:`marked_seconds` reads the GPU time
      between marks once, at the end (renderers).

    ``log``: a text stream for one line per stage and for progress bars (None: silent). ``bars``: draw
    progress bars on it (default: only when it is a terminal, so redirected logs get the stage lines without
    bar redraws). ``device`` may be None (no synchronisation) and set later, once a device is chosen.
    """

    def __init__(self, device: wp.context.Device | None = None, enabled: bool = True, *, log: TextIO | None = None,
                 bars: bool | None = None):
        self.device = device
        self.enabled = enabled
        self.stream = log
        self.bars = log is not None and (_is_terminal(log) if bars is None else bool(bars))
        self.seconds: dict[str, float] = {}
        self._marks: list[tuple[str, Any]] = []
        if enabled and device is not None:
            self.mark("start")

    def mark(self, name: str) -> None:
        """End the stage ``name`` here (see the class docstring)."""
        if not self.enabled:
            return
        if self.device is not None and self.device.is_cuda:
            event = wp.Event(self.device, enable_timing=True)
            wp.record_event(event)
            self._marks.append((name, event))
        else:
            self._marks.append((name, time.perf_counter()))

    def marked_seconds(self) -> dict[str, float] | None:
        """{stage: seconds} between the marks, plus ``total``; None when not enabled."""
        if not self.enabled:
            return None
        cuda = self.device is not None and self.device.is_cuda
        if cuda:
            wp.synchronize_device(self.device)
        out: dict[str, float] = {}
        for (_, a), (name, b) in zip(self._marks, self._marks[1:]):
            out[name] = out.get(name, 0.0) + (wp.get_event_elapsed_time(a, b) / 1000.0 if cuda else b - a)
        out["total"] = sum(out.values())
        return out

    def log(self, message: str) -> None:
        """Write ``message`` as one line to the log stream, if any."""
        if self.stream is not None:
            print(message, file=self.stream, flush=True)

    def progress(self, iterable: Iterable | None = None, *, desc: str, total: int | None = None, unit: str = "it"):
        """A tqdm progress bar on the log stream (disabled without one, or unless :attr:`bars`)."""
        from tqdm.auto import tqdm

        return tqdm(iterable, desc=desc, total=total, unit=unit, disable=not self.bars, file=self.stream,
                    leave=False, dynamic_ncols=True)

    @contextlib.contextmanager
    def stage(self, name: str, message: str | None = None):
        """Add the stage's wall seconds to ``seconds[name]``; log ``message`` before and with the time after."""
        if not self.enabled:
            yield
            return
        if message:
            self.log(f"{message} ...")
        self._sync()
        start = time.perf_counter()
        yield
        self._sync()
        seconds = time.perf_counter() - start
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        if message:
            self.log(f"{message}: {seconds:.2f} s")

    def _sync(self) -> None:
        if self.device is not None:
            synchronize_stream(self.device)


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def median_seconds(fn: Callable[[], Any], repeats: int, device: wp.context.Device) -> tuple[float, Any]:
    """Median wall seconds of ``repeats`` synchronised calls of ``fn`` and the last call's result."""
    timer = StageTimer(device)
    out = None
    for i in range(repeats):
        with timer.stage(str(i)):
            out = fn()
    return statistics.median(timer.seconds.values()), out


def describe_machine(device: str | wp.context.Device | None) -> dict[str, Any]:
    """The software, CPU and device that produced a result (versions, platform, CPU model, GPU name)."""
    from ._version import __version__

    d = resolve_device(device)
    info: dict[str, Any] = {
        "froxwarp": __version__, "warp": wp.__version__, "numpy": np.__version__,
        "python": platform.python_version(), "platform": platform.platform(), "device": str(d),
        "device_name": d.name, "cpu": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as f:
            model = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        info["cpu"] = model[0] if model else info["cpu"]
    except OSError:
        pass
    if d.is_cuda:
        try:
            info["gpu"] = subprocess.run(["nvidia-smi", "--query-gpu=name,memory.total,driver_version",
                                          "--format=csv,noheader"], capture_output=True, text=True).stdout.strip()
        except OSError:
            info["gpu"] = d.name
    return info
