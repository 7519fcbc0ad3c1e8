"""The per-ray kernels' row walk (kernels.keys.row_of_thread): a thread inserts, scatters and gathers a run of
rays (a whole camera row on the CPU, one ray on CUDA), reusing the last key's slot and (k, t) hash along the
run. Any run length must give the oracle's field bit for bit, whatever the keys do inside a run: long runs
of one key, a key that comes back after another, runs across row ends, invalid rays inside a run, a crowded
table (stash and growth with repeated keys). CPU only: the run lengths are the CPU's choice; chunk 1 is the
CUDA path.
"""

import numpy as np
import pytest
from oracle import reference_field
from test_froxelize import FLOAT_ARRAYS, INT_ARRAYS, assert_field_equals_oracle, random_lightfield

import froxwarp as fw
from froxwarp import transform, transform_workspace
from froxwarp._device import HUGE_PAGE_MIN_BYTES, empty
from froxwarp.grid import FroxelGrid, KeyRangeError

#: (pixels of a row per insert / scatter thread, CSR positions per gather thread); None: the row's width
CHUNKS = [(None, 4096), (1, 1), (7, 5), (3, 1)]
WIDTH, HEIGHT = 41, 9


def runs_lightfield() -> fw.LightField:
    """2×3 cameras, 41×9 px, rows whose keys repeat on a coarse grid: background (one key for 8 px of a
    row, and for the next row too: cell rows span 8 px), a plane with another depth inside it (A A B A), NaN,
    0 and −1 depths inside runs, a row of alternating depths (no run at all)."""
    cams = fw.CameraArray(2, 3, spacing=0.04, width=WIDTH, height=HEIGHT, fx=30.0)
    n = len(cams)
    depth = np.full((n, HEIGHT, WIDTH), np.inf, np.float32)  # rows 0, 1, 8: background, runs over row ends
    depth[:, 2] = 2.0
    depth[:, 2, 5:7] = 0.9  # A A B B A: the plane's key comes back after another
    depth[:, 2, 20] = 0.9
    depth[:, 3] = np.inf
    depth[:, 3, 3] = np.nan  # invalid rays inside a run of one key
    depth[:, 3, 9:11] = 0.0
    depth[:, 3, 30] = -1.0
    depth[:, 4] = np.where(np.arange(WIDTH) % 2 == 0, 1.5, 4.0)  # a different key every pixel
    depth[:, 5:8] = np.linspace(1.0, 3.0, WIDTH, dtype=np.float32)  # slow depth ramp: k runs, i changes
    depth[2, 6] = np.nan  # a whole invalid row
    rng = np.random.default_rng(3)
    color = rng.integers(0, 256, (n, HEIGHT, WIDTH, 3), dtype=np.uint8)
    return fw.LightField(cams, color, depth)


def froxelize_with_chunks(lf, grid, chunk, gather_chunk, **kwargs):
    resident = transform.upload(lf, "cpu")
    ws = resident.workspace(grid, thread_order=kwargs.pop("thread_order", "rows"))
    ws.chunk = chunk or lf.width
    ws.gather_chunk = gather_chunk
    return fw.froxelize(resident, grid, thread_order="rows" if ws.params.rows_interleaved else "camera", **kwargs)


def assert_same(a, b):
    assert a.num_froxels == b.num_froxels
    for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(a.numpy(name), b.numpy(name), err_msg=name)


@pytest.mark.parametrize("lateral", [8.0, 1.0])
@pytest.mark.parametrize("thread_order", ["rows", "camera"])
def test_every_run_length_gives_the_oracle_field(lateral, thread_order):
    lf = runs_lightfield()
    grid = FroxelGrid.from_cameras(lf.cameras, lateral_scale=lateral)
    ref = reference_field(lf, grid)
    fields = [froxelize_with_chunks(lf, grid, c, g, thread_order=thread_order) for c, g in CHUNKS]
    for field in fields:
        field.check_invariants(full=True)
        assert_field_equals_oracle(field, ref)
        assert field.num_rays == lf.num_valid_rays
    if lateral > 1:  # the rows really repeat keys: far fewer froxels than valid rays
        assert fields[0].num_froxels * 4 < fields[0].num_rays


