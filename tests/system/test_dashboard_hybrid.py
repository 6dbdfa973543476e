"""The dashboard's hybrid-axis panel in a real browser (Playwright on /usr/bin/chromium) against a real
server on loopback: the slide + axis chart and the surface plot carry what the API serves, the
coordination selector changes the live coordination (and shows the server's refusal of a bad value,
changing nothing), the repeat button starts the repeat pass of the blocks a repeat can repair (stock left
over the tolerance) and, where every block out of tolerance is overcut, is disabled and says why in the
block records' words. `recontour` without its scheduled repeat, stepped to the end of the first pass
before the page opens; then a variant of it whose force and allowance overcut every block.
Skipped only when /usr/bin/chromium is missing and MILLFORCE_REQUIRE_BROWSER is unset (set, it fails)."""

from __future__ import annotations

import json
import tomllib
import urllib.request
from importlib import resources
from typing import Any

import pytest
from playwright.sync_api import sync_playwright

# the browser and its flags, and the skip where none is installed, as the dashboard tests have them
from system.test_dashboard import ARGS, CHROMIUM, wait_for

from app.api.server import Server
from app.live.loop import LiveLoop
from app.main import create_app
from controller import scenario_from_dict


def get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def put(url: str, body: Any) -> int:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="PUT",
                                 headers={"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=10) as r:
        return int(r.status)


def test_hybrid_panel_charts_and_controls() -> None:
    raw = tomllib.loads((resources.files("controller") / "scenarios" / "recontour.toml").read_text("utf-8"))
    del raw["schedule"]  # the repeat is the button's to start
    loop = LiveLoop(scenario_from_dict(raw, name="recontour"), running=False, ring_capacity=20_000)
    loop.start()
    loop.run("step", 6250)  # 1.25 s: the first pass is through block 60
    server = Server(create_app(loop, runs=False, scene=False), "127.0.0.1", 0).start()
    url = server.url
    errors: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
                page.goto(url + "/?scene=off", timeout=60_000)
                js = page.evaluate
                page.locator("#hybrid-panel").scroll_into_view_if_needed()  # off screen it does not poll
                # the surface plot holds exactly what the API serves; the blocks to repeat are named
                wait_for(lambda: js("() => window.millforce.hybrid?.surfaceChart?.data[0].length ?? 0"), 60,
                         "the surface plot")  # fmt: skip
                surf = get(url + "/api/nc/surface?max_points=2000")
                plotted = js("() => window.millforce.hybrid.surfaceChart.data")
                assert plotted[0] == surf["x_mm"] and plotted[1] == surf["surface_um"]
                assert plotted[2] == surf["planned_um"]
                assert plotted[3] == [v + surf["tolerance_um"] for v in surf["planned_um"]]
                bad = get(url + "/api/nc/blocks")["out_of_tolerance"]
                assert {40, 50} <= set(bad)
                status = page.locator("#nc-status").inner_text()
                assert all(f"N{n}" in status for n in bad), status
                blocks = get(url + "/api/nc/blocks")["blocks"]
                assert all(b["reason"].startswith("stock left") for b in blocks if b["number"] in bad)
                why = page.locator("#repeat-why").inner_text()
                named = ", ".join(f"N{n}" for n in bad)
                assert why == f"repeats {named} (stock left over the tolerance)", why
                # the slide + axis chart: the slide and Y axis channels of the telemetry
                chart = "window.millforce.hybrid.axisChart.data"
                n = wait_for(lambda: js(f"() => {chart}[0].length"), 30, "axis chart")
                axis_last = js(f"() => {chart}[2][{chart}[2].length - 1]")
                assert n > 100 and axis_last == pytest.approx(loop.state()["axis_um"], abs=1e-9)
                # the coordination selector: a bad re-centring bandwidth is refused and changes nothing
                before = loop.state()["coordination"]
                page.fill("#in-recentre", "99")
                page.click("#f-coordination button[type=submit]")
                err = wait_for(lambda: page.locator("#err-coordination").inner_text(), 20, "the refusal")
                assert "recentre_rad_s" in err and "[0.01, 40]" in err, err
                assert loop.state()["coordination"] == before
                page.select_option("#in-coordination", "hybrid+feed")
                page.fill("#in-recentre", "6")
                page.click("#f-coordination button[type=submit]")
                wait_for(lambda: loop.state()["coordination"]["mode"] == "hybrid+feed", 20, "the mode change")
                assert loop.state()["coordination"]["recentre_rad_s"] == 6.0
                # the repeat button starts the repeat pass of the blocks out of tolerance
                assert page.locator("#btn-repeat").is_enabled()
                page.click("#btn-repeat")
                wait_for(lambda: loop.state()["repeating"], 20, "the repeat pass")
                assert loop.state()["repeat_blocks"] == bad
                loop.run("step", 5000)
                wait_for(lambda: "all within" in page.locator("#nc-status").inner_text(), 30, "all within")
                assert page.locator("#btn-repeat").is_disabled()
                # the feed is given back: the page shows the programmed feed again and x moving on
                x_back = loop.state()["x_mm"]
                assert loop.state()["feed_mm_s"] == 10.0
                loop.run("step", 500)
                x_on = f"{x_back + 1.0:.2f} mm"
                wait_for(lambda: page.locator("#st-x").inner_text() == x_on, 30, "x moves")
                assert page.locator("#ro-cut-s").inner_text().endswith("· 10 mm/s")
                # force control 60 µm beyond a plan the tolerance allows 20 µm around: every block overcut,
                # which no repeat can repair
                raw["tuning"]["reference_n"] = 10.0
                raw["coordination"]["allowance_um"] = 60.0
                assert put(url + "/api/scenario", {"scenario": raw}) == 200
                loop.run("step", 6250)
                blocks = wait_for(
                    lambda: (b := get(url + "/api/nc/blocks"))["out_of_tolerance"] and b,
                    30,
                    "blocks out of tolerance",
                )["blocks"]
                lost = [b for b in blocks if b["cut"] and not b["within_tolerance"]]
                assert lost and all(b["reason"].endswith("cannot be repaired") for b in lost)
                reasons = "; ".join(f"N{b['number']} {b['reason']}" for b in lost)
                want = f"nothing a repeat can repair: {reasons}"
                wait_for(
                    lambda: page.locator("#repeat-why").inner_text() == want, 30, "why there is no repeat"
                )
                assert page.locator("#btn-repeat").is_disabled()
                assert page.get_attribute("#btn-repeat", "title") == want
            finally:
                browser.close()
    finally:
        server.stop(2.0)
        loop.stop(2.0)
    # the one refusal asked for above is the browser's only complaint
    assert [e for e in errors if "status of 422" not in e] == [] and len(errors) == 1, errors
