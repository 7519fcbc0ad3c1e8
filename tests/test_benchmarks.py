"""Smoke tests of the benchmark suites (issue 7) at tiny sizes on the CPU.

The full-size runs are ``python -m benchmarks.run --device cuda --suite all`` on a GPU machine; here
every suite runs end to end through the entry point on tiny classroom light fields, plus unit checks
of the pieces the numbers rest on: the device SSIM/PSNR against ``froxwarp.metrics``, the NeRF network
(parameter count of the original architecture, 256 queries per ray), the Gaussians built for gsplat,
the Pareto front and the exponent fit. The NeRF parts are skipped when PyTorch is not installed.
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import warp as wp

import froxwarp as fw
from benchmarks.common import slanted_plane_lightfield

wp.config.log_level = 30

HAS_TORCH = importlib.util.find_spec("torch") is not None
needs_torch = pytest.mark.skipif(not HAS_TORCH, reason="PyTorch is not installed")


@pytest.fixture(scope="module")
def small_lf():
    return slanted_plane_lightfield(2, 2, 40, 24)


def test_device_ssim_psnr_match_froxwarp_metrics(small_lf):
    from benchmarks.harness import DeviceQuality
    from froxwarp import metrics

    dev = wp.get_device("cpu")
    q = DeviceQuality(small_lf, dev)
    rng = np.random.default_rng(1)
    ref = small_lf.color_float(0, 1)
    for noise in (0.0, 0.02, 0.3):
        img = (ref + noise * rng.standard_normal(ref.shape)).astype(np.float32)  # values outside 0..1 are clipped
        got = q.score(wp.array(img, dtype=wp.vec3, device=dev), 1, check=True)
        want_ssim = metrics.ssim(ref, np.clip(img, 0, 1))
        want_psnr = metrics.psnr(ref, np.clip(img, 0, 1))
        assert got["ssim"] == pytest.approx(want_ssim, abs=1e-12)
        assert got["psnr"] == pytest.approx(want_psnr, rel=1e-12) if np.isfinite(want_psnr) else got["psnr"] == np.inf
    assert q.checked == 3 and q.max_abs_diff_vs_reference < 1e-12
    # masked reference pixels (invalid depth) are left out, as froxwarp.metrics does with a mask
    lf = slanted_plane_lightfield(2, 2, 40, 24)
    lf.depth[0, 2, :5, :7] = np.nan
    qm = DeviceQuality(lf, dev)
    img = np.clip(lf.color_float(0, 2) + 0.05 * rng.standard_normal((24, 40, 3)), 0, 1).astype(np.float32)
    got = qm.score(wp.array(img, dtype=wp.vec3, device=dev), 2)
    mask = metrics.valid_depth_mask(lf.depth[0, 2])
    assert got["ssim"] == pytest.approx(metrics.ssim(lf.color_float(0, 2), img, mask=mask), abs=1e-12)
    assert got["psnr"] == pytest.approx(metrics.psnr(lf.color_float(0, 2), img, mask=mask), rel=1e-12)


def test_pareto_front_and_exponent():
    from benchmarks.harness import fit_exponent
    from benchmarks.tradeoff import pareto_front

    pts = [(1.0, 0.5), (2.0, 0.9), (3.0, 0.8), (4.0, 0.95), (0.5, 0.4), (2.0, 0.7)]
    assert pareto_front(pts) == [4, 0, 1, 3]
    x = [1e6, 4e6, 16e6]
    assert fit_exponent(x, [2 * v**1.5 for v in x]) == pytest.approx(1.5)
    assert fit_exponent([1.0], [1.0]) is None


def test_tradeoff_highlights_pick_faster_and_more_accurate():
    from benchmarks.tradeoff import highlights

    rows = [{"name": "native", "render_s": 1.0, "ssim_mean": 0.95, "rays_kept": 10},
            {"name": "fast", "render_s": 0.5, "ssim_mean": 0.90, "rays_kept": 5},
            {"name": "accurate", "render_s": 2.0, "ssim_mean": 0.99, "rays_kept": 20},
            {"name": "broken", "error": "x"}]
    hl = highlights(rows)
    assert hl["faster_than_native_best_ssim"] == "fast"
    assert hl["more_accurate_than_native_fastest"] == "accurate"
    assert hl["fewest_rays_at_least_native_ssim"] is None  # nothing keeps fewer rays at native SSIM


def test_gaussians_from_field_one_per_froxel(small_lf):
    from benchmarks.gsplat_timing import gaussians_from_field, projection_check

    field = fw.froxelize(small_lf, device="cpu")
    g = gaussians_from_field(field)
    n = field.num_froxels
    assert g["means"].shape == (n, 3) and g["quats"].shape == (n, 4) and g["scales"].shape == (n, 3)
    assert g["opacities"].shape == (n,) and g["colors"].shape == (n, 3)
    for v in g.values():
        assert np.all(np.isfinite(v))
    assert np.all(g["scales"] > 0) and np.all(g["opacities"] == 1)
    # froxels of a capture camera's own rays project back into its image
    pc = projection_check(g, small_lf.cameras[0])
    assert pc["in_front"] == 1.0 and pc["inside_image"] > 0.8 and pc["pixels_with_a_centre"] > 0.6


@needs_torch
def test_nerf_network_is_the_original_architecture():
    import torch

    from benchmarks import nerf_timing as nt

    coarse, fine = nt.build_nerf("cpu")
    assert sum(p.numel() for p in coarse.parameters()) == 595_844  # the reference NeRF MLP's parameter count
    assert nt.QUERIES_PER_RAY == 256
    assert coarse.pts_linears[5].in_features == 256 + 63  # skip: γ(x) concatenated after layer 5
    assert coarse.views_linear.in_features == 256 + 27 and coarse.views_linear.out_features == 128
    assert nt.positional_encoding(torch.zeros(2, 3), 10).shape == (2, 63)
    calls = []
    for net in (coarse, fine):
        net.register_forward_hook(lambda m, i, o: calls.append(i[0].shape[0]))
    rays_o = torch.zeros(5, 3)
    rays_d = torch.nn.functional.normalize(torch.randn(5, 3), dim=-1) + torch.tensor([0.0, 0.0, 2.0])
    with torch.no_grad():
        rgb, depth, acc = nt.render_rays(coarse, fine, rays_o, rays_d, 0.5, 6.0, generator=torch.Generator().manual_seed(0))
    assert calls == [5 * 64, 5 * 192]  # 64 coarse + 192 fine queries per ray
    assert rgb.shape == (5, 3) and torch.isfinite(rgb).all() and torch.isfinite(depth).all()
    assert torch.all((acc >= 0) & (acc <= 1 + 1e-5))


@needs_torch
def test_nerf_sample_pdf_stays_in_bins():
    import torch

    from benchmarks.nerf_timing import _sample_pdf

    bins = torch.linspace(1.0, 3.0, 9).expand(4, 9)
    w = torch.rand(4, 8)
    s = _sample_pdf(bins, w, 50, torch.Generator().manual_seed(0), deterministic=False)
    assert s.shape == (4, 50) and torch.all(s >= 1.0) and torch.all(s <= 3.0)


def test_entry_point_quick_all_suites(tmp_path):
    from benchmarks import run

    suites = "tradeoff,scaling,paper,gsplat" + (",nerf" if HAS_TORCH else "")
    rc = run.main(["--device", "cpu", "--suite", suites, "--quick", "--out", str(tmp_path)])
    status = json.loads((tmp_path / "run_cpu.json").read_text())["suites"]
    failed = {k: v for k, v in status.items() if not v["ok"]}
    if (tmp_path / "scaling_cpu.json").exists():
        failed["scaling sizes"] = [r for r in json.loads((tmp_path / "scaling_cpu.json").read_text())["results"]
                                   if "error" in r]
    assert rc == 0, failed
    for name in ("tradeoff_cpu", "scaling_cpu", "paper_cpu", "gsplat_cpu") + (("nerf_cpu",) if HAS_TORCH else ()):
        data = json.loads((tmp_path / f"{name}.json").read_text())
        assert data["machine"]["warp"] == wp.__version__ and data["machine"]["device"] == "cpu"
        assert (tmp_path / f"{name}.md").read_text().startswith("# ")
    for ext in ("png", "svg"):
        assert (tmp_path / f"tradeoff_cpu.{ext}").stat().st_size > 0
        assert (tmp_path / f"scaling_cpu.{ext}").stat().st_size > 0
    trade = json.loads((tmp_path / "tradeoff_cpu.json").read_text())
    ok = [r for r in trade["results"] if "error" not in r]
    assert len(ok) == len(trade["results"]) >= 5
    native = next(r for r in ok if r["name"] == "native")
    assert 0 < native["kept_percent"] < 100 and 0 < native["ssim_mean"] <= 1 and "loo_ssim_mean" in native
    full = next(r for r in ok if r["name"] == "full field")
    assert full["ssim_mean"] == pytest.approx(1.0, abs=1e-6)  # a full field's round trip is exact
    scaling = json.loads((tmp_path / "scaling_cpu.json").read_text())
    assert scaling["vs_rays"]["exponents"]["froxelize"] is not None
    assert scaling["vs_resolution"]["exponents"]["full"] is not None
    gs = json.loads((tmp_path / "gsplat_cpu.json").read_text())
    assert gs["gaussians"] == gs["froxwarp"]["full"]["froxels"] and "skipped" in gs
    if HAS_TORCH:
        nerf = json.loads((tmp_path / "nerf_cpu.json").read_text())
        assert nerf["nerf"][0]["queries"] == nerf["nerf"][0]["rays"] * 256
        assert nerf["ratio_nerf_over_froxwarp"]["fp32"]["median-lambertian"] > 1
    summary = (tmp_path / "SUMMARY.md").read_text()
    assert "tradeoff_cpu.md" in summary and "scaling_cpu.md" in summary


def test_transform_bench_runs_and_merges_per_size_files(tmp_path, monkeypatch):
    """Two one-size CPU runs merge into one file (rows by ray count, exponent over both); a file from
    another machine is refused with both machines named."""
    from benchmarks import common, transform_bench

    monkeypatch.setattr(common, "RESULTS", tmp_path)
    for size, first_use in (("2x2x40x24", "both"), ("2x2x80x48", "none")):
        assert transform_bench.main(["--device", "cpu", "--sizes", size, "--repeats", "1", "--name", size,
                                     "--first-use", first_use]) == 0
    # issue 25: first use apart (cold and warm kernel cache, fresh processes), classify + reduce, floor, upload
    small = json.loads((tmp_path / "2x2x40x24.json").read_text())
    cold, warm = small["first_use"]
    assert (cold["cache_state"], warm["cache_state"]) == ("cold", "warm") and cold["cache"] == warm["cache"]
    assert cold["froxelize_first_s"] > warm["froxelize_first_s"]  # the cold one compiles the transform's kernels
    assert cold["froxelize_first_s"] > cold["froxelize_second_s"]
    row = small["results"][0]
    for method in ("paper", "aware"):
        c = row["classify_reduce_ms"][method]
        assert c["classify_reduce_ms"] > 0 and 0 < c["kept_rays"] <= row["rays"]
    assert row["copy_bandwidth"]["GBps_read_write"] > 0
    assert row["memory_floor_ms"]["field"] == pytest.approx(
        row["field_bytes"] / row["copy_bandwidth"]["GBps_read_write"] / 1e6)
    assert row["upload"]["skipped"] == transform_bench.CPU_UPLOAD
    md = (tmp_path / "2x2x40x24.md").read_text()
    assert "n/a (CPU: zero-copy)" in md and "## First use apart from the steady state" in md
    assert "| 2x2x40x24 | cold |" in md and "## Classify + reduce" in md and small["machine"]["commit"] in md
    assert "Command: `python -m benchmarks.transform_bench --device cpu --sizes 2x2x40x24" in md
    assert json.loads((tmp_path / "2x2x80x48.json").read_text())["first_use"] == [] and small["pending"] == []
    assert transform_bench.main(["--merge", str(tmp_path / "2x2x80x48.json"), str(tmp_path / "2x2x40x24.json"),
                                 "--name", "merged"]) == 0
    merged = json.loads((tmp_path / "merged.json").read_text())
    assert [r["size"] for r in merged["results"]] == ["2x2x40x24", "2x2x80x48"]
    assert merged["exponent"] is not None
    assert "| 2x2x80x48 |" in (tmp_path / "merged.md").read_text()
    other = json.loads((tmp_path / "2x2x40x24.json").read_text())
    other["machine"]["cpu"] = "Some Other CPU"
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="Some Other CPU"):
        transform_bench.main(["--merge", str(tmp_path / "merged.json"), str(tmp_path / "other.json")])


def _cuda_row(size: str, froxelize_ms: float) -> dict:
    """A transform_bench result row as a CUDA run writes it (made up), for the markdown of the CUDA-only rows."""
    rays = 36_864_000
    return {
        "size": size, "rays": rays, "froxels": 2_680_983, "rays_per_froxel": 13.75, "field_bytes": 872_000_000,
        "bytes_per_ray": 23.65, "upload_s": 0.23, "total_s_median": froxelize_ms / 1e3, "total_s_min": 0.0059,
        "rays_per_s": rays / (froxelize_ms / 1e3), "stages_s": {"insert": 0.0017}, "peak_device_bytes": 2 << 30,
        "classify_reduce_ms": {"mode": "median-lambertian",
                               "paper": {"classify_ms": 5.0, "reduce_ms": 3.6, "classify_reduce_ms": 8.6,
                                         "classify_reduce_min_ms": 8.5, "kept_rays": 5_000_000},
                               "aware": {"classify_ms": 20.0, "reduce_ms": 4.0, "classify_reduce_ms": 1.5,
                                         "classify_reduce_min_ms": 1.4, "kept_rays": 4_000_000}},
        "copy_bandwidth": {"bytes": 1 << 30, "copy_ms": 0.73, "GBps_read_write": 2950.0, "how": "wp.copy"},
        "memory_floor_ms": {"field": 872_000_000 / 2.95e12 * 1e3, "field_and_input": 1.13e9 / 2.95e12 * 1e3},
        "torch_anchor": {"ms": 17.1, "min_ms": 17.0, "rays": rays, "froxels": 2_680_983, "matches_field": True},
        "upload": {"bytes": 258_048_000, "frames": 1, "pinned_alloc_ms": 80.0, "staging_into_pinned_ms": 60.0,
                   "fw.upload (pageable, allocates)": {"ms": 231.0, "GBps": 1.1},
                   "pageable wp.copy": {"ms": 49.5, "GBps": 5.2}, "pinned wp.copy": {"ms": 5.64, "GBps": 45.8},
                   "pinned_field_identical": True,
                   "overlap_ms": {"pinned upload alone": 5.6, "froxelize alone": 6.1, "both, wp.Stream": 9.0,
                                  "both, non-blocking": 6.3, "sum alone": 11.7,
                                  "hidden": {"wp.Stream": 0.48, "non-blocking": 0.96}}},
    }


def test_transform_bench_cuda_rows_markdown(capsys):
    """The CUDA-only rows (upload pageable / pinned / overlapped, goals met or not, torch anchor) render from a
    CUDA result row, on the console too; a goal is shown as a GPU goal on the CPU."""
    from benchmarks import transform_bench as tb

    info = {"device": "cuda:0", "gpu": "NVIDIA H100 80GB HBM3", "cpu": "Xeon", "warp": "1.20.1", "commit": "abc1234",
            "cpu_count": 16}
    rows = [_cuda_row("4x4x1920x1200", 6.0)]
    first = [{"size": "4x4x1920x1200", "cache_state": "cold", "import_init_s": 1.0, "froxelize_first_s": 9.0,
              "froxelize_second_s": 0.006, "classify_reduce_paper_first_s": 4.0,
              "classify_reduce_paper_second_s": 0.009, "classify_reduce_aware_first_s": 12.0,
              "classify_reduce_aware_second_s": 0.03}]
    md = tb._markdown(info, "slanted-plane", 10, rows, None, first)
    assert "Commit abc1234" in md
    assert "| 4x4x1920x1200 | 6.00 | ≤ 2 ms: 3.0× over | 0.296 (0.383) | 20.3 | 17.10 | 0.35 |" in md
    assert "| 8.60 | ≤ 2 ms: 4.3× over | 5.00 | 3.60 | 1.50 | ≤ 2 ms: met |" in md
    assert ("| 4x4x1920x1200 | 258 | 231.00 | 1.1 | 49.50 | 5.2 | 5.64 | 45.8 | 6.10 | 5.60 | 9.00 | 0.48 | 6.30 "
            "| 0.96 | yes |" in md)
    assert "| 4x4x1920x1200 | cold | 1.00 | 9.000 | 0.006 | 4.000 | 0.009 | 12.000 | 0.030 | 6.00 |" in md
    tb._print_issue25(rows[0], "cuda:0")
    out = capsys.readouterr().out
    assert "pinned wp.copy" in out and "torch anchor 17.10 ms" in out
    assert "6.30 ms on a non-blocking copy stream (hidden 0.96)" in out and "a wp.Stream copy stream (hidden 0.48)" in out
    # an extra that failed on the device is a "failed" cell; the transform's own figures stay
    broken = _cuda_row("8x8x1920x1200", 27.0)
    broken["classify_reduce_ms"] = {"error": "RuntimeError: boom"}
    broken["torch_anchor"] = {"error": "RuntimeError: no memory"}
    broken["upload"] = {"error": "RuntimeError: no pinned memory"}
    md = tb._markdown(info, "slanted-plane", 10, rows + [broken], None, first)
    assert "| 8x8x1920x1200 | 27.00 | ≤ 8 ms: 3.4× over |" in md and "failed: RuntimeError: no memory" in md
    assert "| 8x8x1920x1200 | failed: RuntimeError: boom |" in md and "failed: RuntimeError: no pinned memory" in md
    tb._print_issue25(broken, "cuda:0")
    assert "classify + reduce failed" in capsys.readouterr().out
    assert tb._goal("8x8x1920x1200", 7.9, "cuda:0") == "≤ 8 ms: met"
    assert tb._goal("8x8x1920x1200", 7.9, "cpu") == "≤ 8 ms (GPU)" and tb._goal("2x2x4x4", 1.0, "cuda:0") == "—"


def test_transform_bench_ray_keys_bin_to_the_field():
    """The torch anchor's input: each ray's froxel key in capture order (−1 where depth is invalid); binning it
    gives the field's froxels and counts (numpy here, torch on the GPU)."""
    from benchmarks.transform_bench import ray_keys

    lf = slanted_plane_lightfield(2, 2, 40, 24)
    lf.depth[0, 1, 3:5, 2:9] = np.nan
    field = fw.froxelize(lf, device="cpu")
    keys = ray_keys(field, lf).numpy()
    valid = keys >= 0
    assert valid.sum() == field.num_rays == lf.num_rays - 14 and not valid.reshape(4, 24, 40)[1, 3:5, 2:9].any()
    unique, counts = np.unique(keys[valid], return_counts=True)
    assert np.array_equal(unique.astype(np.uint64), field.numpy("keys"))
    assert np.array_equal(counts, field.numpy("counts"))


