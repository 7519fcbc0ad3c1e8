"""Old against new: the timings of ``benchmarks.run --suite seed,paper`` runs of two commits, made alternately on one
machine, in one table (issue 28's check that a refactor costs no speed).

    python -m benchmarks.side_by_side --old DIR_A1,DIR_A2 --new DIR_B1,DIR_B2 --out benchmarks/results/NAME

Each DIR is one run's ``--out`` folder (``seed_comparison_cpu.json``, ``paper_cpu.json``), or the JSON of a
``benchmarks/render_cpu_time.py`` run (thread CPU time, the minimum of its repeats). A row's time is the mean over
the runs of each side of the run's median (seed: 5 interleaved repeats; paper: 3); ``new / old`` is their ratio, with
the spread of the per-run ratios (run i of new against run i of old).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def rows_of(folder: Path) -> tuple[dict[str, float], dict]:
    """{row name: seconds} of one run folder, and the machine it names."""
    out: dict[str, float] = {}
    machine = {}
    if folder.suffix == ".json":  # benchmarks/render_cpu_time.py: thread CPU time, the minimum of its repeats
        d = json.loads(folder.read_text())
        return {f"cpu time {k}": v["min_s"] for k, v in d["rows"].items()}, d.get("machine", {})
    seed = folder / "seed_comparison_cpu.json"
    if seed.exists():
        d = json.loads(seed.read_text())
        machine = d["machine"]
        for scene in d["scenes"]:
            name = f"seed {scene['scene']} {scene['size']}"
            for kind in ("transform", "render"):
                for row, v in scene[kind].items():
                    if not row.startswith("seed design"):
                        out[f"{name}: {kind}, {row}"] = v["median_s"]
    paper = folder / "paper_cpu.json"
    if paper.exists():
        d = json.loads(paper.read_text())
        machine = machine or d["machine"]
        out["paper: froxelize"] = d["froxelize_s"]
        out["paper: classify"] = d["classify_s"]
        for field, v in d["fields"].items():
            if v.get("reduce_s"):
                out[f"paper: reduce {field}"] = v["reduce_s"]
            out[f"paper: render {field}, original view"] = v["render_original_s"]
            out[f"paper: render {field}, novel view"] = v["render_novel_s"]
    return out, machine


def compare(old: list[Path], new: list[Path]) -> dict:
    olds = [rows_of(p) for p in old]
    news = [rows_of(p) for p in new]
    names = [k for k in olds[0][0] if all(k in r for r, _ in olds + news)]
    table = []
    for k in names:
        o = np.array([r[k] for r, _ in olds])
        n = np.array([r[k] for r, _ in news])
        per_run = n[: min(len(n), len(o))] / o[: min(len(n), len(o))]
        table.append({"row": k, "old_s": o.tolist(), "new_s": n.tolist(), "ratio": float(n.mean() / o.mean()),
                      "ratio_min": float(per_run.min()), "ratio_max": float(per_run.max())})
    return {"old": {"runs": [str(p) for p in old], "machine": olds[0][1]},
            "new": {"runs": [str(p) for p in new], "machine": news[0][1]}, "rows": table}


def markdown(result: dict) -> str:
    om, nm = result["old"]["machine"], result["new"]["machine"]
    lines = [f"# Side by side: {om.get('commit')} (old) against {nm.get('commit')} (new), {nm.get('cpu')} "
             f"({nm.get('cpu_count')} cores), Warp {nm.get('warp')}", "",
             f"`benchmarks.run --device cpu --suite seed,paper`, {len(result['old']['runs'])} runs of each, old and new "
             "alternately on this machine (shared with other jobs); a row's time is the mean of the runs' medians, "
             "`new / old` their ratio (in brackets the per-run ratios' range).", "",
             "| row | old ms | new ms | new / old |", "|---|---:|---:|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['row']} | {np.mean(r['old_s']) * 1e3:.1f} | {np.mean(r['new_s']) * 1e3:.1f} | "
                     f"{r['ratio']:.3f} ({r['ratio_min']:.3f}–{r['ratio_max']:.3f}) |")
    render = [r["ratio"] for r in result["rows"] if "render" in r["row"] or r["row"].startswith("cpu time")]
    lines += ["", f"Render rows: {len(render)}, geometric mean of new / old {float(np.exp(np.mean(np.log(render)))):.3f}, "
              f"largest {max(render):.3f}, smallest {min(render):.3f}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="comma list of run folders of the old commit")
    ap.add_argument("--new", required=True, help="comma list of run folders of the new commit")
    ap.add_argument("--out", required=True, help="results path without suffix (.json and .md are written)")
    args = ap.parse_args(argv)
    result = compare([Path(p) for p in args.old.split(",")], [Path(p) for p in args.new.split(",")])
    Path(args.out + ".json").write_text(json.dumps(result, indent=1) + "\n")
    Path(args.out + ".md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
