"""Dashboard end to end in headless Chromium: log in with the operator token, press
Retrain on a small seeded dataset, watch the progress move over SSE, see the new model
listed and active, and the charts render (screenshots in test-artifacts/)."""

from __future__ import annotations

import subprocess
import threading

import pytest

from db.models import Trial
from tests.e2e.browser_helpers import chromium_page
from tests.integration.worker_helpers import (
    make_app,
    make_context,
    seed_dataset,
    worker_cmd,
    worker_env,
)


@pytest.fixture()
def served(tmp_path):
    import uvicorn

    from app.serve import bind_socket

    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=8, pairs_per_capture=4)
    with ctx.transaction() as s:  # a few labelled trials for the evaluation chart
        for i, cap in enumerate(seeded["captures"]):
            for k in range(3):
                s.add(Trial(capture_id=cap, pose_source="rigid" if k else "cfm",
                            pose=[1, 0, 0, 0, 0, 0, 0.5], blind=(k == 2),
                            outcome="success" if (i + k) % 2 else "failure"))
    sock = bind_socket("127.0.0.1", 0)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(make_app(ctx), log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    worker = subprocess.Popen(worker_cmd(), env=worker_env(tmp_path / "data"),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield f"http://127.0.0.1:{port}", seeded, ctx
    finally:
        worker.terminate()
        try:
            worker.wait(timeout=15)
        except subprocess.TimeoutExpired:
            worker.kill()
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()


def _epoch(page) -> int:
    v = page.get_attribute("#live-status", "data-epoch")
    return int(v) if v else 0


def test_dashboard_retrain_flow(served, artifacts_dir):
    base, seeded, ctx = served
    with chromium_page(1280, 900) as page:
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(base + "/")
        page.fill("#token", "not-a-token")
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#login-error:has-text('Unknown or disabled token')")
        page.fill("#token", seeded["tokens"]["alice"])
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#whoami:has-text('alice (admin)')")
        # dataset: counts, bar charts, depth thumbnails
        page.wait_for_selector("body[data-ready=dataset]")
        assert page.inner_text("#n-pairs") == "32"
        page.wait_for_selector("#chart-by-object .barlayer .point")
        assert page.locator("#chart-by-object .barlayer .point").count() == 4
        assert page.locator("#chart-by-category .hbar").count() == 4
        assert page.locator("#chart-by-operator .hbar").count() == 2
        page.wait_for_function("() => [...document.querySelectorAll('#recent-pairs img')]"
                               ".some(i => i.src.startsWith('blob:') && i.naturalWidth > 0)")
        page.screenshot(path=str(artifacts_dir / "dashboard-dataset.png"), full_page=True)
        # Export button: a csv download with one line per live pair (+ header)
        page.select_option("#export-format", "csv")
        with page.expect_download(timeout=60_000) as dl:
            page.click("#export-button")
        download = dl.value
        assert download.suggested_filename.endswith(".csv")
        csv_path = artifacts_dir / "dashboard-export.csv"
        download.save_as(str(csv_path))
        assert len(csv_path.read_text().strip().splitlines()) == 1 + 32
        page.wait_for_selector("#export-status:has-text('saved')")

        page.click("#tabs button[data-tab=training]")
        # long enough to watch on any CPU: without early stopping the CFM stage runs all
        # 6000 epochs (seconds with the fused step), so several progress writes (≥ 0.5 s
        # apart) reach the page while it is in that stage
        page.fill("#opt-epochs", "6000")
        page.fill("#opt-patience", "0")
        page.fill("#opt-ae-epochs", "2")
        page.click("#retrain")
        page.wait_for_selector("#flash:has-text('queued')")
        page.wait_for_selector("#live-status[data-state=running]", timeout=60_000)
        page.wait_for_function("() => document.querySelector('#live-status').textContent"
                               ".includes('stage cfm')", timeout=90_000)
        first = _epoch(page)
        page.wait_for_function(f"() => Number(document.querySelector('#live-status')"
                               f".dataset.epoch || 0) > {first}", timeout=60_000)
        assert "ETA" in page.inner_text("#live-status") or _epoch(page) > first
        page.wait_for_selector("#live-status[data-state=succeeded]", timeout=180_000)
        page.wait_for_selector("#chart-loss .scatterlayer .trace")
        assert page.locator("#chart-loss .scatterlayer .trace").count() >= 2
        page.wait_for_selector("#jobs-table tr[data-state=succeeded]")
        page.screenshot(path=str(artifacts_dir / "dashboard.png"), full_page=True)

        page.click("#tabs button[data-tab=models]")
        page.wait_for_selector(".model.is-active[data-kind=cfm] .badge.active")
        active = page.locator(".model.is-active[data-kind=cfm]")
        assert active.get_attribute("data-model") is not None
        text = active.inner_text()
        assert "identity (rigid pose)" in text and "CFM (this model)" in text
        assert page.locator(".model[data-kind=autoencoder]").count() == 1
        page.screenshot(path=str(artifacts_dir / "dashboard-models.png"), full_page=True)

        page.click("#tabs button[data-tab=evaluation]")
        page.wait_for_selector("#chart-success .barlayer .point")
        page.wait_for_selector("#chart-success-blind .barlayer .point")
        assert page.locator("#success-table tbody tr").count() >= 4
        page.screenshot(path=str(artifacts_dir / "dashboard-evaluation.png"), full_page=True)

        # an operator sees admin buttons disabled; pressing Retrain explains why
        page.click("#logout")
        page.fill("#token", seeded["tokens"]["bob"])
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#whoami:has-text('bob (operator)')")
        page.click("#tabs button[data-tab=training]")
        page.wait_for_selector("body[data-ready=training]")
        assert page.is_disabled("#retrain")
        page.eval_on_selector("#retrain-form", "f => f.requestSubmit()")
        page.wait_for_selector("#flash:has-text('needs the admin role')")
        assert not errors, errors
    from sqlalchemy import func, select

    from db.models import ModelVersion, TrainingJob

    with ctx.engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(TrainingJob.__table__)).scalar() == 1
        config = conn.execute(select(TrainingJob.__table__.c.config)).scalar_one()
        mv = ModelVersion.__table__
        metrics = conn.execute(select(mv.c.metrics).where(mv.c.kind == "cfm")).scalar_one()
    # the form's options reached the job, and early stopping was off: all epochs ran
    assert config["epochs"] == 6000 and config["patience"] == 0 and config["ae_epochs"] == 2
    assert metrics["epochs_run"] == 6000
