"""Capture tools: render camera-array light fields in other programs into froxwarp capture folders.

* :mod:`froxwarp.capture.blender` — a Blender script (also importable with the PyPI ``bpy`` module)
  that places a planar camera array in a scene and writes multilayer EXRs + ``cameras.json``
  (docs/CAPTURE_FORMAT.md, docs/BLENDER.md).
* :mod:`froxwarp.capture.lab_scene` — a small Cycles test scene built by code (diffuse textured wall and
  floor, glossy, metallic and glass objects), with a flat-textured reference variant.

Neither module imports ``bpy`` until a function that needs it is called, so this package imports
without Blender.
"""

from .blender import CaptureError, capture

__all__ = ["CaptureError", "capture"]
