"""The dashboard's export control in a real browser: the size of the download (rows, bytes) is shown
before it is taken, and follows the decimation the operator sets."""

from __future__ import annotations

import os
import time
import urllib.request

import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--no-first-run"]  # fmt: skip
if not os.path.exists(CHROMIUM):
    _reason = f"{CHROMIUM} not installed (apt-get install chromium): this test needs a browser"
    if os.environ.get("MILLFORCE_REQUIRE_BROWSER"):
        raise RuntimeError(_reason + " and MILLFORCE_REQUIRE_BROWSER is set")
    pytest.skip(_reason, allow_module_level=True)

from playwright.sync_api import sync_playwright  # noqa: E402

from app.api.server import Server  # noqa: E402
from app.live.loop import LiveLoop  # noqa: E402
from app.main import create_app  # noqa: E402


def test_export_size_is_shown_before_download_and_follows_every(tmp_path) -> None:
    loop = LiveLoop("paper-fig7", running=False, ring_capacity=50_000)
    loop.start()
    loop.run("step", 5000)  # paused: the export window holds still while the page sizes it
    app = create_app(loop, runs_root=tmp_path, scene=False, manage_loop=True)
    server = Server(app, "127.0.0.1", 0).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page()
                page.goto(server.url + "/?scene=off", timeout=60_000)
                with urllib.request.urlopen(server.url + "/api/export.csv?seconds=0.2&every=4") as r:
                    body = r.read()
                rows = body.count(b"\n") - 1
                assert rows == 250  # 0.2 s at 5 kHz, every 4th sample
                expected = f"{len(body) / 1e3:.3g} kB, {rows} rows"
                page.fill("#in-export", "0.2")
                page.fill("#in-export-every", "4")
                page.dispatch_event("#in-export-every", "change")  # (the window's change: every 1)
                size = page.locator("#export-size")
                deadline = time.monotonic() + 20
                while size.text_content() != expected and time.monotonic() < deadline:
                    time.sleep(0.05)
                time.sleep(0.5)  # and it stays: no earlier, slower answer overwrites it
                assert size.text_content() == expected
                with urllib.request.urlopen(server.url + "/api/export.csv?seconds=0.2&every=1000") as r:
                    one = r.read()
                assert one.count(b"\n") == 2  # the header and seq 5000
                page.fill("#in-export-every", "1000")
                page.dispatch_event("#in-export-every", "change")
                expected = f"{len(one) / 1e3:.3g} kB, 1 rows"
                deadline = time.monotonic() + 20
                while size.text_content() != expected and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert size.text_content() == expected
            finally:
                browser.close()
    finally:
        server.stop(2.0)
