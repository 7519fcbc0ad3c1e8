"""The seed paper's design as a CPU baseline: a numba typed-dict froxel transform and a nearest-froxel render.

Kremer's implementation (paper section 3): "python together with the just-in-time compiler numba ...
As the underlying data structure a dictionary/map is used, for which the keys are generated based on
the spatial and temporal position of a froxel"; "the current view rendering works by only rendering the
froxels closest to the camera". Rebuilt here, for benchmarks only (froxwarp itself never uses numba):

* :func:`seed_transform`: one pass over every ray in camera-major order (the order the paper's loops
  read the views); each ray is back-projected to its froxel key with the same raster as froxwarp
  (:class:`~froxwarp.grid.FroxelGrid`: one reference pixel laterally, one pixel of disparity across the
  baseline in depth, the same float64 formula and uint64 key), looked up in a ``numba.typed.Dict``
  (key → froxel id, a new id on first sight) and appended to its froxel's ray list (a linked list:
  ``head[froxel]``, ``next[ray]``), with the froxel's running count, colour sum and centroid sums.
  The froxels end in first-seen order with their mean colour (0–1) and centroid in reference coordinates
  (u_ref, v_ref, w = 1/z).
* :func:`seed_render`: every froxel, one colour each (its mean), projected from its centroid to one pixel
  of an axis-aligned target camera in the array plane (the capture cameras), nearest froxel wins
  (z-buffer on inverse depth, ties to the lower froxel id); pixels no froxel reaches stay black.

Single-threaded (no ``parallel=True``; :func:`use_one_thread` also sets numba's thread count to 1).
``pip install numba`` (the ``bench`` extra); the tests skip without it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import froxwarp as fw

try:
    import numba
    from numba import njit, types
    from numba.typed import Dict
except ImportError:  # pragma: no cover - the benchmark says so in one line
    numba = None

__all__ = ["HAS_NUMBA", "SeedField", "seed_transform", "seed_render", "use_one_thread", "warm_up"]

HAS_NUMBA = numba is not None


def use_one_thread() -> None:
    """numba on one thread (its kernels here are serial anyway; this also pins its thread pool)."""
    if HAS_NUMBA:
        numba.set_num_threads(1)


@dataclasses.dataclass
class SeedField:
    """The seed transform's froxels (first-seen order) and their rays.

    Attributes:
        keys: (F,) uint64 froxel keys (froxwarp's layout, :mod:`froxwarp.kernels.keys`).
        counts: (F,) int64 rays per froxel.
        mean_color: (F, 3) float32 mean colour on 0–1.
        centroid: (F, 3) float64 mean (u_ref, v_ref, w) of the froxel's rays (reference pixels, 1/m).
        head, next_ray: the ray lists: first ray of each froxel, next ray of each ray (−1 ends a list);
            rays are indexed (camera · H + v) · W + u of frame 0.
        ray_froxel: (rays,) int64 froxel id of each ray (−1 for invalid depth).
        invalid: rays with invalid depth (NaN, ≤ 0), not binned.
    """

    grid: fw.FroxelGrid
    keys: np.ndarray
    counts: np.ndarray
    mean_color: np.ndarray
    centroid: np.ndarray
    head: np.ndarray
    next_ray: np.ndarray
    ray_froxel: np.ndarray
    invalid: int

    @property
    def num_froxels(self) -> int:
        return int(self.keys.shape[0])


if HAS_NUMBA:
    _KEY = types.uint64
    _ID = types.int64

    @njit(cache=True, nogil=True)
    def _transform_kernel(depth, color, coef_u, coef_v, inv_lateral, disparity_per_w, color_scale, table):
        n, h, w = depth.shape
        rays = n * h * w
        bias = float(1 << 18)
        ij_limit = float((1 << 19) - 1)
        k_limit = float((1 << 16) - 1)
        ray_froxel = np.full(rays, -1, np.int64)
        next_ray = np.full(rays, -1, np.int64)
        cap = 1024
        head = np.empty(cap, np.int64)
        tail = np.empty(cap, np.int64)
        keys = np.empty(cap, np.uint64)
        sums = np.zeros((cap, 7), np.float64)  # count, r, g, b, u_ref, v_ref, w
        n_froxels = 0
        invalid = 0
        for c in range(n):
            au, bu, gu = coef_u[c, 0], coef_u[c, 1], coef_u[c, 2]
            av, bv, gv = coef_v[c, 0], coef_v[c, 1], coef_v[c, 2]
            for v in range(h):
                for u in range(w):
                    z = depth[c, v, u]
                    r = (c * h + v) * w + u
                    if not (z > 0.0):
                        invalid += 1
                        continue
                    iw = 1.0 / np.float64(z)
                    u_ref = au * u + bu + gu * iw
                    v_ref = av * v + bv + gv * iw
                    i_f = u_ref * inv_lateral + 0.5 + bias
                    j_f = v_ref * inv_lateral + 0.5 + bias
                    k_f = disparity_per_w * iw
                    if not (i_f >= 0.0 and i_f < ij_limit and j_f >= 0.0 and j_f < ij_limit and k_f < k_limit):
                        raise ValueError("a ray's froxel does not fit the key")
                    key = ((np.uint64(np.int64(np.floor(j_f))) << np.uint64(35))
                           | (np.uint64(np.int64(np.floor(i_f))) << np.uint64(16))
                           | np.uint64(np.int64(np.floor(k_f))))
                    f = table.setdefault(key, n_froxels)  # one lookup: the froxel's id, or a new one
                    if f == n_froxels:
                        if f == cap:  # grow the per-froxel arrays
                            cap *= 2
                            head2 = np.empty(cap, np.int64)
                            head2[:f] = head[:f]
                            head = head2
                            tail2 = np.empty(cap, np.int64)
                            tail2[:f] = tail[:f]
                            tail = tail2
                            keys2 = np.empty(cap, np.uint64)
                            keys2[:f] = keys[:f]
                            keys = keys2
                            sums2 = np.zeros((cap, 7), np.float64)
                            sums2[:f] = sums[:f]
                            sums = sums2
                        keys[f] = key
                        head[f] = r
                        n_froxels += 1
                    else:
                        next_ray[tail[f]] = r
                    tail[f] = r
                    ray_froxel[r] = f
                    s = sums[f]
                    s[0] += 1.0
                    s[1] += color[c, v, u, 0] / color_scale
                    s[2] += color[c, v, u, 1] / color_scale
                    s[3] += color[c, v, u, 2] / color_scale
                    s[4] += u_ref
                    s[5] += v_ref
                    s[6] += iw
        return keys[:n_froxels], sums[:n_froxels], head[:n_froxels], next_ray, ray_froxel, invalid

    @njit(cache=True, nogil=True)
    def _render_kernel(centroid, mean_color, fx_ref, fy_ref, cx_ref, cy_ref, x_ref, y_ref,
                       fx, fy, cx, cy, x_t, y_t, width, height):
        zbuf = np.full((height, width), -1.0, np.float64)  # inverse depth of the nearest froxel so far
        owner = np.full((height, width), -1, np.int64)
        for f in range(centroid.shape[0]):
            w = centroid[f, 2]
            # reference pixel at inverse depth w → target pixel (axis-aligned cameras in the plane z = 0)
            u = fx * ((centroid[f, 0] - cx_ref) / fx_ref + (x_ref - x_t) * w) + cx
            v = fy * ((centroid[f, 1] - cy_ref) / fy_ref + (y_ref - y_t) * w) + cy
            pu = int(np.floor(u + 0.5))
            pv = int(np.floor(v + 0.5))
            if pu < 0 or pv < 0 or pu >= width or pv >= height:
                continue
            if w > zbuf[pv, pu]:
                zbuf[pv, pu] = w
                owner[pv, pu] = f
        image = np.zeros((height, width, 3), np.float32)
        for pv in range(height):
            for pu in range(width):
                f = owner[pv, pu]
                if f >= 0:
                    image[pv, pu, 0] = mean_color[f, 0]
                    image[pv, pu, 1] = mean_color[f, 1]
                    image[pv, pu, 2] = mean_color[f, 2]
        return image, owner


def _require_numba() -> None:
    if not HAS_NUMBA:
        raise RuntimeError("the seed-design baseline needs numba: pip install numba (or pip install -e '.[bench]')")


def seed_transform(lightfield: fw.LightField, grid: fw.FroxelGrid | None = None) -> SeedField:
    """The seed design's transform of frame 0 of ``lightfield`` (module docstring); ``grid``: default
    the native raster, as :func:`froxwarp.froxelize`."""
    _require_numba()
    grid = grid or fw.FroxelGrid.from_cameras(lightfield.cameras)
    coef_u, coef_v = grid.camera_coefficients(lightfield.cameras)
    table = Dict.empty(key_type=_KEY, value_type=_ID)
    keys, sums, head, next_ray, ray_froxel, invalid = _transform_kernel(
        lightfield.depth[0], lightfield.color[0], coef_u, coef_v, 1.0 / grid.lateral_scale,
        grid.fx_ref * grid.baseline / grid.depth_scale, float(lightfield.color_scale), table)
    counts = sums[:, 0]
    return SeedField(grid=grid, keys=keys, counts=counts.astype(np.int64),
                     mean_color=(sums[:, 1:4] / counts[:, None]).astype(np.float32),
                     centroid=sums[:, 4:7] / counts[:, None], head=head, next_ray=next_ray,
                     ray_froxel=ray_froxel, invalid=int(invalid))


def seed_render(field: SeedField, camera: fw.Camera) -> np.ndarray:
    """The seed design's render of ``camera`` (axis-aligned, in the array plane): (H, W, 3) float32 0–1."""
    _require_numba()
    if not camera.is_axis_aligned or abs(float(camera.position[2])) > 1e-12:
        raise ValueError("the seed render draws axis-aligned cameras in the array plane (the capture cameras)")
    g = field.grid
    image, _ = _render_kernel(field.centroid, field.mean_color, g.fx_ref, g.fy_ref, g.cx_ref, g.cy_ref, g.x_ref,
                              g.y_ref, camera.fx, camera.fy, camera.cx, camera.cy, float(camera.position[0]),
                              float(camera.position[1]), camera.width, camera.height)
    return image


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels on a tiny light field, outside any timing."""
    _require_numba()
    cams = fw.CameraArray(2, 2, width=8, height=6, fx=8.0)
    depth = np.full((1, 4, 6, 8), 2.0, np.float32)
    color = np.zeros((1, 4, 6, 8, 3), np.uint8)
    field = seed_transform(fw.LightField(cams, color, depth))
    seed_render(field, cams[0])
