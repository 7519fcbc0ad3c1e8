"""Estimated depth, as real captures have it (issue 12): how froxels degrade with depth noise, and what holds up.

Depth from stereo or a NeRF is noisy and view-inconsistent. On the classroom scene (exact pyrender
depth) this benchmark adds, in **slices** of the native raster (one pixel of disparity across the
baseline B, i.e. in inverse depth, ``δ = f_ref · B / z``):

* ``gauss σ``: independent Gaussian noise per ray;
* ``smooth σ``: a smooth per-view offset field (3 random sinusoids of 0.5–2 cycles per image, std σ),
  different in every view — the low-frequency, view-inconsistent error of stereo / NeRF depth;
* ``spikes p``: a fraction p of the rays off by ±(5–50) slices (a disparity ≤ 0 becomes background);
* ``gauss 1 + spikes 1 %``.

Noise touches finite depths only (the background stays at inf). For every condition and remedy it
measures: froxels; the fristogram (share of froxels seen by all 16 cameras, mean cameras per froxel);
the classes (``paper`` and ``aware``) and their per-ray balanced accuracy against the exact-depth
classification (each ray's froxel class, view-dependent = outlier or non-lambertian); rays kept by
``median-lambertian``; rays off their exact slice; and leave-one-out quality (cameras 0, 5, 10: the
remedy and the transform see only the other 15 views; PSNR / SSIM against the true image).

Remedies (:mod:`froxwarp.depth_consistency`): ``flag`` (contradicted rays → invalid), ``flag+occ``
(also occluded-only rays), ``rebin`` (contradicted rays → verified cross-view consensus), ``denoise``
(rebin + every consistent ray → cross-view median), ``coarse`` (depth raster ``s_dep`` from the noise
estimated without ground truth, :func:`suggest_depth_scale`), ``denoise+coarse``.

    python -m benchmarks.depth_noise            # CPU, 320×200, writes results/depth_noise_cpu.{json,md,png}
"""

from __future__ import annotations

import argparse
import subprocess
import time
from pathlib import Path

import numpy as np
import warp as wp

import froxwarp as fw
from benchmarks.common import RESULTS, machine, write_result
from froxwarp import depth_consistency as dc
from froxwarp.analysis import fristogram
from froxwarp.classification import FroxelClass, classify
from froxwarp.evaluate import score_view
from froxwarp.reduction import reduce
from froxwarp.rendering import render

wp.config.log_level = 30

CONDITIONS = (
    [("exact", "none", 0.0)]
    + [(f"gauss {s:g}", "gauss", s) for s in (0.25, 0.5, 1.0, 2.0, 4.0)]
    + [(f"smooth {s:g}", "smooth", s) for s in (1.0, 2.0, 4.0)]
    + [(f"spikes {100 * p:g} %", "spikes", p) for p in (0.001, 0.01, 0.05)]
    + [("gauss 1 + spikes 1 %", "combo", 1.0)]
)
REMEDIES = ("none", "flag", "flag+occ", "rebin", "denoise", "coarse", "denoise+coarse")
LOO_CAMERAS = (0, 5, 10)


# -- noise models (slices) -----------------------------------------------------------------------------

def smooth_field(rng, h: int, w: int, sigma: float) -> np.ndarray:
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    f = np.zeros((h, w))
    for _ in range(3):
        fu, fv = rng.uniform(0.5, 2.0, 2) * rng.choice([-1, 1], 2)
        f += rng.normal() * np.sin(2 * np.pi * (fu * u / w + fv * v / h) + rng.uniform(0, 2 * np.pi))
    f -= f.mean()
    return f * (sigma / max(f.std(), 1e-12))


