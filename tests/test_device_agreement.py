"""The CPU ↔ CUDA agreement tool's comparison (benchmarks/device_agreement.py, issue 25).

Arrays that hold NaN at the same positions and agree elsewhere are bit-identical (the depth-consistency
arrays keep NaN for invalid depth: NaN ≠ NaN made them "differ" with a largest difference of 0); NaN on one
side only is a difference, at any tolerance, and is counted. ``--compare`` runs end to end on a dump
written here, with the recomputation replaced by fixed arrays (the real one takes a minute on the CPU).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import common, device_agreement


def _depth_with_nan() -> np.ndarray:
    depth = np.linspace(0.5, 4.0, 60, dtype=np.float32).reshape(3, 4, 5)
    depth[0, 1, 2] = depth[2, 3, 4] = np.nan
    depth[1, 0, 0] = np.inf
    return depth


def test_nan_at_the_same_positions_is_bit_identical():
    depth = _depth_with_nan()
    row = device_agreement.compare_arrays("depth_flag_depth", depth, depth.copy())
    assert row["identical"] and row["ok"] and row["nan_mismatch"] == 0 and row["max_abs_diff"] == 0.0
    assert not np.array_equal(depth, depth.copy())  # what the old comparison asked, and why it failed
    # tolerant arrays too, and integer arrays are unaffected
    sigma = device_agreement.compare_arrays("0_paper_sigma", depth, depth.copy())
    assert sigma["identical"] and sigma["ok"]
    ints = np.arange(12, dtype=np.int32)
    assert device_agreement.compare_arrays("x_classes", ints, ints.copy())["identical"]


def test_nan_on_one_side_only_is_a_difference_with_its_count():
    depth = _depth_with_nan()
    other = depth.copy()
    other[0, 0, 0] = np.nan  # NaN here only
    other[2, 3, 4] = 1.0  # NaN on this side only
    row = device_agreement.compare_arrays("depth_denoise_depth", depth, other)
    assert not row["identical"] and not row["ok"] and row["nan_mismatch"] == 2
    assert row["max_abs_diff"] == 0.0  # the numbers both sides hold agree
    # a float statistic within tolerance elsewhere still fails on a NaN mismatch
    stat = device_agreement.compare_arrays("froxelize_x_mean_color_float", depth, other)
    assert not stat["ok"] and stat["nan_mismatch"] == 2
    # a float difference within tolerance, NaN at the same positions: ok, not identical
    near = depth.copy()
    near[1, 1, 1] += np.float32(1e-6)
    close = device_agreement.compare_arrays("froxelize_x_mean_color_float", depth, near)
    assert close["ok"] and not close["identical"] and close["nan_mismatch"] == 0
    assert 0 < close["max_abs_diff"] < 1e-5
    # a shape mismatch or an array missing from the dump is reported, not raised
    assert device_agreement.compare_arrays("a", depth, depth[:1])["problem"].startswith("shape")
    assert device_agreement.compare_arrays("a", depth, None)["problem"] == "missing from the dump"


@pytest.mark.parametrize("mismatch", [False, True])
def test_compare_end_to_end(tmp_path, monkeypatch, mismatch):
    depth = _depth_with_nan()
    mine = {"depth_flag_depth": depth, "depth_flag_status": np.arange(6, dtype=np.uint8),
            "froxelize_a_spread_float": depth * 2}
    dumped = {k: v.copy() for k, v in mine.items()}
    if mismatch:
        dumped["depth_flag_depth"][1, 2, 3] = np.nan
    dump = tmp_path / "cuda_dump.npz"
    np.savez_compressed(dump, _machine=np.array(json.dumps({"gpu": "Test GPU"})), **dumped)
    monkeypatch.setattr(device_agreement, "results", lambda device: {k: v.copy() for k, v in mine.items()})
    monkeypatch.setattr(common, "RESULTS", tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        device_agreement.main(["--compare", str(dump)])
    data = json.loads((tmp_path / "device_agreement.json").read_text())
    rows = {r["array"]: r for r in data["arrays"]}
    if mismatch:
        assert exit_info.value.code == 1
        assert rows["depth_flag_depth"]["nan_mismatch"] == 1 and not rows["depth_flag_depth"]["ok"]
        assert "2 bit-identical" in data["summary"] and "depth_flag_depth (1 position)" in data["summary"]
    else:
        assert exit_info.value.code == 0
        assert all(r["identical"] for r in rows.values()) and data["summary"].startswith("3 arrays compared, 3 bit")
    assert "Test GPU" in (tmp_path / "device_agreement.md").read_text()