def test_video_suite_quick(tmp_path):
    from benchmarks import run

    assert run.main(["--device", "cpu", "--suite", "video", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "video_cpu.json").read_text())
    stages = {"read", "stage", "upload", "wait", "transform", "classify", "temporal", "reduce", "latency"}
    assert set(data["seconds_per_frame"]) == set(data["first_window_seconds"]) == stages
    assert data["steady_frames"] == 2  # 4 frames in windows of 2: the first window is not a sample
    assert data["rays_5d"] < data["rays_4d"] < data["rays"] and 0.5 < data["ssim"]["min"] <= 1
    assert [m["frames"] for m in data["memory"]] == [2] and data["memory"][0]["pipeline_rss_mib"] >= 0
    assert data["machine"]["commit"] and (tmp_path / "video_cpu.md").read_text().startswith("# Light-field video")


def test_subframing_suite_quick(tmp_path):
    from benchmarks import run

    assert run.main(["--device", "cpu", "--suite", "subframing", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "subframing_cpu.json").read_text())
    rows = {r["pattern"]: r for r in data["results"]}
    assert rows["sync"]["slices_per_frame"] == 1 and rows["columns"]["slices_per_frame"] == 4
    assert rows["columns"]["rays_per_froxel"] < rows["sync"]["rays_per_froxel"]
    for name in ("trade", "fig. 10 comparison", "fig. 9 timelines"):
        assert (tmp_path / data["figures"][name]).stat().st_size > 0, name


