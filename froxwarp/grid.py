"""The froxel raster of a planar capture system (paper eq. 1 and corrected eq. 2).

* Lateral cells (eq. 1): one reference-camera pixel at every distance, ``w_froxel = p · D / f``, i.e.
  cells uniform in ``x / z`` with step ``s_lat / f_px``. Cells are **centred on reference pixel centres**
  (``i = floor(u_ref / s_lat + 1/2)``) so no sample of the reference camera lies on a cell boundary, and
  cell ``(i, j)`` at native scale is reference pixel ``(u, v) = (i, j)``.
* Depth cells (eq. 2 corrected): ``d = D² / (f_px · B − D)``, one pixel of disparity across the largest
  baseline ``B``; cells are uniform in inverse depth, ``k = floor(f_px · B / z / s_dep)``. Slice 0 holds
  everything beyond the disparity limit ``z > f_px · B / s_dep``, including ``z = inf``.
* Time cells (5D): ``t = frame · n_sub + round(trigger_offset · n_sub)``; ``n_sub`` sub-frames per frame.

``s_lat = s_dep = 1`` is the native raster, matched to the capture system: no two rays of one camera
share a froxel. Larger scales coarsen it (fewer froxels, faster, less exact), smaller ones refine it.
The reference camera is :attr:`CameraArray.reference` (array centre, mean intrinsics).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .cameras import CameraArray
from .kernels import keys as _keys

__all__ = ["FroxelGrid", "KeyRangeError"]


class KeyRangeError(ValueError):
    """A ray or cell index does not fit the froxel key's bit fields (never aliased, always an error)."""


