"""Classification accuracy on a path-traced (Cycles) light field, against a clean reference render.

The lab scene (``froxwarp.capture.lab_scene``: textured diffuse walls and floor, a glossy, a metallic and
a glass object) is rendered twice with the Blender capture script (``benchmarks/blender_lab.py``): as is
(path-tracing noise, real textures) and as a clean reference (textures flat, many samples, denoised, the
same geometry and cameras). Ground truth per froxel:

* the **kind** of the froxel's majority object (Blender Object Index pass → the light field's labels →
  ``field.majority_label``; kinds from the capture sidecar's ``generator.materials``);
* positives: froxels of view-dependent kinds (glossy, metal, glass) whose clean-reference rays really
  differ (``view_dependence_reference``: paper rule at τσ = 2 on the reference's sRGB display values);
  negatives: every froxel of a diffuse kind. Froxels below ``--min-purity`` are not scored.

Each method is scored on four renders of the textured scene (64 and 256 samples, 64 samples denoised,
1024 samples denoised: how accuracy depends on path-tracing noise) and in two encodings of each: the
linear EXR (classified on the sRGB display scale, froxwarp's default for linear light fields) and the same
render saved as 8-bit sRGB (as a PNG would hold it); for the first render also the mistake the encoding
prevents — linear values × 255 read as if they were display values. Every render has the same depth and
labels (checked), so all fields have the same froxels.

Beside each method: the ROC of σ (the paper's population std, and the aware residual std) over the same
froxels, its area and the best single threshold chosen with hindsight (the highest balanced accuracy any
one σ cut reaches), and each method's cost per million froxels (second, warm call: the first compiles).

Scenes (``--scene``): ``lab`` (above), ``room`` and ``texture`` (:mod:`froxwarp.capture.cycles_scenes`: a
textured diffuse room with glossy, metal and glass objects; fine texture with every material diffuse — no
positives there, so the score is the share of froxels called view-dependent, which should be ~0).

Run: ``python -m benchmarks.cycles_classification [--scene lab|room|texture] [--variants noisy256,...]
[--device cuda]`` (renders what ``benchmarks/blender_lab.py`` has not cached yet: needs ``bpy``). Writes
``results/cycles_classification_<scene>_<cpu|cuda>.{json,md}`` (the older 4-variant lab run without the
``model`` method is ``results/cycles_classification_cpu.md``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import froxwarp as fw
from froxwarp.accuracy import material_confusion, view_dependence_reference
from froxwarp.aware import AwareOptions
from froxwarp.classification import FroxelClass, classify
from froxwarp.color import srgb_encode
from froxwarp.io import read_capture
from froxwarp.model_select import ModelOptions

from .common import machine, write_result
from .harness import fmt, md_table

#: Object kinds whose froxels may be view-dependent (positives when the reference says so).
VIEW_DEPENDENT = ("glossy", "metal", "glass")
VIEW_INDEPENDENT = ("diffuse",)

#: (label, classify keyword arguments) of every method scored.
METHODS = [
    ("paper", {"method": "paper"}),
    ("robust", {"method": "robust"}),
    ("aware", {"method": "aware"}),
    ("aware, texture first (camera_r2 > 1)", {"method": "aware", "aware": AwareOptions(camera_r2=1.01)}),
    ("aware, linear position fit only", {"method": "aware", "aware": AwareOptions(quadratic_min_rays=1 << 30)}),
    ("aware, no noise model", {"method": "aware", "aware": AwareOptions(noise_sigma=None)}),
    ("model", {"method": "model"}),
    ("model, no position covariate", {"method": "model", "model": ModelOptions(
        fit_min_rays=1 << 30, quadratic_min_rays=1 << 30, biquadratic_min_rays=1 << 30)}),
    ("model, position up to quadratic", {"method": "model", "model": ModelOptions(biquadratic_min_rays=1 << 30)}),
    ("model, one noise level per channel", {"method": "model", "model": ModelOptions(per_intensity=False)}),
    ("model, no camera gains", {"method": "model", "model": ModelOptions(per_camera=False)}),
]
#: methods whose σ the ROC is drawn for (their classes' σ output).
ROC_SIGMAS = ("paper", "aware")
#: The noisy renders scored (benchmarks/blender_lab.py variants) and the clean reference.
VARIANTS = ("noisy256",)
REFERENCE = "reference"
#: Encodings of one render: (label, how the light field is made from the linear EXR capture).
ENCODINGS = ("linear EXR", "8-bit sRGB", "linear x 255 as display (mistake)")


def sidecar_materials(folder: Path) -> dict[int, dict[str, str]]:
    """Object index → {name, kind} from a capture sidecar's ``generator.materials``."""
    meta = json.loads((folder / "cameras.json").read_text())
    materials = meta.get("generator", {}).get("materials")
    if not materials:
        raise SystemExit(f"{folder / 'cameras.json'}: generator.materials (object index → kind) is missing")
    return {int(k): {"name": v["name"], "kind": v["kind"]} for k, v in materials.items()}


