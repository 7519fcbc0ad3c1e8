"""froxwarp.io.ply: PLY point clouds of froxel fields, read back with trimesh and with a header parser."""

import dataclasses
import os

import numpy as np
import pytest
import trimesh
import warp as wp
from devices import each_device
from test_froxelize import random_lightfield

import froxwarp as fw
from froxwarp.io.ply import export_ply

PLY_DTYPES = {"float": "<f4", "uchar": "|u1", "int": "<i4"}
PROPERTIES = ["x", "y", "z", "red", "green", "blue", "ray_count", "camera_count", "spread_r", "spread_g", "spread_b",
              "frame", "froxel"]


@pytest.fixture(scope="module")
def field():
    return fw.froxelize(random_lightfield(11, rows=2, cols=3), device="cpu")


def read_ply(path):
    """(header lines, vertices as a structured array) parsed by hand from a binary or ASCII PLY file."""
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    assert header[0] == "ply" and header[-1] == "end_header"
    count = next(int(line.split()[2]) for line in header if line.startswith("element vertex "))
    props = [line.split()[1:] for line in header if line.startswith("property ")]
    dtype = np.dtype([(name, PLY_DTYPES[kind]) for kind, name in props])
    if header[1] == "format binary_little_endian 1.0":
        assert len(raw) - end == count * dtype.itemsize
        return header, np.frombuffer(raw, dtype=dtype, offset=end)
    assert header[1] == "format ascii 1.0"
    rows = raw[end:].decode("ascii").splitlines()
    assert len(rows) == count
    table = [row.split() for row in rows]
    vertices = np.empty(count, dtype)
    for c, name in enumerate(dtype.names):
        vertices[name] = [float(r[c]) if dtype[name].kind == "f" else int(r[c]) for r in table]
    return header, vertices


def expected_vertices(field, keep):
    points = field.centroid()[keep].astype(np.float32)
    rgb = np.clip(np.rint(field.numpy("mean_color")[keep].astype(np.float64) * 255), 0, 255).astype(np.uint8)
    return points, rgb


@each_device
def test_binary_export_holds_every_froxel_property(device, tmp_path):
    field = fw.froxelize(random_lightfield(11, rows=2, cols=3), device=device)
    path = tmp_path / "f.ply"
    n = export_ply(path, field)
    header, v = read_ply(path)
    finite = np.flatnonzero(np.isfinite(field.centroid()).all(axis=1))
    assert 0 < n == len(v) == finite.size < field.num_froxels  # background froxels are skipped
    assert f"element vertex {n}" in header
    assert [line.split()[2] for line in header if line.startswith("property")] == PROPERTIES
    assert "property float x" in header and "property uchar red" in header
    assert any("background froxels (rays at infinity): omitted" in line for line in header)
    points, rgb = expected_vertices(field, finite)
    np.testing.assert_array_equal(np.stack([v["x"], v["y"], v["z"]], axis=1), points)
    np.testing.assert_array_equal(np.stack([v["red"], v["green"], v["blue"]], axis=1), rgb)
    np.testing.assert_array_equal(v["ray_count"], field.numpy("counts")[finite])
    np.testing.assert_array_equal(v["camera_count"], field.numpy("camera_counts")[finite])
    np.testing.assert_array_equal(np.stack([v["spread_r"], v["spread_g"], v["spread_b"]], axis=1),
                                  field.numpy("spread")[finite])
    np.testing.assert_array_equal(v["froxel"], finite)
    assert np.all(v["frame"] == 0)


def test_trimesh_reads_points_and_colours(field, tmp_path):
    for binary in (True, False):
        path = tmp_path / f"f{binary}.ply"
        export_ply(path, field, binary=binary)
        cloud = trimesh.load(path)
        assert isinstance(cloud, trimesh.PointCloud)
        _, v = read_ply(path)
        np.testing.assert_allclose(cloud.vertices, np.stack([v["x"], v["y"], v["z"]], axis=1), rtol=1e-6)
        np.testing.assert_array_equal(cloud.colors[:, :3], np.stack([v["red"], v["green"], v["blue"]], axis=1))


