"""``froxwarp info``: describe a ``.froxel`` / ``.lightfield`` file or a light-field folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..io.discover import is_field_file, load_lightfield_any
from ..summary import field_summary, lightfield_summary
from .context import Context
from .options import add_command


def add_parser(subparsers):
    p = add_command(subparsers, "info", "describe a .froxel / .lightfield file or a light-field folder",
                    "Print sizes, cameras and conservation numbers of a froxwarp file or light-field folder.")
    p.add_argument("input", help=".froxel, .lightfield, EXR, HCI or capture folder (with or without depth)")
    return p


def run(ctx: Context, args) -> dict[str, Any]:
    from ..io.store import load_field

    path = Path(args.input)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if is_field_file(path):
        field = load_field(path, device="cpu")
        result = {"kind": "froxel field", "path": str(path), "field": field_summary(field),
                  "file_bytes": path.stat().st_size}
        rep = field.info.get("reduction")
        if rep:
            result["reduction"] = rep
        text = repr(field)
    else:
        lf = load_lightfield_any(path)
        result = {"kind": "light field", "path": str(path), "lightfield": lightfield_summary(lf),
                  "cameras": lf.cameras.to_dict()}
        text = repr(lf) + "\n" + repr(lf.cameras)
        if not lf.has_depth:
            text += (f"\nno depth (colour only): estimate it with froxwarp froxelize {path} --depth estimate")
    if not ctx.json:
        print(text, file=ctx.stdout)
    return result
