"""``froxwarp ply --format 3dgs``: the 3D Gaussian splatting export from the shell, read back with ``plyfile``
(the reader of the original 3DGS code) and compared with :func:`froxwarp.gaussians.read_3dgs_ply` and with the
library's own export, for every ``--sh-degree`` choice; its errors, outputs and ``--json`` summary."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from test_froxelize import random_lightfield

import froxwarp as fw
from froxwarp import cli
from froxwarp.gaussians import froxels_to_gaussians, read_3dgs_ply
from froxwarp.io.store import load_field, save_field, save_lightfield

plyfile = pytest.importorskip("plyfile")


def run(*argv, expect: int = 0) -> tuple[str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = cli.main([str(a) for a in argv], stdout=out, stderr=err)
    assert code == expect, f"exit {code} != {expect}\nstdout:\n{out.getvalue()}\nstderr:\n{err.getvalue()}"
    return out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A 4×4 light field (enough cameras for SH degree 3) as .lightfield and as a .froxel field, unclassified."""
    folder = tmp_path_factory.mktemp("gs")
    lf = random_lightfield(26, rows=4, cols=4, width=23, height=17)
    paths = {"lightfield": folder / "lf.lightfield", "field": folder / "f.froxel", "folder": folder}
    save_lightfield(paths["lightfield"], lf)
    save_field(paths["field"], fw.froxelize(lf, device="cpu"))
    return paths


def expected_properties(degree: int) -> list[str]:
    rest = 3 * ((degree + 1) ** 2 - 1)
    return (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"] + [f"f_rest_{i}" for i in range(rest)]
            + ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])


@pytest.mark.parametrize("choice", ["auto", "0", "1", "2", "3"])
def test_3dgs_export_reads_back_with_plyfile(inputs, choice):
    out = inputs["folder"] / f"scene_{choice}.ply"
    stdout, _ = run("ply", inputs["field"], "-o", out, "--format", "3dgs", "--sh-degree", choice, "--device", "cpu",
                    "-q")
    assert stdout.strip() == f"wrote {out}"  # one line on stdout, nothing else
    ply = plyfile.PlyData.read(str(out))
    assert [e.name for e in ply.elements] == ["vertex"]
    vertex = ply["vertex"]
    mine = read_3dgs_ply(out)
    assert [p.name for p in vertex.properties] == expected_properties(mine.degree)
    assert all(vertex[p.name].dtype == np.float32 for p in vertex.properties)
    # the library's own export of the same field gives the same scene
    field = load_field(inputs["field"], device="cpu")
    classes = fw.classify(field) if choice == "auto" else None
    ref = froxels_to_gaussians(field, classes, degree=None if choice == "auto" else int(choice))
    assert mine.degree == ref.degree and len(mine) == len(ref) == vertex.count > 0
    if choice == "auto":
        degrees = set(np.unique(ref.froxel_degree).tolist())  # by class: lambertian at 0, the rest higher
        assert 0 in degrees and max(degrees) >= 2
    else:
        assert mine.degree == int(choice)
    xyz = np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1)
    np.testing.assert_array_equal(xyz, mine.means)
    np.testing.assert_array_equal(xyz, ref.means)
    assert np.all(np.stack([vertex[n] for n in ("nx", "ny", "nz")]) == 0)
    dc = np.stack([vertex[f"f_dc_{i}"] for i in range(3)], axis=1)
    np.testing.assert_array_equal(dc, mine.sh[:, 0])
    np.testing.assert_allclose(dc, ref.sh[:, 0], rtol=0, atol=0)
    k = (mine.degree + 1) ** 2
    rest = np.stack([vertex[f"f_rest_{i}"] for i in range(3 * (k - 1))], axis=1) if k > 1 else np.zeros((len(mine), 0))
    # f_rest is channel-major: all of red's higher coefficients, then green's, then blue's
    np.testing.assert_array_equal(rest.reshape(len(mine), 3, k - 1).transpose(0, 2, 1), mine.sh[:, 1:])
    np.testing.assert_array_equal(mine.sh, ref.sh)
    opacity = 1.0 / (1.0 + np.exp(-vertex["opacity"].astype(np.float64)))  # stored as a logit
    np.testing.assert_allclose(opacity, ref.opacities, rtol=1e-6)
    np.testing.assert_allclose(mine.opacities, ref.opacities, rtol=1e-6)
    scales = np.exp(np.stack([vertex[f"scale_{i}"] for i in range(3)], axis=1).astype(np.float64))  # natural logs
    np.testing.assert_allclose(scales, ref.scales, rtol=1e-6)
    np.testing.assert_allclose(mine.scales, ref.scales, rtol=1e-6)
    rot = np.stack([vertex[f"rot_{i}"] for i in range(4)], axis=1)
    np.testing.assert_array_equal(rot, mine.quats)
    np.testing.assert_array_equal(rot, ref.quats)  # (w, x, y, z): z along the reference ray


