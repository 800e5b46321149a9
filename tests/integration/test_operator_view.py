"""The viser side of the station through viser's own wire protocol (no browser).

A real ViserServer and OperatorStation; a websocket client sends exactly what the page
sends (GUI updates, button clicks, gizmo drags, command triggers). Checks: nothing before
login, gizmo ↔ slider sync with server-side bounds and no feedback loop, save by command
and by button, double-click guard, execute animation, per-tab isolation.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from sqlmodel import select

from app.operator.station import OperatorStation
from collector.geometry import Pose, quat_from_axis_angle
from db.models import GraspPair, Trial
from tests.integration.operator_helpers import OBJECT, SEED, ProtocolClient, make_context


def _wait(pred, timeout: float = 60.0, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = pred()
        if out:
            return out
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    import viser

    st = make_context(tmp_path_factory.mktemp("operator-view"), robot="record")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    station = OperatorStation(server, st.ctx, poll_s=0).attach()
    client = ProtocolClient(server.get_port())
    view = _wait(lambda: next(iter(station.views.values()), None), what="client view")
    yield st, server, station, client, view
    client.close()
    station.stop()
    server.stop()
    st.ctx.close()


def _pairs(ctx):
    with ctx.session() as s:
        return list(s.exec(select(GraspPair)).all())


@pytest.fixture(scope="module")
def captured(world):
    st, _server, _station, client, view = world
    # nothing of the data before login: no panels, no scene nodes of a capture
    assert not view.panels_built.is_set() and view.scene.gizmo is None
    client.set_gui(view.login.token, "not-a-token")
    client.set_gui(view.login.button, True)
    _wait(lambda: view.timings.get("login") is not None, what="login attempt")
    assert view.session.operator is None and not view.panels_built.is_set()
    client.set_gui(view.login.token, st.operator_token)
    client.set_gui(view.login.button, True)
    _wait(view.panels_built.is_set, what="login")
    view.capture_panel.object.value = OBJECT
    view.capture_panel.seed.value = SEED
    client.set_gui(view.capture_panel.button, True)
    _wait(lambda: "capture" in view.timings and not view.adjust_panel.sliders["depth"].disabled,
          what="capture drawn and the sliders enabled")
    assert len(view.scene.proposal_handles) == len(view.session.proposals) > 1
    return view


def test_slider_moves_the_gizmo_without_a_feedback_loop(world, captured):
    _st, _server, _station, client, view = world
    calls = []
    original = view.session.set_field
    view.session.set_field = lambda name, value: calls.append(name) or original(name, value)
    try:
        client.set_gui(view.adjust_panel.sliders["depth"], 12.5)
        _wait(lambda: abs(view.session.offsets.depth - 0.0125) < 1e-12, what="depth")
        assert np.allclose(view.scene.gizmo.position, [0.0125, 0, 0])
        client.set_gui(view.adjust_panel.sliders["tilt_closing"], -10.0)
        _wait(lambda: abs(view.session.offsets.tilt_closing + math.radians(10)) < 1e-12,
              what="tilt")
        time.sleep(0.3)  # any echo of the server's own writes would arrive by now
        assert calls == ["depth", "tilt_closing"]  # one per browser event, no echo
        rel = Pose(view.scene.gizmo.wxyz, view.scene.gizmo.position)
        assert math.isclose(math.degrees(math.acos(rel.rotation[0, 0])), 10.0, abs_tol=1e-6)
    finally:
        view.session.set_field = original


def test_gizmo_drag_is_clipped_on_the_server_and_syncs_the_sliders(world, captured):
    _st, _server, _station, client, view = world
    client.set_gui(view.adjust_panel.reset, True)
    _wait(lambda: view.session.offsets.is_zero(), what="reset")
    roll = tuple(quat_from_axis_angle([1, 0, 0], 0.5))
    name = "/capture/rigid/grasp"
    client.drag_gizmo(name, view.client.client_id,
                      [((1, 0, 0, 0), (0.01, 0, 0)), (roll, (0.25, -0.01, 0.0))])
    _wait(lambda: abs(view.session.offsets.depth - 0.08) < 1e-12, what="clipped depth")
    off = view.session.offsets
    assert off.lateral == pytest.approx(-0.01) and off.tilt_closing == pytest.approx(0.0)
    # sliders show the clipped values, the gizmo is snapped back into bounds, roll dropped
    _wait(lambda: view.adjust_panel.sliders["depth"].value == pytest.approx(80.0),
          what="slider sync")
    assert view.adjust_panel.sliders["lateral"].value == pytest.approx(-10.0)
    _wait(lambda: np.allclose(view.scene.gizmo.position, [0.08, -0.01, 0.0]), what="snap back")
    assert np.allclose(view.scene.gizmo.wxyz, [1, 0, 0, 0], atol=1e-9)
    assert "+80.0 mm" in view.adjust_panel.readout.content


def test_save_by_command_and_the_double_click_guard(world, captured):
    st, _server, _station, client, view = world
    client.set_gui(view.adjust_panel.reset, True)
    _wait(lambda: view.session.offsets.is_zero(), what="reset")
    client.set_gui(view.adjust_panel.sliders["depth"], 20.0)
    _wait(lambda: abs(view.session.offsets.depth - 0.02) < 1e-12, what="depth")
    before = len(_pairs(st.ctx))
    client.trigger(view.commands["Save pair"])  # keyboard "S"
    _wait(lambda: len(_pairs(st.ctx)) == before + 1, what="save by command")
    client.set_gui(view.trial_panel.save, True)  # the same pose again: refused
    client.set_gui(view.adjust_panel.sliders["depth"], 21.0)
    _wait(lambda: abs(view.session.offsets.depth - 0.021) < 1e-12, what="depth 21 mm")
    client.set_gui(view.trial_panel.save, True)  # a double click on a new pose
    client.set_gui(view.trial_panel.save, True)
    _wait(lambda: len(_pairs(st.ctx)) >= before + 2, what="second save")
    time.sleep(1.0)
    rows = _pairs(st.ctx)
    assert len(rows) == before + 2  # one pair per pose, whatever the clicks
    for row, mm in zip(rows[-2:], (20.0, 21.0), strict=True):
        rigid, soft = Pose.from_array7(row.rigid_pose), Pose.from_array7(row.soft_pose)
        assert np.allclose(soft.relative_to(rigid).xyz, [mm / 1000, 0, 0], atol=1e-9)
    client.trigger(view.commands["Undo last save"])
    _wait(lambda: _pairs(st.ctx)[-1].deleted_at is not None, what="undo")


def test_execute_animates_and_the_label_writes_the_trial(world, captured):
    st, _server, _station, client, view = world
    client.set_gui(view.trial_panel.execute, True)
    _wait(lambda: not view.trial_panel.success.disabled, what="execute")
    assert view.session.pending is not None and view.trial_panel.execute.disabled
    anim = view.scene.scene._handle_from_node_name.get("/capture/anim/finray")
    assert anim is not None
    start = np.array(anim.position)
    _wait(lambda: not np.allclose(anim.position, start), timeout=20, what="animation")
    trial_id = view.session.pending.trial_id
    client.trigger(view.commands["Label failure"])
    _wait(lambda: view.session.pending is None, what="label")
    with st.ctx.session() as s:
        row = s.get(Trial, trial_id)
    assert row.outcome == "failure" and row.outcome_source == "operator"


def test_a_second_tab_has_its_own_session_and_scene(world, captured):
    st, server, station, _client, view = world
    other = ProtocolClient(server.get_port())
    try:
        second = _wait(lambda: next((v for v in station.views.values() if v is not view), None),
                       what="second view")
        assert second.session.operator is None and second.scene.gizmo is None
        assert second.client.client_id != view.client.client_id
        assert view.scene.gizmo is not None  # the first tab is untouched
    finally:
        other.close()
    _wait(lambda: len(station.views) == 1, what="disconnect cleanup")
