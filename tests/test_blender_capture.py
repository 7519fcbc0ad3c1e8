"""The Blender capture script (froxwarp.capture.blender): pure-Python parts always, rendering with PyPI bpy.

The end-to-end tests need ``bpy`` (``pip install bpy``; not a froxwarp dependency, CI does not install
it) and are skipped without it. They render an emissive plane at a known planar distance whose colour
steps at known world positions, so depth, camera order, orientation, principal point and fx are all
checked to a fraction of a pixel.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from froxwarp.capture import blender as fb
from froxwarp.capture import plan as fp

SCRIPT = Path(fb.__file__)
HAVE_BPY = importlib.util.find_spec("bpy") is not None
needs_bpy = pytest.mark.skipif(not HAVE_BPY, reason="bpy (Blender as a Python module) is not installed: pip install bpy")


# ------------------------------------------------------------------------------------------------
# pure Python, no bpy
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("path", [SCRIPT.with_name(n) for n in ("blender.py", "plan.py", "lab_scene.py",
                                                                  "cycles_scenes.py", "scene_pieces.py")])
def test_scripts_import_only_stdlib_and_blender(path):
    """The capture files run in Blender's own Python: standard library, Blender's modules, and the siblings
    plan.py and scene_pieces.py (a relative import with a by-file fallback, for `blender -P blender.py`)."""
    siblings = {"plan", "scene_pieces"}
    allowed = set(sys.stdlib_module_names) | {"bpy", "mathutils", "addon_utils", "__future__"} | siblings
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                assert node.module in siblings, f"{path.name}: relative import of {node.module} breaks `blender -P`"
                continue
            names.add(node.module.split(".")[0])
    assert names <= allowed, f"{path.name} imports {sorted(names - allowed)}"


def test_parse_frames():
    assert fp.parse_frames("5") == [5]
    assert fp.parse_frames("1-3") == [1, 2, 3]
    assert fp.parse_frames("1-3,7, 10-11") == [1, 2, 3, 7, 10, 11]
    assert fp.parse_frames(4) == [4]
    assert fp.parse_frames([2, 9]) == [2, 9]
    for bad in ("3-1", "a", "1-3,2", "", "1..3"):
        with pytest.raises(fb.CaptureError, match="--frames"):
            fp.parse_frames(bad)


def test_trigger_patterns():
    assert fp.trigger_offsets("sync", 2, 3) == [0.0] * 6
    assert fp.trigger_offsets(None, 1, 2) == [0.0, 0.0]
    assert fp.trigger_offsets("columns", 2, 4) == [0, 0.25, 0.5, 0.75] * 2
    assert fp.trigger_offsets("rows", 2, 2) == [0.0, 0.0, 0.5, 0.5]
    assert fp.trigger_offsets("checkerboard", 2, 3) == [0, 0.5, 0, 0.5, 0, 0.5]
    assert fp.trigger_offsets("0,0.1,0.2,0.3", 2, 2) == [0, 0.1, 0.2, 0.3]
    assert fp.trigger_offsets([0.5, 0.0], 1, 2) == [0.5, 0.0]
    with pytest.raises(fb.CaptureError, match="got 3 offsets for a 2x2 array"):
        fp.trigger_offsets("0,0.1,0.2", 2, 2)
    with pytest.raises(fb.CaptureError, match=r"camera 1 is 1.0.*\[0, 1\)"):
        fp.trigger_offsets([0.0, 1.0], 1, 2)
    with pytest.raises(fb.CaptureError, match="unknown pattern 'diagonal'"):
        fp.trigger_offsets("diagonal", 2, 2)


def test_columns_pattern_matches_froxwarp():
    from froxwarp.cameras import CameraArray

    cams = CameraArray(3, 4, spacing=0.05, width=8, height=6, fx=10.0).subframe_columns()
    assert fp.trigger_offsets("columns", 3, 4) == cams.trigger_offsets.tolist()


def test_array_layout_is_froxwarps():
    from froxwarp.cameras import CameraArray

    offs = fp.array_offsets(3, 4, (0.05, 0.04))
    cams = CameraArray(3, 4, spacing=(0.05, 0.04), width=8, height=6, fx=10.0)
    np.testing.assert_allclose(np.array(offs), cams.positions, atol=1e-15)
    assert offs[0][0] < 0 and offs[0][1] < 0  # camera 0 = top-left: x left (−), y up (− in OpenCV)


def test_world_positions_follow_the_camera_image_axes():
    # identity rotation: a Blender camera looking down world −Z with image-up = world +Y
    ident = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    pos = fp.array_world_positions((1.0, 2.0, 3.0), ident, fp.array_offsets(2, 2, (0.2, 0.1)))
    np.testing.assert_allclose(pos[0], (0.9, 2.05, 3.0))  # top-left: world −X, +Y (up)
    np.testing.assert_allclose(pos[3], (1.1, 1.95, 3.0))  # bottom-right
    # camera looking along world +Y with image-up = world +Z (rotation 90° about X)
    rx = ((1, 0, 0), (0, 0, -1), (0, 1, 0))
    pos = fp.array_world_positions((0.0, 0.0, 0.0), rx, fp.array_offsets(2, 1, (0.0, 0.1)))
    np.testing.assert_allclose(pos, [(0, 0, 0.05), (0, 0, -0.05)], atol=1e-15)  # row 0 above row 1


def test_intrinsics():
    assert fp.fx_from_hfov(90.0, 320) == pytest.approx(160.0)
    # AUTO: sensor width across the larger dimension
    assert fp.fx_from_blender(50, 36, 24, "AUTO", 320, 200) == pytest.approx(50 / 36 * 320)
    assert fp.fx_from_blender(50, 36, 24, "AUTO", 200, 320) == pytest.approx(50 / 36 * 320)
    assert fp.fx_from_blender(50, 36, 24, "HORIZONTAL", 200, 320) == pytest.approx(50 / 36 * 200)
    assert fp.fx_from_blender(50, 36, 24, "VERTICAL", 320, 200) == pytest.approx(50 / 24 * 200)
    assert fp.lens_for_fx(50 / 36 * 320, 320, 36) == pytest.approx(50)
    with pytest.raises(fb.CaptureError, match="square pixels"):
        fp.fx_from_blender(50, 36, 24, "AUTO", 320, 200, pixel_aspect_x=2.0)
    with pytest.raises(fb.CaptureError, match="--hfov-deg"):
        fp.fx_from_hfov(180.0, 320)


def test_parse_args_after_double_dash():
    argv = ["blender", "-b", "s.blend", "-P", "blender.py", "--", "--rows", "4", "--cols", "3",
            "--baseline", "0.05", "--hfov-deg", "40", "--width", "320", "--height", "200", "--frames", "1-3",
            "--trigger-offsets", "columns", "--samples", "64", "--out", "D", "--object-index", "--center", "0,1,2"]
    kw = fp.parse_args(fp.script_argv(argv))
    assert kw["rows"] == 4 and kw["cols"] == 3 and kw["baseline"] == 0.05 and kw["hfov_deg"] == 40.0
    assert kw["frames"] == [1, 2, 3] and kw["trigger_offsets"] == "columns" and kw["samples"] == 64
    assert kw["object_index"] and not kw["overwrite"] and not kw["denoise"] and kw["center"] == (0.0, 1.0, 2.0)
    assert kw["scene"] is None and kw["color_depth"] == "16"
    assert fp.parse_args(["--rows", "1", "--cols", "2", "--baseline", "0.1,0.2", "--out", "D"])["baseline"] == (0.1, 0.2)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--cols", "2", "--baseline", "0.1", "--out", "D"], "--rows"),
        (["--rows", "1", "--cols", "2", "--baseline", "0.1", "--out", "D", "--fx", "1", "--hfov-deg", "3"],
         "not allowed with argument"),
        (["--rows", "1", "--cols", "2", "--baseline", "x", "--out", "D"], "--baseline: expected a number, got 'x'"),
        (["--rows", "1", "--cols", "2", "--baseline", "0.1", "--out", "D", "--center", "1,2"], "--center"),
        (["--rows", "1", "--cols", "2", "--baseline", "0.1", "--out", "D", "--frames", "3-1"], "runs backwards"),
    ],
)
def test_bad_arguments_one_line(args, message, capsys):
    assert fb.main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("froxwarp capture: error:")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rows=0, cols=2, baseline=0.1), "rows: expected an integer >= 1, got 0"),
        (dict(rows=1, cols=2, baseline=-0.1), "baseline"),
        (dict(rows=1, cols=2, baseline=0.1, fx=100.0, hfov_deg=40.0), "one way only"),
        (dict(rows=1, cols=2, baseline=0.1, fx=-3.0), "fx: must be a positive"),
        (dict(rows=1, cols=2, baseline=0.1, samples=0), "samples"),
        (dict(rows=1, cols=2, baseline=0.1, trigger_offsets="0.5"), "got 1 offsets"),
        (dict(rows=1, cols=2, baseline=0.1, width=0), "width"),
    ],
)
def test_capture_checks_arguments_before_blender(kwargs, message, tmp_path):
    with pytest.raises(fb.CaptureError, match=message):
        fb.capture(None, out=tmp_path / "o", **kwargs)


# ------------------------------------------------------------------------------------------------
# with bpy: render a known plane
# ------------------------------------------------------------------------------------------------
D = 2.0            # planar distance of the plane (Blender world y = 2, camera looks along +y)
EDGE_X = 0.1       # red steps from 0 to 1 at world x = EDGE_X
EDGE_Z = 0.05      # green is 1 above world z = EDGE_Z
BLUE = 0.25        # constant blue (linear)
FX, W, H, B = 40.0, 32, 24, 0.1
ROWS, COLS = 2, 3
SHIFT_PER_FRAME = 0.3  # metres the plane moves along +x per frame in the animated scene


def _build_plane_scene(*, animated: bool = False):
    """A factory-empty scene: emissive plane facing a reference camera at the origin looking along +Y."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=20, location=(0.0, D, 0.0), rotation=(math.pi / 2, 0.0, 0.0))
    plane = bpy.context.active_object
    plane.name = "plane"
    plane.pass_index = 3
    plane["froxwarp_kind"] = "diffuse"
    mat = bpy.data.materials.new("steps")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    coord = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    gx = nt.nodes.new("ShaderNodeMath")
    gx.operation = "GREATER_THAN"
    gx.inputs[1].default_value = EDGE_X
    gz = nt.nodes.new("ShaderNodeMath")
    gz.operation = "GREATER_THAN"
    gz.inputs[1].default_value = EDGE_Z  # object y = world z (plane rotated 90° about x)
    comb = nt.nodes.new("ShaderNodeCombineColor")
    comb.inputs["Blue"].default_value = BLUE
    nt.links.new(coord.outputs["Object"], sep.inputs[0])
    nt.links.new(sep.outputs["X"], gx.inputs[0])
    nt.links.new(sep.outputs["Y"], gz.inputs[0])
    nt.links.new(gx.outputs[0], comb.inputs["Red"])
    nt.links.new(gz.outputs[0], comb.inputs["Green"])
    nt.links.new(comb.outputs[0], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs[0])
    plane.data.materials.append(mat)
    if animated:  # the plane (and its edges) moves SHIFT_PER_FRAME along +x per frame, linearly
        for frame in (1, 2, 3):  # keys beyond the last rendered time (extrapolation is constant)
            x = SHIFT_PER_FRAME * (frame - 1)
            plane.location.x = x
            plane.keyframe_insert("location", index=0, frame=frame)
        for fc in _fcurves(plane):
            for kp in fc.keyframe_points:
                kp.interpolation = "LINEAR"
    cam_data = bpy.data.cameras.new("ref")
    cam = bpy.data.objects.new("ref", cam_data)
    scene.collection.objects.link(cam)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # look along +Y, image up = +Z
    scene.camera = cam
    scene.frame_set(1)
    return scene


