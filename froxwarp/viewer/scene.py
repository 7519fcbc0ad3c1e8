"""What the viewer draws, in numpy only (no viser): camera conversions, froxel point clouds, display colours.

Conventions. The viewer's world **is** froxwarp's world (OpenCV array frame: x right, y down, z forward,
metres; the array in the plane z = 0): the viser scene is told that up is −y
(``scene.set_up_direction("-y")``), which only turns the browser's orbit controls and lighting, not the
coordinates. viser's cameras follow OpenCV too: a client camera is ``T_world_camera`` = (``wxyz``, ``position``)
with +z forward, +x right, +y down, and ``fov`` is the **vertical** field of view in radians. So a viser camera
becomes a froxwarp :class:`~froxwarp.cameras.Camera` with ``rotation = R(wxyz)`` (camera-to-world, columns =
camera axes), the same position, square pixels ``fx = fy = (h / 2) / tan(fov / 2)`` and the principal point at
the image centre ``((w − 1) / 2, (h − 1) / 2)`` (pixel centres at integers). Quaternions are (w, x, y, z),
Hamilton convention, as viser's.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..cameras import Camera
from ..color import srgb_encode, to_uint8

__all__ = [
    "CLASS_COLORS",
    "COLOR_BY",
    "PointCloud",
    "camera_from_viser",
    "display_uint8",
    "froxel_points",
    "rotation_from_wxyz",
    "vertical_fov",
    "viser_pose",
    "wxyz_from_rotation",
]

#: Point colourings: the froxel's mean colour, its surface class, how many cameras see it, its colour spread.
COLOR_BY = ("mean colour", "class", "camera count", "spread")
#: RGB (0–255) of each :class:`~froxwarp.FroxelClass` value: undetermined, lambertian, outlier, non-lambertian.
CLASS_COLORS = np.array([[150, 150, 150], [60, 150, 230], [250, 170, 30], [220, 40, 90]], dtype=np.uint8)


def rotation_from_wxyz(wxyz) -> np.ndarray:
    """3×3 rotation matrix of a (w, x, y, z) quaternion (normalised first), float64."""
    w, x, y, z = np.asarray(wxyz, dtype=np.float64) / np.linalg.norm(wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def wxyz_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """(w, x, y, z) quaternion with w ≥ 0 of a 3×3 rotation matrix (Shepperd's method), float64."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def vertical_fov(camera: Camera) -> float:
    """Vertical field of view of ``camera`` in radians: 2 · atan((h / 2) / fy)."""
    return 2.0 * math.atan(0.5 * camera.height / camera.fy)


def camera_from_viser(wxyz, position, fov: float, width: int, height: int) -> Camera:
    """The froxwarp camera of a viser client camera (module doc): pose ``T_world_camera`` = (``wxyz``,
    ``position`` metres), vertical ``fov`` in radians, an image of ``width`` × ``height`` pixels."""
    if not 0.0 < fov < math.pi:
        raise ValueError(f"vertical field of view must be in (0, pi) radians, got {fov}")
    f = 0.5 * int(height) / math.tan(0.5 * float(fov))
    return Camera(width=int(width), height=int(height), fx=f, fy=f, cx=(int(width) - 1) / 2.0,
                  cy=(int(height) - 1) / 2.0, position=np.asarray(position, dtype=np.float64),
                  rotation=rotation_from_wxyz(wxyz))


def viser_pose(camera: Camera) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``(wxyz, position, vertical fov radians, aspect w/h)`` of a froxwarp camera, as viser takes them
    (frustums, client cameras)."""
    return (wxyz_from_rotation(camera.rotation), np.asarray(camera.position, dtype=np.float64),
            vertical_fov(camera), camera.width / camera.height)


def display_uint8(color: np.ndarray, encoding: str) -> np.ndarray:
    """Colour on 0–1 in ``encoding`` (``"srgb"`` or ``"linear"``) → 8-bit display values (linear is
    sRGB-encoded first, HDR clipped)."""
    color = np.asarray(color)
    if color.dtype == np.uint8:
        return color
    return to_uint8(srgb_encode(color) if encoding == "linear" else color)


@dataclasses.dataclass(eq=False)
class PointCloud:
    """Froxels drawn as points: ``positions`` (n, 3) float32 world metres, ``colors`` (n, 3) uint8,
    ``froxels`` (n,) int64 their ids, ``point_size`` metres (the side of a square point), and ``candidates`` how
    many froxels qualified before the budget was applied."""

    positions: np.ndarray
    colors: np.ndarray
    froxels: np.ndarray
    point_size: float
    candidates: int

    def __len__(self) -> int:
        return int(self.froxels.shape[0])


def _colormap(values: np.ndarray) -> np.ndarray:
    """viridis of values in [0, 1] → uint8 RGB."""
    from matplotlib import colormaps

    return to_uint8(colormaps["viridis"](np.clip(values, 0.0, 1.0))[:, :3])


def froxel_points(field, *, budget: int, color_by: str = "mean colour", classes: np.ndarray | None = None,
                  visible_classes=None, froxel_ranges=None, seed: int = 0) -> PointCloud:
    """The froxels of ``field`` as a point cloud of at most ``budget`` points at their ray centroids.

    Args:
        field: a :class:`~froxwarp.FroxelField` (any device; its per-froxel arrays are read once).
        budget: most points drawn; larger fields are sub-sampled uniformly (a fixed random order per
            ``seed``, so a point stays drawn when only colours or thresholds change).
        color_by: one of :data:`COLOR_BY`: the mean colour (display-encoded), the class (:data:`CLASS_COLORS`),
            the distinct cameras (viridis, 1 camera → 0, all → 1), the colour spread σ (max channel on the
            8-bit scale, viridis over 0 … its 99th percentile).
        classes: int32 class per froxel (needed for ``color_by="class"`` and ``visible_classes``).
        visible_classes: class values to draw (None: all).
        froxel_ranges: ``[(begin, end), ...]`` froxel ids to consider (a video's time window); None: all.

    Background froxels (centroid at infinite depth) are not drawn. The point size is the lateral froxel
    width at the median drawn depth, enlarged by √(candidates / drawn) so a sub-sampled cloud still
    covers its surfaces.
    """
    if color_by not in COLOR_BY:
        raise ValueError(f"color_by must be one of {COLOR_BY}, got {color_by!r}")
    n = field.num_froxels
    if froxel_ranges is None:
        ids = np.arange(n, dtype=np.int64)
    else:
        ids = np.concatenate([np.arange(b, e, dtype=np.int64) for b, e in froxel_ranges] or [np.zeros(0, np.int64)])
    centroid = field.numpy("centroid_ref")[ids]
    keep = centroid[:, 2] > 0  # w = 1/z > 0: a finite scene point
    if visible_classes is not None:
        if classes is None:
            raise ValueError("visible_classes needs classes")
        keep &= np.isin(classes[ids], np.asarray(list(visible_classes), dtype=np.int64))
    ids = ids[keep]
    candidates = int(ids.size)
    if ids.size > budget:
        order = np.random.default_rng(seed).permutation(n)  # fixed per field size and seed
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        ids = np.sort(ids[np.argsort(rank[ids], kind="stable")[: max(0, int(budget))]])
    c = field.numpy("centroid_ref")[ids].astype(np.float64)
    positions = field.grid.ref_to_world(c[:, 0], c[:, 1], c[:, 2]).astype(np.float32)
    if color_by == "mean colour":
        colors = display_uint8(field.numpy("mean_color")[ids], field.color_encoding)
    elif color_by == "class":
        if classes is None:
            colors = np.broadcast_to(CLASS_COLORS[0], (ids.size, 3)).copy()
        else:
            colors = CLASS_COLORS[np.clip(classes[ids], 0, len(CLASS_COLORS) - 1)]
    elif color_by == "camera count":
        cams = field.numpy("camera_counts")[ids].astype(np.float64)
        colors = _colormap((cams - 1.0) / max(1, len(field.cameras) - 1))
    else:
        sigma = field.numpy("spread")[ids].max(axis=1).astype(np.float64) * 255.0
        top = float(np.percentile(sigma, 99)) if sigma.size else 1.0
        colors = _colormap(sigma / max(top, 1e-6))
    depth = float(np.median(positions[:, 2])) if len(ids) else 1.0
    size = float(field.grid.froxel_width(depth)) * math.sqrt(max(1.0, candidates / max(1, len(ids))))
    return PointCloud(positions, np.ascontiguousarray(colors, dtype=np.uint8), ids, size, candidates)
