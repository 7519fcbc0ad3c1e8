"""Froxels as 3D Gaussians (froxwarp.gaussians): the SH fit is exact on view-dependent colour of known degree,
degrees follow the classes, the 3DGS PLY round-trips every attribute, errors name the problem."""

import numpy as np
import pytest

import froxwarp as fw
from froxwarp.gaussians import (SH_C0, froxels_to_gaussians, read_3dgs_ply, sh_basis_numpy, sh_degree_report,
                                split_by_degree, write_3dgs_ply)


def _sh_lightfield(coeffs, *, n=5, width=24, height=16, depth=1.5):
    """A fronto-parallel plane at ``depth`` m seen by a wide n×n array (60 cm spacing, 100° field of view), every
    ray's colour the SH expansion ``coeffs`` (K, 3) of its own direction (pixel centre), + 0.5: view-dependent
    colour of known degree. (SH coefficients need directions spread wide: measured with 16+ cameras, degree 2
    is recovered to 3e-4 over a ±17° cone (30 cm, 2 m) and to 1e-5 over ±38° (this array); degree 3 is not
    identifiable from either — 13 and 7e-3 — although the rays themselves are fitted to 1e-8.)"""
    cams = fw.CameraArray(n, n, spacing=0.6, width=width, height=height, fx=10.0)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    color = np.empty((len(cams), height, width, 3), np.float32)
    for c in range(len(cams)):
        d = np.stack([(u - cams.cx[c]) / cams.fx[c], (v - cams.cy[c]) / cams.fy[c], np.ones_like(u)], axis=-1)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        basis = sh_basis_numpy(d)[..., : coeffs.shape[0]]
        color[c] = np.einsum("hwk,kc->hwc", basis, coeffs) + 0.5
    depth_map = np.full((len(cams), height, width), depth, np.float32)
    return fw.LightField(cams, np.clip(color, 0, None), depth_map, color_encoding="srgb")


@pytest.mark.parametrize("degree", [0, 1, 2])
def test_sh_fit_is_exact_on_colour_of_known_degree(degree):
    rng = np.random.default_rng(degree)
    coeffs = np.zeros(((degree + 1) ** 2, 3))
    coeffs[0] = [0.3, -0.2, 0.1]
    coeffs[1:] = rng.uniform(-0.15, 0.15, ((degree + 1) ** 2 - 1, 3))
    field = fw.froxelize(_sh_lightfield(coeffs), device="cpu")
    scene = froxels_to_gaussians(field, degree=degree, ridge=0.0)
    cams = field.numpy("camera_counts")[scene.froxel]
    # Froxels seen by 16+ cameras determine every coefficient up to degree 2 (measured max error 9.5e-6 at
    # degree 2); fewer cameras, e.g. on one line, leave some undetermined (dropped as 0), but the fit still
    # explains their rays and stays finite.
    full = (scene.froxel_degree == degree) & (cams >= 16)
    assert full.sum() > 40 and np.isfinite(scene.sh).all()
    np.testing.assert_allclose(scene.sh[full, : coeffs.shape[0]], np.broadcast_to(coeffs, (full.sum(),) + coeffs.shape),
                               atol=1e-4)
    assert float(scene.fit_rms[full].max()) < 1e-5
    if degree:  # one degree lower cannot explain the view dependence
        lower = froxels_to_gaussians(field, degree=degree - 1, ridge=0.0)
        assert float(np.median(lower.fit_rms[full])) > 100 * float(np.median(scene.fit_rms[full])) + 1e-4


def test_degrees_follow_the_classes_and_the_cameras():
    coeffs = np.array([[0.2, 0.1, 0.0], [0.1, 0.0, -0.1], [0.0, 0.1, 0.05], [0.05, -0.05, 0.1]])
    field = fw.froxelize(_sh_lightfield(coeffs), device="cpu")
    classes = fw.classify(field)
    scene = froxels_to_gaussians(field, classes, max_degree=3)
    cls = classes.classes.numpy()[scene.froxel]
    cams = field.numpy("camera_counts")[scene.froxel]
    assert np.all(scene.froxel_degree[cls != int(fw.FroxelClass.NON_LAMBERTIAN)] == 0)
    nl = cls == int(fw.FroxelClass.NON_LAMBERTIAN)
    assert nl.any() and np.all((scene.froxel_degree[nl] + 1) ** 2 <= cams[nl])
    assert scene.froxel_degree[nl].max() >= 2
    report = sh_degree_report(field, classes, ridge=0.0)
    rms = {r["degree"]: r["rms_non_lambertian"] for r in report}
    # Measured: non-lambertian RMS 0.0137 at degree 0, 0.0028 at degree 1 (the rest: froxels of 2–3 cameras,
    # held at degree 0); the PLY grows from 17 to 62 floats per Gaussian.
    assert rms["0"] > 3 * rms["1"] and report[0]["ply_bytes"] < report[1]["ply_bytes"] < report[3]["ply_bytes"]
    by_class = report[-1]
    assert by_class["ply_bytes_split_by_degree"] < by_class["ply_bytes"]
    parts = split_by_degree(scene)
    assert sum(len(p) for p in parts.values()) == len(scene) and all(p.sh.shape[1] == (d + 1) ** 2
                                                                      for d, p in parts.items())


