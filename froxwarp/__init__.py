"""froxwarp: froxel-centred light-field analysis, ray reduction and view synthesis on NVIDIA Warp.

Data flow, one module per stage::

    LightField ─froxelize→ FroxelField ─classify→ Classification ─reduce→ FroxelField ─render→ RenderResult

* :mod:`froxwarp.cameras`, :mod:`froxwarp.lightfield`, :mod:`froxwarp.color` — the capture (planar camera array,
  colour in its encoding (sRGB / linear) + planar depth, optional per-pixel labels).
* :mod:`froxwarp.depth_consistency` — cross-view check and repair of estimated depth before the transform.
* :mod:`froxwarp.grid`, :mod:`froxwarp.froxelize`, :mod:`froxwarp.field` — the froxel transform.
* :mod:`froxwarp.analysis`, :mod:`froxwarp.classify`, :mod:`froxwarp.reduce`, :mod:`froxwarp.plots` — fristograms,
  surface classes, surface-aware ray reduction, figures.
* :mod:`froxwarp.render`, :mod:`froxwarp.dibr`, :mod:`froxwarp.metrics`, :mod:`froxwarp.evaluate` — splatting,
  the DIBR baseline, PSNR/SSIM, evaluation protocols.
* :mod:`froxwarp.io` (EXR incl. Blender multi-part, capture folders with a ``cameras.json`` sidecar, HCI, PFM,
  .froxel/.lightfield, PLY), :mod:`froxwarp.scenes` (pyrender fixtures, imported on demand),
  :mod:`froxwarp.capture` (the Blender capture script), :mod:`froxwarp.cli` (the ``froxwarp`` command).

The stage modules are attributes of the package: ``froxwarp.classify.classify(field)``,
``froxwarp.reduce.reduce(field, "adaptive")``, ``froxwarp.render.render(field, camera)``.
"""

from ._version import __version__
from . import analysis, classify, depth_consistency, dibr, evaluate, io, metrics, reduce, render
from .analysis import Fristogram, fristogram
from .cameras import Camera, CameraArray
from .classify import Classification, FroxelClass
from .depth_consistency import check_depth, estimate_depth_noise
from .field import FroxelField, InvariantError
from .froxelize import DeviceLightField, froxelize, upload
from .grid import FroxelGrid, KeyRangeError
from .lightfield import LightField
from .metrics import psnr, ssim
from .render import Renderer, RenderResult, render_views, to_lightfield


__all__ = [
    "Camera",
    "CameraArray",
    "Classification",
    "DeviceLightField",
    "Fristogram",
    "FroxelClass",
    "FroxelField",
    "FroxelGrid",
    "InvariantError",
    "KeyRangeError",
    "LightField",
    "RenderResult",
    "Renderer",
    "__version__",
    "analysis",
    "check_depth",
    "classify",
    "depth_consistency",
    "dibr",
    "estimate_depth_noise",
    "evaluate",
    "fristogram",
    "froxelize",
    "io",
    "metrics",
    "psnr",
    "reduce",
    "render",
    "render_views",
    "ssim",
    "to_lightfield",
    "upload",
]
