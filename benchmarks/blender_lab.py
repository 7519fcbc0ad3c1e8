"""Render the Cycles lab scene (froxwarp.capture.lab_scene) twice and print the two capture folders.

* ``noisy``: textured, few samples, not denoised — the input a classifier sees;
* ``reference``: the same geometry, camera array and object indices, textures flat (their mean colours),
  many samples, denoised — what still differs between the rays of one scene point is view-dependent
  shading only (the truth for ``view_dependence_reference``).

Needs the PyPI ``bpy`` module (``pip install bpy``, not a froxwarp dependency). A variant whose folder
already holds a ``cameras.json`` is not rendered again (``--force`` re-renders). Each variant renders in
its own subprocess (building a scene resets Blender's file). Usage::

    python -m benchmarks.blender_lab                       # cache: ~/.cache/froxwarp/blender/
    python -m benchmarks.blender_lab --out DIR --rows 4 --cols 4 --width 200 --height 125

Prints one line per variant, ``noisy DIR`` and ``reference DIR``, after the progress lines.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

__all__ = ["DEFAULTS", "render_variant", "lab_folders", "main"]

DEFAULTS = {
    "rows": 4, "cols": 4, "baseline": 0.05, "hfov_deg": 50.0, "width": 200, "height": 125,
    "noisy_samples": 64, "reference_samples": 1024,
}


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "froxwarp" / "blender"


def render_variant(variant: str, out: str | os.PathLike, *, rows: int, cols: int, baseline: float,
                   hfov_deg: float, width: int, height: int, samples: int) -> str:
    """Build the lab scene (``variant`` ``noisy`` or ``reference``) in this process and capture it.

    Returns the sidecar path. Replaces whatever Blender file this process has loaded.
    """
    from froxwarp.capture.blender import capture
    from froxwarp.capture.lab_scene import build_lab_scene

    if variant not in ("noisy", "reference"):
        raise ValueError(f"variant must be 'noisy' or 'reference', got {variant!r}")
    flat = variant == "reference"
    scene = build_lab_scene(flat=flat)
    return capture(scene, rows=rows, cols=cols, baseline=baseline, hfov_deg=hfov_deg, width=width,
                   height=height, samples=samples, object_index=True, denoise=flat, out=out, overwrite=True)


def lab_folders(out: str | os.PathLike | None = None, *, force: bool = False, **settings) -> dict[str, Path]:
    """The noisy and reference capture folders, rendering (in subprocesses) whichever is missing."""
    cfg = dict(DEFAULTS, **settings)
    root = Path(out) if out is not None else _cache_root()
    tag = f"lab_{cfg['rows']}x{cfg['cols']}_{cfg['width']}x{cfg['height']}"
    folders = {
        "noisy": root / f"{tag}_noisy_{cfg['noisy_samples']}spp",
        "reference": root / f"{tag}_reference_{cfg['reference_samples']}spp_denoised",
    }
    for variant, folder in folders.items():
        if (folder / "cameras.json").is_file() and not force:
            print(f"[blender_lab] {variant}: cached in {folder}", file=sys.stderr, flush=True)
            continue
        samples = cfg["noisy_samples" if variant == "noisy" else "reference_samples"]
        args = {k: cfg[k] for k in ("rows", "cols", "baseline", "hfov_deg", "width", "height")}
        code = (
            "import json, sys; from benchmarks.blender_lab import render_variant; "
            f"render_variant({variant!r}, {str(folder)!r}, samples={samples}, **json.loads(sys.argv[1]))"
        )
        print(f"[blender_lab] rendering {variant} ({samples} spp) into {folder}", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-c", code, json.dumps(args)], check=True,
                       cwd=Path(__file__).resolve().parents[1])
        meta = json.loads((folder / "cameras.json").read_text())["generator"]
        print(f"[blender_lab] {variant}: {meta['seconds']} s ({meta['seconds_per_view']} s per view)",
              file=sys.stderr, flush=True)
    return folders


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", help="cache folder (default ~/.cache/froxwarp/blender)")
    p.add_argument("--force", action="store_true", help="render again even if cached")
    for key, value in DEFAULTS.items():
        p.add_argument("--" + key.replace("_", "-"), type=type(value), default=value)
    ns = vars(p.parse_args(argv))
    out, force = ns.pop("out"), ns.pop("force")
    for variant, folder in lab_folders(out, force=force, **ns).items():
        print(variant, folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
