"""froxwarp.io: PFM, OpenEXR (froxwarp and Blender layouts) and HCI folders — round trips and broken inputs."""

from __future__ import annotations

import configparser
import re
import shutil

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from froxwarp import CameraArray, LightField
from froxwarp.io import (
    FormatError,
    background_to_inf,
    depth_to_disparity,
    disparity_to_depth,
    lightfield_from_exr_views,
    read_exr_lightfield,
    read_exr_view,
    read_hci,
    read_pfm,
    write_exr_lightfield,
    write_hci,
    write_pfm,
)

W, H = 24, 16


def bits(a: np.ndarray) -> np.ndarray:
    """Bit patterns of a float32 array (compares NaN payloads and signed zeros exactly)."""
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def make_depth(rng, shape) -> np.ndarray:
    depth = rng.uniform(0.5, 8.0, size=shape).astype(np.float32)
    depth[..., 0, :3] = np.inf  # background
    depth[..., 1, 1] = np.nan  # an invalid ray
    return depth


def make_lf(*, dtype=np.uint8, frames=1, cameras=None, seed=0, frame_rate=None, name="") -> LightField:
    rng = np.random.default_rng(seed)
    cameras = cameras if cameras is not None else CameraArray(3, 3, spacing=0.05, width=W, height=H, fx=30.0)
    shape = (frames, len(cameras), H, W)
    if dtype == np.uint8:
        color = rng.integers(0, 256, size=(*shape, 3), dtype=np.uint8)
    else:
        color = rng.uniform(0.0, 1.5, size=(*shape, 3)).astype(dtype)
    return LightField(cameras, color, make_depth(rng, shape), frame_rate=frame_rate, name=name)


