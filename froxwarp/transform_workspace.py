"""The froxel transform's workspace and hash-table sizing: what :mod:`froxwarp.transform` runs over.

* :class:`Workspace` — a light field's device constants (camera coefficients, time slices, raster
  parameters, the hash table's cell window) and scratch arrays (ray slots, hash table, sort scratch) on one
  grid and device, reused by later transforms, and the CUDA graphs of its fixed launch sequences
  (:meth:`Workspace.run_graphed`; the windows of a stream, :mod:`froxwarp.streaming`).
* The tuning choices (:data:`THREAD_ORDERS`, :data:`SEGMENT_SORTS`, :func:`tuning`).
* Hash-table sizes: the default capacity (:func:`default_capacity`), its stash (:func:`stash_slots`) and the
  sizes earlier default transforms had to grow to, per layout (:func:`learned_capacity`,
  :func:`learn_capacity`, :func:`forget_learned_capacities`).

None of this changes a field: only where the transform's memory lives and how fast it runs.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable

import numpy as np
import warp as wp

from ._device import empty
from .grid import FroxelGrid
from .kernels import csr as csr_kernels
from .kernels import hashtable as hash_kernels
from .kernels import keys as key_kernels
from .lightfield import LightField

__all__ = ["SEGMENT_SORTS", "THREAD_ORDERS", "Workspace", "default_capacity", "forget_learned_capacities",
           "learn_capacity", "learned_capacity", "next_pow2", "stash_slots", "tuning"]

_CPU_GATHER_CHUNK = 4096  # CSR positions per thread of the gather on the CPU (one on CUDA)
_DIAGNOSTICS = 7  # insert_rays [0..3] and [6], collect_totals [4..5]

#: How each froxel's rays are put into canonical (ray index) order after the scatter (the shell_above
#: argument of kernels.csr.sort_segments): a straight insertion sort up to csr.INSERTION_SORT_MAX rays,
#: or Shell passes on every segment. The per-device default (insertion on the CPU, where rays arrive in
#: order; Shell on CUDA, where most froxels receive them out of order) is chosen by measurement:
#: docs/DEVELOPING.md and benchmarks/results/transform_cuda.md.
SEGMENT_SORTS = {"insertion": csr_kernels.INSERTION_SORT_MAX, "shell": 0}
#: Orders in which per-ray kernels walk the rays (``thread_order=``): ``"rows"`` interleaves each image row
#: of every camera (a froxel's rays meet close in time, so hash slots and CSR positions stay in cache; the
#: default), ``"camera"`` is camera-major (thread = ray index). Both give the same field.
THREAD_ORDERS = ("rows", "camera")


def tuning(device: wp.context.Device, thread_order: str, segment_sort: str | None) -> tuple[str, str]:
    """(thread order, segment sort) checked, with the device's default segment sort filled in."""
    if thread_order not in THREAD_ORDERS:
        raise ValueError(f"thread_order {thread_order!r} is not one of {THREAD_ORDERS}")
    segment_sort = segment_sort or ("shell" if device.is_cuda else "insertion")
    if segment_sort not in SEGMENT_SORTS:
        raise ValueError(f"segment_sort {segment_sort!r} is not one of {sorted(SEGMENT_SORTS)}")
    return thread_order, segment_sort


def next_pow2(n: int) -> int:
    """The smallest power of two at least ``n`` (``n >= 1``)."""
    return 1 << max(0, int(n - 1).bit_length())


#: Hash-table sizes that default transforms had to grow to, per (grid, width, height, cameras, device,
#: max_probes): the next default transform of that layout starts there (a plain ``froxelize(lf)`` builds a
#: new workspace every call, so without this every call would grow the table again). Bounded; oldest out.
_LEARNED_CAPACITY: dict[tuple, int] = {}
_LEARNED_MAX = 64
_LEARNED_LOCK = threading.Lock()


def learned_capacity(key: tuple) -> int:
    """The table size default transforms of the layout ``key`` grew to (0: none learned)."""
    with _LEARNED_LOCK:
        return _LEARNED_CAPACITY.get(key, 0)


def learn_capacity(key: tuple, capacity: int) -> None:
    """Remember that a default transform of the layout ``key`` needed ``capacity`` slots (the largest stays)."""
    with _LEARNED_LOCK:
        if capacity > _LEARNED_CAPACITY.get(key, 0):
            _LEARNED_CAPACITY.pop(key, None)
            _LEARNED_CAPACITY[key] = capacity
            while len(_LEARNED_CAPACITY) > _LEARNED_MAX:
                _LEARNED_CAPACITY.pop(next(iter(_LEARNED_CAPACITY)))


def forget_learned_capacities() -> None:
    """Forget the hash-table sizes that earlier default transforms grew to (they start from the default again)."""
    with _LEARNED_LOCK:
        _LEARNED_CAPACITY.clear()


