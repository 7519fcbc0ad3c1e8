"""FroxelField: the froxel-centred representation of a light field.

A sparse set of froxels, sorted by key (canonical order: time, reference row, column, depth slice), with
per-froxel statistics and the CSR lists of the rays each froxel holds.

Per froxel ``f`` (length ``num_froxels``):
  ``keys`` uint64 (see :mod:`froxwarp.kernels.keys`), ``counts`` rays, ``camera_counts`` distinct
  cameras, ``mean_color`` and ``spread`` (per-channel population std) on the **0–1** colour scale,
  ``centroid_ref`` mean (u_ref, v_ref, 1/z) of the rays' scene points in reference pixels and 1/metres,
  ``depth_range`` (min z, max z) planar metres, and ``offsets`` (length ``num_froxels + 1``): the rays of
  froxel f are CSR positions ``offsets[f] : offsets[f+1]``.

Per ray ``q`` (length ``num_rays``), ordered by froxel, then (camera, v, u):
  ``ray_color`` (q, 3) in the source dtype (uint8 0–255, or float 0–1; ``color_scale`` maps to 1.0),
  ``ray_depth`` planar metres (inf = background), ``ray_camera`` capture camera (−1 for a synthetic ray
  made by reduction), ``ray_pixel`` (u, v) pixel in that camera (−1, −1 for synthetic rays).

Reduced fields (``reduction`` is not None) keep every froxel and its statistics (``camera_counts``,
``mean_color``, ``spread``, ``centroid_ref``, ``depth_range`` describe the froxel *before* reduction),
while ``counts`` / ``offsets`` / ``ray_*`` hold only the kept rays. A kept ray that summarises several
(a mean or median) is *synthetic*: ``ray_camera = -1``, ``ray_pixel = (-1, -1)``, ``ray_depth`` = the
froxel's median depth. ``classes`` (int32 per froxel, see :mod:`froxwarp.classification`) is set once a field
has been classified; None before.

Optional per-froxel label arrays, present when the light field had a label image (e.g. Blender's Object
Index pass): ``majority_label`` int32 (the most frequent label among the froxel's rays, ties → lowest;
−1 for none) and ``label_purity`` float32 (that label's share of the rays, 0–1). Reduction keeps them.

``color_encoding`` is the source's colour encoding, ``"srgb"`` (display values) or ``"linear"``
(scene-referred radiance); the classifier reads it to compare against its 8-bit sRGB thresholds.

The element types and shapes of every array are one table, :data:`FIELD_SCHEMA` (the ``.froxel`` store
and :meth:`FroxelField.check_invariants` read it). Arrays are Warp arrays on :attr:`FroxelField.device`; :meth:`numpy` and the ``np_*`` helpers give copies
(zero-copy views on the CPU device).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import warp as wp

from .cameras import CameraArray
from .grid import FroxelGrid
from .lightfield import check_color_encoding

__all__ = ["FroxelField", "FieldArray", "FIELD_SCHEMA", "FIELD_ARRAYS", "RAY_ARRAYS", "FROXEL_ARRAYS",
           "OPTIONAL_ARRAYS", "InvariantError"]


@dataclasses.dataclass(frozen=True)
class FieldArray:
    """The schema of one :class:`FroxelField` array (the ``.froxel`` format stores exactly these).

    Attributes:
        name: the FroxelField attribute.
        length: what the first dimension counts: ``"F"`` froxels, ``"F+1"`` (offsets) or ``"R"`` stored rays.
        dtypes: little-endian numpy dtype → Warp dtype of the array, one entry per element type it may have
            (ray colours keep their source dtype).
        shape: the numpy shape after the first dimension (``(3,)`` for a ``vec3f`` array read as numpy).
        optional: the field holds None when absent (classes, the label summary).
    """

    name: str
    length: str
    dtypes: dict[np.dtype, Any]
    shape: tuple[int, ...] = ()
    optional: bool = False

    def numpy_shape(self, lengths: Mapping[str, int]) -> tuple[int, ...]:
        """The numpy shape of this array in a field of ``lengths`` (``FroxelField.lengths``)."""
        return (lengths[self.length],) + self.shape

    def check(self, dtype: np.dtype, shape: tuple[int, ...], lengths: Mapping[str, int], where: str, *,
              error: type[Exception] = ValueError) -> None:
        """Raise ``error`` (message starting with ``where``) unless numpy ``dtype`` and ``shape`` fit the schema."""
        expected = self.numpy_shape(lengths)
        if np.dtype(dtype).newbyteorder("<") not in self.dtypes or tuple(shape) != expected:
            names = " or ".join(d.str for d in self.dtypes)
            raise error(f"{where}: array {self.name!r} is {np.dtype(dtype).str} {tuple(shape)}; expected {names} "
                        f"{expected} (F = {lengths['F']} froxels, R = {lengths['R']} rays)")


def _schema(*arrays: FieldArray) -> dict[str, FieldArray]:
    return {a.name: a for a in arrays}


_I4, _F4 = {np.dtype("<i4"): wp.int32}, np.dtype("<f4")
#: Every array a field may hold, in the order fields list and files store them.
FIELD_SCHEMA: dict[str, FieldArray] = _schema(
    FieldArray("keys", "F", {np.dtype("<u8"): wp.uint64}),
    FieldArray("counts", "F", _I4),
    FieldArray("offsets", "F+1", _I4),
    FieldArray("camera_counts", "F", _I4),
    FieldArray("mean_color", "F", {_F4: wp.vec3f}, (3,)),
    FieldArray("spread", "F", {_F4: wp.vec3f}, (3,)),
    FieldArray("centroid_ref", "F", {_F4: wp.vec3f}, (3,)),
    FieldArray("depth_range", "F", {_F4: wp.vec2f}, (2,)),
    FieldArray("ray_color", "R", {np.dtype("|u1"): wp.uint8, np.dtype("<f2"): wp.float16, _F4: wp.float32}, (3,)),
    FieldArray("ray_depth", "R", {_F4: wp.float32}),
    FieldArray("ray_camera", "R", _I4),
    FieldArray("ray_pixel", "R", {np.dtype("<i4"): wp.vec2i}, (2,)),
    FieldArray("classes", "F", _I4, optional=True),
    FieldArray("majority_label", "F", _I4, optional=True),
    FieldArray("label_purity", "F", {_F4: wp.float32}, optional=True),
)
#: Per-froxel array names every field holds (``offsets`` has one more entry).
FROXEL_ARRAYS = tuple(n for n, a in FIELD_SCHEMA.items() if a.length != "R" and not a.optional)
#: Per-ray array names.
RAY_ARRAYS = tuple(n for n, a in FIELD_SCHEMA.items() if a.length == "R" and not a.optional)
FIELD_ARRAYS = FROXEL_ARRAYS + RAY_ARRAYS
#: Per-froxel arrays a field may hold (None when absent): classes and the label summary.
OPTIONAL_ARRAYS = tuple(n for n, a in FIELD_SCHEMA.items() if a.optional)


class InvariantError(RuntimeError):
    """A froxel-field invariant does not hold (a bug, never bad input)."""


@dataclasses.dataclass(eq=False)
class FroxelField:
    """The froxel-centred light field (see module docstring for the arrays and their units).

    Attributes:
        grid: the froxel raster.
        cameras: the capture camera array (camera indices in ``ray_camera`` refer to it).
        num_frames: frames of the source light field (1 for 4D).
        frame_rate: frames per second of a light-field video, or None.
        color_scale: stored ray colour value that means 1.0 (255 for uint8 sources).
        input_rays: all rays of the source light field, valid or not.
        invalid_rays: (T, N) int64, rays with invalid depth per frame and camera (not binned).
        reduction: None for a full field, else the reduction mode that produced it.
        classes: per-froxel classes once classified, else None.
        color_encoding: ``"srgb"`` or ``"linear"``, the source light field's colour encoding.
        majority_label, label_purity: per-froxel label summary when the source had labels, else None.
        first_frame: recording frame of the field's frame 0 (a window of a streamed video; 0 otherwise).
        info: diagnostics (hash capacity and growths, stage timings in seconds when requested).
    """

    grid: FroxelGrid
    cameras: CameraArray
    num_frames: int
    frame_rate: float | None
    color_scale: float
    input_rays: int
    invalid_rays: np.ndarray
    keys: wp.array
    counts: wp.array
    offsets: wp.array
    camera_counts: wp.array
    mean_color: wp.array
    spread: wp.array
    centroid_ref: wp.array
    depth_range: wp.array
    ray_color: wp.array
    ray_depth: wp.array
    ray_camera: wp.array
    ray_pixel: wp.array
    reduction: str | None = None
    classes: wp.array | None = None
    color_encoding: str = "srgb"
    majority_label: wp.array | None = None
    label_purity: wp.array | None = None
    first_frame: int = 0
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        check_color_encoding(self.color_encoding, where="FroxelField.color_encoding")

    # -- sizes ------------------------------------------------------------------------------------
    @property
    def device(self) -> wp.context.Device:
        return self.keys.device

    @property
    def num_froxels(self) -> int:
        return int(self.keys.shape[0])

    @property
    def num_rays(self) -> int:
        """Rays stored (after reduction: the kept rays)."""
        return int(self.ray_depth.shape[0])

    @property
    def num_invalid_rays(self) -> int:
        return int(self.invalid_rays.sum())

    @property
    def valid_input_rays(self) -> int:
        return self.input_rays - self.num_invalid_rays

    @property
    def lengths(self) -> dict[str, int]:
        """The array lengths of :data:`FIELD_SCHEMA`: ``{"F": froxels, "F+1": froxels + 1, "R": stored rays}``."""
        return {"F": self.num_froxels, "F+1": self.num_froxels + 1, "R": self.num_rays}

    @property
    def nbytes(self) -> int:
        """Device memory held by the field's arrays, in bytes."""
        return int(sum(array.capacity for array in self.arrays().values()))

    @property
    def has_labels(self) -> bool:
        return self.majority_label is not None

    def arrays(self) -> dict[str, wp.array]:
        """Every array the field holds, in :data:`FIELD_SCHEMA` order, optional ones when present."""
        return {name: getattr(self, name) for name in FIELD_SCHEMA if getattr(self, name) is not None}

    @property
    def bytes_per_ray(self) -> float:
        return self.nbytes / max(1, self.num_rays)

    # -- device scratch ---------------------------------------------------------------------------
    def per_froxel(self, dtype) -> wp.array:
        """An uninitialised Warp array of one ``dtype`` value per froxel, on the field's device."""
        return wp.empty(self.num_froxels, dtype=dtype, device=self.device)

    def per_ray(self, dtype, *, zeros: bool = False) -> wp.array:
        """One ``dtype`` value per stored ray, at least one (kernel scratch, flags), on the field's device."""
        return (wp.zeros if zeros else wp.empty)(max(1, self.num_rays), dtype=dtype, device=self.device)

    # -- numpy access -----------------------------------------------------------------------------
    def numpy(self, name: str) -> np.ndarray:
        """One array as numpy (zero-copy on CPU; a copy from CUDA). ``ray_pixel`` → (R, 2) int32, vectors → (n, d)."""
        if name not in FIELD_SCHEMA:
            raise KeyError(f"unknown field array {name!r}; choose from {tuple(FIELD_SCHEMA)}")
        array = getattr(self, name)
        if array is None:
            raise KeyError(f"this field has no {name!r} array")
        return array.numpy()

    def ijkt(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cell indices (i, j, k, t) of every froxel (int64)."""
        return self.grid.unpack(self.numpy("keys"))

    def froxel_frame(self) -> np.ndarray:
        """Source frame of every froxel (t // time_subdivisions)."""
        return self.ijkt()[3] // self.grid.time_subdivisions

    def centroid(self) -> np.ndarray:
        """Mean scene point of every froxel in world metres, (F, 3); ±inf for background froxels."""
        c = self.numpy("centroid_ref").astype(np.float64)
        return self.grid.ref_to_world(c[:, 0], c[:, 1], c[:, 2])

    def froxel_rays(self, f: int) -> dict[str, np.ndarray]:
        """The rays of froxel ``f``: colour (0–1 float32), depth, camera, pixel."""
        if not 0 <= f < self.num_froxels:
            raise IndexError(f"froxel {f} out of range (field has {self.num_froxels})")
        off = self.numpy("offsets")
        sl = slice(int(off[f]), int(off[f + 1]))
        return {
            "color": self.numpy("ray_color")[sl].astype(np.float32) / np.float32(self.color_scale),
            "depth": self.numpy("ray_depth")[sl],
            "camera": self.numpy("ray_camera")[sl],
            "pixel": self.numpy("ray_pixel")[sl],
        }

    def ray_froxel(self) -> np.ndarray:
        """Froxel id of every stored ray (int32, length num_rays)."""
        return np.repeat(np.arange(self.num_froxels, dtype=np.int32), self.numpy("counts"))

    # -- invariants -------------------------------------------------------------------------------
    def check_invariants(self, *, full: bool = True) -> None:
        """Raise :class:`InvariantError` unless the field is consistent.

        Always (one element read back, so cheap on CUDA): offsets[-1] = stored rays, and for a full
        (unreduced) field = valid input rays — every valid ray landed in exactly one froxel. With ``full``:
        Σ counts = offsets[-1], keys strictly increasing (canonical, unique), offsets = scan of counts,
        every froxel non-empty, camera counts within [1, count], every array of its :data:`FIELD_SCHEMA` length
        and element type.
        """
        n = self.num_froxels
        total = int(self.offsets[n : n + 1].numpy()[0])  # one element: cheap on any device
        if total != self.num_rays:
            raise InvariantError(f"ray count not conserved: offsets[-1] = {total}, stored rays = {self.num_rays}")
        if self.reduction is None and total != self.valid_input_rays:
            raise InvariantError(
                f"every valid ray must land in exactly one froxel: Σ counts = {total} but the light field has "
                f"{self.valid_input_rays} valid rays ({self.input_rays} rays, {self.num_invalid_rays} invalid)"
            )
        if not full:
            return
        counts = self.numpy("counts")
        off = self.numpy("offsets")
        if int(counts.sum(dtype=np.int64)) != total:
            raise InvariantError(f"ray count not conserved: Σ counts = {int(counts.sum())}, offsets[-1] = {total}")
        keys = self.numpy("keys")
        if keys.size > 1 and not np.all(keys[1:] > keys[:-1]):
            raise InvariantError("froxel keys are not strictly increasing (canonical order broken or duplicates)")
        if off[0] != 0 or not np.array_equal(np.diff(off), counts):
            raise InvariantError("offsets are not the exclusive scan of counts")
        if counts.size and counts.min() < 1:
            raise InvariantError("an empty froxel is stored")
        cams = self.numpy("camera_counts")
        if np.any(cams < 1) or (self.reduction is None and np.any(cams > counts)):
            raise InvariantError("camera_counts outside [1, counts]")
        lengths = self.lengths
        for name, array in self.arrays().items():
            spec = FIELD_SCHEMA[name]
            if array.shape[0] != lengths[spec.length] or array.dtype not in spec.dtypes.values():
                raise InvariantError(f"{name} is {wp.types.type_repr(array.dtype)} of {array.shape[0]} entries; "
                                     f"expected {spec.length} = {lengths[spec.length]} entries")
        if (self.majority_label is None) != (self.label_purity is None):
            raise InvariantError("majority_label and label_purity come together")

    # -- conversion -------------------------------------------------------------------------------
    def to(self, device: str | wp.context.Device) -> FroxelField:
        """A copy of the field on another Warp device."""
        arrays = {name: wp.clone(array, device=device) for name, array in self.arrays().items()}
        return dataclasses.replace(self, **arrays, info=dict(self.info))

    def summary(self) -> dict[str, Any]:
        """Sizes and conservation numbers as a JSON-serialisable dict."""
        return {
            "froxels": self.num_froxels,
            "rays": self.num_rays,
            "input_rays": self.input_rays,
            "invalid_rays": self.num_invalid_rays,
            "rays_per_froxel": self.num_rays / max(1, self.num_froxels),
            "bytes": self.nbytes,
            "bytes_per_ray": self.bytes_per_ray,
            "device": str(self.device),
            "reduction": self.reduction,
            "grid": self.grid.to_dict(),
            "frames": self.num_frames,
            "color_encoding": self.color_encoding,
            "labels": self.has_labels,
        }

    def __repr__(self) -> str:
        red = f", reduced by {self.reduction}" if self.reduction else ""
        return (
            f"FroxelField({self.num_froxels} froxels, {self.num_rays} rays of {self.input_rays} "
            f"({self.num_invalid_rays} invalid), {self.num_frames} frame(s), {self.nbytes / 2**20:.1f} MiB on "
            f"{self.device}{red})"
        )
