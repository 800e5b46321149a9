"""``softgrasp serve``: both servers in one process, real ports, clean SIGTERM/SIGINT stop."""

from __future__ import annotations

import signal
import socket

import httpx
import pytest

from tests.integration.serve_helpers import serve_process


def _port_is_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is not "busy"
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_health_reports_real_viser_port_and_stops_cleanly(tmp_path, sig):
    with serve_process(tmp_path) as served:
        health = httpx.get(served.base_url + "/api/v1/health", timeout=5).json()
        assert health["status"] == "ok"
        assert health["viser_port"] == served.viser_port
        assert health["version"]
        # the operator station answers on its own port
        page = httpx.get(f"http://127.0.0.1:{served.viser_port}/", timeout=10)
        assert page.status_code == 200 and "<html" in page.text.lower()
        # the dashboard is served at /
        assert httpx.get(served.base_url + "/", timeout=5).status_code == 200
        served.proc.send_signal(sig)
        assert served.proc.wait(timeout=30) == 0
    assert _port_is_free(served.web_port)
    assert _port_is_free(served.viser_port)


def test_non_loopback_bind_refused_without_admin(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, SOFTGRASP_DATA_DIR=str(tmp_path / "data"), SOFTGRASP_HOST="0.0.0.0",
               SOFTGRASP_WEB_PORT="0", SOFTGRASP_OPERATOR_PORT="0", SOFTGRASP_WORKER="false")
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    proc = subprocess.run([sys.executable, "-m", "app.cli", "serve"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "host" in proc.stderr and "admin" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert "softgrasp dashboard" not in proc.stdout  # nothing was started


def test_busy_web_port_is_a_clear_error(tmp_path):
    import os
    import subprocess
    import sys

    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen(1)
        port = blocker.getsockname()[1]
        env = dict(os.environ, SOFTGRASP_DATA_DIR=str(tmp_path / "data"),
                   SOFTGRASP_WEB_PORT=str(port), SOFTGRASP_OPERATOR_PORT="0",
                   SOFTGRASP_WORKER="false")
        env.pop("DATABASE_URL", None)
        env.pop("SOFTGRASP_DATABASE_URL", None)
        proc = subprocess.run([sys.executable, "-m", "app.cli", "serve"], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "SOFTGRASP_WEB_PORT" in proc.stderr and "Traceback" not in proc.stderr
