"""The command line never loses a user's file, and says in one line what to change (issue 16).

Each test drives :func:`froxwarp.cli.main` in-process on real files in ``tmp_path`` (a 2×2 light field of a
textured plane, made with numpy, 16×12 px: no scene rendering), and checks the exit code, that the error is
one line naming the option and what to do, and that the inputs are byte-for-byte untouched.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import froxwarp as fw
from froxwarp import cli
from froxwarp.io.store import save_field, save_lightfield

W, H = 16, 12


def run(*argv, expect: int | None = 0):
    """``froxwarp argv`` in-process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    code = cli.main([str(a) for a in argv], stdout=out, stderr=err)
    if expect is not None:
        assert code == expect, f"exit {code} != {expect}\nstdout:\n{out.getvalue()}\nstderr:\n{err.getvalue()}"
    return code, out.getvalue(), err.getvalue()


def error_line(*argv, expect: int = 2) -> str:
    """The one error line of a failing run (``-q``: no log lines around it)."""
    _, out, err = run(*argv, "-q", "--device", "cpu", expect=expect)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "internal error" not in err and "this is a bug" not in err, err
    return lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def plane_lightfield() -> fw.LightField:
    cams = fw.CameraArray(2, 2, spacing=0.05, width=W, height=H, fx=14.0)
    v, u = np.mgrid[0:H, 0:W]
    color = np.stack([np.stack([(u * 13 + k * 3) % 256, (v * 17) % 256, np.full_like(u, 90)], axis=-1)
                      for k in range(4)]).astype(np.uint8)[None]
    return fw.LightField(cams, color, np.full((1, 4, H, W), 2.0, np.float32))


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    """keep.lightfield and keep.froxel in a fresh folder (the working directory of the test)."""
    lf = plane_lightfield()
    paths = {"lightfield": tmp_path / "keep.lightfield", "field": tmp_path / "keep.froxel"}
    save_lightfield(paths["lightfield"], lf)
    save_field(paths["field"], fw.froxelize(lf, device="cpu"))
    return paths


# -- outputs -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", [
    ["reduce", "{field}", "-o", "{field}", "--mode", "mean-all"],
    ["froxelize", "{lightfield}", "-o", "{lightfield}"],
    ["ply", "{field}", "-o", "{field}"],
    ["stats", "{field}", "-o", "{field}", "--no-figures"],
])
def test_an_input_is_never_written_over(files, command):
    argv = [a.format(**files) for a in command]
    before = {k: digest(p) for k, p in files.items()}
    line = error_line(*argv)
    assert "is the input" in line and "choose another output name" in line
    assert {k: digest(p) for k, p in files.items()} == before


def test_an_input_reached_by_another_spelling_or_a_link_is_refused(files, tmp_path):
    other = tmp_path / "sub"
    other.mkdir()
    spelled = other / ".." / "keep.froxel"
    assert "is the input" in error_line("reduce", files["field"], "-o", spelled)
    (tmp_path / "link.froxel").symlink_to(files["field"])
    assert "is the input" in error_line("reduce", files["field"], "-o", tmp_path / "link.froxel")
    os.link(files["field"], tmp_path / "hard.froxel")
    assert "is the input" in error_line("reduce", tmp_path / "hard.froxel", "-o", files["field"])
    # two outputs of one run may not coincide either
    line = error_line("froxelize", files["lightfield"], "-o", tmp_path / "a.froxel", "--ply", tmp_path / "a.froxel")
    assert line.endswith(f"--ply {tmp_path / 'a.froxel'}: is also the output of -o; give each output its own name")


def test_an_existing_output_needs_overwrite(files, tmp_path):
    out = tmp_path / "out.froxel"
    out.write_bytes(b"precious")
    line = error_line("froxelize", files["lightfield"], "-o", out)
    assert line.endswith(f"-o {out}: exists; pass --overwrite to replace it")
    assert out.read_bytes() == b"precious"
    run("froxelize", files["lightfield"], "-o", out, "--overwrite", "-q")
    assert fw.io.store.load_field(out).num_rays == 4 * W * H
    # the default output (next to the input) is an output too
    line = error_line("froxelize", files["lightfield"])
    assert "the default -o" in line and "keep.froxel: exists" in line
    line = error_line("reduce", files["field"], "--mode", "mean-all", "--ply", tmp_path / "out.froxel")
    assert "--ply" in line and "suffix '.froxel'" in line


def test_an_exr_folder_refuses_with_the_option_name(tmp_path):
    folder = tmp_path / "views"
    folder.mkdir()
    (folder / "frame0000_cam000.exr").write_bytes(b"someone's view")
    line = error_line("scene", "-o", folder, "--rows", 2, "--cols", 2, "--width", W, "--height", H)
    assert "--overwrite" in line and "overwrite=True" not in line and "frame0000_cam000.exr" in line
    assert (folder / "frame0000_cam000.exr").read_bytes() == b"someone's view"
    existing = tmp_path / "old.lightfield"
    existing.write_bytes(b"old")
    assert "pass --overwrite" in error_line("scene", "-o", existing, "--width", W, "--height", H)


