"""Open-addressing hash table of uint64 froxel keys (linear probing, atomic CAS), with a stash.

The main table has a power-of-two number of slots; an empty slot holds ``EMPTY_KEY`` (all ones, never
a valid key). The home slot is **locality preserving**: the lateral cells (i, j) of the light field's
window (the reference image and every camera's image at infinity: ``pitch`` cells per row from
``(i0, j0)``, computed by the host) are numbered row by row, ``g = (i − i0) + (j − j0) · pitch``, and
handed lines of 8 slots (64 bytes each) in that order:

* a table of ``L`` lines at least as many as the window's ``C`` cells gives cell g the lines
  ``[g · L / C, (g + 1) · L / C)`` (``line_mul = L · 2^24 / C``, fixed point); its depth / time slices
  hash among them, so noisy or volumetric depth spreads out as the table grows;
* a smaller table (the default at paper size) gives cell g the line ``g mod L``: the cell rows wrap
  around the table, so the cells sharing a line lie ``L / pitch`` rows apart, and dense and sparse
  bands of the image share the table evenly (``line_mul = 2^24``).

Keys spill into the next lines by linear probing. One camera's rays arrive in row-major pixel order, so
they walk the table almost sequentially instead of missing the cache on every insert. A key that finds
no slot within ``max_probes`` (a dense patch: many depth slices per cell over many neighbouring
cells, or parallax beyond the window) goes to the **stash** behind the main table, at a random home
slot (splitmix64 of the key); only a key that fails there too makes the host grow the table and insert
again, so no ray is ever dropped. Measurements behind the layout: docs/DEVELOPING.md.
"""

import warp as wp

from .keys import EMPTY_KEY, RANGE_KEY, RasterParams, pixel_key, row_of_thread

wp.set_module_options({"enable_backward": False})

_M1 = wp.constant(wp.uint64(0xBF58476D1CE4E5B9))
_M2 = wp.constant(wp.uint64(0x94D049BB133111EB))
_LINE_BITS = wp.constant(wp.uint64(3))
_FRACTION_BITS = wp.constant(wp.uint64(12))  # hash bits that place a key among its cell's lines
_FRACTION_MASK = wp.constant(wp.uint64((1 << 12) - 1))
_MUL_SHIFT = wp.constant(wp.uint64(12 + 24))  # fraction bits + fixed-point bits of line_mul
#: Fixed-point bits of the host's ``line_mul`` (lines per window cell · 2^LINE_MUL_BITS).
LINE_MUL_BITS = 24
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
def depth_time(key: wp.uint64) -> wp.uint64:
    """The key's (k, t) fields side by side: what :func:`home_slot` hashes (``mix64`` of it)."""
    return (key & _K_MASK) | ((key >> wp.uint64(54)) << wp.uint64(16))


@wp.func
def home_slot(key: wp.uint64, i0: wp.uint64, j0: wp.uint64, pitch: wp.uint64, line_mul: wp.uint64,
              mask: wp.uint64) -> wp.uint64:
    """First slot probed for ``key``: :func:`home_slot_hashed` with ``h = mix64(depth_time(key))``."""
    return home_slot_hashed(key, mix64(depth_time(key)), i0, j0, pitch, line_mul, mask)


@wp.func
def home_slot_hashed(key: wp.uint64, h: wp.uint64, i0: wp.uint64, j0: wp.uint64, pitch: wp.uint64,
                     line_mul: wp.uint64, mask: wp.uint64) -> wp.uint64:
    """First slot probed for ``key`` whose (k, t) hash is ``h``: a line among those of its lateral cell (module
    docstring), the slot within the line and the line among the cell's by the hash. ``i0``, ``j0``: the
    window's first cell (biased, as in the key); ``mask`` = slots − 1.

    For window cells ``g < C`` the product stays below 2^64 (``L · 2^36`` with at most 2^28 lines when
    ``L ≥ C``, else ``C · 2^36`` for fewer than 2^28 cells); cells outside the window wrap modulo 2^64,
    which only moves their home slot.
    """
    i = (key >> wp.uint64(16)) & _FIELD19
    j = (key >> wp.uint64(35)) & _FIELD19
    group = (i - i0) + (j - j0) * pitch
    line = (((group << _FRACTION_BITS) | ((h >> _LINE_BITS) & _FRACTION_MASK)) * line_mul) >> _MUL_SHIFT
    return ((line << _LINE_BITS) | (h & wp.uint64(7))) & mask


@wp.func
def probe_insert(table: wp.array(dtype=wp.uint64), key: wp.uint64, start: wp.uint64, base: wp.uint64,
                 mask: wp.uint64, max_probes: wp.int32) -> wp.int64:
    """Find or claim ``key``'s slot by linear probing from ``base + start`` within the region
    ``[base, base + mask + 1)``; the slot, or −1 when ``max_probes`` slots hold other keys.

    Slots only ever go from empty to a key, so when one ray of a key finds its probe sequence full,
    every ray of that key does: a key lives wholly in one region (main table or stash).
    """
    empty = EMPTY_KEY
    h = start
    probes = wp.int32(0)
    while probes < max_probes:
        s = wp.int64(base + h)
        current = table[s]
        if current == empty:
            current = wp.atomic_cas(table, s, empty, key)
            if current == empty:
                current = key
        if current == key:
            return s
        h = (h + wp.uint64(1)) & mask
        probes += 1
    return wp.int64(-1)