@pytest.mark.parametrize("seed", [0, 1])
def test_random_light_fields_do_not_depend_on_the_run_length(seed):
    lf = random_lightfield(seed, rows=2, cols=3, width=29, height=11, frames=2)
    for lateral in (1.0, 3.0):
        grid = FroxelGrid.from_cameras(lf.cameras, lateral_scale=lateral)
        fields = [froxelize_with_chunks(lf, grid, c, g) for c, g in CHUNKS]
        for field in fields[1:]:
            assert_same(fields[0], field)


def test_crowded_table_with_repeated_keys_counts_the_same_rays():
    """Two probes per region and a small table on a 2-px grid (keys repeat in pairs): keys go to the stash and
    the table grows; the rays that reuse a stashed or failed key's slot count like the ray that probed."""
    from benchmarks.common import hci_like_lightfield

    lf = hci_like_lightfield(3, 3, 48, baseline=0.1)
    grid = FroxelGrid.from_cameras(lf.cameras, lateral_scale=2.0)
    roomy = fw.froxelize(lf, grid, device="cpu", hash_capacity=1 << 16)  # HCI's cell boundaries tie: no oracle
    assert roomy.info["hash_growths"] == 0 and roomy.info["hash_stash_rays"] == 0
    fields = [froxelize_with_chunks(lf, grid, c, g, hash_capacity=1024, max_probes=2) for c, g in CHUNKS]
    assert fields[0].info["hash_growths"] > 0 and fields[0].info["hash_stash_rays"] > 0
    for field in fields:
        field.check_invariants(full=True)
        assert_same(roomy, field)
        assert field.info == fields[0].info


def test_out_of_range_ray_inside_a_run_is_named_first():
    """A too-near ray in the middle of a run of one key, and another later: the error names the smallest
    ray index whatever thread found it."""
    cams = fw.CameraArray(1, 2, spacing=0.1, width=16, height=4, fx=50.0)
    depth = np.full((2, 4, 16), np.inf, np.float32)
    depth[0, 2, 9] = 1e-7
    depth[1, 0, 1] = 1e-7
    lf = fw.LightField(cams, np.zeros((2, 4, 16, 3), np.uint8), depth)
    grid = FroxelGrid.from_cameras(cams, lateral_scale=4.0)
    for chunk, gather_chunk in CHUNKS:
        with pytest.raises(KeyRangeError, match=r"^2 ray\(s\).*camera 0, pixel \(u=9, v=2\)"):
            froxelize_with_chunks(lf, grid, chunk, gather_chunk)


def test_rows_walk_direction_follows_the_typical_depth():
    """Shifted sensors (HCI) put the far background's rows the other way from near points: the walk goes
    top-down there, bottom-up for an unshifted array; the field is the same either way."""
    from benchmarks.common import hci_like_lightfield

    hci = hci_like_lightfield(3, 3, 32)
    coef_u, coef_v = FroxelGrid.from_cameras(hci.cameras).camera_coefficients(hci.cameras)
    assert not transform_workspace._rows_descending(coef_v, hci.depth[0])
    assert transform_workspace._rows_descending(coef_v, np.full_like(hci.depth[0], 0.5))  # everything near: bottom-up
    lf = random_lightfield(4, rows=3, cols=2)
    coef_v = FroxelGrid.from_cameras(lf.cameras).camera_coefficients(lf.cameras)[1]
    assert transform_workspace._rows_descending(coef_v, lf.depth[0])
    resident = transform.upload(hci, "cpu")
    down = fw.froxelize(resident)
    resident.workspace(resident.native_grid).params.rows_descending = True
    assert_same(down, fw.froxelize(resident))


