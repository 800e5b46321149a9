"""One module per panel of the operator page; each builds its GUI and forwards events.

Panels hold no state of their own beyond their handles: they call the
:class:`app.operator.client_view.ClientView` for every action, and the view calls their
``render`` methods. Every ``on_update`` callback ignores events with ``client is None``
(viser fires those when Python itself sets ``.value``), which is what keeps the
gizmo ↔ slider synchronisation free of feedback loops.
"""
