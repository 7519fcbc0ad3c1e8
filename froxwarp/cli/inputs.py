"""Reading the subcommands' inputs on the context's device, with stage timings and progress bars."""

from __future__ import annotations

import os
from pathlib import Path

from ..io.discover import is_field_file, load_lightfield_any
from .context import CLIError, Context

__all__ = ["froxelize_with_progress", "load_field_input", "read_lightfield"]


def read_lightfield(path: str | os.PathLike | None, *, exr_folder=None, cameras=None, frame_rate=None,
                    depth_channel=None, background_depth=None, frames=None):
    """A light field from ``path`` or, with ``--exr-folder`` and ``--cameras``, from foreign EXR views
    (:func:`froxwarp.io.load_lightfield_any`; ``frames``: a range of recording frames, read alone);
    :class:`CLIError` for a wrong combination of options."""
    if exr_folder is not None:
        if path is not None:
            raise CLIError("give either an input path or --exr-folder, not both")
        if cameras is None:
            raise CLIError("--exr-folder needs --cameras CAMERAS.json (the array the views were rendered with)")
    elif cameras is not None:
        raise CLIError("--cameras is used with --exr-folder (foreign EXR views)")
    elif path is None:
        raise CLIError("no input: give a light field (.lightfield file, EXR, HCI or capture folder) or --exr-folder")
    return load_lightfield_any(exr_folder if exr_folder is not None else path, cameras=cameras,
                               frame_rate=frame_rate, depth_channel=depth_channel, background_depth=background_depth,
                               frames=frames)


def load_field_input(ctx: Context, path: str | os.PathLike, *, grid_args=None):
    """``(field, light field or None)``: a ``.froxel`` file, or any light-field input froxelized on the fly."""
    from ..io.store import load_field

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if is_field_file(path):
        with ctx.stage("load", f"loading {path}"):
            return load_field(path, device=ctx.device), None
    with ctx.stage("load", f"reading light field {path}"):
        lf = load_lightfield_any(path)
    return froxelize_with_progress(ctx, lf, grid_args), lf


def froxelize_with_progress(ctx: Context, lf, grid_args=None):
    """froxelize on ``ctx.device`` (raster from the ``--lateral-scale`` ... options in ``grid_args``, if given);
    a light-field video gets a per-frame progress bar."""
    from ..grid import FroxelGrid
    from ..transform import froxelize

    grid = None if grid_args is None else FroxelGrid.from_cameras(
        lf.cameras, lateral_scale=grid_args.lateral_scale, depth_scale=grid_args.depth_scale,
        time_subdivisions=grid_args.time_subdivisions)
    with ctx.stage("froxelize", f"froxelizing {lf.num_rays:,} rays ({lf.num_frames} frame(s), "
                                f"{lf.num_cameras} cameras) on {ctx.device}"):
        if lf.num_frames > 1 and ctx.show_bars:
            with ctx.progress(desc="froxelize", total=lf.num_frames, unit="frame") as bar:
                return froxelize(lf, grid, device=ctx.device, progress=lambda done, total: bar.update(1))
        return froxelize(lf, grid, device=ctx.device)
