"""Warp device selection, dtype mapping and stage timing shared by the host modules."""

from __future__ import annotations

import contextlib
import time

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


def to_device(array: np.ndarray, dtype, device: wp.context.Device) -> wp.array:
    """A Warp view of ``array`` (zero-copy on the CPU device, one upload on CUDA)."""
    array = np.ascontiguousarray(array)
    if device.is_cpu:
        return wp.array(array, dtype=dtype, device=device, copy=False)
    return wp.array(array, dtype=dtype, device=device)


class StageTimer:
    """Wall time per pipeline stage in seconds; synchronises the device at stage ends when enabled."""

    def __init__(self, device: wp.context.Device, enabled: bool):
        self.device = device
        self.enabled = enabled
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def stage(self, name: str):
        if not self.enabled:
            yield
            return
        wp.synchronize_device(self.device)
        start = time.perf_counter()
        yield
        wp.synchronize_device(self.device)
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start
