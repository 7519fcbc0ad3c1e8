"""Where a render puts the moving objects: their position error at any time against a ground-truth render.

Used to measure what sub-framed capture buys (paper section 4, fig. 10): the same animation captured
synchronously or with staggered trigger groups, rendered at sub-frame times, compared with the truth.

* :func:`object_lightfield` — a light field of the same geometry whose colour is an object mask (255 on
  the objects' pixels, 0 elsewhere, uint8): froxelized and rendered like the real colours, it renders the
  objects' mask as every froxel sees it (same splats, same time slices), so the mask shows where the
  renderer draws them.
* :func:`mask_error` — centroid distance (pixels) and intersection over union of a rendered and a true mask.
* :func:`moving_object_errors` — both, for a rendered animation (:class:`froxwarp.scenes.SceneRender`) seen
  from any camera at any times, against pyrender's truth at those times.

Masks are (H, W) bool. A rendered mask pixel is set where the rendered mask colour exceeds one half.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .lightfield import LightField

__all__ = ["mask_error", "moving_object_errors", "object_lightfield", "rendered_mask"]


def object_lightfield(lightfield: LightField, labels: np.ndarray, objects: Sequence[int]) -> LightField:
    """``lightfield``'s geometry with colour 255 (all channels) where ``labels`` (T, N, H, W) is one of
    ``objects``, 0 elsewhere (uint8, ``srgb``)."""
    labels = np.asarray(labels)
    if labels.shape != lightfield.shape:
        raise ValueError(f"labels have shape {labels.shape}; the light field's views are {lightfield.shape}")
    lightfield.require_depth("object_lightfield")
    mask = np.isin(labels, np.asarray(list(objects)))
    color = np.repeat((mask * np.uint8(255))[..., None], 3, axis=-1).astype(np.uint8)
    return LightField(lightfield.cameras, color, lightfield.depth, color_encoding="srgb",
                      frame_rate=lightfield.frame_rate, first_frame=lightfield.first_frame,
                      name=f"{lightfield.name} object mask")


def rendered_mask(color: np.ndarray) -> np.ndarray:
    """The mask of a render of an :func:`object_lightfield` (colour on 0–1): mean channel > 0.5."""
    return np.asarray(color, dtype=np.float32).mean(axis=-1) > 0.5


def mask_error(rendered: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    """Centroid distance in pixels (None when either mask is empty), IoU, and both masks' pixel counts."""
    rendered, truth = np.asarray(rendered, bool), np.asarray(truth, bool)
    if rendered.shape != truth.shape:
        raise ValueError(f"masks differ in shape: {rendered.shape} vs {truth.shape}")
    union = np.count_nonzero(rendered | truth)
    iou = np.count_nonzero(rendered & truth) / union if union else 1.0
    distance = None
    if rendered.any() and truth.any():
        distance = float(np.linalg.norm(_centroid(rendered) - _centroid(truth)))
    return {"centroid_px": distance, "iou": float(iou), "rendered_px": int(rendered.sum()), "truth_px": int(truth.sum())}


def moving_object_errors(video, objects: Sequence[str], target, times: Sequence[float], *,
                         holds: Sequence[bool | str] = ("latest",), device=None) -> dict[Any, list[dict[str, Any]]]:
    """Where ``target`` (a :class:`~froxwarp.cameras.Camera`) sees the objects named ``objects`` of the
    animation ``video`` (a :class:`froxwarp.scenes.SceneRender`) at recording times ``times`` (frames), rendered
    from its capture with each ``hold`` mode, against pyrender's truth: ``{hold: [mask_error per time]}``."""
    from .rendering import Renderer
    from .transform import froxelize

    ids = [video.material_id(name) for name in objects]
    field = froxelize(object_lightfield(video.lightfield, video.material_ids, ids), device=device)
    _, _, truth_ids = video.truth(target, times)
    renderer = Renderer(field)
    return {hold: [mask_error(rendered_mask(renderer.render(target, time=t, hold=hold).color),
                              np.isin(truth_ids[a], ids)) for a, t in enumerate(times)] for hold in holds}


def _centroid(mask: np.ndarray) -> np.ndarray:
    y, x = np.nonzero(mask)
    return np.array([x.mean(), y.mean()])
