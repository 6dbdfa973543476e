"""What the integrations cost the live service: the OPC UA server with a subscribed client, and one
Prometheus scrape.

    python benchmarks/bench_integrations.py [--seconds 5]

A demo loop runs at 1× throughout. This process's CPU time (time.process_time: every thread, the loop's
included) is measured over the same wall time twice: without the OPC UA server, then with it serving one
client in a child process (its own CPU not counted) subscribed to ten monitored values at 30 Hz; the
difference per wall second is the server's cost. Then the metrics collector is timed directly
(prometheus_client.generate_latest, no HTTP) over 200 scrapes. The loop's health (real-time factor,
overruns) is printed for each phase.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from app.integrations.metrics import MetricsService
from app.integrations.opcua_server import NAMESPACE, OpcuaService
from app.live.loop import LiveLoop

CLIENT = r"""
import asyncio, sys
from asyncua import Client
NODES = [("ForceChannel", "Force"), ("ForceChannel", "FeedForce"), ("ForceChannel", "FeedNormalForce"),
         ("ForceChannel", "ReachableMax"), ("Slide", "CommandPosition"), ("Slide", "ActualPosition"),
         ("Axis", "PathPosition"), ("Spindle", "WidthOfCut"), ("Loop", "MachineTime"),
         ("Loop", "RealTimeFactor")]
class Count:
    n = 0
    def datachange_notification(self, node, val, data):
        Count.n += 1
async def main():
    async with Client(sys.argv[1]) as c:
        idx = await c.get_namespace_index(sys.argv[2])
        m = await c.nodes.objects.get_child(f"{idx}:Millforce")
        nodes = [await m.get_child([f"{idx}:Monitoring", f"{idx}:{g}", f"{idx}:{v}"]) for g, v in NODES]
        sub = await c.create_subscription(33, Count())
        await sub.subscribe_data_change(nodes)
        print("ready", flush=True)
        await asyncio.sleep(float(sys.argv[3]))
        print(Count.n, flush=True)
asyncio.run(main())
"""


def cpu_per_s(seconds: float) -> float:
    c0, t0 = time.process_time(), time.perf_counter()
    time.sleep(seconds)
    return (time.process_time() - c0) / (time.perf_counter() - t0)


def health(loop: LiveLoop) -> str:
    h = loop.health()
    return (f"rtf {h['rtf']:.4f}, overruns {h['overruns']}, dropped {h['dropped_s']:.2f} s, "
            f"{h['thread_priority']}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    args = ap.parse_args()
    loop = LiveLoop("demo", speed=1.0, running=True)
    loop.start()
    time.sleep(2.5)  # the real-time factor is measured over 2 s
    base = cpu_per_s(args.seconds)
    print(f"loop alone:           {base * 100:5.1f} % of a core   ({health(loop)})")
    svc = OpcuaService(loop, port=0)
    t0 = time.perf_counter()
    svc.start()
    print(f"OPC UA start, loop running: {time.perf_counter() - t0:5.2f} s (asyncua builds its nodes)  "
          f"({health(loop)})")  # fmt: skip
    child = subprocess.Popen([sys.executable, "-c", CLIENT, svc.endpoint, NAMESPACE, str(args.seconds + 3)],
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    assert child.stdout is not None
    child.stdout.readline()  # ready
    time.sleep(1.0)
    n0 = svc.refreshes
    with_opc = cpu_per_s(args.seconds)
    refreshes = svc.refreshes - n0
    notes = int(child.stdout.readline())
    child.wait(10)
    print(f"with OPC UA + client: {with_opc * 100:5.1f} % of a core   ({health(loop)})")
    print(f"  OPC UA server:      {(with_opc - base) * 100:5.1f} % of a core, {refreshes / args.seconds:.1f} "
          f"state reads/s, {notes} notifications to the client")  # fmt: skip
    svc.stop()
    collector = MetricsService(loop)
    from prometheus_client import generate_latest

    times = []
    for _ in range(200):
        t = time.perf_counter()
        generate_latest(collector.registry)
        times.append(time.perf_counter() - t)
    p50, p99 = np.percentile(np.asarray(times) * 1e3, [50, 99])
    print(f"metrics scrape:       {p50:.2f} ms median, {p99:.2f} ms p99 (200, no HTTP)   ({health(loop)})")
    loop.stop()


if __name__ == "__main__":
    main()
