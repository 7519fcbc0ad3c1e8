"""On-disk fixture cache for rendered scenes (compressed .npz, keyed by every render parameter).

Directory: ``$FROXWARP_CACHE`` if set, else ``~/.cache/froxwarp/scenes``. Writes are atomic (a temporary
file in the same directory, then ``os.replace``), so concurrent test runs never read a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["cache_dir", "cache_path", "load", "store"]

#: Environment variable naming the cache directory.
CACHE_ENV = "FROXWARP_CACHE"


def cache_dir() -> Path:
    """The fixture cache directory (not created here)."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "froxwarp" / "scenes"


def cache_path(name: str, key: dict) -> Path:
    """File of the entry ``key`` (a JSON-serialisable dict of all parameters) of scene ``name``."""
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:24]
    return cache_dir() / f"{name}-{digest}.npz"


def store(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Write ``arrays`` and the JSON ``meta`` to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load(path: Path, key: dict) -> tuple[dict[str, np.ndarray], dict] | None:
    """The arrays and meta stored at ``path`` if it exists and was made for ``key``; else None.

    A missing, unreadable or mismatching file is a cache miss (it will be overwritten).
    """
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            if meta.get("key") != json.loads(json.dumps(key, sort_keys=True)):
                return None
            arrays = {k: data[k] for k in data.files if k != "meta"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError):
        return None
    return arrays, meta