def test_3dgs_from_a_light_field_and_json_summary(inputs):
    out = inputs["folder"] / "from_lf.ply"
    stdout, _ = run("ply", inputs["lightfield"], "-o", out, "--format", "3dgs", "--device", "cpu", "--json")
    data = json.loads(stdout)
    assert data["ok"] and data["format"] == "3dgs" and data["sh_degree_choice"] == "auto"
    ply = plyfile.PlyData.read(str(out))
    assert ply["vertex"].count == data["vertices"] == sum(data["degree_histogram"])
    assert data["bytes"] == out.stat().st_size
    assert data["sh_degree"] == read_3dgs_ply(out).degree >= 2
    # --include-background keeps the froxels at infinite depth (placed at twice the farthest finite depth)
    bg = inputs["folder"] / "bg.ply"
    data_bg = json.loads(run("ply", inputs["lightfield"], "-o", bg, "--format", "3dgs", "--include-background",
                             "--device", "cpu", "--json")[0])
    assert data_bg["vertices"] > data["vertices"]
    assert np.isfinite(read_3dgs_ply(bg).means).all()


def error_line(*argv) -> str:
    _, err = run(*argv, "--device", "cpu", "-q", expect=2)
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_3dgs_errors_are_one_line(inputs, tmp_path):
    field, out = inputs["field"], tmp_path / "s.ply"
    assert "--ascii" in error_line("ply", field, "-o", out, "--format", "3dgs", "--ascii")
    assert "--background-depth" in error_line("ply", field, "-o", out, "--format", "3dgs", "--include-background",
                                              "--background-depth", "9")
    assert "--sh-degree is for --format 3dgs" in error_line("ply", field, "-o", out, "--sh-degree", "2")
    assert "invalid choice" in run("ply", field, "-o", out, "--format", "3dgs", "--sh-degree", "4", expect=2)[1]
    assert "is the input" in error_line("ply", field, "-o", field, "--format", "3dgs")
    out.write_bytes(b"precious")
    assert "--overwrite" in error_line("ply", field, "-o", out, "--format", "3dgs")
    assert out.read_bytes() == b"precious"
    run("ply", field, "-o", out, "--format", "3dgs", "--overwrite", "--device", "cpu", "-q")
    assert plyfile.PlyData.read(str(out))["vertex"].count > 0
    assert "suffix" in error_line("ply", field, "-o", tmp_path / "s.png", "--format", "3dgs")
    assert "no such file" in error_line("ply", tmp_path / "missing.froxel", "-o", out, "--format", "3dgs",
                                        "--overwrite")
    reduced = tmp_path / "reduced.froxel"
    save_field(reduced, fw.reduce(fw.froxelize(random_lightfield(3, rows=2, cols=2), device="cpu"), "mean-all"))
    line = error_line("ply", reduced, "-o", out, "--format", "3dgs", "--overwrite")  # auto needs classes
    assert line.endswith("a reduced field without classes cannot be classified")
    run("ply", reduced, "-o", out, "--format", "3dgs", "--sh-degree", "1", "--overwrite", "--device", "cpu", "-q")
    assert read_3dgs_ply(out).degree == 1  # a fixed degree needs no classes (summarised froxels: degree 0 fits)


def test_help_names_the_3dgs_format():
    stdout, _ = run("ply", "--help")
    for word in ("--format", "3dgs", "--sh-degree", "auto", "f_dc_0", "rot_0"):
        assert word in stdout
