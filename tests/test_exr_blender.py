"""EXR views as Blender writes them: Blender 5 multi-part files, Blender 4 multilayer, single-layer and
compositor File Output sockets; label passes; the froxwarp layout with labels and colour encoding; one-line
errors that list every part."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import OpenEXR
import pytest

from froxwarp import CameraArray, LightField
from froxwarp.io import (
    FormatError,
    lightfield_from_exr_views,
    read_exr_lightfield,
    read_exr_passes,
    read_exr_view,
    read_hci,
    write_exr_lightfield,
    write_hci,
)

W, H = 12, 8
BACKGROUND = np.float32(1e10)  # Blender's "no surface" depth


def _header() -> dict:
    return {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}


def write_parts(path, parts: list[tuple[str, dict]]) -> None:
    """A multi-part EXR: one part per (name, channels); arrays made contiguous (OpenEXR needs it)."""
    OpenEXR.File([OpenEXR.Part(_header(), {c: np.ascontiguousarray(v) for c, v in channels.items()}, name=name)
                  for name, channels in parts]).write(str(path))


def write_single(path, channels: dict) -> None:
    OpenEXR.File(_header(), {c: np.ascontiguousarray(v) for c, v in channels.items()}).write(str(path))


def make_view(seed: int):
    """(colour (H, W, 3) half, linear and partly HDR; depth (H, W) float32 with Blender's 1e10 background;
    object index (H, W) float32 whole numbers, as Blender stores it)."""
    rng = np.random.default_rng(seed)
    color = rng.uniform(0.0, 2.0, size=(H, W, 3)).astype(np.float16)
    depth = rng.uniform(0.5, 10.0, size=(H, W)).astype(np.float32)
    depth[0, :4] = BACKGROUND
    index = rng.integers(0, 7, size=(H, W)).astype(np.float32)
    index[0, :4] = 0.0  # background: no object
    return color, depth, index


def blender5_parts(color, depth, index, *, layer="ViewLayer", qualified=True, normal=True) -> list[tuple[str, dict]]:
    """The parts Blender 5 writes for Combined + Depth + Object Index (+ Normal): one part per pass."""
    def name(pas, ch):
        return f"{layer}.{pas}.{ch}" if qualified else ch

    alpha = np.ones((H, W), np.float16)
    parts = [
        (f"{layer}.Combined", {name("Combined", c): color[..., i] for i, c in enumerate("RGB")}
         | {name("Combined", "A"): alpha}),
        (f"{layer}.Depth", {name("Depth", "Z"): depth}),
        (f"{layer}.Object Index", {name("Object Index", "X"): index}),
    ]
    if normal:  # a vector pass with a Z channel that must not be taken for depth
        parts.append((f"{layer}.Normal", {name("Normal", c): np.full((H, W), 0.5, np.float32) for c in "XYZ"}))
    return parts


def write_blender5(path, color, depth, index, **kw) -> None:
    write_parts(path, blender5_parts(color, depth, index, **kw))


def expected_depth(depth):
    out = depth.copy()
    out[out >= 1e9] = np.inf
    return out


# -- Blender 5: multi-part --------------------------------------------------------------------------


def test_blender5_multipart(tmp_path):
    color, depth, index = make_view(1)
    path = tmp_path / "cam000.exr"
    write_blender5(path, color, depth, index)
    view = read_exr_passes(path)
    assert view.color.dtype == np.float32 and view.depth.dtype == np.float32 and view.labels.dtype == np.int32
    np.testing.assert_array_equal(view.color, color.astype(np.float32))  # linear, HDR values kept
    assert view.color.max() > 1.0
    np.testing.assert_array_equal(view.depth, expected_depth(depth))
    assert np.isposinf(view.depth[0, :4]).all()
    np.testing.assert_array_equal(view.labels, index.astype(np.int32))
    assert view.color_channels == ("ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B")
    assert view.depth_channel == "ViewLayer.Depth.Z"
    assert view.label_channel == "ViewLayer.Object Index.X"
    c, d = read_exr_view(path)  # the old two-tuple API reads every part too
    np.testing.assert_array_equal(c, view.color)
    np.testing.assert_array_equal(d, view.depth)
    assert read_exr_passes(path, labels=None).labels is None


def test_blender5_channel_names_repeated_across_parts(tmp_path):
    """Parts holding plain R, G, B / Z / X: names are qualified by their part, so repeats stay apart."""
    color, depth, index = make_view(2)
    path = tmp_path / "plain.exr"
    write_blender5(path, color, depth, index, qualified=False)  # X and Z occur in two parts each
    view = read_exr_passes(path)
    np.testing.assert_array_equal(view.color, color.astype(np.float32))
    np.testing.assert_array_equal(view.depth, expected_depth(depth))  # Depth.Z, not Normal.Z
    np.testing.assert_array_equal(view.labels, index.astype(np.int32))
    assert view.depth_channel == "ViewLayer.Depth.Z" and view.label_channel == "ViewLayer.Object Index.X"
    # an explicit name: qualified, or a stored name found in one part only
    assert read_exr_passes(path, depth_channel="ViewLayer.Normal.Z").depth_channel == "ViewLayer.Normal.Z"
    assert read_exr_passes(path, color_channels=("R", "G", "B")).color_channels[0] == "ViewLayer.Combined.R"
    with pytest.raises(FormatError, match=r"plain\.exr: channel 'Z' \(depth_channel=\) is in several parts "
                                          r"\['ViewLayer\.Depth\.Z', 'ViewLayer\.Normal\.Z'\]"):
        read_exr_passes(path, depth_channel="Z")


def test_blender5_errors_list_every_part(tmp_path):
    color, depth, index = make_view(3)
    path = tmp_path / "nodepth.exr"
    parts = [p for p in blender5_parts(color, depth, index) if p[0] != "ViewLayer.Depth"]
    write_parts(path, parts)
    with pytest.raises(FormatError) as err:
        read_exr_view(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.endswith(
        "nodepth.exr: no depth channel found; the file has 3 parts: "
        "#0 'ViewLayer.Combined' ['ViewLayer.Combined.A', 'ViewLayer.Combined.B', 'ViewLayer.Combined.G', "
        "'ViewLayer.Combined.R']; #1 'ViewLayer.Object Index' ['ViewLayer.Object Index.X']; "
        "#2 'ViewLayer.Normal' ['ViewLayer.Normal.X', 'ViewLayer.Normal.Y', 'ViewLayer.Normal.Z']")
    with pytest.raises(FormatError, match=r"missing channel 'ViewLayer\.Depth\.Z' \(depth_channel=\); the file has "
                                          r"3 parts: #0 'ViewLayer\.Combined' .*#2 'ViewLayer\.Normal'"):
        read_exr_view(path, depth_channel="ViewLayer.Depth.Z")
    # a requested label pass that is absent
    path = tmp_path / "noindex.exr"
    write_parts(path, [p for p in blender5_parts(color, depth, index) if p[0] != "ViewLayer.Object Index"])
    assert read_exr_passes(path).labels is None  # "auto": optional
    with pytest.raises(FormatError, match=r"noindex\.exr: no material_index channel found \(a pass named IndexMA or "
                                          r"Material Index\); the file has 3 parts: #0 'ViewLayer\.Combined'"):
        read_exr_passes(path, labels="material_index")


def test_two_view_layers_are_ambiguous(tmp_path):
    color, depth, index = make_view(4)
    path = tmp_path / "layers.exr"
    write_parts(path, blender5_parts(color, depth, index, layer="Front", normal=False)
                + blender5_parts(color * 0, depth, index + 1, layer="Back", normal=False))
    with pytest.raises(FormatError, match=r"layers\.exr: ambiguous colour channels \['Back\.Combined\.', "
                                          r"'Front\.Combined\.'\]; choose one with color_channels="):
        read_exr_passes(path)
    with pytest.raises(FormatError, match=r"ambiguous depth channels \['Back\.Depth\.Z', 'Front\.Depth\.Z'\]"):
        read_exr_passes(path, color_channels=[f"Front.Combined.{c}" for c in "RGB"])
    with pytest.raises(FormatError, match=r"ambiguous object_index channels .*label_channel="):
        read_exr_passes(path, color_channels=[f"Front.Combined.{c}" for c in "RGB"], depth_channel="Front.Depth.Z")
    view = read_exr_passes(path, color_channels=[f"Back.Combined.{c}" for c in "RGB"], depth_channel="Back.Depth.Z",
                           label_channel="Back.Object Index.X")
    assert not view.color.any()
    np.testing.assert_array_equal(view.labels, index.astype(np.int32) + 1)


def test_damaged_part_is_an_error(tmp_path):
    color, depth, index = make_view(5)
    path = tmp_path / "cut.exr"
    write_blender5(path, color, depth, index)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 40])  # the pixels of the last parts are cut short
    with pytest.raises(FormatError, match=r"cut\.exr: not a readable OpenEXR file \(the pixels of part #2 "
                                          r"'ViewLayer\.Object Index' are damaged or truncated\)"):
        read_exr_passes(path)


# -- Blender 4, single layer, File Output ---------------------------------------------------------------


def test_blender4_single_part_multilayer(tmp_path):
    color, depth, index = make_view(6)
    material = index * 2 + 1
    path = tmp_path / "b4.exr"
    write_single(path, {f"ViewLayer.Combined.{c}": color[..., i] for i, c in enumerate("RGB")}
                 | {"ViewLayer.Combined.A": np.ones((H, W), np.float16), "ViewLayer.Depth.Z": depth,
                    "ViewLayer.IndexOB.X": index, "ViewLayer.IndexMA.X": material,
                    "ViewLayer.Normal.Z": depth * 0})
    view = read_exr_passes(path)  # auto: the object index wins over the material index
    np.testing.assert_array_equal(view.labels, index.astype(np.int32))
    np.testing.assert_array_equal(view.depth, expected_depth(depth))
    view = read_exr_passes(path, labels="material_index")
    assert view.label_channel == "ViewLayer.IndexMA.X"
    np.testing.assert_array_equal(view.labels, material.astype(np.int32))


def test_single_layer_and_file_output_sockets(tmp_path):
    color, depth, index = make_view(7)
    path = tmp_path / "single.exr"
    write_single(path, {c: color[..., i] for i, c in enumerate("RGB")}
                 | {"A": np.ones((H, W), np.float16), "Z": depth})
    view = read_exr_passes(path)
    assert view.labels is None and view.depth_channel == "Z" and view.color_channels == ("R", "G", "B")
    np.testing.assert_array_equal(view.depth, expected_depth(depth))
    path = tmp_path / "sockets.exr"
    write_single(path, {f"Image.{c}": color[..., i] for i, c in enumerate("RGBA") if c != "A"}
                 | {"Depth.V": depth, "IndexOB.V": index})
    view = read_exr_passes(path)
    assert view.depth_channel == "Depth.V" and view.label_channel == "IndexOB.V"
    np.testing.assert_array_equal(view.color, color.astype(np.float32))
    np.testing.assert_array_equal(view.labels, index.astype(np.int32))


def test_labels_must_be_whole_numbers(tmp_path):
    color, depth, index = make_view(8)
    index[3, 5] = 2.5  # e.g. a filtered (anti-aliased) index pass
    path = tmp_path / "soft.exr"
    write_blender5(path, color, depth, index)
    with pytest.raises(FormatError, match=r"soft\.exr: label channel 'ViewLayer\.Object Index\.X' holds 2\.5 at "
                                          r"pixel \(u=5, v=3\); labels must be whole numbers"):
        read_exr_passes(path)
    index[3, 5] = np.nan
    write_blender5(path, color, depth, index)
    with pytest.raises(FormatError, match=r"holds nan at pixel \(u=5, v=3\)"):
        read_exr_passes(path)
    assert read_exr_passes(path, labels=None).labels is None


# -- light fields from Blender views --------------------------------------------------------------------


def test_lightfield_from_blender5_folder(tmp_path):
    cams = CameraArray(2, 3, spacing=0.05, width=W, height=H, fx=20.0)
    folder = tmp_path / "renders"
    folder.mkdir()
    views = [make_view(10 + k) for k in range(len(cams))]
    for k, (color, depth, index) in enumerate(views):
        write_blender5(folder / f"cam{k}.exr", color, depth, index)
    lf = lightfield_from_exr_views(folder, cams, name="b5")
    assert lf.color_encoding == "linear" and lf.labels.shape == (1, 6, H, W) and lf.labels.dtype == np.int32
    np.testing.assert_array_equal(lf.labels[0], np.stack([v[2] for v in views]).astype(np.int32))
    np.testing.assert_array_equal(lf.depth[0], np.stack([expected_depth(v[1]) for v in views]))
    assert lightfield_from_exr_views(folder, cams, labels=None).labels is None
    assert lightfield_from_exr_views(folder, cams, color_encoding="srgb").color_encoding == "srgb"
    # the first view fixes the passes: a later view without the object-index part is an error
    color, depth, index = views[4]
    write_parts(folder / "cam4.exr", [p for p in blender5_parts(color, depth, index) if "Index" not in p[0]])
    with pytest.raises(FormatError, match=r"cam4\.exr: missing channel 'ViewLayer\.Object Index\.X' "
                                          r"\(label_channel=\); the file has 3 parts"):
        lightfield_from_exr_views(folder, cams)
    # a video: one subfolder of views per frame
    for t in range(2):
        (tmp_path / "video" / f"frame{t}").mkdir(parents=True)
        for k, (color, depth, index) in enumerate(views):
            write_blender5(tmp_path / "video" / f"frame{t}" / f"cam{k}.exr", color, depth, index + t)
    video = lightfield_from_exr_views(tmp_path / "video", cams)
    assert video.num_frames == 2
    np.testing.assert_array_equal(video.labels[1], video.labels[0] + 1)


# -- froxwarp layout: labels and encoding survive ----------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.uint8, np.float16, np.float32])
def test_froxwarp_layout_keeps_labels_and_encoding(tmp_path, dtype):
    cams = CameraArray(2, 2, spacing=0.05, width=W, height=H, fx=20.0)
    rng = np.random.default_rng(20)
    shape = (2, 4, H, W)
    color = (rng.integers(0, 256, size=(*shape, 3)).astype(np.uint8) if dtype == np.uint8
             else rng.uniform(0, 1.5, size=(*shape, 3)).astype(dtype))
    depth = rng.uniform(0.5, 5.0, size=shape).astype(np.float32)
    labels = rng.integers(-3, 2**31 - 1, size=shape, dtype=np.int64).astype(np.int32)
    labels[0, 0, 0, 0] = np.iinfo(np.int32).min  # negative labels survive the UINT channel bit for bit
    encoding = "linear" if dtype == np.uint8 else "srgb"  # the non-default encoding, to see it is stored
    lf = LightField(cams, color, depth, labels=labels, color_encoding=encoding)
    write_exr_lightfield(tmp_path, lf)
    back = read_exr_lightfield(tmp_path)
    assert back.color_encoding == encoding and back.color.dtype == dtype
    np.testing.assert_array_equal(back.labels, labels)
    np.testing.assert_array_equal(back.color, color)
    # without labels: none come back
    write_exr_lightfield(tmp_path, LightField(cams, color, depth, color_encoding=encoding), overwrite=True)
    assert read_exr_lightfield(tmp_path).labels is None


def _rewrite_header(path, drop: str = "", **attrs) -> None:
    with OpenEXR.File(str(path), separate_channels=True) as f:
        header = dict(f.header())
        channels = {n: np.array(c.pixels) for n, c in f.channels().items()}
    del header["channels"]
    header.pop(drop, None)
    header.update(attrs)
    OpenEXR.File(header, channels).write(str(path))


@pytest.mark.parametrize(("dtype", "default"), [(np.uint8, "srgb"), (np.float32, "linear")])
def test_froxwarp_layout_without_encoding_attribute(tmp_path, dtype, default):
    """Files written before froxwarp.colorEncoding existed: uint8 colour is sRGB, float colour linear."""
    cams = CameraArray(1, 2, spacing=0.05, width=W, height=H, fx=20.0)
    color = np.zeros((2, H, W, 3), dtype=dtype)
    lf = LightField(cams, color, np.ones((2, H, W), np.float32), color_encoding="linear" if default == "srgb" else "srgb")
    for path in write_exr_lightfield(tmp_path, lf):
        _rewrite_header(path, drop="froxwarp.colorEncoding")
    assert read_exr_lightfield(tmp_path).color_encoding == default


def test_froxwarp_layout_label_and_encoding_errors(tmp_path):
    cams = CameraArray(1, 2, spacing=0.05, width=W, height=H, fx=20.0)
    lf = LightField(cams, np.zeros((2, H, W, 3), np.uint8), np.ones((2, H, W), np.float32),
                    labels=np.ones((2, H, W), np.int32))
    paths = write_exr_lightfield(tmp_path, lf)
    _rewrite_header(paths[0], **{"froxwarp.colorEncoding": "acescg"})
    with pytest.raises(FormatError, match=r"frame0000_cam000\.exr: froxwarp\.colorEncoding 'acescg' is not one of "
                                          r"\['srgb', 'linear'\]"):
        read_exr_lightfield(tmp_path)
    write_exr_lightfield(tmp_path, lf, overwrite=True)
    write_exr_lightfield(tmp_path / "plain", LightField(cams, lf.color, lf.depth))
    (tmp_path / "plain" / "frame0000_cam001.exr").replace(paths[1])  # camera 1 without its label channel
    with pytest.raises(FormatError, match=r"frame0000_cam001\.exr: missing channel\(s\) label; the file has 1 part"):
        read_exr_lightfield(tmp_path)


# -- small things: one-line errors, froxwarp.io after import froxwarp, HCI camera counts ---------------


def test_format_errors_are_one_line(tmp_path):
    assert str(FormatError("a\n  b\nc")) == "a b c"
    folder = tmp_path / "hci"
    folder.mkdir()
    (folder / "parameters.cfg").write_text("no section header here\nfocal_length_mm = 100\n")
    with pytest.raises(FormatError) as err:  # configparser's message spans three lines
        read_hci(folder)
    assert "\n" not in str(err.value) and "parameters.cfg: not a valid INI file" in str(err.value)


def test_io_is_an_attribute_of_the_package():
    code = "import froxwarp; print(froxwarp.io.read_hci.__name__, froxwarp.io.read_capture.__name__, froxwarp.__version__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split()[:2] == ["read_hci", "read_capture"]


def test_hci_camera_count_disagrees_with_folder(tmp_path):
    cams = CameraArray(3, 3, spacing=0.05, width=W, height=H, fx=20.0)
    rng = np.random.default_rng(30)
    lf = LightField(cams, rng.integers(0, 256, size=(9, H, W, 3), dtype=np.uint8),
                    rng.uniform(1, 3, size=(9, H, W)).astype(np.float32))
    write_hci(tmp_path, lf)
    assert read_hci(tmp_path).color_encoding == "srgb"
    cfg = (tmp_path / "parameters.cfg").read_text()
    (tmp_path / "parameters.cfg").write_text(cfg.replace("num_cams_x = 3", "num_cams_x = 4"))
    with pytest.raises(FormatError, match=r"parameters\.cfg: num_cams_x = 4, num_cams_y = 3 declare 12 cameras but "
                                          r".* holds 9 input view\(s\), input_Cam000\.png \.\. input_Cam008\.png"):
        read_hci(tmp_path)
    (tmp_path / "parameters.cfg").write_text(cfg)
    (tmp_path / "input_Cam004.png").unlink()  # a gap inside the grid is a missing file
    with pytest.raises(FileNotFoundError, match=r"input_Cam004\.png: missing input view"):
        read_hci(tmp_path)
