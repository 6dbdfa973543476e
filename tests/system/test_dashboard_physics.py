"""The dashboard's force spectrum and stability lobes in a real browser (Playwright on /usr/bin/chromium)
against a real server on loopback: the spectrum chart holds what GET /api/spectrum serves and its canvas
shows the tooth-passing and the once-per-revolution marks; the note reads runout's 1×/rev off the raw
force and the mean; the lobes chart holds what GET /api/lobes serves and its canvas shows the operating
point where the state puts it, and follows a spindle-speed change; a scenario without modes says why it
has no lobes, without a refused request. The scene is off and the page asks for 9 speeds (``?lobes=9``)
so the semi-discretisation costs little on the shared machine.
Skipped only when /usr/bin/chromium is missing and MILLFORCE_REQUIRE_BROWSER is unset (set, it fails)."""

from __future__ import annotations

import json
import re
import urllib.request
from typing import Any

import pytest
from playwright.sync_api import sync_playwright

# the browser and its flags, and the skip where none is installed, as the dashboard tests have them
from system.test_dashboard import ARGS, CHROMIUM, wait_for

from app.api.server import Server
from app.live.loop import LiveLoop
from app.main import create_app
from controller import scenario_from_dict

# runout for the spectrum's once-per-revolution line; then the literature's one mode for the lobes, a
# scenario of its own (the vibrating tool is modelled without runout)
SCENARIO = {"name": "bench-runout", "endless": True, "mode": "off",
            "machine": {"cutting": {"teeth": 2, "up_milling": False, "ktc_n_mm2": 600.0, "krc_n_mm2": 200.0,
                                    "runout_um": 5.0}},
            "operating": {"ae0_mm": 0.5, "x_start_mm": 80.0}, "workpiece": {"ap_mm": 1.5},
            "schedule": [{"at_s": 1.3, "spindle_rpm": 9000.0}]}  # fmt: skip
MODES = {**SCENARIO, "name": "bench-modes",
         "machine": {"cutting": {**SCENARIO["machine"]["cutting"], "runout_um": 0.0},
                     "structure": {"x": [{"frequency_hz": 922.0, "damping": 0.011,
                                          "mass_kg": 0.03993}]}}}  # fmt: skip
TOOTH = (86, 211, 100)  # the marks' colours (static/js/spectrum.js), the operating point's (style.css)
SPINDLE = (255, 166, 87)
OK, BAD = (86, 211, 100), (255, 123, 114)

# the colours of the canvas pixels in a box around (x, y) (canvas pixels): [[r, g, b, a], ...]
PIXELS = """([chart, x, y0, y1]) => {
  const u = window.millforce[chart].chart;
  const d = u.ctx.getImageData(Math.round(x) - 1, Math.round(y0), 3, Math.max(1, Math.round(y1 - y0))).data;
  const out = [];
  for (let i = 0; i < d.length; i += 4) out.push([d[i], d[i + 1], d[i + 2], d[i + 3]]);
  return out;
}"""


def get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=120) as r:
        return json.loads(r.read())


def near(pixels: list[list[int]], rgb: tuple[int, int, int], alpha: int = 60, tol: int = 40) -> bool:
    return any(a >= alpha and all(abs(c - w) <= tol for c, w in zip(p, rgb, strict=False))
               for *p, a in pixels)  # fmt: skip