def shifted_cameras(rows=3, cols=3, *, spacing=0.05, f=30.0, focus=2.0) -> CameraArray:
    k = np.arange(rows * cols)
    x = (k % cols - (cols - 1) / 2) * spacing
    y = (k // cols - (rows - 1) / 2) * spacing
    return CameraArray(
        rows, cols, spacing=spacing, width=W, height=H, fx=f,
        cx=(W - 1) / 2 + f * x / focus, cy=(H - 1) / 2 + f * y / focus,
    )


def assert_cameras_close(a: CameraArray, b: CameraArray, *, rtol=1e-12):
    assert (a.rows, a.cols, a.width, a.height) == (b.rows, b.cols, b.width, b.height)
    for field in ("fx", "fy", "cx", "cy", "positions", "trigger_offsets"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=rtol, atol=1e-12, err_msg=field)


def assert_depth_equal(a: np.ndarray, b: np.ndarray):
    """Equal depth maps: same NaN positions, same values elsewhere (inf included), bit for bit."""
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_array_equal(bits(np.where(np.isnan(a), 0, a)), bits(np.where(np.isnan(b), 0, b)))


# ================================================================================================
# PFM
# ================================================================================================


@pytest.mark.parametrize("little_endian", [True, False])
@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("size", [(1, 1), (7, 5), (2, 13)])
def test_pfm_round_trip_bit_exact(tmp_path, little_endian, channels, size):
    rng = np.random.default_rng(1)
    shape = size if channels == 1 else (*size, 3)
    a = rng.standard_normal(shape).astype(np.float32) * 1e3
    a.flat[0] = np.nan
    a.flat[-1] = np.inf
    if a.size > 2:
        a.flat[1] = -np.inf
        a.flat[2] = np.float32(1e-42)  # subnormal
    path = tmp_path / "a.pfm"
    write_pfm(path, a, little_endian=little_endian)
    b = read_pfm(path)
    assert b.shape == shape and b.dtype == np.float32 and b.flags.c_contiguous
    np.testing.assert_array_equal(bits(a), bits(b))
    assert path.read_bytes().split(b"\n")[2] == (b"-1.0" if little_endian else b"1.0")


def test_pfm_rows_stored_bottom_to_top(tmp_path):
    path = tmp_path / "rows.pfm"
    write_pfm(path, np.array([[1.0], [2.0], [3.0]], dtype=np.float32))
    assert path.read_bytes() == b"Pf\n1 3\n-1.0\n" + np.array([3, 2, 1], dtype="<f4").tobytes()
    # A hand-written big-endian file with the header tokens on one line reads the same way.
    other = tmp_path / "be.pfm"
    other.write_bytes(b"Pf 1 3 2.5\n" + np.array([3, 2, 1], dtype=">f4").tobytes())
    np.testing.assert_array_equal(read_pfm(other), [[1.0], [2.0], [3.0]])


def test_pfm_single_channel_3d_input(tmp_path):
    a = np.arange(6, dtype=np.float64).reshape(2, 3, 1)
    write_pfm(tmp_path / "a.pfm", a)
    np.testing.assert_array_equal(read_pfm(tmp_path / "a.pfm"), a[:, :, 0])
    with pytest.raises(ValueError, match="got \\(2, 3, 2\\)"):
        write_pfm(tmp_path / "b.pfm", np.zeros((2, 3, 2)))


def test_background_to_inf():
    d = np.array([1.0, 1e11, np.nan, 0.0, 9e9], dtype=np.float32)
    out = background_to_inf(d, threshold=1e10)
    np.testing.assert_array_equal(out, np.array([1.0, np.inf, np.nan, 0.0, 9e9], dtype=np.float32))
    assert d[1] == np.float32(1e11)  # input untouched


@pytest.mark.parametrize(
    "content, what",
    [
        (b"P6\n2 2\n255\n" + bytes(12), "not a PFM file"),
        (b"Pf\nabc 2\n-1.0\n" + bytes(16), "malformed PFM header"),
        (b"Pf\n0 2\n-1.0\n", "is empty"),
        (b"Pf\n2 2\nx\n" + bytes(16), "scale 'x' is not a number"),
        (b"Pf\n2 2\n0.0\n" + bytes(16), "must be finite and non-zero"),
        (b"Pf\n2 2\n-1.0\n" + bytes(15), "truncated PFM: 15 bytes of pixel data, expected 16"),
        (b"PF\n2 2\n-1.0\n" + bytes(16), "truncated PFM: 16 bytes of pixel data, expected 48"),
        (b"Pf\n2 2\n-1.0\n" + bytes(20), "size mismatch: 4 bytes after"),
    ],
)
def test_pfm_broken(tmp_path, content, what):
    path = tmp_path / "broken.pfm"
    path.write_bytes(content)
    with pytest.raises(FormatError, match=re.escape(str(path)) + ".*" + re.escape(what)):
        read_pfm(path)


def test_pfm_missing(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_pfm(tmp_path / "nope.pfm")


# ================================================================================================
# OpenEXR: froxwarp layout
# ================================================================================================


def test_half_and_float_represent_every_uint8_value():
    k = np.arange(256)
    for dtype in (np.float16, np.float32):
        stored = (k / 255.0).astype(dtype)
        back = np.rint(np.clip(stored.astype(np.float32) * np.float32(255.0), 0, 255)).astype(np.uint8)
        np.testing.assert_array_equal(back, k)
        # half's error stays far below the 0.5/255 that rounding tolerates
        assert np.abs(stored.astype(np.float64) * 255 - k).max() < 0.125


@pytest.mark.parametrize("precision", ["auto", "half", "float"])
def test_exr_round_trip_uint8_bit_exact(tmp_path, precision):
    cams = shifted_cameras().subframe_columns()
    lf = make_lf(frames=2, cameras=cams, frame_rate=29.97, name="scene α")
    lf.color[0, 0, 0, :4] = [[0, 0, 0], [255, 255, 255], [1, 128, 254], [127, 3, 200]]
    paths = write_exr_lightfield(tmp_path, lf, precision=precision)
    assert [p.name for p in paths[:2]] == ["frame0000_cam000.exr", "frame0000_cam001.exr"]
    assert paths[-1].name == "frame0001_cam008.exr"
    back = read_exr_lightfield(tmp_path)
    assert back.color.dtype == np.uint8
    np.testing.assert_array_equal(back.color, lf.color)
    assert_depth_equal(back.depth, lf.depth)
    assert back.cameras == lf.cameras  # exact, via JSON
    assert back.frame_rate == 29.97 and back.name == "scene α"


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
@pytest.mark.parametrize("compression", ["zip", "piz", "none"])
def test_exr_round_trip_float_bit_exact(tmp_path, dtype, compression):
    lf = make_lf(dtype=dtype)
    write_exr_lightfield(tmp_path, lf, compression=compression)
    back = read_exr_lightfield(tmp_path)
    assert back.color.dtype == dtype and back.frame_rate is None
    np.testing.assert_array_equal(back.color.view(np.uint16 if dtype == np.float16 else np.uint32),
                                  lf.color.view(np.uint16 if dtype == np.float16 else np.uint32))
    assert_depth_equal(back.depth, lf.depth)


def test_exr_header_and_channels(tmp_path):
    lf = make_lf(frame_rate=24.0)
    write_exr_lightfield(tmp_path, lf)
    with OpenEXR.File(str(tmp_path / "frame0000_cam004.exr"), separate_channels=True) as f:
        header = dict(f.header())
        types = {name: ch.pixels.dtype for name, ch in f.channels().items()}
    assert types == {"R": np.float16, "G": np.float16, "B": np.float16, "Z": np.float32}
    assert header["froxwarp.camera"] == 4 and header["froxwarp.frame"] == 0
    assert header["froxwarp.colorDtype"] == "uint8" and header["froxwarp.frameRate"] == "24.0"
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION


def test_exr_half_precision_float32_is_rounded(tmp_path):
    lf = make_lf(dtype=np.float32)
    write_exr_lightfield(tmp_path, lf, precision="half")
    back = read_exr_lightfield(tmp_path)
    assert back.color.dtype == np.float32
    np.testing.assert_array_equal(back.color, lf.color.astype(np.float16).astype(np.float32))


def test_exr_write_options_and_overwrite(tmp_path):
    lf2 = make_lf(frames=2)
    write_exr_lightfield(tmp_path, lf2)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        write_exr_lightfield(tmp_path, make_lf())
    write_exr_lightfield(tmp_path, make_lf(seed=3), overwrite=True)  # removes the stale frame 1
    assert read_exr_lightfield(tmp_path).num_frames == 1
    with pytest.raises(ValueError, match="lossless"):
        write_exr_lightfield(tmp_path / "x", lf2, compression="pxr24")
    with pytest.raises(ValueError, match="precision"):
        write_exr_lightfield(tmp_path / "x", lf2, precision="double")


@pytest.fixture
def exr_folder(tmp_path):
    folder = tmp_path / "lf"
    write_exr_lightfield(folder, make_lf(frames=2))
    return folder


def test_exr_missing_view(exr_folder):
    (exr_folder / "frame0001_cam004.exr").unlink()
    with pytest.raises(FileNotFoundError, match=r"frame0001_cam004\.exr: missing view \(frame 1, camera 4\)"):
        read_exr_lightfield(exr_folder)


def test_exr_empty_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="no light-field views"):
        read_exr_lightfield(tmp_path)


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999])
def test_exr_truncated_view(exr_folder, keep):
    path = exr_folder / "frame0000_cam003.exr"
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(FormatError, match=r"frame0000_cam003\.exr: not a readable OpenEXR file"):
        read_exr_lightfield(exr_folder)


