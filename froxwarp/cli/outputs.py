"""The one check of every path a subcommand writes, made before any work starts.

The command line never loses a user's file:

* an output that *is* one of the inputs (same resolved path, or the same file through a link) is refused;
* an output that exists is replaced only with ``--overwrite`` (a folder output: only the files this run
  would write count, e.g. ``view_005.png`` in ``renders/``);
* a file output must carry one of its accepted suffixes (``-o foo.lf`` is an error naming them, never an
  EXR folder called ``foo.lf``), and a folder output where a file is expected (or the reverse) is refused;
* the folder an output goes into must exist (the error names it); the output folder itself is created.

Each check raises :class:`~froxwarp.cli.context.CLIError` (exit 2) with one line naming the option, the
path and what to change.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from .context import CLIError

__all__ = ["Outputs", "add_overwrite_option", "output_option"]


def output_option(given: str | os.PathLike | None, option: str = "-o") -> str:
    """How an error names an output: the option, or "the default -o" when the path is a default."""
    return option if given else f"the default {option}"


def add_overwrite_option(p: argparse.ArgumentParser, what: str = "existing output files") -> None:
    """``--overwrite``: replace ``what`` (without it an existing output is an error)."""
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace {what} (without it, an existing output is an error; an input is never replaced)")


def _same(a: Path, b: Path) -> bool:
    """Whether two paths name the same file or folder (resolved, or the same inode through a link)."""
    try:
        if a.resolve() == b.resolve():
            return True
    except OSError:
        pass
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _suffix_text(suffixes: Sequence[str]) -> str:
    return " or ".join(suffixes)


class Outputs:
    """The outputs of one run, checked against its inputs, each other and the file system.

    ``inputs``: the paths the run reads (None entries are ignored; a missing one is a ``FileNotFoundError``
    first, so that a typo in the input is not reported as a problem of the output); ``overwrite``:
    ``--overwrite`` was given.
    """

    def __init__(self, inputs: Iterable[str | os.PathLike | None], *, overwrite: bool):
        self.inputs = [Path(p) for p in inputs if p is not None]
        for src in self.inputs:
            if not src.exists():
                raise FileNotFoundError(f"{src}: no such file or folder")
        self.overwrite = bool(overwrite)
        self.paths: list[tuple[str, Path]] = []  # (option, path) of every checked output, files and folders

    # -- shared steps ------------------------------------------------------------------------------------
    def _not_an_input(self, option: str, path: Path) -> None:
        for src in self.inputs:
            if _same(path, src):
                raise CLIError(f"{option} {path}: is the input {src}; froxwarp never writes over its input, "
                               "choose another output name")
        for other_option, other in self.paths:
            if _same(path, other):
                raise CLIError(f"{option} {path}: is also the output of {other_option}; give each output its own name")

    def _parent_exists(self, option: str, path: Path) -> None:
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.exists():
            raise CLIError(f"{option} {path}: the folder {parent} does not exist; create it first or choose "
                           "another output path")
        if not parent.is_dir():
            raise CLIError(f"{option} {path}: {parent} is not a folder")

    def _free(self, option: str, path: Path) -> None:
        if path.exists() and not self.overwrite:
            raise CLIError(f"{option} {path}: exists; pass --overwrite to replace it")

    # -- the checks --------------------------------------------------------------------------------------
    def file(self, option: str, path: str | os.PathLike, suffixes: Sequence[str]) -> Path:
        """A file output: an accepted suffix (case-insensitive), not an input, parent folder present, not an
        existing folder, not existing unless ``--overwrite``. Returns the path."""
        path = Path(path)
        self._not_an_input(option, path)
        if path.suffix.lower() not in {s.lower() for s in suffixes}:
            got = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
            raise CLIError(f"{option} {path}: {got}; this output is a {_suffix_text(suffixes)} file")
        self._parent_exists(option, path)
        if path.is_dir():
            raise CLIError(f"{option} {path}: is a folder; give a {_suffix_text(suffixes)} file name")
        self._free(option, path)
        self.paths.append((option, path))
        return path

    def folder(self, option: str, path: str | os.PathLike, *, writes: Iterable[str] = (),
               describe: str = "a folder") -> Path:
        """A folder output: not an input, not an existing file, its parent present; the files ``writes``
        (names or glob patterns inside it) that exist need ``--overwrite``. A folder that does not exist yet
        must have no suffix (``-o single.png`` for several views is an error, not a folder ``single.png``).
        Returns the path (not created: :meth:`create` does that once every check passed)."""
        path = Path(path)
        self._not_an_input(option, path)
        for src in self.inputs:  # an input inside the folder is safe unless this run writes its name
            if src.parent.exists() and _same(src.parent, path) and any(Path(src.name).match(w) for w in writes):
                raise CLIError(f"{option} {path}: would replace the input {src}; choose another folder")
        if path.exists() and not path.is_dir():
            raise CLIError(f"{option} {path}: is a file, but this output is {describe}; give a folder name")
        if not path.exists():
            if path.suffix:
                raise CLIError(f"{option} {path}: this output is {describe}, not a {path.suffix} file; give a "
                               "folder name without a suffix")
            self._parent_exists(option, path)
        else:
            existing = sorted({p.name for w in writes for p in path.glob(w)})
            if existing and not self.overwrite:
                more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
                raise CLIError(f"{option} {path}: already holds {existing[0]}{more} from an earlier run; pass "
                               "--overwrite to replace them, or choose another folder")
        self.paths.append((option, path))
        return path

    def files_in(self, option: str, folder: Path, names: Iterable[str]) -> None:
        """The files ``names`` a run writes into the checked ``folder``, once they are known: none may be an
        input, existing ones need ``--overwrite``."""
        names = list(names)
        for name in names:
            self._not_an_input(option, folder / name)
        taken = [n for n in names if (folder / n).exists()]
        if taken and not self.overwrite:
            more = f" and {len(taken) - 1} more" if len(taken) > 1 else ""
            raise CLIError(f"{option} {folder}: already holds {taken[0]}{more}; pass --overwrite to replace them, "
                           "or choose another folder")

    @staticmethod
    def create(path: Path) -> Path:
        """Make the (checked) output folder ``path``; its parent exists."""
        path.mkdir(exist_ok=True)
        return path
