"""One browser tab: its :class:`OperatorSession`, its scene and its panels, wired together.

Actions (``do_*``) run the session method, turn a :class:`StationError` into a red
notification (nothing written), and re-render what changed. Each write gets a green
notification. Timings of the last actions are kept in :attr:`ClientView.timings` (ms) for
``benchmarks/operator.py``.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.operator.offsets import offsets_from_local
from app.operator.panels.adjust import AdjustPanel
from app.operator.panels.capture import CapturePanel
from app.operator.panels.counters import CountersPanel
from app.operator.panels.login import LoginPanel
from app.operator.panels.preview import PreviewPanel
from app.operator.panels.proposals import ProposalsPanel
from app.operator.panels.trial import TrialPanel
from app.operator.scene import SceneView
from app.operator.session import OperatorSession, StationError
from collector.geometry import Pose

log = logging.getLogger(__name__)

TOKEN_KEY = "softgrasp.operator_token"


class ClientView:
    def __init__(self, station: Any, client: Any, session: OperatorSession) -> None:
        self.station = station
        self.client = client
        self.session = session
        self.scene = SceneView(client)
        self.timings: dict[str, float] = {}
        self._busy = threading.Lock()
        self.panels_built = threading.Event()
        self._last_model_error = ""
        self.login = LoginPanel(self, prefill=station.prefill_token or "")

    # ------------------------------------------------------------------ helpers
    def notify(self, title: str, body: str, color: str = "green", seconds: float = 4.0) -> None:
        with contextlib.suppress(Exception):  # the tab may be gone
            self.client.add_notification(title, body, color=color, auto_close_seconds=seconds)

    def _run(self, name: str, fn: Callable[[], Any], busy: bool = False) -> Any:
        """Run an action; StationError → red notification; any other error → logged + notified."""
        if busy and not self._busy.acquire(blocking=False):
            self.notify("Busy", f"Still working on the previous request ({name} ignored).",
                        "yellow")
            return None
        t0 = time.perf_counter()
        try:
            return fn()
        except StationError as exc:
            self.notify(exc.title, str(exc), "red", 6.0)
        except Exception as exc:  # keep the tab alive whatever happens
            log.exception("operator action %s failed", name)
            self.notify("Error", f"{name} failed: {type(exc).__name__}: {exc}", "red", 8.0)
        finally:
            self.timings[name] = (time.perf_counter() - t0) * 1000.0
            if busy:
                self._busy.release()
        return None

    # ------------------------------------------------------------------ login
    def try_login(self, token: str, remember: bool = True) -> bool:
        def go() -> bool:
            op = self.session.login(token)
            self.login.close()
            if remember:
                with contextlib.suppress(Exception):
                    self.client.local_storage.set_item(TOKEN_KEY, token.strip())
            self.build_panels()
            self.notify("Logged in", f"{op.name} ({op.role})", "green", 3.0)
            resumed = self.session.resume()
            if resumed is not None:
                self.render_capture()
                self.notify("Resumed", f"capture #{resumed.id}", "blue", 3.0)
            self.render_counters()
            return True

        return bool(self._run("login", go))

    def build_panels(self) -> None:
        from collector.objects import list_objects

        settings = self.station.ctx.settings
        gui = self.client.gui
        gui.set_panel_label(f"softgrasp — {self.session.operator.name}")
        names = [o.name for o in list_objects()]
        self.counters_panel = CountersPanel(self)
        self.capture_panel = CapturePanel(self, names, settings.camera)
        self.proposals_panel = ProposalsPanel(self)
        self.adjust_panel = AdjustPanel(self)
        self.preview_panel = PreviewPanel(self)
        self.trial_panel = TrialPanel(self)
        self.logout_button = gui.add_button("Log out", hint="forget the token in this browser")
        self.logout_button.on_click(lambda e: e.client is not None and self.do_logout())
        self._commands()
        self.panels_built.set()

    def _commands(self) -> None:
        gui = self.client.gui
        table = [
            ("Save pair", "S", self.do_save),
            ("Undo last save", "U", self.do_undo),
            ("Execute", "E", self.do_execute),
            ("Label success", "Y", lambda: self.do_label("success")),
            ("Label failure", "X", lambda: self.do_label("failure")),
            ("Next proposal", "N", lambda: self.do_next(1)),
            ("New capture", "C", self.do_capture),
        ]
        self.commands: dict[str, Any] = {}
        for label, key, fn in table:
            cmd = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
            self.commands[label] = cmd

            def cb(event: Any, fn=fn) -> None:
                if event.client is not None:
                    fn()

            cmd.on_trigger(cb)

    def do_logout(self) -> None:
        """Forget the token in this browser, drop this tab's state, show the login again."""
        with contextlib.suppress(Exception):
            self.client.local_storage.remove_item(TOKEN_KEY)
        self.scene.clear()
        self.client.gui.reset()
        self.session.logout()
        self.panels_built.clear()
        self.login = LoginPanel(self)

    # ------------------------------------------------------------------ actions
    def do_capture(self) -> None:
        def go() -> None:
            name, seed = self.capture_panel.request()
            if name is None and self.station.ctx.settings.camera == "synthetic":
                name = self.session.rng.choice(self.capture_panel.object_names)
            self.capture_panel.status.content = "Capturing…"
            self.session.new_capture(name, seed)
            self.render_capture()
            self.notify("Capture saved", f"capture #{self.session.capture.id}, "
                        f"{len(self.session.proposals)} proposals", "green", 3.0)
            self.render_counters()

        self._run("capture", go, busy=True)

    def do_select(self, index: int) -> None:
        def go() -> None:
            self.session.select(index, preview=False)
            self._selected_then_preview()

        self._run("select", go)

    def do_next(self, step: int) -> None:
        def go() -> None:
            self.session.select_next(step, preview=False)
            self._selected_then_preview()

        self._run("select", go)

    def _selected_then_preview(self) -> None:
        """Send the selection (gizmo, meshes) at once, then solve and send the preview."""
        self.render_selection()
        self.client.flush()
        self.session.refresh_preview()
        self.render_preview()
        p = self.session.preview
        if p is not None and p.status == "error" and p.message != self._last_model_error:
            self._last_model_error = p.message  # once per failure, not on every selection
            self.notify("Model failed to load", p.message, "red", 8.0)

    def do_slider(self, name: str, value: float) -> None:
        def go() -> None:
            applied = self.session.set_field(name, value)
            self.scene.set_gizmo(applied)
            if abs(getattr(applied, name) - value) > 1e-12:  # clipped: show the real value
                self.adjust_panel.render(applied)
            else:
                self.adjust_panel.readout.content = "Offsets from rigid: " + applied.describe()

        self._run("slider", go)

    async def on_gizmo(self, event: Any) -> None:
        """Gizmo drag (async: in order, on viser's loop). Bounds are applied server-side."""
        if event.client is None:
            return

        def go() -> None:
            raw = offsets_from_local(event.target.wxyz, event.target.position)
            applied = self.session.set_offsets(raw)
            off_bounds = not np.allclose(
                [getattr(raw, k) for k in ("depth", "lateral", "height")],
                [applied.depth, applied.lateral, applied.height], atol=1e-9)
            if event.phase == "end" or off_bounds:
                self.scene.set_gizmo(applied)  # snap back into bounds / drop roll
            self.adjust_panel.render(applied)

        self._run("gizmo", go)

    def do_reset(self) -> None:
        def go() -> None:
            self.scene.set_gizmo(self.session.reset())
            self.adjust_panel.render(self.session.offsets)

        self._run("reset", go)

    def do_snap(self) -> None:
        def go() -> None:
            self.scene.set_gizmo(self.session.snap_to_prediction())
            self.adjust_panel.render(self.session.offsets)

        self._run("snap", go)

    def do_save(self) -> None:
        def go() -> None:
            pair = self.session.save()
            self.notify("Pair saved", f"pair #{pair.id}: {self.session.offsets.describe()}",
                        "green", 4.0)
            self.render_buttons()
            self.render_counters()

        self._run("save", go)

    def do_undo(self) -> None:
        def go() -> None:
            pair = self.session.undo()
            self.notify("Undone", f"pair #{pair.id} deleted (soft)", "blue", 4.0)
            self.render_buttons()
            self.render_counters()

        self._run("undo", go)

    def do_blind(self, on: bool) -> None:
        self.session.blind = on
        self.render_preview()
        self.render_buttons()

    def do_execute(self) -> None:
        def go() -> None:
            pending = self.session.execute()
            if not pending.blind:  # blind: the motion would reveal which pose ran
                self.scene.animate(pending.waypoints)
            self.notify("Trial recorded", f"trial #{pending.trial_id} (pending label)", "green")
            self.render_buttons()

        self._run("execute", go, busy=True)

    def do_label(self, outcome: str) -> None:
        def go() -> None:
            trial, source = self.session.label(outcome)
            self.notify("Label saved", f"trial #{trial.id}: {outcome} (pose source: {source})",
                        "green", 6.0)
            msg = f"Trial #{trial.id} labelled **{outcome}** — pose source was **{source}**."
            self.render_buttons(message=msg)
            self.render_preview()

        self._run("label", go)

    # ------------------------------------------------------------------ rendering
    def render_capture(self) -> None:
        from collector.scene import frame_to_cloud

        s = self.session
        cloud = frame_to_cloud(s.frame, normals=False)
        t_bc = Pose.from_array7(s.capture.T_base_camera)
        self.scene.show_capture(t_bc, cloud.points, cloud.colors, s.proposals,
                                on_click=self._on_mesh_click, on_gizmo=self.on_gizmo)
        self.scene.look_at_capture(t_bc, cloud.points)
        objects = getattr(getattr(s.frame, "scene_spec", None), "objects", None)
        obj = objects[0].name if objects else None
        self.capture_panel.render(s.capture, obj, len(cloud.points), len(s.proposals))
        self.proposals_panel.render(s.proposals, None)
        self.adjust_panel.enable(False)
        self.adjust_panel.render(s.offsets)
        self.preview_panel.render(None)
        self.render_buttons()
        if s.proposals:
            s.select(0, preview=False)
            self._selected_then_preview()

    def _on_mesh_click(self, rank: int, event: Any) -> None:
        idx = next((i for i, p in enumerate(self.session.proposals) if p.rank == rank), None)
        if idx is not None:
            self.do_select(idx)

    def render_selection(self) -> None:
        s = self.session
        assert s.selected is not None
        t0 = time.perf_counter()
        self.scene.show_selection(s.selected, s.rigid_pose, s.offsets)
        self.proposals_panel.select(s.selected)
        self.adjust_panel.enable(True)
        self.adjust_panel.render(s.offsets)
        self.render_preview()
        self.render_buttons()
        self.timings["render_selection"] = (time.perf_counter() - t0) * 1000.0

    def render_preview(self) -> None:
        s = self.session
        if not self.panels_built.is_set():
            return
        hidden = ""
        if s.blind:
            hidden = "Hidden in blind A/B mode."
        elif not self.preview_panel.show.value:
            hidden = "Prediction hidden."
        p = s.preview
        ok = p is not None and p.status == "ok"
        self.scene.show_preview(p.pose if ok and not hidden else None,
                                p.trajectory if ok and not hidden else None)
        self.scene.set_adjustable(not s.blind)
        self.preview_panel.render(p, hidden)

    def render_buttons(self, message: str = "") -> None:
        s = self.session
        selected = s.selected is not None
        self.trial_panel.render(can_save=selected, can_undo=bool(s.saved_history),
                                can_execute=selected, pending=s.pending, message=message)

    def render_counters(self) -> None:
        try:
            self.counters_panel.render(self.session.counters(), self.session.operator.name)
        except Exception as exc:  # counters must never block work
            log.warning("counters failed: %s", exc)

    def on_model_changed(self) -> None:
        """The active model changed: recompute and redraw this tab's preview."""
        if self.session.selected is None:
            return
        self.session.refresh_preview()
        self.render_preview()
        p = self.session.preview
        if p is not None and p.status == "error":
            self.notify("Model failed to load", p.message, "red", 8.0)
        elif p is not None and p.status == "ok":
            self.notify("Model updated", f"previewing with model v{p.model_version_id}", "blue")
