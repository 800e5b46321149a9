"""Counters: live pairs today, for the current object, by this operator."""

from __future__ import annotations

from typing import Any


class CountersPanel:
    def __init__(self, view: Any) -> None:
        gui = view.client.gui
        with gui.add_folder("Counters"):
            self.md = gui.add_markdown("")

    def render(self, counts: dict[str, int], operator_name: str) -> None:
        self.md.content = (f"Pairs today: **{counts['today']}** · this object: "
                           f"**{counts['object']}** · {operator_name}: **{counts['operator']}**")