def add_noise(lf: fw.LightField, kind: str, level: float, spw: float, seed: int) -> fw.LightField:
    """``lf`` with depth noise of ``kind`` at ``level`` (σ in slices, or the spike fraction)."""
    rng = np.random.default_rng(seed)
    z = lf.depth.astype(np.float64)
    finite = np.isfinite(z) & (z > 0)
    d = np.where(finite, spw / np.where(finite, z, 1.0), 0.0)
    if kind in ("gauss", "combo"):
        d += rng.normal(0.0, level, z.shape)
    if kind == "smooth":
        for t in range(z.shape[0]):
            for c in range(z.shape[1]):
                d[t, c] += smooth_field(rng, z.shape[2], z.shape[3], level)
    if kind in ("spikes", "combo"):
        p = level if kind == "spikes" else 0.01
        spike = rng.random(z.shape) < p
        n = int(spike.sum())
        d[spike] += rng.choice([-1.0, 1.0], n) * rng.uniform(5.0, 50.0, n)
    out = np.where(d > 0, spw / np.maximum(d, 1e-12), np.inf)
    out = np.where(finite, out, z).astype(np.float32)
    return lf.replace(depth=out)


# -- metrics -------------------------------------------------------------------------------------------

def ray_class_image(field: fw.FroxelField, classes: np.ndarray) -> np.ndarray:
    """Class of every ray's froxel as an image (N, H, W) int8, −1 where the ray is not in the field."""
    cams = field.cameras
    img = np.full((cams.num_cameras, cams.height, cams.width), -1, np.int8)
    per_ray = classes[field.ray_froxel()]
    cam, pix = field.numpy("ray_camera"), field.numpy("ray_pixel")
    img[cam, pix[:, 1], pix[:, 0]] = per_ray
    return img


def balanced_accuracy(truth: np.ndarray, pred: np.ndarray) -> dict:
    scored = (truth > 0) & (pred > 0)  # both determined and present
    pos_t, pos_p = truth >= int(FroxelClass.OUTLIER), pred >= int(FroxelClass.OUTLIER)
    tp = np.count_nonzero(scored & pos_t & pos_p)
    fn = np.count_nonzero(scored & pos_t & ~pos_p)
    tn = np.count_nonzero(scored & ~pos_t & ~pos_p)
    fp = np.count_nonzero(scored & ~pos_t & pos_p)
    tpr, tnr = tp / max(1, tp + fn), tn / max(1, tn + fp)
    return {"balanced_accuracy": 0.5 * (tpr + tnr), "tpr": tpr, "tnr": tnr,
            "same_class": float(np.count_nonzero(scored & (truth == pred)) / max(1, np.count_nonzero(scored))),
            "scored_rays": int(np.count_nonzero(scored))}


def off_slice(noisy: np.ndarray, exact: np.ndarray, spw: float, scale: float) -> dict:
    ok = (noisy > 0) & (exact > 0)  # NaN compares False
    with np.errstate(divide="ignore"):
        dn, de = spw / noisy[ok].astype(np.float64), spw / exact[ok].astype(np.float64)
    finite = np.isfinite(noisy[ok]) & np.isfinite(exact[ok])
    err = np.abs(dn - de)[finite]
    return {"rms_slices": float(np.sqrt((err**2).mean())) if err.size else 0.0,
            "off_slice": float(np.mean(np.floor(dn / scale) != np.floor(de / scale))),
            "valid_rays": int(ok.sum())}


def apply_remedy(lf: fw.LightField, remedy: str, device) -> tuple[fw.LightField, float, dict]:
    """(repaired light field, depth scale, info) of one remedy."""
    info: dict = {}
    t0 = time.perf_counter()
    scale = 1.0
    out = lf
    if remedy in ("flag", "flag+occ", "rebin", "denoise", "denoise+coarse"):
        mode = {"flag+occ": "flag", "denoise+coarse": "denoise"}.get(remedy, remedy)
        r = dc.check_depth(lf, mode=mode, flag_occluded=remedy == "flag+occ", device=device)
        out = r.lightfield
        info.update(r.to_dict())
    if remedy in ("coarse", "denoise+coarse"):
        sigma = info.get("sigma_slices")
        if sigma is None:
            sigma = dc.estimate_depth_noise(lf, device=device)
        # after denoising, the remaining noise is about half (measured: σ 1 → 0.55, 2 → 1.13)
        scale = dc.suggest_depth_scale(sigma * (0.5 if remedy == "denoise+coarse" else 1.0))
        info["sigma_slices"], info["depth_scale"] = sigma, scale
    info["remedy_seconds"] = time.perf_counter() - t0
    return out, scale, info