def encoded(lf: fw.LightField, encoding: str) -> fw.LightField:
    """The capture as each input a user might have: the linear EXR as read (froxwarp sRGB-encodes it for the
    thresholds), saved as 8-bit sRGB (a PNG), or linear values wrongly declared display values."""
    if encoding == "linear EXR":
        return lf
    if encoding == "8-bit sRGB":
        color = np.rint(np.clip(srgb_encode(lf.color), 0.0, 1.0) * 255.0).astype(np.uint8)
        return fw.LightField(lf.cameras, color, lf.depth, labels=lf.labels, color_encoding="srgb", name=lf.name)
    return fw.LightField(lf.cameras, lf.color, lf.depth, labels=lf.labels, color_encoding="srgb", name=lf.name)


def scored_masks(field, truth, materials, min_purity) -> tuple[np.ndarray, np.ndarray]:
    """(positives, negatives) per froxel as :func:`froxwarp.accuracy.material_confusion` scores them."""
    major = field.numpy("majority_label")
    pure = (field.numpy("label_purity") >= min_purity) & (field.numpy("counts") >= 2)
    kind = np.array([materials.get(int(m), {}).get("kind", "") for m in range(int(major.max(initial=0)) + 2)])
    k = kind[np.maximum(major, 0)]
    k[major < 0] = ""
    return pure & np.isin(k, VIEW_DEPENDENT) & truth, pure & np.isin(k, VIEW_INDEPENDENT)


def roc(sigma: np.ndarray, pos: np.ndarray, neg: np.ndarray) -> dict:
    """ROC of "view-dependent if σ > t" over the scored froxels: area, best balanced accuracy and its t, and
    20 points (FPR, TPR) for the table."""
    if not pos.any() or not neg.any():
        return {"auc": float("nan"), "best_balanced_accuracy": float("nan"), "best_threshold": float("nan"),
                "points": []}
    s = np.concatenate([sigma[pos], sigma[neg]]).astype(np.float64)
    y = np.concatenate([np.ones(pos.sum()), np.zeros(neg.sum())])
    order = np.argsort(-s, kind="stable")
    s, y = s[order], y[order]
    last = np.r_[np.flatnonzero(np.diff(s)), s.size - 1]  # "σ >= s[i]" for each distinct value
    tpr = np.r_[0.0, np.cumsum(y)[last] / y.sum()]
    fpr = np.r_[0.0, np.cumsum(1 - y)[last] / (1 - y).sum()]
    ba = 0.5 * (tpr + 1.0 - fpr)
    i = int(np.argmax(ba))
    threshold = float(s[last[i - 1]]) if i > 0 else float("inf")
    pick = np.unique(np.searchsorted(fpr, np.linspace(0, 1, 21)).clip(0, fpr.size - 1))
    return {"auc": float(np.trapezoid(tpr, fpr)), "best_balanced_accuracy": float(ba[i]),
            "best_threshold": threshold, "points": [[float(fpr[j]), float(tpr[j])] for j in pick]}


