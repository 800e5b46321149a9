"""Fixtures for the operator-station tests: a real SQLite context and operators."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.config import load_settings
from app.context import AppContext, build_context

#: A scene the built-in proposer finds grasps on quickly (synthetic camera, fixed seed).
OBJECT = "005_tomato_soup_can"
SEED = 3


@dataclass
class Station:
    ctx: AppContext
    admin: Any
    admin_token: str
    operator: Any
    operator_token: str


def make_context(tmp_path: Path, **overrides: Any) -> Station:
    """A migrated SQLite database under ``tmp_path`` with one admin and one operator."""
    from app.auth import create_operator

    settings = load_settings(data_dir=tmp_path / "data", **overrides)
    ctx = build_context(settings)
    with ctx.transaction() as s:
        admin, admin_token = create_operator(s, "ada", "admin")
        op, op_token = create_operator(s, "olga", "operator")
    return Station(ctx, admin, admin_token, op, op_token)



class ProtocolClient:
    """A websocket client speaking viser's own protocol (what the browser page sends).

    It announces a camera (viser counts a client as connected after its first camera
    message), drains and counts every server message in a thread, and can send the
    client → server messages a page sends: GUI updates, button clicks, gizmo drags,
    command-palette triggers. Used where a browser would only add minutes.
    """

    def __init__(self, port: int) -> None:
        import threading

        import msgspec
        import viser
        from websockets.sync.client import connect

        self._encode = msgspec.msgpack.encode
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None)
        self.received = 0
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()
        self.send("ViewerCameraMessage", wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.5, 0.5, 0.5),
                  fov=1.0, near=0.01, far=100.0, image_height=720, image_width=1280,
                  look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0))

    def _drain(self) -> None:
        try:
            for _ in self.ws:
                self.received += 1
        except Exception:  # closed
            pass

    def send(self, type_: str, **fields: Any) -> None:
        self.ws.send(self._encode({"type": type_, **fields}))

    def set_gui(self, handle: Any, value: Any) -> None:
        """What the page sends when an input changes (or a button is clicked: True)."""
        self.send("GuiUpdateMessage", uuid=handle._impl.uuid, updates={"value": value})

    def drag_gizmo(self, name: str, owner: int, poses: list[tuple[tuple, tuple]]) -> None:
        """Drag start, one update per (wxyz, position), drag end — as the browser does."""
        self.send("TransformControlsDragStartMessage", name=name, owner=str(owner))
        for wxyz, position in poses:
            self.send("TransformControlsUpdateMessage", name=name,
                      wxyz=tuple(map(float, wxyz)), position=tuple(map(float, position)),
                      owner=str(owner))
        self.send("TransformControlsDragEndMessage", name=name, owner=str(owner))

    def trigger(self, command: Any) -> None:
        self.send("CommandTriggerMessage", uuid=command._impl.uuid)

    def close(self) -> None:
        self.ws.close()