def evaluate(lf_noisy: fw.LightField, exact: fw.LightField, remedy: str, truth: dict, spw: float, device) -> dict:
    fixed, scale, info = apply_remedy(lf_noisy, remedy, device)
    grid = fw.FroxelGrid.from_cameras(exact.cameras, depth_scale=scale)
    t0 = time.perf_counter()
    field = fw.froxelize(fixed, grid, device=device)
    t_frox = time.perf_counter() - t0
    fr = fristogram(field)
    row = {"remedy": remedy, "depth_scale": scale, "froxels": field.num_froxels, "rays": field.num_rays,
           "invalid_rays": field.num_invalid_rays, "seen_by_all": fr.fraction_seen_by_all(), "mean_cameras": fr.mean,
           "froxelize_s": t_frox, **{k: v for k, v in info.items() if k not in ("counts",)},
           "status_counts": info.get("counts")}
    row.update(off_slice(fixed.depth, exact.depth, spw, scale))
    for method in ("paper", "aware"):
        c = classify(field, method=method, assign=False)
        cls = c.numpy()
        row[f"classes_{method}"] = dict(c.counts)
        row[f"accuracy_{method}"] = balanced_accuracy(truth[method], ray_class_image(field, cls))
        red = reduce(field, "median-lambertian", classification=c)
        row[f"kept_{method}"] = red.info["reduction"]["kept_fraction_of_capture"]
    loo = []
    for k in LOO_CAMERAS:
        rest = lf_noisy.without_camera(k)
        rest_fixed, rest_scale, _ = apply_remedy(rest, remedy, device)
        g = fw.FroxelGrid.from_cameras(rest.cameras, depth_scale=rest_scale)
        f = fw.froxelize(rest_fixed, g, device=device)
        view = render(f, exact.cameras[k])
        color, depth = exact.view(k)
        s = score_view(view, color, depth, camera=k)
        loo.append({"camera": k, "psnr": s.psnr, "ssim": s.ssim, "coverage": s.coverage, "depth_scale": rest_scale})
    row["loo"] = loo
    row["loo_psnr"] = float(np.mean([x["psnr"] for x in loo]))
    row["loo_ssim"] = float(np.mean([x["ssim"] for x in loo]))
    return row


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except OSError:
        return "unknown"


# -- report --------------------------------------------------------------------------------------------

