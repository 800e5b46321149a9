"""Screenshots of a running station for the docs: docs/img/dashboard.png, docs/img/operator.png.

Start a station with some data first (e.g. ``softgrasp demo``, or ``softgrasp db
create-operator alice --role admin``, ``softgrasp collect --auto --objects ...`` and
``softgrasp serve``), then::

    .venv/bin/python docs/make_screenshots.py --dashboard http://127.0.0.1:8000 \\
        --operator http://127.0.0.1:8080 --token <admin token>

Uses Debian's /usr/bin/chromium through Playwright with SwiftShader WebGL (the flags of
tests/e2e/browser_helpers.py); the operator view therefore shows a "Software WebGL"
notice, which is closed before the shot when it can be.
"""

from __future__ import annotations

import argparse
import sys
import urllib.parse
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.operator.station import login_url  # noqa: E402
from tests.e2e.browser_helpers import chromium_page, wait_connected  # noqa: E402

IMG = Path(__file__).resolve().parent / "img"


def dashboard(url: str, token: str, out: Path) -> None:
    with chromium_page(1280, 800) as page:
        page.set_default_timeout(120_000)
        page.goto(url.rstrip("/") + "/")
        page.fill("#token", token)
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#tabs", state="visible")
        page.wait_for_timeout(3000)  # charts render
        page.screenshot(path=str(out), full_page=False)


def operator(url: str, token: str, out: Path) -> None:
    parts = urllib.parse.urlsplit(url)
    with chromium_page(1280, 800) as page:
        page.set_default_timeout(180_000)
        page.goto(login_url(parts.hostname or "127.0.0.1", parts.port or 80, token))
        wait_connected(page, timeout_ms=180_000)
        page.get_by_role("button", name="Capture").wait_for()
        page.get_by_role("button", name="Capture").click()
        page.get_by_role("button", name="Next (N)").wait_for()
        page.wait_for_timeout(8000)  # proposals + point cloud reach the browser
        close = page.locator("button[aria-label='Close'], .mantine-Notification-closeButton")
        if close.count():
            close.first.click()
        page.wait_for_timeout(1000)
        page.screenshot(path=str(out), timeout=180_000)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dashboard", required=True)
    ap.add_argument("--operator", required=True)
    ap.add_argument("--token", required=True)
    args = ap.parse_args()
    IMG.mkdir(exist_ok=True)
    dashboard(args.dashboard, args.token, IMG / "dashboard.png")
    operator(args.operator, args.token, IMG / "operator.png")
    print("wrote", IMG / "dashboard.png", IMG / "operator.png")


if __name__ == "__main__":
    main()
