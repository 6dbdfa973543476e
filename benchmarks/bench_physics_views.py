"""What the dashboard's physics panel costs the live loop (a script, not a test).

Starts ``millforce serve --no-scene`` at 1× real time in its own process (benchmarks/bench_server.py's
start_server) on a one-mode scenario with runout (the lobes' benchmark mode, 922 Hz), then, each phase
for ``--seconds`` of wall time (default 20): nothing (the baseline); ``GET /api/state`` once a second (the
cost of any request); ``GET /api/spectrum`` once a second
as the panel asks it (1 s window, ``--points`` points, default 700); and one ``GET /api/lobes`` of each
of ``--speeds`` (default 41 and 61; the dashboard asks 61) over 5000 … 25000 1/min, then the same again
(the server's cache). Prints per phase the loop's overruns (ticks that woke more than 10 ms late), its
tick lateness p99, the latency (p50 / max) and size of the requests, the lagging_loop alarms raised
(the service's health watch: ≥ 5 overruns within 0.25 s, or machine time dropped) and the machine's
load average.

    python benchmarks/bench_physics_views.py [--seconds 20] [--points 700] [--speeds 41 61]

On a shared 2-core machine the figures follow the other load: read them against the baseline phase.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import httpx
from bench_server import start_server, stop_server

SCENARIO = """name = "bench-physics"
endless = true
[machine.cutting]
teeth = 2
up_milling = false
ktc_n_mm2 = 600.0
krc_n_mm2 = 200.0
runout_um = 3.0
[[machine.structure.x]]
frequency_hz = 922.0
damping = 0.011
mass_kg = 0.03993
[operating]
ae0_mm = 0.5
x_start_mm = 80.0
[workpiece]
ap_mm = 1.5
"""


def health(url: str) -> dict[str, float]:
    """The loop's health figures, and ``lagging``: how often a lagging_loop alarm was raised so far."""
    st = httpx.get(url + "/api/state", timeout=30).json()
    lagging = sum(a["count"] for a in st["alarms"] if "lagging_loop" in a["message"])
    return {**st["health"], "lagging": lagging}


def phase(url: str, name: str, seconds: float, request: tuple[str, dict[str, object]] | None) -> None:
    h0 = health(url)
    lat, size = [], 0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        t = time.perf_counter()
        if request is not None:
            r = httpx.get(url + request[0], params=request[1], timeout=600)
            r.raise_for_status()
            lat.append(time.perf_counter() - t)
            size = len(r.content)
        time.sleep(max(0.0, 1.0 - (time.perf_counter() - t)))
    h1 = health(url)
    lat_txt = (f"{1e3 * sorted(lat)[len(lat) // 2]:7.1f} / {1e3 * max(lat):7.1f} ms, {size / 1e3:6.1f} kB"
               if lat else f"{'-':>29}")  # fmt: skip
    print(f"{name:<34} {h1['overruns'] - h0['overruns']:>8} {h1['lateness_p99_ms'] or 0:>9.1f} ms  {lat_txt}"
          f" {h1['lagging'] - h0['lagging']:>7}   load {os.getloadavg()[0]:.1f}")  # fmt: skip


def once(url: str, name: str, path: str, params: dict[str, object]) -> None:
    h0 = health(url)
    t = time.perf_counter()
    r = httpx.get(url + path, params=params, timeout=600)
    r.raise_for_status()
    dt = time.perf_counter() - t
    time.sleep(1.0)  # the loop's count settles
    h1 = health(url)
    lagging = h1["lagging"] - h0["lagging"]
    print(
        f"{name:<34} {h1['overruns'] - h0['overruns']:>8} {h1['lateness_p99_ms'] or 0:>9.1f} ms  "
        f"{1e3 * dt:17.1f} ms, {len(r.content) / 1e3:6.1f} kB {lagging:>7}   load {os.getloadavg()[0]:.1f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--points", type=int, default=700)
    ap.add_argument("--speeds", type=int, nargs="+", default=[41, 61])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench-physics.toml"
        path.write_text(SCENARIO, encoding="utf-8")
        proc, url = start_server("1", ["--no-scene", "--scenario", str(path)])
        try:
            time.sleep(3.0)
            head = f"{'phase':<34} {'overruns':>8} {'p99 late':>12}  {'latency p50 / max, size':>29}"
            print(f"{head} {'lagging':>7}")
            phase(url, "idle", args.seconds, None)
            phase(url, "state 1 Hz (for comparison)", args.seconds, ("/api/state", {}))
            phase(url, f"spectrum 1 Hz, {args.points} points", args.seconds,
                  ("/api/spectrum", {"seconds": 1, "max_points": args.points}))  # fmt: skip
            for n in args.speeds:
                q: dict[str, object] = {"rpm_min": 5000, "rpm_max": 25000, "points": n}
                once(url, f"lobes, {n} speeds", "/api/lobes", q)
                once(url, f"lobes, {n} speeds again (cached)", "/api/lobes", q)
            phase(url, "idle", args.seconds, None)
        finally:
            stop_server(proc)


if __name__ == "__main__":
    main()
