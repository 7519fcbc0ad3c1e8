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

Run: ``python -m benchmarks.cycles_classification [--variants noisy,noisy256,denoised64,clean]`` (renders
what ``benchmarks/blender_lab.py`` has not cached yet: needs ``bpy``). Writes
``results/cycles_classification_cpu.{json,md}``.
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
]
#: The noisy renders scored (benchmarks/blender_lab.py variants) and the clean reference.
VARIANTS = ("noisy", "noisy256", "denoised64", "clean")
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


def score(field, truth, materials, min_purity, methods) -> list[dict]:
    rows = []
    major = field.numpy("majority_label")
    purity = field.numpy("label_purity")
    for label, kwargs in methods:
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
                     "warnings": c.warnings})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help="lab render variants to score (benchmarks/blender_lab.py; rendered if missing)")
    ap.add_argument("--min-purity", type=float, default=0.9, help="score froxels whose majority object holds at "
                    "least this share of their rays")
    ap.add_argument("--reference-threshold", type=float, default=2.0,
                    help="τσ (8-bit display) above which a reference froxel is really view-dependent")
    ap.add_argument("--device", default="cpu", help="Warp device of the transform and the classifiers")
    ap.add_argument("--name", default=None, help="result file name (default: cycles_classification_<cpu|cuda>)")
    args = ap.parse_args(argv)
    name = args.name or f"cycles_classification_{'cuda' if args.device.startswith('cuda') else 'cpu'}"
    from .blender_lab import lab_variant_folders

    variants = [v for v in args.variants.split(",") if v]
    folders = lab_variant_folders((*variants, REFERENCE))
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
    payload = {"machine": machine(args.device), "folders": {k: str(v) for k, v in folders.items()},
               "renders": renders, "reference_render": ref_render, "cameras": cams.to_dict(),
               "froxels": ref_field.num_froxels, "rays": ref_field.num_rays, "min_purity": args.min_purity,
               "reference_threshold": args.reference_threshold, "truth": truth_stats, "results": results}
    write_result(name, payload, markdown(payload, variants))
    return 0


def markdown(payload: dict, variants: list[str]) -> str:
    renders, results = payload["renders"], payload["results"]
    cams = payload["cameras"]

    def render_name(v: str) -> str:
        g = renders[v]
        return f"{g.get('samples')} spp{' denoised' if g.get('denoise') else ''}"

    m = payload["machine"]
    where = (f"{m.get('gpu') or m['device_name']} (Warp CUDA backend)" if m["device"].startswith("cuda")
             else f"{m['cpu']} (Warp CPU backend, one core per launch)")
    lines = ["# Classification accuracy on a path-traced light field (Cycles)", "",
             f"`python -m benchmarks.cycles_classification --device {m['device']}` — {where}, commit "
             f"{m['commit']}.", "",
             f"Scene: froxwarp's lab scene (`froxwarp/capture/lab_scene.py`: brick wall, checker floor, noise-textured "
             f"box — diffuse; glossy, metal and glass spheres), {cams['rows']}x{cams['cols']} cameras x "
             f"{cams['width']}x{cams['height']} px, Cycles via `benchmarks/blender_lab.py` (Blender "
             f"{payload['reference_render'].get('blender')}). {payload['froxels']:,} froxels, {payload['rays']:,} rays. "
             "Renders: " + "; ".join(f"`{v}` {render_name(v)} ({renders[v].get('seconds')} s for 16 views)"
                                     for v in variants)
             + f"; reference: flat textures, {payload['reference_render'].get('samples')} spp, denoised "
             f"({payload['reference_render'].get('seconds')} s). Render times are the capture sidecars' own "
             "(some were taken while other work shared the 2 cores: docs/BLENDER.md has them re-timed).", "",
             "**Truth.** Positives: froxels of glossy, metal and glass objects whose clean-reference rays differ "
             f"(paper rule at τσ = {payload['reference_threshold']} on the reference's sRGB display values). "
             "Negatives: diffuse froxels (*strict*: only those the reference also calls view-independent, i.e. "
             f"without shadow edges and occlusion boundaries). Froxels whose majority object holds < "
             f"{payload['min_purity']:.0%} of their rays are not scored. Balanced accuracy = (TPR + TNR) / 2 "
             "(0.5 = a constant answer). Objects: " + ", ".join(
                 f"{k} ({v['kind']}, {v['view_dependent']:,} of {v['froxels']:,} view-dependent)"
                 for k, v in payload["truth"].items() if v["froxels"]), "",
             "## Balanced accuracy (strict in brackets), linear EXR and 8-bit sRGB input", ""]
    methods = [r["method"] for r in results[variants[0]]["linear EXR"]]
    header = ["method"] + [f"{render_name(v)}, {e}" for v in variants for e in ENCODINGS[:2]]
    rows = []
    for i, name in enumerate(methods):
        row = [name]
        for v in variants:
            for e in ENCODINGS[:2]:
                r = results[v][e][i]
                row.append(f"{fmt(r['balanced_accuracy'])} ({fmt(r['balanced_accuracy_strict'])})")
        rows.append(row)
    lines += md_table(header, rows) + [""]
    v0 = variants[0]
    lines += [f"## The colour encoding matters ({render_name(v0)})", "",
              "Share of froxels called view-dependent (outlier or non-lambertian) per object:", ""]
    objects = list(results[v0]["linear EXR"][0]["per_object"])
    enc_rows = []
    for e in ENCODINGS:
        for r in results[v0][e][:3]:
            enc_rows.append([e, r["method"]] + [fmt(r["per_object"][o]["view_dependent_share"]) for o in objects]
                            + [fmt(r["balanced_accuracy"])])
    lines += md_table(["input", "method"] + objects + ["balanced accuracy"], enc_rows) + [""]
    lines += [f"## Details per render (linear EXR)", ""]
    for v in variants:
        lines += [f"### {v}: {render_name(v)}", ""]
        lines += md_table(["method", "BA", "BA strict", "TPR", "TNR", "TNR strict", "diffuse called view-dep.",
                           "σ_n", "s"],
                          [[r["method"], fmt(r["balanced_accuracy"]), fmt(r["balanced_accuracy_strict"]), fmt(r["tpr"]),
                            fmt(r["tnr"]), fmt(r["tnr_strict"]), fmt(r["diffuse_called_view_dependent"]),
                            fmt(r["noise_sigma"], 2), fmt(r["seconds"], 2)] for r in results[v]["linear EXR"]])
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
