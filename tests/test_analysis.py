"""Fristograms, class distributions, example froxels and the figures (PNG + SVG)."""

import json

import numpy as np
import pytest
from handbuilt import field_from_rays, plane_lightfield, small_cameras

import froxwarp as fw
from froxwarp import plots
from froxwarp.analysis import class_distribution, example_froxels, fristogram
from froxwarp.accuracy import material_confusion
from froxwarp.classification import FroxelClass, classify
from froxwarp.reduction import reduce

U, L, O, N = (int(c) for c in FroxelClass)


def counted_field():
    # rays per froxel 1, 2, 16, 16, 20 (20 rays: 16 cameras, 4 of them twice)
    rays = [np.full((n, 3), 9) for n in (1, 2, 16, 16, 20)]
    rays[3] = np.r_[np.full((15, 3), 40), [[200, 0, 0]]]
    return field_from_rays(rays, cameras=small_cameras())


def test_fristogram_by_cameras():
    field = counted_field()
    fr = fristogram(field, label="hand")
    np.testing.assert_array_equal(fr.values, np.arange(1, 17))
    want = np.zeros(16, int)
    want[[0, 1, 15]] = [1, 1, 3]
    np.testing.assert_array_equal(fr.froxels, want)
    assert fr.rays[15] == 52 and fr.rays.sum() == field.num_rays == 55
    np.testing.assert_allclose(fr.cdf[-1], 1.0)
    assert fr.cdf[1] == pytest.approx(0.4)
    assert fr.fraction_seen_by_all() == pytest.approx(0.6)
    assert fr.median == 16 and fr.mean == pytest.approx((1 + 2 + 48) / 5)
    d = json.loads(json.dumps(fr.to_dict()))
    assert d["fraction_seen_by_all"] == pytest.approx(0.6) and d["num_cameras"] == 16


def test_fristogram_by_rays_and_reduced_fields():
    field = counted_field()
    fr = fristogram(field, "rays")
    assert fr.values[-1] == 20 and fr.froxels[19] == 1 and fr.froxels[15] == 2
    with pytest.raises(ValueError, match="camera fristogram"):
        fr.fraction_seen_by_all()
    with pytest.raises(ValueError, match="quantity"):
        fristogram(field, "pixels")
    red = reduce(field, "mean-all")
    assert fristogram(red, "rays").froxels.tolist() == [5]          # one ray each after reduction
    assert fristogram(red).froxels[15] == 3                          # cameras that saw the froxel before


def test_class_distribution_and_examples():
    field = counted_field()
    c = classify(field, method="robust", assign=True)
    np.testing.assert_array_equal(c.numpy(), [U, L, L, O, L])
    d = class_distribution(field, c, label="hand")
    assert d.froxels.shape == (20, 4)
    assert d.froxels[0, U] == 1 and d.froxels[15, L] == 1 and d.froxels[15, O] == 1 and d.froxels[19, L] == 1
    assert d.totals == {"undetermined": 1, "lambertian": 3, "outlier": 1, "non-lambertian": 0}
    json.dumps(d.to_dict())
    assert class_distribution(field).totals == d.totals        # from field.classes
    ex = example_froxels(field, c)
    assert ex == {"lambertian": 4, "outlier": 3}              # 20 rays beat 16; no non-lambertian froxel


def test_figures_are_written(tmp_path):
    lf, band = plane_lightfield(width=48, height=24)
    field = fw.froxelize(lf, device="cpu")
    c = classify(field, method="robust")
    figs = {
        "fristogram": plots.plot_fristogram([fristogram(field, label="plane"), fristogram(counted_field(), label="hand")]),
        "fristogram_rays": plots.plot_fristogram(fristogram(field, "rays")),
        "classes": plots.plot_class_distribution(class_distribution(field, c)),
        "rays": plots.plot_froxel_rays(field, example_froxels(field, c), classification=c),
        "accuracy": plots.plot_accuracy([
            {"method": "paper", "truth": "reference", "noise_sigma": 0, "balanced_accuracy": 0.9},
            {"method": "paper", "truth": "reference", "noise_sigma": 3, "balanced_accuracy": 0.5},
            {"method": "aware", "truth": "reference", "noise_sigma": 0, "balanced_accuracy": 0.95},
            {"method": "aware", "truth": "reference", "noise_sigma": 3, "balanced_accuracy": 0.9}]),
        "materials": plots.plot_material_classes([material_confusion(
            field, c, material_ids=band, materials={0: {"name": "a", "kind": "diffuse"},
                                                    1: {"name": "b", "kind": "metal"},
                                                    2: {"name": "c", "kind": "glossy"}})]),
        "reduction": plots.plot_reduction([{"mode": "mean-all", "kept_percent": 8.6, "ssim": 0.96},
                                           {"mode": "adaptive", "kept_percent": 20.0}]),
    }
    for name, fig in figs.items():
        paths = plots.save_figure(fig, tmp_path / name)
        assert [p.suffix for p in paths] == [".png", ".svg"]
        assert all(p.stat().st_size > 2000 for p in paths), name
        assert paths[1].read_text().lstrip().startswith("<?xml")


def test_figures_leave_the_users_matplotlib_alone():
    """Importing and using froxwarp.plots changes neither the backend nor pyplot's list of figures."""
    import subprocess
    import sys

    code = ("import matplotlib; matplotlib.use('svg'); import matplotlib.pyplot as plt; "
            "import froxwarp.plots as p; fig = p.plot_reduction([{'mode': 'mean-all', 'kept_percent': 8.6}]); "
            "print(matplotlib.get_backend(), len(plt.get_fignums()), type(fig).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["svg", "0", "Figure"]
