"""Reading OpenEXR files whole: every part, with channel names that stay distinct across parts.

Blender 5 writes a multilayer EXR as one part per pass; Blender 4 and most tools one part. In a multi-part
file a channel whose name does not already start with its part's name is known as ``<part name>.<channel>``
(so a part ``ViewLayer.Combined`` holding plain ``R, G, B`` reads like Blender's qualified
``ViewLayer.Combined.R``, and a name repeated in several parts stays distinct); in a single-part file
names are used as stored. Errors list every part with its channels (:meth:`ExrFile.describe`).
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import OpenEXR

from .._native_output import native_output_captured
from . import FormatError

__all__ = ["BLENDER_BACKGROUND_DEPTH_M", "LABEL_PASSES", "ExrFile", "ExrPart", "natural_key", "read_exr_file"]

#: Blender writes background depth as about 1e10; anything at or beyond this is taken as background.
BLENDER_BACKGROUND_DEPTH_M = 1e9

#: Integer label passes found automatically: the pass (layer) names Blender gives them (4.x, 5.x); their
#: channel is ``X`` (render passes) or ``V`` (a compositor File Output socket).
LABEL_PASSES = {"object_index": ("IndexOB", "Object Index"), "material_index": ("IndexMA", "Material Index")}


@dataclasses.dataclass(frozen=True)
class ExrPart:
    name: str  # "" for the part of a single-part file without a name attribute
    header: dict
    channels: dict  # stored channel name -> pixels (None when only the header was read)


class ExrFile:
    """Every part of an EXR file, with its channels under the names described in the module docstring."""

    def __init__(self, path: Path, parts: list[ExrPart]):
        self.path = path
        self.parts = parts
        self.names: dict[str, tuple[int, str]] = {}  # channel name -> (part index, stored name)
        multi = len(parts) > 1
        for i, part in enumerate(parts):
            for stored in part.channels:
                name = stored
                if multi and part.name and not stored.startswith(part.name + "."):
                    name = f"{part.name}.{stored}"
                if name in self.names:
                    j = self.names[name][0]
                    raise FormatError(f"{path}: channel {name!r} occurs in part #{j} and part #{i}; {self.describe()}")
                self.names[name] = (i, stored)

    @property
    def header(self) -> dict:
        """The first part's header (froxwarp's own files are single-part)."""
        return self.parts[0].header

    def describe(self) -> str:
        """Every part with its stored channel names, on one line (for error messages)."""
        n = len(self.parts)
        listed = "; ".join(
            f"#{i}{f' {part.name!r}' if part.name else ''} {sorted(part.channels)}" for i, part in enumerate(self.parts)
        )
        return f"the file has {n} part{'s' if n != 1 else ''}: {listed}"

    def resolve(self, name: str, keyword: str) -> str:
        """The channel ``name`` names (its own name, or a stored name unique in the file); else FormatError."""
        if name in self.names:
            return name
        matches = sorted(q for q, (_, stored) in self.names.items() if stored == name)
        if len(matches) == 1:
            return matches[0]
        if matches:
            raise FormatError(f"{self.path}: channel {name!r} ({keyword}=) is in several parts {matches}; "
                              "name it with its part")
        raise FormatError(f"{self.path}: missing channel {name!r} ({keyword}=); {self.describe()}")

    def pixels(self, name: str) -> np.ndarray:
        i, stored = self.names[name]
        return self.parts[i].channels[stored]


def read_exr_file(path: Path, *, header_only: bool = False) -> ExrFile:
    """All parts of an EXR file (headers and channels copied out of the file object)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such EXR file")
    # OpenEXR prints its own lines about damaged files on stdout and stderr: keep them off the user's stdout, and
    # name them in the error they explain
    with native_output_captured() as said:
        try:
            with OpenEXR.File(str(path), separate_channels=True, header_only=True) as f:
                parts = [ExrPart(part.name() or "", dict(part.header),
                                 {ch.name: None for ch in part.header["channels"]}) for part in f.parts]
            if not header_only:
                with OpenEXR.File(str(path), separate_channels=True) as f:
                    # the file object empties its channel dicts on exit: copy the pixels out now
                    read = {part.part_index: {name: np.array(ch.pixels) for name, ch in part.channels.items()}
                            for part in f.parts}
            failure = None
        except (RuntimeError, ValueError, KeyError) as exc:
            failure = exc
    said_lines = [line.removeprefix(f"{path}: ") for line in said.lines]
    library = f"; OpenEXR: {said_lines[0]}" if said_lines else ""
    if failure is not None:
        raise FormatError(f"{path}: not a readable OpenEXR file ({failure}){library}") from None
    if not parts:
        raise FormatError(f"{path}: not a readable OpenEXR file (no parts){library}")
    if not header_only:
        lost = [i for i in range(len(parts)) if i not in read]  # OpenEXR drops a part it cannot read
        if lost:
            name = parts[lost[0]].name
            raise FormatError(f"{path}: not a readable OpenEXR file (the pixels of part #{lost[0]}"
                              f"{f' {name!r}' if name else ''} are damaged or truncated){library}")
        parts = [dataclasses.replace(part, channels=read[i]) for i, part in enumerate(parts)]
    if said_lines:  # read, but the library had something to say: on stderr, never stdout
        print(f"{path}: OpenEXR: " + " | ".join(said_lines), file=sys.stderr)
    return ExrFile(path, parts)


def natural_key(path: Path) -> list:
    """Sort key comparing the digit runs of a file name as numbers (``cam2`` before ``cam10``)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]
