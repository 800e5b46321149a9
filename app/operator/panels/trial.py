"""Save / Undo, Execute (with blind A/B), the suggested outcome and Success / Failure."""

from __future__ import annotations

from typing import Any


class TrialPanel:
    def __init__(self, view: Any) -> None:
        self.view = view
        gui = view.client.gui
        with gui.add_folder("Save and label"):
            self.save = gui.add_button("Save pair (S)", color="green", disabled=True)
            self.undo = gui.add_button("Undo last save (U)", disabled=True)
            self.blind = gui.add_checkbox("Blind A/B trials", False,
                                          hint="Execute runs the rigid or the CFM pose at random; "
                                               "the source is shown after labelling")
            self.execute = gui.add_button("Execute (E)", color="blue", disabled=True)
            self.status = gui.add_markdown("")
            self.success = gui.add_button("Success (Y)", color="teal", disabled=True)
            self.failure = gui.add_button("Failure (X)", color="red", disabled=True)
        self.save.on_click(self._guard(self.view.do_save))
        self.undo.on_click(self._guard(self.view.do_undo))
        self.execute.on_click(self._guard(self.view.do_execute))
        self.success.on_click(self._guard(lambda: self.view.do_label("success")))
        self.failure.on_click(self._guard(lambda: self.view.do_label("failure")))
        self.blind.on_update(self._on_blind)

    @staticmethod
    def _guard(fn):
        def cb(event: Any) -> None:
            if event.client is not None:
                fn()

        return cb

    def _on_blind(self, event: Any) -> None:
        if event.client is None:
            return
        self.view.do_blind(bool(self.blind.value))

    def render(self, can_save: bool, can_undo: bool, can_execute: bool, pending: Any,
               message: str = "") -> None:
        self.save.disabled = not can_save
        self.undo.disabled = not can_undo
        self.execute.disabled = not can_execute or pending is not None
        self.success.disabled = pending is None
        self.failure.disabled = pending is None
        if message:
            self.status.content = message
        elif pending is not None:
            src = "hidden (blind)" if pending.blind else pending.pose_source
            sug = pending.suggested or "none measured"
            self.status.content = (f"Trial **#{pending.trial_id}** — pose: {src}; suggested "
                                   f"outcome: **{sug}**. Label it.")
        else:
            self.status.content = ""
