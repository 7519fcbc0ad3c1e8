"""The bad-input table of docs/ROBUSTNESS.md, one case per row: what the library and its file readers do with
wrong shapes and dtypes, invalid depth and colour, degenerate camera arrays, absurd options, render cameras
in odd places and broken files. Each row is either a one-line error naming the field (and the file) and the
value, or a documented behaviour checked here. Row ids (A1, C3, F12, ...) are the table's; every file is a
real file in ``tmp_path``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import re
import signal
from collections.abc import Callable
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from PIL import Image
from oracle import reference_field
from render_scenes import layered_planes, lightfield_of, ray_cast, small_array
from test_store import npy_bytes, rewrite

import froxwarp as fw
import froxwarp.io as fio
from froxwarp.classification import unreachable_z_max_rays
from froxwarp.grid import FroxelGrid, KeyRangeError
from froxwarp.io import FormatError
from froxwarp.rendering import HOLE


# -- inputs -----------------------------------------------------------------------------------------
def cams4(**kw) -> fw.CameraArray:
    return fw.CameraArray(2, 2, **{"spacing": 0.05, "width": 8, "height": 6, "fx": 8.0, **kw})


def lf4(depth=2.0, color=None, cameras=None, seed=0, **kw) -> fw.LightField:
    """2×2 cameras of 8×6 px (or ``cameras``), random uint8 colour, depth a number or an array."""
    cameras = cameras or cams4()
    n, h, w = len(cameras), cameras.height, cameras.width
    rng = np.random.default_rng(seed)
    color = rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8) if color is None else color
    depth = np.full((n, h, w), depth, np.float32) if np.isscalar(depth) else depth
    return fw.LightField(cameras, color, depth, **kw)


_FIELD = {}


def field4() -> fw.FroxelField:
    if "f" not in _FIELD:
        _FIELD["f"] = fw.froxelize(lf4(), device="cpu")
    return _FIELD["f"]


@contextlib.contextmanager
def deadline(seconds: float):
    """Fail (TimeoutError) instead of hanging when the block runs longer than ``seconds``."""
    def expire(*_):
        raise TimeoutError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# -- files ------------------------------------------------------------------------------------------
def exr_folder(tmp: Path) -> Path:
    folder = tmp / "views"
    fio.write_exr_lightfield(folder, lf4())
    return folder


def edit_exr(path: Path, *, header=None, drop=()) -> None:
    """Rewrite a single-part EXR with header attributes changed (None: removed) and channels dropped."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        head = dict(f.header())
        channels = {name: np.array(ch.pixels) for name, ch in f.channels().items() if name not in drop}
    head.update(header or {})
    head = {k: v for k, v in head.items() if k not in ("channels", "dataWindow", "displayWindow") and v is not None}
    OpenEXR.File(head, channels).write(str(path))


def hci_folder(tmp: Path) -> Path:
    folder = tmp / "hci"
    fio.write_hci(folder, lf4())
    return folder


def edit_cfg(folder: Path, old: str, new: str) -> None:
    cfg = folder / "parameters.cfg"
    text = cfg.read_text()
    assert old in text
    cfg.write_text(text.replace(old, new))


def field_file(tmp: Path) -> Path:
    fio.save_field(tmp / "good.froxel", field4())
    return tmp / "good.froxel"


def lightfield_file(tmp: Path) -> Path:
    fio.save_lightfield(tmp / "good.lightfield", lf4())
    return tmp / "good.lightfield"


def capture_folder(tmp: Path, **cameras) -> Path:
    """Four single-layer EXR views (R, G, B, Z) and a cameras.json sidecar (docs/CAPTURE_FORMAT.md)."""
    folder = tmp / "capture"
    folder.mkdir()
    rng = np.random.default_rng(3)
    views = []
    for k in range(4):
        channels = {c: rng.uniform(0, 1, (6, 8)).astype(np.float32) for c in "RGB"}
        channels["Z"] = np.full((6, 8), 2.0, np.float32)
        OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels).write(
            str(folder / f"cam{k}.exr"))
        views.append(f"cam{k}.exr")
    cams = {"rows": 2, "cols": 2, "width": 8, "height": 6, "spacing": 0.05, "fx": 8.0, **cameras}
    (folder / "cameras.json").write_text(json.dumps({"format": "froxwarp.capture", "version": 1, "cameras": cams,
                                                     "views": [views]}))
    return folder


def edit_sidecar(folder: Path, **changes) -> Path:
    """The capture folder with keys of its cameras.json changed (None: removed)."""
    data = json.loads((folder / "cameras.json").read_text())
    data.update(changes)
    (folder / "cameras.json").write_text(json.dumps({k: v for k, v in data.items() if v is not None}))
    return folder


def write_bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def cut(path: Path, keep: float | int) -> Path:
    """``path`` truncated to ``keep`` bytes (an int) or that fraction of its length."""
    data = path.read_bytes()
    return write_bytes(path, data[: keep if isinstance(keep, int) else int(len(data) * keep)])


def flip(path: Path, at: float, count: int = 16) -> Path:
    """``count`` bytes inverted at fraction ``at`` of the file."""
    data = bytearray(path.read_bytes())
    i = int(len(data) * at)
    data[i : i + count] = bytes(b ^ 0xFF for b in data[i : i + count])
    return write_bytes(path, bytes(data))


# -- the rows -------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Row:
    """One row of the table: ``call(tmp_path)`` raises ``error`` matching ``match`` (one line, naming the file
    when ``names_file``), or returns a value that ``check`` accepts."""

    id: str
    call: Callable[[Path], object]
    error: type[BaseException] | None = None
    match: str = ""
    check: Callable[[object], None] | None = None
    names_file: bool = False


def error(id, call, exc, match, *, names_file=False):
    return Row(id, call, exc, match, names_file=names_file)


def behaves(id, call, check):
    return Row(id, call, check=check)


# behaviour checks -----------------------------------------------------------------------------------------
def warns(kind, match, call):
    """``call()``, which must warn ``kind`` matching ``match``."""
    with pytest.warns(kind, match=match):
        return call()


