"""Headless Debian Chromium through Playwright (plain ``playwright.sync_api``).

WebGL works with SwiftShader through ANGLE (NOTES, "Headless Chromium"); screenshots then
carry a "Software WebGL" notice in the top-left corner, which :func:`image_stats` masks.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

CHROMIUM = "/usr/bin/chromium"
#: Top-left box (x0, y0, x1, y1) in CSS px holding the "Software WebGL" notice.
WEBGL_NOTICE_BOX = (0, 0, 420, 70)


def chromium_args(user_data_dir: str) -> list[str]:
    return [
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--headless", "--no-sandbox",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run", f"--user-data-dir={user_data_dir}",
    ]


@contextmanager
def chromium_page(width: int = 1280, height: int = 800) -> Iterator[Any]:
    """A fresh browser (own profile directory) and one page; everything closed after."""
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="softgrasp-chromium-")
    try:
        with sync_playwright() as p:
            # Playwright passes --user-data-dir through launch_persistent_context only;
            # a persistent context with the flags above is the closest to a plain launch.
            ctx = p.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True,
                args=[a for a in chromium_args(profile) if not a.startswith("--user-data-dir")],
                viewport={"width": width, "height": height},
            )
            try:
                page = ctx.pages[0] if ctx.pages else ctx.new_page()
                yield page
            finally:
                ctx.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def wait_connected(page: Any, timeout_ms: float = 120_000) -> None:
    """Wait until viser's "Connecting..." overlay is gone (as viser's own e2e tests do)."""
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting...') && "
        "document.querySelector('canvas') !== null", timeout=timeout_ms)


def input_id_for_label(page: Any, text: str) -> str:
    """The viser GUI element id (its uuid) behind the ``<label>`` showing ``text``."""
    label = page.locator("label", has_text=text).first
    label.wait_for(timeout=15_000)
    return str(label.get_attribute("for"))


def image_stats(png: bytes, mask_box: tuple[int, int, int, int] = WEBGL_NOTICE_BOX,
                region: tuple[int, int, int, int] | None = None) -> dict[str, float]:
    """Pixel statistics of a screenshot with ``mask_box`` blanked out.

    Returns ``std`` (grey-level standard deviation), ``colours`` (distinct RGB values after
    quantising to 5 bits per channel) and ``nonbg`` (fraction of pixels away from the
    median colour by more than 24 levels) over ``region`` (default the whole image).
    """
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)
    x0, y0, x1, y1 = mask_box
    median = np.median(img.reshape(-1, 3), axis=0)
    img[y0:y1, x0:x1] = median
    if region is not None:
        rx0, ry0, rx1, ry1 = region
        img = img[ry0:ry1, rx0:rx1]
    flat = img.reshape(-1, 3)
    q = (flat >> 3).astype(np.int32)
    colours = len(np.unique(q[:, 0] * 1024 + q[:, 1] * 32 + q[:, 2]))
    nonbg = float(np.mean(np.abs(flat - np.median(flat, axis=0)).max(axis=1) > 24))
    return {"std": float(flat.mean(axis=1).std()), "colours": float(colours), "nonbg": nonbg}


def save_artifact(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path