def test_several_views_into_a_png_name_is_an_error_not_a_folder(files, tmp_path):
    line = error_line("render", files["field"], "--view", "all", "-o", tmp_path / "single.png")
    assert "--view all" in line and "folder" in line and "without a suffix" in line
    assert not (tmp_path / "single.png").exists()
    (tmp_path / "single.png").write_bytes(b"x")
    assert "is a file" in error_line("render", files["field"], "--view", "0,1", "-o", tmp_path / "single.png")


def test_a_folder_of_renders_is_replaced_only_with_overwrite(files, tmp_path):
    folder = tmp_path / "renders"
    run("render", files["field"], "--view", "all", "-o", folder, "-q")
    assert sorted(p.name for p in folder.iterdir()) == ["renders.json"] + [f"view_{k:03d}.png" for k in range(4)]
    line = error_line("render", files["field"], "--view", "1,2", "-o", folder)
    assert "already holds view_001.png and 2 more" in line and "--overwrite" in line
    run("render", files["field"], "--view", "1,2", "-o", folder, "--overwrite", "-q")
    single = tmp_path / "one.png"
    run("render", files["field"], "--view", 0, "-o", single, "-q")
    assert "exists" in error_line("render", files["field"], "--view", 0, "-o", single)
    assert "(with --exr)" not in error_line("render", files["field"], "--view", 0, "-o", single, "--exr")


def test_a_misspelt_suffix_names_the_accepted_ones(files, tmp_path):
    line = error_line("froxelize", files["lightfield"], "-o", tmp_path / "foo.lf")
    assert "'.lf'" in line and ".froxel" in line
    line = error_line("scene", "-o", tmp_path / "foo.lf")
    assert "'.lf'" in line and ".lightfield" in line and "folder" in line
    assert "'.png'" in error_line("ply", files["field"], "-o", tmp_path / "cloud.png")
    assert ".json" in error_line("scene", "-o", tmp_path / "a.lightfield", "--cameras-out", tmp_path / "cams.txt")
    assert not (tmp_path / "foo.lf").exists() and not (tmp_path / "a.lightfield").exists()


def test_a_missing_parent_folder_is_named(files, tmp_path):
    for argv in (["froxelize", files["lightfield"], "-o", tmp_path / "nodir" / "x.froxel"],
                 ["render", files["field"], "-o", tmp_path / "nodir" / "x.png"],
                 ["render", files["field"], "--view", "all", "-o", tmp_path / "nodir" / "renders"],
                 ["scene", "-o", tmp_path / "nodir" / "x.lightfield"]):
        line = error_line(*argv)
        assert f"the folder {tmp_path / 'nodir'} does not exist" in line, argv
    assert not (tmp_path / "nodir").exists()


def test_stats_and_demo_folders_are_replaced_only_with_overwrite(files, tmp_path):
    out = tmp_path / "stats"
    run("stats", files["field"], "--out-dir", out, "--no-figures", "-q")
    assert "stats.json" in error_line("stats", files["field"], "--out-dir", out, "--no-figures")
    run("stats", files["field"], "--out-dir", out, "--no-figures", "--overwrite", "-q")
    report = tmp_path / "demo"
    report.mkdir()
    (report / "report.json").write_text("{}")
    line = error_line("demo", "-o", report)
    assert "report.json" in line and "--overwrite" in line


# -- values checked before the work ------------------------------------------------------------------
def test_demo_options_fail_before_anything_is_written(tmp_path):
    start = time.perf_counter()
    line = error_line("demo", "-o", tmp_path / "d", "--width", 1, "--height", 1)
    assert "--width 1 --height 1" in line and "at least 7 px" in line
    assert "--view 9" in error_line("demo", "-o", tmp_path / "d", "--rows", 2, "--cols", 2, "--view", 9)
    assert time.perf_counter() - start < 2.0  # nothing rendered
    assert not (tmp_path / "d").exists()


def test_eval_checks_holdout_and_frame_before_the_work(files):
    _, _, err = run("eval", files["lightfield"], "--holdout", 99, "--device", "cpu", expect=2)
    assert "--holdout 99: the cameras are 0..3" in err
    assert "froxelizing" not in err and "round trip" not in err  # failed before any work
    line = error_line("eval", files["lightfield"], "--frame", 5)
    assert line.endswith("--frame 5: " + f"{files['lightfield']} is a still light field (--frame 0 only)")
    assert "--views" in error_line("eval", files["lightfield"], "--views", "0,7")


