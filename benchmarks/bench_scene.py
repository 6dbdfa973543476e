"""Server CPU cost of the viser scene updates with one connected client.

    python benchmarks/bench_scene.py [--seconds 10] [--rate 30]

One viser client (a websocket client in a child process, so its own CPU is not counted; it reports its
camera like a browser and drains every message) is connected. A fresh state is produced for every tick
(a demo Simulator stepped 1/rate s per read, so every update changes the slide, the gaps, the labels and
the table), and this process's CPU time (time.process_time: all its threads, viser's included) is
measured over the same wall time twice: with the updater stopped (baseline: viser idle with a client),
then with it running at the given rate. The difference per wall second is the scene's cost.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.scene.viser_scene import SlideScene
from controller import Simulator, load_scenario

CLIENT = r"""
import sys, msgspec, viser
from websockets.sync.client import connect
ws = connect(f"ws://127.0.0.1:{sys.argv[1]}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None)
ws.send(msgspec.msgpack.encode({"type": "ViewerCameraMessage", "wxyz": [1, 0, 0, 0], "position": [1, -0.5, 1],
    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
    "look_at": [0, 0, 0.5], "up_direction": [0, 0, 1]}))
n = b = 0
try:
    while True:
        m = ws.recv()
        n += 1
        b += len(m)
except Exception:
    pass
print(n, b, flush=True)
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=30.0)
    args = ap.parse_args()

    sim = Simulator(load_scenario("demo"))
    steps_per_read = max(1, round(1.0 / args.rate / sim.ts_s))
    reads = [0]

    def state() -> dict[str, Any]:
        # the live loop would hand over its latest snapshot; here one read = 1/rate s of machine time
        for _ in range(steps_per_read):
            sim.step()
        reads[0] += 1
        snap = sim.snapshot()
        snap.update(run="running", alarms=[])
        return snap

    scene = SlideScene(state_fn=state, host="127.0.0.1", port=free_port(), rate_hz=args.rate)
    client = subprocess.Popen([sys.executable, "-c", CLIENT, str(scene.port)],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 20
        while not scene.server.get_clients() and time.monotonic() < deadline:
            time.sleep(0.05)
        if not scene.server.get_clients():
            raise SystemExit("the benchmark client never connected")
        # the cost of producing states is not the scene's: measure it on its own
        t0 = time.process_time()
        for _ in range(100):
            state()
        state_cpu_ms = (time.process_time() - t0) / 100 * 1e3

        def measure(run: bool) -> tuple[float, int, int]:
            if run:
                scene.start()
            n0, r0 = scene.updates_applied, reads[0]
            w0, c0 = time.monotonic(), time.process_time()
            time.sleep(args.seconds)
            wall, cpu = time.monotonic() - w0, time.process_time() - c0
            if run:
                scene.stop_updates()
            return cpu / wall, scene.updates_applied - n0, reads[0] - r0

        idle, _, _ = measure(False)
        busy, updates, nreads = measure(True)
    finally:
        scene.stop()
        client.wait(timeout=10)
    n_msgs, n_bytes = (int(v) for v in (client.stdout.read() if client.stdout else "0 0").split()[:2])
    per_s = updates / args.seconds
    scene_cpu = busy - idle - nreads / args.seconds * state_cpu_ms / 1e3
    print(f"updater at {args.rate:g} Hz for {args.seconds:g} s, one websocket client connected")
    print(f"  updates applied          {updates} ({per_s:.1f}/s)")
    print(f"  process CPU, idle        {idle * 1e3:7.1f} ms/s")
    print(f"  process CPU, updating    {busy * 1e3:7.1f} ms/s")
    print(f"  of which producing state {nreads / args.seconds * state_cpu_ms:7.1f} ms/s "
          f"({state_cpu_ms:.2f} ms per snapshot: simulator steps + snapshot, not the scene)")  # fmt: skip
    print(f"  scene updates            {scene_cpu * 1e3:7.1f} ms/s = {scene_cpu * 100:.1f} % of one core"
          f" ({scene_cpu / max(per_s, 1e-9) * 1e3:.2f} ms per update)")  # fmt: skip
    print(f"  client received          {n_msgs} websocket messages, {n_bytes / 1e3:.0f} kB "
          f"({n_bytes / 1e3 / (2 * args.seconds):.0f} kB/s averaged over both phases)")  # fmt: skip


if __name__ == "__main__":
    main()
