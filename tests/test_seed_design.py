"""The seed-design baseline of the benchmarks (numba): it runs, and its froxels are froxwarp's."""

import importlib.util
import json

import numpy as np
import pytest
from test_froxelize import random_lightfield

import froxwarp as fw
from benchmarks.common import hci_like_lightfield

pytestmark = pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")


@pytest.mark.parametrize("make", [lambda: hci_like_lightfield(5, 5, 48, baseline=0.1), lambda: random_lightfield(3)],
                         ids=["hci-like", "random-with-invalid-rays"])
def test_seed_transform_finds_froxwarps_froxels(make):
    from benchmarks.seed_design import seed_render, seed_transform

    lf = make()
    seed = seed_transform(lf)
    field = fw.froxelize(lf, device="cpu")
    assert seed.num_froxels == field.num_froxels
    order = np.argsort(seed.keys)
    np.testing.assert_array_equal(seed.keys[order], field.numpy("keys"))
    np.testing.assert_array_equal(seed.counts[order], field.numpy("counts"))
    np.testing.assert_allclose(seed.mean_color[order], field.numpy("mean_color"), atol=1e-5)
    assert seed.invalid == lf.num_invalid_rays
    # every valid ray is in its froxel's list exactly once
    listed = np.zeros(seed.ray_froxel.shape[0], np.int64)
    for f in range(seed.num_froxels):
        r = seed.head[f]
        while r >= 0:
            assert seed.ray_froxel[r] == f
            listed[r] += 1
            r = seed.next_ray[r]
    np.testing.assert_array_equal(listed, (seed.ray_froxel >= 0).astype(np.int64))
    image = seed_render(seed, lf.cameras[0])
    assert image.shape == (lf.height, lf.width, 3) and (image.max(axis=2) > 0).mean() > 0.5


def test_seed_suite_quick_run_writes_ratios(tmp_path):
    from benchmarks import run

    assert run.main(["--device", "cpu", "--suite", "seed", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "seed_comparison_cpu.json").read_text())
    assert data["machine"]["device"] == "cpu" and data["numba_threads"] == 1
    for scene in data["scenes"]:
        assert scene["transform_speedup_over_seed"]["froxelize(lf)"] > 0
        assert 0 < scene["render"]["seed design"]["ssim"] <= 1
        assert set(scene["stages_s"]) >= {"insert", "compact", "csr", "gather", "stats"}
    assert "seed_comparison_cpu.md" in (tmp_path / "SUMMARY.md").read_text()
