"""Property-based tests (hypothesis) over random small camera arrays, depth maps and colours: conservation of
rays, determinism, key pack/unpack identity, save/load identity, and a leave-one-out render never worse than
its measured bound on smooth scenes (docs/ROBUSTNESS.md, "Properties").

The examples are derandomised (the same ones every run, no example database) so that CI is reproducible; run
``FROXWARP_HYPOTHESIS=explore python -m pytest tests/test_properties.py`` to search with fresh random examples
(20× as many).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import hypothesis.extra.numpy as hnp
import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from oracle import reference_keys
from render_scenes import Quad, ground_truth, lightfield_of, seen_by_capture

import froxwarp as fw
import froxwarp.io as fio
from froxwarp.field import FIELD_ARRAYS
from froxwarp.grid import FroxelGrid, KeyRangeError
from froxwarp.kernels import keys as key_kernels

settings.register_profile("ci", deadline=None, database=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("explore", parent=settings.get_profile("ci"), derandomize=False)
PROFILE = os.environ.get("FROXWARP_HYPOTHESIS", "ci")
settings.load_profile(PROFILE)
SCALE = 20 if PROFILE == "explore" else 1


def examples(n: int) -> settings:
    return settings(max_examples=n * SCALE)


EMPTY = np.iinfo(np.uint64).max
TIE = 1e-9  # tests/oracle.py: rays this close to a cell boundary may round either way


# -- strategies ---------------------------------------------------------------------------------------
@st.composite
def camera_arrays(draw) -> fw.CameraArray:
    """1–3 × 1–3 cameras (at least two), 1–12 × 1–10 px, spacing 1–20 cm per axis, focal lengths 5–50 px
    (shared or per camera), principal points within 2 px of the centre, a named trigger pattern."""
    rows, cols = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    assume(rows * cols >= 2)
    n = rows * cols
    width, height = draw(st.integers(1, 12)), draw(st.integers(1, 10))
    per_camera = draw(st.booleans())
    focal = st.floats(5.0, 50.0)
    fx = draw(st.lists(focal, min_size=n, max_size=n)) if per_camera else draw(focal)
    shift = st.lists(st.floats(-2.0, 2.0), min_size=n, max_size=n)
    cx = (width - 1) / 2 + np.array(draw(shift))
    cy = (height - 1) / 2 + np.array(draw(shift))
    spacing = (draw(st.floats(0.01, 0.2)), draw(st.floats(0.01, 0.2)))
    pattern = draw(st.sampled_from(["sync", "columns", "rows", "checkerboard"]))
    cams = fw.CameraArray(rows, cols, spacing=spacing, width=width, height=height, fx=fx, cx=cx, cy=cy)
    return cams.with_trigger_pattern(pattern)


@st.composite
def lightfields(draw, frames=st.integers(1, 2)) -> fw.LightField:
    """A light field of :func:`camera_arrays`: depth a plane (so froxels hold several rays) with random depths,
    inf, NaN, zero and negative values scattered in; colour uint8, float16 or float32 (HDR up to 4)."""
    cams = draw(camera_arrays())
    t = draw(frames)
    shape = (t, len(cams), cams.height, cams.width)
    grid = FroxelGrid.from_cameras(cams)
    near = float(np.nextafter(np.float32(max(0.05, 1.01 * grid.disparity_limit_depth / key_kernels.K_LIMIT)),
                              np.float32(np.inf)))  # the key's nearest slice, as a float32
    plane = draw(st.floats(near, 20.0, width=32))
    depth = draw(hnp.arrays(np.float32, shape, fill=st.just(np.float32(plane)), elements=st.one_of(
        st.floats(near, 50.0, width=32), st.just(np.inf), st.just(np.nan), st.just(0.0),
        st.floats(-5.0, -2.0**-10, width=32))))
    dtype = draw(st.sampled_from([np.uint8, np.float16, np.float32]))
    if dtype == np.uint8:
        color = draw(hnp.arrays(np.uint8, shape + (3,)))
    else:
        color = draw(hnp.arrays(dtype, shape + (3,), elements=st.floats(0.0, 4.0, width=16)))
    return fw.LightField(cams, color, depth, frame_rate=24.0 if t > 1 else None)


def valid_ray_ids(lf: fw.LightField) -> np.ndarray:
    """Flat ids ((frame · N + camera) · H + v) · W + u of the rays with valid depth."""
    return np.flatnonzero(lf.depth.reshape(-1) > 0)


def field_ray_ids(field: fw.FroxelField, lf: fw.LightField) -> np.ndarray:
    """The same ids of every ray the field holds (its frame from its froxel's time slice)."""
    counts = field.numpy("counts")
    frame = np.repeat(field.froxel_frame(), counts)
    cam, px = field.numpy("ray_camera"), field.numpy("ray_pixel")
    return ((frame * lf.num_cameras + cam) * lf.height + px[:, 1]) * lf.width + px[:, 0]


# -- conservation and determinism ----------------------------------------------------------------------
@examples(100)
@given(lightfields())
def test_every_valid_ray_is_in_exactly_one_froxel(lf):
    field = fw.froxelize(lf, device="cpu")
    field.check_invariants(full=True)
    ids = field_ray_ids(field, lf)
    np.testing.assert_array_equal(np.sort(ids), valid_ray_ids(lf))  # each valid ray once, no other
    np.testing.assert_array_equal(field.numpy("ray_color"), lf.color.reshape(-1, 3)[ids])  # with its own colour
    np.testing.assert_array_equal(field.numpy("ray_depth"), lf.depth.reshape(-1)[ids])  # and depth
    np.testing.assert_array_equal(field.invalid_rays, lf.invalid_counts())
    # and in the froxel the float64 oracle gives it (rays on a cell boundary may round either way)
    for frame in range(lf.num_frames):
        ref, valid, dist = reference_keys(lf, field.grid, frame)
        got = np.full(ref.shape, EMPTY, np.uint64)
        mine = (ids // ref.size) == frame
        got[ids[mine] % ref.size] = np.repeat(field.numpy("keys"), field.numpy("counts"))[mine]
        assert not ((got != ref) & (dist >= TIE)).any()


def field_bytes(field: fw.FroxelField) -> dict[str, bytes]:
    return {name: field.numpy(name).tobytes() for name in FIELD_ARRAYS}


@examples(50)
@given(lightfields(), st.sampled_from(["rows", "camera"]))
def test_transforms_classes_and_renders_are_bit_identical_run_to_run(lf, order):
    first = fw.froxelize(lf, device="cpu")
    second = fw.froxelize(lf, device="cpu", thread_order=order)
    assert field_bytes(first) == field_bytes(second)
    for method in ("paper", "robust"):
        a, b = fw.classify(first, method=method), fw.classify(second, method=method)
        assert a.classes.numpy().tobytes() == b.classes.numpy().tobytes()
    camera = lf.cameras[0].with_(position=lf.cameras.positions.mean(axis=0))
    x, y = fw.render(first, camera), fw.render(second, camera)
    assert x.color.tobytes() == y.color.tobytes() and x.mask.tobytes() == y.mask.tobytes()


# -- keys ---------------------------------------------------------------------------------------------------
LO, HI = -key_kernels.IJ_BIAS, key_kernels.IJ_LIMIT - 1 - key_kernels.IJ_BIAS
cells = st.tuples(st.integers(LO, HI), st.integers(LO, HI), st.integers(0, key_kernels.K_LIMIT - 1),
                  st.integers(0, key_kernels.T_LIMIT - 1))
GRID = FroxelGrid.from_cameras(fw.CameraArray(2, 2, spacing=0.05, width=8, height=6, fx=8.0))


@examples(200)
@given(st.lists(cells, min_size=1, max_size=50))
def test_pack_unpack_is_the_identity_and_keys_sort_by_t_j_i_k(cell_list):
    i, j, k, t = (np.array(c) for c in zip(*cell_list))
    keys = GRID.pack(i, j, k, t)
    for got, want in zip(GRID.unpack(keys), (i, j, k, t)):
        np.testing.assert_array_equal(got, want)
    assert (keys < np.uint64(1 << 63)).all()
    np.testing.assert_array_equal(np.argsort(keys, kind="stable"), np.lexsort((k, i, j, t)))


@examples(100)
@given(cells, st.sampled_from("ijkt"), st.sampled_from([-1, 1]), st.integers(0, 1 << 20))
def test_cells_outside_the_bit_fields_are_refused(cell, field, side, beyond):
    values = dict(zip("ijkt", cell))
    lo, hi = {"i": (LO, HI), "j": (LO, HI), "k": (0, key_kernels.K_LIMIT - 1), "t": (0, key_kernels.T_LIMIT - 1)}[field]
    values[field] = hi + 1 + beyond if side > 0 else lo - 1 - beyond
    try:
        GRID.pack(**values)
    except KeyRangeError as err:
        assert f"froxel index {field} = {values[field]} does not fit" in str(err)
    else:
        raise AssertionError(f"{field} = {values[field]} was packed")


# -- save / load -----------------------------------------------------------------------------------------------
@examples(40)
@given(lightfields(), st.booleans())
def test_froxel_and_lightfield_files_round_trip_bit_exactly(lf, compress):
    field = fw.froxelize(lf, device="cpu")
    fw.classify(field, assign=True)
    with tempfile.TemporaryDirectory() as tmp:
        fio.save_field(Path(tmp) / "f.froxel", field, compress=compress)
        fio.save_lightfield(Path(tmp) / "l.lightfield", lf, compress=compress)
        loaded = fio.load_field(Path(tmp) / "f.froxel", device="cpu")
        back = fio.load_lightfield(Path(tmp) / "l.lightfield")
    assert field_bytes(loaded) == field_bytes(field)
    assert loaded.classes.numpy().tobytes() == field.classes.numpy().tobytes()
    assert loaded.cameras == field.cameras and loaded.grid == field.grid
    np.testing.assert_array_equal(loaded.invalid_rays, field.invalid_rays)
    assert (back.color.tobytes(), back.depth.tobytes()) == (lf.color.tobytes(), lf.depth.tobytes())  # NaN too
    assert back.cameras == lf.cameras and back.color_encoding == lf.color_encoding
    assert back.frame_rate == lf.frame_rate


# -- leave-one-out on smooth scenes ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SmoothQuad(Quad):
    """A quad with three low sinusoids per channel and no checker (render_scenes.Quad has sharp edges)."""

    def texture(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        x, y = a * np.linalg.norm(self.edge_u), b * np.linalg.norm(self.edge_v)
        out = np.empty(a.shape + (3,))
        for ch in range(3):
            acc = np.full(a.shape, rng.uniform(0.3, 0.7))
            for _ in range(3):
                fu, fv = rng.uniform(-1, 1, 2) * self.frequency * 2 * np.pi / np.sqrt(2)
                acc += rng.uniform(0.05, 0.1) * np.sin(fu * x + fv * y + rng.uniform(0, 2 * np.pi))
            out[..., ch] = acc
        return np.clip(out, 0.0, 1.0)


#: Leave-one-out PSNR floors (dB, pixels some remaining camera saw) on the smooth scenes below. Measured over
#: the 2,496 corners of the parameter box (two textures each): minimum 44.97 (ray mode) and 40.89 (froxel
#: mode); over 503 random draws inside it 49.17 and 44.85. Floors about 2 dB below the corner minimum.
LOO_FLOOR_DB = {"rays": 43.0, "froxels": 39.0}


@st.composite
def smooth_scenes(draw):
    """1–3 × 2–3 cameras (at least three) of 32×24 px, 2–6 cm apart, 25–40 px focal length; a plane 1.5–4 m
    away tilted ±30° about y, filling every view, with a texture of at most 0.01–0.1 cycles per pixel at its
    depth; one held-out camera."""
    rows, cols = draw(st.integers(1, 3)), draw(st.integers(2, 3))
    assume(rows * cols >= 3)
    fx = draw(st.floats(25.0, 40.0))
    cams = fw.CameraArray(rows, cols, spacing=(draw(st.floats(0.02, 0.06)), draw(st.floats(0.02, 0.06))),
                          width=32, height=24, fx=fx)
    z, tilt = draw(st.floats(1.5, 4.0)), np.radians(draw(st.floats(-30.0, 30.0)))
    edge = np.array([np.cos(tilt), 0.0, np.sin(tilt)]) * 8 * z
    quad = SmoothQuad(tuple(np.array([0.0, -3 * z, z]) - edge / 2), tuple(edge), (0.0, 6.0 * z, 0.0),
                      seed=draw(st.integers(0, 1000)), frequency=draw(st.floats(0.01, 0.1)) * fx / z)
    return cams, [quad], draw(st.integers(0, rows * cols - 1))


@examples(60)
@given(smooth_scenes(), st.sampled_from(["rays", "froxels"]))
def test_leave_one_out_on_smooth_scenes_meets_its_floor(scene, mode):
    cams, quads, k = scene
    rest = lightfield_of(cams, quads).without_camera(k)
    image = fw.render(fw.froxelize(rest, device="cpu"), cams[k], own_rays=False, mode=mode)
    truth, _ = ground_truth(cams[k], quads)
    seen = seen_by_capture(cams[k], quads, rest)
    assert seen.mean() > 0.5 and (image.mask[seen] > 0).all()  # no hole where a remaining camera saw the plane
    mse = float(((image.color - truth)[seen] ** 2).mean())
    assert 10 * np.log10(1.0 / max(mse, 1e-12)) >= LOO_FLOOR_DB[mode]
