"""``OperatorStation``: owns the viser side of the operator station (one per process).

* Every connecting tab gets a :class:`ClientView` with its own
  :class:`~app.operator.session.OperatorSession`; all scene nodes and GUI elements are
  client-scoped, so two operators never share a gizmo, and nothing is shown before the
  tab's login is accepted.
* The operator's current capture id lives server-side (:class:`CurrentCaptures`), so a
  reload (a new viser client) resumes it after logging in again.
* Logging in again after a reload is automatic: the accepted token is kept in the tab's
  ``localStorage`` (viser's ``client.local_storage``) and tried on connect.
* Login link: viser's page never sends its URL's query string to the server, so
  ``?token=`` cannot be read. The link instead uses viser's documented ``?websocket=``
  parameter, pointing the page's websocket at ``ws://host:port/login/<token>``; the
  server reads the token from the websocket request path (:func:`login_url`).
* A background thread polls the model registry; when the active model changes every
  tab's preview is refreshed (a model that fails to load → a notification).
"""

from __future__ import annotations

import contextlib
import logging
import random
import threading
import urllib.parse
from typing import Any

from app.operator.client_view import TOKEN_KEY, ClientView
from app.operator.session import CurrentCaptures, OperatorSession

log = logging.getLogger(__name__)

LOGIN_PATH = "/login/"


def login_url(host: str, port: int, token: str) -> str:
    """A link that opens the station and logs ``token`` in (no typing)."""
    ws = f"ws://{host}:{port}{LOGIN_PATH}{urllib.parse.quote(token, safe='')}"
    return f"http://{host}:{port}/?websocket={urllib.parse.quote(ws, safe='')}"


class OperatorStation:
    """Attach with ``OperatorStation(server, ctx).attach()`` after ``build_context``.

    ``registry``: an ``app.registry.ModelRegistry`` (created from ``ctx`` when omitted and
    available); ``robot``: an execution backend (default ``robot_from_settings(settings)``);
    ``prefill_token``: shown pre-filled in the login modal (for a local demo only).
    """

    def __init__(self, server: Any, ctx: Any, registry: Any = None, robot: Any = None,
                 prefill_token: str | None = None, poll_s: float = 2.0,
                 seed: int | None = None) -> None:
        self.server = server
        self.ctx = ctx
        self.registry = registry if registry is not None else self._default_registry(ctx)
        self.robot = robot
        self.prefill_token = prefill_token
        self.poll_s = poll_s
        self.current = CurrentCaptures()
        self.views: dict[int, ClientView] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._rng = random.Random(seed)
        self._thread: threading.Thread | None = None

    @staticmethod
    def _default_registry(ctx: Any) -> Any:
        try:
            from app.registry import get_registry
        except ImportError:
            log.warning("app.registry not available: no CFM preview")
            return None
        return get_registry(ctx)

    # ------------------------------------------------------------------ lifecycle
    def attach(self) -> OperatorStation:
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self.server.scene.set_up_direction("+z")
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        if self.registry is not None and self.poll_s > 0:
            self._thread = threading.Thread(target=self._watch_models, name="operator-models",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def _on_connect(self, client: Any) -> None:
        session = OperatorSession(self.ctx, self.current, self.registry, self.robot,
                                  rng=random.Random(self._rng.random()))
        view = ClientView(self, client, session)
        with self._lock:
            self.views[client.client_id] = view
        token = self._token_from_ws_path(client.client_id)
        if token is None:
            try:
                token = client.local_storage.get_item(TOKEN_KEY, timeout=3.0)
            except Exception:
                token = None
        if token and not view.try_login(token, remember=True):
            with contextlib.suppress(Exception):  # a stale stored token: forget it
                client.local_storage.remove_item(TOKEN_KEY)

    def _on_disconnect(self, client: Any) -> None:
        with self._lock:
            view = self.views.pop(client.client_id, None)
        if view is not None:
            view.scene.stop_animation()

    def _token_from_ws_path(self, client_id: int) -> str | None:
        """Token from a ``/login/<token>`` websocket path (see :func:`login_url`)."""
        try:  # viser keeps the websocket connection privately; be defensive
            conn = self.server._websock_server._live_connections.get(client_id)
            path = conn.request.path if conn is not None and conn.request is not None else ""
        except AttributeError:
            return None
        path = path.partition("?")[0]
        if not path.startswith(LOGIN_PATH):
            return None
        return urllib.parse.unquote(path[len(LOGIN_PATH):]) or None

    def view_for(self, client_id: int) -> ClientView | None:
        with self._lock:
            return self.views.get(client_id)

    # ------------------------------------------------------------------ model watch
    def _watch_models(self) -> None:
        last = self._safe_active()
        while not self._stop.wait(self.poll_s):
            now = self._safe_active()
            if now == last:
                continue
            last = now
            with self._lock:
                views = list(self.views.values())
            for v in views:
                try:
                    v.on_model_changed()
                except Exception:  # pragma: no cover
                    log.exception("preview refresh failed")

    def _safe_active(self) -> Any:
        try:
            return self.registry.active()
        except Exception as exc:
            return f"error: {exc}"
