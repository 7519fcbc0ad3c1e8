"""Hand-built light fields for the rendering tests: textured planar quads, ray-cast exactly with numpy.

A scene is a list of :class:`Quad` (a parallelogram ``origin + a·edge_u + b·edge_v``, a, b ∈ [0, 1])
with a procedural texture; rays that hit nothing are background (depth ``inf``, colour from a smooth
function of the ray direction, so background pixels are view-dependent but well defined). Any
:class:`~froxwarp.Camera` can be ray-cast, which gives exact ground truth for novel views.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import froxwarp as fw
from froxwarp.color import to_uint8


@dataclasses.dataclass(frozen=True)
class Quad:
    origin: tuple[float, float, float]
    edge_u: tuple[float, float, float]
    edge_v: tuple[float, float, float]
    seed: int = 0
    frequency: float = 12.0  # texture detail: cycles per metre (roughly)

    def texture(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """RGB in [0, 1] at texture coordinates a, b ∈ [0, 1] (smooth sinusoids plus a soft checker)."""
        rng = np.random.default_rng(self.seed)
        lu = np.linalg.norm(self.edge_u)
        lv = np.linalg.norm(self.edge_v)
        x, y = a * lu, b * lv  # metres on the quad
        out = np.empty(a.shape + (3,), np.float64)
        base = rng.uniform(0.25, 0.75, 3)
        for ch in range(3):
            acc = np.full(a.shape, base[ch])
            for _ in range(3):
                fx, fy = rng.uniform(-1, 1, 2) * self.frequency * 2 * np.pi
                ph = rng.uniform(0, 2 * np.pi)
                acc += rng.uniform(0.05, 0.12) * np.sin(fx * x + fy * y + ph)
            out[..., ch] = acc
        checker = np.sin(x * self.frequency * np.pi) * np.sin(y * self.frequency * np.pi)
        out += 0.12 * np.tanh(4 * checker)[..., None]
        return np.clip(out, 0.0, 1.0)


def background_color(directions: np.ndarray) -> np.ndarray:
    d = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
    return np.clip(np.stack([0.45 + 0.3 * d[..., 0], 0.55 - 0.3 * d[..., 1], 0.7 + 0.1 * d[..., 0] * d[..., 1]],
                            axis=-1), 0, 1)


def ray_cast(camera: fw.Camera, quads) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(colour (H, W, 3) float64 0–1, planar depth (H, W) metres with inf background, quad id or −1)."""
    pix = camera.pixel_grid()
    ones = np.ones(pix.shape[:2] + (1,))
    kinv = np.linalg.inv(camera.K)
    d = (np.concatenate([pix, ones], axis=-1) @ kinv.T) @ camera.rotation.T  # camera-z = 1: t is planar depth
    c = camera.position
    best_t = np.full(pix.shape[:2], np.inf)
    best_q = np.full(pix.shape[:2], -1)
    best_ab = np.zeros(pix.shape[:2] + (2,))
    for qi, q in enumerate(quads):
        o, eu, ev = (np.asarray(x, np.float64) for x in (q.origin, q.edge_u, q.edge_v))
        # c + t d = o + a eu + b ev  →  [d, -eu, -ev] (t, a, b) = o - c
        n = np.cross(eu, ev)
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((o - c) @ n) / denom
            p = c + t[..., None] * d - o
            # solve p = a eu + b ev in the plane (least squares via the 2×2 Gram matrix)
            g = np.array([[eu @ eu, eu @ ev], [eu @ ev, ev @ ev]])
            rhs = np.stack([p @ eu, p @ ev], axis=-1)
            ab = rhs @ np.linalg.inv(g).T
        hit = (np.abs(denom) > 1e-12) & (t > 1e-6) & (ab[..., 0] >= 0) & (ab[..., 0] <= 1) & (ab[..., 1] >= 0) & (
            ab[..., 1] <= 1) & (t < best_t)
        best_t[hit] = t[hit]
        best_q[hit] = qi
        best_ab[hit] = ab[hit]
    color = background_color(d)
    for qi, q in enumerate(quads):
        sel = best_q == qi
        if sel.any():
            color[sel] = q.texture(best_ab[sel][:, 0], best_ab[sel][:, 1])
    return color, best_t.astype(np.float32), best_q


