"""The dashboard's tool wear panel (static/js/tools.js) in a real browser (headless Chromium, Playwright)
against a real server on a free loopback port cutting the worn-tool scenario at 1×: the live monitor's
level and growth as the state has them, and the tool records of GET /api/tools in its table.

Skipped, like tests/system/test_dashboard.py, only when /usr/bin/chromium is missing and
MILLFORCE_REQUIRE_BROWSER is unset."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from test_dashboard import Dash, http_json, served_page, wait_for  # skips the module without a browser

from app.live.loop import LiveLoop

WAIT_S = 60.0
# the panel audited as tests/system/test_dashboard_a11y.py audits the page (axe-core, WCAG 2.2 AA)
AXE = (resources.files("axe_playwright_python") / "axe.min.js").read_text(encoding="utf-8")
AUDIT = """async () => {
  const tags = ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa", "wcag22aa", "best-practice"];
  const r = await axe.run('#wear-panel', {runOnly: {type: 'tag', values: tags}, resultTypes: ['violations']});
  return r.violations.filter(v => v.impact === 'serious' || v.impact === 'critical')
    .map(v => ({id: v.id, help: v.help, nodes: v.nodes.slice(0, 5).map(n => n.target.join(' '))}));
}"""


def test_the_wear_panel_shows_the_monitor_and_the_records(tmp_path: Path) -> None:
    loop = LiveLoop("worn-tool", speed=1.0, running=True, ring_capacity=50_000)
    with served_page(loop, scene=False, runs_root=tmp_path) as (url, _, page):
        d = Dash(url, page, loop)
        page.on("console", lambda m: d.console_errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: d.console_errors.append(f"uncaught: {e}"))
        page.goto(url + "/?scene=off", timeout=60_000)
        wait_for(lambda: d.js("() => window.millforce.conn") == "live", WAIT_S, "the websocket")
        # the 2 s cut ends worn out: the alarm level, the growth past the alarm's 30 %
        wait_for(lambda: d.state()["run"] == "finished", WAIT_S, "the end of the cut")
        d.catch_up()
        wear = d.state()["wear"]
        assert wear["level"] == "alarm" and wear["growth_pct"] > 30.0
        wait_for(lambda: page.text_content("#wear-level") == "alarm", WAIT_S, "the level on the page")
        assert "pill-bad" in (page.get_attribute("#wear-level", "class") or "")
        assert page.inner_text("#wear-growth") == f"+{wear['growth_pct']:.1f} %"
        meter = float(d.js("() => document.getElementById('wear-meter').value"))
        assert abs(meter - wear["growth_pct"]) < 1e-6
        assert page.inner_text("#wear-tool").startswith("D10 z2 end mill · Al7075-T6")
        assert "warning 15 %, alarm 30 % (message)" in page.inner_text("#wear-limits")
        # the run's record (the keeper's, within a second), as the table polls it (every 5 s): 20 mm of cut
        wait_for(lambda: http_json(url + "/api/tools")[1]["tools"], WAIT_S, "the keeper's record")
        (tool,) = http_json(url + "/api/tools")[1]["tools"]
        assert abs(tool["cut_length_mm"] - 20.0) < 1e-9 and tool["level"] == "alarm"
        wait_for(lambda: "20.0" in page.inner_text("#wear-tools-body"), WAIT_S, "the record in the table")
        row = page.inner_text("#wear-tools-body")
        assert row.startswith("D10 z2 end mill") and "alarm" in row.lower()  # the pill is in capitals
        assert page.inner_text("#wear-tools-where") == str(tmp_path / "tools.json")
        page.add_script_tag(content=AXE)
        assert d.js(AUDIT) == []
        assert d.console_errors == []
