"""Two more Cycles test scenes built by code, beside :mod:`froxwarp.capture.lab_scene` (same conventions, the same pieces: :mod:`.scene_pieces`).

* :func:`build_room_scene` — a textured diffuse room (noise-textured back wall, brick side walls, a tiled
  checker floor, a noise-textured ball) with a glossy cube, a metal torus and a glass cylinder;
* :func:`build_texture_scene` — fine texture only (a 2.5 cm checker wall, a fine noise floor, a small-brick
  box, a checkered ball), every material diffuse: no froxel of it is view-dependent.

Blender world coordinates (Z up, metres); the reference camera ``ArrayCam`` stands at (0, 0, 0.7) and looks
towards (0, 2, 0.25), 50° horizontal field of view, as in the lab scene. Each object carries a distinct
``pass_index`` and a ``froxwarp_kind`` custom property (diffuse / glossy / metal / glass) that the capture
copies into the sidecar's ``generator.materials``. ``flat=True`` builds the clean reference: every procedural
texture replaced by its mean colour (checker: the mean of its two colours; brick: the mortar-area-weighted
mean; noise: the colour at factor 0.5). Standard library + bpy only.
"""

from __future__ import annotations

import math
import os
import sys

try:  # as part of the froxwarp package
    from .scene_pieces import add_object, finish_scene, plane, principled, start_scene, textured
except ImportError:  # run by Blender as a file (`blender -P`): scene_pieces.py lies beside it
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from scene_pieces import add_object, finish_scene, plane, principled, start_scene, textured  # noqa: I001

__all__ = ["ROOM_MATERIALS", "SCENES", "TEXTURE_MATERIALS", "build_room_scene", "build_texture_scene"]

#: object index → (object name, material kind) of :func:`build_room_scene`.
ROOM_MATERIALS: dict[int, tuple[str, str]] = {
    1: ("back_wall", "diffuse"),
    2: ("floor", "diffuse"),
    3: ("left_wall", "diffuse"),
    4: ("right_wall", "diffuse"),
    5: ("noise_ball", "diffuse"),
    6: ("glossy_cube", "glossy"),
    7: ("metal_torus", "metal"),
    8: ("glass_cylinder", "glass"),
}
#: object index → (object name, material kind) of :func:`build_texture_scene` (all diffuse).
TEXTURE_MATERIALS: dict[int, tuple[str, str]] = {
    1: ("checker_wall", "diffuse"),
    2: ("noise_floor", "diffuse"),
    3: ("brick_box", "diffuse"),
    4: ("checker_ball", "diffuse"),
}


