"""Login modal: nothing else of the page exists until a token is accepted."""

from __future__ import annotations

from typing import Any


class LoginPanel:
    def __init__(self, view: Any, prefill: str = "") -> None:
        self.view = view
        gui = view.client.gui
        self.modal = gui.add_modal("softgrasp operator station — log in")
        with self.modal:
            gui.add_markdown("Enter your operator token (an admin creates one with "
                             "`softgrasp db create-operator NAME`).")
            self.token = gui.add_text("Token", prefill, hint="operator token")
            self.button = gui.add_button("Log in", color="green")
        self.button.on_click(self._on_click)

    def _on_click(self, event: Any) -> None:
        if event.client is None:
            return
        self.view.try_login(self.token.value)

    def close(self) -> None:
        if not self.modal.closed:
            self.modal.close()
