"""froxwarp: froxel-centred light-field analysis, ray reduction and view synthesis on NVIDIA Warp.

The pipeline verbs are functions of the package; each lives in a module named for its concept::

    LightField ─froxelize→ FroxelField ─classify→ Classification ─reduce→ FroxelField ─render→ RenderResult
                (transform)              (classification)        (reduction)          (rendering)

    import froxwarp as fw
    field = fw.froxelize(lightfield)
    classes = fw.classify(field, method="aware")
    reduced = fw.reduce(field, "adaptive", classification=classes)
    view = fw.render(reduced, lightfield.cameras[5])

* :mod:`froxwarp.cameras`, :mod:`froxwarp.lightfield`, :mod:`froxwarp.color` — the capture (planar camera array,
  colour in its encoding (sRGB / linear) + planar depth, optional per-pixel labels).
* :mod:`froxwarp.depth_estimation` — depth from the colour of a capture without depth (multi-view plane sweep);
  :mod:`froxwarp.depth_consistency` — cross-view check and repair of estimated depth before the transform;
  :mod:`froxwarp.depth_metrics` — the HCI benchmark's depth scores.
* :mod:`froxwarp.grid`, :mod:`froxwarp.transform`, :mod:`froxwarp.field` — the froxel transform.
* :mod:`froxwarp.analysis`, :mod:`froxwarp.classification`, :mod:`froxwarp.accuracy`, :mod:`froxwarp.reduction`,
  :mod:`froxwarp.plots` — fristograms, surface classes and their measured accuracy, surface-aware ray
  reduction, figures; :mod:`froxwarp.temporal` — static / changing scene points of a light-field video,
  :mod:`froxwarp.temporal_reduction` — its 5D reduction, :mod:`froxwarp.video_source` — a video's frames and
  windows, :mod:`froxwarp.streaming` — windows staged onto the device ahead of their compute,
  :mod:`froxwarp.video` — videos streamed in windows, :mod:`froxwarp.playback` — their reduced windows played
  back at any (pose, time).
* :mod:`froxwarp.rendering`, :mod:`froxwarp.dibr`, :mod:`froxwarp.metrics`, :mod:`froxwarp.evaluate` — splatting,
  the DIBR baseline, PSNR/SSIM, evaluation protocols.
* :mod:`froxwarp.io` (EXR incl. Blender multi-part, capture folders with a ``cameras.json`` sidecar, HCI, PFM,
  .froxel/.lightfield, PLY), :mod:`froxwarp.scenes` (pyrender fixtures), :mod:`froxwarp.capture` (the
  Blender capture script), :mod:`froxwarp.cli` (the ``froxwarp`` command).

Importing the package loads the core (Warp, numpy); the modules that need more (PIL, OpenEXR,
matplotlib, pyrender) are imported when first used: ``froxwarp.io``, ``froxwarp.dibr`` … are attributes
that load on access.

Quiet by default: Warp writes its banner and a "Module … loaded" line per kernel module to stdout at its INFO
level, so importing froxwarp raises ``warp.config.log_level`` from Warp's default (INFO) to WARNING. A level other
than INFO set before the import is kept; set ``warp.config.log_level = 20`` afterwards to see those lines again.
"""

import importlib as _importlib

import warp as _wp

if _wp.config.log_level == 20:  # Warp's default (INFO): its banner and module-load lines would reach stdout
    _wp.config.log_level = 30

from ._version import __version__
from .analysis import Fristogram, fristogram
from .cameras import Camera, CameraArray
from .aware import AwareOptions
from .model_select import ModelOptions
from .classification import Classification, FroxelClass, classify
from .field import FroxelField, InvariantError
from .grid import FroxelGrid, KeyRangeError
from .lightfield import LightField
from .reduction import reduce
from .rendering import Renderer, RenderResult, render, render_views, to_lightfield
from .transform import DeviceLightField, froxelize, upload

#: Submodules loaded on first access (``froxwarp.io`` etc.), and functions re-exported from them.
_LAZY_MODULES = ("accuracy", "analysis", "aware", "cameras", "classification", "color", "depth_consistency", "depth_estimation",
                 "depth_metrics", "dibr",
                 "distributed", "evaluate", "field", "gaussians", "grid", "io", "lightfield", "metrics", "playback", "plots",
                 "reduction", "rendering", "scenes", "streaming", "temporal", "temporal_reduction", "transform", "video",
                 "video_source", "viewer")
_LAZY_NAMES = {"check_depth": "depth_consistency", "estimate_depth": "depth_estimation",
               "DepthOptions": "depth_estimation", "DepthEstimate": "depth_estimation", "estimate_depth_noise": "depth_consistency",
               "psnr": "metrics", "ssim": "metrics", "classify_temporal": "temporal",
               "reduce_temporal": "temporal_reduction", "view": "viewer"}


def __getattr__(name: str):
    if name in _LAZY_MODULES:
        return _importlib.import_module(f".{name}", __name__)
    if name in _LAZY_NAMES:
        return getattr(_importlib.import_module(f".{_LAZY_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_MODULES) | set(_LAZY_NAMES))


__all__ = [
    "AwareOptions",
    "Camera",
    "CameraArray",
    "Classification",
    "DepthEstimate",
    "DepthOptions",
    "DeviceLightField",
    "Fristogram",
    "FroxelClass",
    "FroxelField",
    "FroxelGrid",
    "InvariantError",
    "KeyRangeError",
    "LightField",
    "ModelOptions",
    "RenderResult",
    "Renderer",
    "__version__",
    "check_depth",
    "classify",
    "classify_temporal",
    "estimate_depth",
    "estimate_depth_noise",
    "fristogram",
    "froxelize",
    "psnr",
    "reduce",
    "reduce_temporal",
    "render",
    "render_views",
    "ssim",
    "to_lightfield",
    "upload",
    "view",
]
