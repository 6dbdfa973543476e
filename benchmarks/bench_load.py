"""Load benchmark of the live service (a script, not a test).

Starts ``millforce serve`` at 1× real time in its own process on a free loopback port, then for
``--seconds`` (default 60) keeps ``--ws`` (default 8) WebSocket clients reading telemetry frames and
sends ``--rps`` (default 200) REST requests per second from ``--workers`` (default 4) threads, each on
its own schedule (4 in 5 ``GET /api/state``, 1 in 5 ``GET /api/telemetry`` since the worker's last
sample, decimated by 10). Reports the loop's real-time factor (machine time over wall time across the
run), overruns during the run, tick lateness, REST latency p50/p99/max and errors, WebSocket frames/s and
the server's resident memory (VmRSS of the server process) before and after. Every overrun is listed
with the CPU time the host took from this virtual machine while the loop was late (steal, sampled every
5 ms from /proc/stat; the server's ``health.last_overruns`` gives each overrun's time and lateness).

    python benchmarks/bench_load.py [--seconds 60] [--ws 8] [--rps 200] [--runs 1] [--json]

``--runs N`` repeats the run N times, each on a fresh server, and ends with a summary over all of them
(overruns are rare events: one run says little about them).

Targets: real-time factor ≥ 0.99, zero overruns, REST p99 ≤ 20 ms, memory growth ≤ 10 MB.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from websockets.sync.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_server import start_server  # same directory: one way to start the server


def steal_ms() -> float:
    """CPU time the hypervisor has taken from this virtual machine since boot (ms; /proc/stat, Linux;
    NaN elsewhere). A loop tick that wakes more than 10 ms late while the host steals is no fault of ours,
    so the report gives the steal time of the run beside the overruns."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def sample_steal(stop: threading.Event, out: list[tuple[float, float]], every_s: float = 0.005) -> None:
    """Append (Unix time s, steal ms) every ``every_s`` until ``stop``."""
    while not stop.is_set():
        out.append((time.time(), steal_ms()))
        time.sleep(every_s)


def steal_between(trace: list[tuple[float, float]], t0: float, t1: float) -> float:
    """Steal (ms) from the last sample at or before ``t0`` to the first at or after ``t1`` (NaN when the
    trace does not cover both)."""
    times = [t for t, _ in trace]
    i = bisect.bisect_right(times, t0) - 1
    j = bisect.bisect_left(times, t1)
    if i < 0 or j >= len(trace):
        return float("nan")
    return trace[j][1] - trace[i][1]


def overrun_window(overrun: dict[str, float]) -> tuple[float, float]:
    """Where the host's steal could have made ``overrun`` late (Unix time s): from one tick before its
    due time (``at`` − lateness − 10 ms) to 20 ms after the wake-up (``at``; the guest books steal at its
    next scheduler tick)."""
    return overrun["at"] - overrun["late_ms"] / 1e3 - 0.010, overrun["at"] + 0.020


def steal_during(trace: list[tuple[float, float]], overrun: dict[str, float]) -> float:
    """CPU time the host took from this VM (ms, both virtual CPUs: the thread holding the interpreter
    lock matters as much as the loop's own) in the window of ``overrun``. /proc/stat counts steal in
    10 ms steps and 10 ms of steal always cross one, so a wake-up delayed by 10 ms or more of steal shows
    here; 0 says the host took less."""
    return steal_between(trace, *overrun_window(overrun))


def steal_by_chance(trace: list[tuple[float, float]], length_s: float, n: int = 2000) -> float:
    """The control for :func:`steal_during`: the fraction of ``n`` windows of ``length_s`` at evenly
    spread places in the run that saw ≥ 10 ms of steal (measured as :func:`steal_between` does). Where
    the host steals often, a late tick will see steal by coincidence; this says how often."""
    if len(trace) < 2:
        return float("nan")
    times, values = np.asarray(trace).T
    a, b = times[0], times[-1] - length_s
    if b <= a:
        return float("nan")
    starts = np.linspace(a, b, n)
    i = np.searchsorted(times, starts, side="right") - 1  # last sample at or before the start
    j = np.searchsorted(times, starts + length_s, side="left")  # first at or after the end
    ok = (i >= 0) & (j < len(times))
    return float(np.mean(values[j[ok]] - values[i[ok]] >= 10.0))


