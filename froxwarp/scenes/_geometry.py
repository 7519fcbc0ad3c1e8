"""Closed triangle-mesh primitives with normals and texture coordinates (metres, OpenCV world axes).

All primitives are closed and their triangles are wound counter-clockwise seen from outside (outward
geometric normals), so back-face culling in pyrender and the back-face skipping of the ray-cast oracle
agree: a camera outside every solid only ever sees front faces.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["MeshData", "box", "cylinder", "sphere"]


@dataclasses.dataclass(frozen=True)
class MeshData:
    """An indexed triangle mesh.

    Attributes:
        positions: (V, 3) float32 vertex positions in metres.
        normals: (V, 3) float32 unit vertex normals (shading normals).
        uv: (V, 2) float32 texture coordinates (tiles repeat outside [0, 1]).
        faces: (F, 3) uint32 vertex indices, counter-clockwise seen from outside.
    """

    positions: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    faces: np.ndarray

    def transformed(self, pose: np.ndarray) -> MeshData:
        """The mesh moved by a 4×4 rigid transform (rotation + translation)."""
        rot, trans = pose[:3, :3], pose[:3, 3]
        return MeshData(
            positions=(self.positions @ rot.T + trans).astype(np.float32),
            normals=(self.normals @ rot.T).astype(np.float32),
            uv=self.uv,
            faces=self.faces,
        )

    @staticmethod
    def concatenate(meshes: list[MeshData]) -> MeshData:
        """One mesh holding all triangles of ``meshes``."""
        offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
        return MeshData(
            positions=np.concatenate([m.positions for m in meshes]).astype(np.float32),
            normals=np.concatenate([m.normals for m in meshes]).astype(np.float32),
            uv=np.concatenate([m.uv for m in meshes]).astype(np.float32),
            faces=np.concatenate([m.faces + np.uint32(o) for m, o in zip(meshes, offsets)]).astype(np.uint32),
        )


def _make(positions, normals, uv, faces) -> MeshData:
    """Build a mesh, flipping any triangle whose winding disagrees with its vertex normals."""
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    geometric = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    shading = n[f].sum(axis=1)
    flip = np.einsum("ij,ij->i", geometric, shading) < 0
    f[flip] = f[flip][:, ::-1]
    return MeshData(
        positions=p.astype(np.float32),
        normals=(n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32),
        uv=np.asarray(uv, dtype=np.float32),
        faces=f.astype(np.uint32),
    )


def box(center, size, *, texture_scale: float = 1.0) -> MeshData:
    """An axis-aligned box.

    Args:
        center: box centre in metres (x, y, z).
        size: edge lengths in metres (x, y, z).
        texture_scale: metres per texture tile; texture coordinates are world-scaled so textures keep
            their physical size on boxes of any shape.
    """
    c = np.asarray(center, dtype=np.float64)
    h = np.asarray(size, dtype=np.float64) / 2.0
    positions, normals, uv, faces = [], [], [], []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        for sign in (-1.0, 1.0):
            base = len(positions)
            for da, db in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.empty(3)
                p[axis] = c[axis] + sign * h[axis]
                p[a] = c[a] + da * h[a]
                p[b] = c[b] + db * h[b]
                positions.append(p)
                n = np.zeros(3)
                n[axis] = sign
                normals.append(n)
                uv.append([p[a] / texture_scale, p[b] / texture_scale])
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return _make(positions, normals, uv, faces)


def sphere(center, radius: float, *, segments: int = 48, rings: int = 24) -> MeshData:
    """A UV sphere (equirectangular texture coordinates: u = longitude, v = latitude from the −y pole)."""
    c = np.asarray(center, dtype=np.float64)
    theta = np.linspace(0.0, np.pi, rings + 1)  # from the -y pole (up) to the +y pole (down)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    n = np.stack([np.sin(th) * np.cos(ph), -np.cos(th), np.sin(th) * np.sin(ph)], axis=-1).reshape(-1, 3)
    uv = np.stack([ph / (2 * np.pi), th / np.pi], axis=-1).reshape(-1, 2)
    faces = []
    for i in range(rings):
        for j in range(segments):
            a = i * (segments + 1) + j
            b = a + segments + 1
            if i > 0:
                faces.append([a, b, a + 1])
            if i < rings - 1:
                faces.append([a + 1, b, b + 1])
    return _make(c + radius * n, n, uv, faces)


def cylinder(center, radius: float, length: float, *, axis: int = 2, segments: int = 48) -> MeshData:
    """A closed cylinder along world ``axis`` (0 = x, 1 = y, 2 = z), with flat caps.

    Cap texture coordinates are planar, ``uv = 0.5 + 0.5·(p_a, p_b)/radius`` in the two other axes (in
    increasing axis order), so a disk texture fills the caps; the side maps u = angle, v = length.
    """
    c = np.asarray(center, dtype=np.float64)
    a, b = [k for k in range(3) if k != axis]
    ang = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    ca, sb = np.cos(ang), np.sin(ang)
    positions, normals, uv, faces = [], [], [], []

    def point(ra, rb, t):
        p = c.copy()
        p[a] += ra
        p[b] += rb
        p[axis] += t
        return p

    half = length / 2.0
    for k in range(segments + 1):  # side: two vertices per angle
        for t in (-half, half):
            positions.append(point(radius * ca[k], radius * sb[k], t))
            n = np.zeros(3)
            n[a], n[b] = ca[k], sb[k]
            normals.append(n)
            uv.append([ang[k] / (2 * np.pi), (t + half) / max(length, 1e-9)])
    for k in range(segments):
        i = 2 * k
        faces += [[i, i + 2, i + 3], [i, i + 3, i + 1]]
    for t, sign in ((-half, -1.0), (half, 1.0)):  # caps: centre fan
        centre = len(positions)
        positions.append(point(0.0, 0.0, t))
        n = np.zeros(3)
        n[axis] = sign
        normals.append(n)
        uv.append([0.5, 0.5])
        for k in range(segments + 1):
            positions.append(point(radius * ca[k], radius * sb[k], t))
            normals.append(n)
            uv.append([0.5 + 0.5 * ca[k], 0.5 + 0.5 * sb[k]])
        for k in range(segments):
            faces.append([centre, centre + 1 + k, centre + 2 + k])
    return _make(positions, normals, uv, faces)