def _fcurves(obj):
    action = obj.animation_data.action
    if hasattr(action, "fcurves"):
        return action.fcurves
    # Blender 5 layered actions
    return [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags for fc in bag.fcurves]


def _expected_edges(offset_x: list[float] | None = None):
    """Expected sub-pixel edge positions (u of the red step, v of the green step) per camera."""
    pos = fp.array_offsets(ROWS, COLS, (B, B))
    cx, cy = (W - 1) / 2, (H - 1) / 2
    us, vs = [], []
    for k, (x, y, _) in enumerate(pos):
        shift = 0.0 if offset_x is None else offset_x[k]
        us.append(cx + FX * (EDGE_X + shift - x) / D)      # world x = camera x (array axes = Blender x)
        vs.append(cy + FX * (-EDGE_Z - y) / D)              # OpenCV y down: world z = −y
    return np.array(us), np.array(vs)


def _measured_edges(color: np.ndarray):
    """Edge positions from sums along rows/columns (the pixel filter keeps integrals)."""
    red, green = color[..., 0].astype(np.float64), color[..., 1].astype(np.float64)
    u = W - 0.5 - red.sum(axis=-1).mean(axis=-1)      # pixels right of the edge are 1
    v = green.sum(axis=-2).mean(axis=-1) - 0.5         # pixels above the edge are 1
    return u, v


