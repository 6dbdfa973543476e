"""The dashboard's NC program beside the surface chart, in a real browser (Playwright on /usr/bin/chromium)
against a real server on loopback: a G-code program loaded through the file picker becomes the blocks
the table lists (number, x range, planned feed and radial position), their status follows the cut as
the server's block records give it (pending, cutting, in tolerance, out of tolerance, repeated), a
program the model refuses is shown in the server's words and changes nothing, and the export downloads
the program the loop cuts. At 1024×768, 1280×800 and 1800×1000 the table is whole (no column cut off,
nothing wider than its card) and a status of one verdict keeps its row to one line. `recontour` without its
scheduled repeat, stepped by the test.
Skipped only when /usr/bin/chromium is missing and MILLFORCE_REQUIRE_BROWSER is unset (set, it fails)."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

# the browser and its flags, and the skip where none is installed, as the dashboard tests have them
from system.test_dashboard import ARGS, CHROMIUM, wait_for

from app.api.server import Server
from app.live.loop import LiveLoop
from app.main import create_app
from controller import load_scenario
from controller.process.gcode import parse_gcode
from controller.process.gcode_export import program_gcode

STATUS_TEXT = {"pending": "pending", "cutting": "cutting", "in_tolerance": "in tolerance",
               "out_of_tolerance": "out of tolerance", "repeated": "repeated, in tolerance"}  # fmt: skip
ROWS = (
    "() => [...document.querySelectorAll('#nc-table tbody tr')]"
    ".map((tr) => [...tr.cells].map((c) => c.textContent))"
)


def get(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as r:
        body = r.read()
        return json.loads(body) if r.headers.get_content_type() == "application/json" else body.decode()


def part_program() -> str:
    """recontour's blocks as a program of our own numbering and feed: N100 … N600 at F500."""
    sc = load_scenario("recontour")
    text = program_gcode(sc.program(), 500.0 / 60.0, sc.operating.spindle_rpm, "part")
    for n in range(10, 70, 10):
        text = text.replace(f"N{n} ", f"N{n * 10} ")
    return text


def expected_rows(blocks: dict[str, Any]) -> list[list[str]]:
    """The table the page must show for the server's block records (N, x range, F, Y, status)."""
    out = []
    queue = blocks["repeat_blocks"] if blocks["repeating"] else []
    for b in blocks["blocks"]:
        status = STATUS_TEXT[b["status"]]
        if queue and b["number"] == queue[0]:  # the block the repeat pass is on
            status = "repeat: approaching" if b["status"] == "pending" else f"{status} (repeat)"
        else:
            if b["repeats"] > (1 if b["status"] == "repeated" else 0):
                status += f" (repeated ×{b['repeats']})"
            if b["number"] in queue:
                status += " · repeat queued"
        x = f"{b['x_from_mm']:.3f} – {b['x_to_mm']:.3f}"
        out.append([f"N{b['number']}", x, f"{b['feed_mm_min']:.0f}", f"{b['planned_um']:.1f}", status])
    return out


def shown(js: Callable[[str], Any]) -> list[list[str]]:
    return [[r[0], r[1], r[2], r[3], r[5]] for r in js(ROWS)]


WHOLE = """() => {
  const card = document.getElementById('nc-program').getBoundingClientRect();
  const wrap = document.querySelector('.nc-table-wrap');
  const cells = [...document.querySelectorAll('#nc-table th, #nc-table td, .nc-tools > *')];
  return {overflow: wrap.scrollWidth - wrap.clientWidth, page: document.documentElement.scrollWidth,
          out: cells.filter((c) => { const r = c.getBoundingClientRect();
            return r.width > 0 && (r.left < card.left - 0.5 || r.right > card.right + 0.5); })
            .map((c) => c.textContent),
          clipped: cells.filter((c) => c.scrollWidth > c.clientWidth + 1).map((c) => c.textContent)};
}"""


ROW_HEIGHTS = (
    "() => [...document.querySelectorAll('#nc-table tbody tr')]"
    ".map((tr) => tr.getBoundingClientRect().height)"
)


def assert_whole(js: Callable[[str], Any], width: int) -> None:
    """Nothing of the program's card cut off: no cell or tool outside the card, no cell whose text overflows
    it, the table not wider than its box, the page not wider than the window."""
    whole = js(WHOLE)
    assert whole["overflow"] <= 0 and whole["out"] == [] and whole["clipped"] == [], (width, whole)
    assert whole["page"] <= width, (width, whole)


