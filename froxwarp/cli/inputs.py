"""Reading the subcommands' inputs on the context's device, with stage timings and progress bars."""

from __future__ import annotations

import os
from pathlib import Path

from ..io.discover import is_field_file, load_lightfield_any
from .context import CLIError, Context

__all__ = ["depth_summary", "froxelize_with_progress", "load_field_input", "read_lightfield", "require_input_depth",
           "with_depth"]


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


def require_input_depth(lf, source, *, command: str | None = None, hint: str | None = None) -> None:
    """:class:`CLIError` (one line naming the input ``source``) when ``lf`` has no depth. ``command``: the
    subcommand, when it has ``--depth estimate``; else ``hint`` or a pointer to ``froxwarp froxelize``."""
    if lf.has_depth:
        return
    if hint is None and command is not None:
        hint = (f"rerun with --depth estimate to estimate it from the colour (froxwarp {command} {source} --depth "
                "estimate)")
    elif hint is None:
        hint = f"estimate it first: froxwarp froxelize {source} --depth estimate -o FIELD.froxel, then use FIELD.froxel"
    raise CLIError(f"{source}: the light field has no depth (colour only); {hint}")


def with_depth(ctx: Context, lf, args, source, *, command: str, previous=None):
    """``(light field with depth, DepthEstimate or None)`` as ``--depth`` says: ``given`` keeps the input's depth
    (:class:`CLIError` without any), ``estimate`` runs :func:`froxwarp.estimate_depth` on ``ctx.device`` with
    ``--depth-views`` (``previous``: the last estimate of an earlier window of a video)."""
    from .options import depth_options

    options = depth_options(args)
    if options is None:
        require_input_depth(lf, source, command=command)
        return lf, None
    from .. import estimate_depth

    if lf.has_depth:
        ctx.log(f"{source}: has depth of its own; --depth estimate replaces it with the estimate")
    with ctx.stage("depth", f"estimating depth of {lf.num_cameras} cameras x {lf.num_frames} frame(s) on "
                            f"{ctx.device}"):
        est = estimate_depth(lf.without_depth(), device=ctx.device, options=options, previous=previous)
    for w in est.warnings:
        ctx.log(f"warning: depth estimate: {w}")
    return est.lightfield, est


def depth_summary(est) -> dict:
    """What ``--json`` reports of a depth estimate: its info, warnings and the share of pixels it left unreliable."""
    import numpy as np

    depth = est.depth
    return {"source": "estimate", "info": est.info, "warnings": list(est.warnings),
            "unreliable_fraction": float(np.count_nonzero(np.isnan(depth))) / max(1, depth.size),
            "background_fraction": float(np.count_nonzero(np.isposinf(depth))) / max(1, depth.size)}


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
    require_input_depth(lf, path)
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
