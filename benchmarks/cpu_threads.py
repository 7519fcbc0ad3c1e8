"""Do Warp's CPU launches release the GIL? Two host threads transforming independent light fields.

Warp's CPU kernels run single-threaded in the calling thread; if a launch releases the GIL, two Python
threads that froxelize independent frames (or light fields) use two cores. This measures it on the
machine at hand: ``froxelize`` of two uploaded light fields one after the other, then in two threads at
once (median of ``repeats``, interleaved), and the same for one bare kernel launch (a per-element kernel
over 2^24 floats). Speed-up = sequential time / threaded time (2.0 = both cores used, 1.0 = serialised).

    python -m benchmarks.cpu_threads          # → results/cpu_threads_cpu.json and .md
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import warp as wp

__all__ = ["run", "markdown", "main"]


@wp.kernel
def _busy(x: wp.array(dtype=wp.float32), rounds: int):
    i = wp.tid()
    v = x[i]
    for _ in range(rounds):
        v = wp.sin(v) * wp.float32(0.999) + wp.float32(0.001)
    x[i] = v


def _pair(fn_a: Callable[[], Any], fn_b: Callable[[], Any], repeats: int) -> dict[str, Any]:
    """Sequential vs two-thread seconds of running ``fn_a`` and ``fn_b`` (interleaved, medians)."""
    fn_a(), fn_b()  # warm-up (module loads, caches)
    seq, par = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn_a()
        fn_b()
        seq.append(time.perf_counter() - t0)
        threads = [threading.Thread(target=fn) for fn in (fn_a, fn_b)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        par.append(time.perf_counter() - t0)
    s, p = statistics.median(seq), statistics.median(par)
    return {"sequential_s": s, "two_threads_s": p, "speedup": s / p, "sequential_times_s": seq,
            "threaded_times_s": par}


def python_progress_during_launch(x: wp.array, rounds: int = 8) -> dict[str, float]:
    """Iterations per second of a pure-Python loop in this thread while another thread is inside one
    ``wp.launch``, over the rate with no launch running: about 0 if the launch holds the GIL, well above
    0 if it releases it (up to 1 with a free core; the machine's load lowers both rates alike)."""
    def spin(seconds: float, busy: threading.Event | None = None) -> float:
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds and (busy is None or busy.is_set()):
            n += 1
        return n / (time.perf_counter() - t0)

    wp.launch(_busy, dim=x.shape[0], inputs=[x, rounds], device="cpu")  # warm-up
    alone = spin(0.5)
    busy = threading.Event()
    busy.set()

    def launch() -> None:
        wp.launch(_busy, dim=x.shape[0], inputs=[x, rounds], device="cpu")
        busy.clear()

    worker = threading.Thread(target=launch)
    t0 = time.perf_counter()
    worker.start()
    time.sleep(0.05)  # let the worker enter the launch
    during = spin(60.0, busy)
    worker.join()
    return {"python_rate_alone_per_s": alone, "python_rate_during_launch_per_s": during,
            "ratio": during / alone, "launch_s": time.perf_counter() - t0}


def run(*, size: str = "9x9x256x256", repeats: int = 5) -> dict[str, Any]:
    import froxwarp as fw
    from benchmarks.common import hci_like_lightfield
    from benchmarks.harness import parse_size

    wp.init()
    rows, cols, w, _ = parse_size(size)
    lfs = [hci_like_lightfield(rows, cols, w, seed=s) for s in (0, 1)]
    res = [fw.upload(lf, "cpu") for lf in lfs]
    out: dict[str, Any] = {"size": size, "repeats": repeats, "rays_each": lfs[0].num_rays}
    out["froxelize"] = _pair(lambda: fw.froxelize(res[0]), lambda: fw.froxelize(res[1]), repeats)
    xs = [wp.array(np.random.default_rng(s).random(1 << 24, dtype=np.float32), device="cpu") for s in (0, 1)]
    out["kernel"] = _pair(lambda: wp.launch(_busy, dim=xs[0].shape[0], inputs=[xs[0], 8], device="cpu"),
                          lambda: wp.launch(_busy, dim=xs[1].shape[0], inputs=[xs[1], 8], device="cpu"), repeats)
    out["gil"] = python_progress_during_launch(xs[0])
    return out


def markdown(result: dict[str, Any], info: dict[str, Any]) -> str:
    f, k = result["froxelize"], result["kernel"]
    return "\n".join([
        f"# Two host threads on Warp's CPU backend ({info['cpu']}, {info.get('cpu_count')} cores)", "",
        f"Commit {info.get('commit')}, Warp {info['warp']}; median of {result['repeats']} interleaved runs; the machine "
        "is shared, so timings are noisy.", "",
        "| work | one after the other | two threads at once | speed-up |", "|---|---|---|---|",
        f"| `froxelize` of two uploaded HCI-style light fields ({result['size']}, {result['rays_each']:,} rays each) | "
        f"{f['sequential_s']:.3f} s | {f['two_threads_s']:.3f} s | {f['speedup']:.2f}× |",
        f"| one Warp kernel launch each (2^24 floats, 8 sin rounds) | {k['sequential_s'] * 1e3:.1f} ms | "
        f"{k['two_threads_s'] * 1e3:.1f} ms | {k['speedup']:.2f}× |", "",
        "Speed-up 2.0 would mean both cores used (the launches release the GIL); 1.0 means the threads serialise.",
        "",
        f"GIL check, independent of the speed-up: a pure-Python loop in the main thread ran at "
        f"{result['gil']['ratio']:.2f} of its rate alone while another thread was inside one "
        f"{result['gil']['launch_s']:.2f} s `wp.launch` (about 0 = the launch holds the GIL).",
    ])


def main(argv: list[str] | None = None) -> int:
    from benchmarks.common import machine, write_result

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", default="9x9x256x256")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    result = run(size=args.size, repeats=args.repeats)
    info = machine("cpu")
    jp, mp = write_result("cpu_threads_cpu", {"machine": info, **result}, markdown(result, info))
    print(markdown(result, info))
    print(f"wrote {jp} and {mp}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
