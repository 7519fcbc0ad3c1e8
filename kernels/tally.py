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

_singles_vec = wp.types.vector(length=5, dtype=wp.int64)  # TESTED … ABOVE_STD


@wp.func
def _by_class(c: wp.int32, value: wp.int64, acc: wp.vec4l) -> wp.vec4l:
    """``acc`` with ``value`` added to entry ``c`` (0 … 3), branch by branch: a runtime index into a
    thread-local vector puts the whole vector in local memory on CUDA (slow read-modify-writes)."""
    out = acc
    if c == 0:
        out = wp.vec4l(acc[0] + value, acc[1], acc[2], acc[3])
    elif c == 1:
        out = wp.vec4l(acc[0], acc[1] + value, acc[2], acc[3])
    elif c == 2:
        out = wp.vec4l(acc[0], acc[1], acc[2] + value, acc[3])
    else:
        out = wp.vec4l(acc[0], acc[1], acc[2], acc[3] + value)
    return out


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
    froxels = wp.vec4l()
    rays = wp.vec4l()
    rays_after = wp.vec4l()
    tested = wp.int64(0)
    unreachable = wp.int64(0)
    small_n = wp.int64(0)
    well = wp.int64(0)
    above = wp.int64(0)
    one = wp.int64(1)
    with_after = counts_after.shape[0] >= num_froxels
    with_sigma = sigma.shape[0] >= num_froxels
    for f in range(t, num_froxels, threads):
        c = classes[f]
        n = counts[f]
        froxels = _by_class(c, one, froxels)
        rays = _by_class(c, wp.int64(n), rays)
        if with_after:
            rays_after = _by_class(c, wp.int64(counts_after[f]), rays_after)
        small = n >= 2 and n <= z_max_rays
        if small:
            small_n += one
        if c >= OUTLIER:
            tested += one
            if small:
                unreachable += one
        if n >= min_rays:
            well += one
            if with_sigma:
                if wp.float64(sigma[f]) > std_threshold:
                    above += one
    for k in range(NUM_CLASSES):
        if froxels[k] != wp.int64(0):
            wp.atomic_add(out, FROXELS + k, froxels[k])
        if rays[k] != wp.int64(0):
            wp.atomic_add(out, RAYS + k, rays[k])
        if rays_after[k] != wp.int64(0):
            wp.atomic_add(out, RAYS_AFTER + k, rays_after[k])
    singles = _singles_vec(tested, unreachable, small_n, well, above)
    for k in range(5):
        if singles[k] != wp.int64(0):
            wp.atomic_add(out, TESTED + k, singles[k])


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

