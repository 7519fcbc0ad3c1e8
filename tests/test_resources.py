"""Resource limits of the library (issue 16): a tiny hash table and forced growth give the same field; a table
that cannot grow and inputs at Warp's 2^31-element limit are refused in one line (checked without allocating
2^31 elements: the light fields below live in sparse files); a light field larger than the memory is a
MemoryError naming it, never a crash (a real allocation failure, in a process with a lowered address-space
limit); and a writer killed in the middle of saving leaves the old file intact (docs/ROBUSTNESS.md,
"Resource limits")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from test_froxelize import FLOAT_ARRAYS, INT_ARRAYS, random_lightfield

import froxwarp as fw
import froxwarp.io as fio
from froxwarp import transform, transform_workspace
from froxwarp.transform import HashTableError, forget_learned_capacities

ROOT = Path(fw.__file__).resolve().parents[1]  # the checkout whose froxwarp this process imported
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux (RLIMIT_AS, SIGKILL, /proc)")


def assert_same_field(a: fw.FroxelField, b: fw.FroxelField) -> None:
    assert a.num_froxels == b.num_froxels
    for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(a.numpy(name), b.numpy(name), err_msg=name)


# -- the hash table ---------------------------------------------------------------------------------------
def test_a_one_slot_table_grows_to_the_same_field():
    """hash_capacity=1 (rounded to 1, stash 64) and one probe: the table grows ×4 until the froxels fit, frame
    after frame of a video, and the field is the one of a roomy table."""
    forget_learned_capacities()
    lf = random_lightfield(31, rows=3, cols=3, width=40, height=30, frames=2)
    roomy = fw.froxelize(lf, device="cpu", hash_capacity=1 << 16)
    tiny = fw.froxelize(lf, device="cpu", hash_capacity=1, max_probes=1)
    assert roomy.info["hash_growths"] == 0
    assert tiny.info["hash_growths"] >= 5  # measured 8: 1 → 65536 slots
    assert tiny.info["hash_capacity"] >= 2 * roomy.num_froxels // lf.num_frames
    assert_same_field(tiny, roomy)
    tiny.check_invariants(full=True)
    assert fw.froxelize(lf, device="cpu").info["hash_capacity"] < tiny.info["hash_capacity"]  # not learned


def test_a_table_that_cannot_grow_is_a_hash_table_error(monkeypatch):
    """The table's ceiling (2^30 slots, int32 slot indices) lowered to 2^12: one probe per insert needs more, and
    froxelize says so instead of looping or aliasing."""
    monkeypatch.setattr(transform, "_MAX_CAPACITY", 1 << 12)
    lf = random_lightfield(32, rows=3, cols=3, width=40, height=30)
    with pytest.raises(HashTableError, match=r"hash table cannot grow beyond 4096 slots for frame 0"):
        fw.froxelize(lf, device="cpu", hash_capacity=1, max_probes=1)
    fw.froxelize(lf, device="cpu")  # the default table holds it


# -- Warp's 2^31-element limit -------------------------------------------------------------------------------
def sparse_lightfield(folder: Path, frames: int, side: int) -> fw.LightField:
    """Two cameras of side × side px, colour and depth in sparse files (nothing is read or allocated)."""
    cams = fw.CameraArray(1, 2, spacing=0.05, width=side, height=side, fx=float(side))
    shape = (frames, 2, side, side)
    color = np.memmap(folder / "color.bin", dtype=np.uint8, mode="w+", shape=shape + (3,))
    depth = np.memmap(folder / "depth.bin", dtype=np.float32, mode="w+", shape=shape)
    return fw.LightField(cams, color, depth)


def test_a_frame_of_2_31_rays_is_refused_before_any_allocation(tmp_path):
    lf = sparse_lightfield(tmp_path, 1, 1 << 15)  # 2 × 32768² = 2^31 rays, 14 GiB that are never touched
    assert lf.num_rays == 2**31
    with pytest.raises(ValueError, match=r"^one frame has 2147483648 rays; at most 2\^31 - 1 per frame are supported "
                                         r"\(use fewer cameras or a smaller resolution per froxelize call\)$"):
        fw.froxelize(lf, device="cpu")
    assert os.stat(tmp_path / "depth.bin").st_blocks * 512 < 1 << 20  # still sparse: nothing was read


def test_2_31_valid_rays_in_all_are_refused(tmp_path, monkeypatch):
    """Two frames of 2^30 rays each: every frame fits int32 ray indices, their sum does not. (The valid-ray count
    is taken as given: counting 8 GiB of sparse depth would read it.)"""
    lf = sparse_lightfield(tmp_path, 2, 1 << 14 | 1 << 13)  # 2 × 24576² = 1.2e9 rays per frame
    monkeypatch.setattr(lf, "invalid_counts", lambda: np.zeros((2, 2), np.int64))
    with pytest.raises(ValueError, match=r"^2415919104 valid rays exceed 2\^31 - 1; froxelize fewer frames at once$"):
        fw.froxelize(lf, device="cpu")


# -- larger than memory ---------------------------------------------------------------------------------------
OUT_OF_MEMORY = textwrap.dedent("""
    import resource, sys
    import numpy as np
    import warp as wp
    wp.config.log_level = 40
    import froxwarp as fw

    def lightfield(side):
        cams = fw.CameraArray(2, 2, spacing=0.05, width=side, height=side, fx=float(side))
        rng = np.random.default_rng(0)
        return fw.LightField(cams, np.zeros((4, side, side, 3), np.uint8),
                             rng.uniform(1.0, 4.0, (4, side, side)).astype(np.float32))

    small = lightfield(8)
    fw.froxelize(small, device="cpu")  # kernels loaded before the limit
    big = lightfield(2048)  # 16.8 M rays: 112 MiB of light field, some 700 MiB to froxelize
    vm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmSize:")) * 1024
    resource.setrlimit(resource.RLIMIT_AS, (vm + (256 << 20), resource.getrlimit(resource.RLIMIT_AS)[1]))
    try:
        fw.froxelize(big, device="cpu")
    except MemoryError as exc:
        print("MemoryError:", exc)
    print("after:", fw.froxelize(small, device="cpu").num_rays)