@dataclasses.dataclass(frozen=True)
class FroxelGrid:
    """Froxel raster of a :class:`CameraArray`.

    Use :meth:`from_cameras`. Attributes are in reference-camera pixels and metres.

    Attributes:
        fx_ref, fy_ref, cx_ref, cy_ref: reference intrinsics (pixels).
        x_ref, y_ref: reference camera centre (metres, in the array plane z = 0).
        baseline: largest camera distance B along x or y (metres).
        lateral_scale: s_lat, lateral cell size in reference pixels (native 1).
        depth_scale: s_dep, depth cell size in pixels of disparity across B (native 1).
        time_subdivisions: n_sub, time slices per frame (1 for synchronous capture).
    """

    fx_ref: float
    fy_ref: float
    cx_ref: float
    cy_ref: float
    x_ref: float
    y_ref: float
    baseline: float
    lateral_scale: float = 1.0
    depth_scale: float = 1.0
    time_subdivisions: int = 1

    #: Key bit layout (see :mod:`froxwarp.kernels.keys`).
    K_BITS = _keys.K_BITS
    IJ_BITS = _keys.IJ_BITS
    T_BITS = _keys.T_BITS
    IJ_BIAS = _keys.IJ_BIAS

    def __post_init__(self):
        for name in ("lateral_scale", "depth_scale"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FroxelGrid.{name} must be a positive finite number, got {value}")
        if not (np.isfinite(self.baseline) and self.baseline > 0):
            raise ValueError(
                f"FroxelGrid needs a baseline > 0 metres (got {self.baseline}): a single camera, or cameras "
                "at one position, cannot resolve depth"
            )
        try:
            whole = int(self.time_subdivisions) == self.time_subdivisions
        except (TypeError, ValueError, OverflowError):
            whole = False
        if not whole or int(self.time_subdivisions) < 1:
            raise ValueError(f"time_subdivisions must be a positive integer, got {self.time_subdivisions}")
        object.__setattr__(self, "time_subdivisions", int(self.time_subdivisions))

    @classmethod
    def from_cameras(
        cls,
        cameras: CameraArray,
        *,
        lateral_scale: float = 1.0,
        depth_scale: float = 1.0,
        time_subdivisions: int | None = None,
    ) -> FroxelGrid:
        """The raster matched to ``cameras`` (native at scale 1); ``time_subdivisions`` defaults to the
        smallest count that separates every camera's trigger offset."""
        ref = cameras.reference
        return cls(
            fx_ref=ref.fx, fy_ref=ref.fy, cx_ref=ref.cx, cy_ref=ref.cy,
            x_ref=float(ref.position[0]), y_ref=float(ref.position[1]),
            baseline=cameras.baseline,
            lateral_scale=float(lateral_scale), depth_scale=float(depth_scale),
            time_subdivisions=cameras.trigger_subdivisions if time_subdivisions is None else time_subdivisions,
        )

    # -- cell sizes (the paper's equations) --------------------------------------------------------
    @property
    def disparity_limit_depth(self) -> float:
        """Depth in metres beyond which every point falls into slice 0: f_ref · B / s_dep."""
        return self.fx_ref * self.baseline / self.depth_scale

    def froxel_width(self, depth: np.ndarray | float) -> np.ndarray:
        """Eq. 1: lateral froxel size at planar depth D metres: s_lat · D / f_px (metres)."""
        return self.lateral_scale * np.asarray(depth, dtype=np.float64) / self.fx_ref

    def froxel_depth(self, depth: np.ndarray | float) -> np.ndarray:
        """Eq. 2 (corrected): depth extent of the froxel at D: s_dep · D² / (f_px · B − s_dep · D) metres.

        ``inf`` beyond the disparity limit.
        """
        d = np.asarray(depth, dtype=np.float64)
        denom = self.fx_ref * self.baseline - self.depth_scale * d
        with np.errstate(divide="ignore"):
            return np.where(denom > 0, self.depth_scale * d * d / np.where(denom > 0, denom, 1.0), np.inf)

    # -- per-camera coefficients used by the kernels ----------------------------------------------
    def camera_coefficients(self, cameras: CameraArray) -> tuple[np.ndarray, np.ndarray]:
        """(coef_u, coef_v), each (N, 3) float64: ``u_ref = a·u + b + g·w`` with w = 1/z."""
        a_u = self.fx_ref / cameras.fx
        a_v = self.fy_ref / cameras.fy
        coef_u = np.stack(
            [a_u, self.cx_ref - a_u * cameras.cx, self.fx_ref * (cameras.positions[:, 0] - self.x_ref)], axis=1
        )
        coef_v = np.stack(
            [a_v, self.cy_ref - a_v * cameras.cy, self.fy_ref * (cameras.positions[:, 1] - self.y_ref)], axis=1
        )
        return coef_u, coef_v

    def camera_time_slices(self, cameras: CameraArray, frame: int) -> np.ndarray:
        """Time slice t of every camera's rays in ``frame`` (int32, shape (N,))."""
        n = self.time_subdivisions
        scaled = cameras.trigger_offsets * n
        sub = np.floor(scaled + 1e-6).astype(np.int64)
        t = frame * n + sub
        if t.max(initial=0) >= _keys.WINDOW_SLICE or frame < 0:
            raise KeyRangeError(
                f"frame {frame} with {n} sub-frames gives time slice {int(t.max())}, beyond the key's "
                f"{_keys.T_BITS}-bit time field (max {_keys.WINDOW_SLICE - 1}); froxelize fewer frames at once "
                "(froxwarp.video streams a video in windows)"
            )
        return t.astype(np.int32)

    # -- keys ↔ cell indices ↔ geometry ------------------------------------------------------------
    def pack(self, i, j, k, t=0) -> np.ndarray:
        """Cell indices → uint64 keys (numpy). Raises :class:`KeyRangeError` for indices that do not fit."""
        i, j, k, t = (np.asarray(x, dtype=np.int64) for x in (i, j, k, t))
        ib, jb = i + self.IJ_BIAS, j + self.IJ_BIAS
        for name, value, limit in (("i", ib, _keys.IJ_LIMIT), ("j", jb, _keys.IJ_LIMIT), ("k", k, _keys.K_LIMIT),
                                   ("t", t, _keys.T_LIMIT)):
            bad = (value < 0) | (value >= limit)
            if np.any(bad):
                raw = (value - self.IJ_BIAS if name in "ij" else value)[bad].ravel()[0]
                raise KeyRangeError(f"froxel index {name} = {int(raw)} does not fit the key's bit field")
        return (
            (t.astype(np.uint64) << np.uint64(self.K_BITS + 2 * self.IJ_BITS))
            | (jb.astype(np.uint64) << np.uint64(self.K_BITS + self.IJ_BITS))
            | (ib.astype(np.uint64) << np.uint64(self.K_BITS))
            | k.astype(np.uint64)
        )

    def unpack(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """uint64 keys → (i, j, k, t) int64 arrays."""
        keys = np.asarray(keys, dtype=np.uint64)
        k = (keys & np.uint64((1 << self.K_BITS) - 1)).astype(np.int64)
        i = ((keys >> np.uint64(self.K_BITS)) & np.uint64((1 << self.IJ_BITS) - 1)).astype(np.int64) - self.IJ_BIAS
        j = ((keys >> np.uint64(self.K_BITS + self.IJ_BITS)) & np.uint64((1 << self.IJ_BITS) - 1)).astype(
            np.int64
        ) - self.IJ_BIAS
        t = (keys >> np.uint64(self.K_BITS + 2 * self.IJ_BITS)).astype(np.int64)
        return i, j, k, t

    def cell_of(self, points: np.ndarray, *, t: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(i, j, k) of world points (…, 3) in metres (numpy reference; the kernels do the same)."""
        p = np.asarray(points, dtype=np.float64)
        with np.errstate(divide="ignore"):
            w = 1.0 / p[..., 2]
        u_ref = self.fx_ref * (p[..., 0] - self.x_ref) * w + self.cx_ref
        v_ref = self.fy_ref * (p[..., 1] - self.y_ref) * w + self.cy_ref
        return (
            np.floor(u_ref / self.lateral_scale + 0.5).astype(np.int64),
            np.floor(v_ref / self.lateral_scale + 0.5).astype(np.int64),
            np.floor(self.fx_ref * self.baseline * w / self.depth_scale).astype(np.int64),
        )

    def inverse_depth_bounds(self, k) -> tuple[np.ndarray, np.ndarray]:
        """Inverse-depth interval [w0, w1) of slice k, in 1/metres (w0 = 0 for slice 0: includes inf)."""
        k = np.asarray(k, dtype=np.float64)
        step = self.depth_scale / (self.fx_ref * self.baseline)
        return k * step, (k + 1) * step

    def cell_bounds(self, i, j, k) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo, hi), each (…, 3) metres, of cells (i, j, k); hi z = inf in slice 0."""
        w0, w1 = self.inverse_depth_bounds(k)
        with np.errstate(divide="ignore"):
            z_near, z_far = 1.0 / w1, 1.0 / w0
        i, j = np.asarray(i, dtype=np.float64), np.asarray(j, dtype=np.float64)
        s = self.lateral_scale
        xs = [((i + d) * s - self.cx_ref) / self.fx_ref for d in (-0.5, 0.5)]
        ys = [((j + d) * s - self.cy_ref) / self.fy_ref for d in (-0.5, 0.5)]
        with np.errstate(invalid="ignore"):
            cx = np.stack([xs[0] * z_near, xs[0] * z_far, xs[1] * z_near, xs[1] * z_far])
            cy = np.stack([ys[0] * z_near, ys[0] * z_far, ys[1] * z_near, ys[1] * z_far])
        cx = np.nan_to_num(cx, nan=0.0)
        cy = np.nan_to_num(cy, nan=0.0)
        lo = np.stack([cx.min(0) + self.x_ref, cy.min(0) + self.y_ref, z_near], axis=-1)
        hi = np.stack([cx.max(0) + self.x_ref, cy.max(0) + self.y_ref, z_far], axis=-1)
        return lo, hi

    def cell_center(self, i, j, k) -> np.ndarray:
        """Cell centre (…, 3) in metres: reference pixel (i, j)·s_lat at the slice's mid inverse depth."""
        w0, w1 = self.inverse_depth_bounds(k)
        z = 2.0 / (w0 + w1)
        return self.ref_to_world(np.asarray(i) * self.lateral_scale, np.asarray(j) * self.lateral_scale, 1.0 / z)

    def ref_to_world(self, u_ref, v_ref, w) -> np.ndarray:
        """Reference-camera pixel (u_ref, v_ref) at inverse depth w (1/m) → world point (…, 3) metres."""
        u_ref, v_ref, w = (np.asarray(x, dtype=np.float64) for x in (u_ref, v_ref, w))
        with np.errstate(divide="ignore", invalid="ignore"):
            z = 1.0 / w
            x = np.where(w > 0, (u_ref - self.cx_ref) / self.fx_ref * z, np.sign(u_ref - self.cx_ref) * np.inf)
            y = np.where(w > 0, (v_ref - self.cy_ref) / self.fy_ref * z, np.sign(v_ref - self.cy_ref) * np.inf)
        return np.stack([x + self.x_ref, y + self.y_ref, z], axis=-1)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> FroxelGrid:
        return cls(**d)
