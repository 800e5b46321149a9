"""Preview read-out: which model is active and what it predicts for the selected grasp."""

from __future__ import annotations

from typing import Any


class PreviewPanel:
    def __init__(self, view: Any) -> None:
        gui = view.client.gui
        with gui.add_folder("CFM preview"):
            self.md = gui.add_markdown("No model active.")
            self.show = gui.add_checkbox("Show prediction (cyan)", True)
        self.view = view
        self.show.on_update(self._on_show)

    def _on_show(self, event: Any) -> None:
        if event.client is None:
            return
        self.view.render_preview()

    def render(self, preview: Any, hidden_reason: str = "") -> None:
        if hidden_reason:
            self.md.content = hidden_reason
        elif preview is None:
            self.md.content = "Select a proposal to preview."
        elif preview.status == "ok":
            n = 0 if preview.trajectory is None else len(preview.trajectory)
            self.md.content = (f"Model **v{preview.model_version_id}** — cyan gripper = "
                               f"prediction, line = flow path ({n} steps).")
        elif preview.status == "no_model":
            self.md.content = "No model active (train one from the dashboard)."
        else:
            self.md.content = f"Preview unavailable: {preview.message}"
