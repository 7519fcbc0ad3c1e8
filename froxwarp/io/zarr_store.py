"""A chunked Zarr v3 store of a light-field video's 5D-reduced windows (what :mod:`froxwarp.distributed` writes).

Layout (a Zarr v3 hierarchy in a folder: on the local disk, or on a file system every worker mounts)::

    STORE.zarr/
      zarr.json          the root group; attributes["froxwarp"] is the manifest (below)
      windows/           one group per window done, named FIRST-LAST (recording frames, 6 digits or more)
        000000-000007/   one array per FroxelField array (froxwarp.field.FIELD_SCHEMA) + invalid_rays (T, N) <i8,
                         chunked along the first axis, dimension names for xarray; attributes["froxwarp"]:
                         the field's metadata (as a .froxel file's), its info and the window's report
      incoming/          windows being written: a worker writes a window here, then renames it into windows/

A window appears under ``windows/`` whole or not at all (one ``rename`` of its folder), and only once: a second
writer of the same window (a task Dask retried after its worker died) finds it there, or loses the rename,
and discards its copy. Arrays are stored bit-exactly (empty chunks written too: ``-0.0`` and NaN stay).

Manifest (written once by the driver, whose ``done`` list it refreshes; the groups under ``windows/`` are the
truth, so a store whose driver died is still read right): ``format`` ``"froxwarp.video-store"``, ``version`` 1,
``froxwarp_version``, ``source`` (a label), ``num_frames`` (of the source), ``frame_rate``, ``cameras``
(:meth:`CameraArray.to_dict`), ``grid`` (:meth:`FroxelGrid.to_dict`), ``windows`` (every planned window as
``[first, last]``), ``settings`` (``window``, ``step``, ``mode``, classification and temporal options: a
restarted run must match them) and ``done`` (names of the windows done).

Open lazily with ``zarr.open_group(path, mode="r")`` (or ``xarray.open_zarr(path, group="windows/000000-000007")``);
:func:`open_store` gives a :class:`VideoStore` that loads one window as a :class:`FroxelField` and renders any
(pose, time) loading windows on demand (:meth:`VideoStore.video`).
"""

from __future__ import annotations

import collections
import dataclasses
import os
import re
import secrets
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import warp as wp

from .._device import resolve_device, to_device
from .._version import __version__
from ..cameras import Camera, CameraArray
from ..field import FIELD_ARRAYS, FIELD_SCHEMA, FroxelField, InvariantError
from ..grid import FroxelGrid
from ..summary import jsonable
from ..playback import WindowedVideo
from . import FormatError

__all__ = ["STORE_FORMAT", "STORE_VERSION", "StoreVideo", "VideoStore", "create_store", "open_store",
           "window_name", "write_window"]

#: ``format`` of the manifest.
STORE_FORMAT = "froxwarp.video-store"
#: Version of the layout; a reader rejects newer ones.
STORE_VERSION = 1
#: Target bytes of one chunk (arrays are chunked along their first axis).
CHUNK_BYTES = 8 << 20

_NAME = re.compile(r"^(\d{6,})-(\d{6,})$")
_LENGTH_DIMS = {"F": "froxel", "F+1": "froxel_edge", "R": "ray"}
_COMPONENT_DIMS = {"mean_color": "rgb", "spread": "rgb", "centroid_ref": "uvw", "depth_range": "z_min_max",
                   "ray_color": "rgb", "ray_pixel": "uv"}


def window_name(frames: range) -> str:
    """The group name of the window of recording ``frames``: ``FIRST-LAST`` (6 digits or more)."""
    return f"{frames.start:06d}-{frames.stop - 1:06d}"


def _name_range(name: str) -> range:
    m = _NAME.match(name)
    if m is None:
        raise ValueError(f"{name!r} is not a window name (FIRST-LAST, recording frames)")
    return range(int(m.group(1)), int(m.group(2)) + 1)


