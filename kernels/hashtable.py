"""Open-addressing hash table of uint64 froxel keys (linear probing, atomic CAS).

The table has a power-of-two capacity; an empty slot holds ``EMPTY_KEY`` (all ones, never a valid
key). Insertion is bounded: a ray that finds no slot within ``max_probes`` is counted as a failure
and the host grows the table and inserts again, so no ray is ever dropped.
"""

import warp as wp

from .keys import EMPTY_KEY

wp.set_module_options({"enable_backward": False})

_M1 = wp.constant(wp.uint64(0xBF58476D1CE4E5B9))
_M2 = wp.constant(wp.uint64(0x94D049BB133111EB))


@wp.func
def mix64(x: wp.uint64) -> wp.uint64:
    """splitmix64 finaliser: spreads spatially adjacent keys over the table."""
    x = x ^ (x >> wp.uint64(30))
    x = x * _M1
    x = x ^ (x >> wp.uint64(27))
    x = x * _M2
    return x ^ (x >> wp.uint64(31))


@wp.kernel
def insert_keys(
    keys: wp.array(dtype=wp.uint64),
    table: wp.array(dtype=wp.uint64),
    mask: wp.uint64,
    max_probes: wp.int32,
    slot_counts: wp.array(dtype=wp.int32),
    ray_slot: wp.array(dtype=wp.int32),
    failures: wp.array(dtype=wp.int32),
):
    """Insert each ray's key; ``ray_slot[r]`` = its slot (−1 for invalid rays or a failed insert)."""
    r = wp.tid()
    key = keys[r]
    if key == EMPTY_KEY:
        ray_slot[r] = -1
        return
    h = mix64(key) & mask
    for _probe in range(max_probes):
        current = table[wp.int64(h)]
        if current == EMPTY_KEY:
            current = wp.atomic_cas(table, wp.int64(h), EMPTY_KEY, key)
            if current == EMPTY_KEY:
                current = key
        if current == key:
            slot = wp.int32(h)
            ray_slot[r] = slot
            wp.atomic_add(slot_counts, slot, 1)
            return
        h = (h + wp.uint64(1)) & mask
    ray_slot[r] = -1
    wp.atomic_add(failures, 0, 1)


@wp.kernel
def mark_occupied(table: wp.array(dtype=wp.uint64), occupied: wp.array(dtype=wp.int32)):
    s = wp.tid()
    occupied[s] = wp.where(table[s] != EMPTY_KEY, 1, 0)


@wp.kernel
def compact_slots(
    table: wp.array(dtype=wp.uint64),
    position: wp.array(dtype=wp.int32),
    unique_keys: wp.array(dtype=wp.uint64),
    unique_slots: wp.array(dtype=wp.int32),
):
    """Gather occupied slots into dense arrays; ``position`` is the inclusive scan of occupancy."""
    s = wp.tid()
    if table[s] != EMPTY_KEY:
        p = position[s] - 1
        unique_keys[p] = table[s]
        unique_slots[p] = s
