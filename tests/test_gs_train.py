"""benchmarks/gs_train.py on the CPU: 3DGS training (gsplat's DefaultStrategy, the pure-torch rasterizer of
benchmarks/gs_torch.py) on a tiny analytic scene — every start builds, the loss falls, the held-out PSNR rises,
densification runs — and the result table. Skips without torch and gsplat (not test extras: install them with
``pip install torch gsplat==1.5.3``; the benchmark's docstring says how)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("gsplat")

from benchmarks import gs_train  # noqa: E402
from benchmarks.gs_torch import rasterize, ssim  # noqa: E402

SCENE = "plane-2x2x32x24"  # 2×2 cameras of 32×24 px, camera 0 held out (nearest the centre)


@pytest.fixture(scope="module")
def scene():
    return gs_train.load_scene(SCENE)


@pytest.mark.parametrize("start", gs_train.START_KINDS)
def test_each_start_builds(scene, start):
    params, info = gs_train.build_start(start, scene, init_points=300, sfm_points=200,
                                        rng=np.random.default_rng(0), device="cpu")
    n = info["gaussians"]
    assert n == (300 if start == "random" else 200 if start == "sfm" else info["froxels"]) > 0
    shapes = {k: tuple(v.shape) for k, v in params.items()}
    assert shapes == {"means": (n, 3), "scales": (n, 3), "quats": (n, 4), "opacities": (n,), "sh0": (n, 1, 3),
                      "shN": (n, 15, 3)}
    assert all(torch.isfinite(v).all() for v in params.values())
    lo, hi = gs_train.scene_bounds(scene.lightfield, scene.train, np.random.default_rng(1))
    if start == "random":
        assert ((params["means"].numpy() >= lo - 1e-5) & (params["means"].numpy() <= hi + 1e-5)).all()
    if start == "froxels-deg1":
        assert info["start_degree"] == 1 and params["shN"][:, 3:].abs().max() == 0
    # every start renders an image the size of the views, in [0, 1] where it is covered
    views, ks = gs_train.camera_tensors(scene.lightfield.cameras, [0], "cpu")
    img, alpha, _ = rasterize(params["means"], params["quats"], torch.exp(params["scales"]),
                              torch.sigmoid(params["opacities"]), torch.cat([params["sh0"], params["shN"]], 1),
                              views, ks, 32, 24, sh_degree=info["start_degree"])
    assert img.shape == (1, 24, 32, 3) and alpha.shape == (1, 24, 32, 1) and torch.isfinite(img).all()


def test_training_lowers_the_loss_and_raises_held_out_psnr(scene):
    run = gs_train.train(scene, "sfm", device="cpu", seconds=60, max_steps=30, sfm_points=300, eval_steps=(10, 20),
                         render_repeats=1)
    assert run["steps"] == 30
    loss = run["loss_history"]
    assert np.mean(loss[-5:]) < 0.8 * np.mean(loss[:5])
    first, last = run["curve"][0], run["final"]
    assert first["step"] == 0 and last["step"] == 30
    assert last["display_psnr"] > first["display_psnr"] + 1.0
    assert {10, 20, 30} <= {r["step"] for r in run["curve"]}


def test_densify_and_prune_run_on_the_cpu(scene):
    """gsplat's DefaultStrategy reads the 2D-mean gradients of the torch rasterizer: with refinement from step 5,
    Gaussians are split / duplicated and low-opacity ones pruned."""
    run = gs_train.train(scene, "random", device="cpu", seconds=60, max_steps=25, init_points=200, render_repeats=1,
                         strategy_options={"refine_start_iter": 5, "refine_every": 10, "grow_grad2d": 1e-6,
                                           "reset_every": 20})
    counts = [r["gaussians"] for r in run["curve"]]
    assert counts[0] == 200 and counts[-1] != 200


def test_rasterizer_composites_front_to_back():
    """Two Gaussians on the optical axis: the near one's colour, weighted by its alpha, over the far one."""
    means = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, 4.0]])
    quats = torch.tensor([[1.0, 0, 0, 0]] * 2)
    scales = torch.full((2, 3), 0.5)
    opac = torch.tensor([0.6, 0.9])
    colors = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    views = torch.eye(4)[None]
    ks = torch.tensor([[[10.0, 0, 8.0], [0, 10.0, 8.0], [0, 0, 1]]])
    img, alpha, info = rasterize(means, quats, scales, opac, colors, views, ks, 16, 16)
    centre = img[0, 8, 8]  # pixel centre (8.5, 8.5): half a pixel from the means, σ ≫ 1 px
    conic = info["conics"][0]
    d = 0.5
    sig = 0.5 * (conic[:, 0] * d * d + conic[:, 2] * d * d) + conic[:, 1] * d * d
    al = opac * torch.exp(-sig)
    np.testing.assert_allclose(centre.numpy(), [al[0], (1 - al[0]) * al[1], 0.0], rtol=1e-5)
    np.testing.assert_allclose(float(alpha[0, 8, 8, 0]), float(al[0] + (1 - al[0]) * al[1]), rtol=1e-5)


def test_ssim_is_one_for_equal_images_and_the_table_names_the_times(scene):
    x = torch.rand(1, 3, 24, 32)
    assert abs(float(ssim(x, x)) - 1.0) < 1e-6 and float(ssim(x, torch.rand(1, 3, 24, 32))) < 0.5
    curve = [{"seconds": 0.0, "display_psnr": 10.0}, {"seconds": 1.5, "display_psnr": 20.0},
             {"seconds": 12.0, "display_psnr": 30.0}]
    assert gs_train.at_time(curve, 1) == 20.0 and gs_train.at_time(curve, 60) is None
    assert gs_train.at_time(curve, 60, finished=True) == 30.0  # max_steps done before 60 s
    assert gs_train.time_to_reach(curve, 25.0) == 12.0 and gs_train.time_to_reach(curve, 31.0) is None


def test_results_of_gpu_calls_merge(scene, tmp_path, monkeypatch):
    """Each GPU call starts from this checkout's results file: --merge unites the runs of the fetched files."""
    import json

    from benchmarks import common

    monkeypatch.setattr(common, "RESULTS", tmp_path)
    ref = gs_train.froxwarp_reference(scene, "cpu", render_repeats=1)
    files = []
    for start in ("sfm", "froxels-class"):
        run = gs_train.train(scene, start, device="cpu", seconds=60, max_steps=3, sfm_points=100, render_repeats=1)
        for p in gs_train.record(run, ref, "cpu"):
            if p.suffix == ".json":
                files.append(tmp_path / f"{start}.json")
                files[-1].write_text(p.read_text())
                p.unlink()
    gs_train.merge([str(f) for f in files], "cpu")
    merged = json.loads((tmp_path / "gs_train_cpu.json").read_text())
    assert sorted(merged["runs"]) == [f"{SCENE}/froxels-class", f"{SCENE}/sfm"]
    text = (tmp_path / "gs_train_cpu.md").read_text()
    assert "| sfm |" in text and "| froxels-class |" in text and "froxwarp leave-one-out" in text
