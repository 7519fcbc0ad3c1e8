"""Capture folders: Blender-5-style multi-part EXR views + a cameras.json sidecar (docs/CAPTURE_FORMAT.md),
read with one call (froxwarp.io.read_capture) and one command (froxwarp froxelize FOLDER)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from test_exr_blender import H, W, expected_depth, make_view, write_blender5

import froxwarp as fw
from froxwarp import CameraArray, cli
from froxwarp.io import FormatError, read_cameras_json, read_capture
from froxwarp.io.store import load_field

ROWS, COLS = 2, 2


def sidecar(views: list[list[str]], **over) -> dict:
    data = {
        "format": "froxwarp.capture",
        "version": 1,
        "cameras": {"rows": ROWS, "cols": COLS, "width": W, "height": H, "spacing": 0.05, "fx": 20.0,
                    "trigger_offsets": None},
        "frame_rate": 24.0,
        "frames": list(range(1, len(views) + 1)),
        "views": views,
        "color_encoding": "linear",
        "depth": {"kind": "planar", "channel": None, "background_m": 1e9},
        "labels": {"pass": "object_index", "channel": None},
        "generator": {"name": "test", "blender": "5.0.1", "seconds": 0.1},
    }
    data.update(over)
    return data


@pytest.fixture()
def capture(tmp_path):
    """A 2-frame capture of 2x2 cameras, Blender 5 multi-part files in frameNNNN/ subfolders."""
    views, truth = [], []
    for t in range(2):
        (tmp_path / f"frame{t + 1:04d}").mkdir()
        frame = []
        for k in range(ROWS * COLS):
            color, depth, index = make_view(100 + 10 * t + k)
            rel = f"frame{t + 1:04d}/cam{k:03d}.exr"
            write_blender5(tmp_path / rel, color, depth, index)
            frame.append(rel)
            truth.append((color, depth, index))
        views.append(frame)
    (tmp_path / "cameras.json").write_text(json.dumps(sidecar(views)))
    return tmp_path, views, truth


def test_read_capture_folder_and_sidecar(capture):
    folder, views, truth = capture
    for path in (folder, folder / "cameras.json"):
        lf = read_capture(path)
        assert lf.num_frames == 2 and lf.num_cameras == 4 and lf.frame_rate == 24.0
        assert lf.color_encoding == "linear" and lf.name == folder.name
        assert lf.cameras == CameraArray(ROWS, COLS, spacing=0.05, width=W, height=H, fx=20.0)
        np.testing.assert_array_equal(lf.labels.reshape(8, H, W), np.stack([v[2] for v in truth]).astype(np.int32))
        np.testing.assert_array_equal(lf.depth.reshape(8, H, W), np.stack([expected_depth(v[1]) for v in truth]))
        np.testing.assert_array_equal(lf.color.reshape(8, H, W, 3), np.stack([v[0] for v in truth]).astype(np.float32))
    assert read_capture(folder, frame_rate=30.0).frame_rate == 30.0


def test_sidecar_options(capture):
    folder, views, _ = capture
    side = folder / "cameras.json"
    side.write_text(json.dumps(sidecar(views, labels=None, color_encoding="srgb", frame_rate=None, frames=None)))
    lf = read_capture(folder)
    assert lf.labels is None and lf.color_encoding == "srgb" and lf.frame_rate is None
    side.write_text(json.dumps(sidecar(views, depth={"channel": "ViewLayer.Normal.Z"},
                                       labels={"pass": "object_index", "channel": "ViewLayer.Combined.A"})))
    lf = read_capture(folder)  # explicit channels: Normal.Z as "depth", the alpha of ones as "labels"
    assert (lf.depth == np.float32(0.5)).all() and (lf.labels == 1).all()
    # the short camera form with a field of view and trigger offsets (sub-framing)
    cams = {"rows": ROWS, "cols": COLS, "width": W, "height": H, "spacing": [0.05, 0.04], "hfov_deg": 60.0,
            "trigger_offsets": [0.0, 0.25, 0.5, 0.75]}
    side.write_text(json.dumps(sidecar(views, cameras=cams)))
    lf = read_capture(side)
    np.testing.assert_allclose(lf.cameras.fx, (W / 2) / np.tan(np.radians(30.0)))
    np.testing.assert_array_equal(lf.cameras.trigger_offsets, [0.0, 0.25, 0.5, 0.75])
    assert read_cameras_json(side) == lf.cameras  # the sidecar's cameras object, alone


@pytest.mark.parametrize(("change", "message"), [
    ({"version": 2}, r"froxwarp\.capture version 2 is newer than this froxwarp reads \(version 1\)"),
    ({"version": "1"}, r"version = \"1\" must be a positive integer"),
    ({"format": "blender"}, r"format is \"blender\", expected 'froxwarp\.capture'"),
    ({"colour": "linear"}, r"the sidecar has unknown key\(s\) \['colour'\]"),
    ({"views": None}, r"views must be a non-empty list of frames"),
    ({"views": [["frame0001/cam000.exr"] * 3]}, r"views\[0\] lists 3 paths but cameras has rows x cols = 2x2 = 4"),
    ({"frames": [1]}, r"frames = \[1\] must be a list of 2 integers"),
    ({"color_encoding": "aces"}, r"color_encoding = \"aces\" must be one of \['srgb', 'linear'\]"),
    ({"depth": {"kind": "radial"}}, r"depth\.kind = \"radial\" is not supported"),
    ({"depth": {"background": 1e9}}, r"depth has unknown key\(s\) \['background'\]"),
    ({"depth": {"background_m": -1}}, r"depth\.background_m = -1 must be positive metres"),
    ({"labels": {"pass": "objects"}}, r"labels\.pass = \"objects\" must be one of \['object_index', 'material_index'\]"),
    ({"labels": {"pass": "object_index", "channel": 3}}, r"labels\.channel = 3 must be a channel name"),
    ({"frame_rate": 0}, r"frame_rate = 0 must be positive frames per second or null"),
    ({"cameras": {"rows": 2, "cols": 2, "width": W, "height": H, "fov": 60}},
     r"cameras: unknown key\(s\) \['fov'\]"),
    ({"cameras": {"rows": 2, "cols": 2, "width": W, "height": H, "spacing": 0.05}}, r"cameras: missing the focal length"),
])
def test_sidecar_errors_are_one_line(capture, change, message):
    folder, views, _ = capture
    data = sidecar(views)
    data.update(change)
    (folder / "cameras.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"cameras\.json: " + message) as err:
        read_capture(folder)
    assert "\n" not in str(err.value)


def test_sidecar_missing_pieces(capture):
    folder, views, _ = capture
    data = sidecar(views)
    del data["views"]
    (folder / "cameras.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match=r"cameras\.json: missing key 'views'"):
        read_capture(folder)
    (folder / "cameras.json").write_text(json.dumps(sidecar(views)))
    (folder / views[1][2]).unlink()
    with pytest.raises(FileNotFoundError, match=r"cameras\.json: views\[1\]\[2\] = 'frame0002/cam002\.exr': no such file"):
        read_capture(folder)
    (folder / "cameras.json").write_text("{not json")
    with pytest.raises(FormatError, match=r"cameras\.json: not valid JSON"):
        read_capture(folder)
    (folder / "cameras.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"cameras\.json: no such cameras file"):
        read_capture(folder)


def run_cli(*argv) -> tuple[int, dict]:
    out, err = io.StringIO(), io.StringIO()
    code = cli.main(["froxelize", *map(str, argv), "--device", "cpu", "--json", "-q"], stdout=out, stderr=err)
    return code, json.loads(out.getvalue())


def test_cli_froxelize_capture_folder(capture, tmp_path_factory):
    folder, views, _ = capture
    out = tmp_path_factory.mktemp("out")
    code, data = run_cli(folder, "-o", out / "capture.froxel")
    assert code == 0, data
    assert data["lightfield"]["frames"] == 2 and data["field"]["rays"] == 2 * 4 * H * W
    assert data["lightfield"]["color_encoding"] == "linear"
    field = load_field(out / "capture.froxel", device="cpu")
    field.check_invariants()
    # labels and encoding survive reading, froxelizing, saving and loading
    assert field.color_encoding == "linear" and field.has_labels
    expect = fw.froxelize(read_capture(folder), device="cpu")
    np.testing.assert_array_equal(field.numpy("majority_label"), expect.numpy("majority_label"))
    # `froxwarp info` describes the capture from its sidecar file
    buf = io.StringIO()
    assert cli.main(["info", str(folder / "cameras.json"), "--json"], stdout=buf, stderr=io.StringIO()) == 0
    info = json.loads(buf.getvalue())
    assert info["kind"] == "light field" and info["lightfield"]["labels"] is True
    # the sidecar file itself is an input too
    code, data = run_cli(folder / "cameras.json", "-o", out / "again.froxel")
    assert code == 0, data
    # --exr-folder with --cameras reads the multi-part frame subfolders (the sidecar gives the cameras)
    code, data = run_cli("--exr-folder", folder, "--cameras", folder / "cameras.json", "-o", out / "exr.froxel")
    assert code == 0, data
    assert data["field"]["rays"] == 2 * 4 * H * W
    # a broken sidecar: exit 2, one line naming the file and key
    (folder / "cameras.json").write_text(json.dumps(sidecar(views, version=7)))
    code, data = run_cli(folder)
    assert code == 2 and data["kind"] == "input" and "version 7 is newer" in data["error"]
    bad = folder / "bad_cameras.json"
    bad.write_text(json.dumps({"rows": 2, "cols": 2, "width": W, "height": H, "fov": 60}))
    code, data = run_cli("--exr-folder", folder, "--cameras", bad)
    assert code == 2 and data["error_type"] == "FormatError" and "bad_cameras.json: unknown key(s) ['fov']" in data["error"]
