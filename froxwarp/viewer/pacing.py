"""Render sizes picked from measured render times, so the viewer stays fluid on the device at hand.

A render's time grows with the froxels drawn (fixed for a field, a mode and a time window) and with the
pixels written: ``t(p) ≈ k · (a + b · p)`` seconds for ``p`` pixels. :class:`RenderPacer` fits ``a`` and ``b``
per render key (the shown field and splat mode) from two timed calibration renders at different sizes, and
tracks ``k`` — how much slower or faster the renders actually run now (other work on the device, another
camera pose) — as a moving average of measured / predicted time over every render. The size for a time budget
``T`` is then ``p = (T / k − a) / b`` pixels, clamped to ``[min_pixels, the client's canvas]``; when even the
smallest image misses the budget (``k · a > T``: the froxels alone cost more), the smallest is used.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Hashable

__all__ = ["RenderModel", "RenderPacer", "scaled_size"]


@dataclasses.dataclass
class RenderModel:
    """``t(p) = load · (fixed + per_pixel · p)`` seconds for ``p`` pixels; ``samples`` renders measured."""

    fixed: float
    per_pixel: float
    load: float = 1.0
    samples: int = 0

    def seconds(self, pixels: float) -> float:
        return self.load * (self.fixed + self.per_pixel * pixels)

    def pixels_within(self, seconds: float) -> float:
        """Most pixels a render of ``seconds`` affords (0 when the fixed cost alone exceeds it; inf when pixels
        cost nothing measurable)."""
        room = seconds / max(self.load, 1e-9) - self.fixed
        if room <= 0:
            return 0.0
        return math.inf if self.per_pixel <= 0 else room / self.per_pixel


def scaled_size(width: int, height: int, pixels: float, *, multiple: int = 8) -> tuple[int, int]:
    """The size of aspect ``width / height`` with about ``pixels`` pixels (at most ``width × height``), the
    width rounded down to a multiple of ``multiple`` (fewer scratch reallocations), at least ``multiple``."""
    width, height = max(1, int(width)), max(1, int(height))
    scale = min(1.0, math.sqrt(max(pixels, 1.0) / (width * height)))
    w = width if scale >= 1.0 else max(multiple, int(width * scale) // multiple * multiple)
    h = max(1, round(w * height / width))
    return min(w, width), min(h, height)


class RenderPacer:
    """Per-key render-time models and the sizes they give (module doc).

    Args:
        min_pixels: the smallest image rendered (pixels), whatever the budget.
        smoothing: weight of the newest render in the moving average of the load factor (0–1).
    """

    def __init__(self, *, min_pixels: int = 96 * 60, smoothing: float = 0.3):
        self.min_pixels = int(min_pixels)
        self.smoothing = float(smoothing)
        self.models: dict[Hashable, RenderModel] = {}

    def calibrated(self, key: Hashable) -> bool:
        return key in self.models

    def calibrate(self, key: Hashable, render: Callable[[int, int], float], width: int, height: int) -> RenderModel:
        """Fit the model of ``key`` from ``render(w, h) → seconds`` at a small and at the full ``width ×
        height`` size (after one untimed warm-up render that loads kernels and allocates scratch)."""
        small = scaled_size(width, height, self.min_pixels)
        large = (width, height) if width * height >= 4 * small[0] * small[1] else scaled_size(
            width * 4, height * 4, 16 * small[0] * small[1])
        render(*small)
        t_small = min(render(*small), render(*small))
        t_large = render(*large)
        p_small, p_large = small[0] * small[1], large[0] * large[1]
        per_pixel = max(0.0, (t_large - t_small) / max(1, p_large - p_small))
        model = RenderModel(fixed=max(0.0, t_small - per_pixel * p_small), per_pixel=per_pixel, samples=3)
        self.models[key] = model
        return model

    def record(self, key: Hashable, pixels: int, seconds: float) -> None:
        """Account a measured render of ``pixels`` pixels that took ``seconds``."""
        model = self.models.get(key)
        if model is None:  # no calibration: everything is per pixel (a conservative guess)
            self.models[key] = RenderModel(fixed=0.0, per_pixel=seconds / max(1, pixels), samples=1)
            return
        predicted = max(model.fixed + model.per_pixel * pixels, 1e-9)
        ratio = min(max(seconds / predicted, 0.05), 20.0)
        model.load = (1.0 - self.smoothing) * model.load + self.smoothing * ratio
        model.samples += 1

    def size_for(self, key: Hashable, seconds: float, width: int, height: int) -> tuple[int, int]:
        """The render size for a budget of ``seconds`` with a client canvas of ``width × height`` pixels (the
        full canvas when ``key`` has no model yet)."""
        model = self.models.get(key)
        if model is None:
            return int(width), int(height)
        pixels = max(float(self.min_pixels), min(model.pixels_within(seconds), float(width * height)))
        return scaled_size(width, height, pixels)

    def describe(self) -> dict[str, dict[str, float]]:
        """The models, JSON-ready (seconds, seconds per megapixel)."""
        return {str(k): {"fixed_seconds": m.fixed, "seconds_per_megapixel": m.per_pixel * 1e6, "load": m.load,
                         "samples": m.samples} for k, m in self.models.items()}
