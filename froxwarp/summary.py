"""Summaries as strict JSON data: what ``froxwarp ... --json`` prints and the demo's ``report.json`` records."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dump_json", "field_summary", "jsonable", "lightfield_summary"]


def jsonable(value: Any) -> Any:
    """``value`` as strict JSON data: numpy scalars/arrays → Python, non-finite floats → None, paths → str."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str):
        return value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    return str(value)


def dump_json(value: Any, *, indent: int | None = None) -> str:
    """``value`` as one strict JSON text (see :func:`jsonable`)."""
    return json.dumps(jsonable(value), indent=indent, allow_nan=False)


def lightfield_summary(lf) -> dict[str, Any]:
    """Sizes of a :class:`froxwarp.LightField`: frames, array, pixels, rays, baseline (metres), bytes; ``depth``
    whether it has depth (``invalid_rays`` is None without)."""
    cams = lf.cameras
    return {
        "name": lf.name, "frames": lf.num_frames, "cameras": {"rows": cams.rows, "cols": cams.cols},
        "width": lf.width, "height": lf.height, "color_dtype": str(lf.color.dtype), "rays": lf.num_rays,
        "depth": lf.has_depth, "invalid_rays": lf.num_invalid_rays if lf.has_depth else None,
        "frame_rate": lf.frame_rate, "baseline_m": cams.baseline,
        "bytes": lf.nbytes, "color_encoding": lf.color_encoding, "labels": lf.labels is not None,
    }


def field_summary(field) -> dict[str, Any]:
    """:meth:`froxwarp.FroxelField.summary` plus whether the field carries classes."""
    s = field.summary()
    s["classified"] = field.classes is not None
    return s