@wp.kernel
def insert_rays(
    depth: wp.array(dtype=wp.float32),
    params: RasterParams,
    chunk: wp.int32,
    coef_u: wp.array(dtype=wp.vec3d),
    coef_v: wp.array(dtype=wp.vec3d),
    camera_time: wp.array(dtype=wp.int32),
    table: wp.array(dtype=wp.uint64),
    i0: wp.uint64,
    j0: wp.uint64,
    pitch: wp.uint64,
    line_mul: wp.uint64,
    mask: wp.uint64,
    stash_mask: wp.uint64,
    max_probes: wp.int32,
    slot_counts: wp.array(dtype=wp.int32),
    ray_slot: wp.array(dtype=wp.int32),
    diagnostics: wp.array(dtype=wp.int64),
):
    """Back-project each ray of one frame to its froxel key and insert it; one thread per run of ``chunk``
    pixels of a camera row (:func:`~froxwarp.kernels.keys.row_of_thread`: 1 on CUDA, a whole row on the CPU).

    The table holds ``mask + 1`` slots of the locality-preserving layout (:func:`home_slot`) followed by a
    **stash** of ``stash_mask + 1`` slots: a key whose ``max_probes`` slots in the main table are taken
    (a dense patch of the image: many depth slices per cell over many neighbouring cells) goes to the
    stash at a random home slot (:func:`mix64` of the key), so a few crowded patches do not make the host
    grow and refill the whole table. A ray whose key equals the last valid key of its run takes that key's
    slot without probing (slots never change once claimed; coarse grids and flat backgrounds repeat keys
    along a row).

    ``ray_slot[r]`` = the key's slot (−1 for a ray not inserted), ``slot_counts`` its rays. ``diagnostics``: [0] invalid
    rays (NaN / <= 0 depth), [1] rays outside the key's range, [2] the smallest such ray index, [3] rays
    that found no slot in the main table nor the stash within ``max_probes`` each (the host grows the
    table and inserts again), [6] rays placed in the stash; [4] and [5] are filled by :func:`collect_totals`.
    """
    run = row_of_thread(wp.tid(), chunk, params)
    r0 = run[0]
    end = r0 + run[1]
    c = run[2]
    row = r0 / params.width
    u0 = r0 - row * params.width
    cu = coef_u[c]
    cv = coef_v[c]
    t = camera_time[c]
    v_ref_row = cv[0] * wp.float64(row - c * params.height) + cv[1]
    stash_begin = wp.int32(mask) + 1
    invalid = wp.int64(0)
    outside = wp.int64(0)
    first_outside = wp.int64(9223372036854775807)
    failed = wp.int64(0)
    stashed = wp.int64(0)
    last_key = EMPTY_KEY
    last_slot = wp.int32(-1)
    last_kt = EMPTY_KEY  # (k, t) of the last key probed and its hash: depth slices repeat along a row
    h = wp.uint64(0)
    r = r0
    while r < end:
        key = pixel_key(depth[r], u0 + (r - r0), v_ref_row, cu, cv, t, params)
        slot = wp.int32(-1)
        if key == EMPTY_KEY:
            invalid += wp.int64(1)
        elif key == RANGE_KEY:
            outside += wp.int64(1)
            first_outside = wp.min(first_outside, wp.int64(r))
        else:
            if key == last_key:
                slot = last_slot
            else:
                kt = depth_time(key)
                if kt != last_kt:
                    h = mix64(kt)
                    last_kt = kt
                s = probe_insert(table, key, home_slot_hashed(key, h, i0, j0, pitch, line_mul, mask), wp.uint64(0),
                                 mask, max_probes)
                if s < wp.int64(0):
                    s = probe_insert(table, key, mix64(key) & stash_mask, mask + wp.uint64(1), stash_mask, max_probes)
                slot = wp.int32(s)
                last_key = key
                last_slot = slot
            if slot < 0:
                failed += wp.int64(1)
            else:
                if slot >= stash_begin:
                    stashed += wp.int64(1)
                wp.atomic_add(slot_counts, slot, 1)
        ray_slot[r] = slot
        r += 1
    if invalid > wp.int64(0):
        wp.atomic_add(diagnostics, 0, invalid)
    if outside > wp.int64(0):
        wp.atomic_add(diagnostics, 1, outside)
        wp.atomic_min(diagnostics, 2, first_outside)
    if failed > wp.int64(0):
        wp.atomic_add(diagnostics, 3, failed)
    if stashed > wp.int64(0):
        wp.atomic_add(diagnostics, 6, stashed)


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