def _zarr():
    try:
        import zarr
    except ImportError:
        raise ImportError("froxwarp's video store needs zarr 3: pip install 'froxwarp[distributed]'") from None
    return zarr


# -- the store ----------------------------------------------------------------------------------------------
class VideoStore:
    """A Zarr v3 video store (from :func:`create_store` or :func:`open_store`).

    Attributes:
        path: the store's folder; manifest: its manifest (see the module docstring).
    """

    def __init__(self, path: str | os.PathLike, manifest: dict[str, Any]):
        self.path = Path(path)
        self.manifest = manifest

    # -- what it holds
    @property
    def cameras(self) -> CameraArray:
        return CameraArray.from_dict(self.manifest["cameras"])

    @property
    def grid(self) -> FroxelGrid:
        return FroxelGrid.from_dict(self.manifest["grid"])

    @property
    def planned(self) -> list[range]:
        """Every window of the run, done or not (recording frames)."""
        return [range(a, b + 1) for a, b in self.manifest["windows"]]

    def done(self) -> list[range]:
        """The windows whose groups are in ``windows/`` (complete: a group appears whole), in frame order."""
        folder = self.path / "windows"
        names = [e.name for e in os.scandir(folder) if _NAME.match(e.name) and _present(Path(e.path))]
        return sorted((_name_range(n) for n in names), key=lambda r: (r.start, r.stop))

    def missing(self) -> list[range]:
        """The planned windows not done yet."""
        done = set(map(window_name, self.done()))
        return [r for r in self.planned if window_name(r) not in done]

    def has_window(self, frames: range) -> bool:
        return _present(self.path / "windows" / window_name(frames))

    def nbytes(self) -> int:
        """Bytes of the store's files on disk."""
        return sum(f.stat().st_size for f in self.path.rglob("*") if f.is_file())

    # -- reading
    def resolve(self, window: int | range | str) -> range:
        """A done window given as its index among :meth:`done` (an int), its frame range or its name."""
        done = self.done()
        if isinstance(window, str):
            frames = _name_range(window)
        elif isinstance(window, range):
            frames = window
        else:
            if not -len(done) <= int(window) < len(done):
                raise IndexError(f"{self.path}: window {window} out of range ({len(done)} window(s) done)")
            return done[int(window)]
        if frames not in done:
            raise IndexError(f"{self.path}: no window {window_name(frames)} (done: "
                             f"{', '.join(map(window_name, done[:4]))}{' ...' if len(done) > 4 else ''})")
        return frames

    def group(self, window: int | range | str):
        """The zarr group of a done window (read-only; arrays read lazily, chunk by chunk)."""
        return _zarr().open_group(str(self.path / "windows" / window_name(self.resolve(window))), mode="r")

    def attributes(self, window: int | range | str) -> dict[str, Any]:
        """A window's ``froxwarp`` attributes: ``metadata``, ``info``, ``report``."""
        return dict(self.group(window).attrs["froxwarp"])

    def load(self, window: int | range | str, *, device: str | wp.context.Device | None = None) -> FroxelField:
        """One window as a :class:`FroxelField` on ``device`` (checked in full, as a ``.froxel`` file is)."""
        frames = self.resolve(window)
        where = str(self.path / "windows" / window_name(frames))
        group = self.group(frames)
        attrs = group.attrs.get("froxwarp")
        if not isinstance(attrs, dict) or not isinstance(attrs.get("metadata"), dict):
            raise FormatError(f"{where}: the group has no froxwarp attributes")
        meta = attrs["metadata"]
        try:
            arrays = {name: group[name][...] for name in FIELD_SCHEMA if name in group}
            invalid = group["invalid_rays"][...]
        except KeyError as exc:
            raise FormatError(f"{where}: array {exc} missing") from None
        missing = [n for n in FIELD_ARRAYS if n not in arrays]
        if missing:
            raise FormatError(f"{where}: arrays {missing} missing")
        lengths = {"F": len(arrays["keys"]), "F+1": len(arrays["keys"]) + 1, "R": len(arrays["ray_depth"])}
        for name, array in arrays.items():
            FIELD_SCHEMA[name].check(array.dtype, array.shape, lengths, where, error=FormatError)
        dev = resolve_device(device)
        try:
            field = FroxelField(
                grid=FroxelGrid.from_dict(meta["grid"]), cameras=CameraArray.from_dict(self.manifest["cameras"]),
                num_frames=int(meta["num_frames"]), frame_rate=meta["frame_rate"], color_scale=float(meta["color_scale"]),
                input_rays=int(meta["input_rays"]), invalid_rays=np.asarray(invalid, dtype=np.int64),
                reduction=meta["reduction"], color_encoding=meta["color_encoding"], first_frame=int(meta["first_frame"]),
                info=dict(attrs.get("info") or {}),
                **{name: to_device(a, FIELD_SCHEMA[name].dtypes[a.dtype.newbyteorder("<")], dev)
                   for name, a in arrays.items()})
            field.check_invariants(full=True)
        except (KeyError, TypeError, ValueError, InvariantError) as exc:
            raise FormatError(f"{where}: inconsistent window: {exc!r}") from None
        return field

    def video(self, *, device: str | wp.context.Device | None = None, cache: int = 2) -> StoreVideo:
        """A player over the done windows, loading ``cache`` windows at most (see :class:`StoreVideo`)."""
        return StoreVideo(self, device=device, cache=cache)

    # -- the driver's side
    def mark_done(self) -> list[str]:
        """Refresh the manifest's ``done`` list from ``windows/`` (the driver calls it; one writer)."""
        done = self.done()
        names = [window_name(r) for r in done]
        self.manifest["done"] = names
        if self.manifest.get("frame_rate") is None and done:  # the source's, known once a window is done
            self.manifest["frame_rate"] = self.attributes(done[0])["metadata"]["frame_rate"]
        root = _zarr().open_group(str(self.path), mode="r+")
        root.attrs["froxwarp"] = self.manifest
        return names

    def clean_incoming(self) -> int:
        """Remove windows left half-written in ``incoming/`` (by killed workers); returns how many."""
        stale = [e.path for e in os.scandir(self.path / "incoming") if e.is_dir()]
        for path in stale:
            shutil.rmtree(path, ignore_errors=True)
        return len(stale)

    def summary(self) -> dict[str, Any]:
        """The manifest's description, windows done and missing, bytes on disk (JSON-ready)."""
        m = self.manifest
        done = self.done()
        return {"path": str(self.path), "format": m["format"], "version": m["version"], "source": m["source"],
                "num_frames": m["num_frames"], "frame_rate": m["frame_rate"],
                "cameras": {"rows": m["cameras"]["rows"], "cols": m["cameras"]["cols"],
                            "width": m["cameras"]["width"], "height": m["cameras"]["height"]},
                "settings": m["settings"], "windows": len(self.planned), "done": [window_name(r) for r in done],
                "missing": [window_name(r) for r in self.missing()], "bytes": self.nbytes()}

    def __repr__(self) -> str:
        return f"VideoStore({str(self.path)!r}, {len(self.done())} of {len(self.planned)} window(s) done)"


