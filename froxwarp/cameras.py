"""Pinhole cameras and planar camera arrays.

Conventions (used everywhere in froxwarp):

* World / array frame: x right, y down, z forward (OpenCV). A planar array lies in the plane z = 0
  with all optical axes parallel to +z; the array centre is the origin.
* Pixel centres sit at integer pixel coordinates ``(u, v)``: column ``u`` (right), row ``v`` (down).
* Intrinsics are in pixels: ``fx, fy`` (focal length over pixel pitch), principal point ``(cx, cy)``.
* Depth is **planar**: the distance along the optical axis in metres, not the length of the ray.
* A camera pose is stored as ``rotation`` (3×3, camera-to-world, columns are the camera's x, y, z axes)
  and ``position`` (camera centre in world metres). Array cameras have ``rotation = I``.
* Two-plane parameterisation P(s, t, u, v): ``s`` is the array column, ``t`` the array row, and camera
  index ``k = t * cols + s`` (row-major, top row first, as in the HCI benchmark); ``u, v`` are the pixel
  column and row of that camera.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence

import numpy as np

from .capture import plan as _plan

__all__ = ["TRIGGER_PATTERNS", "Camera", "CameraArray", "focal_from_hfov", "trigger_pattern"]

#: Named trigger patterns of :func:`trigger_pattern` (the capture planner's, one definition).
TRIGGER_PATTERNS = _plan.TRIGGER_PATTERNS


def focal_from_hfov(width: float, hfov_deg: float) -> float:
    """Focal length in pixels of an image ``width`` pixels wide with a horizontal field of view of
    ``hfov_deg`` degrees: ``fx = (width / 2) / tan(hfov / 2)``. Raises ``ValueError`` outside (0, 180)."""
    hfov = float(hfov_deg)
    if not 0.0 < hfov < 180.0:
        raise ValueError(f"hfov_deg must be in (0, 180) degrees, got {hfov_deg}")
    return (float(width) / 2.0) / float(np.tan(np.radians(hfov) / 2.0))


def trigger_pattern(pattern: str | Sequence[float] | None, rows: int, cols: int) -> np.ndarray:
    """Per-camera trigger offsets in frames, in [0, 1), camera order ``k = row · cols + col``: (rows · cols,).

    ``"sync"`` (or None): all 0; ``"columns"``: col / cols (the paper's column groups, as
    :meth:`CameraArray.subframe_columns`); ``"rows"``: row / rows; ``"checkerboard"``: 0 or 1/2 by the parity
    of row + col; or rows · cols explicit offsets. Raises a one-line ``ValueError`` naming a bad value.
    """
    if int(rows) < 1 or int(cols) < 1:
        raise ValueError(f"trigger_pattern needs rows, cols >= 1, got {rows}x{cols}")
    try:
        return np.asarray(_plan.trigger_offsets(pattern, int(rows), int(cols)), dtype=np.float64)
    except _plan.CaptureError as err:
        raise ValueError(f"trigger pattern: {str(err).removeprefix('--trigger-offsets: ')}") from None


def _whole(value, name: str) -> int:
    """``value`` as an int when it is a whole number (``8``, ``8.0``, ``np.int64(8)``); else a one-line ValueError
    (``2.5`` would otherwise be truncated to 2 without a word)."""
    try:
        whole = int(value)
        exact = whole == value
    except (TypeError, ValueError, OverflowError):
        exact = False
    if not exact or isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a whole number, got {value!r}")
    return whole


def _as_vec(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Camera:
    """One pinhole camera (OpenCV conventions, see module docstring).

    Args:
        width, height: image size in pixels.
        fx, fy: focal length in pixels.
        cx, cy: principal point in pixels (pixel centres at integers).
        position: camera centre in world metres, shape (3,).
        rotation: camera-to-world rotation, shape (3, 3), orthonormal with det +1.
        trigger_offset: capture time offset in frames (sub-framing), in [0, 1).
        index: index in its :class:`CameraArray`, or -1 for a free-standing camera.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    trigger_offset: float = 0.0
    index: int = -1

    def __post_init__(self):
        width, height = _whole(self.width, "camera width"), _whole(self.height, "camera height")
        if width <= 0 or height <= 0:
            raise ValueError(f"camera image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        for name in ("fx", "fy"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"camera {name} must be a positive focal length in pixels, got {value}")
            object.__setattr__(self, name, value)
        for name in ("cx", "cy"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"camera {name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "position", _as_vec(self.position, 3, "camera position"))
        rot = np.asarray(self.rotation, dtype=np.float64)
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise ValueError(f"camera rotation must be a finite 3x3 matrix, got shape {rot.shape}")
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("camera rotation must be orthonormal with determinant +1")
        object.__setattr__(self, "rotation", rot)
        offset = float(self.trigger_offset)
        if not (0.0 <= offset < 1.0):
            raise ValueError(f"camera trigger_offset must be in [0, 1) frames, got {offset}")
        object.__setattr__(self, "trigger_offset", offset)

    # -- construction ------------------------------------------------------------------------------
    @classmethod
    def look_at(
        cls,
        eye: Sequence[float],
        target: Sequence[float],
        *,
        up: Sequence[float] = (0.0, -1.0, 0.0),
        width: int,
        height: int,
        fx: float,
        fy: float | None = None,
        cx: float | None = None,
        cy: float | None = None,
    ) -> Camera:
        """A camera at ``eye`` looking at ``target`` (world metres); ``up`` is world up (default −y)."""
        eye = np.asarray(eye, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - eye
        norm = np.linalg.norm(forward)
        if norm == 0.0:
            raise ValueError("look_at: eye and target coincide")
        z = forward / norm
        x = np.cross(-np.asarray(up, dtype=np.float64), z)
        if np.linalg.norm(x) < 1e-9:
            raise ValueError("look_at: up is parallel to the viewing direction")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(
            width=width,
            height=height,
            fx=fx,
            fy=fx if fy is None else fy,
            cx=(width - 1) / 2.0 if cx is None else cx,
            cy=(height - 1) / 2.0 if cy is None else cy,
            position=eye,
            rotation=np.stack([x, y, z], axis=1),
        )

    def with_(self, **changes) -> Camera:
        """A copy with some fields replaced (e.g. ``cam.with_(width=3840, fx=2 * cam.fx)``)."""
        return dataclasses.replace(self, **changes)

    def scaled(self, factor: float) -> Camera:
        """The same camera with the image resolution scaled by ``factor`` (pixel centres preserved)."""
        w = max(1, int(round(self.width * factor)))
        h = max(1, int(round(self.height * factor)))
        sx, sy = w / self.width, h / self.height
        return self.with_(
            width=w, height=h, fx=self.fx * sx, fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5, cy=(self.cy + 0.5) * sy - 0.5,
        )

    # -- geometry ----------------------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """3×3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def world_to_camera(self) -> np.ndarray:
        """4×4 world-to-camera transform."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = -self.rotation.T @ self.position
        return m

    @property
    def is_axis_aligned(self) -> bool:
        """True when the camera looks along +z with no rotation (a planar-array camera)."""
        return bool(np.array_equal(self.rotation, np.eye(3)))

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points (…, 3) → pixel coordinates (…, 2) and planar depth (…,) in metres."""
        p = np.asarray(points, dtype=np.float64)
        pc = (p - self.position) @ self.rotation
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * pc[..., 0] / z + self.cx
            v = self.fy * pc[..., 1] / z + self.cy
        return np.stack([u, v], axis=-1), z

    def back_project(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixel coordinates (…, 2) and planar depth (…,) in metres → world points (…, 3)."""
        px = np.asarray(pixels, dtype=np.float64)
        z = np.asarray(depth, dtype=np.float64)
        xc = (px[..., 0] - self.cx) / self.fx * z
        yc = (px[..., 1] - self.cy) / self.fy * z
        pc = np.stack([xc, yc, z], axis=-1)
        return pc @ self.rotation.T + self.position

    def pixel_grid(self) -> np.ndarray:
        """Integer pixel-centre coordinates, shape (H, W, 2) as (u, v)."""
        v, u = np.mgrid[0 : self.height, 0 : self.width]
        return np.stack([u, v], axis=-1).astype(np.float64)

    def __repr__(self) -> str:
        return (
            f"Camera(index={self.index}, {self.width}x{self.height}, f=({self.fx:.4g}, {self.fy:.4g}), "
            f"c=({self.cx:.4g}, {self.cy:.4g}), position={np.round(self.position, 6).tolist()}, "
            f"trigger_offset={self.trigger_offset})"
        )


class CameraArray:
    """A planar grid of ``rows × cols`` axis-aligned pinhole cameras sharing one image size.

    Camera ``k = row * cols + col`` sits at ``((col − (cols−1)/2)·spacing_x, (row − (rows−1)/2)·spacing_y, 0)``
    metres (array centre at the origin), unless explicit ``positions`` are given. Intrinsics are shared
    (scalars) or per camera (arrays of length ``rows·cols``); shifted sensors (HCI) are per-camera
    principal points.

    Args:
        rows, cols: grid size (any count; tested up to 17×17 = 289 cameras).
        spacing: distance between neighbouring cameras in metres, one value or ``(x, y)``.
        width, height: image size in pixels.
        fx, fy: focal length in pixels (scalar or per camera); ``fy`` defaults to ``fx``.
        cx, cy: principal point in pixels (scalar or per camera); default: image centre.
        positions: optional explicit (N, 3) camera centres in metres (z must be 0).
        trigger_offsets: per-camera capture offsets in frames, in [0, 1) (sub-framing); default 0.
        pixel_pitch_m, focal_length_m: physical pixel size and focal length in metres, where known.
    """

    def __init__(
        self,
        rows: int,
        cols: int,
        *,
        spacing: float | Sequence[float] = 0.07,
        width: int,
        height: int,
        fx: float | Sequence[float],
        fy: float | Sequence[float] | None = None,
        cx: float | Sequence[float] | None = None,
        cy: float | Sequence[float] | None = None,
        positions: np.ndarray | None = None,
        trigger_offsets: Sequence[float] | None = None,
        pixel_pitch_m: float | None = None,
        focal_length_m: float | None = None,
    ):
        if _whole(rows, "camera array rows") < 1 or _whole(cols, "camera array cols") < 1:
            raise ValueError(f"camera array needs rows, cols >= 1, got {rows}x{cols}")
        self.rows, self.cols = int(rows), int(cols)
        n = self.rows * self.cols
        if n > 65535:
            raise ValueError(f"camera array has {n} cameras; at most 65535 are supported")
        if _whole(width, "camera array width") <= 0 or _whole(height, "camera array height") <= 0:
            raise ValueError(f"camera array image size must be positive, got {width}x{height}")
        self.width, self.height = int(width), int(height)
        sp = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (2,)).copy()
        if not np.all(np.isfinite(sp)) or np.any(sp < 0):
            raise ValueError(f"camera spacing must be finite and >= 0 metres, got {sp.tolist()}")
        self.spacing = sp

        def per_camera(value, default, name, positive=False):
            arr = np.asarray(default if value is None else value, dtype=np.float64)
            if arr.shape not in ((), (1,), (n,)):
                raise ValueError(f"camera array {name} has shape {arr.shape}; expected one value or {n} (one per camera)")
            arr = np.broadcast_to(arr, (n,)).copy()
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise ValueError(f"camera array {name}[{bad}] is not finite: {arr[bad]}")
            if positive and np.any(arr <= 0):
                bad = int(np.flatnonzero(arr <= 0)[0])
                raise ValueError(f"camera array {name}[{bad}] must be a positive focal length in pixels, got {arr[bad]}")
            return arr

        self.fx = per_camera(fx, None, "fx", positive=True)
        self.fy = per_camera(fy, self.fx, "fy", positive=True)
        self.cx = per_camera(cx, (self.width - 1) / 2.0, "cx")
        self.cy = per_camera(cy, (self.height - 1) / 2.0, "cy")
        if positions is None:
            col = np.arange(n) % self.cols
            row = np.arange(n) // self.cols
            positions = np.stack(
                [(col - (self.cols - 1) / 2.0) * sp[0], (row - (self.rows - 1) / 2.0) * sp[1], np.zeros(n)], axis=1
            )
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (n, 3):
            raise ValueError(f"camera positions must have shape ({n}, 3), got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("camera positions must be finite")
        if np.any(pos[:, 2] != 0.0):
            bad = int(np.flatnonzero(pos[:, 2] != 0.0)[0])
            raise ValueError(f"camera {bad} is off the array plane (z = {pos[bad, 2]}); planar arrays need z = 0")
        self.positions = pos
        offs = np.zeros(n) if trigger_offsets is None else np.asarray(trigger_offsets, dtype=np.float64)
        if offs.shape != (n,):
            raise ValueError(f"trigger_offsets must have shape ({n},), got {offs.shape}")
        if not np.all((offs >= 0.0) & (offs < 1.0)):
            bad = int(np.flatnonzero(~((offs >= 0.0) & (offs < 1.0)))[0])
            raise ValueError(f"trigger_offsets[{bad}] = {offs[bad]} must be in [0, 1) frames")
        self.trigger_offsets = offs
        self.pixel_pitch_m = None if pixel_pitch_m is None else float(pixel_pitch_m)
        self.focal_length_m = None if focal_length_m is None else float(focal_length_m)

    # -- container protocol ------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.rows * self.cols

    def __getitem__(self, k: int) -> Camera:
        n = len(self)
        if not isinstance(k, (int, np.integer)):
            raise TypeError(f"camera index must be an integer, got {type(k).__name__}")
        if not -n <= k < n:
            raise IndexError(f"camera index {k} out of range for a {self.rows}x{self.cols} array ({n} cameras)")
        k = int(k) % n
        return Camera(
            width=self.width, height=self.height,
            fx=self.fx[k], fy=self.fy[k], cx=self.cx[k], cy=self.cy[k],
            position=self.positions[k], trigger_offset=self.trigger_offsets[k], index=k,
        )

    def __iter__(self) -> Iterator[Camera]:
        return (self[k] for k in range(len(self)))

    def index(self, row: int, col: int) -> int:
        """Camera index of array row ``row`` (t) and column ``col`` (s)."""
        if not (0 <= row < self.rows and 0 <= col < self.cols):
            raise IndexError(f"(row={row}, col={col}) is outside the {self.rows}x{self.cols} array")
        return row * self.cols + col

    def row_col(self, k: int) -> tuple[int, int]:
        """(row, col) = (t, s) of camera ``k``."""
        return divmod(int(k), self.cols)

    # -- derived quantities ------------------------------------------------------------------------
    @property
    def num_cameras(self) -> int:
        return len(self)

    @property
    def baseline(self) -> float:
        """Largest distance between two cameras along x or y in metres: max((cols−1)·Δx, (rows−1)·Δy).

        For arrays with explicit positions, the larger of the x and y extents of the camera centres.
        """
        ext = self.positions.max(axis=0) - self.positions.min(axis=0)
        return float(max(ext[0], ext[1]))

    @property
    def reference(self) -> Camera:
        """The virtual reference camera at the array centre: mean position and mean intrinsics."""
        return Camera(
            width=self.width, height=self.height,
            fx=float(self.fx.mean()), fy=float(self.fy.mean()),
            cx=float(self.cx.mean()), cy=float(self.cy.mean()),
            position=self.positions.mean(axis=0),
        )

    @property
    def trigger_subdivisions(self) -> int:
        """Smallest n ≤ 64 such that every trigger offset times n is an integer (1 for synchronous capture)."""
        for n in range(1, 65):
            scaled = self.trigger_offsets * n
            if np.all(np.abs(scaled - np.round(scaled)) < 1e-6):
                return n
        raise ValueError(
            f"trigger offsets {self.trigger_offsets.tolist()} are not multiples of 1/n for any n <= 64; "
            "pass time_subdivisions explicitly"
        )

    def with_trigger_offsets(self, offsets: Sequence[float]) -> CameraArray:
        """A copy with new per-camera trigger offsets (fractions of a frame)."""
        return self._copy(trigger_offsets=np.asarray(offsets, dtype=np.float64))

    def with_trigger_pattern(self, pattern: str | Sequence[float] | None) -> CameraArray:
        """A copy triggered by :func:`trigger_pattern` (``"sync"``, ``"columns"``, ``"rows"``,
        ``"checkerboard"`` or explicit per-camera offsets in frames)."""
        return self.with_trigger_offsets(trigger_pattern(pattern, self.rows, self.cols))

    def subframe_columns(self) -> CameraArray:
        """The paper's sub-frame pattern: each array column is one group, triggered at col/cols of a frame."""
        return self.with_trigger_pattern("columns")

    def subset(self, keep: Sequence[int]) -> CameraArray:
        """The cameras ``keep`` (e.g. for leave-one-out); grid shape is kept only in ``positions``.

        The result is a 1×len(keep) array with the original positions and intrinsics.
        """
        keep = np.asarray(keep, dtype=np.int64)
        out = CameraArray(
            1, len(keep), spacing=self.spacing, width=self.width, height=self.height,
            fx=self.fx[keep], fy=self.fy[keep], cx=self.cx[keep], cy=self.cy[keep],
            positions=self.positions[keep], trigger_offsets=self.trigger_offsets[keep],
            pixel_pitch_m=self.pixel_pitch_m, focal_length_m=self.focal_length_m,
        )
        return out

    def _copy(self, **changes) -> CameraArray:
        kwargs = dict(
            spacing=self.spacing, width=self.width, height=self.height, fx=self.fx, fy=self.fy,
            cx=self.cx, cy=self.cy, positions=self.positions, trigger_offsets=self.trigger_offsets,
            pixel_pitch_m=self.pixel_pitch_m, focal_length_m=self.focal_length_m,
        )
        kwargs.update(changes)
        return CameraArray(self.rows, self.cols, **kwargs)

    def to_dict(self) -> dict:
        """JSON-serialisable description (round-trips through :meth:`from_dict`)."""
        return {
            "rows": self.rows, "cols": self.cols, "spacing": self.spacing.tolist(),
            "width": self.width, "height": self.height,
            "fx": self.fx.tolist(), "fy": self.fy.tolist(), "cx": self.cx.tolist(), "cy": self.cy.tolist(),
            "positions": self.positions.tolist(), "trigger_offsets": self.trigger_offsets.tolist(),
            "pixel_pitch_m": self.pixel_pitch_m, "focal_length_m": self.focal_length_m,
        }

    @classmethod
    def from_dict(cls, d: dict) -> CameraArray:
        d = dict(d)
        rows, cols = d.pop("rows"), d.pop("cols")
        d["positions"] = np.asarray(d["positions"], dtype=np.float64)
        return cls(rows, cols, **d)

    def __eq__(self, other) -> bool:
        if not isinstance(other, CameraArray):
            return NotImplemented
        a, b = self.to_dict(), other.to_dict()
        return a == b

    def __repr__(self) -> str:
        return (
            f"CameraArray({self.rows}x{self.cols}, spacing={self.spacing.tolist()} m, {self.width}x{self.height} px, "
            f"fx={self.fx[0]:.6g}{'' if np.all(self.fx == self.fx[0]) else ' (per camera)'}, "
            f"baseline={self.baseline:.6g} m)"
        )