def figure(rows: list[dict], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 8.5))
    axes = fig.subplots(2, 3)
    styles = {"none": ("k", "o"), "flag": ("tab:orange", "s"), "flag+occ": ("tab:brown", "x"), "rebin": ("tab:red", "^"),
              "denoise": ("tab:green", "D"), "coarse": ("tab:blue", "v"), "denoise+coarse": ("tab:purple", "P")}
    families = [("gauss", "Gaussian σ (slices)"), ("spikes", "spike fraction p (%)")]
    metrics = [("loo_psnr", "leave-one-out PSNR (dB)"), ("acc_aware", "balanced accuracy (aware) vs exact depth"),
               ("kept_aware", "rays kept, median-lambertian (aware), % of capture")]
    for r_i, (fam, xlabel) in enumerate(families):
        for c_i, (key, ylabel) in enumerate(metrics):
            ax = axes[r_i, c_i]
            for remedy in REMEDIES:
                pts = []
                for row in rows:
                    if row["remedy"] != remedy or row["kind"] not in (fam, "none"):
                        continue
                    x = row["level"] * (100 if fam == "spikes" else 1)
                    y = row["accuracy_aware"]["balanced_accuracy"] if key == "acc_aware" else row[key]
                    pts.append((x, 100 * y if key == "kept_aware" else y))
                pts.sort()
                if pts:
                    color, marker = styles[remedy]
                    xs = [max(p[0], 0.05 if fam == "gauss" else 0.05) for p in pts]
                    ax.plot(xs, [p[1] for p in pts], color=color, marker=marker, label=remedy, lw=1.2, ms=4)
            ax.set_xscale("log")
            ax.set_xlabel(xlabel + " (0 plotted at 0.05)")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Classroom 4×4 × 320×200: froxels with estimated (noisy) depth, without and with each remedy")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def markdown(payload: dict) -> str:
    from benchmarks.harness import fmt, md_table

    rows = payload["rows"]
    m = payload["machine"]
    base = next(r for r in rows if r["condition"] == "exact" and r["remedy"] == "none")
    lines = [
        f"# Estimated depth: froxels against depth noise, with and without remedies — classroom "
        f"{payload['size']}",
        "",
        f"`{payload['command']}` — {payload.get('date_measured', payload['date'])}, commit {payload['commit']}, device {m['device']} "
        f"({m['cpu']}, {m['cpu_count']} CPU threads; Warp's CPU backend runs each launch on one core), "
        f"Warp {m['warp']}. Whole run {payload['seconds']:.0f} s." + (f" {payload['note']}" if payload.get("note") else ""),
        "",
        "Noise is in **slices** of the native raster (one pixel of disparity across B = "
        f"{payload['baseline_m']:.3f} m; {payload['slices_per_inverse_metre']:.1f} slices per 1/m; the scene spans "
        f"slices {payload['slice_range'][0]:.0f}–{payload['slice_range'][1]:.0f}). `gauss σ`: independent per ray; "
        "`smooth σ`: a smooth per-view offset field (view-inconsistent); `spikes p`: a fraction p of rays off by "
        "±(5–50) slices. Accuracy: per ray, the class of its froxel against the class of its froxel with exact "
        "depth (view-dependent = outlier / non-lambertian; balanced accuracy, rays undetermined or flagged not "
        "scored). LOO: leave-one-out cameras " + ", ".join(map(str, LOO_CAMERAS)) + " (remedy and transform "
        "on the other 15 views), mean PSNR / SSIM against the true image. Kept: median-lambertian rays "
        "as % of the capture.",
        "",
        f"Exact depth: {base['froxels']:,} froxels, {100 * base['seen_by_all']:.1f} % seen by all 16 cameras, "
        f"LOO {base['loo_psnr']:.2f} dB / {base['loo_ssim']:.4f}, kept {100 * base['kept_paper']:.2f} % (paper) / "
        f"{100 * base['kept_aware']:.2f} % (aware).",
        "",
        "## Noise estimate without ground truth (`estimate_depth_noise`, slices)",
        "",
    ]
    est_rows = [[c["condition"], fmt(c["sigma_true"], 2), fmt(c["sigma_est"], 3), fmt(c["suggested_depth_scale"], 0),
                 fmt(c["estimate_seconds"], 2)] for c in payload["conditions"]]
    lines += md_table(["condition", "true σ", "estimated σ", "suggested s_dep", "s"], est_rows)
    lines += ["", "## All conditions and remedies", ""]
    header = ["condition", "remedy", "s_dep", "flagged %", "off-slice %", "RMS sl.", "froxels", "all-16 %",
              "mean cams", "BA paper", "BA aware", "kept paper %", "kept aware %", "LOO PSNR", "LOO SSIM",
              "remedy s"]
    table = []
    for r in rows:
        table.append([r["condition"], r["remedy"], fmt(r["depth_scale"], 0), fmt(100 * r["invalid_rays"] / r["captured"], 2),
                      fmt(100 * r["off_slice"], 2), fmt(r["rms_slices"], 2), f"{r['froxels']:,}",
                      fmt(100 * r["seen_by_all"], 1), fmt(r["mean_cameras"], 2),
                      fmt(r["accuracy_paper"]["balanced_accuracy"], 3), fmt(r["accuracy_aware"]["balanced_accuracy"], 3),
                      fmt(100 * r["kept_paper"], 2), fmt(100 * r["kept_aware"], 2), fmt(r["loo_psnr"], 2),
                      fmt(r["loo_ssim"], 4), fmt(r["remedy_seconds"], 2)])
    lines += md_table(header, table)
    lines += ["", "`remedy s`: wall time of the remedy on the 16 views (noise estimate included where used); the "
              "transform takes " + f"{np.median([r['froxelize_s'] for r in rows]):.2f} s (median) on this machine.",
              "", "![depth noise](depth_noise_cpu.png)", "", "## Interpretation", "", payload.get("interpretation", "")]
    return "\n".join(lines)