@pytest.mark.parametrize("nbytes", [HUGE_PAGE_MIN_BYTES // 2, HUGE_PAGE_MIN_BYTES + 12345])
def test_huge_page_arrays_are_ordinary_arrays(nbytes):
    """_device.empty: a usable Warp array either side of the huge-page threshold; on Linux with transparent
    huge pages on, the large one's mapping carries the kernel's huge-page advice."""
    import warp as wp

    device = wp.get_device("cpu")
    a = empty(nbytes // 4, wp.int32, device)
    a.fill_(7)
    assert a.shape == (nbytes // 4,) and int(a.numpy().sum()) == 7 * (nbytes // 4)
    try:
        thp = open("/sys/kernel/mm/transparent_hugepage/enabled").read()
        smaps = open("/proc/self/smaps").read()
    except OSError:
        pytest.skip("no Linux transparent huge pages")
    if "[never]" in thp:
        pytest.skip("transparent huge pages are off")
    flags = None
    lines = smaps.splitlines()
    for i, line in enumerate(lines):
        head = line.split()[0]
        if "-" in head and all(c in "0123456789abcdef-" for c in head):
            lo, hi = (int(x, 16) for x in head.split("-"))
            if lo <= a.ptr + 4096 < hi:  # the advice covers the whole pages only (the first is partial)
                flags = next(x for x in lines[i + 1:] if x.startswith("VmFlags")).split()[1:]
                break
    assert flags is not None
    if nbytes >= HUGE_PAGE_MIN_BYTES:
        assert "hg" in flags
    # below the threshold no advice is given, but the array may land in a mapping an earlier large (advised)
    # array left behind (seen in a full-suite run): nothing to assert about its flags


@pytest.mark.parametrize("chunk", [None, 1, 7])
def test_stash_counts_every_ray_it_holds(chunk):
    """insert_rays with the main table full of foreign keys: every valid ray lands in the stash and is counted
    there (diagnostics[6]), including those in its first slot and those that reuse a stashed key's slot."""
    import warp as wp

    from froxwarp.kernels import hashtable as hk

    lf = runs_lightfield()
    grid = FroxelGrid.from_cameras(lf.cameras, lateral_scale=8.0)
    resident = transform.upload(lf, "cpu")
    ws = resident.workspace(grid)
    ws.chunk = chunk or lf.width
    main, stash = 64, 32  # 30 keys in 32 stash slots
    ws.table(main + stash)
    wp.launch(hk.clear_table, dim=main + stash, inputs=[ws.keys, ws.slot_counts, ws.diagnostics], device="cpu")
    table = ws.keys.numpy()  # zero-copy on the CPU
    table[:main] = np.uint64(1 << 63)  # bit 63 set: never a froxel key
    wp.launch(hk.insert_rays, dim=ws.run_threads,
              inputs=[resident.depth[0], ws.params, ws.chunk, ws.coef_u, ws.coef_v, ws.camera_time[0], ws.keys,
                      wp.uint64(ws.i0), wp.uint64(ws.j0), wp.uint64(ws.pitch), wp.uint64(ws.line_mul(main)),
                      wp.uint64(main - 1), wp.uint64(stash - 1), stash],
              outputs=[ws.slot_counts, ws.ray_slot, ws.diagnostics], device="cpu")
    diagnostics = ws.diagnostics.numpy()
    slots = ws.ray_slot.numpy()
    valid = lf.num_valid_rays
    assert table[main] != np.uint64(2**64 - 1)  # the stash's first slot holds a key
    assert diagnostics[3] == 0 and diagnostics[0] == lf.num_invalid_rays
    assert diagnostics[6] == valid == np.count_nonzero(slots >= main)
    assert ws.slot_counts.numpy().sum() == valid


@pytest.mark.parametrize("empty", [1, 2])
def test_frames_without_valid_rays(empty):
    """The scatter writes ray ids into the frame's part of ray_camera; a frame with no valid ray has no part
    (and Warp no empty slice at an array's end): the other frames still match the oracle."""
    lf = random_lightfield(7, rows=2, cols=2, width=19, height=7, frames=3)
    lf.depth[empty] = np.nan
    grid = FroxelGrid.from_cameras(lf.cameras)
    field = fw.froxelize(lf, grid, device="cpu")
    field.check_invariants(full=True)
    assert_field_equals_oracle(field, reference_field(lf, grid))
    assert field.invalid_rays[empty].sum() == 4 * 19 * 7
