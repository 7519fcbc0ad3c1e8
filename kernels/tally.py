"""Whole-field summaries as device reductions: class histograms and threshold reachability.

Each thread walks a grid-stride slice of the froxels (or rays), accumulates locally and adds its totals
with one atomic per counter, so the host reads back a few int64 instead of per-froxel arrays (on a
4×4 × 1920×1200 field the numpy version of these summaries took longer than the transform itself).
"""

import warp as wp

from .classify import OUTLIER

wp.set_module_options({"enable_backward": False})

NUM_CLASSES = 4
#: Layout of :func:`class_tally`'s output.
FROXELS = 0  # [0, 4): froxels per class
RAYS = 4  # [4, 8): rays per class (``counts``)
RAYS_AFTER = 8  # [8, 12): rays per class (``counts_after``, e.g. of a reduced field)
TESTED = 12  # froxels that failed the std test and reached the z test (class >= OUTLIER)
UNREACHABLE = 13  # ... of those with 2 <= n <= z_max_rays (the z threshold cannot fire)
SMALL = 14  # froxels with 2 <= n <= z_max_rays
WELL_OBSERVED = 15  # froxels with n >= min_rays
ABOVE_STD = 16  # ... of those with sigma > std_threshold (compared in float64)
#: Threads of the grid-stride tallies: enough to fill a GPU, few enough that their atomics cost nothing.
THREADS = 16384
TALLY_SIZE = 17

tally_vec = wp.types.vector(length=TALLY_SIZE, dtype=wp.int64)


@wp.kernel
def class_tally(
    classes: wp.array(dtype=wp.int32),
    counts: wp.array(dtype=wp.int32),
    counts_after: wp.array(dtype=wp.int32),
    sigma: wp.array(dtype=wp.float32),
    num_froxels: wp.int32,
    threads: wp.int32,
    z_max_rays: wp.int32,
    min_rays: wp.int32,
    std_threshold: wp.float64,
    out: wp.array(dtype=wp.int64),
):
    """Tally of the layout above over froxels ``t, t + threads, ...`` (launch ``threads`` threads).

    ``counts_after`` / ``sigma`` may be shorter than ``num_froxels`` (empty): their counters stay 0.
    """
    t = wp.tid()
    acc = tally_vec()
    one = wp.int64(1)
    with_after = counts_after.shape[0] >= num_froxels
    with_sigma = sigma.shape[0] >= num_froxels
    for f in range(t, num_froxels, threads):
        c = classes[f]
        n = counts[f]
        acc[FROXELS + c] += one
        acc[RAYS + c] += wp.int64(n)
        if with_after:
            acc[RAYS_AFTER + c] += wp.int64(counts_after[f])
        small = n >= 2 and n <= z_max_rays
        if small:
            acc[SMALL] += one
        if c >= OUTLIER:
            acc[TESTED] += one
            if small:
                acc[UNREACHABLE] += one
        if n >= min_rays:
            acc[WELL_OBSERVED] += one
            if with_sigma:
                if wp.float64(sigma[f]) > std_threshold:
                    acc[ABOVE_STD] += one
    for k in range(TALLY_SIZE):
        if acc[k] != wp.int64(0):
            wp.atomic_add(out, k, acc[k])


@wp.kernel
def count_brighter(colors: wp.array(dtype=wp.vec3f), limit: wp.float32, threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """``out[0]`` += number of colours with a channel above ``limit`` (e.g. linear froxels past display white)."""
    t = wp.tid()
    k = wp.int64(0)
    for i in range(t, colors.shape[0], threads):
        c = colors[i]
        if wp.max(c[0], wp.max(c[1], c[2])) > limit:
            k += wp.int64(1)
    if k != wp.int64(0):
        wp.atomic_add(out, 0, k)


@wp.kernel
def count_negative(values: wp.array(dtype=wp.int32), threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """``out[0]`` += number of ``values < 0`` (e.g. synthetic rays, whose camera is −1)."""
    t = wp.tid()
    k = wp.int64(0)
    for i in range(t, values.shape[0], threads):
        if values[i] < 0:
            k += wp.int64(1)
    if k != wp.int64(0):
        wp.atomic_add(out, 0, k)


@wp.kernel
def count_priority_keys(zbuffer: wp.array(dtype=wp.uint64), threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """``out[0]`` += number of z-buffer pixels holding a priority key (bit 63 clear: a target camera's own ray;
    empty pixels and splats have it set, :mod:`froxwarp.kernels.project`). On the CPU launch one thread: a
    grid stride there reads a new cache line per element."""
    t = wp.tid()
    k = wp.int64(0)
    for i in range(t, zbuffer.shape[0], threads):
        if (zbuffer[i] >> wp.uint64(63)) == wp.uint64(0):
            k += wp.int64(1)
    if k != wp.int64(0):
        wp.atomic_add(out, 0, k)

