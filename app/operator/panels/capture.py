"""Capture panel: object choice (synthetic camera) or live camera, seed, Capture button."""

from __future__ import annotations

from typing import Any

RANDOM = "(random object)"


class CapturePanel:
    def __init__(self, view: Any, object_names: list[str], camera: str) -> None:
        self.view = view
        self.object_names = list(object_names)
        gui = view.client.gui
        with gui.add_folder("Capture"):
            self.camera = gui.add_markdown(f"Camera: **{camera}**")
            self.object = gui.add_dropdown("Object", [RANDOM, *object_names], initial_value=RANDOM,
                                           visible=camera == "synthetic")
            self.seed = gui.add_number("Seed (−1 = any)", -1, min=-1, step=1,
                                       visible=camera == "synthetic")
            self.button = gui.add_button("Capture", hint="new capture (C)")
            self.status = gui.add_markdown("No capture yet.")
        self.button.on_click(self._on_click)

    def _on_click(self, event: Any) -> None:
        if event.client is None:
            return
        self.view.do_capture()

    def request(self) -> tuple[str | None, int | None]:
        name = None if self.object.value == RANDOM else str(self.object.value)
        seed = int(self.seed.value)
        return name, (None if seed < 0 else seed)

    def render(self, capture: Any, object_name: str | None, n_points: int, n_props: int,
               ms: float | None = None) -> None:
        took = f" in {ms:.0f} ms" if ms is not None else ""
        self.status.content = (f"Capture **#{capture.id}** ({capture.source}) — "
                               f"{object_name or 'unknown object'}, {n_points} points, "
                               f"{n_props} proposals{took}")
