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

Each method is scored on three encodings of the same noisy render: the linear EXR (classified on the
sRGB display scale, froxwarp's default for linear light fields), the same render saved as 8-bit sRGB
(as a PNG would hold it), and the mistake the encoding prevents — linear values × 255 read as if they
were display values. Both fields come from the noisy render's depth (the reference borrows it), so their
froxels are the same.

Run: ``python -m benchmarks.cycles_classification [--noisy DIR --reference DIR]`` (default: the folders
``benchmarks/blender_lab.py`` renders and caches). Writes ``results/cycles_classification_cpu.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import froxwarp as fw
from froxwarp.classify import FroxelClass, classify, material_confusion, view_dependence_reference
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
    ("aware (noise estimated)", {"method": "aware", "noise_sigma": "auto"}),
    ("aware (no noise model)", {"method": "aware", "noise_sigma": None}),
]


def sidecar_materials(folder: Path) -> dict[int, dict[str, str]]:
    """Object index → {name, kind} from a capture sidecar's ``generator.materials``."""
    meta = json.loads((folder / "cameras.json").read_text())
    materials = meta.get("generator", {}).get("materials")
    if not materials:
        raise SystemExit(f"{folder / 'cameras.json'}: generator.materials (object index → kind) is missing")
    return {int(k): {"name": v["name"], "kind": v["kind"]} for k, v in materials.items()}


def srgb8(lf: fw.LightField) -> fw.LightField:
    """The light field as 8-bit sRGB display values (what saving the render as PNG gives)."""
    color = np.rint(np.clip(srgb_encode(lf.color), 0.0, 1.0) * 255.0).astype(np.uint8)
    return fw.LightField(lf.cameras, color, lf.depth, labels=lf.labels, color_encoding="srgb", name=lf.name)


