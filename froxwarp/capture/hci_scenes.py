"""Small procedural Cycles scenes in the HCI 4D light-field benchmark's layout, for depth estimation (issue 24).

Each scene is built by code in Blender (PyPI ``bpy``), captured with :func:`froxwarp.capture.blender.capture`
(a planar array, parallel axes, unshifted sensors, the object-index pass) and written as an HCI folder
with :func:`froxwarp.io.hci.write_hci` (8-bit sRGB ``input_CamNNN.png``, per-view ``gt_depth_lowres_CamNNN.pfm``
and ``gt_disp_lowres_CamNNN.pfm``, ``parameters.cfg``), plus ``froxwarp_regions.npz``: the per-view object
labels (T=1, N, H, W) and each label's region kind, which HCI has no file for. :func:`load_hci_scene`
reads the folder back with :func:`froxwarp.io.read_hci`.

==================  ==============================================================================
scene               what it tests
==================  ==============================================================================
``textured``        colourful noise-textured wall (2.8 m, sky above it = background at infinity),
                    a slanted textured board and a textured box in front (depth edges)
``textureless``     a uniform matte box and sphere in front of a textured wall
``repeated_thin``   a fine checker wall (periodic: ambiguous matches) and thin textured rods in front
``specular``        glossy, metallic and glass spheres on a textured floor before a textured wall
==================  ==============================================================================

Region kinds per object: ``textured``, ``textureless``, ``repeated``, ``thin``, ``specular`` (glossy and
metal), ``glass``; label 0 is the background. Blender world: Z up, metres; the reference camera stands at
(0, 0, 0.6) and looks along +Y. Defaults: 5×5 cameras 1.5 cm apart, 128×128 px, 40° field of view
(f = 175.9 px: adjacent-view disparity 2.2 px at 1.2 m, 0.9 px at 3 m), 48 samples, OpenImageDenoise,
few bounces — a scene rendered in 26–44 s on two shared CPU cores here (Blender 5.0.1); ``--rows 9 --cols 9``
gives the HCI benchmark's array (81 views instead of 25). Sensors are not shifted (HCI's
``focus_distance_m = inf``: disparity 0 at infinity, all disparities ≥ 0).

Rendering needs ``bpy`` (Blender 5 as a Python module; Python 3.11). It pins numpy 1.26, which breaks
froxwarp's numpy 2 environment, so install it into its own environment and name its interpreter::

    python -m venv --system-site-packages ~/bpyenv && ~/bpyenv/bin/pip install bpy==5.0.1 numpy==1.26.4
    export FROXWARP_BPY_PYTHON=~/bpyenv/bin/python
    python -m froxwarp.capture.hci_scenes --scenes textured,specular      # prints one folder per scene

Rendered folders are cached in ``~/.cache/froxwarp/hci/<scene>_<rows>x<cols>_<W>x<H>_<samples>spp``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SCENES", "REGION_KINDS", "REGION_ALIAS", "DEFAULTS", "HciScene", "build_hci_scene", "render_hci_capture",
           "hci_scene_folder", "load_hci_scene", "region_masks", "bpy_python", "main"]

SCENES = ("textured", "textureless", "repeated_thin", "specular")
REGION_KINDS = ("background", "textured", "textureless", "repeated", "thin", "specular", "glass")
DEFAULTS = {"rows": 5, "cols": 5, "size": 128, "baseline": 0.015, "hfov_deg": 40.0, "samples": 48}
REGIONS_FILE = "froxwarp_regions.npz"
_CAMERA = "HciCam"


# -- Blender side (bpy only) ---------------------------------------------------------------------------

def _rgba(c):
    return (c[0], c[1], c[2], 1.0)


def _material(name: str, *, color=(0.5, 0.5, 0.5), roughness: float = 1.0, metallic: float = 0.0,
              transmission: float = 0.0, specular: float = 0.0, texture: str | None = None, scale: float = 10.0,
              seed: float = 0.0):
    """A Principled material; ``texture``: ``noise`` (colourful value noise in object metres) or ``checker``."""
    import bpy

    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = _rgba(color)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Transmission Weight"].default_value = transmission
    bsdf.inputs["IOR"].default_value = 1.45
    bsdf.inputs["Specular IOR Level"].default_value = specular
    if texture is None:
        return mat
    coord = nt.nodes.new("ShaderNodeTexCoord")
    if texture == "noise":
        tex = nt.nodes.new("ShaderNodeTexNoise")
        tex.noise_dimensions = "4D"
        tex.inputs["W"].default_value = seed
        tex.inputs["Scale"].default_value = scale
        tex.inputs["Detail"].default_value = 2.0
        tex.inputs["Roughness"].default_value = 0.55
        # stretch the contrast: noise colour sits around 0.5 ± 0.15
        ramp = nt.nodes.new("ShaderNodeBrightContrast")
        ramp.inputs["Contrast"].default_value = 1.8
        nt.links.new(tex.outputs["Color"], ramp.inputs["Color"])
        out = ramp.outputs["Color"]
    elif texture == "checker":
        tex = nt.nodes.new("ShaderNodeTexChecker")
        tex.inputs["Color1"].default_value = _rgba((0.08, 0.08, 0.10))
        tex.inputs["Color2"].default_value = _rgba((0.80, 0.78, 0.70))
        tex.inputs["Scale"].default_value = scale
        out = tex.outputs["Color"]
    else:
        raise ValueError(f"unknown texture {texture!r}")
    nt.links.new(coord.outputs["Object"], tex.inputs["Vector"])
    nt.links.new(out, bsdf.inputs["Base Color"])
    return mat


def build_hci_scene(name: str):
    """Build scene ``name`` (one of :data:`SCENES`) into a fresh Blender file; returns the ``bpy`` Scene.

    Objects carry ``pass_index`` (their label) and ``froxwarp_kind`` (their region kind, which the capture
    copies into the sidecar's ``generator.materials``).
    """
    if name not in SCENES:
        raise ValueError(f"unknown HCI scene {name!r}; choose one of {', '.join(SCENES)}")
    import bpy
    import addon_utils  # noqa: I001 (importable once bpy is)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("cycles", default_set=True)
    scene = bpy.context.scene
    scene.name = f"hci_{name}"
    scene.render.engine = "CYCLES"
    scene.cycles.max_bounces = 6
    scene.cycles.diffuse_bounces = 1
    scene.cycles.glossy_bounces = 3
    scene.cycles.transmission_bounces = 6
    scene.unit_settings.scale_length = 1.0
    scene.frame_current = 1
    world = bpy.data.worlds.new("hci_world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.35, 0.45, 0.60, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.6
    scene.world = world

    labels = [0]

    def add(obj, kind: str, mat, *, smooth: bool = False) -> None:
        labels[0] += 1
        obj.pass_index = labels[0]
        obj["froxwarp_kind"] = kind
        obj.data.materials.append(mat)
        if smooth:
            bpy.ops.object.shade_smooth()

    def plane(location, rotation, scale):
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=location, rotation=rotation)
        obj = bpy.context.active_object
        obj.scale = scale
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)  # object coords = metres
        return obj

    def cube(location, size, rotation=(0.0, 0.0, 0.0)):
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=location, rotation=rotation)
        obj = bpy.context.active_object
        obj.scale = size
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
        return obj

    def sphere(location, radius):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=location, segments=64, ring_count=32)
        return bpy.context.active_object

    up = (math.pi / 2, 0.0, 0.0)  # a plane facing the camera (normal −Y)
    if name == "textured":
        # wall 2.8 m away, top edge at z = 1.1 (sky above it), slanted board, box
        add(plane((0.0, 2.8, 0.45), up, (3.0, 1.3, 1.0)), "textured", _material("wall", texture="noise", seed=1.0))
        add(plane((0.0, 1.6, -0.05), (0.0, 0.0, 0.0), (3.0, 2.4, 1.0)), "textured",
            _material("floor", texture="noise", scale=8.0, seed=2.0))
        add(plane((-0.22, 2.0, 0.55), (math.pi / 2, 0.0, math.radians(35)), (0.5, 0.6, 1.0)), "textured",
            _material("board", texture="noise", scale=14.0, seed=3.0))
        add(cube((0.25, 1.45, 0.45), (0.28, 0.28, 0.28), (0.0, 0.0, math.radians(20))), "textured",
            _material("box", texture="noise", scale=16.0, seed=4.0))
    elif name == "textureless":
        add(plane((0.0, 2.8, 0.6), up, (3.0, 2.6, 1.0)), "textured", _material("wall", texture="noise", seed=5.0))
        add(cube((-0.2, 1.6, 0.5), (0.34, 0.34, 0.34), (0.0, 0.0, math.radians(25))), "textureless",
            _material("plain_box", color=(0.55, 0.52, 0.48)))
        add(sphere((0.26, 2.0, 0.72), 0.2), "textureless", _material("plain_sphere", color=(0.35, 0.45, 0.6)),
            smooth=True)
    elif name == "repeated_thin":
        # checker squares of 1/scale m: 6.2 cm ≈ 4.4 px at 2.5 m (f = 176 px)
        add(plane((0.0, 2.5, 0.6), up, (3.0, 2.6, 1.0)), "repeated", _material("checker_wall", texture="checker",
                                                                                  scale=16.0))
        for i, x in enumerate((-0.3, -0.12, 0.05, 0.22, 0.36)):
            bpy.ops.mesh.primitive_cylinder_add(radius=0.009, depth=1.6, location=(x, 1.45 + 0.1 * i, 0.6),
                                                vertices=16)
            add(bpy.context.active_object, "thin", _material(f"rod{i}", texture="noise", scale=12.0, seed=6.0 + i))
        add(cube((0.0, 1.9, 0.18), (0.5, 0.05, 0.12)), "textured", _material("bar", texture="noise", seed=12.0))
    else:  # specular
        add(plane((0.0, 2.9, 0.6), up, (3.0, 2.6, 1.0)), "textured", _material("wall", texture="noise", seed=13.0))
        add(plane((0.0, 1.5, 0.15), (0.0, 0.0, 0.0), (3.0, 3.0, 1.0)), "textured",
            _material("floor", texture="noise", scale=8.0, seed=14.0))
        add(sphere((-0.3, 1.7, 0.36), 0.2), "specular",
            _material("glossy", color=(0.7, 0.06, 0.05), roughness=0.06, specular=1.0), smooth=True)
        add(sphere((0.08, 2.0, 0.36), 0.2), "specular",
            _material("metal", color=(0.95, 0.75, 0.35), roughness=0.1, metallic=1.0), smooth=True)
        add(sphere((0.42, 1.6, 0.33), 0.17), "glass",
            _material("glass", color=(1.0, 1.0, 1.0), roughness=0.0, transmission=1.0, specular=0.5), smooth=True)

    sun = bpy.data.lights.new("sun", type="SUN")
    sun.energy = 3.0
    sun.angle = math.radians(2.0)
    sun_obj = bpy.data.objects.new("sun", sun)
    sun_obj.rotation_euler = (math.radians(50), math.radians(-25), math.radians(15))
    scene.collection.objects.link(sun_obj)

    cam_data = bpy.data.cameras.new(_CAMERA)
    cam_data.sensor_fit = "HORIZONTAL"
    cam_data.sensor_width = 36.0
    cam_data.lens = 36.0 / (2.0 * math.tan(math.radians(DEFAULTS["hfov_deg"]) / 2.0))
    cam_data.clip_start, cam_data.clip_end = 0.05, 100.0
    cam = bpy.data.objects.new(_CAMERA, cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 0.6)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looks along +Y, +Z up
    scene.camera = cam
    return scene


def render_hci_capture(name: str, out: str | os.PathLike, *, rows: int, cols: int, size: int, baseline: float,
                       hfov_deg: float, samples: int) -> str:
    """Build scene ``name`` in this (bpy) process and capture it into ``out`` (a froxwarp capture folder)."""
    from froxwarp.capture.blender import capture

    scene = build_hci_scene(name)
    return capture(scene, rows=rows, cols=cols, baseline=baseline, hfov_deg=hfov_deg, width=size, height=size,
                   samples=samples, object_index=True, denoise=True, out=out, overwrite=True, quiet=True)


# -- host side (froxwarp) ------------------------------------------------------------------------------

@dataclass
class HciScene:
    """An HCI-layout scene read back from its folder."""
    name: str
    folder: Path
    lightfield: object          # froxwarp.LightField (uint8 sRGB colour, planar depth, inf background)
    labels: object              # (1, N, H, W) int32 object labels
    kinds: dict                 # label → region kind
    render_seconds: float | None

    def region_masks(self, *, edge_px: float = 0.2, edge_radius: int = 2) -> dict:
        """See :func:`region_masks`."""
        return region_masks(self.lightfield, self.labels, self.kinds, edge_px=edge_px, edge_radius=edge_radius)


def bpy_python() -> str:
    """The interpreter that renders: this one where ``bpy`` imports, else ``$FROXWARP_BPY_PYTHON``."""
    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    exe = os.environ.get("FROXWARP_BPY_PYTHON")
    if exe:
        return exe
    raise RuntimeError("rendering Blender scenes needs bpy: install it (its own environment, see froxwarp.capture."
                       "hci_scenes) and set FROXWARP_BPY_PYTHON to that interpreter")


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "froxwarp" / "hci"


def _settings(settings: dict) -> dict:
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown HCI scene settings {sorted(unknown)}; known: {', '.join(DEFAULTS)}")
    return dict(DEFAULTS, **settings)


def hci_scene_folder(name: str, root: str | os.PathLike | None = None, *, force: bool = False, **settings) -> Path:
    """The HCI folder of scene ``name``: rendered (bpy subprocess) and converted if missing."""
    import numpy as np

    from froxwarp.color import srgb_encode
    from froxwarp.io import read_capture
    from froxwarp.io.hci import write_hci

    if name not in SCENES:
        raise ValueError(f"unknown HCI scene {name!r}; choose one of {', '.join(SCENES)}")
    cfg = _settings(settings)
    root = Path(root) if root is not None else _cache_root()
    folder = root / f"{name}_{cfg['rows']}x{cfg['cols']}_{cfg['size']}x{cfg['size']}_{cfg['samples']}spp"
    if (folder / "parameters.cfg").is_file() and (folder / REGIONS_FILE).is_file() and not force:
        return folder
    capture_dir = folder.with_name(folder.name + "_capture")
    args = {k: cfg[k] for k in ("rows", "cols", "size", "baseline", "hfov_deg", "samples")}
    code = ("import json, sys; from froxwarp.capture.hci_scenes import render_hci_capture; "
            f"render_hci_capture({name!r}, {str(capture_dir)!r}, **json.loads(sys.argv[1]))")
    print(f"[hci_scenes] rendering {name} ({cfg['rows']}x{cfg['cols']} x {cfg['size']}², {cfg['samples']} spp) "
          f"into {folder}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    subprocess.run([bpy_python(), "-c", code, json.dumps(args)], check=True,
                   cwd=Path(__file__).resolve().parents[2], stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - t0
    sidecar = json.loads((capture_dir / "cameras.json").read_text())
    lf = read_capture(capture_dir)
    color = srgb_encode(np.clip(lf.color.astype(np.float32), 0.0, None))   # linear EXR → display sRGB
    color8 = np.rint(np.clip(color, 0.0, 1.0) * 255.0).astype(np.uint8)
    hci = lf.replace(color=color8, labels=None)
    hci.name = f"hci-{name}"
    write_hci(folder, hci)
    kinds = {int(k): v["kind"] for k, v in sidecar["generator"]["materials"].items()}
    np.savez_compressed(folder / REGIONS_FILE, labels=lf.labels.astype(np.int32),
                        kind_labels=np.array(sorted(kinds)), kind_names=np.array([kinds[k] for k in sorted(kinds)]),
                        render_seconds=np.array(seconds), samples=np.array(cfg["samples"]))
    print(f"[hci_scenes] {name}: {seconds:.0f} s", file=sys.stderr, flush=True)
    return folder


def load_hci_scene(name: str, root: str | os.PathLike | None = None, **settings) -> HciScene:
    """Scene ``name`` read back with :func:`froxwarp.io.read_hci` (rendered first if missing) and its labels."""
    import numpy as np

    from froxwarp.io.hci import read_hci

    folder = hci_scene_folder(name, root, **settings)
    lf = read_hci(folder)
    reg = np.load(folder / REGIONS_FILE)
    kinds = {int(k): str(v) for k, v in zip(reg["kind_labels"], reg["kind_names"])}
    return HciScene(name, folder, lf, reg["labels"], kinds, float(reg["render_seconds"]))


    #: region kind of an object kind that is scored under another name (the lab scene's diffuse surfaces are textured)
REGION_ALIAS = {"glossy": "specular", "metal": "specular", "diffuse": "textured"}


def region_masks(lightfield, labels, kinds: dict, *, edge_px: float = 0.2, edge_radius: int = 2,
                 alias: dict | None = None) -> dict:
    """Boolean (T, N, H, W) masks of the scoring regions of a light field with true depth.

    * ``edges``: pixels within ``edge_radius`` px of a depth discontinuity, i.e. a 4-neighbour whose
      adjacent-view disparity differs by more than ``edge_px`` or lies on the other side of the
      background's border (from the true depth alone: needs no labels); ``non_edges``: the other
      foreground pixels;
    * one mask per region kind of the labels (``labels`` (T, N, H, W) ints, ``kinds`` label → kind): the
      kinds of :data:`REGION_KINDS` (``textured``, ``textureless``, ``repeated``, ``thin``, ``specular``,
      ``glass``), an object kind renamed by ``alias`` (default :data:`REGION_ALIAS`: glossy and metal count
      as specular, diffuse as textured), any other kind under its own name.
    Every mask leaves out the background (infinite depth) and invalid depth.
    """
    import numpy as np
    from scipy.ndimage import binary_dilation

    depth = np.asarray(lightfield.depth, dtype=np.float64)
    cams = lightfield.cameras
    pitch = float(max(cams.spacing))
    fg = np.isfinite(depth) & (depth > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        disp = float(cams.fx[0]) * pitch * np.where(fg, 1.0 / np.where(fg, depth, 1.0), 0.0)
    jump = np.zeros(depth.shape, bool)
    dx = (np.abs(np.diff(disp, axis=-1)) > edge_px) | (fg[..., 1:] != fg[..., :-1])
    dy = (np.abs(np.diff(disp, axis=-2)) > edge_px) | (fg[..., 1:, :] != fg[..., :-1, :])
    jump[..., 1:] |= dx
    jump[..., :-1] |= dx
    jump[..., 1:, :] |= dy
    jump[..., :-1, :] |= dy
    struct = np.zeros((1, 1, 2 * edge_radius + 1, 2 * edge_radius + 1), bool)
    struct[0, 0] = True
    edges = binary_dilation(jump, structure=struct) & fg
    out = {"edges": edges, "non_edges": fg & ~edges}
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != depth.shape:
            raise ValueError(f"labels {labels.shape} and depth {depth.shape} differ in shape")
        alias = REGION_ALIAS if alias is None else alias
        regions: dict[str, list[int]] = {}
        for label, kind in kinds.items():
            region = alias.get(kind, kind)
            if region not in ("background", "unknown"):
                regions.setdefault(region, []).append(int(label))
        order = [r for r in REGION_KINDS if r in regions] + sorted(r for r in regions if r not in REGION_KINDS)
        for region in order:
            out[region] = np.isin(labels, regions[region]) & fg
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", default=",".join(SCENES))
    p.add_argument("--out", default=None, help="cache folder (default ~/.cache/froxwarp/hci)")
    p.add_argument("--force", action="store_true")
    for key, value in DEFAULTS.items():
        p.add_argument("--" + key.replace("_", "-"), type=type(value), default=value)
    ns = vars(p.parse_args(argv))
    out, force = ns.pop("out"), ns.pop("force")
    for name in [s.strip() for s in ns.pop("scenes").split(",") if s.strip()]:
        print(name, hci_scene_folder(name, out, force=force, **ns), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
