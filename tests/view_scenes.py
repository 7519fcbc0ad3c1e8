"""Light fields whose colour depends on the viewing camera, so that rendering with the wrong camera
weights gives measurably wrong colour (issue 16: "render tests that can fail").

* :func:`glossy_lightfield` — the layered planes of :mod:`render_scenes` where three surfaces are glossy:
  their colour adds a linear ramp in ``s``, the point where the ray from the surface point through the
  viewer's centre crosses the array plane z = 0 (the two-plane (s, t) coordinate of the ray; ``s`` is the
  camera centre for a camera in the array plane). Neighbouring cameras of the 4×4 array (4.7 cm apart)
  see a glossy point up to 31 levels apart (2.6 × 0.047 × 255). Two matte surfaces carry *glints*: cameras 0 and 15 see them
  80 levels brighter (one outlier ray per froxel, the case an adaptive reduction keeps beside a synthetic
  ray). :func:`glossy_truth` ray-casts any camera (glints only for the glinting capture cameras).
* :func:`camera_colour_plane` — a fronto-parallel plane that each capture camera sees in one flat colour of
  its own, so a render's colour *is* its blend of camera weights; :func:`ulr_weights_numpy` is the
  unstructured-lumigraph rule written out in float64 (the oracle of those weights).
"""

from __future__ import annotations

import functools

import numpy as np
from render_scenes import layered_planes, ray_cast, small_array

import froxwarp as fw
from froxwarp.color import to_uint8

#: Glossy view term per colour channel: d(colour 0–1) / d(s_x, s_y) per metre of array-plane position.
GLOSS_SLOPE = np.array([[2.6, 0.0], [0.0, -2.6], [1.8, 1.8]])
#: Quads (of :func:`render_scenes.layered_planes`) that are glossy, and those that glint for GLINT_CAMERAS.
GLOSSY_QUADS = (0, 2, 5)
GLINT_QUADS = (1, 4)
GLINT_CAMERAS = (0, 15)
GLINT = 80.0 / 255.0


def array_plane_crossing(camera: fw.Camera, depth: np.ndarray) -> np.ndarray:
    """(H, W, 2): where the ray from each pixel's scene point through the camera centre crosses z = 0
    (background pixels: the camera's own line of sight, continued to z = 0)."""
    c = camera.position
    pix = camera.pixel_grid()
    ones = np.ones(pix.shape[:2] + (1,))
    d = (np.concatenate([pix, ones], axis=-1) @ np.linalg.inv(camera.K).T) @ camera.rotation.T
    far = ~np.isfinite(depth)
    p = c + np.where(far, 1.0, depth)[..., None] * d
    direction = np.where(far[..., None], d, c - p)  # from the point towards the camera (any scale)
    lam = np.where(np.abs(direction[..., 2]) > 1e-12, -p[..., 2] / np.where(direction[..., 2] == 0, 1, direction[..., 2]),
                   0.0)
    s = p + lam[..., None] * direction
    s_far = c[:2] - d[..., :2] * (c[2] / d[..., 2])[..., None]
    return np.where(far[..., None], s_far, s[..., :2])


def glossy_colour(camera: fw.Camera, quads, *, glint: bool) -> tuple[np.ndarray, np.ndarray]:
    """(colour (H, W, 3) float64 0–1, planar depth) of ``camera``: texture + gloss ramp (+ glints)."""
    color, depth, qid = ray_cast(camera, quads)
    s = array_plane_crossing(camera, depth)
    glossy = np.isin(qid, GLOSSY_QUADS)
    color = color + glossy[..., None] * (s @ GLOSS_SLOPE.T)
    if glint:
        color = color + np.isin(qid, GLINT_QUADS)[..., None] * GLINT
    return np.clip(color, 0.0, 1.0), depth


@functools.lru_cache(maxsize=None)
def glossy_lightfield() -> tuple[fw.CameraArray, list, fw.LightField]:
    """(cameras, quads, light field): 4×4 cameras at 96×64 px (:func:`render_scenes.small_array`)."""
    cams = small_array()
    quads = layered_planes()
    colors, depths = [], []
    for cam in cams:
        col, dep = glossy_colour(cam, quads, glint=cam.index in GLINT_CAMERAS)
        colors.append(to_uint8(col))
        depths.append(dep)
    return cams, quads, fw.LightField(cams, np.stack(colors), np.stack(depths), name="glossy planes")


def glossy_truth(camera: fw.Camera, quads) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth of any camera (no glints: they belong to capture cameras 0 and 15), quantised like the
    captures: (colour float32 0–1, planar depth)."""
    col, dep = glossy_colour(camera, quads, glint=False)
    return to_uint8(col).astype(np.float32) / 255.0, dep


def glossy_mask(camera: fw.Camera, quads) -> np.ndarray:
    """Pixels of ``camera`` on a glossy surface."""
    return np.isin(ray_cast(camera, quads)[2], GLOSSY_QUADS)


# -- camera weights -------------------------------------------------------------------------------------------
def camera_colours(n: int) -> np.ndarray:
    """(n, 3) uint8: a distinct flat colour per capture camera, spread over 0–255 in every channel."""
    k = np.arange(n)
    return np.stack([20 + 14 * k, 235 - 13 * k, (40 + 97 * k) % 200 + 30], axis=1).astype(np.uint8)


def camera_colour_plane(*, depth: float = 1.88, rows: int = 4, cols: int = 4) -> fw.LightField:
    """A fronto-parallel plane at ``depth`` metres (2 px of disparity between neighbours: every camera's
    ray lattice lands on whole target pixels) that camera k sees in :func:`camera_colours` ``[k]``."""
    cams = small_array(rows, cols)
    colours = camera_colours(cams.num_cameras)
    color = np.broadcast_to(colours[:, None, None, :], (cams.num_cameras, cams.height, cams.width, 3))
    return fw.LightField(cams, np.ascontiguousarray(color)[None], np.full((1, cams.num_cameras, cams.height,
                                                                           cams.width), depth, np.float32))


def ulr_weights_numpy(camera_xy: np.ndarray, s: np.ndarray, k: int = 4) -> np.ndarray:
    """Unstructured-lumigraph weights (float64) of the cameras at ``camera_xy`` (N, 2) for array-plane
    points ``s`` (..., 2): the k nearest get ``max(0, 1 − d/d_(k+1)) / d``, normalised; others 0."""
    d = np.linalg.norm(s[..., None, :] - camera_xy, axis=-1)  # (..., N)
    order = np.sort(d, axis=-1)
    threshold = order[..., k] if d.shape[-1] > k else np.full(d.shape[:-1], np.inf)
    near = d <= order[..., k - 1:k]
    w = np.where(near, np.maximum(0.0, 1.0 - d / threshold[..., None]) / np.maximum(d, 1e-30), 0.0)
    return w / w.sum(axis=-1, keepdims=True)
