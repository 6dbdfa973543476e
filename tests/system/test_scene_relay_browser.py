"""The 3D scene through the main port in a real browser (headless Chromium, software WebGL): the page
the dashboard frames (``/viser/?embedded=1``) at the frame's size keeps the view free of viser's panel,
with tokens set (the server configured as beyond loopback, bound to 127.0.0.1) the relayed scene
needs a token, and with one it connects to viser and draws; and the dashboard's login.

Skipped only when /usr/bin/chromium is missing and MILLFORCE_REQUIRE_BROWSER is unset (set, it fails).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from system.test_scene_browser import ARGS, CHROMIUM, green_and_warm_pixels

from app.api.server import Server
from app.live.loop import LiveLoop
from app.main import create_app

OPERATOR, VIEWER = "operator-secret", "viewer-secret"
FRAME_PX = 370  # the scene's frame on a 1280 px wide dashboard
PATIENCE_S = 150.0  # a shared 2-core machine renders software WebGL slowly


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def browser() -> Iterator[Any]:
    if not os.path.exists(CHROMIUM):
        reason = f"{CHROMIUM} not installed (apt-get install chromium)"
        if os.environ.get("MILLFORCE_REQUIRE_BROWSER"):
            pytest.fail(reason + " and MILLFORCE_REQUIRE_BROWSER is set")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield b
        finally:
            b.close()


def serve(**tokens: str | None) -> tuple[Server, Any]:
    loop = LiveLoop("demo", speed=1.0, running=True, ring_capacity=50_000)
    app = create_app(loop, runs=False, viser_port=free_port(), manage_loop=True, **tokens)  # type: ignore[arg-type]
    return Server(app, "127.0.0.1", 0).start(), app.state.scene


def wait_for_client(scene: Any) -> None:
    deadline = time.monotonic() + PATIENCE_S
    while not scene.server.get_clients() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert scene.server.get_clients(), "the page never connected to viser through /viser"


def drawn(page: Any, out: Path) -> tuple[float, int, int]:
    """Screenshots until the magnets are drawn (green and warm pixels) or patience runs out."""
    deadline = time.monotonic() + PATIENCE_S
    stats = (0.0, 0, 0)
    while time.monotonic() < deadline:
        page.screenshot(path=str(out), timeout=120_000)
        stats = green_and_warm_pixels(out)
        if stats[0] > 10 and stats[1] > 40 and stats[2] > 20:
            break
        time.sleep(1.0)
    return stats


def test_embedded_scene_keeps_the_view_free_of_the_panel(browser: Any, tmp_path: Path) -> None:
    server, scene = serve()
    try:
        page = browser.new_page(viewport={"width": FRAME_PX, "height": FRAME_PX})
        page.goto(server.url + "/viser/?embedded=1", timeout=60_000)
        page.wait_for_selector("canvas", timeout=60_000)
        wait_for_client(scene)
        # the panel's one control (the exaggeration slider) is not shown: the panel is minimised
        page.wait_for_timeout(2000)
        assert not page.get_by_text("air gap ×").first.is_visible()
        # and the canvas has the frame nearly to itself (a minimised panel is a strip at the edge)
        box = page.locator("canvas").first.bounding_box()
        assert box is not None and box["width"] * box["height"] >= 0.85 * FRAME_PX * FRAME_PX, box
        std, green, _ = drawn(page, tmp_path / "embedded.png")
        assert std > 10 and green > 40, f"scene not drawn, see {tmp_path / 'embedded.png'}"
        # the same page without ?embedded=1 at this width is viser's phone layout: the slider shows
        page.goto(server.url + "/viser/", timeout=60_000)
        page.wait_for_selector("canvas", timeout=60_000)
        page.get_by_text("air gap ×").first.wait_for(state="visible", timeout=int(PATIENCE_S * 1000))
    finally:
        server.stop()


def test_scene_through_the_relay_needs_a_token_and_draws_with_one(browser: Any, tmp_path: Path) -> None:
    server, scene = serve(token=OPERATOR, viewer_token=VIEWER)
    try:
        assert httpx.get(server.url + "/viser/", timeout=10).status_code == 401
        page = browser.new_page(viewport={"width": 640, "height": 480})
        refused = page.goto(server.url + "/viser/", timeout=60_000)
        assert refused is not None and refused.status == 401
        assert not scene.server.get_clients()
        ok = page.goto(server.url + f"/viser/?token={VIEWER}", timeout=60_000)
        assert ok is not None and ok.status == 200
        page.wait_for_selector("canvas", timeout=60_000)
        wait_for_client(scene)  # viser's own WebSocket, authorised by the cookie the page load set
        std, green, warm = drawn(page, tmp_path / "relayed.png")
        assert std > 10 and green > 40 and warm > 20, f"scene not drawn, see {tmp_path / 'relayed.png'}"
    finally:
        server.stop()


def test_dashboard_login_keeps_the_token_for_the_tab(browser: Any) -> None:
    """Beyond loopback the page asks for a token, keeps it in sessionStorage and reads with it."""
    server, _ = serve(token=OPERATOR, viewer_token=VIEWER)
    try:
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(server.url + "/?scene=off", timeout=60_000)
        page.locator("#login").wait_for(state="visible", timeout=60_000)
        page.fill("#login-token", "wrong")
        page.click("#login button")
        page.wait_for_function("document.getElementById('login-msg').textContent.length > 0", timeout=30_000)
        assert page.locator("#login").is_visible()
        page.fill("#login-token", VIEWER)
        page.click("#login button")
        page.locator("#login").wait_for(state="hidden", timeout=30_000)
        page.wait_for_function("document.getElementById('st-run').textContent === 'running'", timeout=60_000)
        assert page.evaluate("sessionStorage.getItem('millforce_token')") == VIEWER
        # the telemetry WebSocket carries it too: the link goes live
        page.wait_for_function("document.getElementById('st-conn').textContent.includes('websocket')",
                               timeout=60_000)  # fmt: skip
    finally:
        server.stop()