def classify(trace: list[tuple[float, float]], overrun: dict[str, float]) -> dict[str, float]:
    """``overrun`` with the steal in its window (``steal_ms``) and how often a window that long saw
    ≥ 10 ms of steal anywhere in the run (``steal_by_chance``)."""
    t0, t1 = overrun_window(overrun)
    return {
        **overrun,
        "steal_ms": steal_during(trace, overrun),
        "steal_by_chance": steal_by_chance(trace, t1 - t0),
    }


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` (MB, from /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def ws_reader(url: str, stop: threading.Event, out: list[int]) -> None:
    frames = 0
    with connect(
        url.replace("http://", "ws://") + "/ws/telemetry", open_timeout=10, close_timeout=1, max_size=None
    ) as ws:
        while not stop.is_set():
            try:
                ws.recv(timeout=1)
            except TimeoutError:
                continue
            frames += 1
    out.append(frames)


def rest_worker(url: str, rps: float, seconds: float, since: int, lat: list[float], errs: list[int]) -> None:
    period = 1.0 / rps
    with httpx.Client(base_url=url, timeout=5) as http:
        t_start = time.perf_counter()
        t_next = t_start
        i = 0
        while (now := time.perf_counter()) - t_start < seconds:
            if now < t_next:
                time.sleep(t_next - now)
            t_next += period
            t0 = time.perf_counter()
            try:
                if i % 5 == 4:
                    r = http.get(
                        "/api/telemetry", params={"since": since, "every": 10, "fields": "t_s,force_n"}
                    )
                    if r.status_code == 200 and r.json()["seq"]:
                        since = r.json()["seq"][-1]
                else:
                    r = http.get("/api/state")
                ok = r.status_code == 200
            except httpx.HTTPError:
                ok = False
            lat.append(time.perf_counter() - t0)
            if not ok:
                errs.append(1)
            i += 1


def run(
    seconds: float, n_ws: int, rps: float, workers: int, speed: str = "1", rss_every_s: float = 0.0
) -> dict[str, Any]:
    """The load run; with ``rss_every_s`` > 0 also a list of (t_s, RSS MB) samples (the soak uses it)."""
    proc, url = start_server(speed)
    try:
        with httpx.Client(base_url=url, timeout=5) as http:
            time.sleep(1.0)  # the loop settles; the ring buffer is preallocated (np.full) at start
            rss0 = rss_mb(proc.pid)
            st0 = http.get("/api/state").json()
            st0_at = time.time()
            stop = threading.Event()
            frames: list[int] = []
            readers = [
                threading.Thread(target=ws_reader, args=(url, stop, frames), daemon=True) for _ in range(n_ws)
            ]
            for t in readers:
                t.start()
            lat: list[float] = []
            errs: list[int] = []
            pool = [
                threading.Thread(
                    target=rest_worker, args=(url, rps / workers, seconds, st0["seq"], lat, errs), daemon=True
                )
                for _ in range(workers)
            ]
            t_start = time.perf_counter()
            steal0 = steal_ms()
            steal_trace: list[tuple[float, float]] = []  # (Unix time s, steal ms), every 5 ms
            sampler = threading.Thread(target=sample_steal, args=(stop, steal_trace), daemon=True)
            sampler.start()
            for t in pool:
                t.start()
            trace: list[tuple[float, float]] = []
            overrun_log: dict[float, dict[str, float]] = {}  # the server keeps the latest 10: poll often
            while any(t.is_alive() for t in pool):
                time.sleep(0.25)
                el = time.perf_counter() - t_start
                if rss_every_s and (not trace or el - trace[-1][0] >= rss_every_s):
                    trace.append((el, rss_mb(proc.pid)))
                for e in http.get("/api/state").json()["health"]["last_overruns"]:
                    overrun_log[e["at"]] = e
            wall = time.perf_counter() - t_start
            st1 = http.get("/api/state").json()
            for e in st1["health"]["last_overruns"]:
                overrun_log[e["at"]] = e
            stolen = steal_ms() - steal0
            stop.set()
            for t in (*readers, sampler):
                t.join(5)
            rss1 = rss_mb(proc.pid)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    a = np.asarray(lat) * 1e3
    h = st1["health"]
    same_run = st1["run_id"] == st0["run_id"]
    return {
        "seconds": wall,
        "ws_clients": n_ws,
        "rps_target": rps,
        "rtf_run": (st1["t_s"] - st0["t_s"]) / wall if same_run else float("nan"),
        "rtf_loop": h["rtf"],
        "overruns": h["overruns"] - st0["health"]["overruns"],
        "vm_steal_ms": stolen,
        "overrun_list": [
            classify(steal_trace, e)
            for e in sorted(overrun_log.values(), key=lambda e: e["at"])
            if e["at"] >= st0_at
        ],
        "lateness_p50_ms": h["lateness_p50_ms"],
        "lateness_p99_ms": h["lateness_p99_ms"],
        "rest_requests": len(lat),
        "rest_rps": len(lat) / wall,
        "rest_errors": len(errs),
        "rest_p50_ms": float(np.percentile(a, 50)),
        "rest_p99_ms": float(np.percentile(a, 99)),
        "rest_max_ms": float(a.max()),
        "ws_fps_per_client": (sum(frames) / max(len(frames), 1)) / wall,
        "rss_before_mb": rss0,
        "rss_after_mb": rss1,
        "rss_growth_mb": rss1 - rss0,
        "rss_trace": trace,
    }


def report(res: dict[str, Any]) -> None:
    print(
        f"live service under load: {res['seconds']:.1f} s, {res['ws_clients']} WebSocket clients, "
        f"{res['rest_rps']:.1f} REST requests/s (target {res['rps_target']:g})"
    )
    print(f"  real-time factor  {res['rtf_run']:.4f} over the run (loop's 2 s window {res['rtf_loop']:.4f})")
    ov = res["overrun_list"]
    stolen = [o for o in ov if o["steal_ms"] >= 10.0]
    print(
        f"  overruns          {res['overruns']}; of the {len(ov)} listed, {len(stolen)} while the host took"
        f" ≥ 10 ms of CPU from this VM (in all it took {res['vm_steal_ms']:.0f} ms during the run)"
    )
    if len(ov) < res["overruns"]:
        print("    (the server keeps the latest 10, polled every 0.25 s: more came in between)")
    for o in ov:
        print(
            f"    t = {o['t_s']:7.3f} s: {o['late_ms']:6.1f} ms late, host steal meanwhile"
            f" {o['steal_ms']:.0f} ms (a window that long saw ≥ 10 ms of steal"
            f" {100 * o['steal_by_chance']:.1f} % of the run)"
        )
    print(
        f"  tick lateness     p50 {res['lateness_p50_ms']:.3f} ms, p99 {res['lateness_p99_ms']:.3f} ms"
        " (the loop's last 10 s)"
    )
    print(
        f"  REST latency      p50 {res['rest_p50_ms']:.2f} ms, p99 {res['rest_p99_ms']:.2f} ms, "
        f"max {res['rest_max_ms']:.1f} ms; {res['rest_errors']} errors of {res['rest_requests']}"
    )
    print(f"  WebSocket         {res['ws_fps_per_client']:.1f} frames/s per client")
    print(
        f"  server RSS        {res['rss_before_mb']:.1f} MB → {res['rss_after_mb']:.1f} MB "
        f"({res['rss_growth_mb']:+.1f} MB)"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--ws", type=int, default=8)
    ap.add_argument("--rps", type=float, default=200.0)
    ap.add_argument("--workers", type=int, default=4)
    ap.add_argument("--runs", type=int, default=1, help="repeat the run this many times (default 1)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.runs < 1:
        ap.error(f"--runs must be a whole number ≥ 1, got {args.runs}")
    results = []
    for i in range(args.runs):
        res = run(args.seconds, args.ws, args.rps, args.workers)
        results.append(res)
        if args.json:
            print(json.dumps(res), flush=True)
            continue
        if args.runs > 1:
            print(f"run {i + 1} of {args.runs}")
        report(res)
        sys.stdout.flush()
    if args.runs > 1 and not args.json:
        summary(results)
    return 0


def summary(results: list[dict[str, Any]]) -> None:
    """One block over several runs: every run's overruns, the worst of each other figure."""
    per_run = ", ".join(str(r["overruns"]) for r in results)
    ov = [o for r in results for o in r["overrun_list"]]
    near = sum(1 for o in ov if o["steal_ms"] >= 10.0)
    chance = float(np.mean([o["steal_by_chance"] for o in ov])) if ov else float("nan")
    print(f"over {len(results)} runs")
    stolen_ms = sum(r["vm_steal_ms"] for r in results)
    print(
        f"  overruns          {sum(r['overruns'] for r in results)} in all ({per_run});"
        f" of the {len(ov)} listed, {near} while the host took ≥ 10 ms of CPU; it took {stolen_ms:.0f} ms"
    )
    if ov:
        print(
            f"                    by chance alone {100 * chance:.1f} % of such windows see that much steal:"
            f" {len(ov) * chance:.1f} of the {len(ov)} expected"
        )
    print(f"  real-time factor  min {min(r['rtf_run'] for r in results):.4f}")
    print(
        f"  REST latency      p99 worst {max(r['rest_p99_ms'] for r in results):.2f} ms; "
        f"{sum(r['rest_errors'] for r in results)} errors of {sum(r['rest_requests'] for r in results)}"
    )
    print(f"  server RSS        growth worst {max(r['rss_growth_mb'] for r in results):+.1f} MB")


if __name__ == "__main__":
    sys.exit(main())
