"""Plain numpy reference implementations, used only by the tests as oracles.

Written for clarity, not speed: every quantity is computed directly from its definition in float64.
"""

from __future__ import annotations

import numpy as np

from froxwarp.grid import FroxelGrid
from froxwarp.lightfield import LightField


def reference_keys(lf: LightField, grid: FroxelGrid, frame: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(keys, valid mask, boundary distance) of every ray of one frame, in ray-index order.

    The boundary distance is how close (in cell units) a ray's continuous cell coordinate lies to a
    cell boundary; rays closer than ~1e-9 may legitimately round either way.
    """
    cams = lf.cameras
    n, h, w = lf.num_cameras, lf.height, lf.width
    z = lf.depth[frame].reshape(-1).astype(np.float64)
    r = np.arange(z.size)
    cam, rem = np.divmod(r, h * w)
    v, u = np.divmod(rem, w)
    valid = z > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(valid, 1.0 / z, 0.0)
    coef_u, coef_v = grid.camera_coefficients(cams)
    u_ref = coef_u[cam, 0] * u + coef_u[cam, 1] + coef_u[cam, 2] * inv
    v_ref = coef_v[cam, 0] * v + coef_v[cam, 1] + coef_v[cam, 2] * inv
    fi = u_ref / grid.lateral_scale + 0.5
    fj = v_ref / grid.lateral_scale + 0.5
    fk = grid.fx_ref * grid.baseline / grid.depth_scale * inv
    t = grid.camera_time_slices(cams, frame)[cam]
    i, j, k = np.floor(fi), np.floor(fj), np.floor(fk)
    keys = np.full(z.size, np.iinfo(np.uint64).max, dtype=np.uint64)
    keys[valid] = grid.pack(i[valid], j[valid], k[valid], t[valid])
    dist_k = np.where(inv > 0, np.abs(fk - np.round(fk)), np.inf)  # w = 0 is exactly slice 0, no tie
    dist = np.minimum.reduce([np.abs(fi - np.round(fi)), np.abs(fj - np.round(fj)), dist_k])
    return keys, valid, dist


def reference_field(lf: LightField, grid: FroxelGrid) -> dict[str, np.ndarray]:
    """The whole froxel field from its definition (same array names as :class:`FroxelField`)."""
    parts = []
    ray_base = 0
    coef_u, coef_v = grid.camera_coefficients(lf.cameras)
    for frame in range(lf.num_frames):
        keys, valid, _ = reference_keys(lf, grid, frame)
        rid = np.flatnonzero(valid)
        order = rid[np.lexsort((rid, keys[rid]))]  # by key, then ray index
        k_sorted = keys[order]
        uniq, start, counts = np.unique(k_sorted, return_index=True, return_counts=True)
        h, w = lf.height, lf.width
        cam, rem = np.divmod(order, h * w)
        v, u = np.divmod(rem, w)
        color = lf.color[frame].reshape(-1, 3)[order].astype(np.float64) / lf.color_scale
        z = lf.depth[frame].reshape(-1)[order]
        inv = 1.0 / z.astype(np.float64)
        mean = np.add.reduceat(color, start, axis=0) / counts[:, None]
        dev = color - np.repeat(mean, counts, axis=0)
        spread = np.sqrt(np.add.reduceat(dev * dev, start, axis=0) / counts[:, None])
        pos = np.stack(
            [coef_u[cam, 0] * u + coef_u[cam, 1] + coef_u[cam, 2] * inv,
             coef_v[cam, 0] * v + coef_v[cam, 1] + coef_v[cam, 2] * inv, inv], axis=1
        )
        centroid = np.add.reduceat(pos, start, axis=0) / counts[:, None]
        camera_counts = np.array([np.unique(c).size for c in np.split(cam, start[1:])] if start.size else [],
                                 dtype=np.int64)
        parts.append({
            "keys": uniq, "counts": counts, "camera_counts": camera_counts, "mean_color": mean, "spread": spread,
            "centroid_ref": centroid,
            "depth_range": np.stack([np.minimum.reduceat(z, start), np.maximum.reduceat(z, start)], axis=1),
            "ray_color": lf.color[frame].reshape(-1, 3)[order], "ray_depth": z, "ray_camera": cam,
            "ray_pixel": np.stack([u, v], axis=1), "offsets": start + ray_base,
        })
        ray_base += order.size
    out = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
    out["offsets"] = np.append(out["offsets"], ray_base)
    return out
