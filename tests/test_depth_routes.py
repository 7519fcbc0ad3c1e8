"""Every route in for a capture without depth (issue 24): capture and HCI folders read without depth, the
``--depth estimate`` option of ``froxwarp froxelize`` / ``video`` / ``demo``, the one-line errors without it,
the API's :class:`~froxwarp.lightfield.NoDepthError`, and the demo's estimated-depth section.

Tiny scenes (the classroom at 3×3 cameras, 48×32 px, from the scene cache) keep the file fast.
"""

from __future__ import annotations

import html.parser
import json
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_png, run

import froxwarp as fw
from froxwarp.classification import FroxelClass
from froxwarp.demo_depth import class_agreement, ray_classes
from froxwarp.io import read_capture, read_hci, write_capture
from froxwarp.io.hci import write_hci
from froxwarp.io.store import load_field
from froxwarp.lightfield import NoDepthError

ROWS, COLS, W, H = 3, 3, 48, 32
TINY = ["--rows", ROWS, "--cols", COLS, "--width", W, "--height", H]


def _no_constant(name):
    raise AssertionError(f"--json wrote the non-JSON constant {name}")


def run_json(*argv) -> dict:
    """``froxwarp argv --json`` (exit 0): the one line on stdout, strict JSON (no NaN / Infinity constants; the
    words may occur inside strings, e.g. a depth-estimate warning that says NaN)."""
    _, out, _ = run(*argv, "--json")
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, f"--json must print exactly one line, got {out!r}"
    data = json.loads(lines[0], parse_constant=_no_constant)
    assert data["ok"] is True
    return data


@pytest.fixture(scope="module")
def classroom() -> fw.LightField:
    from froxwarp.scenes import render_classroom

    return render_classroom(rows=ROWS, cols=COLS, width=W, height=H, progress=False).lightfield


@pytest.fixture(scope="module")
def capture(classroom, tmp_path_factory) -> Path:
    """A capture folder of PNG views + cameras.json, colour only (what a real camera array delivers)."""
    folder = tmp_path_factory.mktemp("routes") / "capture"
    write_capture(folder, classroom, views="png")
    return folder


# -- reading folders without depth -----------------------------------------------------------------------
def test_read_capture_of_png_views_has_no_depth(capture, classroom):
    lf = read_capture(capture)
    assert not lf.has_depth and lf.depth is None
    assert lf.shape == classroom.shape
    np.testing.assert_array_equal(lf.color, classroom.color)  # 8-bit PNG views: the colour exactly
    np.testing.assert_allclose(lf.cameras.positions, classroom.cameras.positions)
    np.testing.assert_allclose(lf.cameras.fx, classroom.cameras.fx)
    with pytest.raises(NoDepthError):
        lf.require_depth("test")


def test_read_hci_without_depth_maps(classroom, tmp_path):
    write_hci(tmp_path, classroom)
    maps = sorted(tmp_path.glob("gt_*.pfm"))
    assert maps  # the folder had depth maps ...
    assert read_hci(tmp_path).has_depth
    for m in maps:  # ... and has none now, like the benchmark's test scenes or a real capture in HCI layout
        m.unlink()
    lf = read_hci(tmp_path)
    assert not lf.has_depth
    np.testing.assert_array_equal(lf.color, classroom.color)
    assert (lf.cameras.rows, lf.cameras.cols, lf.width, lf.height) == (ROWS, COLS, W, H)
    np.testing.assert_allclose(lf.cameras.fx, classroom.cameras.fx, rtol=1e-6)


# -- froxelize ---------------------------------------------------------------------------------------------
def test_froxelize_without_depth_estimate_is_a_one_line_error(capture, tmp_path):
    out = tmp_path / "field.froxel"
    code, stdout, err = run("froxelize", capture, "-o", out, "--device", "cpu", "-q", expect=None)
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert str(capture) in lines[0] and "--depth estimate" in lines[0] and "no depth" in lines[0]
    assert not out.exists()
    # --depth-views alone is refused too (it only goes with --depth estimate)
    _, _, err = run("froxelize", capture, "-o", out, "--depth-views", "cross", "--device", "cpu", expect=2)
    assert "--depth-views" in err and "--depth estimate" in err and not out.exists()


