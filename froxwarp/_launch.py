"""Kernel arguments of the classification launches (Warp structs filled from a field), shared by the rules.

Public names of a private module: :mod:`froxwarp.classification` and :mod:`froxwarp.aware` both build their
launches from these.
"""

from __future__ import annotations

import warp as wp

from .field import FroxelField
from .kernels import classify as _k
from .kernels import position_fit as _kp
from .kernels import tally as _tally_k

__all__ = ["display_of", "new_outputs", "ray_geometry", "tally_threads", "thresholds_of", "warp_struct"]


def warp_struct(cls, **fields):
    """An instance of the Warp struct ``cls`` with ``fields`` set."""
    instance = cls()
    for name, value in fields.items():
        setattr(instance, name, value)
    return instance


def display_of(field: FroxelField) -> _k.Display:
    """How the kernels bring the field's ray colours to the 8-bit sRGB display scale of the thresholds."""
    scale = float(field.color_scale)
    return warp_struct(_k.Display, to8=255.0 / scale, to_unit=1.0 / scale,
                       linear=int(field.color_encoding == "linear"))


def ray_geometry(field: FroxelField) -> _kp.RayGeometry:
    """Where each ray of ``field`` sits (camera, pixel, depth, the per-camera reference-pixel coefficients and the
    camera positions in the array plane, centred, in baselines), as the position-fitting kernels read it."""
    dev = field.device
    cu, cv = field.grid.camera_coefficients(field.cameras)
    cams = field.cameras
    cam_xy = wp.array((cams.positions[:, :2] - cams.positions[:, :2].mean(axis=0)) / max(cams.baseline, 1e-12),
                      dtype=wp.vec2d, device=dev)
    return warp_struct(_kp.RayGeometry, coef_u=wp.array(cu, dtype=wp.vec3d, device=dev),
                       coef_v=wp.array(cv, dtype=wp.vec3d, device=dev), cam_xy=cam_xy, ray_camera=field.ray_camera,
                       ray_pixel=field.ray_pixel, ray_depth=field.ray_depth)


def new_outputs(field: FroxelField) -> _k.Outputs:
    """Fresh outputs of a classification kernel (outlier flags zeroed)."""
    return warp_struct(_k.Outputs, classes=field.per_froxel(wp.int32), sigma=field.per_froxel(wp.float32),
                       outlier_counts=field.per_froxel(wp.int32), ray_outlier=field.per_ray(wp.uint8, zeros=True))


def thresholds_of(tau_sigma: float, tau_z: float, fraction: float) -> _k.Thresholds:
    """The paper's thresholds (8-bit scale) and "a few" outliers as the kernels' struct."""
    return warp_struct(_k.Thresholds, tau_sigma=float(tau_sigma), tau_z=float(tau_z),
                       max_outlier_fraction=float(fraction))


def tally_threads(n: int, device: wp.context.Device) -> int:
    """Threads of a grid-stride tally over ``n`` values (:mod:`froxwarp.kernels.tally`): enough to fill a GPU
    (``THREADS``, at most ``n``) on CUDA, one on the CPU, where Warp runs the threads one after another and a
    stride reads a new cache line per value (measured: ``class_tally`` over 5.4 M froxels 68 → 31 ms, one core)."""
    return min(n, _tally_k.THREADS) if device.is_cuda else min(n, 1)