def test_ascii_export_equals_binary_exactly(field, tmp_path):
    export_ply(tmp_path / "b.ply", field)
    export_ply(tmp_path / "a.ply", field, binary=False)
    header_b, vb = read_ply(tmp_path / "b.ply")
    header_a, va = read_ply(tmp_path / "a.ply")
    assert header_a[1] == "format ascii 1.0" and header_a[2:] == header_b[2:]
    assert va.tobytes() == vb.tobytes()  # 9 significant digits reproduce float32 exactly


def test_background_froxels_on_request(field, tmp_path):
    centroid_ref = field.numpy("centroid_ref")
    background = centroid_ref[:, 2] == 0
    assert background.any()
    farthest = field.centroid()[~background, 2].max()
    default = 2.0 / float(centroid_ref[~background, 2].min())
    assert default == pytest.approx(2 * farthest)
    for depth, kwargs in ((default, {}), (50.0, {"background_depth": 50.0})):
        path = tmp_path / "bg.ply"
        assert export_ply(path, field, include_background=True, **kwargs) == field.num_froxels
        header, v = read_ply(path)
        assert any(f"at planar depth {depth!r} m" in line for line in header)
        expected = field.grid.ref_to_world(centroid_ref[background, 0], centroid_ref[background, 1],
                                           np.full(background.sum(), 1.0 / depth))
        np.testing.assert_array_equal(np.stack([v["x"], v["y"], v["z"]], axis=1)[background],
                                      expected.astype(np.float32))
        finite = ~background
        np.testing.assert_array_equal(v["z"][finite], field.centroid()[finite, 2].astype(np.float32))


def test_class_property(field, tmp_path):
    path = tmp_path / "c.ply"
    labels = (np.arange(field.num_froxels) % 7).astype(np.int32)
    classified = dataclasses.replace(field, classes=wp.array(labels, dtype=wp.int32, device="cpu"))
    export_ply(path, classified)
    header, v = read_ply(path)
    assert header[-2] == "property uchar class"
    np.testing.assert_array_equal(v["class"], labels[v["froxel"]])
    export_ply(path, classified, classes=np.full(field.num_froxels, 200, np.int64))  # explicit labels win
    assert np.all(read_ply(path)[1]["class"] == 200)
    export_ply(path, field)
    assert "class" not in read_ply(path)[1].dtype.names


def test_invalid_options_are_rejected(field, tmp_path):
    path = tmp_path / "x.ply"
    labels = np.zeros(field.num_froxels, np.int32)
    labels[3] = 256
    with pytest.raises(ValueError, match="class 256 of froxel 3 does not fit a PLY uchar"):
        export_ply(path, field, classes=labels)
    with pytest.raises(ValueError, match=r"classes must have shape \("):
        export_ply(path, field, classes=labels[:-1])
    with pytest.raises(ValueError, match="classes must be integers"):
        export_ply(path, field, classes=labels.astype(np.float32))
    with pytest.raises(ValueError, match="only used with include_background=True"):
        export_ply(path, field, background_depth=10.0)
    with pytest.raises(ValueError, match="positive finite depth"):
        export_ply(path, field, include_background=True, background_depth=np.inf)
    with pytest.raises(TypeError, match="expected a FroxelField"):
        export_ply(path, "field")
    assert os.listdir(tmp_path) == []


def test_video_field_vertices_carry_their_frame(tmp_path):
    lf = random_lightfield(12, rows=2, cols=2, frames=3, color_dtype=np.float16, offsets=[0.0, 0.5, 0.0, 0.5])
    field = fw.froxelize(lf, device="cpu")
    export_ply(tmp_path / "v.ply", field)
    _, v = read_ply(tmp_path / "v.ply")
    np.testing.assert_array_equal(v["frame"], field.froxel_frame()[v["froxel"]])
    assert set(v["frame"]) == {0, 1, 2}