def test_exr_wrong_magic(exr_folder):
    (exr_folder / "frame0000_cam000.exr").write_bytes(b"not an exr file" * 10)
    with pytest.raises(FormatError, match=r"frame0000_cam000\.exr: not a readable OpenEXR file"):
        read_exr_lightfield(exr_folder)


def test_exr_missing_channel(exr_folder):
    path = exr_folder / "frame0000_cam002.exr"
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {n: np.array(c.pixels) for n, c in f.channels().items() if n != "Z"}
    del header["channels"]
    OpenEXR.File(header, channels).write(str(path))
    with pytest.raises(FormatError, match=r"frame0000_cam002\.exr: missing channel\(s\) Z; the file has 1 part: #0 \['B', 'G', 'R'\]"):
        read_exr_lightfield(exr_folder)


def test_exr_header_disagrees(exr_folder):
    path = exr_folder / "frame0001_cam000.exr"
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {n: np.array(c.pixels) for n, c in f.channels().items()}
    del header["channels"]
    header["froxwarp.frameRate"] = "30.0"
    OpenEXR.File(header, channels).write(str(path))
    with pytest.raises(FormatError, match=r"frame0001_cam000\.exr: header froxwarp\.frameRate differs"):
        read_exr_lightfield(exr_folder)


def test_exr_view_size_mismatch(exr_folder):
    path = exr_folder / "frame0000_cam005.exr"
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {n: np.ascontiguousarray(np.array(c.pixels)[:-1]) for n, c in f.channels().items()}
    for key in ("channels", "dataWindow", "displayWindow"):
        del header[key]
    OpenEXR.File(header, channels).write(str(path))
    with pytest.raises(FormatError, match=rf"frame0000_cam005\.exr: channel R is {W}x{H - 1} px but the cameras are"):
        read_exr_lightfield(exr_folder)


