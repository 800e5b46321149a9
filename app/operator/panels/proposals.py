"""Ranked rigid proposals: a dropdown (rank, score, width), Prev/Next, and a table."""

from __future__ import annotations

from typing import Any

NONE = "(none)"


def label(p: Any) -> str:
    return f"#{p.rank + 1}  score {p.score:.3f}  width {p.width * 1000:.0f} mm"


class ProposalsPanel:
    def __init__(self, view: Any) -> None:
        self.view = view
        gui = view.client.gui
        with gui.add_folder("Proposals"):
            self.dropdown = gui.add_dropdown("Rigid grasp", [NONE], initial_value=NONE)
            self.prev = gui.add_button("Prev")
            self.next = gui.add_button("Next (N)")
            with gui.add_folder("Ranked list", expand_by_default=False):
                self.table = gui.add_markdown("")
        self._labels: list[str] = []
        self.dropdown.on_update(self._on_pick)
        self.prev.on_click(lambda e: e.client is not None and self.view.do_next(-1))
        self.next.on_click(lambda e: e.client is not None and self.view.do_next(1))

    def _on_pick(self, event: Any) -> None:
        if event.client is None or self.dropdown.value not in self._labels:
            return
        self.view.do_select(self._labels.index(self.dropdown.value))

    def select(self, selected: int) -> None:
        """Show the selection (value only; the list itself is unchanged)."""
        if 0 <= selected < len(self._labels):
            self.dropdown.value = self._labels[selected]

    def render(self, proposals: list[Any], selected: int | None) -> None:
        self._labels = [label(p) for p in proposals]
        self.dropdown.options = [NONE, *self._labels]
        self.dropdown.value = self._labels[selected] if selected is not None else NONE
        rows = ["| rank | score | width |", "|---:|---:|---:|"]
        for p in proposals[:20]:
            rows.append(f"| {p.rank + 1} | {p.score:.3f} | {p.width * 1000:.0f} mm |")
        self.table.content = "\n".join(rows) if proposals else "No proposals."
