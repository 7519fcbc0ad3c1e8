"""Open-addressing hash table of uint64 froxel keys (linear probing, atomic CAS).

The table has a power-of-two capacity; an empty slot holds ``EMPTY_KEY`` (all ones, never a valid
key). The home slot is **locality preserving**: every lateral cell (i, j) owns a group of ``2^g`` lines
of 8 slots (64 bytes each) at group ``i + j · pitch`` (modulo the table), and its depth / time slices
hash within that group, spilling into the next lines by linear probing. ``g`` grows with the table, so
scenes with many depth slices per cell (noisy or volumetric depth) spread out when the table grows. One camera's rays arrive in row-major pixel
order, so they walk the table almost sequentially instead of missing the cache on every insert
(measured on one CPU core: 41 → 12 ns per ray for a 4×4 × 1920×1200 light field). Insertion is bounded: a ray that finds no slot within ``max_probes`` is counted as a failure
and the host grows the table and inserts again, so no ray is ever dropped.
"""

import warp as wp

from .keys import EMPTY_KEY, RANGE_KEY, RasterParams, ray_key, ray_of_thread

wp.set_module_options({"enable_backward": False})

_M1 = wp.constant(wp.uint64(0xBF58476D1CE4E5B9))
_M2 = wp.constant(wp.uint64(0x94D049BB133111EB))
_LINE_BITS = wp.constant(wp.uint64(3))
_FIELD19 = wp.constant(wp.uint64((1 << 19) - 1))
_K_MASK = wp.constant(wp.uint64((1 << 16) - 1))


@wp.func
def mix64(x: wp.uint64) -> wp.uint64:
    """splitmix64 finaliser (a bijection of uint64)."""
    x = x ^ (x >> wp.uint64(30))
    x = x * _M1
    x = x ^ (x >> wp.uint64(27))
    x = x * _M2
    return x ^ (x >> wp.uint64(31))


@wp.func
def home_slot(key: wp.uint64, pitch: wp.uint64, group_bits: wp.uint64, mask: wp.uint64) -> wp.uint64:
    """First slot probed for ``key``: group (i + j · pitch), line and slot within it by hashing (k, t)."""
    i = (key >> wp.uint64(16)) & _FIELD19
    j = (key >> wp.uint64(35)) & _FIELD19
    h = mix64((key & _K_MASK) | ((key >> wp.uint64(54)) << wp.uint64(16)))
    group = i + j * pitch
    line = (group << group_bits) | ((h >> wp.uint64(3)) & ((wp.uint64(1) << group_bits) - wp.uint64(1)))
    return ((line << _LINE_BITS) | (h & wp.uint64(7))) & mask


@wp.kernel
def insert_rays(
    depth: wp.array(dtype=wp.float32),
    params: RasterParams,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    camera_time: wp.array(dtype=wp.int32),
    table: wp.array(dtype=wp.uint64),
    pitch: wp.uint64,
    group_bits: wp.uint64,
    mask: wp.uint64,
    max_probes: wp.int32,
    slot_counts: wp.array(dtype=wp.int32),
    ray_slot: wp.array(dtype=wp.int32),
    ray_rank: wp.array(dtype=wp.int32),
    diagnostics: wp.array(dtype=wp.int64),
):
    """Back-project each ray of one frame to its froxel key and insert it (one thread per ray).

    ``ray_slot[r]`` = the key's slot (−1 for a ray not inserted) and ``ray_rank[r]`` = its arrival rank
    within the slot (the CSR scatter position; timing-dependent on CUDA). ``diagnostics``: [0] invalid
    rays (NaN / <= 0 depth), [1] rays outside the key's range, [2] the smallest such ray index, [3] rays
    that found no slot within ``max_probes`` (the host grows the table and inserts again); [4] and [5]
    are filled by :func:`collect_totals`.
    """
    r = ray_of_thread(wp.tid(), params)
    key = ray_key(r, depth, params, coef_u, coef_v, camera_time)
    if key == EMPTY_KEY:
        ray_slot[r] = -1
        wp.atomic_add(diagnostics, 0, wp.int64(1))
        return
    if key == RANGE_KEY:
        ray_slot[r] = -1
        wp.atomic_add(diagnostics, 1, wp.int64(1))
        wp.atomic_min(diagnostics, 2, wp.int64(r))
        return
    h = home_slot(key, pitch, group_bits, mask)
    for _probe in range(max_probes):
        current = table[wp.int64(h)]
        if current == EMPTY_KEY:
            current = wp.atomic_cas(table, wp.int64(h), EMPTY_KEY, key)
            if current == EMPTY_KEY:
                current = key
        if current == key:
            slot = wp.int32(h)
            ray_slot[r] = slot
            ray_rank[r] = wp.atomic_add(slot_counts, slot, 1)
            return
        h = (h + wp.uint64(1)) & mask
    ray_slot[r] = -1
    wp.atomic_add(diagnostics, 3, wp.int64(1))


@wp.kernel
def clear_table(
    table: wp.array(dtype=wp.uint64),
    slot_counts: wp.array(dtype=wp.int32),
    diagnostics: wp.array(dtype=wp.int64),
):
    """Empty every slot and zero its ray count; thread 0 also resets ``diagnostics`` (see :func:`insert_rays`)."""
    s = wp.tid()
    table[s] = EMPTY_KEY
    slot_counts[s] = 0
    if s == 0:
        for d in range(diagnostics.shape[0]):
            diagnostics[d] = wp.int64(0)
        diagnostics[2] = wp.int64(9223372036854775807)


@wp.kernel
def tally_slots(
    table: wp.array(dtype=wp.uint64),
    slot_counts: wp.array(dtype=wp.int32),
    tally: wp.array(dtype=wp.vec2i),
):
    """``tally[s]`` = (slot occupied, rays in the slot); its inclusive scan gives each occupied slot's dense
    position and, in the last element, (froxels, inserted rays)."""
    s = wp.tid()
    tally[s] = wp.vec2i(wp.where(table[s] != EMPTY_KEY, 1, 0), slot_counts[s])


@wp.kernel
def collect_totals(tally: wp.array(dtype=wp.vec2i), diagnostics: wp.array(dtype=wp.int64)):
    """Copy the scanned tally's totals to ``diagnostics`` [4] froxels and [5] inserted rays (one read-back)."""
    last = tally[tally.shape[0] - 1]
    diagnostics[4] = wp.int64(last[0])
    diagnostics[5] = wp.int64(last[1])


@wp.kernel
def compact_slots(
    table: wp.array(dtype=wp.uint64),
    scanned_tally: wp.array(dtype=wp.vec2i),
    unique_keys: wp.array(dtype=wp.uint64),
    unique_slots: wp.array(dtype=wp.int32),
):
    """Gather occupied slots into dense arrays (position = inclusive scan of the occupancy, minus one)."""
    s = wp.tid()
    key = table[s]
    if key != EMPTY_KEY:
        p = scanned_tally[s][0] - 1
        unique_keys[p] = key
        unique_slots[p] = s
