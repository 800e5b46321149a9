"""The station with a real (tiny) CFM model: preview, snap to prediction, hot reload, blind A/B.

The models are trained with the real model API on the pairs this module saves through
the station (``register_tiny_models``, a few seconds).
"""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch
from sqlmodel import select

from app.operator.offsets import offsets_between
from app.operator.session import OperatorSession
from app.registry import ModelRegistry, activate_model
from collector.geometry import Pose
from db.models import Trial
from tests.integration.operator_helpers import OBJECT, SEED, make_context
from tests.integration.worker_helpers import register_tiny_models


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    torch.set_num_threads(1)
    st = make_context(tmp_path_factory.mktemp("operator-preview"), robot="record")
    s = OperatorSession(st.ctx)
    s.login(st.operator_token)
    rng = np.random.default_rng(0)
    for seed in (SEED, SEED + 1, SEED + 2):  # a small data set saved through the station
        s.new_capture(OBJECT, seed)
        for i in range(min(4, len(s.proposals))):
            s.select(i)
            s.set_field("depth", float(rng.uniform(0.0, 0.04)))
            s.set_field("tilt_closing", float(rng.uniform(-0.2, 0.2)))
            s.save()
    ids = register_tiny_models(st.ctx, n=2, cfm_epochs=10)
    yield st, s.capture, ids
    st.ctx.close()


def _session(st, capture, registry, **kw) -> OperatorSession:
    s = OperatorSession(st.ctx, registry=registry, **kw)
    s.login(st.operator_token)
    s.current.set(s.operator.id, capture.id)
    s.resume()
    return s


def test_selection_previews_the_active_model_and_snap_moves_there(world):
    st, capture, (a, _b) = world
    s = _session(st, capture, ModelRegistry(st.ctx))
    s.select(0)
    p = s.preview
    assert p.status == "ok" and p.model_version_id == a
    assert p.trajectory.shape[1] == 7 and len(p.trajectory) >= 2
    assert np.allclose(p.trajectory[0], s.rigid_pose.to_array7(), atol=1e-5) or \
        np.allclose(p.trajectory[0][4:], s.rigid_pose.xyz, atol=1e-5)  # the ODE starts at G_r
    off = s.snap_to_prediction()
    assert off == offsets_between(s.rigid_pose, p.pose).clamped()
    assert off.within_bounds()


def test_preview_follows_the_active_model(world):
    st, capture, (a, b) = world
    registry = ModelRegistry(st.ctx, check_interval_s=0.0)
    s = _session(st, capture, registry)
    s.select(1)
    first = s.preview
    activate_model(st.ctx, b)
    try:
        s.refresh_preview()  # what the station's model watcher does on a change
        assert s.preview.status == "ok" and s.preview.model_version_id == b
        assert not np.allclose(s.preview.pose.to_array7(), first.pose.to_array7())
    finally:
        activate_model(st.ctx, a)


def test_blind_trials_pick_rigid_or_cfm_and_reveal_after_the_label(world):
    st, capture, (a, _b) = world
    registry = ModelRegistry(st.ctx)
    sources = []
    for seed in range(6):
        s = _session(st, capture, registry, rng=random.Random(seed))
        s.blind = True
        s.select(0)
        pending = s.execute()
        assert pending.blind
        trial, source = s.label("success")
        with st.ctx.session() as db:
            row = db.get(Trial, trial.id)
        assert row.blind and row.outcome == "success" and row.pose_source == source
        expected = s.rigid_pose if source == "rigid" else s.preview.pose
        assert Pose.from_array7(row.pose).isclose(expected, atol=1e-9)
        assert row.model_version_id == (a if source == "cfm" else None)
        sources.append(source)
    assert set(sources) == {"rigid", "cfm"}
    with st.ctx.session() as db:
        assert len(db.exec(select(Trial).where(Trial.blind)).all()) == 6


def test_the_station_refreshes_every_tab_when_the_active_model_changes(world):
    """The station's watcher polls the registry; a new active model re-draws the preview."""
    import time

    import viser

    from app.operator.station import OperatorStation
    from tests.integration.operator_helpers import ProtocolClient

    st, capture, (a, b) = world
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    station = OperatorStation(server, st.ctx, registry=ModelRegistry(st.ctx, check_interval_s=0.0),
                              poll_s=0.1).attach()
    client = ProtocolClient(server.get_port())
    try:
        deadline = time.monotonic() + 60
        while not station.views and time.monotonic() < deadline:
            time.sleep(0.02)
        view = next(iter(station.views.values()))
        station.current.set(st.operator.id, capture.id)
        assert view.try_login(st.operator_token, remember=False)  # resumes the capture
        assert view.session.preview.status == "ok" and view.session.preview.model_version_id == a
        assert view.scene.preview_mesh.visible and view.scene.flow is not None
        activate_model(st.ctx, b)
        while view.session.preview.model_version_id != b and time.monotonic() < deadline:
            time.sleep(0.05)
        assert view.session.preview.model_version_id == b
        assert np.allclose(view.scene.preview_mesh.position, view.session.preview.pose.xyz)
    finally:
        activate_model(st.ctx, a)
        client.close()
        station.stop()
        server.stop()
