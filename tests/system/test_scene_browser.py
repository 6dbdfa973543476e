"""The scene in a real browser: headless Debian Chromium (WebGL through SwiftShader) opens the viser page,
connects, renders, and the screenshot must show the scene — not a blank canvas.

Skipped only when /usr/bin/chromium is missing and MILLFORCE_REQUIRE_BROWSER is unset (set, it fails).
The screenshot is kept at $MILLFORCE_SCREENSHOT (default: the test's tmp dir) for a human to look at.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from app.scene.viser_scene import SlideScene
from controller import Simulator, load_scenario

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def green_and_warm_pixels(png: Path) -> tuple[float, int, int]:
    """(grey-level std, count of clearly green pixels, count of clearly orange/red pixels)."""
    a = np.asarray(Image.open(png).convert("RGB")).astype(np.int32)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    green = int(((g > r + 40) & (g > b + 25)).sum())  # the −y magnets (gaps opened to 850 µm)
    warm = int(((r > g + 50) & (r > b + 80)).sum())  # the +y magnets (550 µm), the force arrow
    return float(a.mean(axis=2).std()), green, warm


def test_scene_renders_in_headless_chromium(tmp_path: Path) -> None:
    if not os.path.exists(CHROMIUM):
        reason = f"{CHROMIUM} not installed (apt-get install chromium)"
        if os.environ.get("MILLFORCE_REQUIRE_BROWSER"):
            pytest.fail(reason + " and MILLFORCE_REQUIRE_BROWSER is set")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    sim = Simulator(load_scenario("demo"))
    for _ in range(100):
        sim.step()
    snap: dict[str, Any] = sim.snapshot()
    snap.update(slide_um=150.0, command_um=150.0, run="running", alarms=[])
    scene = SlideScene(state_fn=lambda: snap, host="127.0.0.1", port=free_port())
    scene.start()
    out = Path(os.environ.get("MILLFORCE_SCREENSHOT", tmp_path / "scene.png"))
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page(viewport={"width": 900, "height": 600})
                page.goto(scene.url, timeout=60_000)
                page.wait_for_selector("canvas", timeout=60_000)
                deadline = time.monotonic() + 150.0  # a shared 2-core machine: be patient
                while not scene.server.get_clients() and time.monotonic() < deadline:
                    time.sleep(0.1)
                assert scene.server.get_clients(), "the page never connected to viser"
                # software rendering is slow: poll until the magnets are drawn (or give up)
                # and until two frames agree: viser fades the scene in, judge the settled picture
                stats, prev = (0.0, 0, 0), None
                while time.monotonic() < deadline:
                    page.screenshot(path=str(out), timeout=120_000)
                    stats = green_and_warm_pixels(out)
                    frame = np.asarray(Image.open(out).convert("L"), dtype=np.float32)
                    settled = prev is not None and float(np.abs(frame - prev).mean()) < 0.5
                    if settled and stats[0] > 10 and stats[1] > 100 and stats[2] > 100:
                        break
                    prev = frame
                    time.sleep(1.0)
            finally:
                browser.close()
    finally:
        scene.stop()
    std, green, warm = stats
    assert scene.updates_applied >= 1
    assert std > 10, f"blank screenshot (grey std {std:.1f}), see {out}"
    assert green > 100 and warm > 100, f"magnets not drawn (green {green}, warm {warm} px), see {out}"