def test_sgbm_baseline_depth_from_disparity():
    """The OpenCV baseline's disparity → depth conversion: unshifted sensors and HCI's shifted ones (the
    focus plane at zero disparity, signed disparities) both come out unbiased on an exact light field."""
    pytest.importorskip("cv2")
    from benchmarks.common import hci_like_lightfield
    from benchmarks.depth_estimation import sgbm_depth
    from froxwarp.depth_metrics import adjacent_disparity_error
    from froxwarp.evaluate import central_camera

    for lf in (slanted_plane_lightfield(3, 3, 160, 120), hci_like_lightfield(3, 4, 128, background_fraction=0.2)):
        depth, info = sgbm_depth(lf)
        c = central_camera(lf.cameras)
        assert info["pair"] == [c, c + 1] and depth.shape == lf.depth.shape[2:]
        truth = lf.depth[0, c]
        e = adjacent_disparity_error(depth, truth, focal_px=float(lf.cameras.fx[c]),
                                     pitch_m=float(lf.cameras.spacing[0]))
        surface = np.isfinite(e) & (truth < 1e10)
        assert surface.mean() > 0.6
        assert abs(float(np.median(e[surface]))) < 0.1 and float(np.median(np.abs(e[surface]))) < 0.3


def test_depth_estimation_benchmark_quick(tmp_path):
    """The issue-24 depth benchmark end to end on a tiny classroom (every table), results named by machine."""
    from benchmarks import depth_estimation

    assert depth_estimation.main(["--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "depth_estimation_cpu.json").read_text())
    assert data["machine"]["device"] == "cpu" and data["machine"]["commit"]
    (scene,) = data["scenes"]
    assert scene["scene"] == "classroom" and set(scene["methods"]) == {"full", "plain", "sgbm"}
    centre = scene["methods"]["full"]["scores"]["centre"]
    assert {"all", "edges", "non_edges", "specular"} <= set(centre)
    for key in ("badpix_0.07", "badpix_0.03", "badpix_0.01", "mse_x100"):
        assert 0 <= centre["all"][key] < float("inf")
    assert centre["all"]["badpix_0.01"] >= centre["all"]["badpix_0.03"] >= centre["all"]["badpix_0.07"]
    assert "views_mean" in scene["methods"]["full"]["scores"] and "views_mean" not in scene["methods"]["sgbm"]["scores"]
    variants = [a["variant"] for a in scene["ablation"]]
    assert variants == [name for name, _ in depth_estimation.ABLATION] + ["plain"]
    down = scene["downstream"]["by_depth"]
    assert down["true"]["invalid_rays"] == 0 and set(down) == {"true", "full", "plain"}
    assert all("loo" in v and v["loo"]["psnr"] > 10 for v in down.values())
    assert 0 <= down["full"]["agreement_paper"]["same_class"] <= 1
    (speed,) = data["speed"]
    assert speed["size"] == "3x3x64x48" and speed["median_wall_s"] > 0
    md = (tmp_path / "depth_estimation_cpu.md").read_text()
    assert md.startswith("# Depth from the light field's colour") and "## Ablation" in md and "## Speed" in md
