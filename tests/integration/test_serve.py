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
