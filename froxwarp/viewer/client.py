"""A headless viser client in Python: what a browser tab does, over viser's own websocket protocol (msgpack
messages; server → client windows zstd-compressed, binary buffers appended). For tests, benchmarks and scripts
that drive a viewer without a browser; it uses viser's message classes (``viser._messages``), so it follows the
installed viser's wire format (written against viser 1.1).

It connects with the server's version as subprotocol, applies the initial camera, reports its camera
(``ViewerCameraMessage``: OpenCV pose ``T_world_camera``, vertical fov, canvas size) as the browser does
after every camera change, answers the server's camera commands (``SetCameraPosition`` / ``LookAt`` /
``UpDirection`` / ``Fov``) by moving and reporting again, records GUI elements by label and their updates,
sends GUI edits (``GuiUpdateMessage``) and decodes the background images the server sends.
"""

from __future__ import annotations

import io
import threading
import time

import msgspec
import numpy as np
import viser
import zstandard
from viser import _messages
from viser import transforms as vtf
from websockets.sync.client import connect

__all__ = ["HeadlessClient"]


class HeadlessClient:
    """One client tab of a viser server at ``port`` with a canvas of ``width × height`` pixels."""

    def __init__(self, port: int, *, width: int = 320, height: int = 200, host: str = "127.0.0.1"):
        self.width, self.height = width, height
        self.position = np.zeros(3)
        self.look_at = np.array([0.0, 0.0, 1.0])
        self.up = np.array([0.0, -1.0, 0.0])
        self.fov = 1.0
        self.gui: dict[str, dict] = {}  # label -> {"uuid", "type", "value", "content"}
        self.backgrounds: list[np.ndarray] = []
        self.message_types: set[str] = set()
        self._cond = threading.Condition()
        self._replayed = False
        self._ws = connect(f"ws://{host}:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None)
        self._closed = False
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()
        with self._cond:
            if not self._cond.wait_for(lambda: self._replayed, timeout=20):
                raise TimeoutError("no replay from the viser server")
        self.send_camera()

    # -- the camera -------------------------------------------------------------------------------------
    @property
    def wxyz(self) -> np.ndarray:
        z = self.look_at - self.position
        z /= np.linalg.norm(z)
        y = -self.up - np.dot(-self.up, z) * z
        y /= np.linalg.norm(y)
        return vtf.SO3.from_matrix(np.stack([np.cross(y, z), y, z], axis=1)).wxyz

    def send_camera(self) -> None:
        """Report the camera to the server (as the browser does whenever it moves)."""
        msg = _messages.ViewerCameraMessage(
            wxyz=tuple(float(v) for v in self.wxyz), position=tuple(float(v) for v in self.position),
            fov=float(self.fov), near=0.01, far=1000.0, image_height=self.height, image_width=self.width,
            look_at=tuple(float(v) for v in self.look_at), up_direction=tuple(float(v) for v in self.up))
        self._send(msg)

    def move(self, position, look_at=None) -> None:
        """Fly the camera to ``position`` (looking at ``look_at``, default: keep the look direction)."""
        position = np.asarray(position, dtype=np.float64)
        self.look_at = self.look_at + (position - self.position) if look_at is None else np.asarray(look_at, float)
        self.position = position
        self.send_camera()

    # -- GUI ----------------------------------------------------------------------------------------------
    def set_gui(self, label: str, value) -> None:
        """Edit a control as a user would."""
        self._send(_messages.GuiUpdateMessage(self.gui[label]["uuid"], {"value": value}))

    def gui_text(self, label_or_uuid: str) -> str:
        with self._cond:
            for entry in self.gui.values():
                if entry["uuid"] == label_or_uuid:
                    return entry.get("content", "")
            return self.gui[label_or_uuid].get("content", "")

    def markdowns(self) -> list[str]:
        with self._cond:
            return [e.get("content", "") for e in self.gui.values() if e["type"] == "GuiMarkdownMessage"]

    def wait_background(self, count: int, timeout: float = 30.0) -> np.ndarray:
        """The background image number ``count`` (from 1), waiting for it."""
        with self._cond:
            if not self._cond.wait_for(lambda: len(self.backgrounds) >= count, timeout=timeout):
                raise TimeoutError(f"only {len(self.backgrounds)} background image(s) within {timeout} s")
            return self.backgrounds[count - 1]

    def wait_message(self, kind: str, timeout: float = 30.0) -> None:
        """Wait until a message of type ``kind`` (e.g. ``"PointCloudMessage"``) has arrived."""
        with self._cond:
            if not self._cond.wait_for(lambda: kind in self.message_types, timeout=timeout):
                raise TimeoutError(f"no {kind} within {timeout} s")

    def wait_quiet(self, seconds: float = 1.0, timeout: float = 30.0) -> int:
        """Wait until no background image arrived for ``seconds``; returns how many arrived in all."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            n = len(self.backgrounds)
            time.sleep(seconds)
            if len(self.backgrounds) == n:
                return n
        raise TimeoutError("background images kept arriving")

    def close(self) -> None:
        self._closed = True
        self._ws.close()
        self._thread.join(timeout=5)

    # -- the wire ------------------------------------------------------------------------------------------
    def _send(self, message) -> None:
        self._ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def _receive(self) -> None:
        from PIL import Image

        decompressor = zstandard.ZstdDecompressor()
        while not self._closed:
            try:
                raw = self._ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - connection closed
                return
            n_inner = int.from_bytes(raw[:8], "little")
            n_comp = int.from_bytes(raw[8:16], "little")
            window = msgspec.msgpack.decode(decompressor.decompress(raw[16:16 + n_comp], max_output_size=n_inner))
            moved = False
            with self._cond:
                for m in window["messages"]:
                    kind = m["type"]
                    self.message_types.add(kind)
                    if kind == "ReplayDoneMessage":
                        self._replayed = True
                    elif kind == "SetCameraPositionMessage":  # the server sends the shifted look-at after it
                        self.position, moved = np.asarray(m["position"], float), True
                    elif kind == "SetCameraLookAtMessage":
                        self.look_at, moved = np.asarray(m["look_at"], float), True
                    elif kind == "SetCameraUpDirectionMessage":
                        self.up, moved = np.asarray(m["position"], float), True  # viser names the field so
                    elif kind == "SetCameraFovMessage":
                        self.fov, moved = float(m["fov"]), True
                    elif kind == "BackgroundImageMessage" and m.get("rgb_data"):
                        self.backgrounds.append(np.asarray(Image.open(io.BytesIO(m["rgb_data"])).convert("RGB")))
                    elif kind.startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
                        props = m["props"]
                        label = props.get("label") or m["uuid"]
                        self.gui[label] = {"uuid": m["uuid"], "type": kind, "value": m.get("value"),
                                           "content": props.get("_markdown", "")}
                    elif kind == "GuiUpdateMessage":
                        for entry in self.gui.values():
                            if entry["uuid"] == m["uuid"]:
                                entry.update(m["updates"])
                                if "_markdown" in m["updates"]:
                                    entry["content"] = m["updates"]["_markdown"]
                self._cond.notify_all()
            if moved and self._replayed and not self._closed:
                try:
                    self.send_camera()
                except Exception:  # noqa: BLE001 - closed meanwhile
                    return