def test_exr_view_outside_light_field(exr_folder):
    shutil.copy(exr_folder / "frame0000_cam000.exr", exr_folder / "frame0002_cam000.exr")
    with pytest.raises(FormatError, match=r"frame0002_cam000\.exr: lies outside the light field of 2 frame"):
        read_exr_lightfield(exr_folder)


def test_exr_not_froxwarp(tmp_path):
    z = np.ones((H, W), np.float32)
    OpenEXR.File({}, {"R": z, "G": z, "B": z, "Z": z}).write(str(tmp_path / "frame0000_cam000.exr"))
    with pytest.raises(FormatError, match="not a froxwarp light-field view.*lightfield_from_exr_views"):
        read_exr_lightfield(tmp_path)


# ================================================================================================
# OpenEXR: Blender layouts
# ================================================================================================


def blender_view(rng, *, background=1e10):
    color = rng.uniform(0, 2, size=(H, W, 3)).astype(np.float16)
    depth = rng.uniform(0.5, 10, size=(H, W)).astype(np.float32)
    depth[0, :5] = background
    return color, depth


def write_channels(path, channels):
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION},
                 {k: np.ascontiguousarray(v) for k, v in channels.items()}).write(str(path))


def layout(name, color, depth):
    alpha = np.ones(depth.shape, np.float16)
    if name == "single":
        return {"R": color[..., 0], "G": color[..., 1], "B": color[..., 2], "A": alpha, "Z": depth}
    if name == "multilayer":
        return {
            "ViewLayer.Combined.R": color[..., 0], "ViewLayer.Combined.G": color[..., 1],
            "ViewLayer.Combined.B": color[..., 2], "ViewLayer.Combined.A": alpha,
            "ViewLayer.Depth.Z": depth, "ViewLayer.Mist.Z": depth / 100, "ViewLayer.Normal.X": depth,
        }
    assert name == "compositor"
    return {"Image.R": color[..., 0], "Image.G": color[..., 1], "Image.B": color[..., 2], "Image.A": alpha,
            "Depth.V": depth}


@pytest.mark.parametrize("name", ["single", "multilayer", "compositor"])
def test_blender_layouts(tmp_path, name):
    color, depth = blender_view(np.random.default_rng(2))
    path = tmp_path / f"{name}.exr"
    write_channels(path, layout(name, color, depth))
    c, d = read_exr_view(path)
    assert c.dtype == np.float32 and d.dtype == np.float32
    np.testing.assert_array_equal(c, color.astype(np.float32))
    expected = depth.copy()
    expected[0, :5] = np.inf
    np.testing.assert_array_equal(d, expected)


def test_blender_explicit_channels_and_background(tmp_path):
    color, depth = blender_view(np.random.default_rng(3), background=5e8)
    path = tmp_path / "v.exr"
    channels = layout("multilayer", color, depth)
    channels["Other.R"], channels["Other.G"], channels["Other.B"] = (np.zeros((H, W), np.float16),) * 3
    write_channels(path, channels)
    c, _ = read_exr_view(path)  # <layer>.Combined. outranks other prefixes
    np.testing.assert_array_equal(c, color.astype(np.float32))
    c, d = read_exr_view(path, color_channels=("Other.R", "Other.G", "Other.B"), depth_channel="ViewLayer.Mist.Z",
                         background_depth=np.inf)
    assert not c.any()
    np.testing.assert_array_equal(d, depth / 100)
    _, d = read_exr_view(path, background_depth=1e8)
    assert np.isposinf(d[0, :5]).all() and np.isfinite(d[1:]).all()


