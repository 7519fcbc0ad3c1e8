"""PLY point clouds of froxel fields: one vertex per froxel, for MeshLab, CloudCompare, Blender or trimesh.

:func:`export_ply` writes a standard PLY 1.0 file (``format binary_little_endian 1.0`` or ``format ascii
1.0``) with a single ``vertex`` element. Vertices follow the field's froxel order (canonical key order),
and each has these properties, in this order:

==============  =====  ============================================================================
property        type   meaning
==============  =====  ============================================================================
x, y, z         float  froxel centroid (mean scene point of its rays), world metres: x right, y down,
                       z forward (OpenCV; viewers with y up show the scene upside down)
red, green,     uchar  mean colour as display values, ``round(255 · clip(c, 0, 1))``: ``c = mean_color`` for
blue                   sRGB sources, ``c = srgb(mean_color)`` (the sRGB transfer curve) for linear ones;
                       HDR values above 1 saturate
ray_count       int    stored rays (after reduction: the kept rays)
camera_count    int    distinct cameras among the froxel's rays
spread_r,       float  per-channel population standard deviation of the ray colours (0–1 scale)
spread_g,
spread_b
frame           int    source frame of the froxel (0 for a 4D field)
froxel          int    froxel index in the field (vertices of skipped froxels leave gaps)
class           uchar  class label, only when classes are given or the field is classified
label           int    majority label of the froxel's rays (e.g. Blender object index; −1: none), only
                       for fields of light fields with labels
label_purity    float  that label's share of the froxel's rays (0–1), with ``label``
==============  =====  ============================================================================

Background froxels (every ray at infinite depth, so the centroid is at infinity) are skipped by default.
With ``include_background=True`` they are placed on the plane at planar depth ``background_depth``
metres, along the direction of their centroid from the reference camera (the reference pixel
``(u_ref, v_ref)`` of their centroid, back-projected to that depth). The default depth is twice the
planar depth of the farthest finite froxel centroid, so the background lies behind every other vertex
(the grid's disparity-limit depth ``f_ref · B / s_dep`` when the field has no finite froxel).
The header's comments name the froxwarp version, the coordinate frame and the background placement.
"""

from __future__ import annotations

import os

import numpy as np
import warp as wp

from .._version import __version__
from ..color import srgb_encode
from ..field import FroxelField
from .store import atomic_write

__all__ = ["export_ply"]

_PLY_TYPES = {np.dtype("<f4"): "float", np.dtype("|u1"): "uchar", np.dtype("<i4"): "int"}


