"""Camera and CameraArray geometry and validation."""

import numpy as np
import pytest

import froxwarp as fw


def test_look_at_along_z_is_the_axis_aligned_camera():
    cam = fw.Camera.look_at((0.1, 0.2, 0.0), (0.1, 0.2, 4.0), width=8, height=6, fx=5.0)
    np.testing.assert_allclose(cam.rotation, np.eye(3), atol=1e-15)


def test_look_at_puts_the_target_at_the_principal_point_upright():
    cam = fw.Camera.look_at((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), width=9, height=7, fx=5.0)
    (u, v), z = cam.project(np.array([1.0, 0.0, 1.0]))
    assert (u, v) == pytest.approx((cam.cx, cam.cy)) and z > 0
    (_, v_up), _ = cam.project(np.array([1.0, -0.1, 1.0]))  # world up (-y) appears higher in the image
    assert v_up < cam.cy


def test_project_back_project_round_trip():
    rng = np.random.default_rng(0)
    cam = fw.Camera.look_at((0.3, -0.2, -1.0), (0.0, 0.0, 3.0), width=64, height=48, fx=50.0)
    pix = rng.uniform(0, 48, (100, 2))
    depth = rng.uniform(0.5, 9.0, 100)
    uv, z = cam.project(cam.back_project(pix, depth))
    np.testing.assert_allclose(uv, pix, atol=1e-9)
    np.testing.assert_allclose(z, depth, rtol=1e-12)


def test_array_layout_and_baseline():
    cams = fw.CameraArray(3, 5, spacing=(0.07, 0.05), width=16, height=8, fx=10.0)
    assert len(cams) == 15 and cams.index(2, 4) == 14 and cams.row_col(7) == (1, 2)
    np.testing.assert_allclose(cams[0].position, [-0.14, -0.05, 0.0])
    np.testing.assert_allclose(cams.reference.position, [0.0, 0.0, 0.0], atol=1e-15)
    assert cams.baseline == pytest.approx(0.28)
    assert cams.subframe_columns().trigger_subdivisions == 5
    big = fw.CameraArray(17, 17, width=4, height=4, fx=3.0)
    assert len(big) == 289 and big[288].index == 288


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(fx=-1.0), r"fx\[0\] must be a positive focal length"),
        (dict(fx=10.0, cx=[0.0] * 3 + [np.nan]), r"cx\[3\] is not finite"),
        (dict(fx=10.0, trigger_offsets=[0, 0, 0, 1.0]), r"trigger_offsets\[3\] = 1.0 must be in \[0, 1\)"),
        (dict(fx=10.0, positions=np.ones((4, 3))), "off the array plane"),
    ],
)
def test_array_validation_names_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        fw.CameraArray(2, 2, width=8, height=8, **kwargs)


def test_trigger_patterns():
    from froxwarp.cameras import TRIGGER_PATTERNS, trigger_pattern

    assert TRIGGER_PATTERNS == ("sync", "columns", "rows", "checkerboard")
    np.testing.assert_array_equal(trigger_pattern("sync", 2, 3), np.zeros(6))
    np.testing.assert_allclose(trigger_pattern("columns", 4, 4), np.tile([0, 0.25, 0.5, 0.75], 4))
    np.testing.assert_allclose(trigger_pattern("rows", 2, 3), [0, 0, 0, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(trigger_pattern("checkerboard", 2, 3), [0, 0.5, 0, 0.5, 0, 0.5])
    np.testing.assert_allclose(trigger_pattern([0.1, 0.2, 0.3, 0.4], 2, 2), [0.1, 0.2, 0.3, 0.4])
    cams = fw.CameraArray(4, 4, width=8, height=8, fx=5.0)
    assert cams.with_trigger_pattern("columns") == cams.subframe_columns()
    np.testing.assert_allclose(cams.with_trigger_pattern("rows").trigger_offsets, np.repeat([0, 0.25, 0.5, 0.75], 4))


@pytest.mark.parametrize(
    "pattern, message",
    [
        ("diagonal", r"unknown pattern 'diagonal'"),
        ([0.0, 0.5], r"got 2 offsets for a 2x2 array"),
        ([0.0, 0.5, 0.25, 1.0], r"offset of camera 3 is 1.0"),
    ],
)
def test_trigger_pattern_errors_name_the_value(pattern, message):
    from froxwarp.cameras import trigger_pattern

    with pytest.raises(ValueError, match=message):
        trigger_pattern(pattern, 2, 2)


def test_indexing_errors():
    cams = fw.CameraArray(2, 2, width=8, height=8, fx=5.0)
    with pytest.raises(IndexError, match="camera index 4 out of range for a 2x2 array"):
        cams[4]
    assert cams[-1].index == 3


def test_lightfield_validation_names_field_and_index():
    cams = fw.CameraArray(1, 2, width=4, height=3, fx=5.0)
    depth = np.ones((2, 3, 4), np.float32)
    color = np.zeros((2, 3, 4, 3), np.float32)
    color[1, 2, 3, 1] = np.nan
    with pytest.raises(ValueError, match=r"color\[frame=0, camera=1, v=2, u=3, channel=1\] is not finite"):
        fw.LightField(cams, color, depth)
    with pytest.raises(ValueError, match="light field has 2 views but the camera array has 4"):
        fw.LightField(fw.CameraArray(2, 2, width=4, height=3, fx=5.0), np.zeros((2, 3, 4, 3), np.uint8), depth)
    with pytest.raises(ValueError, match="images are 5x3 but the camera array expects 4x3"):
        fw.LightField(cams, np.zeros((2, 3, 5, 3), np.uint8), np.ones((2, 3, 5), np.float32))
    with pytest.raises(ValueError, match="color dtype int32 is not supported"):
        fw.LightField(cams, np.zeros((2, 3, 4, 3), np.int32), depth)


def test_lightfield_keeps_compact_input_without_copies():
    cams = fw.CameraArray(2, 2, width=64, height=32, fx=30.0)
    color = np.zeros((4, 32, 64, 3), np.uint8)
    depth = np.ones((4, 32, 64), np.float32)
    lf = fw.LightField(cams, color, depth)
    assert np.shares_memory(lf.color, color) and np.shares_memory(lf.depth, depth)
    assert lf.nbytes == color.nbytes + depth.nbytes
    assert lf.color_float(0, 1).dtype == np.float32 and lf.color_float(0, 1).max() == 0.0
