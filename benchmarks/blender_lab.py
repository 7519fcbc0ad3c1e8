"""Render variants of the Cycles lab scene (froxwarp.capture.lab_scene) and print their capture folders.

Every variant has the same camera array, geometry, object indices and per-camera seeds (Cycles seed =
view number), so depth and labels are identical across variants and only the colour differs:

==============  ===========================  =======  ================  =============================================
variant         scene                        samples  denoise           folder (``lab_{rows}x{cols}_{W}x{H}_`` + ...)
==============  ===========================  =======  ================  =============================================
``noisy``       textured                     64       no                ``noisy_64spp``
``reference``   flat textures (mean colour)  1024     OpenImageDenoise  ``reference_1024spp_denoised``
``noisy256``    textured                     256      no                ``noisy_256spp``
``denoised64``  textured                     64       OpenImageDenoise  ``textured_64spp_denoised``
``clean``       textured                     1024     OpenImageDenoise  ``textured_1024spp_denoised``
==============  ===========================  =======  ================  =============================================

* ``noisy`` is the input a classifier sees; ``reference`` is the truth for ``view_dependence_reference``
  (what still differs between the rays of one scene point is view-dependent shading only);
* ``noisy256``, ``denoised64`` and ``clean`` separate path-tracing noise from texture: the same textured
  scene with less noise (4× the samples), with the noise denoised away, and (nearly) noise-free.

``--scene room`` / ``--scene texture`` render the same variants of :mod:`froxwarp.capture.cycles_scenes`' scenes
(a textured diffuse room with glossy, metal and glass objects; fine texture, every material diffuse) into
folders named ``room_...`` / ``texture_...``.

A folder is named by the scene (``noisy``/``textured`` = textured without/with denoising, ``reference`` =
flat), its samples and ``_denoised``, so changing a variant's samples (``--noisy256-samples 512``) gives
another folder. Needs the PyPI ``bpy`` module (``pip install bpy``, not a froxwarp dependency), in this
interpreter or in the one ``$FROXWARP_BPY_PYTHON`` names (a separate environment: bpy pins numpy 1.26). A variant
whose folder already holds a ``cameras.json`` is not rendered again (``--force`` re-renders). Each
variant renders in its own subprocess (building a scene resets Blender's file). Usage::

    python -m benchmarks.blender_lab                       # noisy + reference; cache ~/.cache/froxwarp/blender/
    python -m benchmarks.blender_lab --variants noisy,reference,noisy256,denoised64,clean --check
    python -m benchmarks.blender_lab --out DIR --rows 4 --cols 4 --width 200 --height 125

Prints one line per variant, ``VARIANT DIR``, after the progress lines (stderr); ``--check`` then
compares each variant's depth and labels with the ``noisy`` variant's. From Python::

    from benchmarks.blender_lab import lab_folders, lab_folder
    noisy, reference = lab_folders()       # renders whichever is missing
    clean = lab_folder("clean")            # any variant of VARIANTS
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

__all__ = ["DEFAULTS", "SCENE_NAMES", "VARIANTS", "LabFolders", "render_variant", "variant_folder", "lab_folder",
           "lab_variant_folders", "lab_folders", "compare_geometry", "main"]


class _Variant(NamedTuple):
    flat: bool       # flat textures (their mean colours) instead of the procedural ones
    denoise: bool    # OpenImageDenoise on the colour
    samples_key: str  # the DEFAULTS / settings key of its samples per pixel
    description: str


#: variant name → how it is rendered (the geometry, cameras, seeds and labels are shared by all).
VARIANTS: dict[str, _Variant] = {
    "noisy": _Variant(False, False, "noisy_samples", "textured, not denoised"),
    "reference": _Variant(True, True, "reference_samples", "flat textures, denoised"),
    "noisy256": _Variant(False, False, "noisy256_samples", "textured, not denoised"),
    "denoised64": _Variant(False, True, "denoised64_samples", "textured, denoised"),
    "clean": _Variant(False, True, "clean_samples", "textured, denoised"),
}

DEFAULTS = {
    "scene": "lab",
    "rows": 4, "cols": 4, "baseline": 0.05, "hfov_deg": 50.0, "width": 200, "height": 125,
    "noisy_samples": 64, "reference_samples": 1024,
    "noisy256_samples": 256, "denoised64_samples": 64, "clean_samples": 1024,
}
_GEOMETRY = ("rows", "cols", "baseline", "hfov_deg", "width", "height")
#: scene names: ``lab`` (froxwarp.capture.lab_scene), ``room`` and ``texture`` (froxwarp.capture.cycles_scenes).
SCENE_NAMES = ("lab", "room", "texture")


class LabFolders(NamedTuple):
    """What :func:`lab_folders` returns: unpacks as ``noisy, reference``."""
    noisy: Path
    reference: Path


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "froxwarp" / "blender"


def _spec(variant: str) -> _Variant:
    try:
        return VARIANTS[variant]
    except KeyError:
        raise ValueError(f"unknown lab variant {variant!r}; use one of {', '.join(VARIANTS)}") from None


def _settings(settings: dict) -> dict:
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown lab settings {sorted(unknown)}; known: {', '.join(DEFAULTS)}")
    return dict(DEFAULTS, **settings)


def render_variant(variant: str, out: str | os.PathLike, *, rows: int, cols: int, baseline: float,
                   hfov_deg: float, width: int, height: int, samples: int, scene: str = "lab") -> str:
    """Build ``scene`` (of :data:`SCENE_NAMES`) for ``variant`` (a key of :data:`VARIANTS`) in this process and
    capture it.

    Returns the sidecar path. Replaces whatever Blender file this process has loaded. Seeds are the
    capture's default (Cycles seed = view number), the same for every variant.
    """
    from froxwarp.capture.blender import capture
    from froxwarp.capture.cycles_scenes import SCENES
    from froxwarp.capture.lab_scene import build_lab_scene

    spec = _spec(variant)
    builders = dict(SCENES, lab=build_lab_scene)
    if scene not in builders:
        raise ValueError(f"unknown scene {scene!r}; use one of {', '.join(SCENE_NAMES)}")
    built = builders[scene](flat=spec.flat)
    return capture(built, rows=rows, cols=cols, baseline=baseline, hfov_deg=hfov_deg, width=width,
                   height=height, samples=samples, object_index=True, denoise=spec.denoise, out=out,
                   overwrite=True)


def variant_folder(variant: str, out: str | os.PathLike | None = None, **settings) -> Path:
    """The capture folder of ``variant`` (without rendering anything)."""
    spec, cfg = _spec(variant), _settings(settings)
    root = Path(out) if out is not None else _cache_root()
    if cfg["scene"] not in SCENE_NAMES:
        raise ValueError(f"unknown scene {cfg['scene']!r}; use one of {', '.join(SCENE_NAMES)}")
    tag = f"{cfg['scene']}_{cfg['rows']}x{cfg['cols']}_{cfg['width']}x{cfg['height']}"
    scene = "reference" if spec.flat else ("textured" if spec.denoise else "noisy")
    return root / f"{tag}_{scene}_{cfg[spec.samples_key]}spp{'_denoised' if spec.denoise else ''}"


def lab_folder(variant: str, out: str | os.PathLike | None = None, *, force: bool = False,
               **settings) -> Path:
    """The capture folder of ``variant`` (a key of :data:`VARIANTS`), rendered (in a subprocess) if missing."""
    spec, cfg = _spec(variant), _settings(settings)
    folder = variant_folder(variant, out, **settings)
    if (folder / "cameras.json").is_file() and not force:
        print(f"[blender_lab] {variant}: cached in {folder}", file=sys.stderr, flush=True)
        return folder
    samples = cfg[spec.samples_key]
    args = {k: cfg[k] for k in (*_GEOMETRY, "scene")}
    code = (
        "import json, sys; from benchmarks.blender_lab import render_variant; "
        f"render_variant({variant!r}, {str(folder)!r}, samples={samples}, **json.loads(sys.argv[1]))"
    )
    print(f"[blender_lab] rendering {variant} ({spec.description}, {samples} spp) into {folder}",
          file=sys.stderr, flush=True)
    from froxwarp.capture.hci_scenes import bpy_python  # this interpreter, or $FROXWARP_BPY_PYTHON's

    subprocess.run([bpy_python(), "-c", code, json.dumps(args)], check=True,
                   cwd=Path(__file__).resolve().parents[1])
    meta = json.loads((folder / "cameras.json").read_text())["generator"]
    print(f"[blender_lab] {variant}: {meta['seconds']} s ({meta['seconds_per_view']} s per view)",
          file=sys.stderr, flush=True)
    return folder


def lab_variant_folders(variants=("noisy", "reference"), out: str | os.PathLike | None = None, *,
                        force: bool = False, **settings) -> dict[str, Path]:
    """``{variant: folder}`` for the named variants, in order, rendering whichever is missing."""
    for v in variants:
        _spec(v)  # all names checked before anything renders
    return {v: lab_folder(v, out, force=force, **settings) for v in variants}


def lab_folders(out: str | os.PathLike | None = None, *, force: bool = False, **settings) -> LabFolders:
    """The ``(noisy, reference)`` capture folders, rendering (in subprocesses) whichever is missing."""
    f = lab_variant_folders(("noisy", "reference"), out, force=force, **settings)
    return LabFolders(f["noisy"], f["reference"])


def compare_geometry(folder: str | os.PathLike, base: str | os.PathLike) -> dict:
    """Depth and labels of capture ``folder`` against ``base`` (both read with ``read_capture``).

    Returns ``max_abs_depth_diff_m`` (over rays finite in both), ``finite_masks_equal``,
    ``labels_equal``, ``rays`` and ``invalid_rays``.
    """
    import numpy as np

    from froxwarp.io import read_capture

    a, b = read_capture(folder), read_capture(base)
    if a.depth.shape != b.depth.shape:
        return {"shape": list(a.depth.shape), "base_shape": list(b.depth.shape), "labels_equal": False}
    fa, fb = np.isfinite(a.depth), np.isfinite(b.depth)
    both = fa & fb
    ddepth = float(np.max(np.abs(a.depth[both] - b.depth[both]))) if both.any() else 0.0
    labels_equal = (a.labels is not None and b.labels is not None
                    and a.labels.shape == b.labels.shape and bool(np.array_equal(a.labels, b.labels)))
    return {"rays": int(a.num_rays), "invalid_rays": int(a.num_invalid_rays),
            "max_abs_depth_diff_m": ddepth, "finite_masks_equal": bool(np.array_equal(fa, fb)),
            "labels_equal": labels_equal}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", help="cache folder (default ~/.cache/froxwarp/blender)")
    p.add_argument("--force", action="store_true", help="render again even if cached")
    p.add_argument("--variants", default="noisy,reference",
                   help=f"comma-separated variants to render/print (of {', '.join(VARIANTS)}; default noisy,reference)")
    p.add_argument("--check", action="store_true",
                   help="afterwards compare each variant's depth and labels with the noisy variant's")
    for key, value in DEFAULTS.items():
        p.add_argument("--" + key.replace("_", "-"), type=type(value), default=value)
    ns = vars(p.parse_args(argv))
    out, force, check = ns.pop("out"), ns.pop("force"), ns.pop("check")
    variants = [v.strip() for v in ns.pop("variants").split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants:
        p.error(f"--variants: unknown {bad or 'empty list'}; use any of {', '.join(VARIANTS)}")
    folders = lab_variant_folders(variants, out, force=force, **ns)
    for variant, folder in folders.items():
        print(variant, folder)
    if check:
        base = folders["noisy"] if "noisy" in folders else lab_folder("noisy", out, **ns)
        for variant, folder in folders.items():
            if folder != base:
                print(f"check {variant} vs noisy: {json.dumps(compare_geometry(folder, base))}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
