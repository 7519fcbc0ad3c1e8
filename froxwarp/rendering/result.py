"""What every stage of a render shares: the result type, the coverage mask values, the target's projection, ray
colours as vectors, the target's capture camera and the ULR weights of a set of cameras (the renderer's rule)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import warp as wp

from .._device import StageTimer, resolve_device
from ..cameras import Camera
from ..color import to_uint8
from ..kernels import ulr as ulr_kernels

__all__ = ["EYE3", "FILLED", "HOLE", "MODES", "SPLATTED", "RenderResult", "color_rows", "homogeneous_projection",
           "match_capture_camera", "ulr_weights"]

#: The render modes (:meth:`Renderer.render`): exact rays, one splat per froxel, one pixel per froxel (preview).
MODES = ("rays", "froxels", "points")
#: Coverage mask values.
HOLE, SPLATTED, FILLED = 0, 1, 2
EYE3 = np.eye(3)


def ulr_weights(distances: np.ndarray, k: int, *, eps: float, device=None) -> tuple[np.ndarray, np.ndarray]:
    """Unstructured-lumigraph weights of cameras at ``distances`` (metres) from a target, by the splatting
    kernels' rule (:mod:`froxwarp.kernels.ulr`): ((threshold, Σ, nearest distance), normalised weight per
    camera, zero outside the ``k`` nearest; a distance ≤ ``eps`` takes that camera alone)."""
    dev = resolve_device(device)
    d = np.asarray(distances, dtype=np.float32).reshape(-1)
    global_w = wp.empty(1, dtype=wp.vec3, device=dev)
    weights = wp.empty(max(1, d.size), dtype=wp.float32, device=dev)
    wp.launch(ulr_kernels.weights_of_distances, dim=1,
              inputs=[wp.array(d, dtype=wp.float32, device=dev), int(k), float(eps)], outputs=[global_w, weights],
              device=dev)
    return global_w.numpy()[0], weights.numpy()[: d.size]


@dataclasses.dataclass(eq=False)
class RenderResult:
    """One rendered view. Arrays stay on the render device; the numpy properties copy once and cache.

    Attributes:
        camera: the target camera.
        color_array: (H, W) ``wp.vec3`` colour on the 0–1 scale of the source (HDR may exceed 1).
        depth_array: (H, W) float32 planar depth in metres along the target's axis; ``inf`` where
            uncovered or background.
        mask_array: (H, W) uint8 coverage: 0 hole, 1 splatted, 2 hole-filled.
        timings: seconds per stage (``time_stages=True``) plus ``total``; None otherwise.
        info: froxel range, time window, matched capture camera, options.
    """

    camera: Camera
    color_array: wp.array
    depth_array: wp.array
    mask_array: wp.array
    timings: dict[str, float] | None = None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    _cache: dict[str, np.ndarray] = dataclasses.field(default_factory=dict, repr=False)

    def _np(self, name: str) -> np.ndarray:
        if name not in self._cache:
            self._cache[name] = getattr(self, name + "_array").numpy()
        return self._cache[name]

    @property
    def color(self) -> np.ndarray:
        """(H, W, 3) float32."""
        return self._np("color")

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 metres (inf: uncovered or background)."""
        return self._np("depth")

    @property
    def mask(self) -> np.ndarray:
        """(H, W) uint8: 0 hole, 1 splatted, 2 hole-filled."""
        return self._np("mask")

    @property
    def coverage(self) -> float:
        """Fraction of pixels splatted or filled."""
        return float(np.count_nonzero(self.mask)) / self.mask.size

    @property
    def num_holes(self) -> int:
        return int(np.count_nonzero(self.mask == HOLE))

    def color_uint8(self) -> np.ndarray:
        """Colour as 8-bit (rounded, clipped to 0–255)."""
        return to_uint8(self.color)

    @classmethod
    def of(cls, camera: Camera, images, stages: StageTimer, info: dict[str, Any]) -> RenderResult:
        """The result of a render into ``images`` (:class:`froxwarp.kernels.image.ImageArrays`)."""
        return cls(camera, images.color, images.depth, images.mask, timings=stages.marked_seconds(), info=info)


def homogeneous_projection(K_src: np.ndarray, R_src: np.ndarray, C_src: np.ndarray, target: Camera) -> np.ndarray:
    """3×4 matrix taking a source pinhole's homogeneous point ``(u, v, 1, 1/z)`` to the target's
    homogeneous pixel ``p`` (``u_t = p0/p2``, ``v_t = p1/p2``, ``1/z_t = (1/z)/p2``); float64.

    ``K_src, R_src, C_src``: source intrinsics, camera-to-world rotation and centre.
    """
    a = np.hstack([np.asarray(R_src, np.float64) @ np.linalg.inv(K_src),
                   (np.asarray(C_src, np.float64) - target.position)[:, None]])
    return target.K @ target.rotation.T @ a


def color_rows(ray_color: wp.array) -> wp.array:
    """A field's (rays, 3) colours as one 3-vector per ray, sharing their memory (a contiguous copy when they are
    not contiguous): the splat and resolve kernels read a ray's colour with one index."""
    vec = wp.types.vector(3, ray_color.dtype)
    if ray_color.shape[0] == 0:
        return wp.empty(0, dtype=vec, device=ray_color.device)
    if not ray_color.is_contiguous:
        ray_color = wp.clone(ray_color)
    rows = wp.array(ptr=ray_color.ptr, dtype=vec, shape=(ray_color.shape[0],), device=ray_color.device, copy=False)
    rows._ref = ray_color  # the view does not own its memory: keep the colours alive with it
    return rows


def match_capture_camera(camera: Camera, cameras) -> int:
    """Index of the capture camera the target coincides with (pose, intrinsics, size), else −1; of several at one
    pose (duplicate positions), the target's own ``index`` when it is one of them."""
    if camera.width != cameras.width or camera.height != cameras.height:
        return -1
    if float(np.abs(camera.rotation - EYE3).max()) > 1e-12:
        return -1
    tol = 1e-9 * max(1.0, float(np.abs(cameras.positions).max(initial=0.0)))
    d = np.abs(cameras.positions - camera.position).max(axis=1)
    matches = []
    for k in np.flatnonzero(d <= tol):
        intr = np.array([cameras.fx[k], cameras.fy[k], cameras.cx[k], cameras.cy[k]])
        mine = np.array([camera.fx, camera.fy, camera.cx, camera.cy])
        if np.all(np.abs(intr - mine) <= 1e-9 * np.maximum(1.0, np.abs(intr))):
            matches.append(int(k))
    return camera.index if camera.index in matches else (matches[0] if matches else -1)


