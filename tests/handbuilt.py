"""Hand-built froxel fields with known answers, for the classification and reduction tests.

:func:`field_from_rays` builds a :class:`FroxelField` directly from per-froxel ray lists (no froxelize),
so every froxel holds exactly the rays a test wants; :func:`plane_lightfield` makes a 4×4 light field
of a fronto-parallel plane whose regions are lambertian, have one bright camera, or change colour
with the camera position.
"""

from __future__ import annotations

import numpy as np
import warp as wp

import froxwarp as fw
from froxwarp.field import FroxelField
from froxwarp.grid import FroxelGrid


def small_cameras(rows=4, cols=4, width=64, height=48, fx=60.0, spacing=0.07):
    return fw.CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx)


def field_from_rays(froxels, *, cameras=None, color_dtype=np.uint8, color_scale=None, depth=2.0, pixels=None,
                    device="cpu") -> FroxelField:
    """A field whose froxel f holds the rays ``froxels[f]``: colours (n, 3) in the source dtype.

    Rays are assigned to cameras 0, 1, 2, … in order (wrapping around), pixel (f % W, f // W) unless
    ``pixels[f]`` gives (n, 2) pixels; planar depth ``depth`` (scalar or per froxel list of arrays).
    """
    cameras = cameras or small_cameras()
    grid = FroxelGrid.from_cameras(cameras)
    if color_scale is None:
        color_scale = 255.0 if np.dtype(color_dtype) == np.uint8 else 1.0
    colors, cams, pix, depths, counts = [], [], [], [], []
    for f, rays in enumerate(froxels):
        rays = np.asarray(rays)
        n = rays.shape[0]
        colors.append(rays.astype(color_dtype))
        cams.append(np.arange(n) % cameras.num_cameras)
        if pixels is not None and pixels[f] is not None:
            pix.append(np.asarray(pixels[f], dtype=np.int32))
        else:
            pix.append(np.tile([[f % cameras.width, f // cameras.width]], (n, 1)).astype(np.int32))
        d = depth[f] if isinstance(depth, (list, tuple)) else depth
        depths.append(np.broadcast_to(np.asarray(d, dtype=np.float32), (n,)).copy())
        counts.append(n)
    counts = np.asarray(counts, dtype=np.int32)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    color = np.concatenate(colors) if colors else np.zeros((0, 3), color_dtype)
    c01 = color.astype(np.float64) / color_scale
    starts = offsets[:-1]
    mean = np.add.reduceat(c01, starts, axis=0) / counts[:, None]
    dev = c01 - np.repeat(mean, counts, axis=0)
    spread = np.sqrt(np.add.reduceat(dev * dev, starts, axis=0) / counts[:, None])
    cam = np.concatenate(cams).astype(np.int32)
    camera_counts = np.array([np.unique(c).size for c in cams], dtype=np.int32)
    z = np.concatenate(depths)
    nf = len(froxels)
    keys = grid.pack(np.arange(nf), np.zeros(nf), np.ones(nf))
    W = lambda a, dt: wp.array(a, dtype=dt, device=device)
    wdt = {np.dtype(np.uint8): wp.uint8, np.dtype(np.float16): wp.float16, np.dtype(np.float32): wp.float32}
    return FroxelField(
        grid=grid, cameras=cameras, num_frames=1, frame_rate=None, color_scale=float(color_scale),
        input_rays=int(offsets[-1]), invalid_rays=np.zeros((1, cameras.num_cameras), np.int64),
        keys=W(keys, wp.uint64), counts=W(counts, wp.int32), offsets=W(offsets, wp.int32),
        camera_counts=W(camera_counts, wp.int32), mean_color=W(mean.astype(np.float32), wp.vec3f),
        spread=W(spread.astype(np.float32), wp.vec3f),
        centroid_ref=W(np.zeros((nf, 3), np.float32), wp.vec3f),
        depth_range=W(np.stack([[z[s:e].min(), z[s:e].max()] for s, e in zip(offsets[:-1], offsets[1:])]).astype(np.float32)
                      if nf else np.zeros((0, 2), np.float32), wp.vec2f),
        ray_color=wp.array(color, dtype=wdt[np.dtype(color_dtype)], device=device),
        ray_depth=W(z, wp.float32), ray_camera=W(cam, wp.int32),
        ray_pixel=W(np.concatenate(pix) if pix else np.zeros((0, 2), np.int32), wp.vec2i),
    )


def plane_lightfield(*, width=48, height=24, rows=4, cols=4, fx=50.0, spacing=0.07, depth=1.5, noise=0.0, seed=0,
                     texture=None):
    """4×4 cameras facing a plane at ``depth`` metres: three vertical bands (by the ray's world x).

    * left (x < −w/6): constant colour (120, 80, 40) → lambertian;
    * middle: constant, but camera 5 sees it 80 levels brighter → one outlier ray per froxel;
    * right: colour ramps with the camera's x position (±40 levels) → non-lambertian.

    ``texture(x, y) → (…, 3)`` 0–255 adds a lambertian texture (a function of the world point);
    ``noise`` adds Gaussian noise of that σ (8-bit). Returns (light field, band id per (camera, v, u)).
    """
    cams = fw.CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx)
    n = cams.num_cameras
    rng = np.random.default_rng(seed)
    color = np.zeros((n, height, width, 3), np.float64)
    band = np.zeros((n, height, width), np.int32)
    half_w = (width / 2) * depth / fx * 0.6
    for c, cam in enumerate(cams):
        pts = cam.back_project(cam.pixel_grid(), np.full((height, width), depth))
        x = pts[..., 0]
        b = np.where(x < -half_w / 3, 0, np.where(x < half_w / 3, 1, 2))
        band[c] = b
        base = np.array([120.0, 80.0, 40.0])
        col = np.broadcast_to(base, (height, width, 3)).copy()
        if texture is not None:
            col = col + texture(pts[..., 0], pts[..., 1])
        if c == 5:
            col[b == 1] += 80.0
        col[b == 2] += 40.0 * cam.position[0] / (spacing * (cols - 1) / 2)
        if noise:
            col += rng.normal(0.0, noise, col.shape)
        color[c] = col
    color8 = np.clip(np.round(color), 0, 255).astype(np.uint8)
    depth_map = np.full((n, height, width), depth, np.float32)
    return fw.LightField(cams, color8, depth_map), band