def score(field, truth, materials, min_purity) -> list[dict]:
    rows = []
    for label, kwargs in METHODS:
        t0 = time.perf_counter()
        c = classify(field, assign=False, **kwargs)
        seconds = time.perf_counter() - t0
        m = material_confusion(field, c, materials=materials, view_dependent=VIEW_DEPENDENT,
                               view_independent=VIEW_INDEPENDENT, min_purity=min_purity,
                               view_dependent_truth=truth, label=label)
        classes = c.numpy()
        major = field.numpy("majority_label")
        per_kind = {}
        for kind in sorted({v["kind"] for v in materials.values()}):
            ids = [i for i, v in materials.items() if v["kind"] == kind]
            sel = np.isin(major, ids) & (classes != FroxelClass.UNDETERMINED)
            per_kind[kind] = {"froxels": int(sel.sum()),
                              "non_lambertian_share": float((classes[sel] >= FroxelClass.OUTLIER).mean())
                              if sel.any() else None}
        rows.append({"method": label, "balanced_accuracy": m.balanced_accuracy, "tpr": m.tpr, "tnr": m.tnr,
                     "balanced_accuracy_rays": m.balanced_accuracy_rays, "tp": m.tp, "fn": m.fn, "tn": m.tn,
                     "fp": m.fp, "noise_sigma": c.noise_sigma, "seconds": seconds, "per_kind": per_kind,
                     "warnings": c.warnings})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noisy", type=Path, help="capture folder of the textured, noisy render")
    ap.add_argument("--reference", type=Path, help="capture folder of the flat, clean reference render")
    ap.add_argument("--min-purity", type=float, default=0.9, help="score froxels whose majority object holds at "
                    "least this share of their rays")
    ap.add_argument("--reference-threshold", type=float, default=2.0,
                    help="τσ (8-bit display) above which a reference froxel is really view-dependent")
    ap.add_argument("--name", default="cycles_classification_cpu")
    args = ap.parse_args(argv)
    if args.noisy is None or args.reference is None:
        from .blender_lab import lab_folders

        noisy, reference = lab_folders()
    else:
        noisy, reference = args.noisy, args.reference

    materials = sidecar_materials(noisy)
    lf = read_capture(noisy)
    ref = read_capture(reference)
    if lf.labels is None:
        raise SystemExit(f"{noisy}: the capture has no object-index labels; render it with --object-index")
    # the reference borrows the noisy render's depth, so both fields have the same froxels
    ref = fw.LightField(lf.cameras, ref.color, lf.depth, labels=lf.labels, color_encoding=ref.color_encoding)

    inputs = {
        "linear EXR (sRGB-encoded for the thresholds)": lf,
        "8-bit sRGB (as a PNG)": srgb8(lf),
        "linear x 255 read as display values (the mistake)": fw.LightField(
            lf.cameras, lf.color, lf.depth, labels=lf.labels, color_encoding="srgb"),
    }
    ref_field = fw.froxelize(ref, device="cpu")
    truth = view_dependence_reference(ref_field, std_threshold=args.reference_threshold)
    results = {}
    for name, source in inputs.items():
        field = fw.froxelize(source, device="cpu")
        if not np.array_equal(field.numpy("keys"), ref_field.numpy("keys")):
            raise SystemExit("noisy and reference fields have different froxels")
        results[name] = score(field, truth, materials, args.min_purity)

    purity = ref_field.numpy("label_purity")
    major = ref_field.numpy("majority_label")
    kinds = {k: [i for i, v in materials.items() if v["kind"] == k] for k in {v["kind"] for v in materials.values()}}
    truth_stats = {k: {"froxels": int((np.isin(major, ids) & (purity >= args.min_purity)).sum()),
                       "view_dependent": int((np.isin(major, ids) & (purity >= args.min_purity) & truth).sum())}
                   for k, ids in sorted(kinds.items())}
    sidecar = json.loads((noisy / "cameras.json").read_text())
    ref_sidecar = json.loads((reference / "cameras.json").read_text())
    payload = {"machine": machine("cpu"), "noisy": str(noisy), "reference": str(reference),
               "render": sidecar.get("generator"), "reference_render": ref_sidecar.get("generator"),
               "cameras": lf.cameras.to_dict(), "froxels": ref_field.num_froxels, "rays": ref_field.num_rays,
               "min_purity": args.min_purity, "reference_threshold": args.reference_threshold,
               "truth": truth_stats, "results": results}

    lines = ["# Classification accuracy on a path-traced light field (Cycles)", "",
             f"Machine: {payload['machine']['cpu']} (CPU backend), commit {payload['machine']['commit']}.",
             f"Scene: froxwarp's lab scene, {lf.cameras.rows}x{lf.cameras.cols} cameras x {lf.width}x{lf.height} px, "
             f"rendered by `benchmarks/blender_lab.py` (noisy: {fmt(sidecar['generator'].get('samples'), 0)} "
             f"samples; reference: {fmt(ref_sidecar['generator'].get('samples'), 0)} samples, flat textures, "
             "denoised). "
             f"{ref_field.num_froxels:,} froxels, {ref_field.num_rays:,} rays.", "",
             "Ground truth: positives are froxels of glossy, metal and glass objects whose clean-reference rays "
             f"differ (paper rule at τσ = {args.reference_threshold} on the reference's display values); negatives "
             f"are all diffuse froxels; froxels whose majority object holds < {args.min_purity:.0%} of their rays "
             "are not scored. Balanced accuracy = (TPR + TNR) / 2 (0.5 = constant answer).", "",
             "Truth per kind: " + ", ".join(f"{k} {v['view_dependent']:,} of {v['froxels']:,} view-dependent"
                                             for k, v in truth_stats.items()), ""]
    for name, rows in results.items():
        lines += [f"## {name}", ""]
        lines += md_table(
            ["method", "balanced accuracy", "TPR (view-dep. found)", "TNR (diffuse kept)", "diffuse called non-lamb.",
             "σ_n used", "s"],
            [[r["method"], fmt(r["balanced_accuracy"]), fmt(r["tpr"]), fmt(r["tnr"]),
              fmt(r["per_kind"].get("diffuse", {}).get("non_lambertian_share")), fmt(r["noise_sigma"], 2),
              fmt(r["seconds"], 2)] for r in rows])
        lines.append("")
    write_result(args.name, payload, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