def test_load_list_follow_and_export_a_program(tmp_path: Path) -> None:
    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    loop = LiveLoop(sc, running=False, ring_capacity=20_000)
    loop.start()
    os.environ.setdefault("MILLFORCE_RUNS", tempfile.mkdtemp(prefix="millforce-prog-runs-"))
    server = Server(create_app(loop, runs=False, scene=False), "127.0.0.1", 0).start()
    url = server.url
    errors: list[str] = []
    part = tmp_path / "part.nc"
    part.write_text(part_program())
    bad = tmp_path / "arc.nc"
    bad.write_text("G21 G90\nN10 G2 X1 Y1 I1 J0 F100\n")
    from playwright.sync_api import sync_playwright

    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 800}, accept_downloads=True)
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
                # five socket frames a second: on a loaded machine the page keeps up (the test steps the loop)
                page.goto(url + "/?scene=off&hz=5", timeout=120_000)
                js = page.evaluate
                js("() => document.getElementById('nc-program').scrollIntoView()")  # off screen: no polling
                # the scenario's own blocks, none cut yet
                first = expected_rows(get(url + "/api/nc/blocks"))
                wait_for(lambda: shown(js) == first, 120, "the scenario's six blocks")
                assert {r[4] for r in shown(js)} == {"pending"}
                assert page.locator("#nc-program-name").inner_text() == "recontour's blocks"
                # a program the model refuses: the server's words, nothing changes
                run0 = loop.state()["run_id"]
                page.set_input_files("#in-program", str(bad))
                err = wait_for(lambda: page.locator("#err-program").inner_text(), 60, "the refusal")
                assert "422" in err and "line 2, G2: an arc" in err, err
                assert loop.state()["run_id"] == run0 and loop.scenario.gcode is None
                # the program from a file: a new run over its blocks, listed with its numbers and feed
                page.set_input_files("#in-program", str(part))
                wait_for(lambda: "loaded part.nc" in page.locator("#err-program").inner_text(), 60, "loaded")
                assert loop.scenario.gcode is not None
                prog = parse_gcode(part.read_text())
                wait_for(lambda: [r[0] for r in js(ROWS)] == [f"N{c.number}" for c in prog.cuts], 120,
                         "the program's blocks listed")  # fmt: skip
                records = get(url + "/api/nc/blocks")
                wait_for(lambda: shown(js) == expected_rows(records), 60, "the program's records")
                assert [r[2] for r in shown(js)] == ["500"] * 6
                # the page names the file once the server has answered the load
                wait_for(
                    lambda: page.locator("#nc-program-name").inner_text() == "part.nc", 60, "the file's name"
                )
                lines = part.read_text().splitlines()
                for b in records["blocks"]:  # the number's tooltip names the program's line
                    title = page.get_attribute(f"#nc-table tr[data-number='{b['number']}'] td", "title")
                    assert title == f"line {b['line']} of the program"
                    assert lines[b["line"] - 1].startswith(f"N{b['number']} ")
                # the cut: 0.5 s at 500 mm/min is x = 84.17 mm, block N300 being cut
                loop.run("step", 2500)

                def statuses_match() -> Any:
                    want = expected_rows(get(url + "/api/nc/blocks"))
                    return shown(js) == want and want

                now = wait_for(statuses_match, 180, "the statuses of the cut so far")
                assert [r[4] for r in now][:3] == ["in tolerance", "out of tolerance", "cutting"], now
                assert [r[4] for r in now][3:] == ["pending"] * 3
                assert js("() => document.querySelector('#nc-table tr.nc-now')?.dataset.number") == "300"
                # 1800: the surface and the program side by side, the table at its narrowest for one-line rows
                for viewport in ({"width": 1024, "height": 768}, {"width": 1800, "height": 1000},
                                 {"width": 1280, "height": 800}):  # fmt: skip
                    page.set_viewport_size(viewport)
                    js("() => document.getElementById('nc-program').scrollIntoView()")
                    time.sleep(0.5)
                    assert_whole(js, viewport["width"])
                    heights = js(ROW_HEIGHTS)  # no status of one verdict wraps: the rows stay one height
                    assert max(heights) - min(heights) < 1.0, (viewport, heights)
                # through the pass, then the repeat of what it left out of tolerance
                loop.run("step", 5000)
                done = wait_for(statuses_match, 180, "the verdicts of the pass")
                bad_blocks = [r[0] for r in done if r[4] == "out of tolerance"]
                assert (
                    bad_blocks
                    and "pending" not in {r[4] for r in done}
                    and "cutting" not in {r[4] for r in done}
                )
                loop.call(lambda sim: sim.repeat("out_of_tolerance"))
                loop.run("step", 25)
                queued = wait_for(statuses_match, 180, "the repeat queued")
                assert any("repeat queued" in r[4] for r in queued), queued
                assert_whole(js, 1280)  # the longest statuses, in the narrowest table (1280: three columns)
                loop.run("step", 8000)
                after = wait_for(statuses_match, 180, "the repeat's verdicts")
                assert [r[0] for r in after if r[4] == "repeated, in tolerance"] == bad_blocks, after
                # the export: the program the loop cuts, as the server writes it
                with page.expect_download(
                    timeout=180_000
                ) as dl:  # a click as a user's (the page may be busy)
                    js("() => document.getElementById('btn-export-program').click()")
                download = dl.value
                assert download.suggested_filename == "part.nc"
                text = Path(download.path()).read_text()
                assert text == get(url + "/api/nc/program.nc")
                assert [c.block for c in parse_gcode(text).cuts] == [c.block for c in prog.cuts]
                assert "exported part.nc" in page.locator("#err-program").inner_text()
            finally:
                browser.close()
    finally:
        server.stop(2.0)
        loop.stop(2.0)
    # the refusal asked for above is the browser's only complaint
    assert [e for e in errors if "status of 422" not in e] == [] and len(errors) == 1, errors