def test_blender_missing_and_ambiguous_channels(tmp_path):
    color, depth = blender_view(np.random.default_rng(4))
    path = tmp_path / "nodepth.exr"
    write_channels(path, {"R": color[..., 0], "G": color[..., 1], "B": color[..., 2], "Mist.Z": depth})
    with pytest.raises(FormatError, match=r"nodepth\.exr: no depth channel found; the file has 1 part: "
                                          r"#0 \['B', 'G', 'Mist\.Z', 'R'\]"):
        read_exr_view(path)
    path = tmp_path / "nocolor.exr"
    write_channels(path, {"R": color[..., 0], "G": color[..., 1], "Z": depth})
    with pytest.raises(FormatError, match=r"nocolor\.exr: no colour channel found; the file has 1 part: "
                                          r"#0 \['G', 'R', 'Z'\]"):
        read_exr_view(path)
    path = tmp_path / "two.exr"
    write_channels(path, {f"{L}.{c}": color[..., i] for L in ("Left", "Right") for i, c in enumerate("RGB")}
                   | {"Left.Depth.Z": depth, "Right.Depth.Z": depth})
    with pytest.raises(FormatError, match=r"two\.exr: ambiguous colour channels \['Left\.', 'Right\.'\]; "
                                          r"choose one with color_channels="):
        read_exr_view(path)
    with pytest.raises(FormatError, match=r"ambiguous depth channels.*depth_channel="):
        read_exr_view(path, color_channels=("Left.R", "Left.G", "Left.B"))
    with pytest.raises(FormatError, match=r"two\.exr: missing channel 'Left\.Z' \(depth_channel=\)"):
        read_exr_view(path, color_channels=("Left.R", "Left.G", "Left.B"), depth_channel="Left.Z")
    with pytest.raises(FileNotFoundError):
        read_exr_view(tmp_path / "absent.exr")


def test_lightfield_from_blender_folder_and_lists(tmp_path):
    cams = CameraArray(3, 4, spacing=0.05, width=W, height=H, fx=30.0)
    rng = np.random.default_rng(5)
    folder = tmp_path / "renders"
    folder.mkdir()
    depths = []
    for k in range(len(cams)):
        color, depth = blender_view(rng)
        color[:] = k / 16  # camera index encoded in the colour
        write_channels(folder / f"cam{k}.exr", layout("multilayer", color, depth))
        depths.append(depth)
    lf = lightfield_from_exr_views(folder, cams, frame_rate=25.0, name="blender")
    assert lf.color.shape == (1, 12, H, W, 3) and lf.frame_rate == 25.0 and lf.name == "blender"
    np.testing.assert_array_equal(lf.color[0, :, 0, 0, 0], np.arange(12) / 16)  # cam2 before cam10
    assert np.isposinf(lf.depth[0, :, 0, :5]).all()
    np.testing.assert_array_equal(lf.depth[0, :, 1:], np.stack(depths)[:, 1:])
    files = [folder / f"cam{k}.exr" for k in range(12)]
    video = lightfield_from_exr_views([files, files[::-1]], cams)
    assert video.num_frames == 2
    np.testing.assert_array_equal(video.color[1], video.color[0, ::-1])
    with pytest.raises(FormatError, match="frame 0 lists 11 EXR files but the camera array has 12"):
        lightfield_from_exr_views(files[:11], cams)
    (folder / "cam11.exr").unlink()
    with pytest.raises(FormatError, match=r"renders: holds 11 \.exr files but the camera array has 12"):
        lightfield_from_exr_views(folder, cams)
    small = CameraArray(3, 4, spacing=0.05, width=W - 1, height=H, fx=30.0)
    with pytest.raises(FormatError, match=rf"cam0\.exr: image is {W}x{H} px but camera 0 expects {W - 1}x{H}"):
        lightfield_from_exr_views(files, small)


# ================================================================================================
# HCI
# ================================================================================================


def test_hci_round_trip_unshifted(tmp_path):
    lf = make_lf(name="unshifted")
    write_hci(tmp_path, lf)
    cfg = configparser.ConfigParser()
    cfg.read(tmp_path / "parameters.cfg")
    assert cfg["extrinsics"]["focus_distance_m"] == "inf" and float(cfg["extrinsics"]["offset"]) == 0.0
    for name in ("input_Cam008.png", "gt_depth_lowres_Cam008.pfm", "gt_disp_lowres_Cam008.pfm",
                 "gt_depth_lowres.pfm", "gt_disp_lowres.pfm"):
        assert (tmp_path / name).is_file(), name
    centre_disp = read_pfm(tmp_path / "gt_disp_lowres.pfm")
    np.testing.assert_array_equal(centre_disp, read_pfm(tmp_path / "gt_disp_lowres_Cam004.pfm"))
    assert read_pfm(tmp_path / "gt_depth_lowres_Cam000.pfm")[0, 0] == np.float32(1e11)
    back = read_hci(tmp_path, frame_rate=12.0)
    assert back.name == "unshifted" and back.frame_rate == 12.0
    assert_cameras_close(back.cameras, lf.cameras)
    np.testing.assert_allclose(back.cameras.spacing, lf.cameras.spacing, rtol=1e-12)
    assert back.cameras.pixel_pitch_m == pytest.approx(35e-3 / W) and back.cameras.focal_length_m > 0
    np.testing.assert_array_equal(back.color, lf.color)
    assert_depth_equal(back.depth, lf.depth)


