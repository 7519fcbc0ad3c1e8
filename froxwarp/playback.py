"""Playing back a light-field video's reduced windows: :class:`WindowedVideo` renders any (pose, time).

The player sits below the streaming pipeline (:mod:`froxwarp.video`, which produces the windows) and the
stores that hold them (:mod:`froxwarp.io.zarr_store`'s ``StoreVideo`` loads them on demand); it needs only
the fields and the renderer.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .cameras import Camera
from .field import FroxelField
from .rendering import Renderer, RenderResult

__all__ = ["WindowedVideo"]


class WindowedVideo:
    """Reduced windows of a video (e.g. from :func:`froxwarp.video.stream`), rendered at any (pose, time).

    ``render(camera, time=t)`` uses the window whose frames hold ``t`` and whose centre is nearest to it
    (with overlapping windows: the one that sees most of ``t``'s neighbourhood).
    """

    def __init__(self, fields: Iterable[FroxelField]):
        self.fields = sorted(fields, key=lambda f: f.first_frame)
        if not self.fields:
            raise ValueError("WindowedVideo needs at least one field")
        self._renderers: dict[int, Renderer] = {}

    @property
    def frames(self) -> range:
        return range(self.fields[0].first_frame, max(f.first_frame + f.num_frames for f in self.fields))

    def field_at(self, time: float) -> FroxelField:
        """The window used for ``time`` (recording frames)."""
        holding = [f for f in self.fields if f.first_frame <= time < f.first_frame + f.num_frames]
        if not holding:
            raise ValueError(f"time {time} is outside the video's frames {self.frames.start}..{self.frames.stop}")
        return min(holding, key=lambda f: (abs(f.first_frame + f.num_frames / 2 - time), f.first_frame))

    def render(self, camera: Camera, *, time: float, **options: Any) -> RenderResult:
        field = self.field_at(time)
        renderer = self._renderers.setdefault(id(field), Renderer(field))
        return renderer.render(camera, time=time, **options)

    @property
    def nbytes(self) -> int:
        return sum(f.nbytes for f in self.fields)
