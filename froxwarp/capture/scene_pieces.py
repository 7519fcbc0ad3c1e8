"""The pieces the Cycles test scenes are built from (:mod:`.lab_scene`, :mod:`.cycles_scenes`): materials,
the scene's start (Cycles, 8 light bounces, a uniform world colour), planes, tagged objects, and its finish
(one area light invisible to the camera, the reference camera ``ArrayCam`` at (0, 0, 0.7) looking towards
(0, 2, 0.25) with a 50° horizontal field of view). Blender world coordinates (Z up, metres); colours linear
RGB on 0–1. Standard library + bpy only."""

from __future__ import annotations

import math

__all__ = ["REFERENCE_CAMERA", "add_object", "finish_scene", "mix", "plane", "principled", "start_scene",
           "textured"]

REFERENCE_CAMERA = "ArrayCam"


def mix(a, b, t):
    """(1 − t) · a + t · b per channel."""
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
    flat mean colour (checker: the mean of its two colours; brick: the mortar-area-weighted mean of mortar and
    the mean brick colour; noise: the colour at factor 0.5). ``texture``: ``{"kind": "checker", "c1", "c2",
    "scale"}``, ``{"kind": "noise", "c1", "c2", "scale", "detail"}`` or ``{"kind": "brick", "c1", "c2",
    "mortar", "scale", "width", "row", "mortar_size"}``."""
    mat, bsdf = principled(name, (0.5, 0.5, 0.5), roughness=1.0, specular=0.0)
    kind = texture["kind"]
    if kind not in ("brick", "checker", "noise"):
        raise ValueError(f"texture kind must be checker, noise or brick, got {kind!r}")
    if flat:
        if kind == "brick":
            w, h, mw = texture["width"], texture["row"], texture["mortar_size"]
            frac = (w - 2 * mw) * (h - 2 * mw) / (w * h)
            mean = mix(texture["mortar"], mix(texture["c1"], texture["c2"], 0.5), frac)
        else:
            mean = mix(texture["c1"], texture["c2"], 0.5)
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
    else:
        tex = nt.nodes.new("ShaderNodeTexNoise")
        tex.inputs["Scale"].default_value = texture["scale"]
        tex.inputs["Detail"].default_value = texture["detail"]
        ramp = nt.nodes.new("ShaderNodeMix")
        ramp.data_type = "RGBA"
        ramp.inputs["A"].default_value = _rgba(texture["c1"])
        ramp.inputs["B"].default_value = _rgba(texture["c2"])
        nt.links.new(tex.outputs["Fac"], ramp.inputs["Factor"])
        out = ramp.outputs["Result"]
    nt.links.new(coord.outputs["Object"], tex.inputs["Vector"])
    nt.links.new(out, bsdf.inputs["Base Color"])
    return mat


def start_scene(name: str, reset: bool, *, world: str | None = None):
    """The current scene renamed ``name`` (after an empty factory file when ``reset``), Cycles with 8 light
    bounces, frame 1, and a uniform world colour (its world block named ``world``, default ``NAME_world``)."""
    import addon_utils  # importable once bpy is
    import bpy

    if reset:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        addon_utils.enable("cycles", default_set=True)  # factory settings leave add-on engines unregistered
    scene = bpy.context.scene
    scene.name = name
    scene.render.engine = "CYCLES"
    scene.cycles.max_bounces = 8
    scene.cycles.transmission_bounces = 8
    scene.cycles.glossy_bounces = 4
    scene.cycles.diffuse_bounces = 3
    scene.unit_settings.scale_length = 1.0
    scene.frame_current = 1
    world_block = bpy.data.worlds.new(world or f"{name}_world")
    world_block.use_nodes = True
    bg = world_block.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.20, 0.23, 0.28, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world_block
    return scene


def finish_scene(scene, light_location, light_rotation_deg, energy: float):
    """Add the area light (1.2 m, ``energy`` W, invisible to the camera) and the reference camera; returns
    ``scene``."""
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
    cam_data.lens = 36.0 / (2.0 * math.tan(math.radians(50.0) / 2.0))  # 50° horizontal field of view
    cam_data.clip_start, cam_data.clip_end = 0.05, 100.0
    cam = bpy.data.objects.new(REFERENCE_CAMERA, cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 0.7)
    cam.rotation_euler = (Vector((0.0, 2.0, 0.25)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene


def add_object(obj, index: int, mat, materials: dict[int, tuple[str, str]]) -> None:
    """Name ``obj`` and tag it with its object index and material kind (``materials[index]``), and give it
    ``mat``."""
    name, kind = materials[index]
    obj.name = name
    obj.pass_index = index
    obj["froxwarp_kind"] = kind
    obj.data.materials.append(mat)


def plane(location, rotation, scale):
    """A plane of ``scale`` metres with its scale applied (object coordinates = metres)."""
    import bpy

    bpy.ops.mesh.primitive_plane_add(size=1.0, location=location, rotation=rotation)
    obj = bpy.context.active_object
    obj.scale = scale
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    return obj
