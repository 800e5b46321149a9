"""The operator page in headless Chromium: log in, capture, select, depth slider, save.

The database must then hold a pair whose soft pose is the rigid pose moved along the
rigid approach axis by exactly the slider's amount. A screenshot of the page is kept in
``test-artifacts/operator.png`` and must not be blank.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from sqlmodel import select

from app.operator.station import OperatorStation, login_url
from collector.geometry import Pose
from db.models import GraspPair
from tests.e2e.browser_helpers import (
    chromium_page,
    image_stats,
    input_id_for_label,
    save_artifact,
    wait_connected,
)
from tests.integration.operator_helpers import OBJECT, SEED, make_context

STEPS = 36  # ArrowRight presses on the depth slider (step 0.5 mm) → +18 mm


def _wait(pred, timeout: float = 120.0, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = pred()
        if out:
            return out
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture()
def served(tmp_path):
    import viser

    st = make_context(tmp_path, robot="record")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    station = OperatorStation(server, st.ctx, poll_s=0).attach()
    try:
        yield st, server, station
    finally:
        station.stop()
        server.stop()
        st.ctx.close()


def _pairs(ctx) -> list[GraspPair]:
    with ctx.session() as s:
        return list(s.exec(select(GraspPair)).all())


def test_login_capture_select_slide_save(served, artifacts_dir):
    st, server, station = served
    url = f"http://127.0.0.1:{server.get_port()}/"
    with chromium_page(1024, 700) as page:
        page.set_default_timeout(120_000)  # SwiftShader's first frames are slow on 2 cores
        page.goto(url)
        wait_connected(page)
        dialog = page.get_by_role("dialog")
        dialog.wait_for(timeout=15_000)
        view = _wait(lambda: next(iter(station.views.values()), None), what="client view")
        # nothing of the scene or the data before login
        assert view.session.operator is None
        assert page.get_by_role("button", name="Capture").count() == 0

        dialog.locator("input").fill("wrong-token")
        dialog.get_by_role("button", name="Log in").click()
        page.get_by_text("That token is not valid.").wait_for(timeout=15_000)
        assert view.session.operator is None

        dialog.locator("input").fill(st.operator_token)
        dialog.get_by_role("button", name="Log in").click()
        _wait(lambda: view.panels_built.is_set(), what="login")
        page.get_by_role("button", name="Capture").wait_for(timeout=15_000)

        # a fixed scene for the test: the panel's dropdown/seed set from the server side
        view.capture_panel.object.value = OBJECT
        view.capture_panel.seed.value = SEED
        page.get_by_role("button", name="Capture").click()
        _wait(lambda: view.session.selected is not None, what="capture")

        # select the second-ranked grasp with the Next button
        page.get_by_role("button", name="Next (N)").click()
        _wait(lambda: view.session.selected == 1, what="selection of #2")

        # move the depth slider with the keyboard: STEPS × 0.5 mm
        slider_id = input_id_for_label(page, "Depth (mm)")
        thumb = page.locator(f'[id="{slider_id}"] [role="slider"]')
        thumb.focus()
        for _ in range(STEPS):
            page.keyboard.press("ArrowRight")
        expected_mm = STEPS * 0.5
        _wait(lambda: abs(view.session.offsets.depth * 1000 - expected_mm) < 1e-6,
              what="depth offset")
        # the gizmo followed the slider (server-side state of this client's gizmo)
        assert np.allclose(view.scene.gizmo.position, [expected_mm / 1000, 0, 0], atol=1e-9)
        page.get_by_text(f"depth +{expected_mm:.1f} mm").wait_for()

        page.get_by_role("button", name="Save pair (S)").click()
        rows = _wait(lambda: _pairs(st.ctx), what="saved pair")
        page.get_by_text("Pair saved").first.wait_for()
        png = page.screenshot(timeout=120_000)
    save_artifact(artifacts_dir / "operator.png", png)

    assert len(rows) == 1
    pair = rows[0]
    assert pair.operator_id == st.operator.id
    assert pair.proposal_id == view.session.proposals[1].id
    rigid, soft = Pose.from_array7(pair.rigid_pose), Pose.from_array7(pair.soft_pose)
    assert np.allclose(soft.xyz - rigid.xyz, expected_mm / 1000 * rigid.approach, atol=1e-7)
    assert soft.angle_to(rigid) < 1e-6

    # the screenshot shows a scene: many colours in the 3D view (left of the panel)
    stats = image_stats(png, region=(0, 0, 620, 700))
    assert stats["colours"] > 40 and stats["nonbg"] > 0.01, stats


def test_login_link_reload_resume_and_per_tab_state(served):
    """Login link; a second tab logs in from localStorage; tabs do not share scene state;
    a reload resumes the operator's current capture."""
    st, server, station = served
    port = server.get_port()
    with chromium_page(800, 600) as page:
        page.set_default_timeout(120_000)
        page.goto(login_url("127.0.0.1", port, st.admin_token))
        wait_connected(page)
        first = _wait(lambda: next(iter(station.views.values()), None), what="client view")
        _wait(lambda: first.panels_built.is_set(), what="automatic login from the link")
        assert first.session.operator.name == "ada"

        second_page = page.context.new_page()
        second_page.goto(f"http://127.0.0.1:{port}/")  # no token in the URL
        wait_connected(second_page)
        second = _wait(lambda: next((v for v in station.views.values() if v is not first), None),
                       what="second client view")
        _wait(lambda: second.panels_built.is_set(), what="login from localStorage")
        second.capture_panel.object.value = OBJECT
        second.capture_panel.seed.value = SEED
        second_page.get_by_role("button", name="Capture").click()
        _wait(lambda: second.session.selected is not None, what="capture in tab 2")
        # tab 1 has its own scene and session: nothing of tab 2's capture or gizmo
        assert first.session.capture is None and first.scene.gizmo is None
        assert second.scene.gizmo is not None
        capture_id = second.session.capture.id
        second_page.close()  # spare the software renderer

        page.reload()  # a reload is a new viser client: it resumes the current capture
        wait_connected(page)
        third = _wait(lambda: next((v for v in station.views.values()
                                    if v not in (first, second)), None), what="reloaded view")
        _wait(lambda: third.scene.gizmo is not None, what="resumed capture drawn")
        assert third.session.capture.id == capture_id
