"""An interactive viewer in the browser, on viser (the viewer of nerfstudio and gsplat's examples).

::

    import froxwarp as fw
    viewer = fw.view(field)            # or a LightField, a .froxel / light-field path, a video folder
    print(viewer.url)                  # open it in a browser; the call returned at once
    ...                                # the pipeline API keeps working meanwhile
    viewer.stop()

It shows the capture cameras as frustums (with their images when the light field is known), the froxels as
a point cloud (sub-sampled to a budget, coloured by mean colour, class, camera count or spread) and, as the
background of the 3D view, froxwarp's own render of the browser's camera: fast splats at a size picked from
measured render times while the camera moves, a refined view once it rests. Its panel switches the field (full
or reduced in a mode), moves the classification thresholds (classes and rays kept update live), toggles
classes and, for videos, scrubs time at sub-frame steps.

Conventions: :mod:`froxwarp.viewer.scene` (the viewer's world is froxwarp's; viser's cameras are OpenCV's).
Threads, pacing and memory: :mod:`froxwarp.viewer.server`, :mod:`froxwarp.viewer.pacing`,
:mod:`froxwarp.viewer.content`. Needs the ``viewer`` extra (``pip install "froxwarp[viewer]"``: viser).
"""

from __future__ import annotations

from typing import Any

from .content import FULL, PipelineSettings, ViewerContent, open_source
from .server import Frame, Viewer, ViewerOptions

__all__ = ["FULL", "Frame", "PipelineSettings", "Viewer", "ViewerContent", "ViewerOptions", "open_source", "view"]


def view(
    source: Any,
    *,
    host: str = "127.0.0.1",
    port: int = 8080,
    device=None,
    field: str = FULL,
    method: str | None = None,
    std_threshold: float | None = None,
    z_threshold: float | None = None,
    time: float | None = None,
    options: ViewerOptions | None = None,
) -> Viewer:
    """Start a viewer of ``source`` and return its running :class:`Viewer` at once (it serves in background
    threads until :meth:`Viewer.stop`; ``with fw.view(...) as v: v.wait()`` blocks until Ctrl-C).

    Args:
        source: a FroxelField, LightField (froxelized on ``device``), ``froxwarp.video.WindowedVideo``, a list of
            window fields, or a path: ``.froxel``, any light field ``froxwarp.io.load_lightfield_any`` reads, the
            output folder of ``froxwarp video`` or of ``froxwarp demo`` (:func:`open_source`).
        host, port: where the server listens (port 0: a free port; a taken port moves on to the next free one).
        device: Warp device of the fields and renders (default: CUDA when present).
        field: ``"full"`` or a reduction mode (:data:`froxwarp.reduction.MODES`) shown at start.
        method, std_threshold, z_threshold: the classification at start (:func:`froxwarp.classify`'s; default
            the paper's rule, or a demo folder's own settings).
        time: the time shown at start, recording frames (videos).
        options: pacing and drawing (:class:`ViewerOptions`).
    """
    import dataclasses

    try:
        import viser  # noqa: F401 - fail early with the install hint
    except ImportError:
        raise ImportError('the viewer needs viser: pip install "froxwarp[viewer]" (or pip install viser)') from None
    content = open_source(source, device=device)
    base = content.initial
    given = {k: v for k, v in (("method", method), ("std_threshold", std_threshold), ("z_threshold", z_threshold))
             if v is not None}
    content.initial = dataclasses.replace(base, field=field, **given)
    return Viewer(content, host=host, port=port, options=options, time=time)
