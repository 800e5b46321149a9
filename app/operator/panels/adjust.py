"""Adjust panel: sliders for the nudge (mm / degrees), the offsets read-out, Reset, Snap.

Slider ranges are :data:`app.operator.offsets.BOUNDS` in display units. A slider event
from the browser goes to the view (which clips and moves the gizmo); the view writes the
sliders back with ``.value`` — viser then calls ``on_update`` with ``client=None``, which
is ignored here, so there is no feedback loop.
"""

from __future__ import annotations

import math
from typing import Any

from app.operator.offsets import BOUNDS, LINEAR_FIELDS, Offsets

LABELS = {
    "depth": "Depth (mm)",
    "lateral": "Lateral, closing axis (mm)",
    "height": "Lateral, thickness axis (mm)",
    "tilt_closing": "Tilt about closing (°)",
    "tilt_thickness": "Tilt about thickness (°)",
}


def to_display(name: str, value: float) -> float:
    return value * 1000.0 if name in LINEAR_FIELDS else math.degrees(value)


def from_display(name: str, value: float) -> float:
    return value / 1000.0 if name in LINEAR_FIELDS else math.radians(value)


class AdjustPanel:
    def __init__(self, view: Any) -> None:
        self.view = view
        gui = view.client.gui
        self.sliders: dict[str, Any] = {}
        with gui.add_folder("Adjust (Fin-ray pose)"):
            for name, (lo, hi) in BOUNDS.items():
                step = 0.5
                s = gui.add_slider(LABELS[name], round(to_display(name, lo), 3),
                                   round(to_display(name, hi), 3), step, 0.0, disabled=True)
                s.on_update(self._make_cb(name))
                self.sliders[name] = s
            self.readout = gui.add_markdown("Offsets from rigid: —")
            self.reset = gui.add_button("Reset", disabled=True)
            self.snap = gui.add_button("Snap to prediction", color="cyan", disabled=True)
        self.reset.on_click(lambda e: e.client is not None and self.view.do_reset())
        self.snap.on_click(lambda e: e.client is not None and self.view.do_snap())

    def _make_cb(self, name: str):
        async def cb(event: Any) -> None:
            if event.client is None:
                return
            self.view.do_slider(name, from_display(name, float(event.target.value)))

        return cb

    def enable(self, on: bool) -> None:
        for s in self.sliders.values():
            s.disabled = not on
        self.reset.disabled = not on
        self.snap.disabled = not on

    def render(self, offsets: Offsets) -> None:
        for name, s in self.sliders.items():
            s.value = round(to_display(name, getattr(offsets, name)), 3)
        self.readout.content = "Offsets from rigid: " + offsets.describe()