def test_froxelize_with_depth_estimate_writes_a_field(capture, classroom, tmp_path):
    out = tmp_path / "field.froxel"
    data = run_json("froxelize", capture, "--depth", "estimate", "--depth-views", "cross", "-o", out,
                    "--device", "cpu")
    assert data["depth"]["source"] == "estimate"
    assert data["depth"]["info"]["views_per_camera"] == [ROWS + COLS - 2] * (ROWS * COLS)  # the cross, not all
    field = load_field(out, device="cpu")
    field.check_invariants()
    rays = ROWS * COLS * W * H
    assert field.input_rays == rays
    estimated = round((1.0 - data["depth"]["unreliable_fraction"]) * rays)
    assert field.num_rays == estimated > 0.7 * rays  # every estimated ray binned, NaN ones not
    assert data["field"]["froxels"] == field.num_froxels > 0
    # the binned depth is the scene's: median disparity error (px between adjacent views) well below a pixel
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    truth = classroom.depth[0][cam, pix[:, 1], pix[:, 0]]
    f_delta = float(classroom.cameras.fx[0] * classroom.cameras.spacing[0])
    err = f_delta * np.abs(1.0 / field.numpy("ray_depth").astype(np.float64) - 1.0 / truth.astype(np.float64))
    assert np.median(err[np.isfinite(err)]) < 0.5


def test_froxelize_api_without_depth_says_to_estimate(classroom):
    with pytest.raises(NoDepthError, match="estimate") as info:
        fw.froxelize(classroom.without_depth(), device="cpu")
    assert "\n" not in str(info.value) and "estimate_depth" in str(info.value)


# -- video -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def video_capture(tmp_path_factory) -> Path:
    """A 2-frame capture folder of PNG views without depth (the animated classroom)."""
    work = tmp_path_factory.mktemp("routes_video")
    data = run_json("scene", "-o", work / "video.lightfield", *TINY, "--frames", 2, "--device", "cpu")
    assert data["lightfield"]["frames"] == 2
    from froxwarp.io.store import load_lightfield

    write_capture(work / "capture", load_lightfield(work / "video.lightfield"), views="png")
    return work / "capture"


def test_video_with_depth_estimate(video_capture, tmp_path):
    lf = read_capture(video_capture)
    assert lf.num_frames == 2 and not lf.has_depth
    _, _, err = run("video", video_capture, "-o", tmp_path / "no", "--window", 2, "--device", "cpu", expect=2)
    assert "--depth estimate" in err.strip().splitlines()[-1]
    out = tmp_path / "video"
    data = run_json("video", video_capture, "-o", out, "--window", 2, "--depth", "estimate", "--device", "cpu")
    manifest = json.loads((out / "video.json").read_text())
    assert len(manifest["windows"]) == 1 and manifest["windows"][0]["frames"] == [0, 1]
    field = load_field(out / manifest["windows"][0]["file"], device="cpu")
    assert field.num_frames == 2 and field.num_froxels > 0
    assert 0 < data["rays_5d"] <= data["rays"] == 2 * ROWS * COLS * W * H


# -- the demo's estimated-depth section ---------------------------------------------------------------------
def test_class_agreement_counts_rays_by_class():
    u, lam, out, non = (int(c) for c in FroxelClass)
    true = np.array([[lam, lam, non, non, u, lam]], np.int8)
    est = np.array([[lam, non, non, -1, u, lam]], np.int8)
    a = class_agreement(true, est)
    assert a["rays_compared"] == 5 and a["same_class"] == pytest.approx(4 / 5)
    assert a["rays_determined"] == 4 and a["same_class_determined"] == pytest.approx(3 / 4)
    assert a["confusion"]["lambertian"] == {"undetermined": 0, "lambertian": 2, "outlier": 0, "non-lambertian": 1,
                                            "no ray": 0}
    assert a["confusion"]["non-lambertian"]["no ray"] == 1 and a["confusion"]["undetermined"]["undetermined"] == 1


def test_ray_classes_put_each_ray_at_its_pixel(classroom):
    field = fw.froxelize(classroom, device="cpu")
    classes = np.arange(field.num_froxels) % 4
    img = ray_classes(field, classes)
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    i = field.num_rays // 2
    froxel = int(np.searchsorted(field.numpy("offsets"), i, side="right") - 1)
    assert img[cam[i], pix[i, 1], pix[i, 0]] == froxel % 4
    assert np.all(img >= 0)  # true depth: every ray binned