def build_room_scene(*, flat: bool = False, reset: bool = True):
    """Build the textured diffuse room with glossy, metal and glass objects; returns the ``bpy.types.Scene``.
    ``flat``: the clean reference (textures replaced by their mean colours, same geometry)."""
    import bpy

    scene = start_scene("room_flat" if flat else "room", reset)
    m = ROOM_MATERIALS
    back = plane((0.0, 3.2, 1.5), (math.pi / 2, 0.0, 0.0), (4.0, 3.0, 1.0))
    add_object(back, 1, textured("back_wall", {"kind": "noise", "c1": (0.55, 0.50, 0.35), "c2": (0.20, 0.30, 0.55),
                                         "scale": 6.0, "detail": 6.0}, flat), m)
    floor = plane((0.0, 1.6, 0.0), (0.0, 0.0, 0.0), (4.0, 3.4, 1.0))
    add_object(floor, 2, textured("floor", {"kind": "checker", "c1": (0.12, 0.10, 0.08), "c2": (0.70, 0.62, 0.50),
                                      "scale": 8.0}, flat), m)
    left = plane((-1.3, 1.8, 1.5), (math.pi / 2, 0.0, math.pi / 2), (3.0, 3.0, 1.0))
    brick = {"kind": "brick", "c1": (0.35, 0.35, 0.40), "c2": (0.60, 0.58, 0.55), "mortar": (0.85, 0.85, 0.85),
             "scale": 2.5, "width": 0.5, "row": 0.25, "mortar_size": 0.02}
    add_object(left, 3, textured("left_wall", brick, flat), m)
    right = plane((1.3, 1.8, 1.5), (math.pi / 2, 0.0, -math.pi / 2), (3.0, 3.0, 1.0))
    add_object(right, 4, textured("right_wall", dict(brick, c1=(0.55, 0.25, 0.20)), flat), m)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.17, location=(-0.75, 2.1, 0.17), segments=48, ring_count=24)
    bpy.ops.object.shade_smooth()
    add_object(bpy.context.active_object, 5, textured("noise_ball", {"kind": "noise", "c1": (0.70, 0.20, 0.10),
                                                               "c2": (0.95, 0.85, 0.30), "scale": 10.0,
                                                               "detail": 3.0}, flat), m)
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=(-0.3, 1.8, 0.15), rotation=(0.0, 0.0, math.radians(35)))
    glossy, _ = principled("glossy", (0.08, 0.20, 0.70), roughness=0.05, specular=1.0)
    add_object(bpy.context.active_object, 6, glossy, m)
    bpy.ops.mesh.primitive_torus_add(location=(0.25, 2.0, 0.22), rotation=(math.radians(70), 0.0, 0.0),
                                     major_radius=0.17, minor_radius=0.06, major_segments=64, minor_segments=24)
    bpy.ops.object.shade_smooth()
    metal, _ = principled("metal", (0.90, 0.90, 0.92), roughness=0.15, metallic=1.0)
    add_object(bpy.context.active_object, 7, metal, m)
    bpy.ops.mesh.primitive_cylinder_add(radius=0.13, depth=0.4, location=(0.7, 1.75, 0.2), vertices=64)
    bpy.ops.object.shade_smooth()
    glass, _ = principled("glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.5)
    add_object(bpy.context.active_object, 8, glass, m)
    return finish_scene(scene, (1.0, 0.5, 2.6), (35.0, 30.0, 0.0), 70.0)


def build_texture_scene(*, flat: bool = False, reset: bool = True):
    """Build the fine-texture scene (every material diffuse); returns the ``bpy.types.Scene``. ``flat``: the
    clean reference (textures replaced by their mean colours, same geometry)."""
    import bpy

    scene = start_scene("texture_flat" if flat else "texture", reset)
    m = TEXTURE_MATERIALS
    wall = plane((0.0, 3.0, 1.5), (math.pi / 2, 0.0, 0.0), (6.0, 3.0, 1.0))
    add_object(wall, 1, textured("checker_wall", {"kind": "checker", "c1": (0.10, 0.12, 0.30), "c2": (0.85, 0.80, 0.60),
                                            "scale": 40.0}, flat), m)  # 2.5 cm squares: ~2 px at 3 m
    floor = plane((0.0, 1.5, 0.0), (0.0, 0.0, 0.0), (6.0, 4.0, 1.0))
    add_object(floor, 2, textured("noise_floor", {"kind": "noise", "c1": (0.15, 0.10, 0.05), "c2": (0.80, 0.70, 0.55),
                                            "scale": 40.0, "detail": 8.0}, flat), m)
    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(-0.5, 2.1, 0.2), rotation=(0.0, 0.0, math.radians(25)))
    add_object(bpy.context.active_object, 3, textured("brick_box", {
        "kind": "brick", "c1": (0.55, 0.20, 0.10), "c2": (0.70, 0.45, 0.25), "mortar": (0.90, 0.90, 0.85),
        "scale": 8.0, "width": 0.5, "row": 0.25, "mortar_size": 0.02}, flat), m)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.4, 1.8, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    add_object(bpy.context.active_object, 4, textured("checker_ball", {"kind": "checker", "c1": (0.05, 0.30, 0.10),
                                                                 "c2": (0.90, 0.90, 0.90), "scale": 30.0}, flat), m)
    return finish_scene(scene, (-1.2, 0.6, 2.6), (35.0, -30.0, 0.0), 60.0)


#: scene name → builder, as :mod:`benchmarks.blender_lab` names them (``lab`` is :mod:`.lab_scene`'s).
SCENES = {"room": build_room_scene, "texture": build_texture_scene}