def test_3dgs_ply_round_trips_every_attribute(tmp_path):
    coeffs = np.array([[0.2, 0.1, 0.0], [0.1, 0.0, -0.1], [0.0, 0.1, 0.05], [0.05, -0.05, 0.1]])
    field = fw.froxelize(_sh_lightfield(coeffs), device="cpu")
    scene = froxels_to_gaussians(field, degree=1)
    size = write_3dgs_ply(tmp_path / "s.ply", scene)
    assert (tmp_path / "s.ply").stat().st_size == size
    back = read_3dgs_ply(tmp_path / "s.ply")
    assert back.degree == 1 and len(back) == len(scene)
    for name in ("means", "quats", "sh"):
        np.testing.assert_array_equal(getattr(back, name), getattr(scene, name), err_msg=name)
    np.testing.assert_allclose(back.scales, scene.scales, rtol=1e-6)
    np.testing.assert_allclose(back.opacities, scene.opacities, rtol=1e-6)
    header = (tmp_path / "s.ply").read_bytes().split(b"end_header")[0].decode()
    assert "property float f_rest_8" in header and "property float f_rest_9" not in header
    # The DC term is the view-independent colour: the froxel's mean colour on this symmetric array, roughly.
    assert np.allclose(scene.colors()[:, 0], np.clip(coeffs[0, 0] * SH_C0 + 0.5, 0, None), atol=0.05)


def test_errors_name_the_problem(tmp_path):
    field = fw.froxelize(_sh_lightfield(np.array([[0.1, 0.1, 0.1]])), device="cpu")
    for kwargs, message in (({"max_degree": 4}, "max_degree must be 0..3"), ({"opacity": 1.0}, "opacity must be"),
                            ({"ridge": -1.0}, "ridge must be")):
        with pytest.raises(ValueError, match=message):
            froxels_to_gaussians(field, **kwargs)
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat ascii 1.0\nend_header\n")
    with pytest.raises(ValueError, match="only binary_little_endian"):
        read_3dgs_ply(tmp_path / "bad.ply")
    scene = froxels_to_gaussians(field)
    write_3dgs_ply(tmp_path / "t.ply", scene)
    (tmp_path / "t.ply").write_bytes((tmp_path / "t.ply").read_bytes()[:-4])
    with pytest.raises(ValueError, match="data bytes"):
        read_3dgs_ply(tmp_path / "t.ply")


def test_each_gaussian_is_deep_along_the_reference_ray():
    """A froxel is a frustum cell: the Gaussian's z axis (its depth extent) must point along the reference
    camera's ray through its mean, not along the world z axis (off-axis froxels smear otherwise)."""
    from froxwarp.gaussians import ray_quaternions

    from handbuilt import plane_lightfield

    field = fw.froxelize(plane_lightfield(width=48, height=24)[0], device="cpu")
    scene = fw.gaussians.froxels_to_gaussians(field, degree=0)
    origin = np.array([field.grid.x_ref, field.grid.y_ref, 0.0])
    ray = scene.means.astype(np.float64) - origin
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    w, x, y, z = scene.quats.astype(np.float64).T
    # the third column of the quaternion's rotation matrix: where +z goes
    axis = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    np.testing.assert_allclose(axis, ray, atol=1e-6)
    assert np.abs(ray[:, 0]).max() > 0.2  # off-axis froxels are there: the identity would fail
    np.testing.assert_allclose(np.linalg.norm(scene.quats, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(ray_quaternions(np.array([[0.0, 0.0, 2.0]]), (0, 0, 0)), [[1, 0, 0, 0]])