def test_render_time_of_a_still_field_is_an_error(files):
    line = error_line("render", files["field"], "--time", 3)
    assert "--time 3" in line and "still light field" in line
    assert "--times" in error_line("render", files["field"], "--times", "0:2")
    assert "--frame 2" in error_line("render", files["field"], "--frame", 2)


# -- resources and environment ---------------------------------------------------------------------------
def test_sizes_the_memory_cannot_hold_are_one_line_before_the_work(files, tmp_path):
    line = error_line("scene", "--width", 100000, "--height", 100000, "-o", tmp_path / "big.lightfield")
    assert "GiB" in line and "--width/--height" in line
    line = error_line("render", files["field"], "--position", "0,0,0", "--size", "100000x100000",
                      "-o", tmp_path / "big.png")
    assert "100000x100000" in line and "GiB" in line and "--size" in line
    data = json.loads(run("render", files["field"], "--position", "0,0,0", "--size", "100000x100000", "--json",
                          "-o", tmp_path / "big.png", expect=2)[1])
    assert data["kind"] == "resource"


@pytest.mark.parametrize("error", [MemoryError("Unable to allocate 447. GiB for an array"),
                                   RuntimeError("Failed to allocate 80000000000 bytes on device 'cpu'")])
def test_a_failed_allocation_is_a_resource_error(files, tmp_path, monkeypatch, error):
    import froxwarp.rendering

    def allocate(*args, **kwargs):
        raise error

    monkeypatch.setattr(froxwarp.rendering.Renderer, "render", allocate)
    line = error_line("render", files["field"], "-o", tmp_path / "x.png")
    assert "out of memory" in line and "make the job smaller" in line


def test_no_offscreen_opengl_is_exit_3(tmp_path, monkeypatch):
    """What PYOPENGL_PLATFORM=osmesa without libOSMesa raises (measured: ``froxwarp scene`` exits 3 there)."""
    from OpenGL.error import NullFunctionError

    import froxwarp.scenes

    def no_osmesa(**kwargs):
        raise NullFunctionError("Attempt to call an undefined function OSMesaCreateContextAttribs, check for "
                                "bool(OSMesaCreateContextAttribs) before calling")

    monkeypatch.setattr(froxwarp.scenes, "render_classroom", no_osmesa)
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    line = error_line("scene", "-o", tmp_path / "x.lightfield", expect=3)
    assert "PYOPENGL_PLATFORM=osmesa" in line and "libegl1" in line and "NullFunctionError" in line


def test_views_above_the_opengl_size_limit_are_bad_input(tmp_path):
    pytest.importorskip("froxwarp.scenes")
    line = error_line("scene", "--rows", 1, "--cols", 2, "--width", 40000, "--height", 8, "--no-cache",
                      "-o", tmp_path / "wide.lightfield")
    assert "40000x8" in line and "limit" in line
    assert not (tmp_path / "wide.lightfield").exists()


# -- quiet --------------------------------------------------------------------------------------------------
def test_a_run_prints_only_its_own_lines(files, tmp_path):
    """A fresh process: Warp's banner, its CUDA-driver warning and "Module ... loaded" lines reach neither
    stdout nor stderr; stdout holds the command's summary only."""
    out = tmp_path / "q.froxel"
    proc = subprocess.run([sys.executable, "-m", "froxwarp.cli", "froxelize", str(files["lightfield"]), "-o", str(out),
                           "--device", "cpu"], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(Path(fw.__file__).parents[1])})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == [f"wrote {out}", f"  {fw.io.store.load_field(out).num_froxels:,} froxels, "
                                        f"{4 * W * H:,} rays of {4 * W * H:,} (0 invalid), 0.0 MiB"]
    assert "Warp" not in proc.stderr and "Module" not in proc.stderr, proc.stderr
    assert "froxelizing" in proc.stderr  # the stage lines are there


def test_the_api_prints_nothing_on_stdout(files):
    """A fresh process using the Python API (import, load, froxelize, classify, render): nothing on stdout —
    not Warp's banner nor its "Module ... loaded" lines (froxwarp raises Warp's default INFO level on import);
    a level other than INFO that the user set before importing froxwarp is kept."""
    script = ("import froxwarp as fw, sys; lf = fw.io.store.load_lightfield(sys.argv[1]); f = fw.froxelize(lf); "
              "fw.classify(f); fw.Renderer(f).render(lf.cameras[0]).color")
    env = {**os.environ, "PYTHONPATH": str(Path(fw.__file__).parents[1])}
    proc = subprocess.run([sys.executable, "-c", script, str(files["lightfield"])], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""
    verbose = subprocess.run([sys.executable, "-c", "import warp; warp.config.log_level = 10; " + script,
                              str(files["lightfield"])], capture_output=True, text=True, timeout=120, env=env)
    assert verbose.returncode == 0, verbose.stderr
    assert "Module froxwarp.kernels" in verbose.stdout  # the user's own choice stands