def lightfield_of(cameras: fw.CameraArray, quads, *, name: str = "quads") -> fw.LightField:
    colors, depths = [], []
    for cam in cameras:
        col, dep, _ = ray_cast(cam, quads)
        colors.append(to_uint8(col))
        depths.append(dep)
    return fw.LightField(cameras, np.stack(colors), np.stack(depths), name=name)


def ground_truth(camera: fw.Camera, quads) -> tuple[np.ndarray, np.ndarray]:
    """(colour (H, W, 3) float32 0–1 quantised like the captures, depth) of any camera."""
    col, dep, _ = ray_cast(camera, quads)
    return to_uint8(col).astype(np.float32) / 255.0, dep


def single_plane(depth: float = 2.0) -> list[Quad]:
    return [Quad((-3.0, -2.0, depth), (6.0, 0.0, 0.0), (0.0, 4.0, 0.0), seed=1, frequency=3.0)]


def layered_planes() -> list[Quad]:
    """A back wall, two fronto-parallel boards at different depths, a slanted floor and a tilted panel;
    the wall leaves a window of background at the top right. Depths are chosen so that disparities
    between cameras are not whole pixels."""
    return [
        Quad((-3.0, -2.0, 3.7), (4.1, 0.0, 0.0), (0.0, 4.0, 0.0), seed=1, frequency=2.5),  # back wall (left part)
        Quad((1.1, -0.55, 3.7), (1.9, 0.0, 0.0), (0.0, 2.6, 0.0), seed=2, frequency=2.5),  # wall below the window
        Quad((-0.53, -0.43, 1.93), (0.6, 0.0, 0.0), (0.0, 0.55, 0.0), seed=3, frequency=5.0),  # mid board
        Quad((0.11, -0.09, 1.27), (0.22, 0.0, 0.0), (0.0, 0.3, 0.0), seed=4, frequency=8.0),  # near board
        Quad((-2.0, 0.52, 0.6), (4.0, 0.0, 0.0), (0.0, 0.0, 3.2), seed=5, frequency=3.0),  # floor y = 0.52
        Quad((0.53, -0.52, 2.3), (0.35, 0.0, 0.35), (0.0, 0.4, 0.0), seed=6, frequency=6.0),  # panel at 45°
    ]


def small_array(rows: int = 4, cols: int = 4, *, width: int = 96, height: int = 64, fx: float = 80.0,
                spacing: float = 0.047) -> fw.CameraArray:
    return fw.CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx)


def seen_by_capture(camera: fw.Camera, quads, lightfield: fw.LightField, *, rel_tol: float = 0.01) -> np.ndarray:
    """Pixels of ``camera`` whose scene point (or background direction) some capture camera recorded.

    The ray-cast point is projected into every capture camera; it counts as seen where it lands within
    the capture's lattice of pixel centres, ``[0, W−1] × [0, H−1]``, and the nearest capture pixel recorded
    the same surface (depth within ``rel_tol``, or both background)."""
    _, dep, _ = ray_cast(camera, quads)
    far = ~np.isfinite(dep)
    pts = camera.back_project(camera.pixel_grid(), np.where(far, 1e7, dep))
    seen = np.zeros(dep.shape, bool)
    for cam in lightfield.cameras:
        uv, z = cam.project(pts)
        rec = lightfield.depth[0, cam.index]
        inb = (uv[..., 0] >= 0) & (uv[..., 0] <= cam.width - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= cam.height - 1)
        inb &= z > 0
        ui = np.clip(np.rint(uv[..., 0]).astype(np.int64), 0, cam.width - 1)
        vi = np.clip(np.rint(uv[..., 1]).astype(np.int64), 0, cam.height - 1)
        d = rec[vi, ui]
        agree = np.where(far, ~np.isfinite(d), np.abs(d - z) <= rel_tol * z)
        seen |= inb & agree
    return seen