def one_value(shape, index, value, dtype) -> np.ndarray:
    """An array of 0.5 with ``value`` at ``index``."""
    out = np.full(shape, 0.5, dtype)
    out[index] = value
    return out


def invalid_depths() -> np.ndarray:
    """2 m everywhere but NaN, −inf and 0 in camera 0, −1 in camera 1 and −inf in camera 2 (3, 1, 1, 0 invalid)."""
    depth = np.full((4, 6, 8), 2.0, np.float32)
    depth[0, 0, :3] = [np.nan, -np.inf, 0.0]
    depth[1, 5, 7] = -1.0
    depth[2, 2, 2] = -np.inf
    return depth


def float64_colour_kept(lf):
    assert lf.color.dtype == np.float32 and lf.color_encoding == "linear"


def huge_depth_is_background(field):
    assert field.num_invalid_rays == 0 and field.num_rays == 192
    assert (field.grid.unpack(field.numpy("keys"))[2] == 0).all()  # slice 0: beyond the disparity limit


def negative_zero_colour_is_zero(lf):
    assert (lf.color_float(0) == 0).all()


def hdr_is_kept_and_warned(result):
    lf, field, classes = result
    assert field.numpy("mean_color").max() == pytest.approx(4.0e4, rel=1e-6)
    assert np.isfinite(field.numpy("spread")).all()
    assert any("brighter than display white" in w for w in classes.warnings)


def invalid_rays_are_counted(result):
    lf, field = result
    np.testing.assert_array_equal(field.invalid_rays, [[3, 1, 1, 0]])
    assert field.num_rays == lf.num_rays - 5
    field.check_invariants(full=True)
    assert "frame 0 camera 0: 3 of 48 rays have invalid depth" in lf.validity_report()


def empty_field_goes_through(result):
    field, classes, reduced, image, loaded = result
    assert field.num_froxels == 0 and field.num_invalid_rays == 192
    assert sum(classes.counts.values()) == 0 and reduced.num_rays == 0
    assert image.num_holes == image.mask.size and loaded.num_froxels == 0


def background_is_slice_zero(field):
    assert field.num_rays == 192 and (field.grid.unpack(field.numpy("keys"))[2] == 0).all()


def equals_oracle(result):
    lf, field = result
    ref = reference_field(lf, field.grid)
    for name in ("keys", "counts", "offsets", "camera_counts", "ray_camera"):
        np.testing.assert_array_equal(field.numpy(name).reshape(ref[name].shape), ref[name], err_msg=name)


def unequal_spacing_uses_the_larger_baseline(result):
    equals_oracle(result)
    assert result[1].grid.baseline == pytest.approx(0.2)


def duplicates_are_distinct_cameras(result):
    lf, field, own, blend = result
    assert field.numpy("camera_counts").max() == 4 and field.num_rays == 192
    np.testing.assert_allclose(own.color, lf.color_float(0, 1), atol=1e-6)  # camera 1's own rays, not camera 0's
    np.testing.assert_allclose(blend.color, (lf.color_float(0, 0) + lf.color_float(0, 1)) / 2, atol=1e-6)


def explicit_subdivisions_work(field):
    assert field.grid.time_subdivisions == 8 and field.num_rays == 192


def every_froxel_lambertian(counts):
    assert counts["lambertian"] == sum(counts.values()) > 0


def one_froxel(field):
    assert field.num_froxels == 1 and field.num_rays == 192


def one_slice(field):
    assert (field.grid.unpack(field.numpy("keys"))[2] == 0).all() and field.num_froxels == 48


def z_threshold_beyond_any_ray_count(result):
    n_max, classes = result
    assert n_max == 2**31 - 1
    assert classes.counts["outlier"] == 0 and "unreachable" in classes.warnings[0]


def clamped_to_the_recording(result):
    early, late, first = result
    np.testing.assert_array_equal(early.color, first.color)
    np.testing.assert_array_equal(late.color, first.color)


def alpha_dropped(lf):
    assert lf.color.shape == (1, 4, 6, 8, 3) and (lf.color[0, 2] == 0).all()


# render rows ----------------------------------------------------------------------------------------------
_SCENE = {}


def planes():
    """The layered planes (quads at 0.6–3.7 m) of render_scenes, 4×4 cameras of 96×64 px, and their field."""
    if not _SCENE:
        cams = small_array()
        lf = lightfield_of(cams, layered_planes())
        _SCENE.update(cams=cams, lf=lf, field=fw.froxelize(lf, device="cpu"))
    return _SCENE["cams"], _SCENE["lf"], _SCENE["field"]


def render_behind_looking_away(_):
    cams, _, field = planes()
    return fw.render(field, cams[5].with_(position=[0.0, 0.0, 20.0]))


def only_background(image):
    covered = image.mask != HOLE
    assert 0 < covered.mean() < 0.2  # measured 0.095: directions some capture camera saw at infinity
    assert np.isinf(image.depth[covered]).all()  # no froxel behind the target is drawn


def render_behind_looking_back(_):
    cams, _, field = planes()
    turned = np.diag([-1.0, 1.0, -1.0])  # 180° about y: looking along -z, at the scene's back
    return fw.render(field, cams[5].with_(position=[0.0, 0.0, 20.0], rotation=turned))


def scene_from_behind(image):
    covered = image.mask != HOLE
    near = covered & np.isfinite(image.depth)
    assert near.sum() > 100  # measured 261 of 6144 px: the planes seen from behind, 16.30-18.07 m away
    assert (image.depth[near] > 16.2).all() and (image.depth[near] < 19.5).all()
    assert np.isfinite(image.color).all()


def render_inside(_):
    cams, _, field = planes()
    inside = cams[5].with_(position=[0.0, 0.0, 1.5])  # between the quads at 1.27 and 1.93 m
    return inside, fw.render(field, inside)


def inside_culls_what_is_behind(result):
    camera, image = result
    _, depth, _ = ray_cast(camera, layered_planes())
    covered = (image.mask != HOLE) & np.isfinite(depth)
    assert (image.depth[image.mask != HOLE] >= 0.4).all()  # nearest surface in front: 0.43 m
    rel = np.abs(image.depth[covered] - depth[covered]) / depth[covered]
    assert (rel < 0.05).mean() > 0.9  # measured 0.930 (ray mode), 0.926 (froxel mode)