class _Images(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.srcs.append(dict(attrs).get("src", ""))


def test_demo_with_depth_estimate(tmp_path):
    out = tmp_path / "demo"
    data = run_json("demo", "-o", out, *TINY, "--depth", "estimate", "--depth-views", "cross", "--device", "cpu")
    report = json.loads((out / "report.json").read_text())
    d = report["depth_estimate"]
    assert d["views"] == "cross" and d["options"]["views"] == "cross"
    assert d["info"]["views_per_camera_mean"] == ROWS + COLS - 2
    scores = d["scores"]
    view = report["scene"]["view"]
    assert scores["view"] == view and scores["centre_view"] == scores["per_view"][view]
    for s in (scores["centre_view"], scores["mean_over_views"]):
        assert 0 <= s["badpix_0.07"] <= s["badpix_0.03"] <= s["badpix_0.01"] <= 100  # a stricter threshold: more bad
        assert s["mse_x100"] > 0 and 50 < s["coverage"] <= 100
    means = scores["mean_over_views"]
    assert means["badpix_0.07"] == pytest.approx(np.mean([s["badpix_0.07"] for s in scores["per_view"]]))
    ds = d["downstream"]
    # the true-depth column is the demo's own numbers, not recomputed
    assert ds["froxels"]["true"] == report["field"]["froxels"] and ds["froxels"]["estimated"] > 0
    assert ds["rays_binned"]["estimated"] == round(d["valid_fraction"] * ROWS * COLS * W * H)
    for mode, row in report["round_trip"].items():
        assert ds["rays_kept"][mode]["true"] == row["kept_fraction_of_capture"]
        assert 0 < ds["rays_kept"][mode]["estimated"] <= 1
    assert ds["rays_kept"]["full"]["estimated"] == pytest.approx(d["valid_fraction"])
    for name in ("froxels (full)", "froxels (adaptive)", "DIBR (4 views)"):
        loo = ds["leave_one_out"][name]
        assert loo["true"]["psnr"] == report["leave_one_out"]["methods"][name]["psnr"]
        assert loo["estimated"]["psnr"] > loo["true"]["psnr"] - 6.0 and 0.5 < loo["estimated"]["ssim"] <= 1
        assert loo["estimated"]["psnr"] != loo["true"]["psnr"]  # rendered with the estimate, not the truth
    agree = ds["class_agreement"]
    assert agree["rays_compared"] == ds["rays_binned"]["estimated"]
    assert sum(sum(row.values()) for row in agree["confusion"].values()) == ROWS * COLS * W * H
    assert 0.3 < agree["same_class"] <= 1
    assert d["leave_one_out"]["camera"] == report["scene"]["holdout"]
    # the page: the section, its figure and every image present; the summary on stdout has the scores
    page = (out / "index.html").read_text(encoding="utf-8")
    assert '<section id="depth">' in page and "Estimated depth" in page and "BadPix(0.07)" in page
    assert_png(out / report["images"]["depth"]["maps"])
    parser = _Images()
    parser.feed(page)
    assert report["images"]["depth"]["maps"] in parser.srcs
    for src in parser.srcs:
        assert (out / src).is_file(), src
    assert data["depth_estimate"]["centre_view"]["badpix_0.07"] == scores["centre_view"]["badpix_0.07"]
    # a run without the flag has no such section (the folder is replaced, its depth images removed)
    run("demo", "-o", out, *TINY, "--device", "cpu", "--overwrite", "-q")
    report = json.loads((out / "report.json").read_text())
    assert "depth_estimate" not in report and "depth" not in report["images"]
    assert '<section id="depth">' not in (out / "index.html").read_text(encoding="utf-8")
    assert not list((out / "depth").glob("*.png"))


def test_demo_depth_views_need_depth_estimate(tmp_path):
    _, _, err = run("demo", "-o", tmp_path / "d", *TINY, "--depth-views", "cross", "--device", "cpu", expect=2)
    assert "--depth-views" in err and not (tmp_path / "d").exists()
