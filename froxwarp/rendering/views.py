"""The renderer's entry points: one view, a field's original views, the back-transform to two-plane light fields."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..cameras import Camera
from ..field import FroxelField
from ..lightfield import LightField
from .renderer import Renderer
from .result import HOLE, RenderResult

__all__ = ["capture_time", "render", "render_views", "to_lightfield"]


def render(field: FroxelField, camera: Camera, *, time: float | None = None, **options) -> RenderResult:
    """Render one view of ``field`` from ``camera`` (any pinhole); options as :meth:`Renderer.render`."""
    return Renderer(field).render(camera, time=time, **options)


def capture_time(field: FroxelField, camera: int, frame: int) -> float:
    """A time (recording frames) whose slice is the one camera ``camera`` captured in recording frame ``frame``."""
    n = field.grid.time_subdivisions
    sub = int(np.floor(field.cameras.trigger_offsets[camera] * n + 1e-6))
    return (frame * n + sub + 0.5) / n


def render_views(
    field: FroxelField, *, frame: int | None = None, cameras=None, renderer: Renderer | None = None, **options
) -> list[RenderResult]:
    """Render the field's original views (capture cameras ``cameras``, default all) at recording frame ``frame``
    (default: the field's first frame).

    Each camera is rendered at its own capture time of that frame (sub-framed arrays: its trigger slice,
    with the other groups held). Options as :meth:`Renderer.render`.
    """
    renderer = renderer or Renderer(field)
    first = field.first_frame
    frame = first if frame is None else int(frame)
    if not first <= frame < first + field.num_frames:
        raise IndexError(f"frame {frame} out of range (field holds frames {first}..{first + field.num_frames - 1})")
    ids = range(len(field.cameras)) if cameras is None else cameras
    return [
        renderer.render(field.cameras[k], time=capture_time(field, k, frame), **options) for k in ids
    ]


def to_lightfield(field: FroxelField, *, frames=None, **options) -> LightField:
    """Back-transform to the two-plane parameterisation P(s, t, u, v): all original views, all frames (or the
    recording frames ``frames``).

    Colour comes back in the field's colour dtype (uint8 rounded from the 0–1 render) and encoding; depth is the
    rendered planar depth, NaN where a pixel was not covered (marks it as an invalid ray). For a full
    field every valid ray returns to its own pixel with its own colour and depth (lossless).
    """
    renderer = Renderer(field)
    frames = range(field.first_frame, field.first_frame + field.num_frames) if frames is None else list(frames)
    dtype = {wp.uint8: np.uint8, wp.float16: np.float16}.get(field.ray_color.dtype, np.float32)
    cams = field.cameras
    color = np.zeros((len(frames), len(cams), cams.height, cams.width, 3), dtype=dtype)
    depth = np.full((len(frames), len(cams), cams.height, cams.width), np.nan, dtype=np.float32)
    for a, frame in enumerate(frames):
        for k, res in enumerate(render_views(field, frame=frame, renderer=renderer, **options)):
            covered = res.mask != HOLE
            if dtype == np.uint8:
                color[a, k] = res.color_uint8()
            else:
                color[a, k] = np.maximum(res.color, 0).astype(dtype)
            color[a, k][~covered] = 0
            depth[a, k][covered] = res.depth[covered]
    return LightField(cams, color, depth, color_encoding=field.color_encoding, frame_rate=field.frame_rate,
                      first_frame=frames[0] if len(frames) else 0, name="two-plane from froxels")