def render_one_pixel(_):
    cams, _, field = planes()
    c5 = cams[5]
    one = c5.with_(width=1, height=1, cx=c5.cx - 40, cy=c5.cy - 30)  # the ray of pixel (u=40, v=30)
    return fw.render(field, one, own_rays=False), fw.render(field, c5, own_rays=False)


def one_pixel_is_that_pixel(result):
    one, full = result
    assert one.mask[0, 0] == full.mask[30, 40]
    np.testing.assert_allclose(one.color[0, 0], full.color[30, 40], atol=1e-6)  # measured 6e-8
    assert one.depth[0, 0] == full.depth[30, 40]


def render_16k_wide(_):
    cams, _, field = planes()
    c5 = cams[5]
    wide = c5.with_(width=16384, height=64, cx=c5.cx + 8144)  # the capture's pixels at columns 8144..8239
    return fw.render(field, wide, own_rays=False), fw.render(field, c5, own_rays=False)


def wide_middle_is_the_view(result):
    wide, view = result
    np.testing.assert_allclose(wide.color[:, 8144:8240], view.color, atol=1e-6)  # measured 0.0
    np.testing.assert_array_equal(wide.mask[:, 8144:8240], view.mask)
    outside = np.concatenate([wide.mask[:, :8144], wide.mask[:, 8240:]], axis=1) != HOLE
    assert outside.sum() < 400  # measured 300 px: what the outer cameras see beyond camera 5's frame


def render_magnified(_):
    cams, _, field = planes()
    zoom = fw.Camera.look_at((0, 0, 0), (0, 0, 1), width=8, height=8, fx=7000.0)  # 87x the capture's 80 px
    capped = fw.render(field, zoom)
    raised = fw.render(field, zoom, raster=fw.raster.RasterOptions(max_splat_radius=1e4))
    return capped, raised


def magnified_splats_are_capped(result):
    capped, raised = result
    assert capped.coverage < 0.5 and raised.coverage == 1.0  # measured 0.0 and 1.0


def render_hdr(_):
    cams, lf, field = planes()
    unit = fw.LightField(cams, lf.color.astype(np.float32) / 255, lf.depth)
    scaled = fw.froxelize(unit.replace(color=unit.color * np.float32(1e9)), device="cpu")
    huge = fw.froxelize(unit.replace(color=unit.color * np.float32(1e20)), device="cpu")
    unit_field = fw.froxelize(unit, device="cpu")
    out = {}
    for name, field_, scale, kw in (("rays", scaled, 1e9, {}), ("froxels", scaled, 1e9, {"mode": "froxels"}),
                                    ("hard", huge, 1e20, {"soft_depth": None})):
        image = fw.render(field_, cams[5], own_rays=False, **kw).color / np.float32(scale)
        out[name] = np.abs(image - fw.render(unit_field, cams[5], own_rays=False, **kw).color).max()
    return out


def hdr_renders_scale(errors):
    assert max(errors.values()) < 1e-6, errors  # measured 6.0e-8 (rays, hard) and 1.8e-7 (froxels)


