"""Per-pixel labels through the transform, and the colour encoding (sRGB / linear) of a light field."""

import numpy as np
import pytest
from devices import each_device
from handbuilt import field_from_rays, small_cameras
from test_froxelize import random_lightfield
from test_ply import read_ply

import froxwarp as fw
from froxwarp.accuracy import froxel_materials, material_confusion
from froxwarp.classification import FroxelClass
from froxwarp.color import srgb_decode, srgb_encode
from froxwarp.io.ply import export_ply
from froxwarp.io.store import load_field, load_lightfield, save_field, save_lightfield


def labelled_lightfield(seed=3, *, frames=2, color_dtype=np.uint8):
    """A 5D light field with invalid rays and labels that are piecewise constant (so froxels are mostly pure)
    with a sprinkle of random labels (so majorities, ties and purities below 1 occur)."""
    lf = random_lightfield(seed, frames=frames, color_dtype=color_dtype)
    rng = np.random.default_rng(seed)
    labels = np.broadcast_to((np.arange(lf.width) // 6)[None, None, None, :] + 10, lf.depth.shape).copy()
    noisy = rng.random(labels.shape) < 0.3
    labels[noisy] = rng.integers(-3, 40, int(noisy.sum()))
    return fw.LightField(lf.cameras, lf.color, lf.depth, labels=labels, frame_rate=lf.frame_rate)


def majority_oracle(field, labels):
    """numpy: (majority label, purity) per froxel from each real ray's (frame, camera, v, u); ties → lowest."""
    off = field.numpy("offsets")
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    frame = field.froxel_frame()
    major = np.empty(field.num_froxels, np.int32)
    purity = np.empty(field.num_froxels, np.float32)
    for f in range(field.num_froxels):
        sl = slice(off[f], off[f + 1])
        real = cam[sl] >= 0
        if not real.any():
            major[f], purity[f] = -1, 0.0
            continue
        values = labels[frame[f], cam[sl][real], pix[sl][real, 1], pix[sl][real, 0]]
        uniq, counts = np.unique(values, return_counts=True)  # sorted: argmax takes the lowest of a tie
        major[f] = uniq[np.argmax(counts)]
        purity[f] = np.float32(counts.max() / real.sum())
    return major, purity


@each_device
def test_transform_carries_majority_label_and_purity(device):
    lf = labelled_lightfield()
    field = fw.froxelize(lf, device=device)
    assert field.has_labels
    major, purity = majority_oracle(field, lf.labels)
    np.testing.assert_array_equal(field.numpy("majority_label"), major)
    np.testing.assert_array_equal(field.numpy("label_purity"), purity)
    assert 0.0 < purity.min() < 1.0 and purity.max() == 1.0  # the test data has impure and pure froxels
    # the after-the-fact lookup and the transform agree
    mat, pur = froxel_materials(field, lf.labels)
    np.testing.assert_array_equal(mat, major)
    np.testing.assert_array_equal(pur, purity)
    # a field without labels has none, and the transform is otherwise unchanged
    plain = fw.froxelize(fw.LightField(lf.cameras, lf.color, lf.depth, frame_rate=lf.frame_rate), device=device)
    assert not plain.has_labels and plain.majority_label is None
    np.testing.assert_array_equal(plain.numpy("keys"), field.numpy("keys"))
    np.testing.assert_array_equal(plain.numpy("ray_color"), field.numpy("ray_color"))


def test_labels_survive_reduction_device_copy_and_files(tmp_path):
    lf = labelled_lightfield()
    save_lightfield(tmp_path / "a.lightfield", lf)
    back = load_lightfield(tmp_path / "a.lightfield")
    np.testing.assert_array_equal(back.labels, lf.labels)
    assert back.color_encoding == "srgb"
    field = fw.froxelize(back, device="cpu")
    classes = fw.classify(field)
    reduced = fw.reduce(field, "mean-all", classification=classes)
    np.testing.assert_array_equal(reduced.numpy("majority_label"), field.numpy("majority_label"))
    copy = reduced.to("cpu")
    np.testing.assert_array_equal(copy.numpy("label_purity"), field.numpy("label_purity"))
    save_field(tmp_path / "r.froxel", reduced)
    loaded = load_field(tmp_path / "r.froxel", device="cpu")
    np.testing.assert_array_equal(loaded.numpy("majority_label"), field.numpy("majority_label"))
    np.testing.assert_array_equal(loaded.numpy("label_purity"), field.numpy("label_purity"))
    assert loaded.color_encoding == "srgb"
    # the after-the-fact lookup skips a reduced field's synthetic rays (mean-all keeps a real ray only where a
    # froxel had one ray); the field's own summary describes the froxel before reduction
    mat, pur = froxel_materials(reduced, lf.labels)
    real = np.add.reduceat(reduced.numpy("ray_camera") >= 0, reduced.numpy("offsets")[:-1]) > 0
    assert 0 < real.sum() < real.size
    assert (mat[~real] == -1).all() and (pur[~real] == 0).all()
    np.testing.assert_array_equal(mat[real], field.numpy("majority_label")[real])


def test_ply_export_has_label_columns(tmp_path):
    lf = labelled_lightfield(frames=1)
    field = fw.froxelize(lf, device="cpu")
    export_ply(tmp_path / "f.ply", field, include_background=True)
    header, vertices = read_ply(tmp_path / "f.ply")
    assert "property int label" in header and "property float label_purity" in header
    np.testing.assert_array_equal(vertices["label"], field.numpy("majority_label")[vertices["froxel"]])
    np.testing.assert_array_equal(vertices["label_purity"], field.numpy("label_purity")[vertices["froxel"]])
    export_ply(tmp_path / "g.ply", fw.froxelize(fw.LightField(lf.cameras, lf.color, lf.depth), device="cpu"))
    assert not any("label" in line for line in read_ply(tmp_path / "g.ply")[0])


def test_material_confusion_reads_the_fields_labels():
    lf = labelled_lightfield(frames=1)
    field = fw.froxelize(lf, device="cpu")
    classes = fw.classify(field, assign=False)
    materials = {i: {"name": f"m{i}", "kind": "diffuse" if i % 2 else "glossy"} for i in range(-3, 40)}
    from_field = material_confusion(field, classes, materials=materials)
    explicit = material_confusion(field, classes, materials=materials, material_ids=lf.labels)
    assert from_field.to_dict() == explicit.to_dict()
    with pytest.raises(ValueError, match="material ids"):
        material_confusion(fw.froxelize(fw.LightField(lf.cameras, lf.color, lf.depth), device="cpu"), classes,
                           materials=materials)


@pytest.mark.parametrize(
    "labels, message",
    [(np.zeros((2, 3, 4)), "labels must have the depth's shape"),
     (np.zeros((12, 17, 23), np.float32), "labels must be integers"),
     (np.full((12, 17, 23), 2**40), "labels must fit int32"),
     (np.zeros((12, 17, 23), bool), "labels must be integers")],
)
def test_bad_labels_are_named(labels, message):
    lf = random_lightfield(1)
    with pytest.raises(ValueError, match=message):
        fw.LightField(lf.cameras, lf.color, lf.depth, labels=labels)


# -- colour encoding ---------------------------------------------------------------------------------


def test_encoding_defaults_validation_and_transport(tmp_path):
    lf8 = random_lightfield(2)
    lff = random_lightfield(2, color_dtype=np.float32)
    assert lf8.color_encoding == "srgb" and lff.color_encoding == "linear"
    as_display = fw.LightField(lff.cameras, lff.color, lff.depth, color_encoding="srgb")
    assert as_display.color_encoding == "srgb"
    with pytest.raises(ValueError, match="color_encoding must be one of"):
        fw.LightField(lff.cameras, lff.color, lff.depth, color_encoding="rec709")
    assert as_display.select_cameras([0, 1]).color_encoding == "srgb"
    assert as_display.frames(slice(0, 1)).color_encoding == "srgb"
    field = fw.froxelize(as_display, device="cpu")
    assert field.color_encoding == "srgb"
    save_lightfield(tmp_path / "f.lightfield", as_display)
    assert load_lightfield(tmp_path / "f.lightfield").color_encoding == "srgb"
    save_field(tmp_path / "f.froxel", fw.froxelize(lff, device="cpu"))
    assert load_field(tmp_path / "f.froxel", device="cpu").color_encoding == "linear"


def test_srgb_curve_matches_the_standard():
    x = np.array([0.0, 0.0031308, 0.01, 0.18, 0.5, 1.0, 2.0, 10.0])
    y = srgb_encode(x)
    assert y[0] == 0.0 and abs(y[5] - 1.0) < 1e-12
    assert abs(y[3] * 255 - 118.0) < 0.6  # 18 % grey is display value ≈ 118
    assert np.all(np.diff(y) > 0)  # HDR values stay ordered, nothing clips
    np.testing.assert_allclose(srgb_decode(y), x, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_linear_field_is_classified_on_the_display_scale(dtype):
    """σ of a linear field equals σ of the same colours sRGB-encoded (numpy oracle), HDR included."""
    rng = np.random.default_rng(5)
    linear = [rng.uniform(0.02, 3.0, (1, 3)) * (1 + rng.normal(0, 0.01, (16, 3))) for _ in range(40)]
    linear += [np.full((16, 3), 0.2), np.full((16, 3), 5.0) + np.arange(16)[:, None] * 0.05]
    linear = [np.maximum(x, 0).astype(dtype) for x in linear]
    field = field_from_rays(linear, color_dtype=dtype)
    field.color_encoding = "linear"
    got = fw.classify(field, assign=False)
    want_sigma = np.array([(srgb_encode(x.astype(np.float64)) * 255).std(axis=0).max() for x in linear])
    np.testing.assert_allclose(got.sigma.numpy(), want_sigma, rtol=1e-5, atol=1e-4)
    assert got.params["color_encoding"] == "linear"
    assert got.sigma.numpy()[-1] > 2.0  # HDR ramp 5.0 … 5.75: distinct on the display scale, not clipped
    bright = int((field.numpy("mean_color").max(axis=1) > 1.0).sum())
    assert 0 < bright < field.num_froxels
    assert any(w.startswith(f"{bright} of {field.num_froxels} froxels are brighter than display white")
               for w in got.warnings)
    assert "linear colour encoded" in repr(got)
    # the same colours read as display values give other σ (the encoding matters)
    field.color_encoding = "srgb"
    naive = fw.classify(field, assign=False)
    assert not np.allclose(naive.sigma.numpy(), want_sigma, rtol=0.05)
    assert naive.params["color_encoding"] == "srgb"


def test_noisy_dark_wall_is_lambertian_in_srgb_not_in_linear_times_255():
    """Sensor noise is roughly uniform on the display scale: in linear × 255 a dark wall's noise is hidden
    and a bright one's is inflated. Classified in the encoding the thresholds are defined in, a wall at
    display noise σ = 1.2 is lambertian wherever it is, dark or bright."""
    rng = np.random.default_rng(9)
    levels = np.repeat(np.linspace(30, 230, 60), 2)
    display = [np.clip(level + rng.normal(0, 1.2, (16, 3)), 0, 255) / 255.0 for level in levels]
    linear = [srgb_decode(d).astype(np.float32) for d in display]
    field = field_from_rays(linear, color_dtype=np.float32)
    field.color_encoding = "linear"
    right = fw.classify(field, std_threshold=2.0, assign=False).numpy()
    field.color_encoding = "srgb"  # the mistake: linear values read as display values
    wrong = fw.classify(field, std_threshold=2.0, assign=False).numpy()
    assert (right == FroxelClass.LAMBERTIAN).mean() > 0.95
    bright, dark = levels > 200, levels < 100
    assert (wrong[dark] == FroxelClass.LAMBERTIAN).all()  # linear shadows look flatter than they are …
    assert (wrong[bright] == FroxelClass.LAMBERTIAN).mean() < 0.5  # … and highlights noisier


def test_field_rejects_unknown_encoding():
    with pytest.raises(ValueError, match="FroxelField.color_encoding"):
        import dataclasses
        dataclasses.replace(field_from_rays([np.zeros((2, 3))], cameras=small_cameras()), color_encoding="xyz")


def test_scene_material_ids_travel_as_labels():
    from froxwarp.scenes import render_classroom

    scene = render_classroom(rows=2, cols=2, width=64, height=40)
    field = fw.froxelize(scene.labelled_lightfield(), device="cpu")
    classes = fw.classify(field, assign=False)
    assert material_confusion(field, classes, materials=scene.materials).to_dict() == \
        material_confusion(field, classes, scene).to_dict()


def test_truth_can_restrict_the_negatives():
    lf = labelled_lightfield(frames=1)
    field = fw.froxelize(lf, device="cpu")
    classes = fw.classify(field, assign=False)
    materials = {i: {"name": f"m{i}", "kind": "diffuse" if i % 2 else "glossy"} for i in range(-3, 40)}
    truth = np.random.default_rng(4).random(field.num_froxels) < 0.3
    loose = material_confusion(field, classes, materials=materials, view_dependent_truth=truth)
    strict = material_confusion(field, classes, materials=materials, view_dependent_truth=truth,
                                truth_for_negatives=True)
    assert (loose.tp, loose.fn) == (strict.tp, strict.fn)  # positives are unchanged
    assert loose.view_dependent_negatives == 0 and strict.view_dependent_negatives > 0
    assert (loose.tn + loose.fp) - (strict.tn + strict.fp) == strict.view_dependent_negatives