""")


@linux_only
def test_a_light_field_larger_than_memory_is_a_memory_error_not_a_crash():
    """A process whose address space ends 256 MiB above what it uses: froxelize of a 4 × 2048² light field fails
    to allocate, raises a MemoryError naming the job, and the process goes on (exit 0, a small field still
    works)."""
    run = subprocess.run([sys.executable, "-c", OUT_OF_MEMORY], capture_output=True, text=True, env=ENV, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.splitlines()
    assert any(line.startswith("MemoryError: froxelize: out of memory on cpu (Failed to allocate ") and
               "for 1 frame(s) of 4 views of 2048x2048 px (16777216 valid rays); froxelize fewer frames" in line
               for line in lines), run.stdout
    assert lines[-1] == "after: 256"


# -- interrupted writes ---------------------------------------------------------------------------------------
WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    import froxwarp as fw
    import froxwarp.io as fio
    from froxwarp.io import archive

    path, side, pause = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "pause"
    cams = fw.CameraArray(2, 2, spacing=0.05, width=side, height=side, fx=float(side))
    rng = np.random.default_rng(1)
    lf = fw.LightField(cams, rng.integers(0, 256, (4, side, side, 3), dtype=np.uint8),
                       rng.uniform(1.0, 4.0, (4, side, side)).astype(np.float32), name="new")
    if pause:  # stop after the first member (colour) is in the temporary file, before depth and the manifest
        real = archive._write_npy
        def write_npy(zf, name, array, method):
            entry = real(zf, name, array, method)
            zf.fp.flush()
            print("written", name, flush=True)
            time.sleep(600)
            return entry
        archive._write_npy = write_npy
    print("start", flush=True)
    fio.save_lightfield(path, lf)
    print("done", flush=True)
""")


def old_file(tmp_path: Path) -> tuple[Path, bytes]:
    path = tmp_path / "keep.lightfield"
    fio.save_lightfield(path, random_lightfield(33, rows=2, cols=2))
    return path, path.read_bytes()


def temporaries(folder: Path, name: str) -> list[Path]:
    return sorted(folder.glob(f".{name}.*.tmp"))