@pytest.fixture(scope="module")
def still_capture(tmp_path_factory):
    if not HAVE_BPY:
        pytest.skip("bpy (Blender as a Python module) is not installed: pip install bpy")
    out = tmp_path_factory.mktemp("blender") / "still"
    scene = _build_plane_scene()
    sidecar = fb.capture(scene, rows=ROWS, cols=COLS, baseline=B, fx=FX, width=W, height=H, samples=16,
                         object_index=True, out=out, quiet=True)
    return scene, out, sidecar


@needs_bpy
def test_still_capture_reads_and_is_exact(still_capture):
    from froxwarp.io import read_capture

    scene, out, sidecar = still_capture
    assert Path(sidecar) == out / "cameras.json"
    data = json.loads(Path(sidecar).read_text())
    assert data["format"] == "froxwarp.capture" and data["version"] == 1 and data["frame_rate"] is None
    assert data["views"] == [[f"frame0001/cam{k:03d}.exr" for k in range(ROWS * COLS)]]
    gen = data["generator"]
    assert gen["engine"] == "CYCLES" and gen["samples"] == 16 and gen["seconds"] > 0
    assert gen["materials"]["3"]["kind"] == "diffuse" and gen["materials"]["0"]["kind"] == "background"
    lf = read_capture(out)
    assert lf.color.shape == (1, ROWS * COLS, H, W, 3) and lf.color_encoding == "linear"
    assert lf.cameras.fx[0] == FX and lf.cameras.cx[0] == (W - 1) / 2 and lf.cameras.cy[0] == (H - 1) / 2
    # planar depth: D at every pixel, corners included (radial distance there would be 9 % longer)
    np.testing.assert_allclose(lf.depth, D, atol=1e-5)
    np.testing.assert_array_equal(lf.labels, 3)
    np.testing.assert_allclose(lf.color[..., 2], BLUE, atol=1e-3)  # linear, no view transform applied
    # edges: disparity fx·B/D = 2 px between neighbours, row 0 is the upper camera, cx/cy = image centre
    u, v = _measured_edges(lf.color[0])
    u_exp, v_exp = _expected_edges()
    np.testing.assert_allclose(u, u_exp, atol=0.1)
    np.testing.assert_allclose(v, v_exp, atol=0.1)
    assert u[0] - u[1] == pytest.approx(FX * B / D, abs=0.15)
    assert v[COLS] - v[0] == pytest.approx(-FX * B / D, abs=0.15)


