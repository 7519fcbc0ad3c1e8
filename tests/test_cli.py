"""The ``froxwarp`` command line, end to end on a tiny classroom (2×2 cameras at 48×32 px, cached on disk).

Every subcommand runs in-process through :func:`froxwarp.cli.main` (the console-script entry point), with
its outputs checked: files written and readable, ``--json`` summaries, exit codes for bad input (2),
device unavailable (3) and internal errors (1), bit-exact store round trips and corrupted files, the demo
report folder (valid PNGs, every ``<img>`` present) and, where Chromium is installed, the report opened in
headless Chromium with no broken image.
"""

from __future__ import annotations

import html.parser
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
import warp as wp
from PIL import Image

import froxwarp as fw
from froxwarp import cli
from froxwarp.io.store import load_field, load_lightfield, save_field

ROWS, COLS, W, H = 2, 2, 48, 32
SCENE_ARGS = ["--rows", str(ROWS), "--cols", str(COLS), "--width", str(W), "--height", str(H)]


def run(*argv, expect: int | None = 0):
    """Run ``froxwarp argv`` in-process; returns (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    code = cli.main([str(a) for a in argv], stdout=out, stderr=err)
    if expect is not None:
        assert code == expect, f"exit {code} != {expect}\nstdout:\n{out.getvalue()}\nstderr:\n{err.getvalue()}"
    return code, out.getvalue(), err.getvalue()


def run_json(*argv, expect: int = 0) -> dict:
    code, out, _ = run(*argv, "--json", expect=expect)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, f"--json must print exactly one line, got {out!r}"
    data = json.loads(lines[0])  # strict JSON: json.loads rejects nothing, so check NaN separately
    assert "NaN" not in lines[0] and "Infinity" not in lines[0]
    assert data["ok"] is (expect == 0)
    return data


def assert_png(path: Path, size: tuple[int, int] | None = None) -> None:
    assert path.is_file(), path
    with Image.open(path) as img:
        img.verify()
    with Image.open(path) as img:
        assert img.format == "PNG"
        if size is not None:
            assert img.size == size, (path, img.size)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cli")


@pytest.fixture(scope="module")
def lightfield_file(work) -> Path:
    path = work / "tiny.lightfield"
    data = run_json("scene", "-o", path, *SCENE_ARGS, "--cameras-out", work / "cameras.json", "--device", "cpu")
    assert data["lightfield"]["rays"] == ROWS * COLS * W * H
    return path


@pytest.fixture(scope="module")
def field_file(work, lightfield_file) -> Path:
    path = work / "tiny.froxel"
    run("froxelize", lightfield_file, "-o", path, "--ply", work / "tiny.ply", "--device", "cpu", "-q")
    return path


@pytest.fixture(scope="module")
def video_file(work) -> Path:
    path = work / "video.lightfield"
    data = run_json("scene", "-o", path, *SCENE_ARGS, "--frames", 2, "--subframes", "columns", "--device", "cpu")
    assert data["lightfield"]["frames"] == 2
    return path


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal (progress bars are drawn only there)."""

    def isatty(self) -> bool:
        return True


# -- help, version, entry point ---------------------------------------------------------------------
def test_help_explains_units_defaults_and_exit_codes():
    _, out, _ = run("--help")
    for word in ("scene", "froxelize", "stats", "reduce", "render", "eval", "bench", "demo", "exit codes", "metres"):
        assert word in out
    for command in ("scene", "froxelize", "stats", "reduce", "render", "eval", "bench", "demo", "ply", "info"):
        _, out, _ = run(command, "--help")
        assert "--device" in out and "--json" in out and "default" in out, command
    _, out, _ = run("render", "--help")
    assert "metres" in out and "frames" in out and "pixels" in out
    _, out, _ = run("--version")
    assert fw.__version__ in out


