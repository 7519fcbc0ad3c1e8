"""A small Cycles test scene built by code: textured diffuse surfaces + glossy, metallic and glass objects.

Blender world coordinates (Z up, metres). The reference camera ``ArrayCam`` stands at (0, 0, 0.7) and
looks towards (0, 2, 0.25): a brick back wall (plane y = 3), a checker floor (z = 0) with a noise-textured
diffuse box, a glossy red sphere, a metallic gold sphere and a glass sphere 1.5–2.3 m in front of the
array (50° horizontal field of view), lit by one area light (invisible to the camera) and a uniform world colour.

Each object carries a distinct ``pass_index`` (Object Index pass) and a custom property
``froxwarp_kind`` (diffuse / glossy / metal / glass), which :func:`froxwarp.capture.blender.capture`
copies into the sidecar's ``generator.materials``; index 0 is the background.

``flat=True`` builds the clean reference: the same geometry, lights and camera, every procedural texture
replaced by its mean colour (checker: the mean of its two colours; brick: the mortar-area-weighted mean of
mortar and the mean brick colour; noise: the colour at factor 0.5), so that what still differs between
the rays of one scene point is view-dependent shading only. Standard library + bpy only.
"""

from __future__ import annotations

import math
import os
import sys

try:  # as part of the froxwarp package
    from .scene_pieces import REFERENCE_CAMERA, add_object, finish_scene, plane, principled, start_scene, textured
except ImportError:  # run by Blender as a file (`blender -P`): scene_pieces.py lies beside it
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from scene_pieces import REFERENCE_CAMERA, add_object, finish_scene, plane, principled, start_scene, textured  # noqa: I001

__all__ = ["MATERIALS", "REFERENCE_CAMERA", "build_lab_scene"]

#: object index → (object name, material kind); index 0 is the world background.
MATERIALS: dict[int, tuple[str, str]] = {
    1: ("wall", "diffuse"),
    2: ("floor", "diffuse"),
    3: ("box", "diffuse"),
    4: ("glossy_sphere", "glossy"),
    5: ("metal_sphere", "metal"),
    6: ("glass_sphere", "glass"),
}

#: the lab's procedural textures (:func:`.scene_pieces.textured`; colours linear RGB). Brick texture space =
#: object coordinates in metres × scale: bricks 0.33 × 0.17 m, mortar 1.3 cm; checker 0.25 m squares.
TEXTURES: dict[str, dict] = {
    "brick": {"kind": "brick", "c1": (0.55, 0.22, 0.12), "c2": (0.75, 0.45, 0.30), "mortar": (0.80, 0.80, 0.78),
              "scale": 1.5, "width": 0.5, "row": 0.25, "mortar_size": 0.02},
    "checker": {"kind": "checker", "c1": (0.08, 0.08, 0.09), "c2": (0.85, 0.85, 0.80), "scale": 4.0},
    "noise": {"kind": "noise", "c1": (0.10, 0.35, 0.12), "c2": (0.65, 0.80, 0.35), "scale": 12.0, "detail": 4.0},
}


def build_lab_scene(*, flat: bool = False, reset: bool = True):
    """Build the lab scene into the current Blender session and return its ``bpy.types.Scene``.

    Args:
        flat: the clean-reference variant (textures replaced by their mean colours); the geometry,
            lights, object indices and reference camera are identical.
        reset: start from an empty factory file first (replaces whatever is loaded).

    The render settings are left to :func:`froxwarp.capture.blender.capture` (engine, samples,
    resolution); the scene is Cycles with 8 light bounces.
    """
    import bpy

    scene = start_scene("lab_flat" if flat else "lab", reset, world="lab_world")
    m = MATERIALS
    wall = plane((0.0, 3.0, 1.5), (math.pi / 2, 0.0, 0.0), (6.0, 3.0, 1.0))
    add_object(wall, 1, textured("wall", TEXTURES["brick"], flat), m)
    floor = plane((0.0, 1.5, 0.0), (0.0, 0.0, 0.0), (6.0, 4.0, 1.0))
    add_object(floor, 2, textured("floor", TEXTURES["checker"], flat), m)

    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(-0.68, 2.15, 0.2), rotation=(0.0, 0.0, math.radians(25)))
    add_object(bpy.context.active_object, 3, textured("box", TEXTURES["noise"], flat), m)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(-0.22, 1.75, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    glossy, _ = principled("glossy", (0.70, 0.06, 0.05), roughness=0.08, specular=1.0)
    add_object(bpy.context.active_object, 4, glossy, m)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.22, 2.05, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    metal, _ = principled("metal", (0.95, 0.75, 0.35), roughness=0.12, metallic=1.0)
    add_object(bpy.context.active_object, 5, metal, m)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.18, location=(0.62, 1.7, 0.18), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    glass, _ = principled("glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.45)
    add_object(bpy.context.active_object, 6, glass, m)
    return finish_scene(scene, (-1.2, 0.6, 2.6), (35.0, -30.0, 0.0), 60.0)