def create_store(path: str | os.PathLike, *, cameras: CameraArray, grid: FroxelGrid, windows: list[range],
                 settings: dict[str, Any], source: str = "", num_frames: int | None = None,
                 frame_rate: float | None = None, overwrite: bool = False) -> VideoStore:
    """A new store at ``path``, or the existing one when it was made with the same cameras, grid, windows and
    settings (a restarted run resumes it).

    Raises:
        FileExistsError: ``path`` holds a store made otherwise (the message names what differs) and
            ``overwrite`` is off, or something other than a froxwarp store (never deleted) and ``overwrite`` is on.
        FormatError: ``path`` holds something other than a froxwarp store.
    """
    path = Path(path)
    manifest = jsonable({"format": STORE_FORMAT, "version": STORE_VERSION, "froxwarp_version": __version__,
                         "source": str(source), "num_frames": num_frames, "frame_rate": frame_rate,
                         "cameras": cameras.to_dict(), "grid": grid.to_dict(),
                         "windows": [[r.start, r.stop - 1] for r in windows], "settings": settings, "done": []})
    if path.is_dir() and not any(path.iterdir()):
        path.rmdir()
    if path.exists():
        try:
            store = open_store(path, writable=True)
        except FormatError as exc:  # only a froxwarp store is ever deleted
            if overwrite:
                raise FileExistsError(f"{exc}; refusing to delete it (choose another path)") from None
            raise
        if overwrite:
            shutil.rmtree(path)
        else:
            for key in ("cameras", "grid", "windows", "settings", "num_frames"):
                old = store.manifest.get(key)
                if old != manifest[key]:
                    raise FileExistsError(f"{path}: a store made with other {key} {_differs(old, manifest[key])}; "
                                          "pass overwrite (--overwrite) or choose another path")
            return store
    if not path.parent.is_dir():
        raise FileNotFoundError(f"{path}: the parent folder {path.parent} does not exist")
    zarr = _zarr()
    root = zarr.open_group(str(path), mode="w-", zarr_format=3)
    root.create_group("windows")
    root.create_group("incoming")
    root.attrs["froxwarp"] = manifest
    return VideoStore(path, manifest)