@needs_bpy
def test_scene_is_restored(still_capture):
    import bpy

    scene, _, _ = still_capture
    assert scene.camera.name == "ref" and "froxwarp_array" not in bpy.data.objects
    img = scene.render.image_settings
    assert (img.media_type, img.file_format, img.color_depth) == ("IMAGE", "PNG", "8")
    assert not scene.view_layers[0].use_pass_z


@needs_bpy
def test_no_overwrite_without_the_flag(still_capture):
    scene, out, sidecar = still_capture
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    with pytest.raises(fb.CaptureError, match="exists; pass --overwrite"):
        fb.capture(scene, rows=ROWS, cols=COLS, baseline=B, fx=FX, width=W, height=H, samples=4, out=out, quiet=True)
    assert before == {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}


@needs_bpy
def test_subframe_offsets_render_at_their_time(tmp_path):
    from froxwarp.io import read_capture

    scene = _build_plane_scene(animated=True)
    sidecar = fb.capture(scene, rows=ROWS, cols=COLS, baseline=B, fx=FX, width=W, height=H, samples=16,
                         frames="1-2", trigger_offsets="columns", out=tmp_path, quiet=True)
    data = json.loads(Path(sidecar).read_text())
    assert data["frames"] == [1, 2] and data["frame_rate"] == pytest.approx(24.0)
    offsets = fp.trigger_offsets("columns", ROWS, COLS)
    assert data["cameras"]["trigger_offsets"] == offsets
    lf = read_capture(tmp_path)
    for t in range(2):
        u, v = _measured_edges(lf.color[t])
        u_exp, v_exp = _expected_edges([SHIFT_PER_FRAME * (t + o) for o in offsets])
        np.testing.assert_allclose(u, u_exp, atol=0.15)
        np.testing.assert_allclose(v, v_exp, atol=0.15)


@needs_bpy
def test_script_runs_standalone(tmp_path):
    """The file itself as a script (as `blender -P` runs it, __main__, arguments after `--`)."""
    import bpy

    _build_plane_scene()
    blend = tmp_path / "plane.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "cli"
    cmd = [sys.executable, str(SCRIPT), "--", "--scene", str(blend), "--rows", "1", "--cols", "2", "--baseline",
           "0.1", "--fx", "40", "--width", "32", "--height", "24", "--samples", "4", "--out", str(out), "--quiet"]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads((out / "cameras.json").read_text())
    assert data["cameras"]["rows"] == 1 and data["generator"]["scene"] == "plane.blend"
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert res.returncode == 2
    assert [ln for ln in res.stderr.splitlines() if ln.startswith("froxwarp capture: error:")] == [
        f"froxwarp capture: error: out: {out / 'cameras.json'} exists; pass --overwrite (overwrite=True) to replace it"
    ]
