"""Soak benchmark of the live service (a script, not a test).

``millforce serve`` at 1× for ``--seconds`` (default 600 = 10 minutes) with a dashboard-like load: one
WebSocket client and ``--rps`` (default 5) REST requests per second. Samples the server's resident memory
every 10 s and reports its growth over the run, and separately after the first 70 s (by then the 60 s
ring buffer has wrapped and every bounded structure is at its size, so growth after that would be a
leak), plus the real-time factor and overruns over the whole run.

    python benchmarks/bench_soak.py [--seconds 600] [--json]

Target: memory growth ≤ 10 MB.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_load import report, run

WARM_S = 70.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--rps", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = run(args.seconds, 1, args.rps, 1, rss_every_s=10.0)
    trace = res["rss_trace"]
    warm = [r for t, r in trace if t >= WARM_S]
    res["rss_growth_after_warmup_mb"] = (warm[-1] - warm[0]) if len(warm) >= 2 else float("nan")
    res["rss_peak_mb"] = max([r for _, r in trace] + [res["rss_after_mb"]])
    if args.json:
        print(json.dumps(res))
        return 0
    report(res)
    print(
        f"  after {WARM_S:g} s  {res['rss_growth_after_warmup_mb']:+.1f} MB; peak {res['rss_peak_mb']:.1f} MB"
    )
    print("  RSS trace (s, MB) " + " ".join(f"{t:.0f}:{r:.1f}" for t, r in trace))
    return 0


if __name__ == "__main__":
    sys.exit(main())
