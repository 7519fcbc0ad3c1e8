"""The light field: colour and planar depth per camera (and per frame, for 5D light-field video).

Array layout: colour ``(T, N, H, W, 3)`` and depth ``(T, N, H, W)``, with ``T`` frames (4D: T = 1),
``N`` cameras of a :class:`~froxwarp.cameras.CameraArray`, images ``H × W``. A ray is identified by
``(frame, camera, v, u)`` and its flat ray index ``((frame · N + camera) · H + v) · W + u``.

* Colour is kept in its source dtype to stay compact: ``uint8`` (0–255), ``float16`` or ``float32``
  (0–1 nominal, HDR values above 1 allowed). :meth:`LightField.color_float` reads it as 0–1 float32.
* Depth is planar depth in metres, float32; ``+inf`` is background (a ray from infinitely far away).
  NaN, ``-inf`` and values ``<= 0`` are **invalid rays**: counted, reported, never binned.
* Depth may be absent (``LightField(cameras, color, None)``: a real capture is colour only): ``has_depth``
  is False, ``depth`` is None, and everything that needs depth (the transform, DIBR, ray validity) raises
  :class:`NoDepthError`, one line saying to estimate it first (:func:`froxwarp.estimate_depth`, or
  ``--depth estimate`` on the command line). ``replace(depth=...)`` adds it, ``without_depth()`` drops it.
* Colour encoding (:data:`COLOR_ENCODINGS`): ``"srgb"`` — display-referred values (8-bit PNG, pyrender,
  the HCI benchmark); ``"linear"`` — scene-referred radiance (EXR renders; may exceed 1). The paper's
  classification thresholds are defined on the 8-bit sRGB display scale; the classifier converts
  linear colour to it (:func:`froxwarp.classification.classify`). Default: ``srgb`` for uint8 colour,
  ``linear`` for float colour; readers set it explicitly.
* Labels (optional): an integer image per view and frame, ``(T, N, H, W)`` int32 — e.g. Blender's
  Object Index or Material Index pass, or any user segmentation. The transform carries them through
  as each froxel's majority label and label purity.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .cameras import CameraArray

__all__ = ["LightField", "COLOR_DTYPES", "COLOR_ENCODINGS", "NoDepthError", "check_color_encoding",
           "default_color_encoding"]

#: Colour dtypes a light field may hold, with the value that maps to 1.0.
COLOR_DTYPES = {np.dtype(np.uint8): 255.0, np.dtype(np.float16): 1.0, np.dtype(np.float32): 1.0}
#: Colour encodings: display-referred sRGB values, or scene-referred linear radiance.
COLOR_ENCODINGS = ("srgb", "linear")


def default_color_encoding(dtype: np.dtype) -> str:
    """The encoding assumed when none is given: ``srgb`` for uint8 colour, ``linear`` for float colour."""
    return "srgb" if np.dtype(dtype) == np.uint8 else "linear"


class NoDepthError(ValueError):
    """An operation that needs depth got a light field without it (one line: estimate depth first)."""


def check_color_encoding(encoding: str, *, where: str = "color_encoding") -> str:
    """``encoding`` if it is one of :data:`COLOR_ENCODINGS`, else a one-line ``ValueError``."""
    if encoding not in COLOR_ENCODINGS:
        raise ValueError(f"{where} must be one of {COLOR_ENCODINGS}, got {encoding!r}")
    return encoding


class LightField:
    """Colour + planar depth of a planar camera array, for one frame (4D) or several (5D).

    Args:
        cameras: the capture array (its image size must match the arrays).
        color: ``(T, N, H, W, 3)`` or, for 4D, ``(N, H, W, 3)``; uint8, float16 or float32.
        depth: ``(T, N, H, W)`` or ``(N, H, W)``; planar depth in metres (float32), ``inf`` = background;
            ``None`` for a light field without depth (colour only: estimate it with
            :func:`froxwarp.estimate_depth` before the transform).
        labels: optional integer label per pixel, ``(T, N, H, W)`` or ``(N, H, W)`` (stored int32).
        color_encoding: ``"srgb"`` or ``"linear"`` (see the module docstring); None: ``srgb`` for
            uint8 colour, ``linear`` for float colour.
        frame_rate: frames per second of a light-field video (``None`` for a still light field).
        first_frame: index of frame 0 of these arrays in the whole recording (a window of a streamed
            video, :mod:`froxwarp.video`; 0 otherwise). Times (``render(..., time=)``) are in recording frames.
        name: free-form label (scene name, source folder).
        copy: copy the arrays (default: keep the caller's arrays when they already have the right
            dtype and layout, so a light field needs no more memory than its input).

    Raises:
        ValueError: naming the field and the offending index or value when shapes, dtypes, colours or
            the camera array do not fit together.
    """

    def __init__(
        self,
        cameras: CameraArray,
        color: np.ndarray,
        depth: np.ndarray | None,
        *,
        labels: np.ndarray | None = None,
        color_encoding: str | None = None,
        frame_rate: float | None = None,
        first_frame: int = 0,
        name: str = "",
        copy: bool = False,
    ):
        if not isinstance(cameras, CameraArray):
            raise TypeError(f"cameras must be a CameraArray, got {type(cameras).__name__}")
        color = np.asarray(color)
        if color.ndim == 4:
            color = color[None]
        if color.ndim != 5 or color.shape[-1] != 3:
            raise ValueError(f"color must have shape (T, N, H, W, 3) or (N, H, W, 3), got {color.shape}")
        if depth is not None:
            depth = np.asarray(depth)
            if depth.ndim == 3:
                depth = depth[None]
            if depth.ndim != 4:
                raise ValueError(f"depth must have shape (T, N, H, W) or (N, H, W), got {depth.shape}")
            if color.shape[:4] != depth.shape:
                raise ValueError(f"color shape {color.shape} and depth shape {depth.shape} disagree in (T, N, H, W)")
        t, n, h, w = color.shape[:4]
        if t == 0:
            shapes = f"color {color.shape}" + (f", depth {depth.shape}" if depth is not None else "")
            raise ValueError(f"light field has no frames ({shapes}); it needs at least one")
        if n != len(cameras):
            raise ValueError(f"light field has {n} views but the camera array has {len(cameras)} cameras")
        if (w, h) != (cameras.width, cameras.height):
            raise ValueError(
                f"light field images are {w}x{h} but the camera array expects {cameras.width}x{cameras.height}"
            )
        if color.dtype not in COLOR_DTYPES:
            if np.issubdtype(color.dtype, np.floating):
                color = color.astype(np.float32)
            else:
                raise ValueError(
                    f"color dtype {color.dtype} is not supported: use uint8 (0-255), float16 or float32 (0-1)"
                )
        if depth is not None and depth.dtype != np.float32:
            if not np.issubdtype(depth.dtype, np.floating):
                raise ValueError(f"depth must be floating point metres, got dtype {depth.dtype}")
            depth = depth.astype(np.float32)
        color = np.array(color, copy=True, order="C") if copy else np.ascontiguousarray(color)
        if depth is not None:
            depth = np.array(depth, copy=True, order="C") if copy else np.ascontiguousarray(depth)
        if color.dtype != np.uint8:
            for fi in range(t):
                for ci in range(n):
                    bad = ~np.isfinite(color[fi, ci])
                    if bad.any():
                        v, u, ch = (int(x) for x in np.argwhere(bad)[0])
                        raise ValueError(
                            f"color[frame={fi}, camera={ci}, v={v}, u={u}, channel={ch}] is not finite "
                            f"({color[fi, ci, v, u, ch]}); colours must be finite"
                        )
                    if (color[fi, ci] < 0).any():
                        v, u, ch = (int(x) for x in np.argwhere(color[fi, ci] < 0)[0])
                        raise ValueError(
                            f"color[frame={fi}, camera={ci}, v={v}, u={u}, channel={ch}] = "
                            f"{color[fi, ci, v, u, ch]} is negative; colours must be >= 0"
                        )
        if labels is not None:
            labels = _check_labels(labels, color.shape[:4], copy=copy)
        color_encoding = (default_color_encoding(color.dtype) if color_encoding is None
                          else check_color_encoding(color_encoding))
        if frame_rate is not None and not (np.isfinite(frame_rate) and frame_rate > 0):
            raise ValueError(f"frame_rate must be positive frames per second, got {frame_rate}")
        if int(first_frame) != first_frame or first_frame < 0:
            raise ValueError(f"first_frame must be an integer >= 0, got {first_frame}")
        self.cameras = cameras
        self.color = color
        self.depth = depth
        self.labels = labels
        self.color_encoding = color_encoding
        self.frame_rate = None if frame_rate is None else float(frame_rate)
        self.first_frame = int(first_frame)
        self.name = str(name)
        self._invalid_counts: np.ndarray | None = None

    # -- shape ------------------------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return self.color.shape[0]

    @property
    def num_cameras(self) -> int:
        return self.color.shape[1]

    @property
    def height(self) -> int:
        return self.color.shape[2]

    @property
    def width(self) -> int:
        return self.color.shape[3]

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """``(T, N, H, W)``: frames, cameras, image height and width (pixels)."""
        return tuple(int(x) for x in self.color.shape[:4])

    @property
    def num_rays(self) -> int:
        """All rays (valid or not): T · N · H · W."""
        t, n, h, w = self.shape
        return t * n * h * w

    @property
    def has_depth(self) -> bool:
        """Whether the light field has per-view depth (False: colour only; estimate it before the transform)."""
        return self.depth is not None

    def require_depth(self, where: str = "this operation") -> np.ndarray:
        """The depth ``(T, N, H, W)``; :class:`NoDepthError` (one line naming ``where``) when there is none."""
        if self.depth is None:
            name = f" {self.name!r}" if self.name else ""
            raise NoDepthError(f"{where}: the light field{name} has no depth; estimate it first with "
                               "fw.estimate_depth(lf) (command line: --depth estimate)")
        return self.depth

    @property
    def is_video(self) -> bool:
        return self.num_frames > 1

    @property
    def color_scale(self) -> float:
        """The stored colour value that means 1.0 (255 for uint8, 1 for float)."""
        return COLOR_DTYPES[self.color.dtype]

    @property
    def nbytes(self) -> int:
        return int(self.color.nbytes + (0 if self.depth is None else self.depth.nbytes)
                   + (0 if self.labels is None else self.labels.nbytes))

    @property
    def has_labels(self) -> bool:
        return self.labels is not None

    # -- validity ---------------------------------------------------------------------------------
    def invalid_counts(self) -> np.ndarray:
        """Invalid rays (NaN, −inf or ≤ 0 depth) per (frame, camera), shape (T, N), int64.

        Raises:
            NoDepthError: the light field has no depth (validity is a property of depth).
        """
        self.require_depth("invalid_counts()")
        if self._invalid_counts is None:
            counts = np.zeros(self.depth.shape[:2], dtype=np.int64)
            for fi in range(self.num_frames):
                for ci in range(self.num_cameras):
                    d = self.depth[fi, ci]
                    counts[fi, ci] = int(np.count_nonzero(~(d > 0)))  # NaN compares False
            self._invalid_counts = counts
        return self._invalid_counts

    @property
    def num_invalid_rays(self) -> int:
        return int(self.invalid_counts().sum())

    @property
    def num_valid_rays(self) -> int:
        return self.num_rays - self.num_invalid_rays

    def validity_report(self) -> str:
        """One line per (frame, camera) that has invalid rays; empty string when all rays are valid; one line
        saying so for a light field without depth."""
        if self.depth is None:
            return "no depth: every ray's validity is unknown until depth is estimated (fw.estimate_depth)"
        lines = []
        counts = self.invalid_counts()
        for fi, ci in zip(*np.nonzero(counts)):
            lines.append(
                f"frame {fi} camera {ci}: {counts[fi, ci]} of {self.height * self.width} rays have invalid "
                "depth (NaN or <= 0)"
            )
        return "\n".join(lines)

    # -- access -----------------------------------------------------------------------------------
    def color_float(self, frame: int = 0, camera: int | None = None) -> np.ndarray:
        """Colour as 0–1 float32: ``(N, H, W, 3)`` for a frame, or ``(H, W, 3)`` for one camera."""
        c = self.color[frame] if camera is None else self.color[frame, camera]
        return c.astype(np.float32) / np.float32(self.color_scale)

    def view(self, camera: int, frame: int = 0) -> tuple[np.ndarray, np.ndarray | None]:
        """(colour (H, W, 3) in source dtype, depth (H, W) metres or None without depth) of one camera and frame."""
        return self.color[frame, camera], None if self.depth is None else self.depth[frame, camera]

    def frames(self, frames: Sequence[int] | slice) -> LightField:
        """The light field restricted to some of its frames (indices 0 … T − 1 of these arrays; views, no copy
        for a slice). Its ``first_frame`` is the recording frame of the first one kept."""
        index = np.arange(self.num_frames)[frames]
        if index.size == 0:
            raise IndexError(f"frames {frames} selects none of the light field's {self.num_frames} frame(s)")
        return LightField(self.cameras, self.color[frames], None if self.depth is None else self.depth[frames],
                          labels=None if self.labels is None else self.labels[frames],
                          **dict(self._metadata(), first_frame=self.first_frame + int(np.atleast_1d(index)[0])))

    def without_camera(self, camera: int) -> LightField:
        """Leave-one-out: the light field without camera ``camera`` (copies the remaining views)."""
        keep = [k for k in range(self.num_cameras) if k != camera]
        if len(keep) == self.num_cameras:
            raise IndexError(f"camera {camera} is not in this light field")
        return self.select_cameras(keep)

    def select_cameras(self, keep: Sequence[int]) -> LightField:
        """A light field of the cameras ``keep`` (copies)."""
        keep = list(keep)
        return LightField(
            self.cameras.subset(keep), self.color[:, keep], None if self.depth is None else self.depth[:, keep],
            labels=None if self.labels is None else self.labels[:, keep], **self._metadata(),
        )

    def replace(self, **changes) -> LightField:
        """A light field with some of ``cameras``, ``color``, ``depth``, ``labels`` replaced (no copies); the new
        arrays are checked as by the constructor (``depth=None`` drops depth, an array adds or replaces it)."""
        unknown = sorted(set(changes) - {"cameras", "color", "depth", "labels"})
        if unknown:
            raise TypeError(f"replace() got unknown field(s) {unknown}")
        parts = {"cameras": self.cameras, "color": self.color, "depth": self.depth, "labels": self.labels, **changes}
        return LightField(parts.pop("cameras"), parts.pop("color"), parts.pop("depth"), labels=parts.pop("labels"),
                          **self._metadata())

    def restaged(self, color: np.ndarray, depth: np.ndarray, *, labels: np.ndarray | None,
                 first_frame: int) -> LightField:
        """This light field's cameras and metadata over other (T, N, H, W[, 3]) arrays that hold values already
        checked by the constructor — frames copied into staging memory (:mod:`froxwarp.streaming`); no checks,
        no copies."""
        if color.shape[1:] != self.color.shape[1:] or color.dtype != self.color.dtype or depth.shape != color.shape[:4]:
            raise ValueError(f"restaged arrays {color.shape} {color.dtype} / {depth.shape} do not fit the light "
                             f"field's {self.color.shape[1:]} {self.color.dtype}")
        lf = object.__new__(LightField)
        lf.cameras, lf.color, lf.depth, lf.labels = self.cameras, color, depth, labels
        lf.color_encoding, lf.frame_rate, lf.name = self.color_encoding, self.frame_rate, self.name
        lf.first_frame = int(first_frame)
        lf._invalid_counts = None
        return lf

    def set_invalid_counts(self, counts: np.ndarray) -> None:
        """Invalid rays per (frame, camera) counted elsewhere (on the device, :mod:`froxwarp.streaming`), so that
        :meth:`invalid_counts` does not count them again on the host."""
        counts = np.asarray(counts, dtype=np.int64)
        if counts.shape != self.depth.shape[:2]:
            raise ValueError(f"invalid counts of shape {counts.shape}; the light field has (T, N) = {self.depth.shape[:2]}")
        self._invalid_counts = counts

    def without_depth(self) -> LightField:
        """The same colour, cameras and labels without depth (no copies): what a real capture delivers."""
        return self.replace(depth=None)

    def _metadata(self) -> dict:
        return {"color_encoding": self.color_encoding, "frame_rate": self.frame_rate, "first_frame": self.first_frame,
                "name": self.name}

    def __repr__(self) -> str:
        kind = "5D" if self.is_video else "4D"
        return (
            f"LightField({kind}, {self.num_frames} frame(s), {self.cameras.rows}x{self.cameras.cols} cameras, "
            f"{self.width}x{self.height} px, colour {self.color.dtype} {self.color_encoding}, "
            f"{'labels, ' if self.labels is not None else ''}{self.num_rays} rays, "
            f"{f'{self.num_invalid_rays} invalid' if self.has_depth else 'no depth'}"
            f"{', ' + self.name if self.name else ''})"
        )


def _check_labels(labels: np.ndarray, shape: tuple[int, ...], *, copy: bool) -> np.ndarray:
    """Labels as a C-contiguous int32 ``(T, N, H, W)`` array, or a one-line ``ValueError``."""
    labels = np.asarray(labels)
    if labels.ndim == 3:
        labels = labels[None]
    if labels.shape != shape:
        raise ValueError(f"labels must have the depth's shape (T, N, H, W) = {shape}, got {labels.shape}")
    if labels.dtype == np.bool_ or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"labels must be integers (e.g. Blender object indices), got dtype {labels.dtype}")
    if labels.dtype != np.int32:
        info = np.iinfo(np.int32)
        if labels.size and (labels.min() < info.min or labels.max() > info.max):
            raise ValueError(f"labels must fit int32, got values in [{labels.min()}, {labels.max()}]")
        return np.ascontiguousarray(labels, dtype=np.int32)
    return np.array(labels, copy=True, order="C") if copy else np.ascontiguousarray(labels)