def export_ply(
    path: str | os.PathLike,
    field: FroxelField,
    *,
    classes: np.ndarray | wp.array | None = None,
    binary: bool = True,
    include_background: bool = False,
    background_depth: float | None = None,
) -> int:
    """Write ``field`` as a PLY point cloud, one vertex per froxel (format in the module docstring).

    The file is written atomically (see :func:`froxwarp.io.store.atomic_write`).

    Args:
        path: destination ``.ply`` file.
        field: the froxel field, on any device.
        classes: integer class per froxel (length ``num_froxels``, values 0–255), written as the
            ``class`` property; default ``field.classes``. Without either, no ``class`` property is written.
        binary: ``binary_little_endian`` (compact, exact); False writes ``ascii`` (floats with 9
            significant digits, which reproduce the float32 values exactly).
        include_background: also write the background froxels, placed at ``background_depth``.
        background_depth: planar depth in metres for background froxels (needs ``include_background``);
            default twice the farthest finite centroid's depth (see the module docstring).

    Returns:
        The number of vertices written.

    Raises:
        TypeError: ``field`` is not a :class:`FroxelField`.
        ValueError: ``classes`` has the wrong length, is not integer or does not fit 0–255 (naming the
            first offending froxel), or ``background_depth`` is not a positive finite depth or is given
            without ``include_background``.
    """
    if not isinstance(field, FroxelField):
        raise TypeError(f"export_ply({path}): expected a FroxelField, got {type(field).__name__}")
    if background_depth is not None and not include_background:
        raise ValueError(f"export_ply({path}): background_depth is only used with include_background=True")
    class_ids = _classes(field, classes, path)
    centroid = field.numpy("centroid_ref").astype(np.float64)
    background = ~(centroid[:, 2] > 0)  # inverse depth 0: every ray at infinity
    if background_depth is not None:
        far = float(background_depth)
    elif background.all():
        far = field.grid.disparity_limit_depth
    else:
        far = 2.0 / float(centroid[~background, 2].min())
    if not (np.isfinite(far) and far > 0):
        raise ValueError(f"export_ply({path}): background_depth must be a positive finite depth in metres, got {far}")
    keep = np.arange(field.num_froxels) if include_background else np.flatnonzero(~background)
    w = np.where(background, 1.0 / far, centroid[:, 2])[keep]
    points = field.grid.ref_to_world(centroid[keep, 0], centroid[keep, 1], w)
    mean = field.numpy("mean_color")[keep].astype(np.float64)
    if field.color_encoding == "linear":
        mean = srgb_encode(mean)
    rgb = np.clip(np.rint(mean * 255.0), 0, 255).astype(np.uint8)
    spread = field.numpy("spread")[keep]

    columns: dict[str, np.ndarray] = {
        "x": points[:, 0], "y": points[:, 1], "z": points[:, 2],
        "red": rgb[:, 0], "green": rgb[:, 1], "blue": rgb[:, 2],
        "ray_count": field.numpy("counts")[keep],
        "camera_count": field.numpy("camera_counts")[keep],
        "spread_r": spread[:, 0], "spread_g": spread[:, 1], "spread_b": spread[:, 2],
        "frame": field.froxel_frame()[keep],
        "froxel": keep,
    }
    if class_ids is not None:
        columns["class"] = class_ids[keep]
    if field.has_labels:
        columns["label"] = field.numpy("majority_label")[keep]
        columns["label_purity"] = field.numpy("label_purity")[keep]
    kinds = {"x": "<f4", "y": "<f4", "z": "<f4", "red": "|u1", "green": "|u1", "blue": "|u1", "class": "|u1",
             "spread_r": "<f4", "spread_g": "<f4", "spread_b": "<f4", "label_purity": "<f4"}
    vertices = np.empty(len(keep), dtype=[(name, kinds.get(name, "<i4")) for name in columns])
    for name, values in columns.items():
        vertices[name] = values

    placement = f"at planar depth {far!r} m" if include_background else "omitted"
    header = [
        "ply",
        f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
        f"comment froxwarp {__version__} froxel field: one vertex per froxel",
        "comment coordinates: world metres, x right, y down, z forward (OpenCV)",
        f"comment background froxels (rays at infinity): {placement}",
        f"element vertex {len(vertices)}",
        *(f"property {_PLY_TYPES[vertices.dtype[name]]} {name}" for name in vertices.dtype.names),
        "end_header",
    ]
    with atomic_write(path) as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            f.write(vertices.tobytes())
        else:
            fmt = " ".join("%.9g" if vertices.dtype[name].kind == "f" else "%d" for name in vertices.dtype.names)
            np.savetxt(f, vertices, fmt=fmt)
    return len(vertices)


def _classes(field: FroxelField, classes: np.ndarray | wp.array | None, path: str | os.PathLike) -> np.ndarray | None:
    """Class per froxel as uint8, or None when there are none."""
    if classes is None:
        classes = field.classes
    if classes is None:
        return None
    values = classes.numpy() if isinstance(classes, wp.array) else np.asarray(classes)
    if values.shape != (field.num_froxels,):
        raise ValueError(f"export_ply({path}): classes must have shape ({field.num_froxels},), got {values.shape}")
    if values.dtype.kind not in "iu":
        raise ValueError(f"export_ply({path}): classes must be integers, got dtype {values.dtype}")
    bad = np.flatnonzero((values < 0) | (values > 255))
    if bad.size:
        raise ValueError(f"export_ply({path}): class {values[bad[0]]} of froxel {bad[0]} does not fit a PLY uchar "
                         f"(0-255); {bad.size} froxel(s) are out of range")
    return values.astype(np.uint8)
