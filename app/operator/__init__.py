"""The operator station: a viser page per browser tab (DESIGN §1, issue 7).

* :mod:`app.operator.offsets` — the bounded nudge (depth, lateral, height, two tilts).
* :mod:`app.operator.session` — :class:`OperatorSession`, the per-tab state machine
  (login → capture → select → nudge → save/undo → execute → label), no viser.
* :mod:`app.operator.scene` — drawing the 3D scene of one client.
* :mod:`app.operator.panels` — one module per GUI panel (thin).
* :mod:`app.operator.client_view` — wires one client's panels to its session.
* :mod:`app.operator.station` — :class:`OperatorStation`, owns the ViserServer side.

Using the page
--------------
* Log in: type the token (``softgrasp db create-operator NAME``) in the modal, or open the
  link :func:`app.operator.station.login_url` prints (``softgrasp demo`` does); the token
  is then kept in the tab's localStorage, so a reload logs in again and resumes the
  operator's current capture. "Log out" forgets it.
* Capture → the cloud (float32) and the ranked rigid proposals (magenta; selected bright);
  the best one is selected with the Fin-ray gripper (green) on a gizmo in its grasp frame.
* Adjust with the gizmo or the sliders (depth −20…+80 mm along the approach, lateral
  ±30 mm along closing / thickness, tilt ±30° about closing / thickness); offsets are
  shown in mm and degrees; the server clips every value. Reset; Snap to prediction (the
  CFM pose, cyan, with its flow path).
* Save pair / Undo last save; Execute (animated pre-grasp → grasp → lift → hold), the
  measured outcome is shown as a suggestion, Success / Failure writes the label.
* Blind A/B: Execute runs the rigid or the CFM pose at random (Trial.blind); the
  prediction, the gizmo and the animation are hidden, the source is shown after labelling.
* Keyboard (viser commands): S save, U undo, E execute, Y success, X failure, N next
  proposal, C new capture.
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
