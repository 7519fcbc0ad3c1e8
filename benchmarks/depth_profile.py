"""Where estimate_depth's time goes: seconds per Warp kernel (each launch synchronised) and the whole call.

    python -m benchmarks.depth_profile DEVICE SIZE:VIEWS:AGGREGATION:BASELINE ...

``SIZE`` is ``ROWSxCOLSxWxH``; ``BASELINE`` metres builds the HCI-like analytic light field of
:func:`benchmarks.common.hci_like_lightfield` with that camera pitch (0.0055 m at 9×9 × 512²: about 4 px of
adjacent-view disparity between the box at 2 m and the background, the HCI scenes' span), ``-`` takes
:func:`benchmarks.depth_estimation.speed_lightfield` (the speed table's content). One warm-up call, one
call with every launch timed ("timed"), one plain call ("untimed": the wall time a user sees). Prints only.
"""

import collections
import sys
import time
import warnings

import warp as wp

from benchmarks import common
from benchmarks.depth_estimation import speed_lightfield
import froxwarp.depth_estimation as de


def main(argv: list[str]) -> None:
    warnings.simplefilter("ignore")
    wp.config.quiet = True
    dev = argv[0]
    for spec in argv[1:]:
        size, views, agg, base = spec.split(":")
        if base != "-":
            r, c, w, h = (int(x) for x in size.split("x"))
            lf = common.hci_like_lightfield(r, c, w, baseline=float(base))
        else:
            lf = speed_lightfield(size)
        de.estimate_depth(lf, device=dev, views=views, aggregation=agg)
        acc = collections.defaultdict(float)
        orig, orig_t = wp.launch, wp.launch_tiled

        def timed(kernel, *a, _launch=orig, **k):
            wp.synchronize()
            t = time.perf_counter()
            out = _launch(kernel, *a, **k)
            wp.synchronize()
            acc[kernel.key] += time.perf_counter() - t
            return out

        de.wp.launch = timed
        de.wp.launch_tiled = lambda kernel, *a, **k: timed(kernel, *a, _launch=orig_t, **k)
        t = time.perf_counter()
        e = de.estimate_depth(lf, device=dev, views=views, aggregation=agg)
        total = time.perf_counter() - t
        de.wp.launch, de.wp.launch_tiled = orig, orig_t
        wp.synchronize()
        t = time.perf_counter()
        e = de.estimate_depth(lf, device=dev, views=views, aggregation=agg)
        plain = time.perf_counter() - t
        print(spec, "untimed", round(plain, 3), "timed", round(total, 3), "kernels", round(sum(acc.values()), 3),
              "K", e.info["sweep"]["num_slices"], "nan", round(e.info["nan_fraction"], 3))
        for k, v in sorted(acc.items(), key=lambda x: -x[1])[:6]:
            print(f"   {k:24s} {v:7.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
