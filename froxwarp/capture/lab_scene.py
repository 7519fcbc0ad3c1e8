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
REFERENCE_CAMERA = "ArrayCam"

_WALL_C1, _WALL_C2, _MORTAR = (0.55, 0.22, 0.12), (0.75, 0.45, 0.30), (0.80, 0.80, 0.78)
_FLOOR_C1, _FLOOR_C2 = (0.08, 0.08, 0.09), (0.85, 0.85, 0.80)
_BOX_C1, _BOX_C2 = (0.10, 0.35, 0.12), (0.65, 0.80, 0.35)
# brick texture geometry (texture space = object coordinates in metres × scale): bricks 0.33 × 0.17 m,
# mortar 1.3 cm
_BRICK_SCALE, _BRICK_W, _ROW_H, _MORTAR_W = 1.5, 0.5, 0.25, 0.02


def _mix(a, b, t):
    return tuple((1.0 - t) * x + t * y for x, y in zip(a, b))


def _brick_mean() -> tuple[float, float, float]:
    """Area mean of Blender's brick texture: mortar on every side of a brick (width mortar_size each)."""
    brick_frac = (_BRICK_W - 2 * _MORTAR_W) * (_ROW_H - 2 * _MORTAR_W) / (_BRICK_W * _ROW_H)
    return _mix(_MORTAR, _mix(_WALL_C1, _WALL_C2, 0.5), brick_frac)


def _rgba(c):
    return (c[0], c[1], c[2], 1.0)


def _principled(name: str, color, *, roughness: float, metallic: float = 0.0, transmission: float = 0.0,
                ior: float = 1.45, specular: float = 0.5):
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


def _textured(name: str, kind: str, flat: bool):
    """Diffuse material with a procedural texture in object coordinates, or its flat mean colour."""
    mat, bsdf = _principled(name, (0.5, 0.5, 0.5), roughness=1.0, specular=0.0)
    if flat:
        mean = {"brick": _brick_mean(), "checker": _mix(_FLOOR_C1, _FLOOR_C2, 0.5),
                "noise": _mix(_BOX_C1, _BOX_C2, 0.5)}[kind]
        bsdf.inputs["Base Color"].default_value = _rgba(mean)
        return mat
    nt = mat.node_tree
    coord = nt.nodes.new("ShaderNodeTexCoord")
    if kind == "brick":
        tex = nt.nodes.new("ShaderNodeTexBrick")
        tex.inputs["Color1"].default_value = _rgba(_WALL_C1)
        tex.inputs["Color2"].default_value = _rgba(_WALL_C2)
        tex.inputs["Mortar"].default_value = _rgba(_MORTAR)
        tex.inputs["Scale"].default_value = _BRICK_SCALE
        tex.inputs["Brick Width"].default_value = _BRICK_W
        tex.inputs["Row Height"].default_value = _ROW_H
        tex.inputs["Mortar Size"].default_value = _MORTAR_W
        tex.inputs["Mortar Smooth"].default_value = 0.0
        tex.inputs["Bias"].default_value = 0.0
        out = tex.outputs["Color"]
    elif kind == "checker":
        tex = nt.nodes.new("ShaderNodeTexChecker")
        tex.inputs["Color1"].default_value = _rgba(_FLOOR_C1)
        tex.inputs["Color2"].default_value = _rgba(_FLOOR_C2)
        tex.inputs["Scale"].default_value = 4.0  # 0.25 m squares
        out = tex.outputs["Color"]
    else:
        noise = nt.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 12.0
        noise.inputs["Detail"].default_value = 4.0
        ramp = nt.nodes.new("ShaderNodeMix")
        ramp.data_type = "RGBA"
        ramp.inputs["A"].default_value = _rgba(_BOX_C1)
        ramp.inputs["B"].default_value = _rgba(_BOX_C2)
        nt.links.new(noise.outputs["Fac"], ramp.inputs["Factor"])
        tex, out = noise, ramp.outputs["Result"]
    nt.links.new(coord.outputs["Object"], tex.inputs["Vector"])
    nt.links.new(out, bsdf.inputs["Base Color"])
    return mat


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
    import addon_utils  # importable once bpy is

    if reset:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        addon_utils.enable("cycles", default_set=True)  # factory settings leave add-on engines unregistered
    scene = bpy.context.scene
    scene.name = "lab_flat" if flat else "lab"
    scene.render.engine = "CYCLES"
    scene.cycles.max_bounces = 8
    scene.cycles.transmission_bounces = 8
    scene.cycles.glossy_bounces = 4
    scene.cycles.diffuse_bounces = 3
    scene.unit_settings.scale_length = 1.0
    scene.frame_current = 1

    world = bpy.data.worlds.new("lab_world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.20, 0.23, 0.28, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world

    def add(obj, index: int, mat) -> None:
        name, kind = MATERIALS[index]
        obj.name = name
        obj.pass_index = index
        obj["froxwarp_kind"] = kind
        obj.data.materials.append(mat)

    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 3.0, 1.5), rotation=(math.pi / 2, 0.0, 0.0))
    wall = bpy.context.active_object
    wall.scale = (6.0, 3.0, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)  # object coords = metres
    add(wall, 1, _textured("wall", "brick", flat))

    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 1.5, 0.0))
    floor = bpy.context.active_object
    floor.scale = (6.0, 4.0, 1.0)
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    add(floor, 2, _textured("floor", "checker", flat))

    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(-0.68, 2.15, 0.2), rotation=(0.0, 0.0, math.radians(25)))
    add(bpy.context.active_object, 3, _textured("box", "noise", flat))

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(-0.22, 1.75, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    glossy, _ = _principled("glossy", (0.70, 0.06, 0.05), roughness=0.08, specular=1.0)
    add(bpy.context.active_object, 4, glossy)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.22, 2.05, 0.2), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    metal, _ = _principled("metal", (0.95, 0.75, 0.35), roughness=0.12, metallic=1.0)
    add(bpy.context.active_object, 5, metal)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.18, location=(0.62, 1.7, 0.18), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    glass, _ = _principled("glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, ior=1.45)
    add(bpy.context.active_object, 6, glass)

    light_data = bpy.data.lights.new("area", type="AREA")
    light_data.energy = 60.0
    light_data.size = 1.2
    light = bpy.data.objects.new("area_light", light_data)
    light.location = (-1.2, 0.6, 2.6)
    light.rotation_euler = (math.radians(35), math.radians(-30), 0.0)
    light.visible_camera = False
    scene.collection.objects.link(light)

    cam_data = bpy.data.cameras.new(REFERENCE_CAMERA)
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.sensor_width = 36.0
    cam_data.lens = 36.0 / (2.0 * math.tan(math.radians(50.0) / 2.0))  # 50° horizontal field of view
    cam_data.clip_start, cam_data.clip_end = 0.05, 100.0
    cam = bpy.data.objects.new(REFERENCE_CAMERA, cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 0.7)
    from mathutils import Vector

    cam.rotation_euler = (Vector((0.0, 2.0, 0.25)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene
