"""Temporal analysis per scene point (host: :mod:`froxwarp.temporal`).

A *scene point* is a spatial froxel cell (i, j, k); its froxels in different time slices t share the key
bits 0..53 (:mod:`froxwarp.kernels.keys`). Keys sort time slice first, so a point's froxels are grouped by
radix-sorting the *rotated* key ``(spatial bits << T_BITS) | t`` (unique per froxel, so the order is the
same on every device and run), marking where the spatial part changes and scanning the marks.

Per point (one thread) the lambertian representative of each time slice is the mean colour of its
non-outlier rays on the 8-bit display scale. Slices are compared within a trigger phase φ = t mod
subdivisions (the same cameras in every frame: with sub-framed capture, slices of different phases hold
different cameras, whose parallax and view dependence are no change in time). With ``m_t`` the means of
the usable slices (at least ``min_rays`` such rays, ``n_t`` of them) of the phases with at least
``min_slices`` usable slices, ``m̄_φ`` their phase means and ν = Σ_φ (T_φ − 1), the point is **changing**
when, in any channel::

    Σ_φ Σ_t (m_t − m̄_φ)² / ν  >  τ² + max(σ_n², s_w²) · mean_t(1 / n_t) · χ²_ν(1 − α/3) / ν

A point is also **changing** when its *occupancy* changes (``occupancy`` on, the default): some trigger phase
sees it in some frames of the field but not in all (it appears, vanishes, or is occluded for a while — what
cannot be told apart from the froxels alone, and what a store-once reduction must not flatten).

where s_w² is the pooled within-slice variance (what a static point's slice means scatter by, together
with the sensor noise σ_n) and τ the temporal tolerance (8-bit levels). All sums are float64, each thread
reads only its own froxels: results are identical run to run and on every device.
"""

from typing import Any

import warp as wp

from .classify import LAMBERTIAN, NON_LAMBERTIAN, OUTLIER, chi2_ratio, moments
from .display import Display
from .keys import IJ_BITS, K_BITS, T_BITS, T_LIMIT

wp.set_module_options({"enable_backward": False})

#: Per-point temporal states: the first two are undetermined (and say why).
TOO_FEW_SLICES = wp.constant(0)  # seen in fewer than min_slices time slices
TOO_FEW_RAYS = wp.constant(1)  # fewer than min_slices of its slices have min_rays usable rays
STATIC = wp.constant(2)
CHANGING = wp.constant(3)
NUM_STATES = 4

#: Per-point reasons of a change (bit flags of ``point_flags``).
COLOR_CHANGED = wp.constant(1)
OCCUPANCY_CHANGED = wp.constant(2)

#: Per-froxel classes of the paper's fig. 9 (the froxel's surface class × its point's temporal state).
UNDETERMINED = wp.constant(0)
LAMBERTIAN_STATIC = wp.constant(1)
LAMBERTIAN_CHANGING = wp.constant(2)
NON_LAMBERTIAN_STATIC = wp.constant(3)
NON_LAMBERTIAN_CHANGING = wp.constant(4)
NUM_CLASSES = 5

_SPATIAL_BITS = K_BITS + 2 * IJ_BITS
_SPATIAL_MASK = wp.constant(wp.uint64((1 << _SPATIAL_BITS) - 1))
_T_SHIFT = wp.constant(wp.uint64(_SPATIAL_BITS))
_ROTATE = wp.constant(wp.uint64(T_BITS))
_T_MASK = wp.constant(wp.int64(T_LIMIT))


@wp.struct
class TemporalParams:
    tau2: wp.float64  # τ², 8-bit levels²
    noise_var: wp.float64  # σ_n², 8-bit levels²
    z_alpha: wp.float64  # Φ⁻¹(1 − α/3)
    min_rays: wp.int32
    min_slices: wp.int32
    subdivisions: wp.int32  # time slices per frame (trigger phases)
    frames: wp.int32  # frames of the field (time slices per phase)
    occupancy: wp.int32  # 1: a point absent from some frames of a phase that sees it is changing


@wp.kernel
def rotated_keys(keys: wp.array(dtype=wp.uint64), sort_keys: wp.array(dtype=wp.int64), order: wp.array(dtype=wp.int32)):
    """sort_keys[f] = (spatial bits of keys[f]) << T_BITS | t (sorts by point, then time); order[f] = f."""
    f = wp.tid()
    key = keys[f]
    sort_keys[f] = wp.int64(((key & _SPATIAL_MASK) << _ROTATE) | (key >> _T_SHIFT))
    order[f] = f


@wp.kernel
def point_marks(sort_keys: wp.array(dtype=wp.int64), marks: wp.array(dtype=wp.int32)):
    """marks[p] = 1 where sorted position p starts a new scene point."""
    p = wp.tid()
    mark = 1
    if p > 0 and (sort_keys[p] >> wp.int64(T_BITS)) == (sort_keys[p - 1] >> wp.int64(T_BITS)):
        mark = 0
    marks[p] = mark


@wp.kernel
def scatter_points(
    marks: wp.array(dtype=wp.int32),
    point_ids: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    point_begin: wp.array(dtype=wp.int32),
    froxel_point: wp.array(dtype=wp.int32),
):
    """From the inclusive scan of the marks: each froxel's point, each point's first sorted position."""
    p = wp.tid()
    n = marks.shape[0]
    pid = point_ids[p] - 1
    froxel_point[order[p]] = pid
    if marks[p] == 1:
        point_begin[pid] = p
    if p == n - 1:
        point_begin[pid + 1] = n


@wp.func
def slice_phase(sort_key: wp.int64, subdivisions: wp.int32) -> wp.int32:
    """Trigger phase (sub-frame) of a sorted froxel: its time slice t modulo the subdivisions."""
    return wp.int32(sort_key & _T_MASK) % subdivisions


@wp.kernel
def froxel_moments(
    offsets: wp.array(dtype=wp.int32),
    ray_color: wp.array2d(dtype=Any),
    display: Display,
    ray_outlier: wp.array(dtype=wp.uint8),
    means: wp.array(dtype=wp.vec3d),
    variances: wp.array(dtype=wp.vec3d),
    used_rays: wp.array(dtype=wp.int32),
):
    """Per froxel: mean and population variance per channel (display scale) of its non-outlier rays, and how
    many: what :func:`classify_points` compares, computed once per froxel (a point's thread would read each
    of its froxels' rays in both passes over its trigger phases, from far-apart CSR segments)."""
    f = wp.tid()
    mean, var, m = moments(ray_color, offsets[f], offsets[f + 1], display, ray_outlier, True)
    means[f] = mean
    variances[f] = var
    used_rays[f] = m


@wp.kernel
def classify_points(
    point_begin: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    sort_keys: wp.array(dtype=wp.int64),
    means: wp.array(dtype=wp.vec3d),
    variances: wp.array(dtype=wp.vec3d),
    used_rays: wp.array(dtype=wp.int32),
    params: TemporalParams,
    point_state: wp.array(dtype=wp.int32),
    point_slices: wp.array(dtype=wp.int32),
    point_change: wp.array(dtype=wp.float32),
    point_flags: wp.array(dtype=wp.int32),
):
    """Per point: state (TOO_FEW_SLICES … CHANGING), slices used, RMS change of the slice means (8-bit),
    and why it changes (COLOR_CHANGED | OCCUPANCY_CHANGED).

    Slice means are compared within each trigger phase (the same cameras, frame after frame), pooled over
    the phases that have at least ``min_slices`` usable slices."""
    pt = wp.tid()
    first = point_begin[pt]
    last = point_begin[pt + 1]
    seen_enough = wp.bool(False)
    occupancy_changed = wp.bool(False)
    used = wp.int32(0)
    dof_sum = wp.int32(0)
    inv_n = wp.float64(0.0)
    within = wp.vec3d()
    within_rays = wp.int32(0)
    between = wp.vec3d()
    for phase in range(params.subdivisions):
        seen = wp.int32(0)
        used_ph = wp.int32(0)
        total = wp.vec3d()
        inv_n_ph = wp.float64(0.0)
        within_ph = wp.vec3d()
        rays_ph = wp.int32(0)
        for p in range(first, last):
            if slice_phase(sort_keys[p], params.subdivisions) == phase:
                seen += 1
                f = order[p]
                mean = means[f]
                var = variances[f]
                m = used_rays[f]
                if m >= params.min_rays:
                    used_ph += 1
                    total += mean
                    inv_n_ph += wp.float64(1.0) / wp.float64(m)
                    within_ph += var * wp.float64(m)
                    rays_ph += m
        if seen >= params.min_slices:
            seen_enough = True
        if seen > 0 and seen < params.frames:
            occupancy_changed = True
        if used_ph >= params.min_slices:
            centre = total / wp.float64(used_ph)
            for p in range(first, last):
                if slice_phase(sort_keys[p], params.subdivisions) == phase:
                    f = order[p]
                    mean = means[f]
                    m = used_rays[f]
                    if m >= params.min_rays:
                        d = mean - centre
                        between += wp.cw_mul(d, d)
            used += used_ph
            dof_sum += used_ph - 1
            inv_n += inv_n_ph
            within += within_ph
            within_rays += rays_ph
    point_slices[pt] = used
    point_change[pt] = wp.float32(0.0)
    flags = wp.int32(0)
    if params.occupancy != 0 and params.frames >= params.min_slices and occupancy_changed:
        flags = OCCUPANCY_CHANGED
    point_flags[pt] = flags
    if flags == 0 and not seen_enough:
        point_state[pt] = TOO_FEW_SLICES
        return
    if flags == 0 and dof_sum == 0:
        point_state[pt] = TOO_FEW_RAYS
        return
    if dof_sum == 0:
        point_state[pt] = CHANGING
        return
    dof = wp.float64(dof_sum)
    between = between / dof
    s_w = wp.vec3d()
    if within_rays > used:
        s_w = within / wp.float64(within_rays - used)
    allowance = inv_n / wp.float64(used) * chi2_ratio(dof, params.z_alpha)
    state = STATIC
    if flags != 0:
        state = CHANGING
    worst = wp.float64(0.0)
    for c in range(3):
        worst = wp.max(worst, between[c])
        if between[c] > params.tau2 + wp.max(params.noise_var, s_w[c]) * allowance:
            state = CHANGING
            flags = flags | COLOR_CHANGED
    point_state[pt] = state
    point_flags[pt] = flags
    point_change[pt] = wp.float32(wp.sqrt(worst))


@wp.kernel
def froxel_classes(
    froxel_point: wp.array(dtype=wp.int32),
    point_state: wp.array(dtype=wp.int32),
    classes: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.int32),
):
    """Fig. 9 class of each froxel: its surface class (outlier counts as lambertian) × its point's state."""
    f = wp.tid()
    state = point_state[froxel_point[f]]
    cls = classes[f]
    result = UNDETERMINED
    if state == STATIC or state == CHANGING:
        changing = 0
        if state == CHANGING:
            changing = 1
        if cls == LAMBERTIAN or cls == OUTLIER:
            result = LAMBERTIAN_STATIC + changing
        elif cls == NON_LAMBERTIAN:
            result = NON_LAMBERTIAN_STATIC + changing
    out[f] = result


#: Bins of :func:`histogram` (class and state values are below it).
HISTOGRAM_BINS = 8
_bins_vec = wp.types.vector(length=HISTOGRAM_BINS, dtype=wp.int64)


@wp.kernel
def histogram(values: wp.array(dtype=wp.int32), threads: wp.int32, out: wp.array(dtype=wp.int64)):
    """``out[v] +=`` the count of each value v < :data:`HISTOGRAM_BINS` among ``values[t], values[t + threads],
    …`` (launch ``threads`` threads): local counts, one integer atomic per bin and thread — exact and
    order-free (one atomic per value into a handful of bins serialises on CUDA: docs/DEVELOPING.md)."""
    t = wp.tid()
    acc = _bins_vec()
    for i in range(t, values.shape[0], threads):
        acc[values[i]] += wp.int64(1)
    for k in range(HISTOGRAM_BINS):
        if acc[k] != wp.int64(0):
            wp.atomic_add(out, k, acc[k])
