"""The operator station: a viser page per browser tab (DESIGN §1, issue 7).

* :mod:`app.operator.offsets` — the bounded nudge (depth, lateral, height, two tilts).
* :mod:`app.operator.session` — :class:`OperatorSession`, the per-tab state machine
  (login → capture → select → nudge → save/undo → execute → label), no viser.
* :mod:`app.operator.scene` — drawing the 3D scene of one client.
* :mod:`app.operator.panels` — one module per GUI panel (thin).
* :mod:`app.operator.client_view` — wires one client's panels to its session.
* :mod:`app.operator.station` — :class:`OperatorStation`, owns the ViserServer side.
"""

from __future__ import annotations

from app.operator.offsets import BOUNDS, Offsets
from app.operator.session import CurrentCaptures, OperatorSession, StationError

__all__ = ["BOUNDS", "CurrentCaptures", "Offsets", "OperatorSession", "OperatorStation",
           "StationError"]


def __getattr__(name: str):
    if name == "OperatorStation":
        from app.operator.station import OperatorStation

        return OperatorStation
    raise AttributeError(name)