@linux_only
def test_a_writer_killed_mid_write_leaves_the_old_file_intact(tmp_path):
    """SIGKILL while the new file's colour member is written and its depth and manifest are not: the old file
    is byte-identical and loads; what the killed writer wrote is a hidden ``.keep.lightfield.<hex>.tmp`` beside
    it (no process is left to remove it), never the final name."""
    path, before = old_file(tmp_path)
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path), "512", "pause"], stdout=subprocess.PIPE,
                              text=True, env=ENV)
    try:
        assert writer.stdout.readline().strip() == "start"
        assert writer.stdout.readline().strip() == "written color"
        (tmp,) = temporaries(tmp_path, path.name)
        assert tmp.stat().st_size > 4 * 512 * 512 * 3  # the colour member is in the temporary file
        writer.send_signal(signal.SIGKILL)
    finally:
        writer.kill()
        writer.wait(timeout=60)
    assert writer.returncode == -signal.SIGKILL
    assert path.read_bytes() == before
    lf = fio.load_lightfield(path)
    assert lf.num_cameras == 4 and lf.width == 23
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == [path.name]
    with pytest.raises(fio.FormatError, match=r"\.keep\.lightfield\.[0-9a-f]{16}\.tmp: damaged or truncated"):
        fio.load_lightfield(temporaries(tmp_path, path.name)[0])  # a leftover is recognisably incomplete


@linux_only
def test_a_writer_killed_at_any_moment_leaves_a_complete_file(tmp_path):
    """SIGKILL as soon as the temporary file holds a few MiB of a 28 MiB light field, or the final name changes
    (wherever the writer then is): the final name holds the old file or the complete new one, never a mixture."""
    path, before = old_file(tmp_path)
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path), "1024", "run"], stdout=subprocess.PIPE,
                              text=True, env=ENV)
    try:
        assert writer.stdout.readline().strip() == "start"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and writer.poll() is None:
            if any(p.stat().st_size > 4 << 20 for p in temporaries(tmp_path, path.name) if p.exists()):
                break
            if path.stat().st_size != len(before):  # the final name changed (a replace, or a writer not atomic)
                break
            time.sleep(0.001)
        writer.send_signal(signal.SIGKILL)
    finally:
        writer.kill()
        writer.wait(timeout=60)
    lf = fio.load_lightfield(path)
    if path.read_bytes() != before:  # the writer finished before the kill: the new file, whole
        assert lf.name == "new" and lf.width == 1024
    else:  # killed mid-write (measured: 12 of 12 tries, at 4.0-7.0 MiB of 28): the old file, and the writer's leftover
        assert lf.name != "new" and temporaries(tmp_path, path.name)


# -- the memory floor checked before the work --------------------------------------------------------------------
@pytest.mark.parametrize("color_dtype", [np.uint8, np.float32])
def test_the_memory_floor_is_a_lower_bound_of_what_a_transform_holds(color_dtype):
    """``memory_floor`` never exceeds what a transform really holds afterwards (the field's arrays plus the
    cached scratch of the uploaded light field): a floor above it would refuse work that fits."""
    lf = random_lightfield(5, rows=3, cols=3, width=40, height=30, frames=2, color_dtype=color_dtype)
    resident = fw.upload(lf, "cpu")
    field = fw.froxelize(resident)
    valid = lf.num_rays - int(lf.invalid_counts().sum())
    floor = transform.memory_floor(lf, valid, resident.device, uploaded=True)
    held = field.nbytes + resident.scratch_bytes
    # measured floor/held: 0.38 (uint8), 0.47 (float32) on these small random fields (many froxels per ray)
    assert 0.25 * held < floor <= held, (floor, held)


def test_froxelize_refuses_at_once_when_even_the_floor_does_not_fit(monkeypatch):
    """Free memory below the floor: a one-line MemoryError naming the size, before any device allocation (Warp's
    allocator is not reached); at the floor exactly, the transform runs."""
    lf = random_lightfield(6, rows=2, cols=3, width=32, height=24)
    valid = lf.num_rays - int(lf.invalid_counts().sum())
    floor = transform.memory_floor(lf, valid, fw._device.resolve_device("cpu"), uploaded=False)
    monkeypatch.setattr(fw._device, "available_memory", lambda device=None: floor - 1)
    allocations = []
    for module in (transform, transform_workspace):
        monkeypatch.setattr(module, "empty", lambda *a, **k: allocations.append(a) or pytest.fail("allocated"))
    with pytest.raises(MemoryError, match=r"^froxelize: 1 frame\(s\) of 6 views of 32x24 px \(\d+ valid rays\) need "
                                          r"at least 0\.00 GiB on cpu, which has 0\.00 GiB available; froxelize "
                                          r"fewer frames") as info:
        fw.froxelize(lf, device="cpu")
    assert "\n" not in str(info.value) and not allocations
    monkeypatch.undo()
    monkeypatch.setattr(fw._device, "available_memory", lambda device=None: floor)
    assert fw.froxelize(lf, device="cpu").num_rays == valid