def _differs(old: Any, new: Any) -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        keys = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        return f"({', '.join(f'{k}: {old.get(k)!r} there, {new.get(k)!r} now' for k in keys[:3])})"
    text = f"({old!r} there, {new!r} now)"
    return text if len(text) < 160 else "(differs)"


def open_store(path: str | os.PathLike, *, writable: bool = False) -> VideoStore:
    """The store at ``path`` (reads only the manifest).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        FormatError: ``path`` is no froxwarp video store, or one of a newer version.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such store")
    if not (path / "zarr.json").is_file():
        raise FormatError(f"{path}: not a Zarr store (no zarr.json)")
    try:
        root = _zarr().open_group(str(path), mode="r+" if writable else "r")
    except (ValueError, TypeError, KeyError, OSError) as exc:
        raise FormatError(f"{path}: unreadable Zarr group: {exc}") from None
    manifest = root.attrs.get("froxwarp")
    if not isinstance(manifest, dict) or manifest.get("format") != STORE_FORMAT:
        raise FormatError(f"{path}: a Zarr store but not a froxwarp video store (no froxwarp manifest)")
    version = manifest.get("version")
    if not isinstance(version, int) or version > STORE_VERSION:
        raise FormatError(f"{path}: store version {version!r}; this froxwarp reads version {STORE_VERSION} or older")
    for key in ("cameras", "grid", "windows", "settings"):
        if key not in manifest:
            raise FormatError(f"{path}: the manifest has no {key!r}")
    for sub in ("windows", "incoming"):
        if not (path / sub).is_dir():
            raise FormatError(f"{path}: no {sub}/ group")
    return VideoStore(path, dict(manifest))


# -- writing one window (a worker) --------------------------------------------------------------------------
def write_window(path: str | os.PathLike, field: FroxelField, report: dict[str, Any] | None = None, *,
                 chunk_bytes: int = CHUNK_BYTES, compress: bool = True) -> bool:
    """Write the reduced window ``field`` into the store at ``path``, whole or not at all; idempotent.

    Returns True when this call wrote the window, False when it was there already (another attempt wrote it).
    ``chunk_bytes``: target bytes per chunk; ``compress``: Zstandard (zarr's default codec) or none.
    """
    zarr = _zarr()
    path = Path(path)
    frames = range(field.first_frame, field.first_frame + field.num_frames)
    name = window_name(frames)
    final = path / "windows" / name
    if _present(final):
        return False
    field.check_invariants(full=False)
    tmp = path / "incoming" / f"{name}.{os.getpid()}.{secrets.token_hex(4)}"
    try:
        group = zarr.open_group(str(tmp), mode="w-", zarr_format=3)
        lengths = field.lengths
        arrays = {n: field.numpy(n) for n in field.arrays()}
        arrays["invalid_rays"] = np.ascontiguousarray(field.invalid_rays, dtype=np.int64)
        for n, array in arrays.items():
            if n in FIELD_SCHEMA:
                FIELD_SCHEMA[n].check(array.dtype, array.shape, lengths, f"write_window({path})")
                spec = FIELD_SCHEMA[n]
                dims = (_LENGTH_DIMS[spec.length],) + tuple(_COMPONENT_DIMS.get(n, f"{n}_component")
                                                            for _ in spec.shape)
            else:
                dims = ("frame", "camera")
            row_bytes = max(1, array.dtype.itemsize * int(np.prod(array.shape[1:], dtype=np.int64)))
            rows = max(1, min(array.shape[0], chunk_bytes // row_bytes))
            target = group.create_array(n, shape=array.shape, dtype=array.dtype, chunks=(rows,) + array.shape[1:],
                                        dimension_names=dims, fill_value=0, config={"write_empty_chunks": True},
                                        **({} if compress else {"compressors": None}))
            if array.size:
                target[...] = array
        group.attrs["froxwarp"] = jsonable({"metadata": _metadata(field), "info": field.info, "report": report or {}})
        if _present(final):
            return False
        try:
            os.rename(tmp, final)
        except OSError:
            if _present(final):
                return False  # another attempt renamed its copy first
            raise
        return True
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _present(group: Path) -> bool:
    """Whether the window group ``group`` is in the store (it appears whole, by one rename)."""
    return (group / "zarr.json").is_file()


def _metadata(field: FroxelField) -> dict[str, Any]:
    """A window's metadata, as a ``.froxel`` file's (cameras are the manifest's)."""
    return {"grid": field.grid.to_dict(), "num_frames": int(field.num_frames), "frame_rate": field.frame_rate,
            "color_scale": float(field.color_scale), "input_rays": int(field.input_rays),
            "reduction": field.reduction, "color_encoding": field.color_encoding, "first_frame": int(field.first_frame)}


# -- rendering from the store --------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _StoredWindow:
    """What :class:`WindowedVideo` needs to choose a window, without loading it."""

    first_frame: int
    num_frames: int


class StoreVideo(WindowedVideo):
    """A :class:`~froxwarp.playback.WindowedVideo` over a store's done windows, loaded when a time needs them.

    ``render(camera, time=t)`` picks the window as :class:`WindowedVideo` does and keeps the ``cache`` most
    recently used windows (fields and renderers) on ``device``.
    """

    def __init__(self, store: VideoStore, *, device: str | wp.context.Device | None = None, cache: int = 2):
        done = store.done()
        if not done:
            raise ValueError(f"{store.path}: no window is done yet")
        self.store = store
        self.device = resolve_device(device)
        self.cache = max(1, int(cache))
        self.fields = [_StoredWindow(r.start, len(r)) for r in done]  # sorted by first frame
        self._renderers: dict = {}
        self._loaded: collections.OrderedDict[range, tuple[FroxelField, Any]] = collections.OrderedDict()

    def _entry(self, time: float):
        from ..rendering import Renderer

        stub = super().field_at(time)
        key = range(stub.first_frame, stub.first_frame + stub.num_frames)
        if key in self._loaded:
            self._loaded.move_to_end(key)
        else:
            field = self.store.load(key, device=self.device)
            self._loaded[key] = (field, Renderer(field))
            while len(self._loaded) > self.cache:
                self._loaded.popitem(last=False)
        return self._loaded[key]

    def field_at(self, time: float) -> FroxelField:
        """The window used for ``time`` (recording frames), loaded."""
        return self._entry(time)[0]

    def render(self, camera: Camera, *, time: float, **options: Any):
        return self._entry(time)[1].render(camera, time=time, **options)

    @property
    def nbytes(self) -> int:
        """Device bytes of the windows loaded now."""
        return sum(f.nbytes for f, _ in self._loaded.values())