def test_hci_round_trip_shifted_sensors(tmp_path):
    cams = shifted_cameras(focus=2.5)
    cams = CameraArray(3, 3, spacing=0.05, width=W, height=H, fx=cams.fx, cx=cams.cx, cy=cams.cy,
                       pixel_pitch_m=5e-6, focal_length_m=30 * 5e-6)
    lf = make_lf(cameras=cams)
    write_hci(tmp_path, lf)
    cfg = configparser.ConfigParser()
    cfg.read(tmp_path / "parameters.cfg")
    assert float(cfg["extrinsics"]["focus_distance_m"]) == pytest.approx(2.5, rel=1e-12)
    assert float(cfg["intrinsics"]["sensor_size_mm"]) == pytest.approx(5e-3 * W)
    back = read_hci(tmp_path)
    assert_cameras_close(back.cameras, cams)
    assert back.cameras.pixel_pitch_m == pytest.approx(5e-6, rel=1e-12)
    assert back.cameras.focal_length_m == pytest.approx(30 * 5e-6, rel=1e-12)
    np.testing.assert_array_equal(back.color, lf.color)
    np.testing.assert_allclose(back.depth, lf.depth, rtol=1e-6)  # inf and NaN in the same places
    # without the depth maps, the disparity maps alone give the depth back
    for p in tmp_path.glob("gt_depth_lowres*.pfm"):
        p.unlink()
    from_disp = read_hci(tmp_path)
    np.testing.assert_allclose(from_disp.depth, lf.depth, rtol=1e-5)


def test_hci_write_focus_distance_and_limits(tmp_path):
    lf = make_lf()
    write_hci(tmp_path / "a", lf, focus_distance_m=1e12)  # a finite stand-in for inf: accepted
    assert_cameras_close(read_hci(tmp_path / "a").cameras, lf.cameras)
    with pytest.raises(ValueError, match="focus_distance_m = 3.0 disagrees with the principal points.*imply inf"):
        write_hci(tmp_path / "b", lf, focus_distance_m=3.0)
    with pytest.raises(ValueError, match="one frame"):
        write_hci(tmp_path / "c", make_lf(frames=2))
    with pytest.raises(ValueError, match="trigger offsets"):
        write_hci(tmp_path / "c", make_lf(cameras=lf.cameras.subframe_columns()))
    odd = CameraArray(3, 3, spacing=0.05, width=W, height=H, fx=30.0, cx=np.linspace(10, 12, 9))
    with pytest.raises(ValueError, match="not HCI shifted sensors"):
        write_hci(tmp_path / "c", make_lf(cameras=odd))
    with pytest.raises(ValueError, match="equal x and y camera spacing"):
        write_hci(tmp_path / "c", make_lf(cameras=CameraArray(3, 3, spacing=(0.05, 0.06), width=W, height=H, fx=30.0)))
    with pytest.raises(ValueError, match="one focal length"):
        write_hci(tmp_path / "c", make_lf(cameras=CameraArray(3, 3, width=W, height=H, fx=np.linspace(30, 31, 9))))


def test_hci_float_colour_is_quantised(tmp_path):
    lf = make_lf(dtype=np.float32)
    write_hci(tmp_path, lf)
    back = read_hci(tmp_path)
    np.testing.assert_array_equal(back.color, np.rint(np.clip(lf.color, 0, 1) * 255).astype(np.uint8))


# -- a hand-written HCI folder with disparity maps only -------------------------------------------

FOCUS_M, BASELINE_MM, FOCAL_MM, SENSOR_MM = 2.0, 50.0, 50.0, 36.0
F_PX = FOCAL_MM * max(W, H) / SENSOR_MM


