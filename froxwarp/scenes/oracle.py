"""Exact depth oracle for scene fixtures: ray-cast the scene triangles with Warp (``wp.Mesh``).

The rasteriser's depth is quantised (24-bit depth buffer) and its silhouettes depend on its coverage
rules; the ray-cast gives planar depth to float32 precision through exact pixel centres, so tests can
measure the renderer instead of trusting it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..cameras import Camera
from . import _raycast
from ._scene import SceneMeshes

__all__ = ["RaycastOracle", "oracle_depth"]


class RaycastOracle:
    """Ray-casts one set of world triangles for any number of cameras (the BVH is built once).

    Args:
        meshes: world triangles (e.g. :meth:`SceneRender.meshes` or :meth:`Scene.meshes`).
        device: Warp device (default: Warp's default device).
        max_depth: rays end after this planar depth in metres (misses report ``inf``).
    """

    def __init__(self, meshes: SceneMeshes, *, device=None, max_depth: float = 1.0e4):
        self.meshes = meshes
        self.device = wp.get_device(device)
        self.max_depth = float(max_depth)
        self._points = wp.array(np.ascontiguousarray(meshes.vertices, dtype=np.float32), dtype=wp.vec3, device=self.device)
        self._indices = wp.array(np.ascontiguousarray(meshes.faces, dtype=np.int32).ravel(), dtype=wp.int32, device=self.device)
        self._mesh = wp.Mesh(points=self._points, indices=self._indices)

    def raycast(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """Planar depth (H, W) float32 metres (``inf`` = miss) and material id (H, W) uint16 (0 = miss)."""
        shape = (camera.height, camera.width)
        depth = wp.empty(shape, dtype=float, device=self.device)
        face = wp.empty(shape, dtype=wp.int32, device=self.device)
        wp.launch(
            _raycast.raycast_planar_depth,
            dim=shape,
            inputs=[
                self._mesh.id,
                wp.vec3(*camera.position.astype(np.float32)),
                wp.mat33(*camera.rotation.astype(np.float32).ravel()),
                float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy),
                self.max_depth,
            ],
            outputs=[depth, face],
            device=self.device,
        )
        face_np = face.numpy()
        ids = np.where(face_np >= 0, self.meshes.face_material_ids[np.maximum(face_np, 0)], 0).astype(np.uint16)
        return depth.numpy(), ids

    def depth(self, camera: Camera) -> np.ndarray:
        """Planar depth (H, W) float32 in metres through the pixel centres; ``inf`` where the ray misses."""
        return self.raycast(camera)[0]


def oracle_depth(meshes: SceneMeshes, camera: Camera, *, device=None) -> np.ndarray:
    """Planar depth (H, W) float32 metres of ``camera`` by ray-casting ``meshes``; ``inf`` for a miss.

    For many cameras of one scene, build a :class:`RaycastOracle` once instead.
    """
    return RaycastOracle(meshes, device=device).depth(camera)