def interpretation(rows: list[dict]) -> str:
    """Sentences whose numbers are read from ``rows``."""
    def get(cond, remedy):
        return next(r for r in rows if r["condition"] == cond and r["remedy"] == remedy)

    def d(cond, remedy, key="loo_psnr"):
        return get(cond, remedy)[key]

    ex = get("exact", "none")
    out = []
    out.append(
        f"- **Degradation.** With exact depth LOO is {ex['loo_psnr']:.2f} dB. Gaussian depth noise of σ = 1 slice "
        f"puts {100 * get('gauss 1', 'none')['off_slice']:.0f} % of the rays off their slice; LOO falls to "
        f"{d('gauss 1', 'none'):.2f} dB, at σ = 4 to {d('gauss 4', 'none'):.2f} dB. The fristogram thins out "
        f"(seen by all 16: {100 * ex['seen_by_all']:.1f} % → {100 * get('gauss 1', 'none')['seen_by_all']:.1f} % at σ = 1), "
        f"froxels multiply ({ex['froxels']:,} → {get('gauss 1', 'none')['froxels']:,}) and the reduction keeps more "
        f"(aware: {100 * ex['kept_aware']:.1f} % → {100 * get('gauss 1', 'none')['kept_aware']:.1f} %). Balanced accuracy "
        f"against the exact-depth classes (aware) is {get('gauss 0.25', 'none')['accuracy_aware']['balanced_accuracy']:.3f} "
        f"at σ = 0.25 and {get('gauss 1', 'none')['accuracy_aware']['balanced_accuracy']:.3f} at σ = 1. Spikes of 1 % "
        f"cost {ex['loo_psnr'] - d('spikes 1 %', 'none'):.2f} dB, of 5 % {ex['loo_psnr'] - d('spikes 5 %', 'none'):.2f} dB.")
    out.append(
        f"- **Spikes → `flag`** (or `rebin`). On exact depth `flag` invalidates "
        f"{100 * ex_flag(rows, 'flag'):.3f} % of the rays (false flags); at 5 % spikes it brings LOO from "
        f"{d('spikes 5 %', 'none'):.2f} to {d('spikes 5 %', 'flag'):.2f} dB ({100 * get('spikes 5 %', 'flag')['invalid_rays'] / get('spikes 5 %', 'flag')['captured']:.2f} % "
        f"of the rays flagged), `rebin` to {d('spikes 5 %', 'rebin'):.2f} dB keeping the rays "
        f"({100 * get('spikes 5 %', 'rebin')['invalid_rays'] / get('spikes 5 %', 'rebin')['captured']:.2f} % flagged). "
        f"Only spikes *toward* the camera are refuted by the neighbours; a depth pushed back looks like occlusion. "
        f"`flag+occ` catches those too (LOO {d('spikes 5 %', 'flag+occ'):.2f} dB) at the price of "
        f"{100 * ex_flag(rows, 'flag+occ'):.2f} % of the good rays on exact depth (true disocclusion strips).")
    out.append(
        f"- **Gaussian / view-inconsistent noise → `denoise`.** The cross-view median halves the slice error "
        f"(σ = 1: RMS {get('gauss 1', 'none')['rms_slices']:.2f} → {get('gauss 1', 'denoise')['rms_slices']:.2f} slices, "
        f"off-slice {100 * get('gauss 1', 'none')['off_slice']:.0f} → {100 * get('gauss 1', 'denoise')['off_slice']:.0f} %) "
        f"and gives LOO {d('gauss 1', 'denoise'):.2f} dB (none {d('gauss 1', 'none'):.2f}); σ = 2: "
        f"{d('gauss 2', 'none'):.2f} → {d('gauss 2', 'denoise'):.2f} dB; smooth σ = 2: "
        f"{d('smooth 2', 'none'):.2f} → {d('smooth 2', 'denoise'):.2f} dB; kept (aware) at σ = 1 "
        f"{100 * get('gauss 1', 'none')['kept_aware']:.1f} → {100 * get('gauss 1', 'denoise')['kept_aware']:.1f} %. "
        f"With spikes it does what `rebin` does (5 %: {d('spikes 5 %', 'denoise'):.2f} dB). On exact depth it changes "
        f"LOO by {d('exact', 'denoise') - ex['loo_psnr']:+.2f} dB and moves {100 * get('exact', 'denoise')['off_slice']:.2f} % "
        f"of the rays to a neighbouring slice. `flag` and `rebin` leave Gaussian noise as it is (they touch only "
        f"contradicted rays). Cost: {get('gauss 1', 'denoise')['remedy_seconds']:.2f} s for the 16 views (1.02 M rays, "
        f"noise estimate included) on one core, about 2–3× the transform.")
    out.append(
        f"- **Coarser raster (`coarse`, s_dep from the estimated σ).** Fewer, fuller froxels: at σ = 2 (s_dep "
        f"{get('gauss 2', 'coarse')['depth_scale']:.0f}) {get('gauss 2', 'coarse')['froxels']:,} froxels (none "
        f"{get('gauss 2', 'none')['froxels']:,}), kept (aware) {100 * get('gauss 2', 'coarse')['kept_aware']:.1f} % "
        f"(none {100 * get('gauss 2', 'none')['kept_aware']:.1f} %), LOO {d('gauss 2', 'coarse'):.2f} dB (none "
        f"{d('gauss 2', 'none'):.2f}) — less than `denoise` ({d('gauss 2', 'denoise'):.2f} dB), and it gives up depth "
        f"resolution on every surface; the balanced accuracy barely moves ({get('gauss 2', 'coarse')['accuracy_aware']['balanced_accuracy']:.3f} "
        f"vs {get('gauss 2', 'none')['accuracy_aware']['balanced_accuracy']:.3f}). Applied after `denoise` "
        f"(`denoise+coarse`, s_dep from half the estimated σ) it is the best measured at σ ≥ 2: "
        f"{d('gauss 2', 'denoise+coarse'):.2f} dB at σ = 2, {d('gauss 4', 'denoise+coarse'):.2f} dB at σ = 4 "
        f"(denoise alone {d('gauss 4', 'denoise'):.2f}), kept {100 * get('gauss 2', 'denoise+coarse')['kept_aware']:.1f} / "
        f"{100 * get('gauss 4', 'denoise+coarse')['kept_aware']:.1f} %; below σ ≈ 1 it picks s_dep = 1 and equals `denoise`.")
    out.append(
        f"- **What holds up.** Estimate σ first (`estimate_depth_noise`: {cond(rows, 'gauss 1'):.2f} for true 1, "
        f"{cond(rows, 'smooth 4'):.2f} for smooth 4 — 10–25 % high, occlusion pairs add to it — and "
        f"{cond(rows, 'spikes 5 %'):.3f} with 5 % spikes, which the median ignores). Use `denoise` whatever the noise "
        f"(it never lost more than 0.1 dB here), add `coarse` from the estimate when σ ≥ 2, and keep `flag_occluded` "
        f"off unless far-pushed spikes dominate: it costs {ex['loo_psnr'] - d('exact', 'flag+occ'):.2f} dB of LOO on exact "
        f"depth because the rays it drops are the disocclusion rays a novel view needs.")
    return "\n".join(out)