def test_console_script_entry_point():
    """The module entry point (a real process; what its stdout holds: test_cli_outputs.py, quiet by default)."""
    proc = subprocess.run([sys.executable, "-m", "froxwarp.cli", "--version"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and fw.__version__ in proc.stdout


# -- scene and interchange ------------------------------------------------------------------------------
def test_scene_lightfield_round_trips_bit_exactly(lightfield_file):
    from froxwarp.scenes import render_classroom

    lf = load_lightfield(lightfield_file)
    ref = render_classroom(rows=ROWS, cols=COLS, width=W, height=H, progress=False).lightfield
    assert lf.color.dtype == ref.color.dtype and lf.color.tobytes() == ref.color.tobytes()
    assert lf.depth.tobytes() == ref.depth.tobytes()  # inf background kept bit-exactly
    assert lf.cameras == ref.cameras


def test_froxelize_writes_a_bit_exact_field_and_ply(work, lightfield_file, field_file):
    field = load_field(field_file, device="cpu")
    field.check_invariants()
    ref = fw.froxelize(load_lightfield(lightfield_file), device="cpu")
    for name in fw.field.FIELD_ARRAYS:
        assert field.numpy(name).tobytes() == ref.numpy(name).tobytes(), name
    # the CLI's own save of a loaded field gives the same bytes again
    again = work / "again.froxel"
    save_field(again, field)
    assert again.read_bytes() == field_file.read_bytes()
    head = (work / "tiny.ply").read_bytes()[:400].decode("ascii", "replace")
    assert head.startswith("ply\nformat binary_little_endian 1.0") and "element vertex" in head


def test_froxelize_json_and_other_folder_formats(work, lightfield_file):
    exr = work / "exr_views"
    run("scene", "-o", exr, "--format", "exr", *SCENE_ARGS, "-q")
    data = run_json("froxelize", exr, "-o", work / "from_exr.froxel", "--device", "cpu")
    ref = load_field(work / "from_exr.froxel", device="cpu")
    assert data["field"]["froxels"] == ref.num_froxels and data["field"]["rays"] == ROWS * COLS * W * H
    hci = work / "hci"
    run("scene", "-o", hci, "--format", "hci", *SCENE_ARGS, "-q")
    assert (hci / "parameters.cfg").is_file()
    data = run_json("froxelize", hci, "-o", work / "from_hci.froxel", "--lateral-scale", 2, "--device", "cpu")
    assert data["field"]["grid"]["lateral_scale"] == 2.0
    data = run_json("info", work / "from_exr.froxel")
    assert data["kind"] == "froxel field"
    data = run_json("info", lightfield_file)
    assert data["kind"] == "light field" and data["lightfield"]["cameras"] == {"rows": ROWS, "cols": COLS}


def _write_foreign_exr(path: Path, color: np.ndarray, depth: np.ndarray) -> None:
    """A Blender/NeRF-style view: R, G, B (linear 0-1, half) and Z (float32 metres, 1e10 background)."""
    z = np.where(np.isfinite(depth), depth, np.float32(1e10)).astype(np.float32)
    channels = {c: np.ascontiguousarray(color[..., i].astype(np.float16)) for i, c in enumerate("RGB")}
    channels["Z"] = np.ascontiguousarray(z)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels).write(str(path))


def test_froxelize_foreign_exr_views_with_cameras_json(work, lightfield_file):
    """Depth maps produced elsewhere (e.g. a NeRF): plain EXRs plus a short cameras.json."""
    lf = load_lightfield(lightfield_file)
    folder = work / "nerf"
    folder.mkdir()
    for k in range(lf.num_cameras):
        _write_foreign_exr(folder / f"view_{k}.exr", lf.color_float(0, k), lf.depth[0, k])
    cams = {"rows": ROWS, "cols": COLS, "width": W, "height": H, "spacing": 0.07, "hfov_deg": 60.0}
    (work / "nerf_cameras.json").write_text(json.dumps(cams))
    data = run_json("froxelize", "--exr-folder", folder, "--cameras", work / "nerf_cameras.json",
                    "-o", work / "nerf.froxel", "--device", "cpu")
    field = load_field(work / "nerf.froxel", device="cpu")
    ref = fw.froxelize(lf, device="cpu")
    assert field.ray_color.dtype == wp.float32  # colour as stored (linear float)
    assert data["field"]["rays"] == lf.num_rays
    np.testing.assert_array_equal(field.numpy("keys"), ref.numpy("keys"))  # same geometry, same froxels
    np.testing.assert_array_equal(field.numpy("counts"), ref.numpy("counts"))
    # the full camera description written by `scene --cameras-out` works too
    run("froxelize", "--exr-folder", folder, "--cameras", work / "cameras.json", "-o", work / "nerf2.froxel", "-q")
    # a video: one subfolder of views per frame
    for t in range(2):
        (work / "nerf_video" / f"frame{t}").mkdir(parents=True)
        for k in range(lf.num_cameras):
            shutil.copy(folder / f"view_{k}.exr", work / "nerf_video" / f"frame{t}" / f"view_{k}.exr")
    data = run_json("froxelize", "--exr-folder", work / "nerf_video", "--cameras", work / "nerf_cameras.json",
                    "--frame-rate", 24, "-o", work / "nerf_video.froxel")
    assert data["lightfield"]["frames"] == 2 and data["field"]["rays"] == 2 * lf.num_rays
    # a folder of plain EXRs without --cameras is bad input with a hint
    _, _, err = run("froxelize", folder, expect=2)
    assert "--exr-folder" in err and "--cameras" in err


# -- stats, reduce, render ------------------------------------------------------------------------------
def test_stats_writes_figures_and_json(work, field_file):
    out_dir = work / "stats"
    data = run_json("stats", field_file, "--out-dir", out_dir, "-o", work / "classified.froxel", "--device", "cpu")
    stats = json.loads((out_dir / "stats.json").read_text())
    assert stats["classification"]["counts"] == data["classification"]["counts"]
    assert sum(stats["classification"]["counts"].values()) == stats["field"]["froxels"]
    assert stats["fristogram"]["num_cameras"] == ROWS * COLS
    assert any("unreachable" in w for w in stats["classification"]["warnings"])  # tau_z = 4 with 4 cameras
    for name in ("fristogram", "fristogram_rays", "class_distribution", "ray_charts"):
        assert_png(out_dir / f"{name}.png")
    assert load_field(work / "classified.froxel", device="cpu").classes is not None
    data = run_json("stats", field_file, "--out-dir", work / "stats_aware", "--method", "aware", "--no-figures",
                    "--noise-sigma", "1.5")
    assert data["classification"]["method"] == "aware" and data["classification"]["noise_sigma"] == 1.5
    assert not list((work / "stats_aware").glob("*.png"))


@pytest.mark.parametrize("mode", ["mean-all", "median-all", "median-lambertian", "adaptive"])
def test_reduce_each_mode(work, field_file, mode):
    out = work / f"tiny.{mode}.froxel"
    data = run_json("reduce", field_file, "--mode", mode, "-o", out, "--device", "cpu")
    reduced = load_field(out, device="cpu")
    full = load_field(field_file, device="cpu")
    assert reduced.reduction == mode and reduced.num_froxels == full.num_froxels
    assert data["reduction"]["rays_after"] == reduced.num_rays <= full.num_rays
    if mode.endswith("-all"):
        assert reduced.num_rays == full.num_froxels
    # a reduced field cannot be reduced again: bad input
    _, _, err = run("reduce", out, "--mode", "adaptive", "-o", work / "twice.froxel", expect=2)
    assert "already reduced" in err


def test_render_original_novel_and_exr(work, field_file):
    png = work / "view.png"
    data = run_json("render", field_file, "--view", 3, "-o", png, "--device", "cpu")
    assert_png(png, (W, H))
    assert data["images"][0]["camera"] == 3 and data["images"][0]["coverage"] > 0.99
    # the full field renders its own view back exactly (8-bit)
    lf = load_lightfield(work / "tiny.lightfield")
    np.testing.assert_array_equal(np.asarray(Image.open(png).convert("RGB")), lf.color[0, 3])

    folder = work / "all_views"
    reduced = work / "render_test.adaptive.froxel"
    run("reduce", field_file, "--mode", "adaptive", "-o", reduced, "-q")
    data = run_json("render", reduced, "--view", "all", "-o", folder)
    assert len(data["images"]) == ROWS * COLS
    for k in range(ROWS * COLS):
        assert_png(folder / f"view_{k:03d}.png", (W, H))
    assert json.loads((folder / "renders.json").read_text())["images"][0]["png"].endswith("view_000.png")

    # a look-at along +z is the axis-aligned pose: the same image as no rotation at all
    run("render", field_file, "--position", "0.01,0,0", "-o", work / "axis.png", "-q")
    run("render", field_file, "--position", "0.01,0,0", "--look-at", "0.01,0,3", "-o", work / "look.png", "-q")
    np.testing.assert_array_equal(np.asarray(Image.open(work / "axis.png")), np.asarray(Image.open(work / "look.png")))

    novel = work / "novel.png"
    run("render", field_file, "--position", "0.01,-0.02,0.3", "--look-at", "0,0,4", "--size", "64x40",
        "--hfov", 70, "--exr", "--fill-holes", "-o", novel, "-q")
    assert_png(novel, (64, 40))
    with OpenEXR.File(str(work / "novel.exr"), separate_channels=True) as f:
        channels = f.channels()
        assert {"R", "G", "B", "Z", "A"} <= set(channels)
        z = np.array(channels["Z"].pixels)
        assert z.shape == (40, 64) and np.isfinite(z).any()


def test_render_mode_points(work, field_file):
    """``--mode points``: the library's points render of the view, and of a novel pose (8-bit PNG)."""
    from froxwarp.color import to_uint8

    field = load_field(field_file, device="cpu")
    png = work / "points.png"
    data = run_json("render", field_file, "--view", 3, "--mode", "points", "-o", png, "--device", "cpu")
    assert data["images"][0]["coverage"] > 0.9
    want = fw.render(field, field.cameras[3], mode="points")
    np.testing.assert_array_equal(np.asarray(Image.open(png).convert("RGB")), to_uint8(want.color))
    lf = load_lightfield(work / "tiny.lightfield")
    assert not np.array_equal(np.asarray(Image.open(png).convert("RGB")), lf.color[0, 3])  # no own rays: a preview
    run("render", field_file, "--position", "0.01,-0.02,0.3", "--look-at", "0,0,4", "--mode", "points",
        "-o", work / "points_novel.png", "-q")
    assert_png(work / "points_novel.png", (W, H))
    run("render", field_file, "--mode", "point", "-o", work / "never.png", expect=2)


def test_render_time_sequence_of_a_video(work, video_file):
    field = work / "video.froxel"
    _, _, err = run("froxelize", video_file, "-o", field)  # a redirected log gets the stage lines, no bars
    assert "froxelizing" in err and "2 frame(s)" in err and "\r" not in err and "frame/s" not in err
    tty = _Terminal()  # on a terminal: a progress bar per frame
    assert cli.main(["froxelize", str(video_file), "-o", str(field), "--overwrite"], stdout=io.StringIO(),
                    stderr=tty) == 0
    assert "froxelize" in tty.getvalue() and "\r" in tty.getvalue()
    f = load_field(field, device="cpu")
    assert f.num_frames == 2 and f.grid.time_subdivisions == COLS
    folder = work / "video_frames"
    data = run_json("render", field, "--times", "0:1.5:0.5", "-o", folder)
    assert [im["time"] for im in data["images"]] == [0.0, 0.5, 1.0, 1.5]
    for i in range(4):
        assert_png(folder / f"view_000_t{i:05d}.png", (W, H))
    data = run_json("render", field, "--position", "0,0,0", "--time", 1.25, "-o", work / "video_novel.png")
    assert data["kind"] == "novel" and data["images"][0]["time"] == 1.25


# -- eval, bench ------------------------------------------------------------------------------------------
def test_eval_round_trip_and_leave_one_out(lightfield_file, field_file):
    data = run_json("eval", lightfield_file, "--field", field_file, "--device", "cpu", "--per-view")
    rt = data["round_trip"]
    assert set(rt) == {"full", "mean-all", "median-all", "median-lambertian", "adaptive"}
    assert rt["full"]["ssim_mean"] > 0.999 and rt["full"]["kept_fraction"] == 1.0
    assert len(rt["full"]["per_view"]) == ROWS * COLS
    for m in ("mean-all", "median-all", "median-lambertian", "adaptive"):
        assert 0.0 < rt[m]["ssim_mean"] <= 1.0 and rt[m]["rays"] <= rt["full"]["rays"]
    loo = data["leave_one_out"]
    assert {"froxels (full)", "froxels (adaptive)", "DIBR (4 views)"} <= set(loo["methods"])
    for m in loo["methods"].values():
        assert 0.0 < m["ssim"] <= 1.0 and m["psnr"] > 5.0
    data = run_json("eval", lightfield_file, "--modes", "adaptive", "--views", "0,3", "--holdout", "none")
    assert set(data["round_trip"]) == {"full", "adaptive"} and "leave_one_out" not in data
    assert data["round_trip"]["adaptive"]["views"] == 2


def test_bench_quick_timing(lightfield_file):
    data = run_json("bench", lightfield_file, "--repeats", 1, "--device", "cpu")
    for stage in ("froxelize", "classify", "reduce adaptive", "render full", "render adaptive", "dibr 4 views"):
        assert data["seconds"][stage] > 0.0
    assert data["rays_per_second_froxelize"] > 0
    _, _, err = run("bench", "--suite", "no_such_suite", expect=2)
    assert "not importable" in err


def _without_checkout_on_path(monkeypatch) -> None:
    """sys.path as the ``froxwarp`` console script has it: no repository root, no current folder, no
    ``benchmarks`` imported yet."""
    root = Path(__file__).resolve().parent.parent
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", ".") and Path(p).resolve() != root])
    for name in [m for m in sys.modules if m == "benchmarks" or m.startswith("benchmarks.")]:
        monkeypatch.delitem(sys.modules, name)


def test_bench_suite_found_next_to_the_package(monkeypatch):
    """``froxwarp bench --suite`` finds the checkout's benchmarks/ without the repository root on sys.path."""
    _without_checkout_on_path(monkeypatch)
    data = run_json("bench", "--suite", "transform", "--device", "cpu", "--suite-args", "--one 2x2x16x10 --repeats 1")
    assert data["suite"] == "transform_bench" and data["exit_code"] == 0


def test_bench_suite_without_the_repository_is_one_line_exit_2(monkeypatch):
    import froxwarp.bench

    _without_checkout_on_path(monkeypatch)
    monkeypatch.setattr(froxwarp.bench, "repository_benchmarks", lambda: None)
    _, _, err = run("bench", "--suite", "transform", expect=2)
    assert len(err.strip().splitlines()) == 1 and "not importable" in err and "benchmarks/" in err


def test_ply_subcommand(work, field_file):
    data = run_json("ply", field_file, "-o", work / "classes.ply", "--classify", "--ascii")
    text = (work / "classes.ply").read_text()
    assert text.startswith("ply\nformat ascii 1.0") and "property uchar class" in text
    assert data["vertices"] == int(text.split("element vertex ")[1].split()[0])


# -- exit codes ----------------------------------------------------------------------------------------------
def test_missing_and_bad_input_exit_2(work, field_file, lightfield_file):
    _, _, err = run("froxelize", work / "missing.lightfield", expect=2)
    assert "missing.lightfield" in err and "error" in err
    data = run_json("render", work / "missing.froxel", expect=2)
    assert data["exit_code"] == 2 and data["kind"] == "input"
    run("render", field_file, "--view", 99, expect=2)
    run("render", field_file, "--position", "1,2", expect=2)  # argparse: not three numbers
    run("reduce", field_file, "--mode", "everything", expect=2)
    data = run_json("reduce", field_file, "--mode", "everything", expect=2)  # usage errors in JSON too
    assert data["kind"] == "usage" and "everything" in data["error"]
    run("no-such-command", expect=2)
    run("stats", field_file, "--std-threshold", "-1", expect=2)
    _, _, err = run("eval", lightfield_file, "--field", lightfield_file, expect=2)
    assert "LightField" in err
    bad_cams = work / "bad_cameras.json"
    bad_cams.write_text(json.dumps({"rows": 2, "cols": 2, "width": W, "height": H, "fov": 60}))
    _, _, err = run("froxelize", "--exr-folder", work, "--cameras", bad_cams, expect=2)
    assert "unknown key" in err


def _corrupt_variants(good: bytes, tmp: Path) -> dict[str, Path]:
    out = {}
    (tmp / "garbage.froxel").write_bytes(b"not a froxel file at all")
    out["garbage"] = tmp / "garbage.froxel"
    (tmp / "truncated.froxel").write_bytes(good[: len(good) // 2])
    out["truncated"] = tmp / "truncated.froxel"
    # flip bytes inside the ray colours: the ZIP CRC catches it
    with zipfile.ZipFile(io.BytesIO(good)) as zf:
        info = zf.getinfo("ray_color.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200
    flipped = bytearray(good)
    flipped[start : start + 8] = bytes(b ^ 0xFF for b in flipped[start : start + 8])
    (tmp / "flipped.froxel").write_bytes(bytes(flipped))
    out["flipped"] = tmp / "flipped.froxel"
    return out


def test_corrupted_froxel_files_exit_2(work, field_file):
    variants = _corrupt_variants(field_file.read_bytes(), work)
    for name, path in variants.items():
        for command in (["render", path], ["reduce", path], ["stats", path, "--no-figures"], ["info", path]):
            data = run_json(*command, expect=2)
            assert data["kind"] == "input" and str(path.name) in data["error"], (name, command, data)


def test_device_unavailable_exit_3(field_file):
    if wp.get_cuda_device_count() > 0:
        run("render", field_file, "--device", "cuda:99", "-o", os.devnull + ".png", expect=3)
    else:
        data = run_json("render", field_file, "--device", "cuda", expect=3)
        assert data["kind"] == "device" and "--device cpu" in data["error"]
    run("render", field_file, "--device", "tpu", expect=2)


def test_internal_error_exit_1_with_hint(monkeypatch, field_file):
    import froxwarp.rendering

    def broken(*args, **kwargs):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(froxwarp.rendering.Renderer, "render", broken)
    _, _, err = run("render", field_file, "-o", Path(tempfile.gettempdir()) / "never.png", expect=1)
    assert "internal error" in err and "simulated bug" in err and "--debug" in err
    _, _, err = run("render", field_file, "--debug", "-o", Path(tempfile.gettempdir()) / "never.png", expect=1)
    assert "Traceback" in err
    data = run_json("render", field_file, expect=1)
    assert data["kind"] == "internal"


def test_rendering_unavailable_exit_3_and_interrupt_130(monkeypatch, work):
    import froxwarp.scenes

    def no_egl(**kwargs):
        raise RuntimeError("Failed to initialize EGL display")

    monkeypatch.setattr(froxwarp.scenes, "render_classroom", no_egl)
    data = run_json("scene", "-o", work / "never.lightfield", *SCENE_ARGS, expect=3)
    assert data["kind"] == "device" and "libegl1" in data["error"]

    def interrupted(**kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(froxwarp.scenes, "render_classroom", interrupted)
    code, _, err = run("scene", "-o", work / "never.lightfield", *SCENE_ARGS, expect=130)
    assert "interrupted" in err and not (work / "never.lightfield").exists()


# -- the demo report ---------------------------------------------------------------------------------------
class _Images(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs: list[str] = []
        self.links: list[str] = []
        self.scripts = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.srcs.append(a.get("src", ""))
        elif tag == "a" and a.get("href") and not a["href"].startswith("#"):
            self.links.append(a["href"])
        elif tag == "script":
            self.scripts += 1


@pytest.fixture(scope="module")
def demo_dir(work) -> Path:
    out = work / "demo"
    data = run_json("demo", "-o", out, *SCENE_ARGS, "--device", "cpu", "--save-data")
    assert Path(data["index"]) == out / "index.html"
    return out


def test_demo_with_the_aware_method(work):
    """The demo scores all four methods; with --method aware the aware options go to aware alone."""
    data = run_json("demo", "-o", work / "demo_aware", *SCENE_ARGS, "--device", "cpu", "--method", "aware",
                    "--noise-sigma", "1.5")
    report = json.loads((work / "demo_aware" / "report.json").read_text())
    assert Path(data["index"]).is_file()
    assert set(report["material_confusion"]) == {"paper", "robust", "aware", "model"}
    assert sum(report["material_confusion"]["model"]["degree_counts"].values()) == report["field"]["froxels"]
    assert report["classification"]["method"] == "aware" and report["classification"]["noise_sigma"] == 1.5


def test_demo_folder_contents(demo_dir):
    report = json.loads((demo_dir / "report.json").read_text())
    assert set(report["round_trip"]) == {"full", "mean-all", "median-all", "median-lambertian", "adaptive"}
    for name, r in report["round_trip"].items():
        assert 0.0 < r["ssim_mean"] <= 1.0 and r["rays"] > 0, name
    assert report["round_trip"]["full"]["ssim_mean"] > 0.999
    assert "DIBR (4 views)" in report["leave_one_out"]["methods"]
    assert report["novel_views"]["poses"]["array centre"]["methods"]["froxels (full)"]["ssim"] > 0.3
    assert report["timings"]["froxelize"] > 0 and report["environment"]["warp"] == wp.__version__
    for sub in ("figures", "inputs", "renders", "novel", "data"):
        assert (demo_dir / sub).is_dir()
    for name in ("fristogram", "class_distribution", "ray_charts", "reduction", "material_classes"):
        assert_png(demo_dir / "figures" / f"{name}.png")
    assert len(list((demo_dir / "inputs").glob("cam_*.png"))) == ROWS * COLS
    assert load_field(demo_dir / "data" / "classroom.froxel", device="cpu").num_froxels == report["field"]["froxels"]
    assert (demo_dir / "data" / "classroom.ply").read_bytes().startswith(b"ply\n")

    page = (demo_dir / "index.html").read_text(encoding="utf-8")
    parser = _Images()
    parser.feed(page)
    assert parser.scripts == 0  # a static, JS-free page
    assert len(parser.srcs) >= ROWS * COLS + 20
    for src in parser.srcs:
        assert not src.startswith(("/", "http:", "https:", "file:")), src  # relative, self-contained
        assert_png(demo_dir / src)
    for href in parser.links:
        assert (demo_dir / href).is_file(), href
    for section in ("Scene and input views", "Fristogram", "Class distribution", "Froxel ray charts",
                    "Reduction and round trip", "Novel views", "Environment and timings"):
        assert section in page
    for mode in ("mean-all", "median-all", "median-lambertian", "adaptive"):
        assert mode in page


_CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
_CHECK_SCRIPT = """<script>
window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  const broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute("src"));
  const out = document.createElement("pre"); out.id = "froxwarp-image-check";
  out.textContent = JSON.stringify({total: imgs.length, broken: broken,
                                    width: document.documentElement.scrollWidth});
  document.body.appendChild(out);
});
</script>"""


@pytest.mark.skipif(_CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
def test_report_opens_in_headless_chromium(demo_dir, tmp_path):
    """Chromium loads index.html and every image decodes (checked by a probe copy with a script: the
    report itself has none), and the page does not overflow a 1280 px window sideways."""
    page = (demo_dir / "index.html").read_text(encoding="utf-8")
    probe = demo_dir / "_chromium_probe.html"
    probe.write_text(page.replace("</body>", _CHECK_SCRIPT + "</body>"), encoding="utf-8")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2400"]
    try:
        proc = subprocess.run([_CHROMIUM, *flags, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()],
                              capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert "Reduction and round trip" in dom
    marker = dom.split('id="froxwarp-image-check">', 1)[1].split("</pre>", 1)[0]
    result = json.loads(html.unescape(marker))
    parser = _Images()
    parser.feed(page)
    assert result["total"] == len(parser.srcs) and result["broken"] == [], result
    assert result["width"] <= 1280, f"page overflows sideways: {result['width']} px"
    shot = tmp_path / "shot.png"
    proc = subprocess.run([_CHROMIUM, *flags, f"--screenshot={shot}", (demo_dir / "index.html").as_uri()],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and shot.is_file()
    assert_png(shot, (1280, 2400))


def test_demo_rejects_bad_options(work):
    run("demo", "-o", work / "bad_demo", *SCENE_ARGS, "--view", 17, expect=2)
    (work / "a_file").write_text("x")
    run("demo", "-o", work / "a_file", *SCENE_ARGS, expect=2)
    (work / "not_a_report").mkdir()
    (work / "not_a_report" / "keep.txt").write_text("mine")
    _, _, err = run("demo", "-o", work / "not_a_report", *SCENE_ARGS, expect=2)  # left alone
    assert "holds no froxwarp report" in err and (work / "not_a_report" / "keep.txt").is_file()


def test_json_summaries_are_strict_json():
    assert cli.dump_json({"a": float("inf"), "b": np.float32(np.nan), "c": np.arange(2), "d": Path("x")}) == \
        '{"a": null, "b": null, "c": [0, 1], "d": "x"}'