def write_cfg(folder, **overrides):
    values = {
        "intrinsics": {"focal_length_mm": FOCAL_MM, "image_resolution_x_px": W, "image_resolution_y_px": H,
                       "sensor_size_mm": SENSOR_MM, "fstop": 100.0},
        "extrinsics": {"num_cams_x": 3, "num_cams_y": 3, "baseline_mm": BASELINE_MM, "focus_distance_m": FOCUS_M,
                       "center_cam_x_m": 0.0, "center_cam_y_m": 0.0, "center_cam_z_m": 0.0},
        "meta": {"scene": "handmade", "disp_min": -1.0, "disp_max": 1.0},
    }
    for key, value in overrides.items():
        section = next(s for s in values if key in values[s])
        if value is None:
            del values[section][key]
        else:
            values[section][key] = value
    text = "\n".join(f"[{s}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for s, kv in values.items())
    (folder / "parameters.cfg").write_text(text)


@pytest.fixture
def hci_folder(tmp_path):
    """3×3 views at 24×16 px with colour and disparity maps only; returns (folder, true depth (9, H, W))."""
    folder = tmp_path / "handmade"
    folder.mkdir()
    write_cfg(folder)
    rng = np.random.default_rng(7)
    depth = rng.uniform(0.8, 9.0, size=(9, H, W))
    depth[:, 0, :4] = np.inf
    disp = depth_to_disparity(depth, baseline_m=BASELINE_MM / 1000, focal_length_px=F_PX, focus_distance_m=FOCUS_M)
    for k in range(9):
        Image.fromarray(rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)).save(folder / f"input_Cam{k:03d}.png")
        write_pfm(folder / f"gt_disp_lowres_Cam{k:03d}.pfm", disp[k], little_endian=k % 2 == 0)
    return folder, depth


def test_hci_disparity_only(hci_folder):
    folder, depth = hci_folder
    lf = read_hci(folder)
    assert lf.name == "handmade" and lf.color.dtype == np.uint8
    np.testing.assert_array_equal(lf.color[0, 5], np.asarray(Image.open(folder / "input_Cam005.png")))
    assert np.isposinf(lf.depth[0, :, 0, :4]).all()
    np.testing.assert_allclose(lf.depth[0], depth, rtol=1e-4)
    cams = lf.cameras
    assert cams.fx[0] == pytest.approx(F_PX) and np.allclose(cams.spacing, BASELINE_MM / 1000)
    assert cams.pixel_pitch_m == pytest.approx(SENSOR_MM / 1000 / W) and cams.focal_length_m == FOCAL_MM / 1000
    # Shifted sensors: a point on the focus plane projects to the same pixel in every view ...
    point = np.array([0.13, -0.07, FOCUS_M])
    pixels = np.array([cam.project(point)[0] for cam in cams])
    np.testing.assert_allclose(pixels, np.broadcast_to(pixels[4], pixels.shape), atol=1e-9)
    # ... and a centre pixel (x, y) with disparity d appears in view (i, j) at (x − d(j−jc), y − d(i−ic)).
    centre = cams[4]
    kw = dict(baseline_m=BASELINE_MM / 1000, focal_length_px=F_PX, focus_distance_m=FOCUS_M)
    for z in (0.9, 1.4, 6.0):
        d = depth_to_disparity(np.array(z), **kw)
        xy = np.array([7.0, 5.0])
        world = centre.back_project(xy, np.array(z))
        for k, cam in enumerate(cams):
            i, j = cams.row_col(k)
            expected = xy - float(d) * np.array([j - 1, i - 1])
            np.testing.assert_allclose(cam.project(world)[0], expected, atol=1e-5)
            assert (float(d) > 0) == (z < FOCUS_M)  # positive disparity = nearer than the focus plane


def test_hci_centre_view_files_and_infinite_focus(hci_folder):
    folder, depth = hci_folder
    (folder / "gt_disp_lowres_Cam004.pfm").unlink()
    write_pfm(folder / "gt_depth_lowres.pfm", np.where(np.isinf(depth[4]), 1e11, depth[4]))
    lf = read_hci(folder)
    np.testing.assert_allclose(lf.depth[0, 4], depth[4], rtol=1e-6)
    write_cfg(folder, focus_distance_m=0)  # the HCI Blender add-on's spelling of infinity
    cams = read_hci(folder).cameras
    np.testing.assert_array_equal(cams.cx, (W - 1) / 2)
    np.testing.assert_array_equal(cams.cy, (H - 1) / 2)


def test_disparity_depth_conversions():
    kw = dict(baseline_m=0.05, focal_length_px=40.0, focus_distance_m=3.0)
    z = np.array([0.5, 3.0, 50.0, np.inf, np.nan, 0.0, -1.0])
    d = depth_to_disparity(z, **kw)
    assert d.dtype == np.float32 and d[1] == 0 and d[0] > 0 > d[2]
    assert d[3] == np.float32(-0.05 * 40 / 3) and np.isnan(d[4:]).all()
    back = disparity_to_depth(d, **kw)
    np.testing.assert_allclose(back[:3], z[:3], rtol=1e-5)
    assert np.isposinf(back[3]) and np.isnan(back[4:]).all()
    assert np.isnan(disparity_to_depth(np.array([-1.0]), **kw)[0])  # beyond infinity: invalid
    kw["focus_distance_m"] = np.inf
    assert np.isposinf(disparity_to_depth(np.array([0.0]), **kw)[0])
    assert depth_to_disparity(np.array([np.inf]), **kw)[0] == 0


