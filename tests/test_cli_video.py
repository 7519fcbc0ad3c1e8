"""``froxwarp video``, ``render --hold`` and ``scene --trigger``: a light-field video from the command line."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_cli import SCENE_ARGS, assert_png, run, run_json

from froxwarp.io import load_field


@pytest.fixture(scope="module")
def video4(tmp_path_factory):
    work = tmp_path_factory.mktemp("cli_video")
    path = work / "video.lightfield"
    data = run_json("scene", "-o", path, *SCENE_ARGS, "--frames", 4, "--trigger", "checkerboard", "--device", "cpu")
    assert data["lightfield"]["frames"] == 4
    return work, path


def test_video_streams_windows_and_renders_frames(video4):
    work, path = video4
    out = work / "windows"
    data = run_json("video", path, "-o", out, "--window", 2, "--render-times", "0:3.5:0.5", "--render-view", 0,
                    "--device", "cpu")
    manifest = json.loads((out / "video.json").read_text())
    assert [w["file"] for w in manifest["windows"]] == ["window_000000-000001.froxel", "window_000002-000003.froxel"]
    assert data["rays_5d"] == manifest["rays_5d"] < manifest["rays_4d"] < manifest["rays"]
    first, second = (load_field(out / w["file"], device="cpu") for w in manifest["windows"])
    assert (first.first_frame, second.first_frame) == (0, 2) and second.reduction == "temporal-median-lambertian"
    assert len(data["frames"]) == 8 and all(f["coverage"] > 0.95 for f in data["frames"])
    for f in data["frames"]:
        assert_png(Path(f["png"]))
    # An existing output needs --overwrite; the input is never an output.
    _, _, err = run("video", path, "-o", out, "--window", 2, "--device", "cpu", expect=2)
    assert "--overwrite" in err
    run("video", path, "-o", out, "--window", 2, "--frames", "1:2", "--overwrite", "--device", "cpu", "-q")
    assert [w["frames"] for w in json.loads((out / "video.json").read_text())["windows"]] == [[1, 2]]
    assert sorted(p.name for p in out.glob("*.froxel")) == ["window_000001-000002.froxel"]


@pytest.mark.parametrize("argv, message", [
    (["--window", 2, "--frames", "2:9"], "the video has frames 0..3"),
    (["--window", 2, "--step", 3], "--step 3 > --window 2 would skip frames"),
    (["--window", 2, "--render-times", "0:7"], "the windows hold times 0 to < 4"),
])
def test_video_errors_name_the_option(video4, argv, message):
    work, path = video4
    _, _, err = run("video", path, "-o", work / "bad", *argv, "--device", "cpu", expect=2)
    assert message in err.strip().splitlines()[-1] and "error" in err.strip().splitlines()[-1]


def test_video_refuses_its_input_as_output(video4, tmp_path):
    _, path = video4
    _, _, err = run("video", path, "-o", path, "--device", "cpu", expect=2)
    assert "is the input" in err


def test_render_hold_modes_of_a_subframed_video(video4):
    work, path = video4
    field = work / "video.froxel"
    run("froxelize", path, "-o", field, "--device", "cpu", "-q")
    images = {}
    for hold in ("latest", "all", "none"):
        out = work / f"hold_{hold}.png"
        data = run_json("render", field, "--position", "0,0,0", "--time", 1.75, "--hold", hold, "-o", out,
                        "--device", "cpu")
        assert_png(out)
        assert data["images"][0]["coverage"] == 1.0
        with Image.open(out) as img:
            images[hold] = np.asarray(img)
    # 'none' draws the slice of t = 1.75 alone (one diagonal of the 2×2 checkerboard): another image than all
    # groups held alike; it covers every pixel here, so 'latest' (that slice, held groups in its holes) equals it.
    assert not np.array_equal(images["none"], images["all"])
    assert np.array_equal(images["latest"], images["none"])
    _, _, err = run("render", field, "--view", 0, "--frame", 7, "--device", "cpu", expect=2)
    assert "--frame 7: the field holds frames 0..3" in err


def test_froxelize_a_frame_range_keeps_its_recording_times(video4):
    work, path = video4
    out = work / "part.froxel"
    data = run_json("froxelize", path, "--frames", "2:3", "-o", out, "--device", "cpu")
    assert data["field"]["frames"] == 2
    field = load_field(out, device="cpu")
    assert field.first_frame == 2 and field.num_frames == 2
    _, _, err = run("froxelize", path, "--frames", "3:9", "-o", work / "bad.froxel", "--device", "cpu", expect=2)
    assert "frames" in err.strip().splitlines()[-1] and "4 frame" in err.strip().splitlines()[-1]