def put_scenario(url: str, body: dict[str, Any]) -> None:
    req = urllib.request.Request(f"{url}/api/scenario", data=json.dumps(body).encode(), method="PUT",
                                 headers={"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=30) as r:
        assert r.status == 200


def first_number(text: str, after: str) -> float:
    m = re.search(re.escape(after) + r"\s*([-\d.e+]+) N", text)
    assert m, (after, text)
    return float(m.group(1))


def test_spectrum_and_lobes_with_their_marks() -> None:
    loop = LiveLoop(scenario_from_dict(SCENARIO), running=False, ring_capacity=20_000)
    loop.start()
    loop.run("step", 6000)  # 1.2 s at 6000 rpm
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
                page.goto(url + "/?scene=off&lobes=9&hz=5", timeout=60_000)  # fewer frames: a quieter page
                js = page.evaluate
                page.locator("#physics-panel").scroll_into_view_if_needed()  # off screen it asks nothing
                # the spectrum: the chart holds the API's body (bin 0, the mean, left out; the floor 1e-4 N)
                spectrum = "window.millforce.spectrum.chart"
                wait_for(lambda: js(f"() => {spectrum}.data[0].length"), 60, "the spectrum")
                width = js(f"() => {spectrum}.width")
                body = get(f"{url}/api/spectrum?seconds=1&max_points={width}")
                data = js(f"() => {spectrum}.data")
                assert data[0] == body["freq_hz"][1:]
                for i, f in enumerate(("ff_n", "ffn_n", "force_n"), 1):
                    assert data[i] == [max(v, 1e-4) for v in body["channels"][f]["amplitude_n"][1:]]
                # its marks on the canvas: the first tooth harmonic (200 Hz) near the top, 1×/rev (100 Hz)
                box = js(f"() => {{ const u = {spectrum}; return [u.bbox.top, u.bbox.height,"
                         " u.valToPos(100, 'x', true), u.valToPos(200, 'x', true)]; }")  # fmt: skip
                top, height, x1, x2 = box
                assert near(js(PIXELS, ["spectrum", x2, top + 14 * 1, top + 24]), TOOTH)
                assert near(js(PIXELS, ["spectrum", x1, top + 20, top + height - 20]), SPINDLE)
                # the note: runout's once per revolution in F_f, not in the controlled mean
                note = page.locator("#spectrum-note").inner_text()
                assert "6000 1/min" in note and "1×/rev 100 Hz:" in note, note
                h = {f: body["channels"][f]["harmonics_n"][0] for f in ("ff_n", "force_n")}
                # three significant digits in the note
                assert first_number(note, "1×/rev 100 Hz: F_f") == pytest.approx(h["ff_n"], rel=6e-3)
                assert first_number(note, ", F ") == pytest.approx(h["force_n"], rel=6e-3)
                assert h["ff_n"] > 1.0 and h["force_n"] < 1e-2
                # the modes' scenario, 1.2 s at 6000 rpm again
                put_scenario(url, {"scenario": MODES})
                loop.run("step", 6000)
                # the lobes: the chart holds the API's (asked again: from the server's cache) for speeds
                # around the operating one; the operating point where the state puts it
                drawn = "window.millforce.lobes.body !== null && window.millforce.lobes.drawnPoint !== null"
                wait_for(lambda: js(f"() => {drawn}"), 180, "the lobes")
                chart = js("() => window.millforce.lobes.chart.data")
                lo, hi, n = chart[0][0], chart[0][-1], len(chart[0])
                assert lo <= 6000.0 <= hi and n == 9
                lobes = get(f"{url}/api/lobes?rpm_min={lo}&rpm_max={hi}&points={n}")
                assert chart == [lobes["rpm"], lobes["sd_mm"], lobes["zoa_mm"]]
                point_ok = check_point(js, lobes, 6000.0, 1.5)
                said = page.locator("#lobes-note").inner_text()
                assert ("below: stable" in said) == point_ok, said
                assert "modes x 922 Hz" in said and "down milling" in said
                # the schedule moves the spindle to 9000 1/min: the point follows, the spectrum too
                loop.run("step", 1500)
                wait_for(
                    lambda: js("() => window.millforce.lobes.drawnPoint.rpm") == 9000.0, 30, "the new speed"
                )
                check_point(js, lobes, 9000.0, 1.5)
                wait_for(
                    lambda: "9000 1/min" in page.locator("#spectrum-note").inner_text(), 30, "9000 1/min"
                )
                assert "1×/rev 150 Hz" in page.locator("#spectrum-note").inner_text()
                # a scenario without modes: why there are no lobes, and no request refused
                put_scenario(url, {"name": "demo"})
                wait_for(
                    lambda: "No lobes for demo" in page.locator("#lobes-note").inner_text(), 30, "no lobes"
                )
                assert "[machine.structure]" in page.locator("#lobes-note").inner_text()
                assert js("() => window.millforce.lobes.chart.data[0].length") == 0
            finally:
                browser.close()
    finally:
        server.stop(2.0)
        loop.stop(2.0)
    assert errors == [], errors


def check_point(js: Any, lobes: dict[str, Any], rpm: float, ap: float) -> bool:
    """The operating point's disc on the canvas at (rpm, ap), green below the SD boundary (linear between
    the computed speeds), red above; True when below."""
    r, sd = lobes["rpm"], lobes["sd_mm"]
    i = max(j for j in range(len(r) - 1) if r[j] <= rpm)
    lim = sd[i] + (rpm - r[i]) / (r[i + 1] - r[i]) * (sd[i + 1] - sd[i])
    below = ap < lim
    x, y = js("([n, a]) => { const u = window.millforce.lobes.chart;"
              " return [u.valToPos(n, 'x', true), u.valToPos(a, 'y', true)]; }", [rpm, ap])  # fmt: skip
    assert near(js(PIXELS, ["lobes", x, y - 1, y + 2]), OK if below else BAD, alpha=200, tol=10)
    return below
