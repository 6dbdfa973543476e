"""Screenshot of the dashboard's hybrid axis panel with a G-code program loaded (docs/program-panel.png):
starts the live service on a free loopback port with the loop stepped (not in real time), opens the page in
headless Debian Chromium, loads the program through the panel's file picker, steps the loop to the given
machine time and writes a PNG of the panel (the axis and surface charts and the program's block table).

    python scripts/screenshot_program_panel.py [--scenario recontour] [--program part.nc] [--at-s 1.6]
                                               [--out docs/program-panel.png] [--width 1800 --height 1000]

Without --program the scenario's blocks are written as G-code (as `millforce nc export SCENARIO` writes
them) into a temporary `SCENARIO.nc` and that file is loaded. At `recontour`'s default 1.6 s the pass is
over and the scheduled repeat (at 1.25 s) is re-cutting the blocks it named.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from playwright.sync_api import sync_playwright  # noqa: E402

from app.api.server import Server  # noqa: E402
from app.live.loop import LiveLoop  # noqa: E402
from app.main import create_app  # noqa: E402
from controller import load_scenario  # noqa: E402
from controller.process.gcode_export import program_gcode  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
TABLE_ROWS = "() => [...document.querySelectorAll('#nc-table tbody tr')].map((tr) => tr.dataset.status)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="recontour", help="built-in scenario to run (default recontour)")
    ap.add_argument("--program", type=Path, help="G-code file to load (default: the scenario's blocks)")
    ap.add_argument("--at-s", type=float, default=1.6, help="machine time of the shot (s, default 1.6)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "program-panel.png")
    ap.add_argument("--width", type=int, default=1800)
    ap.add_argument("--height", type=int, default=1000)
    args = ap.parse_args(argv)

    sc = load_scenario(args.scenario)
    tmp = Path(tempfile.mkdtemp(prefix="millforce-shot-"))
    program = args.program
    if program is None:
        program = tmp / f"{sc.name}.nc"
        op = sc.operating
        program.write_text(program_gcode(sc.program(), op.feed_mm_s, op.spindle_rpm, f"scenario {sc.name}"))
    os.environ.setdefault("MILLFORCE_RUNS", str(tmp / "runs"))
    loop = LiveLoop(sc, running=False, ring_capacity=40_000)
    loop.start()
    server = Server(create_app(loop, runs=False, scene=False), "127.0.0.1", 0).start()
    errors: list[str] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            try:
                page = browser.new_page(viewport={"width": args.width, "height": args.height})
                page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(server.url + "/?scene=off&hz=5", timeout=120_000)
                page.evaluate("() => document.getElementById('hybrid-panel').scrollIntoView()")
                page.wait_for_function("() => document.querySelectorAll('#nc-table tbody tr').length > 0",
                                       timeout=120_000)  # fmt: skip
                page.set_input_files("#in-program", str(program))
                page.wait_for_function(
                    "() => document.getElementById('err-program').textContent.startsWith('loaded')",
                    timeout=60_000,
                )
                steps = round(args.at_s / loop.state()["ts_s"])
                loop.run("step", steps)
                # the table and the charts follow the records the page polls: wait until they stand still
                last, still = None, 0
                deadline = time.monotonic() + 120.0
                while still < 3 and time.monotonic() < deadline:
                    rows = page.evaluate(TABLE_ROWS)
                    still = still + 1 if rows == last else 0
                    last = rows
                    time.sleep(1.0)
                time.sleep(2.0)
                args.out.parent.mkdir(parents=True, exist_ok=True)
                page.locator("#hybrid-panel").screenshot(path=str(args.out), timeout=60_000)
                t_s = loop.state()["t_s"]
            finally:
                browser.close()
    finally:
        server.stop(2.0)
        loop.stop(2.0)
    print(f"wrote {args.out} ({program.name} at t = {t_s:.3f} s; blocks {', '.join(last or [])})")
    for e in errors:
        print("console error:", e, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