def score(field, truth, materials, min_purity, methods) -> list[dict]:
    rows = []
    major = field.numpy("majority_label")
    purity = field.numpy("label_purity")
    pos, neg = scored_masks(field, truth, materials, min_purity)
    for label, kwargs in methods:
        classify(field, assign=False, **kwargs)  # warm: the first call of a kernel compiles it
        t0 = time.perf_counter()
        c = classify(field, assign=False, **kwargs)
        seconds = time.perf_counter() - t0
        common = dict(materials=materials, view_dependent=VIEW_DEPENDENT, view_independent=VIEW_INDEPENDENT,
                      min_purity=min_purity, view_dependent_truth=truth, label=label)
        m = material_confusion(field, c, **common)
        strict = material_confusion(field, c, truth_for_negatives=True, **common)
        classes = c.numpy()
        per_object = {}
        for oid, info in sorted(materials.items()):
            sel = (major == oid) & (purity >= min_purity) & (classes != FroxelClass.UNDETERMINED)
            if sel.any():
                per_object[info["name"]] = {"kind": info["kind"], "froxels": int(sel.sum()),
                                            "view_dependent_share": float((classes[sel] >= FroxelClass.OUTLIER).mean())}
        diffuse = [v for v in per_object.values() if v["kind"] in VIEW_INDEPENDENT]
        rows.append({"method": label, "balanced_accuracy": m.balanced_accuracy, "tpr": m.tpr, "tnr": m.tnr,
                     "balanced_accuracy_strict": strict.balanced_accuracy, "tnr_strict": strict.tnr,
                     "balanced_accuracy_rays": m.balanced_accuracy_rays, "tp": m.tp, "fn": m.fn, "tn": m.tn,
                     "fp": m.fp, "diffuse_called_view_dependent": float(
                         sum(v["view_dependent_share"] * v["froxels"] for v in diffuse)
                         / max(1, sum(v["froxels"] for v in diffuse))),
                     "per_object": per_object, "noise_sigma": c.noise_sigma, "seconds": seconds,
                     "seconds_per_million_froxels": seconds * 1e6 / max(1, field.num_froxels),
                     "warnings": c.warnings, "degree_counts": c.params.get("degree_counts"),
                     "roc_sigma": roc(c.sigma.numpy(), pos, neg) if label in ROC_SIGMAS else None})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="lab", choices=("lab", "room", "texture"),
                    help="Cycles scene (benchmarks/blender_lab.py --scene)")
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help="render variants to score (benchmarks/blender_lab.py; rendered if missing)")
    ap.add_argument("--min-purity", type=float, default=0.9, help="score froxels whose majority object holds at "
                    "least this share of their rays")
    ap.add_argument("--reference-threshold", type=float, default=2.0,
                    help="τσ (8-bit display) above which a reference froxel is really view-dependent")
    ap.add_argument("--device", default="cpu", help="Warp device of the transform and the classifiers")
    ap.add_argument("--name", default=None,
                    help="result file name (default: cycles_classification_<scene>_<cpu|cuda>)")
    args = ap.parse_args(argv)
    name = args.name or f"cycles_classification_{args.scene}_{'cuda' if args.device.startswith('cuda') else 'cpu'}"
    from .blender_lab import lab_variant_folders

    variants = [v for v in args.variants.split(",") if v]
    folders = lab_variant_folders((*variants, REFERENCE), scene=args.scene)
    reference = folders[REFERENCE]
    materials = sidecar_materials(reference)
    ref_capture = read_capture(reference)

    results: dict[str, dict[str, list[dict]]] = {}
    renders: dict[str, dict] = {}
    truth_stats = None
    ref_field = None
    for variant in variants:
        lf = read_capture(folders[variant])
        if lf.labels is None:
            raise SystemExit(f"{folders[variant]}: the capture has no object-index labels")
        if not (np.array_equal(lf.depth, ref_capture.depth, equal_nan=True)
                and np.array_equal(lf.labels, ref_capture.labels)):
            raise SystemExit(f"{folders[variant]}: depth or labels differ from the reference render")
        renders[variant] = json.loads((folders[variant] / "cameras.json").read_text())["generator"]
        if ref_field is None:
            ref_field = fw.froxelize(ref_capture, device=args.device)
            truth = view_dependence_reference(ref_field, std_threshold=args.reference_threshold)
            major, purity = ref_field.numpy("majority_label"), ref_field.numpy("label_purity")
            truth_stats = {}
            for oid, info in sorted(materials.items()):
                sel = (major == oid) & (purity >= args.min_purity)
                truth_stats[info["name"]] = {"kind": info["kind"], "froxels": int(sel.sum()),
                                             "view_dependent": int((sel & truth).sum())}
        results[variant] = {}
        for encoding in ENCODINGS:
            if encoding.endswith("(mistake)") and variant != variants[0]:
                continue
            field = fw.froxelize(encoded(lf, encoding), device=args.device)
            if not np.array_equal(field.numpy("keys"), ref_field.numpy("keys")):
                raise SystemExit("render and reference fields have different froxels")
            methods = METHODS if encoding != ENCODINGS[2] else METHODS[:3]
            results[variant][encoding] = score(field, truth, materials, args.min_purity, methods)
            print(f"{variant:10s} {encoding:36s} " + "  ".join(
                f"{r['method'].split(',')[0]} {r['balanced_accuracy']:.3f}" for r in results[variant][encoding]),
                flush=True)

    ref_render = json.loads((reference / "cameras.json").read_text())["generator"]
    cams = ref_capture.cameras
    payload = {"machine": machine(args.device), "scene": args.scene, "folders": {k: str(v) for k, v in folders.items()},
               "renders": renders, "reference_render": ref_render, "cameras": cams.to_dict(),
               "froxels": ref_field.num_froxels, "rays": ref_field.num_rays, "min_purity": args.min_purity,
               "reference_threshold": args.reference_threshold, "truth": truth_stats, "results": results}
    write_result(name, payload, markdown(payload, variants))
    return 0


