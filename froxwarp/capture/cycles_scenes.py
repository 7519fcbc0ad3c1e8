"""Two more Cycles test scenes built by code, beside :mod:`froxwarp.capture.lab_scene` (same conventions).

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

__all__ = ["ROOM_MATERIALS", "SCENES", "TEXTURE_MATERIALS", "build_room_scene", "build_texture_scene"]

REFERENCE_CAMERA = "ArrayCam"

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


def _mix(a, b, t):
    return tuple((1.0 - t) * x + t * y for x, y in zip(a, b))


def _rgba(c):
    return (c[0], c[1], c[2], 1.0)


def principled(name: str, color, *, roughness: float, metallic: float = 0.0, transmission: float = 0.0,
               ior: float = 1.45, specular: float = 0.5):
    """A Principled BSDF material (bpy); returns (material, BSDF node)."""
    import bpy

    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = _rgba(color)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Transmission Weight"].default_value = transmission
    bsdf.inputs["IOR"].default_value = ior
    bsdf.inputs["Specular IOR Level"].default_value = specular
    return mat, bsdf


def textured(name: str, texture: dict, flat: bool):
    """A diffuse material (roughness 1, no specular) with a procedural texture in object coordinates, or its
    flat mean colour. ``texture``: ``{"kind": "checker", "c1", "c2", "scale"}``, ``{"kind": "noise", "c1",
    "c2", "scale", "detail"}`` or ``{"kind": "brick", "c1", "c2", "mortar", "scale", "width", "row",
    "mortar_size"}`` (colours linear RGB)."""
    mat, bsdf = principled(name, (0.5, 0.5, 0.5), roughness=1.0, specular=0.0)
    kind = texture["kind"]
    if flat:
        if kind == "brick":
            w, h, mw = texture["width"], texture["row"], texture["mortar_size"]
            frac = (w - 2 * mw) * (h - 2 * mw) / (w * h)
            mean = _mix(texture["mortar"], _mix(texture["c1"], texture["c2"], 0.5), frac)
        else:
            mean = _mix(texture["c1"], texture["c2"], 0.5)
        bsdf.inputs["Base Color"].default_value = _rgba(mean)
        return mat
    nt = mat.node_tree
    coord = nt.nodes.new("ShaderNodeTexCoord")
    if kind == "brick":
        tex = nt.nodes.new("ShaderNodeTexBrick")
        tex.inputs["Color1"].default_value = _rgba(texture["c1"])
        tex.inputs["Color2"].default_value = _rgba(texture["c2"])
        tex.inputs["Mortar"].default_value = _rgba(texture["mortar"])
        tex.inputs["Scale"].default_value = texture["scale"]
        tex.inputs["Brick Width"].default_value = texture["width"]
        tex.inputs["Row Height"].default_value = texture["row"]
        tex.inputs["Mortar Size"].default_value = texture["mortar_size"]
        tex.inputs["Mortar Smooth"].default_value = 0.0
        tex.inputs["Bias"].default_value = 0.0
        out = tex.outputs["Color"]
    elif kind == "checker":
        tex = nt.nodes.new("ShaderNodeTexChecker")
        tex.inputs["Color1"].default_value = _rgba(texture["c1"])
        tex.inputs["Color2"].default_value = _rgba(texture["c2"])
        tex.inputs["Scale"].default_value = texture["scale"]
        out = tex.outputs["Color"]
    elif kind == "noise":
        tex = nt.nodes.new("ShaderNodeTexNoise")
        tex.inputs["Scale"].default_value = texture["scale"]
        tex.inputs["Detail"].default_value = texture["detail"]
        ramp = nt.nodes.new("ShaderNodeMix")
        ramp.data_type = "RGBA"
        ramp.inputs["A"].default_value = _rgba(texture["c1"])
        ramp.inputs["B"].default_value = _rgba(texture["c2"])
        nt.links.new(tex.outputs["Fac"], ramp.inputs["Factor"])
        out = ramp.outputs["Result"]
    else:
        raise ValueError(f"texture kind must be checker, noise or brick, got {kind!r}")
    nt.links.new(coord.outputs["Object"], tex.inputs["Vector"])
    nt.links.new(out, bsdf.inputs["Base Color"])
    return mat


def _start(name: str, reset: bool):
    import addon_utils
    import bpy

    if reset:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        addon_utils.enable("cycles", default_set=True)
    scene = bpy.context.scene
    scene.name = name
    scene.render.engine = "CYCLES"
    scene.cycles.max_bounces = 8
    scene.cycles.transmission_bounces = 8
    scene.cycles.glossy_bounces = 4
    scene.cycles.diffuse_bounces = 3
    scene.frame_current = 1
    world = bpy.data.worlds.new(f"{name}_world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.20, 0.23, 0.28, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world
    return scene


def _finish(scene, light_location, light_rotation_deg, energy: float):
    import bpy
    from mathutils import Vector

    light_data = bpy.data.lights.new("area", type="AREA")
    light_data.energy = energy
    light_data.size = 1.2
    light = bpy.data.objects.new("area_light", light_data)
    light.location = light_location
    light.rotation_euler = tuple(math.radians(a) for a in light_rotation_deg)
    light.visible_camera = False
    scene.collection.objects.link(light)
    cam_data = bpy.data.cameras.new(REFERENCE_CAMERA)
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.sensor_width = 36.0
    cam_data.lens = 36.0 / (2.0 * math.tan(math.radians(50.0) / 2.0))
    cam_data.clip_start, cam_data.clip_end = 0.05, 100.0
    cam = bpy.data.objects.new(REFERENCE_CAMERA, cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 0.7)
    cam.rotation_euler = (Vector((0.0, 2.0, 0.25)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene


def _add(obj, index: int, mat, materials: dict[int, tuple[str, str]]) -> None:
    name, kind = materials[index]
    obj.name = name
    obj.pass_index = index
    obj["froxwarp_kind"] = kind
    obj.data.materials.append(mat)


def _plane(location, rotation, scale):
    import bpy

    bpy.ops.mesh.primitive_plane_add(size=1.0, location=location, rotation=rotation)
    obj = bpy.context.active_object
    obj.scale = scale
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)  # object coords = metres
    return obj


def build_room_scene(*, flat: bool = False, reset: bool = True):
    """Build the textured diffuse room with glossy, metal and glass objects; returns the ``bpy.types.Scene``.
    ``flat``: the clean reference (textures replaced by their mean colours, same geometry)."""
    import bpy

    scene = _start("room_flat" if flat else "room", reset)
    m = ROOM_MATERIALS
    back = _plane((0.0, 3.2, 1.5), (math.pi / 2, 0.0, 0.0), (4.0, 3.0, 1.0))
    _add(back, 1, textured("back_wall", {"kind": "noise", "c1": (0.55, 0.50, 0.35), "c2": (0.20, 0.30, 0.55),
                                         "scale": 6.0, "detail": 6.0}, flat), m)
    floor = _plane((0.0, 1.6, 0.0), (0.0, 0.0, 0.0), (4.0, 3.4, 1.0))
    _add(floor, 2, textured("floor", {"kind": "checker", "c1": (0.12, 0.10, 0.08), "c2": (0.70, 0.62, 0.50),
                                      "scale": 8.0}, flat), m)
    left = _plane((-1.3, 1.8, 1.5), (math.pi / 2, 0.0, math.pi / 2), (3.0, 3.0, 1.0))
    brick = {"kind": "brick", "c1": (0.35, 0.35, 0.40), "c2": (0.60, 0.58, 0.55), "mortar": (0.85, 0.85, 0.85),
             "scale": 2.5, "width": 0.5, "row": 0.25, "mortar_size": 0.02}
    _add(left, 3, textured("left_wall", brick, flat), m)
    right = _plane((1.3, 1.8, 1.5), (math.pi / 2, 0.0, -math.pi / 2), (3.0, 3.0, 1.0))
    _add(right, 4, textured("right_wall", dict(brick, c1=(0.55, 0.25, 0.20)), flat), m)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.17, location=(-0.75, 2.1, 0.17), segments=48, ring_count=24)
    bpy.ops.object.shade_smooth()
    _add(bpy.context.active_object, 5, textured("noise_ball", {"kind": "noise", "c1": (0.70, 0.20, 0.10),
                                                               "c2": (0.95, 0.85, 0.30), "scale": 10.0,
                                                               "detail": 3.0}, flat), m)
    bpy.ops.mesh.primitive_cube_add(size=0.3, location=(-0.3, 1.8, 0.15), rotation=(0.0, 0.0, math.radians(35)))
    glossy, _ = principled("glossy", (0.08, 0.20, 0.70), roughness=0.05, specular=1.0)
    _add(bpy.context.active_object, 6, glossy, m)
    bpy.ops.mesh.primitive_torus_add(location=(0.25, 2.0, 0.22), rotation=(math.radians(70), 0.0, 0.0),
                                     major_radius=0.17, minor_radius=0.06, major_segments=64, minor_segments=24)
    bpy.ops.object.shade_smooth()
    metal, _ = principled("metal", (0.90, 0.90, 0.92), roughness=0.15, metallic=1.0)
    _add(bpy.context.active_object, 7, metal, m)
    bpy.ops.mesh.primitive_cylinder_add(radius=0.13, depth=0.4, location=(0.7, 1.75, 0.2), vertices=64)
    bpy.ops.object.shade_smooth()
    glass, _ = principled("glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.5)
    _add(bpy.context.active_object, 8, glass, m)
    return _finish(scene, (1.0, 0.5, 2.6), (35.0, 30.0, 0.0), 70.0)


def build_texture_scene(*, flat: bool = False, reset: bool = True):
    """Build the fine-texture scene (every material diffuse); returns the ``bpy.types.Scene``. ``flat``: the
    clean reference (textures replaced by their mean colours, same geometry)."""
    import bpy

    scene = _start("texture_flat" if flat else "texture", reset)
    m = TEXTURE_MATERIALS
    wall = _plane((0.0, 3.0, 1.5), (math.pi / 2, 0.0, 0.0), (6.0, 3.0, 1.0))
    _add(wall, 1, textured("checker_wall", {"kind": "checker", "c1": (0.10, 0.12, 0.30), "c2": (0.85, 0.80, 0.60),
                                            "scale": 40.0}, flat), m)  # 2.5 cm squares: ~2 px at 3 m
    floor = _plane((0.0, 1.5, 0.0), (0.0, 0.0, 0.0), (6.0, 4.0, 1.0))
    _add(floor, 2, textured("noise_floor", {"kind": "noise", "c1": (0.15, 0.10, 0.05), "c2": (0.80, 0.70, 0.55),
                                            "scale": 40.0, "detail": 8.0}, flat), m)
    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(-0.5, 2.1, 0.2), rotation=(0.0, 0.0, math.radians(25)))
    _add(bpy.context.active_object, 3, textured("brick_box", {
        "kind": "brick", "c1": (0.55, 0.20, 0.10), "c2": (0.70, 0.45, 0.25), "mortar": (0.90, 0.90, 0.85),
        "scale": 8.0, "width": 0.5, "row": 0.25, "mortar_size": 0.02}, flat), m)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.4, 1.8, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    _add(bpy.context.active_object, 4, textured("checker_ball", {"kind": "checker", "c1": (0.05, 0.30, 0.10),
                                                                 "c2": (0.90, 0.90, 0.90), "scale": 30.0}, flat), m)
    return _finish(scene, (-1.2, 0.6, 2.6), (35.0, -30.0, 0.0), 60.0)


#: scene name → builder, as :mod:`benchmarks.blender_lab` names them (``lab`` is :mod:`.lab_scene`'s).
SCENES = {"room": build_room_scene, "texture": build_texture_scene}