def stash_slots(capacity: int) -> int:
    """Slots of the stash behind a main table of ``capacity`` slots (kernels/hashtable.insert_rays):
    1/16 of it, at least 64."""
    return max(64, capacity // 16)


def default_capacity(valid_rays: int, num_cameras: int) -> int:
    # 3 slots per camera's worth of rays (valid rays / cameras) keep the table's load below ~0.6 on the
    # scenes measured; the choice and its ablations: docs/DEVELOPING.md, benchmarks/results/transform_cuda.md.
    return next_pow2(max(1024, 3 * valid_rays // max(1, num_cameras)))


def _rows_descending(coef_v: np.ndarray, depth: np.ndarray, samples: int = 4096) -> bool:
    """Whether the row-interleaved walk goes bottom-up: a scene point's row in camera c is
    ``v = (v_ref − b_v[c] − g_v[c] · w) / a_v[c]``, so at the light field's typical inverse depth w (the median
    of about ``samples`` of frame 0's valid rays) v falls with the camera index where ``b_v + g_v · w`` grows.
    Walking the rows that way makes most froxels receive their rays in camera order, which the segment sort
    then only reads (shifted sensors, as in HCI, turn the far background's rows the other way). Speed only:
    either way gives the same field."""
    z = np.asarray(depth).reshape(-1)[:: max(1, depth.size // samples)].astype(np.float64)
    z = z[z > 0]
    w = float(np.median(1.0 / z)) if z.size else 0.0
    return bool((coef_v[-1, 1] - coef_v[0, 1]) + (coef_v[-1, 2] - coef_v[0, 2]) * w > 0)


def _cell_window(coef_u: np.ndarray, coef_v: np.ndarray, width: int, height: int, lateral_scale: float
                 ) -> tuple[int, int, int, int]:
    """The lateral cells of the reference image and of every camera's image at infinity, as (i0, j0)
    (biased, as in the key), cells per row and rows: the window the hash table shares out
    (kernels/hashtable.py). Shifted sensors (HCI) widen it: their backgrounds land beside the reference
    image. Nearer points that parallax moves outside fall on other cells' lines, which costs probes,
    never correctness (a window widened by the nearest depth's parallax overflowed more often on the
    classroom: docs/DEVELOPING.md).
    """
    def span(coef: np.ndarray, size: int) -> tuple[int, int]:
        ends = np.concatenate([coef[:, 1], coef[:, 0] * (size - 1) + coef[:, 1], [0.0, size - 1.0]])
        cells = np.floor(ends / lateral_scale + 0.5)
        return int(cells.min()), int(cells.max())

    i_lo, i_hi = span(coef_u, width)
    j_lo, j_hi = span(coef_v, height)
    bias = key_kernels.IJ_BIAS
    return i_lo + bias, j_lo + bias, i_hi - i_lo + 1, j_hi - j_lo + 1


class Workspace:
    """Device constants and scratch arrays for transforming one light field on one grid and device.

    Scratch arrays are sized for the largest frame / table / froxel count seen and reused by later
    transforms; the field's own arrays are always new. Reuse relies on stream order: transforms of one
    uploaded light field must run on one CUDA stream (or be synchronised), and ``lock`` serialises
    host threads.
    """

    def __init__(self, lightfield: LightField, grid: FroxelGrid, device: wp.context.Device, *,
                 thread_order: str, segment_sort: str):
        cams = lightfield.cameras
        self.device = device
        self.lock = threading.Lock()
        coef_u, coef_v = grid.camera_coefficients(cams)
        self.coef_u = wp.array(coef_u, dtype=wp.vec3d, device=device)
        self.coef_v = wp.array(coef_v, dtype=wp.vec3d, device=device)
        self._time_slices = functools.partial(grid.camera_time_slices, cams)
        self.camera_time: list[wp.array] = []
        self.cover_frames(lightfield.num_frames)
        self.params = key_kernels.RasterParams()
        self.params.width, self.params.height = lightfield.width, lightfield.height
        self.params.num_cameras = lightfield.num_cameras
        self.params.rows_interleaved = thread_order == "rows"
        self.params.rows_descending = _rows_descending(coef_v, lightfield.depth[0])
        self.params.inv_lateral_scale = 1.0 / grid.lateral_scale
        self.params.disparity_per_w = grid.fx_ref * grid.baseline / grid.depth_scale
        # rays per thread of the per-ray kernels: pixels of a camera row (kernels.keys.row_of_thread) and CSR
        # positions of the gather; one on CUDA, long runs on the CPU, whose per-thread cost is large next to one
        # ray's work (any positive values give the same field)
        self.chunk = 1 if device.is_cuda else lightfield.width
        self.gather_chunk = 1 if device.is_cuda else _CPU_GATHER_CHUNK
        # locality-preserving hash layout (kernels/hashtable.py): the window of lateral cells shares out the lines
        self.i0, self.j0, self.pitch, self.cell_rows = _cell_window(coef_u, coef_v, lightfield.width,
                                                                    lightfield.height, grid.lateral_scale)
        self.segment_sort = segment_sort
        rays = lightfield.num_cameras * lightfield.height * lightfield.width
        self.ray_slot = empty(rays, wp.int32, device)
        self.diagnostics = wp.zeros(_DIAGNOSTICS, dtype=wp.int64, device=device)
        self.capacity = 0  # slots of the hash-table arrays (0: none yet)
        self.default_capacity = 0  # largest table the default-capacity transforms needed so far
        self.layout = (grid, lightfield.width, lightfield.height, lightfield.num_cameras, str(device))
        self.froxel_room = 0
        #: CUDA graphs of fixed launch sequences by what they were captured over (None: launch directly);
        #: switched on for the windows of a stream (their device arrays are the same slots window after window)
        self.graphs: dict | None = None
        self.graph_error: str | None = None  # why graphs were switched off, if a capture failed
        self.graph_replays = 0
        self._seen: set = set()
        self._graph_inputs: dict = {}

    def run_graphed(self, key: tuple, launches: Callable[[], None], *, keep_alive: tuple = ()) -> None:
        """Run ``launches`` (a fixed sequence of launches over arrays that stay allocated while ``key`` — the
        inputs' pointers and the sizes — holds): on CUDA with graphs on, the second time a key comes it is
        captured as a CUDA graph (the first run loaded the modules) and replayed from then on. ``keep_alive``:
        the inputs the key names by pointer, held while their graph exists."""
        if self.graphs is None or not self.device.is_cuda:
            launches()
            return
        graph = self.graphs.get(key)
        if graph is None and key in self._seen:
            try:
                with wp.ScopedCapture(self.device, force_module_load=False) as capture:
                    launches()
                graph = self.graphs[key] = capture.graph
                self._graph_inputs[key] = keep_alive  # the graph reads them by address
            except Exception as exc:  # e.g. a driver without capture of some call: launch directly from now on
                self.graphs = None
                self.graph_error = f"{type(exc).__name__}: {exc}"
                launches()
                return
        if graph is None:
            self._seen.add(key)
            launches()
        else:
            wp.capture_launch(graph)
            self.graph_replays += 1

    def cover_frames(self, num_frames: int) -> None:
        """Make the per-frame camera time slices reach ``num_frames`` frames (a shared workspace may meet a
        longer window than the one it was made for)."""
        for f in range(len(self.camera_time), num_frames):
            self.camera_time.append(wp.array(self._time_slices(f), dtype=wp.int32, device=self.device))

    def line_mul(self, capacity: int) -> int:
        """The home slot's fixed-point lines per window cell for a table of ``capacity`` slots: at least one
        (a table of fewer lines than window cells wraps the cell rows around it, so a line's cells come
        from rows far apart and dense and sparse parts of the image share the table evenly)."""
        lines = max(1, capacity // 8)
        one = 1 << hash_kernels.LINE_MUL_BITS
        return max(one, lines * one // (self.pitch * self.cell_rows))

    def table(self, capacity: int) -> None:
        """Make the hash-table arrays ``capacity`` slots long (the old ones are freed first; the size is
        recorded only once every array exists, so a failed allocation leaves no inconsistent state)."""
        if capacity != self.capacity:
            self.capacity = 0
            if self.graphs:
                self.graphs.clear()  # they were captured over the arrays freed here
                self._graph_inputs.clear()
            self.keys = self.slot_counts = self.tally = self.slot_base = None
            self.keys = empty(capacity, wp.uint64, self.device)
            self.slot_counts = empty(capacity, wp.int32, self.device)
            self.tally = empty(capacity, wp.vec2i, self.device)
            self.slot_base = empty(capacity, wp.int32, self.device)
            self.capacity = capacity

    def froxels(self, num_froxels: int) -> None:
        """Make the per-froxel scratch arrays hold ``num_froxels`` (the sort needs twice the room)."""
        if not self.froxel_room or num_froxels > self.froxel_room:
            room = max(num_froxels, 1024)
            self.froxel_room = 0
            self.sort_keys = self.sort_slots = self.local_offsets = None
            self.sort_keys = empty(2 * room, wp.uint64, self.device)
            self.sort_slots = empty(2 * room, wp.int32, self.device)
            self.local_offsets = wp.zeros(room + 1, dtype=wp.int32, device=self.device)
            self.froxel_room = room

    @property
    def run_threads(self) -> int:
        """Threads of a per-ray launch: runs of ``chunk`` pixels in every camera row."""
        return self.params.num_cameras * self.params.height * -(-self.params.width // self.chunk)

    @property
    def nbytes(self) -> int:
        arrays = [self.ray_slot, self.coef_u, self.coef_v]
        if self.capacity:
            arrays += [self.keys, self.slot_counts, self.tally, self.slot_base]
        if self.froxel_room:
            arrays += [self.sort_keys, self.sort_slots, self.local_offsets]
        return sum(a.capacity for a in arrays)
