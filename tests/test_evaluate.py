"""Evaluation protocols: original-view round trip (full and reduced fields) and leave-one-out novel views."""

import json

import numpy as np
import pytest
from render_scenes import layered_planes, lightfield_of, small_array

import froxwarp as fw
from froxwarp.evaluate import Evaluation, leave_one_out, round_trip, score_view
from froxwarp.reduction import reduce
from froxwarp.rendering import render


@pytest.fixture(scope="module")
def planes():
    cams = small_array(width=64, height=48, fx=56.0)
    return lightfield_of(cams, layered_planes())


def test_round_trip_of_a_full_field_is_exact(planes):
    field = fw.froxelize(planes, device="cpu")
    ev = round_trip(field, planes)
    assert ev.protocol == "round-trip" and len(ev.scores) == planes.num_cameras
    assert ev.mean_ssim == pytest.approx(1.0, abs=1e-9)
    assert ev.min_psnr > 100  # identical 8-bit values; 1/255 scaling in float32 differs in the last bit
    assert ev.total_holes == 0
    assert all(s.coverage == 1.0 and s.seconds > 0 for s in ev.scores)


def test_round_trip_of_reduced_fields_degrades_gracefully(planes):
    field = fw.froxelize(planes, device="cpu")
    full = round_trip(field, planes, own_rays=False)
    mean = round_trip(reduce(field, "mean-all"), planes)
    mixed = round_trip(reduce(field, "median-lambertian"), planes)
    assert mean.method == "froxwarp[mean-all]"
    assert 0.8 < mean.mean_ssim < mixed.mean_ssim + 1e-3
    assert full.mean_ssim > 0.9
    for ev in (mean, mixed):
        assert ev.total_holes == 0


def test_leave_one_out_compares_with_dibr(planes):
    out = leave_one_out(planes, cameras=[0, 5], device="cpu")
    frox, base = out["froxwarp"], out["dibr"]
    assert [s.camera for s in frox.scores] == [0, 5] == [s.camera for s in base.scores]
    for a, b in zip(frox.scores, base.scores):
        assert a.psnr >= b.psnr - 0.01
        assert a.holes <= b.holes
    text = json.dumps({k: v.to_dict() for k, v in out.items()})
    assert "leave-one-out" in text
    assert "PSNR mean" in frox.summary()


def test_leave_one_out_with_reduction_and_coarser_grid(planes):
    out = leave_one_out(planes, cameras=[6], reduce="mean-all", grid_options={"lateral_scale": 2.0},
                        baseline=False, device="cpu")
    assert set(out) == {"froxwarp"}
    assert out["froxwarp"].scores[0].psnr > 20


def test_score_view_masks_invalid_ground_truth(planes):
    field = fw.froxelize(planes, device="cpu")
    res = render(field, planes.cameras[2])
    color, depth = planes.view(2)
    depth = depth.copy()
    depth[:16] = np.nan
    bad = color.copy()
    bad[:10] = 255 - bad[:10]  # wrong where the ground truth has no valid depth (beyond the SSIM windows)
    s = score_view(res, bad, depth, camera=2)
    assert s.psnr > 100 and s.ssim == pytest.approx(1.0, abs=1e-9)
    assert s.holes == 0 and s.coverage == 1.0
    assert score_view(res, bad, None).psnr < 20


@pytest.fixture(scope="module")
def classroom():
    scenes = pytest.importorskip("froxwarp.scenes")
    return scenes.render_classroom(rows=4, cols=4, width=192, height=120).lightfield


def test_classroom_leave_one_out_froxwarp_at_least_dibr(classroom):
    out = leave_one_out(classroom, cameras=[0, 5, 12], device="cpu")
    frox, base = out["froxwarp"], out["dibr"]
    for a, b in zip(frox.scores, base.scores):
        assert a.psnr >= b.psnr - 0.01, (a, b)
    assert frox.mean_psnr > base.mean_psnr + 0.5  # corner views: the froxels hold what DIBR's views miss
    assert isinstance(frox, Evaluation)