SCENE_TEXT = {
    "lab": "froxwarp's lab scene (`froxwarp/capture/lab_scene.py`: brick wall, checker floor, noise-textured box — "
           "diffuse; glossy, metal and glass spheres)",
    "room": "the room scene (`froxwarp/capture/cycles_scenes.py`: noise-textured back wall, brick side walls, checker "
            "floor, noise-textured ball — diffuse; glossy cube, metal torus, glass cylinder)",
    "texture": "the fine-texture scene (`froxwarp/capture/cycles_scenes.py`: 2.5 cm checker wall, fine noise floor, "
               "small-brick box, checkered ball — every material diffuse: every froxel should be lambertian)",
}


def markdown(payload: dict, variants: list[str]) -> str:
    renders, results = payload["renders"], payload["results"]
    cams = payload["cameras"]
    scene = payload.get("scene", "lab")

    def render_name(v: str) -> str:
        g = renders[v]
        return f"{g.get('samples')} spp{' denoised' if g.get('denoise') else ''}"

    m = payload["machine"]
    where = (f"{m.get('gpu') or m['device_name']} (Warp CUDA backend)" if m["device"].startswith("cuda")
             else f"{m['cpu']} (Warp CPU backend, one core per launch)")
    lines = [f"# Classification accuracy on a path-traced light field (Cycles, scene `{scene}`)", "",
             f"`python -m benchmarks.cycles_classification --scene {scene} --variants {','.join(variants)} --device "
             f"{m['device']}` — {where}, commit {m['commit']}.", "",
             f"Scene: {SCENE_TEXT.get(scene, scene)}, {cams['rows']}x{cams['cols']} cameras x "
             f"{cams['width']}x{cams['height']} px, Cycles via `benchmarks/blender_lab.py --scene {scene}` (Blender "
             f"{payload['reference_render'].get('blender')}). {payload['froxels']:,} froxels, {payload['rays']:,} rays. "
             "Renders: " + "; ".join(f"`{v}` {render_name(v)} ({renders[v].get('seconds')} s for 16 views)"
                                     for v in variants)
             + f"; reference: flat textures, {payload['reference_render'].get('samples')} spp, denoised "
             f"({payload['reference_render'].get('seconds')} s; render times are the sidecars' own, taken while "
             "other work shared the 2 cores).", "",
             "**Truth.** Positives: froxels of glossy, metal and glass objects whose clean-reference rays differ "
             f"(paper rule at τσ = {payload['reference_threshold']} on the reference's sRGB display values). "
             "Negatives: diffuse froxels (*strict*: only those the reference also calls view-independent, i.e. "
             f"without shadow edges and occlusion boundaries). Froxels whose majority object holds < "
             f"{payload['min_purity']:.0%} of their rays are not scored. Balanced accuracy = (TPR + TNR) / 2 "
             "(0.5 = a constant answer; – where a scene has no positives). `model`'s thresholds were chosen on the lab "
             "scene, its position terms with all three scenes in view (none is held out). Objects: " + ", ".join(
                 f"{k} ({v['kind']}, {v['view_dependent']:,} of {v['froxels']:,} view-dependent)"
                 for k, v in payload["truth"].items() if v["froxels"]), ""]
    for v in variants:
        lines += [f"## {render_name(v)}: balanced accuracy (strict), rates and cost", ""]
        rows = []
        for e in ENCODINGS[:2]:
            for r in results[v][e]:
                rows.append([e, r["method"], f"{fmt(r['balanced_accuracy'])} ({fmt(r['balanced_accuracy_strict'])})",
                             fmt(r["tpr"]), fmt(r["tnr"]), fmt(r["diffuse_called_view_dependent"]),
                             fmt(r["noise_sigma"], 2), fmt(r["seconds_per_million_froxels"], 2)])
        lines += md_table(["input", "method", "BA (strict)", "TPR", "TNR", "diffuse called view-dep.",
                           "σ_n (model: at 128)", "s per M froxels"], rows) + [""]
        lines += ["Best single σ threshold with hindsight (ROC of σ over the same froxels):", ""]
        rows = []
        for e in ENCODINGS[:2]:
            for r in results[v][e]:
                if r.get("roc_sigma"):
                    q = r["roc_sigma"]
                    rows.append([e, f"σ of {r['method']}", fmt(q["auc"]), fmt(q["best_balanced_accuracy"]),
                                 fmt(q["best_threshold"], 2)])
        lines += md_table(["input", "σ", "ROC area", "best BA", "at σ >"], rows) + [""]
        lines += ["Share of froxels called view-dependent (outlier or non-lambertian) per object:", ""]
        objects = list(results[v]["linear EXR"][0]["per_object"])
        rows = []
        for e in ENCODINGS[:2]:
            for r in results[v][e]:
                rows.append([e, r["method"]] + [fmt(r["per_object"][o]["view_dependent_share"]) for o in objects])
        kinds = [results[v]["linear EXR"][0]["per_object"][o]["kind"] for o in objects]
        lines += md_table(["input", "method"] + [f"{o} ({k})" for o, k in zip(objects, kinds)], rows) + [""]
        if ENCODINGS[2] in results[v]:
            rows = [[r["method"], fmt(r["balanced_accuracy"]), fmt(r["diffuse_called_view_dependent"])]
                    for r in results[v][ENCODINGS[2]]]
            lines += ["The mistake the encoding prevents (linear values x 255 read as display values):", ""]
            lines += md_table(["method", "BA", "diffuse called view-dep."], rows) + [""]
        for e in ENCODINGS[:2]:
            for r in results[v][e]:
                if r.get("degree_counts"):
                    lines.append(f"`{r['method']}` on {e}: froxels per chosen colour model (degree; -1 = no "
                                 f"direction model) {r['degree_counts']}.")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