# -- broken HCI folders ------------------------------------------------------------------------------


def test_hci_missing_parameters(tmp_path):
    with pytest.raises(FileNotFoundError, match="parameters.cfg"):
        read_hci(tmp_path)


@pytest.mark.parametrize(
    "override, what",
    [
        ({"baseline_mm": None}, r"missing key \[extrinsics\] baseline_mm"),
        ({"sensor_size_mm": None}, r"missing key \[intrinsics\] sensor_size_mm"),
        ({"focal_length_mm": "fifty"}, r"\[intrinsics\] focal_length_mm = 'fifty' is not a number"),
        ({"num_cams_x": 0}, r"num_cams_x = 0 must be >= 1"),
        ({"focus_distance_m": -1.0}, r"focus_distance_m = -1.0 must be positive"),
        ({"baseline_mm": 0.0}, r"baseline_mm = 0.0 must be positive"),
    ],
)
def test_hci_broken_parameters(hci_folder, override, what):
    folder, _ = hci_folder
    write_cfg(folder, **override)
    with pytest.raises(FormatError, match=r"parameters\.cfg: " + what):
        read_hci(folder)


def test_hci_not_ini(hci_folder):
    folder, _ = hci_folder
    (folder / "parameters.cfg").write_text("focal_length_mm = 50\n")
    with pytest.raises(FormatError, match=r"parameters\.cfg: not a valid INI file"):
        read_hci(folder)


def test_hci_size_mismatch(hci_folder):
    folder, _ = hci_folder
    write_cfg(folder, image_resolution_x_px=W + 1)
    with pytest.raises(FormatError, match=rf"input_Cam000\.png: image is {W}x{H} px but parameters\.cfg says {W + 1}x"):
        read_hci(folder)
    write_cfg(folder)
    write_pfm(folder / "gt_disp_lowres_Cam003.pfm", np.zeros((H, W - 2), np.float32))
    with pytest.raises(FormatError, match=rf"gt_disp_lowres_Cam003\.pfm: map is {W - 2}x{H} px but parameters\.cfg"):
        read_hci(folder)
    write_pfm(folder / "gt_disp_lowres_Cam003.pfm", np.zeros((H, W, 3), np.float32))
    with pytest.raises(FormatError, match=r"gt_disp_lowres_Cam003\.pfm: expected a one-channel \(Pf\) map"):
        read_hci(folder)


def test_hci_missing_files(hci_folder):
    folder, _ = hci_folder
    (folder / "gt_disp_lowres_Cam006.pfm").unlink()
    with pytest.raises(FileNotFoundError, match="no depth for camera 6: none of gt_depth_lowres_Cam006.pfm, "
                                                "gt_disp_lowres_Cam006.pfm exists"):
        read_hci(folder)
    (folder / "input_Cam002.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"input_Cam002\.png: missing input view"):
        read_hci(folder)


def test_hci_broken_files(hci_folder):
    folder, _ = hci_folder
    png = folder / "input_Cam001.png"
    data = png.read_bytes()
    png.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match=r"input_Cam001\.png: not a readable PNG image"):
        read_hci(folder)
    png.write_bytes(b"\x89PNX" + data[4:])
    with pytest.raises(FormatError, match=r"input_Cam001\.png: not a readable PNG image"):
        read_hci(folder)
    png.write_bytes(data)
    pfm = folder / "gt_disp_lowres_Cam007.pfm"
    pfm.write_bytes(pfm.read_bytes()[:-3])
    with pytest.raises(FormatError, match=r"gt_disp_lowres_Cam007\.pfm: truncated PFM"):
        read_hci(folder)


def test_hci_views_beyond_grid(hci_folder):
    folder, _ = hci_folder
    shutil.copy(folder / "input_Cam000.png", folder / "input_Cam009.png")
    with pytest.raises(FormatError, match=r"parameters\.cfg: num_cams_x = 3, num_cams_y = 3 declare 9 cameras but .* holds 10 input view\(s\), "
                                          r"input_Cam000\.png \.\. input_Cam009\.png"):
        read_hci(folder)
