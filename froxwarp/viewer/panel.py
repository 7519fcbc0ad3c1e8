"""The viewer's control panel (viser GUI): what the user asks for, and the numbers shown back.

Every control writes into the viewer's wanted state through ``request(**changes)`` and returns at once;
the viewer's worker thread does the work (:mod:`froxwarp.viewer.server`). Names of the wanted state:
``field``, ``method``, ``std_threshold``, ``z_threshold``, ``classes`` (visible class values), ``show_render``,
``show_points``, ``show_cameras``, ``color_by``, ``budget``, ``point_scale``, ``time``, ``hold``, ``playing``,
``speed``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..classification import CLASS_NAMES, METHODS, FroxelClass
from ..reduction import MODES
from .content import FULL, ViewerContent
from .scene import COLOR_BY

__all__ = ["HOLDS", "Panel"]

#: Time-hold choices of the panel → :meth:`froxwarp.Renderer.render`'s ``hold``.
HOLDS = {"latest": "latest", "all": True, "none": False}


class Panel:
    """Builds the GUI on ``gui`` (a viser ``GuiApi``) for ``content``; ``wanted`` gives the initial values,
    ``request(**changes)`` receives changes, ``goto(client, camera index)`` moves a client's camera."""

    def __init__(self, gui, content: ViewerContent, wanted: dict[str, Any], request: Callable[..., None],
                 goto: Callable[[Any, int], None]):
        self.gui = gui
        self.handles: dict[str, Any] = {}
        self._request = request
        h = self.handles
        gui.add_markdown(f"**froxwarp** · {content.name or 'field'}")
        with gui.add_folder("Field"):
            h["field"] = gui.add_dropdown("field", (FULL, *MODES), initial_value=wanted["field"],
                                          disabled=not content.editable,
                                          hint="the full field, or the field reduced in a mode (rays kept per class)")
            h["field_info"] = gui.add_markdown("…")
        with gui.add_folder("Classification"):
            h["method"] = gui.add_dropdown("method", METHODS, initial_value=wanted["method"],
                                           disabled=not content.editable)
            h["std_threshold"] = gui.add_slider("τσ (8-bit)", 0.0, 20.0, 0.1, float(wanted["std_threshold"]),
                                                disabled=not content.editable,
                                                hint="lambertian if the colour spread σ ≤ τσ (8-bit levels)")
            h["z_threshold"] = gui.add_slider("τz", 0.0, 12.0, 0.1, float(wanted["z_threshold"]),
                                              disabled=not content.editable, hint="outlier rays: z-score > τz")
            h["class_info"] = gui.add_markdown("…")
            for c in FroxelClass:
                h[f"class_{int(c)}"] = gui.add_checkbox(CLASS_NAMES[c], int(c) in wanted["classes"],
                                                        hint="draw this class's froxels in the point cloud")
        with gui.add_folder("Display"):
            h["show_render"] = gui.add_checkbox("froxwarp render", wanted["show_render"],
                                                hint="the view rendered by froxwarp's splatting renderer")
            h["show_points"] = gui.add_checkbox("froxel points", wanted["show_points"])
            h["show_cameras"] = gui.add_checkbox("capture cameras", wanted["show_cameras"])
            h["color_by"] = gui.add_dropdown("colour by", COLOR_BY, initial_value=wanted["color_by"])
            h["budget"] = gui.add_slider("point budget", 1000, max(1000, int(wanted["budget_max"])), 1000,
                                         int(min(wanted["budget"], max(1000, wanted["budget_max"]))))
            h["point_scale"] = gui.add_slider("point size", 0.25, 4.0, 0.25, float(wanted["point_scale"]))
            h["points_info"] = gui.add_markdown("…")
        if content.is_video:
            frames = content.frames
            step = 1.0 / (4 * content.time_subdivisions)
            with gui.add_folder("Time"):
                h["time"] = gui.add_slider("time (frames)", float(frames.start), float(frames.stop) - step, step,
                                           float(wanted["time"]), hint="recording frames; sub-frame times allowed")
                h["playing"] = gui.add_checkbox("play", False)
                h["speed"] = gui.add_slider("speed", 0.05, 2.0, 0.05, 0.25, hint="× the recording's frame rate")
                h["hold"] = gui.add_dropdown("hold", tuple(HOLDS), initial_value=wanted["hold"],
                                             hint="latest: the time's slice first; all: every group's last capture")
        with gui.add_folder("View"):
            names = tuple(f"camera {k}" for k in range(len(content.cameras)))
            h["camera"] = gui.add_dropdown("capture camera", names, initial_value=names[0])
            h["goto"] = gui.add_button("go to capture camera")
            h["render_info"] = gui.add_markdown("…")

        @h["goto"].on_click
        def _(event) -> None:
            if event.client is not None:
                goto(event.client, names.index(h["camera"].value))

        for name in ("field", "method", "std_threshold", "z_threshold", "show_render", "show_points",
                     "show_cameras", "color_by", "budget", "point_scale", "time", "playing", "speed", "hold"):
            if name in h:
                h[name].on_update(self._forward(name))
        for c in FroxelClass:
            h[f"class_{int(c)}"].on_update(lambda _event: self._classes_changed())

    def _forward(self, name: str):
        def callback(_event) -> None:
            self._request(**{name: self.handles[name].value})

        return callback

    def _classes_changed(self) -> None:
        self._request(classes=frozenset(int(c) for c in FroxelClass if self.handles[f"class_{int(c)}"].value))

    # -- programmatic control and the numbers shown ---------------------------------------------------------
    def set(self, name: str, value: Any) -> None:
        """Set a control as a user would (its callback runs); ``classes`` takes a set of class values."""
        if name == "classes":
            for c in FroxelClass:
                self.handles[f"class_{int(c)}"].value = int(c) in value
            return
        if name not in self.handles:
            raise KeyError(f"no control {name!r} here")
        self.handles[name].value = value

    def show(self, name: str, markdown: str) -> None:
        """Replace the text of an info line (``field_info``, ``class_info``, ``points_info``, ``render_info``)."""
        handle = self.handles[name]
        if handle.content != markdown:
            handle.content = markdown