ROWS = [
    # arrays: shapes and dtypes
    error("A1-colour-without-channel-axis", lambda t: fw.LightField(cams4(), np.zeros((4, 6, 8), np.uint8),
                                                                     np.ones((4, 6, 8), np.float32)),
          ValueError, r"color must have shape \(T, N, H, W, 3\) or \(N, H, W, 3\), got \(4, 6, 8\)"),
    error("A2-colour-rgba", lambda t: lf4(color=np.zeros((4, 6, 8, 4), np.uint8)),
          ValueError, r"color must have shape .* got \(1, 4, 6, 8, 4\)"),
    error("A3-depth-transposed", lambda t: lf4(depth=np.ones((4, 8, 6), np.float32)),
          ValueError, r"color shape \(1, 4, 6, 8, 3\) and depth shape \(1, 4, 8, 6\) disagree in \(T, N, H, W\)"),
    error("A4-colour-int16", lambda t: lf4(color=np.zeros((4, 6, 8, 3), np.int16)),
          ValueError, r"color dtype int16 is not supported: use uint8 \(0-255\), float16 or float32 \(0-1\)"),
    error("A5-colour-bool", lambda t: lf4(color=np.zeros((4, 6, 8, 3), bool)), ValueError, r"color dtype bool is not"),
    error("A6-depth-int32", lambda t: lf4(depth=np.ones((4, 6, 8), np.int32)),
          ValueError, r"depth must be floating point metres, got dtype int32"),
    behaves("A7-colour-float64", lambda t: lf4(color=np.full((4, 6, 8, 3), 0.5)), float64_colour_kept),
    behaves("A8-depth-float64-beyond-float32", lambda t: fw.froxelize(
        warns(RuntimeWarning, "overflow encountered in cast", lambda: lf4(depth=np.full((4, 6, 8), 1e300))),
        device="cpu"), huge_depth_is_background),
    error("A9-nan-colour", lambda t: lf4(color=one_value((4, 6, 8, 3), (0, 0, 0, 1), np.nan, np.float32)),
          ValueError, r"color\[frame=0, camera=0, v=0, u=0, channel=1\] is not finite \(nan\)"),
    error("A10-inf-colour-float16", lambda t: lf4(color=one_value((4, 6, 8, 3), (3, 0, 7, 0), np.inf, np.float16)),
          ValueError, r"color\[frame=0, camera=3, v=0, u=7, channel=0\] is not finite \(inf\)"),
    error("A11-negative-colour", lambda t: lf4(color=np.full((4, 6, 8, 3), -0.25, np.float32)),
          ValueError, r"color\[frame=0, camera=0, v=0, u=0, channel=0\] = -0.25 is negative; colours must be >= 0"),
    behaves("A12-negative-zero-colour", lambda t: lf4(color=np.full((4, 6, 8, 3), -0.0, np.float32)),
            negative_zero_colour_is_zero),
    behaves("A13-hdr-colour", lambda t: (lambda lf: (lf, f := fw.froxelize(lf, device="cpu"), fw.classify(f)))(
        lf4(color=np.full((4, 6, 8, 3), 4.0e4, np.float32))), hdr_is_kept_and_warned),
    behaves("A14-nan-inf-negative-zero-depth", lambda t: (lambda lf: (lf, fw.froxelize(lf, device="cpu")))(
        lf4(depth=invalid_depths())), invalid_rays_are_counted),
    behaves("A15-all-depth-invalid", lambda t: (
        lambda f: (f, fw.classify(f), fw.reduce(f, "adaptive"), fw.render(f, cams4()[0]),
                   (fio.save_field(t / "e.froxel", f), fio.load_field(t / "e.froxel", device="cpu"))[1]))(
        fw.froxelize(lf4(depth=np.nan), device="cpu")), empty_field_goes_through),
    behaves("A16-all-depth-inf", lambda t: fw.froxelize(lf4(depth=np.inf), device="cpu"), background_is_slice_zero),
    error("A17-depth-too-near", lambda t: fw.froxelize(lf4(depth=1e-6), device="cpu"), KeyRangeError,
          r"192 ray\(s\) fall outside the froxel key's range; first: frame 0, camera 0, pixel \(u=0, v=0\), depth "
          r"9.99\d*e-07 m"),
    error("A18-no-frames", lambda t: fw.LightField(cams4(), np.zeros((0, 4, 6, 8, 3), np.uint8),
                                                   np.zeros((0, 4, 6, 8), np.float32)),
          ValueError, r"light field has no frames \(color \(0, 4, 6, 8, 3\), depth \(0, 4, 6, 8\)\)"),
    error("A19-views-vs-cameras", lambda t: lf4(cameras=cams4(), color=np.zeros((3, 6, 8, 3), np.uint8),
                                                depth=np.ones((3, 6, 8), np.float32)),
          ValueError, r"light field has 3 views but the camera array has 4 cameras"),
    error("A20-image-size-vs-cameras", lambda t: fw.LightField(cams4(width=9), np.zeros((4, 6, 8, 3), np.uint8),
                                                               np.ones((4, 6, 8), np.float32)),
          ValueError, r"light field images are 8x6 but the camera array expects 9x6"),
    # camera arrays
    error("C1-one-camera", lambda t: fw.froxelize(lf4(cameras=fw.CameraArray(1, 1, width=8, height=6, fx=8.0)),
                                                  device="cpu"),
          ValueError, r"FroxelGrid needs a baseline > 0 metres \(got 0.0\): a single camera"),
    behaves("C2-1xN-array", lambda t: (lambda lf: (lf, fw.froxelize(lf, device="cpu")))(
        lf4(cameras=fw.CameraArray(1, 5, spacing=0.05, width=8, height=6, fx=8.0), depth=1.3)), equals_oracle),
    behaves("C3-Nx1-array", lambda t: (lambda lf: (lf, fw.froxelize(lf, device="cpu")))(
        lf4(cameras=fw.CameraArray(5, 1, spacing=0.05, width=8, height=6, fx=8.0), depth=1.3)), equals_oracle),
    behaves("C4-unequal-spacing", lambda t: (lambda lf: (lf, fw.froxelize(lf, device="cpu")))(
        lf4(cameras=fw.CameraArray(2, 3, spacing=(0.1, 0.2), width=8, height=6, fx=8.0), depth=1.3)),
        unequal_spacing_uses_the_larger_baseline),
    behaves("C5-duplicate-positions", lambda t: (
        lambda lf: (lf, f := fw.froxelize(lf, device="cpu"), fw.render(f, lf.cameras[1]),
                    fw.render(f, lf.cameras[1], own_rays=False)))(
        lf4(cameras=cams4(positions=np.array([[0, 0, 0], [0, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]])))),
        duplicates_are_distinct_cameras),
    error("C6-all-at-one-position", lambda t: fw.froxelize(lf4(cameras=cams4(positions=np.zeros((4, 3)))), device="cpu"),
          ValueError, r"baseline > 0 metres \(got 0.0\): a single camera, or cameras at one position"),
    error("C7-zero-baseline", lambda t: fw.froxelize(lf4(cameras=cams4(spacing=0.0)), device="cpu"),
          ValueError, r"FroxelGrid needs a baseline > 0 metres \(got 0.0\)"),
    error("C8-negative-spacing", lambda t: cams4(spacing=(0.05, -0.05)),
          ValueError, r"camera spacing must be finite and >= 0 metres, got \[0.05, -0.05\]"),
    error("C9-fractional-rows", lambda t: fw.CameraArray(2.5, 2, width=8, height=6, fx=8.0),
          ValueError, r"camera array rows must be a whole number, got 2.5"),
    error("C10-fractional-width", lambda t: cams4(width=8.7), ValueError, r"camera array width must be a whole number"),
    error("C11-fx-per-camera-length", lambda t: cams4(fx=[8.0, 8.0, 8.0]),
          ValueError, r"camera array fx has shape \(3,\); expected one value or 4 \(one per camera\)"),
    error("C12-zero-focal-length", lambda t: cams4(fx=[8.0, 0.0, 8.0, 8.0]),
          ValueError, r"camera array fx\[1\] must be a positive focal length in pixels, got 0.0"),
    error("C13-nan-focal-length", lambda t: cams4(fy=np.nan), ValueError, r"camera array fy\[0\] is not finite: nan"),
    error("C14-off-the-array-plane", lambda t: cams4(positions=[[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0.01]]),
          ValueError, r"camera 3 is off the array plane \(z = 0.01\); planar arrays need z = 0"),
    error("C15-trigger-offset-one", lambda t: cams4(trigger_offsets=[0, 0, 0, 1.0]),
          ValueError, r"trigger_offsets\[3\] = 1.0 must be in \[0, 1\) frames"),
    error("C16-trigger-offset-negative", lambda t: cams4().with_trigger_offsets([0, -0.1, 0, 0]),
          ValueError, r"trigger_offsets\[1\] = -0.1 must be in \[0, 1\) frames"),
    error("C17-trigger-offset-nan", lambda t: cams4(trigger_offsets=[0, 0, np.nan, 0]),
          ValueError, r"trigger_offsets\[2\] = nan must be in \[0, 1\) frames"),
    error("C18-trigger-pattern-outside", lambda t: fw.cameras.trigger_pattern([0, 0.5, 0, 1.5], 2, 2),
          ValueError, r"trigger pattern: offset of camera 3 is 1.5; offsets must be in \[0, 1\) frames"),
    error("C19-camera-trigger-offset", lambda t: cams4()[0].with_(trigger_offset=1.0),
          ValueError, r"camera trigger_offset must be in \[0, 1\) frames, got 1.0"),
    error("C20-offsets-without-subdivision", lambda t: FroxelGrid.from_cameras(
        cams4(trigger_offsets=[0, 0.1234567, 0, 0])),
          ValueError, r"trigger offsets \[0.0, 0.1234567, 0.0, 0.0\] are not multiples of 1/n for any n <= 64; pass "
                      r"time_subdivisions explicitly"),
    behaves("C21-explicit-subdivisions", lambda t: fw.froxelize(
        lf4(cameras=cams4(trigger_offsets=[0, 0.1234567, 0, 0])),
        FroxelGrid.from_cameras(cams4(trigger_offsets=[0, 0.1234567, 0, 0]), time_subdivisions=8), device="cpu"),
        explicit_subdivisions_work),
    # thresholds, grid scales, tuning
    error("T1-negative-std-threshold", lambda t: fw.classify(field4(), std_threshold=-1.0),
          ValueError, r"std_threshold must be a finite number >= 0 \(8-bit scale\), got -1.0"),
    error("T2-nan-z-threshold", lambda t: fw.classify(field4(), z_threshold=np.nan),
          ValueError, r"z_threshold must be a finite number >= 0 \(8-bit scale\), got nan"),
    error("T16-string-std-threshold", lambda t: fw.classify(field4(), std_threshold="2"),
          ValueError, r"std_threshold must be a finite number >= 0 \(8-bit scale\), got '2'"),
    behaves("T3-huge-std-threshold", lambda t: fw.classify(field4(), std_threshold=1e30).counts,
            every_froxel_lambertian),
    behaves("T4-huge-z-threshold", lambda t: (unreachable_z_max_rays(1e30), fw.classify(field4(), z_threshold=1e30)),
            z_threshold_beyond_any_ray_count),
    error("T5-outlier-fraction-one", lambda t: fw.classify(field4(), max_outlier_fraction=1.0),
          ValueError, r"max_outlier_fraction must be in \[0, 1\), got 1.0"),
    error("T6-negative-noise-sigma", lambda t: fw.AwareOptions(noise_sigma=-1.0),
          ValueError, r"noise_sigma must be >= 0 \(8-bit scale\), got -1.0"),
    error("T7-zero-lateral-scale", lambda t: FroxelGrid.from_cameras(cams4(), lateral_scale=0.0),
          ValueError, r"FroxelGrid.lateral_scale must be a positive finite number, got 0.0"),
    error("T8-infinite-depth-scale", lambda t: FroxelGrid.from_cameras(cams4(), depth_scale=np.inf),
          ValueError, r"FroxelGrid.depth_scale must be a positive finite number, got inf"),
    error("T9-tiny-depth-scale", lambda t: fw.froxelize(lf4(), FroxelGrid.from_cameras(cams4(), depth_scale=1e-12),
                                                        device="cpu"),
          KeyRangeError, r"192 ray\(s\) fall outside the froxel key's range; .* depth 2.0 m \(disparity limit 4e\+11 m"),
    behaves("T10-huge-lateral-scale", lambda t: fw.froxelize(lf4(), FroxelGrid.from_cameras(cams4(), lateral_scale=1e12),
                                                             device="cpu"), one_froxel),
    behaves("T11-huge-depth-scale", lambda t: fw.froxelize(lf4(), FroxelGrid.from_cameras(cams4(), depth_scale=1e12),
                                                           device="cpu"), one_slice),
    error("T12-fractional-time-subdivisions", lambda t: FroxelGrid.from_cameras(cams4(), time_subdivisions=2.5),
          ValueError, r"time_subdivisions must be a positive integer, got 2.5"),
    error("T13-zero-hash-capacity", lambda t: fw.froxelize(lf4(), device="cpu", hash_capacity=0),
          ValueError, r"froxelize: hash_capacity must be an integer 1..1073741824, got 0"),
    error("T14-hash-capacity-beyond-2^30", lambda t: fw.froxelize(lf4(), device="cpu", hash_capacity=2**40),
          ValueError, r"hash_capacity must be an integer 1..1073741824, got 1099511627776"),
    error("T15-zero-max-probes", lambda t: fw.froxelize(lf4(), device="cpu", max_probes=0),
          ValueError, r"froxelize: max_probes must be an integer >= 1, got 0"),
    # render cameras
    behaves("R1-behind-the-scene-looking-away", render_behind_looking_away, only_background),
    behaves("R2-behind-the-scene-looking-back", render_behind_looking_back, scene_from_behind),
    behaves("R3-inside-the-scene", render_inside, inside_culls_what_is_behind),
    error("R4-zero-focal-length", lambda t: fw.Camera.look_at((0, 0, 0), (0, 0, 1), width=8, height=8, fx=0.0),
          ValueError, r"camera fx must be a positive focal length in pixels, got 0.0"),
    error("R5-negative-focal-length", lambda t: planes()[0][5].with_(fy=-80.0),
          ValueError, r"camera fy must be a positive focal length in pixels, got -80.0"),
    behaves("R6-one-pixel-target", render_one_pixel, one_pixel_is_that_pixel),
    behaves("R7-16k-wide-target", render_16k_wide, wide_middle_is_the_view),
    behaves("R8-magnified-beyond-max-splat-radius", render_magnified, magnified_splats_are_capped),
    error("R9-nan-time", lambda t: fw.render(field4(), cams4()[0], time=np.nan),
          ValueError, r"time must be a finite number of frames, got nan"),
    behaves("R10-time-outside-a-still-field", lambda t: (
        fw.render(field4(), cams4()[0], time=-3.0), fw.render(field4(), cams4()[0], time=7.5),
        fw.render(field4(), cams4()[0])), clamped_to_the_recording),
    behaves("R11-hdr-colours-in-the-soft-blend", render_hdr, hdr_renders_scale),
    # EXR
    error("F1-exr-empty", lambda t: (write_bytes(exr_folder(t) / "frame0000_cam001.exr", b""),
                                     fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam001.exr: not a readable OpenEXR file", names_file=True),
    error("F2-exr-truncated", lambda t: (cut(exr_folder(t) / "frame0000_cam001.exr", 0.5),
                                         fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam001.exr: not a readable OpenEXR file", names_file=True),
    error("F3-exr-pixels-cut-short", lambda t: (cut(exr_folder(t) / "frame0000_cam002.exr", -10),
                                                fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam002.exr: not a readable OpenEXR file \(the pixels of part #0 are damaged or "
                       r"truncated\)", names_file=True),
    error("F4-exr-corrupted-header", lambda t: (flip(exr_folder(t) / "frame0000_cam003.exr", 0.02, 40),
                                                fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam003.exr: not a readable OpenEXR file", names_file=True),
    error("F5-exr-newer-version", lambda t: (
        (lambda p: write_bytes(p, p.read_bytes()[:4] + b"\x03" + p.read_bytes()[5:]))(
            exr_folder(t) / "frame0000_cam001.exr"), fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam001.exr: not a readable OpenEXR file", names_file=True),
    error("F6-exr-missing-channel", lambda t: (edit_exr(exr_folder(t) / "frame0000_cam001.exr", drop=("Z",)),
                                               fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam001.exr: missing channel\(s\) Z; the file has 1 part: #0 \['B', 'G', 'R'\]",
          names_file=True),
    error("F7-exr-missing-header-key", lambda t: (
        edit_exr(exr_folder(t) / "frame0000_cam000.exr", header={"froxwarp.cameras": None}),
        fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam000.exr: not a froxwarp light-field view \(header lacks froxwarp.cameras\)",
          names_file=True),
    error("F8-exr-missing-depth-part", lambda t: (
        OpenEXR.File([OpenEXR.Part({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                                   {f"ViewLayer.Combined.{c}": np.zeros((6, 8), np.float32) for c in "RGB"},
                                   name="ViewLayer.Combined"),
                      OpenEXR.Part({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                                   {"ViewLayer.Normal.Z": np.zeros((6, 8), np.float32)}, name="ViewLayer.Normal")]
                     ).write(str(t / "nodepth.exr")), fio.read_exr_view(t / "nodepth.exr")),
          FormatError, r"nodepth.exr: no depth channel found; the file has 2 parts: #0 'ViewLayer.Combined' "
                       r"\['ViewLayer.Combined.B', .*#1 'ViewLayer.Normal' \['ViewLayer.Normal.Z'\]", names_file=True),
    error("F9-exr-view-missing", lambda t: ((exr_folder(t) / "frame0000_cam002.exr").unlink(),
                                            fio.read_exr_lightfield(t / "views")),
          FileNotFoundError, r"frame0000_cam002.exr: missing view \(frame 0, camera 2\)", names_file=True),
    error("F10-exr-header-image-size-absurd", lambda t: (
        edit_exr(exr_folder(t) / "frame0000_cam000.exr",
                 header={"froxwarp.cameras": json.dumps(cams4(width=10**9).to_dict())}),
        fio.read_exr_lightfield(t / "views")),
          FormatError, r"frame0000_cam000.exr: channel R is 8x6 px but the cameras are 1000000000x6", names_file=True),
    error("F11-exr-views-vs-cameras", lambda t: (
        (exr_folder(t) / "frame0000_cam003.exr").unlink(),
        fio.lightfield_from_exr_views(t / "views", cams4())),
          FormatError, r"views: holds 3 .exr files but the camera array has 4 cameras", names_file=True),
    # PFM
    error("F12-pfm-empty", lambda t: fio.read_pfm(write_bytes(t / "d.pfm", b"")),
          FormatError, r"d.pfm: not a PFM file \(magic b'', expected b'PF' or b'Pf'\)", names_file=True),
    error("F13-pfm-truncated", lambda t: (fio.write_pfm(t / "d.pfm", np.ones((6, 8), np.float32)),
                                          fio.read_pfm(cut(t / "d.pfm", -5)))[1],
          FormatError, r"d.pfm: truncated PFM: 187 bytes of pixel data, expected 192 for 8x6x1", names_file=True),
    error("F14-pfm-absurd-size", lambda t: fio.read_pfm(write_bytes(t / "d.pfm", b"Pf\n99999999 99999999\n-1.0\n")),
          FormatError, r"d.pfm: truncated PFM: 0 bytes of pixel data, expected 39999999200000004", names_file=True),
    error("F15-pfm-negative-width", lambda t: fio.read_pfm(write_bytes(t / "d.pfm", b"Pf\n-8 6\n-1.0\n" + bytes(192))),
          FormatError, r"d.pfm: malformed PFM header", names_file=True),
    error("F16-pfm-nan-scale", lambda t: fio.read_pfm(write_bytes(t / "d.pfm", b"Pf\n8 6\nnan\n" + bytes(192))),
          FormatError, r"d.pfm: PFM scale nan must be finite and non-zero", names_file=True),
    error("F17-pfm-three-channels-for-depth", lambda t: (
        fio.write_pfm(hci_folder(t) / "gt_depth_lowres_Cam001.pfm", np.ones((6, 8, 3), np.float32)),
        fio.read_hci(t / "hci")),
          FormatError, r"gt_depth_lowres_Cam001.pfm: expected a one-channel \(Pf\) map, got 3 channels",
          names_file=True),
    # PNG (HCI views)
    error("F18-png-empty", lambda t: (write_bytes(hci_folder(t) / "input_Cam002.png", b""), fio.read_hci(t / "hci")),
          FormatError, r"input_Cam002.png: not a readable PNG image \(cannot identify image file", names_file=True),
    error("F19-png-truncated", lambda t: (cut(hci_folder(t) / "input_Cam002.png", 0.5), fio.read_hci(t / "hci")),
          FormatError, r"input_Cam002.png: not a readable PNG image", names_file=True),
    error("F20-png-corrupted", lambda t: (flip(hci_folder(t) / "input_Cam002.png", 0.6, 20), fio.read_hci(t / "hci")),
          FormatError, r"input_Cam002.png: not a readable PNG image", names_file=True),
    error("F21-png-16-bit", lambda t: (Image.fromarray(np.zeros((6, 8), np.uint16)).save(
        hci_folder(t) / "input_Cam002.png"), fio.read_hci(t / "hci")),
          FormatError, r"input_Cam002.png: unsupported image mode 'I;16' \(expected 8-bit RGB\)", names_file=True),
    behaves("F22-png-rgba", lambda t: (Image.fromarray(np.zeros((6, 8, 4), np.uint8)).save(
        hci_folder(t) / "input_Cam002.png"), fio.read_hci(t / "hci"))[1], alpha_dropped),
    # HCI parameters.cfg
    error("F23-cfg-empty", lambda t: ((hci_folder(t) / "parameters.cfg").write_text(""), fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: missing key \[intrinsics\] focal_length_mm", names_file=True),
    error("F24-cfg-truncated", lambda t: (
        (lambda p: p.write_text(p.read_text().split("baseline_mm")[0]))(hci_folder(t) / "parameters.cfg"),
        fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: missing key \[extrinsics\] baseline_mm", names_file=True),
    error("F25-cfg-cut-mid-line", lambda t: (
        (lambda p: p.write_text(p.read_text().split("[meta]")[0] + "[meta]\nsce"))(hci_folder(t) / "parameters.cfg"),
        fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: not a valid INI file \(Source contains parsing errors: .*\[line 22\]: 'sce'\)",
          names_file=True),
    error("F26-cfg-not-text", lambda t: (write_bytes(hci_folder(t) / "parameters.cfg", b"\xff\xfe\x00garbage"),
                                         fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: not a valid INI file \('utf-8' codec can't decode", names_file=True),
    error("F27-cfg-cameras-vs-views", lambda t: (edit_cfg(hci_folder(t), "num_cams_x = 2", "num_cams_x = 3"),
                                                 fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: num_cams_x = 3, num_cams_y = 2 declare 6 cameras but .*hci holds 4 input "
                       r"view\(s\), input_Cam000.png .. input_Cam003.png", names_file=True),
    error("F28-cfg-absurd-resolution", lambda t: (
        edit_cfg(hci_folder(t), "image_resolution_x_px = 8", "image_resolution_x_px = 1000000000"),
        fio.read_hci(t / "hci")),
          FormatError, r"input_Cam000.png: image is 8x6 px but parameters.cfg says 1000000000x6", names_file=True),
    error("F29-cfg-value-not-a-number", lambda t: (edit_cfg(hci_folder(t), "baseline_mm = 50.0", "baseline_mm = 5O"),
                                                   fio.read_hci(t / "hci")),
          FormatError, r"parameters.cfg: \[extrinsics\] baseline_mm = '5O' is not a number", names_file=True),
    # .froxel
    error("F30-froxel-empty", lambda t: fio.load_field(write_bytes(t / "e.froxel", b""), device="cpu"),
          FormatError, r"e.froxel: not a froxwarp file \(starts with b'', expected a ZIP archive", names_file=True),
    error("F31-froxel-truncated", lambda t: fio.load_field(cut(field_file(t), 0.5), device="cpu"),
          FormatError, r"good.froxel: damaged or truncated froxwarp file: its ZIP directory is unreadable",
          names_file=True),
    error("F32-froxel-corrupted-array", lambda t: fio.load_field(flip(field_file(t), 0.5), device="cpu"),
          FormatError, r"good.froxel: array '\w+' is damaged \(Bad CRC-32", names_file=True),
    error("F33-froxel-newer-version", lambda t: fio.load_field(
        rewrite(field_file(t), t / "new.froxel", manifest=lambda m: m.update(version=2)), device="cpu"),
          FormatError, r"new.froxel: written with format version 2 .* reads versions up to 1: upgrade froxwarp",
          names_file=True),
    error("F34-froxel-missing-member", lambda t: fio.load_field(
        rewrite(field_file(t), t / "bad.froxel", members={"counts.npy": None}), device="cpu"),
          FormatError, r"bad.froxel: array 'counts' is missing \(no member counts.npy\)", names_file=True),
    error("F35-froxel-missing-key", lambda t: fio.load_field(
        rewrite(field_file(t), t / "bad.froxel", manifest=lambda m: m["metadata"].pop("grid")), device="cpu"),
          FormatError, r"bad.froxel: metadata has no 'grid'", names_file=True),
    error("F36-froxel-zero-colour-scale", lambda t: fio.load_field(
        rewrite(field_file(t), t / "bad.froxel", manifest=lambda m: m["metadata"].update(color_scale=0)), device="cpu"),
          FormatError, r"bad.froxel: metadata color_scale = 0 must be a positive number", names_file=True),
    error("F37-froxel-negative-frame-rate", lambda t: fio.load_field(
        rewrite(field_file(t), t / "bad.froxel", manifest=lambda m: m["metadata"].update(frame_rate=-1)),
        device="cpu"),
          FormatError, r"bad.froxel: metadata frame_rate = -1 must be positive frames per second or null",
          names_file=True),
    error("F38-froxel-cameras-vs-arrays", lambda t: fio.load_field(
        rewrite(field_file(t), t / "bad.froxel", manifest=lambda m: m["metadata"]["cameras"].update(
            fw.CameraArray(1, 2, spacing=0.05, width=8, height=6, fx=8.0).to_dict())), device="cpu"),
          FormatError, r"bad.froxel: array 'invalid_rays' is <i8 \(1, 4\); expected <i8 \(1, 2\)", names_file=True),
    # .lightfield
    error("F39-lightfield-empty", lambda t: fio.load_lightfield(write_bytes(t / "e.lightfield", b"")),
          FormatError, r"e.lightfield: not a froxwarp file", names_file=True),
    error("F40-lightfield-truncated", lambda t: fio.load_lightfield(cut(lightfield_file(t), 0.9)),
          FormatError, r"good.lightfield: damaged or truncated froxwarp file", names_file=True),
    error("F41-lightfield-newer-version", lambda t: fio.load_lightfield(
        rewrite(lightfield_file(t), t / "new.lightfield", manifest=lambda m: m.update(version=99))),
          FormatError, r"new.lightfield: written with format version 99", names_file=True),
    error("F42-lightfield-missing-depth", lambda t: fio.load_lightfield(
        rewrite(lightfield_file(t), t / "bad.lightfield", members={"depth.npy": None})),
          FormatError, r"bad.lightfield: array 'depth' is missing \(no member depth.npy\)", names_file=True),
    error("F43-lightfield-cameras-vs-arrays", lambda t: fio.load_lightfield(
        rewrite(lightfield_file(t), t / "bad.lightfield", manifest=lambda m: m["metadata"].update(
            cameras=fw.CameraArray(3, 3, spacing=0.05, width=8, height=6, fx=8.0).to_dict()))),
          FormatError, r"bad.lightfield: array 'color' is \|u1 \(1, 4, 6, 8, 3\); expected \|u1, <f2 or <f4 "
                       r"\(1, 9, 6, 8, 3\)", names_file=True),
    error("F44-lightfield-nan-colour-stored", lambda t: fio.load_lightfield(
        (fio.save_lightfield(t / "f.lightfield", lf4(color=np.full((4, 6, 8, 3), 0.5, np.float32))),
         rewrite(t / "f.lightfield", t / "bad.lightfield",
                 members={"color.npy": npy_bytes(np.full((1, 4, 6, 8, 3), np.nan, np.float32))}))[1]),
          FormatError, r"bad.lightfield: the stored light field is invalid: color\[frame=0, camera=0, v=0, u=0, "
                       r"channel=0\] is not finite \(nan\)", names_file=True),
    # cameras.json and capture sidecars
    error("F45-cameras-json-empty", lambda t: fio.read_cameras_json(write_bytes(t / "cams.json", b"")),
          FormatError, r"cams.json: not valid JSON \(Expecting value: line 1 column 1", names_file=True),
    error("F46-cameras-json-truncated", lambda t: fio.read_cameras_json(
        write_bytes(t / "cams.json", json.dumps(cams4().to_dict()).encode()[:40])),
          FormatError, r"cams.json: not valid JSON", names_file=True),
    error("F47-cameras-json-missing-key", lambda t: fio.read_cameras_json(
        write_bytes(t / "cams.json", json.dumps({"rows": 2, "cols": 2, "height": 6, "fx": 8}).encode())),
          FormatError, r"cams.json: missing key\(s\) \['width'\]", names_file=True),
    error("F48-cameras-json-rows-as-text", lambda t: fio.read_cameras_json(write_bytes(
        t / "cams.json", json.dumps({"rows": "2", "cols": 2, "width": 8, "height": 6, "spacing": 0.05,
                                     "fx": 8}).encode())),
          FormatError, r"cams.json: invalid camera array: camera array rows must be a whole number, got '2'",
          names_file=True),
    error("F49-cameras-json-fx-length", lambda t: fio.read_cameras_json(write_bytes(
        t / "cams.json", json.dumps({"rows": 2, "cols": 2, "width": 8, "height": 6, "spacing": 0.05,
                                     "fx": [8, 8, 8]}).encode())),
          FormatError, r"cams.json: invalid camera array: camera array fx has shape \(3,\)", names_file=True),
    error("F50-sidecar-newer-version", lambda t: fio.read_capture(edit_sidecar(capture_folder(t), version=2)),
          FormatError, r"cameras.json: froxwarp.capture version 2 is newer than this froxwarp reads \(version 1\)",
          names_file=True),
    error("F51-sidecar-views-vs-cameras", lambda t: fio.read_capture(capture_folder(t, rows=1, cols=3)),
          FormatError, r"cameras.json: views\[0\] lists 4 paths but cameras has rows x cols = 1x3 = 3",
          names_file=True),
    error("F52-sidecar-missing-cameras", lambda t: fio.read_capture(edit_sidecar(capture_folder(t), cameras=None)),
          FormatError, r"cameras.json: missing key 'cameras' \(the camera array\)", names_file=True),
    error("F53-sidecar-absurd-image-size", lambda t: fio.read_capture(capture_folder(t, width=10**9)),
          FormatError, r"cam0.exr: image is 8x6 px but camera 0 expects 1000000000x6", names_file=True),
]


def test_the_table_has_every_row_once():
    ids = [row.id for row in ROWS]
    assert len(ids) == len(set(ids)) and len(ids) >= 30
    text = (Path(__file__).parents[1] / "docs" / "ROBUSTNESS.md").read_text()
    missing = [i for i in ids if f"`{i}`" not in text]
    assert not missing, f"rows without a line in docs/ROBUSTNESS.md: {missing}"


@pytest.mark.parametrize("row", ROWS, ids=[row.id for row in ROWS])
def test_bad_input(row, tmp_path):
    if row.error is None:
        with deadline(60.0):
            result = row.call(tmp_path)
        row.check(result)
        return
    with pytest.raises(row.error) as info, deadline(60.0):
        row.call(tmp_path)
    message = str(info.value)
    assert "\n" not in message, message
    assert re.search(row.match, message), f"{message!r} does not match {row.match!r}"
    if row.names_file:
        assert str(tmp_path) in message, message



def test_openexr_own_lines_stay_off_stdout(tmp_path, capfd):
    """Row F3 again, at the file-descriptor level: OpenEXR's C++ library prints its own warning about the damaged
    pixels on stdout ("Exception raised reading pixel data …", measured before the fix); it now ends up in the
    one-line error instead, and nothing reaches stdout."""
    folder = exr_folder(tmp_path)
    cut(folder / "frame0000_cam002.exr", -10)
    capfd.readouterr()
    with pytest.raises(FormatError, match=r"frame0000_cam002.exr: .* damaged or truncated\); OpenEXR: .+") as info:
        fio.read_exr_lightfield(tmp_path / "views")
    out, err = capfd.readouterr()
    assert out == "" and "OpenEXR" not in err, (out, err)
    assert "\n" not in str(info.value)
