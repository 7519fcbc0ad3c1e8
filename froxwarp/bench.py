"""Quick timing of the pipeline stages (what ``froxwarp bench`` prints) and access to the repository's suites.

:func:`quick_bench` times froxelize, classify, each reduction mode, rendering and the DIBR baseline on one
light field (median of repeated synchronised runs after a warm-up that compiles the kernels).
:func:`load_suite` imports a benchmark script of the repository's ``benchmarks/`` folder, which is not
installed with froxwarp: it is found next to the ``froxwarp`` package of a checkout (editable install or
the repository root on ``sys.path``).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from ._device import StageTimer, describe_machine, median_seconds

__all__ = ["load_suite", "quick_bench", "repository_benchmarks"]


def quick_bench(lightfield, *, device, repeats: int = 3, stages: StageTimer | None = None) -> dict[str, Any]:
    """Median wall seconds of each stage over ``repeats`` runs on ``device`` (see the module docstring)."""
    from .classification import classify
    from .dibr import DibrRenderer
    from .evaluate import central_camera
    from .reduction import MODES, reduce
    from .rendering import Renderer
    from .transform import froxelize, upload

    stages = stages or StageTimer(enabled=False)
    lf, dev, r = lightfield, device, repeats
    resident = upload(lf, dev)
    lf.invalid_counts()
    stages.log(f"warming up (compiles or loads the Warp kernels) on {dev} ...")
    t0 = time.perf_counter()
    field = froxelize(resident)
    cls = classify(field, assign=False)
    reduced = {m: reduce(field, m, classification=cls) for m in MODES}
    target = lf.cameras[central_camera(lf.cameras)]
    Renderer(field).render(target)
    dibr_r = DibrRenderer(lf, device=dev)
    dibr_r.render(target, exclude=[target.index])
    warmup = time.perf_counter() - t0
    seconds: dict[str, float] = {}
    with stages.progress(desc="bench", total=4 + 2 * len(MODES), unit="stage") as bar:
        seconds["froxelize"], field = median_seconds(lambda: froxelize(resident), r, dev)
        bar.update(1)
        seconds["classify"], cls = median_seconds(lambda: classify(field, assign=False), r, dev)
        bar.update(1)
        for m in MODES:
            seconds[f"reduce {m}"], reduced[m] = median_seconds(lambda m=m: reduce(field, m, classification=cls), r,
                                                                dev)
            bar.update(1)
        rend = Renderer(field)
        seconds["render full"], _ = median_seconds(lambda: rend.render(target), r, dev)
        bar.update(1)
        for m in MODES:
            rr = Renderer(reduced[m])
            rr.render(target)
            seconds[f"render {m}"], _ = median_seconds(lambda rr=rr: rr.render(target), r, dev)
            bar.update(1)
        seconds["dibr 4 views"], _ = median_seconds(lambda: dibr_r.render(target, exclude=[target.index]), r, dev)
        bar.update(1)
    return {
        "device": str(dev), "froxels": field.num_froxels, "repeats": r, "warmup_seconds": warmup,
        "seconds": seconds, "rays_per_second_froxelize": lf.num_rays / max(seconds["froxelize"], 1e-12),
        "rays_kept": {m: reduced[m].num_rays for m in MODES}, "environment": describe_machine(dev),
    }


def repository_benchmarks() -> Path | None:
    """The repository's ``benchmarks/`` package next to the imported ``froxwarp`` package, or None."""
    folder = Path(__file__).resolve().parent.parent / "benchmarks"
    return folder if (folder / "__init__.py").is_file() else None


def load_suite(name: str) -> ModuleType:
    """``benchmarks.<name>_bench`` of the repository (its parent folder goes on ``sys.path`` when needed).

    Raises ``ModuleNotFoundError`` (one line, naming the module) when froxwarp runs without the repository's
    ``benchmarks/`` or the script does not exist.
    """
    module = name if name.endswith("_bench") else f"{name}_bench"
    folder = repository_benchmarks()
    if folder is None and importlib.util.find_spec("benchmarks") is None:
        raise ModuleNotFoundError(f"benchmarks.{module} is not importable: froxwarp at {Path(__file__).parent} is "
                                  "installed without the repository's benchmarks/ folder (run from a froxwarp "
                                  "checkout: pip install -e .)")
    if folder is not None and str(folder.parent) not in sys.path:
        sys.path.insert(0, str(folder.parent))
    try:
        return importlib.import_module(f"benchmarks.{module}")
    except ModuleNotFoundError as exc:
        if exc.name not in ("benchmarks", f"benchmarks.{module}"):
            raise
        raise ModuleNotFoundError(f"benchmarks.{module} is not importable (no {module}.py in "
                                  f"{folder or 'the benchmarks package'})", name=exc.name) from None