def cond(rows, name):
    return next(c for c in rows[0]["_conditions"] if c["condition"] == name)["sigma_est"]


def ex_flag(rows, remedy):
    r = next(x for x in rows if x["condition"] == "exact" and x["remedy"] == remedy)
    return r["invalid_rays"] / r["captured"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=200)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--name", default=None, help="result name (default depth_noise_<device>)")
    ap.add_argument("--quick", action="store_true", help="three conditions only (smoke test)")
    ap.add_argument("--note", default=None, help="a sentence for the markdown header (with --rewrite)")
    ap.add_argument("--rewrite", action="store_true",
                    help="rewrite the markdown and figure from the result JSON (no measurement)")
    args = ap.parse_args(argv)
    if args.rewrite:
        import json

        name = args.name or "depth_noise_cpu"
        payload = json.loads((RESULTS / f"{name}.json").read_text())
        if args.note:
            payload["note"] = args.note
        payload["rows"][0]["_conditions"] = payload["conditions"]
        payload["interpretation"] = interpretation(payload["rows"])
        del payload["rows"][0]["_conditions"]
        payload.setdefault("date_measured", payload["date"])
        write_result(name, {k: v for k, v in payload.items() if k != "date"}, markdown(payload))
        figure(payload["rows"], RESULTS / f"{name}.png")
        return
    t_start = time.perf_counter()
    device = wp.get_device(args.device)
    from froxwarp.scenes import render_classroom

    exact = render_classroom(rows=4, cols=4, width=args.width, height=args.height, progress=False).lightfield
    grid = fw.FroxelGrid.from_cameras(exact.cameras)
    spw = grid.fx_ref * grid.baseline
    fin = np.isfinite(exact.depth)
    field0 = fw.froxelize(exact, device=device)
    truth = {m: ray_class_image(field0, classify(field0, method=m, assign=False).numpy()) for m in ("paper", "aware")}
    conditions = CONDITIONS if not args.quick else [CONDITIONS[0], CONDITIONS[3], CONDITIONS[10]]
    rows, cond_info = [], []
    for i, (name, kind, level) in enumerate(conditions):
        noisy = exact if kind == "none" else add_noise(exact, kind, level, spw, seed=100 + i)
        t0 = time.perf_counter()
        sigma, info = dc.estimate_depth_noise(noisy, device=device, return_info=True)
        cond_info.append({"condition": name, "kind": kind, "level": level,
                          "sigma_true": level if kind in ("gauss", "smooth", "combo") else 0.0,
                          "sigma_est": sigma, "estimate": info, "suggested_depth_scale": dc.suggest_depth_scale(sigma),
                          "estimate_seconds": time.perf_counter() - t0})
        for remedy in REMEDIES:
            row = evaluate(noisy, exact, remedy, truth, spw, device)
            row.update(condition=name, kind=kind, level=level, captured=exact.num_rays)
            rows.append(row)
            print(f"{name:>22} {remedy:>15}: s_dep {row['depth_scale']:g} froxels {row['froxels']:>7} "
                  f"flagged {row['invalid_rays']:>6} off-slice {100 * row['off_slice']:5.1f} % "
                  f"BA {row['accuracy_aware']['balanced_accuracy']:.3f} kept {100 * row['kept_aware']:5.2f} % "
                  f"LOO {row['loo_psnr']:.2f} dB {row['loo_ssim']:.4f}", flush=True)
    name = args.name or f"depth_noise_{'cpu' if device.is_cpu else 'cuda'}"
    payload = {
        "command": "python -m benchmarks.depth_noise" + (f" --width {args.width} --height {args.height}"
                                                         if (args.width, args.height) != (320, 200) else "")
        + (" --quick" if args.quick else ""),
        "commit": git_commit(), "machine": machine(str(device)), "size": f"4×4 × {args.width}×{args.height}",
        "baseline_m": grid.baseline, "slices_per_inverse_metre": spw,
        "slice_range": [float(spw / exact.depth[fin].max()), float(spw / exact.depth[fin].min())],
        "loo_cameras": list(LOO_CAMERAS), "remedies": list(REMEDIES), "conditions": cond_info, "rows": rows,
    }
    rows[0]["_conditions"] = cond_info
    payload["interpretation"] = interpretation(rows) if not args.quick else ""
    del rows[0]["_conditions"]
    payload["seconds"] = time.perf_counter() - t_start
    import datetime

    payload["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    jp, mp = write_result(name, payload, markdown(payload))
    figure(rows, RESULTS / f"{name}.png")
    print(f"wrote {jp}, {mp}, {RESULTS / (name + '.png')} in {payload['seconds']:.0f} s")


if __name__ == "__main__":
    main()
