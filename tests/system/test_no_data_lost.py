"""No data lost: a live recording survives a crash of the loop, a Ctrl-C (SIGINT) and a hard
kill (SIGKILL) of the serving process. What was recorded up to then is readable and indexed.

The serving process is the real service composed as ``millforce serve`` composes it, plus the runs
router (``/api/recording``), which ``serve`` does not mount yet. It deliberately does *not* stop the
recorder on the way out: the data must already be on disk, whatever ends the process.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.main import create_app
from app.runs.store import RunStore
from conftest import StepOverride

ROOT = Path(__file__).resolve().parents[2]

SERVER = """
import sys
from app.api.routes_runs import make_router
from app.live.loop import LiveLoop
from app.main import create_app
from app.api.server import Server

loop = LiveLoop("demo", speed=1.0, running=True, ring_capacity=50_000)
app = create_app(loop, runs_root=sys.argv[1], scene=False, manage_loop=True)
try:
    Server(app, "127.0.0.1", int(sys.argv[2])).run()  # uvicorn in the main thread, as in millforce serve
except KeyboardInterrupt:
    pass
"""


def start_recording_server(runs: Path) -> tuple[subprocess.Popen[str], str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-c", SERVER, str(runs), str(port)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/api/state", timeout=1).status_code == 200:
                return proc, url
        except httpx.TransportError:
            time.sleep(0.1)
        if proc.poll() is not None:
            break
    proc.kill()
    pytest.fail(f"server did not start: {proc.stderr.read() if proc.stderr else ''}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "kill-9"])
def test_recording_survives_the_end_of_the_process(tmp_path: Path, sig: signal.Signals) -> None:
    proc, url = start_recording_server(tmp_path)
    try:
        with httpx.Client(base_url=url, timeout=10) as http:
            r = http.post("/api/recording", json={"action": "start", "label": "crash test"})
            assert r.status_code == 200, r.text
            run_id = r.json()["run_id"]
            time.sleep(2.5)  # > the index update period (1 s) and many recorder polls
            status = http.get("/api/recording").json()
            assert status["recording"] and status["n_samples"] > 0
            recorded_before = status["n_samples"]
    finally:
        proc.send_signal(sig)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    store = RunStore(tmp_path)
    info = store.get(run_id)  # indexed
    assert info.kind == "live" and info.label == "crash test" and info.n_samples > 0
    run = store.read(run_id)  # readable, as far as written
    assert len(run) >= recorded_before  # everything the service had reported recorded is on disk
    t = run.data["t_s"]
    assert (t[1:] > t[:-1]).all()  # whole, ordered rows; a torn last line is dropped by the reader
    assert [r.id for r in store.list(kind="live")] == [run_id]


def test_recording_survives_a_crash_of_the_loop(make_loop, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """An exception inside a step puts the loop into ``fault``: the recording keeps what came before and
    the fault itself (alarm event), and stays readable and indexed."""
    from fastapi.testclient import TestClient

    loop = make_loop("demo", running=True, speed=1.0)
    with TestClient(create_app(loop, runs_root=tmp_path, scene=False)) as c:
        run_id = c.post("/api/recording", json={"action": "start"}).json()["run_id"]
        time.sleep(1.0)

        def boom() -> None:
            raise RuntimeError("simulated controller crash")

        def crash(sim) -> None:  # type: ignore[no-untyped-def]
            loop.sim = StepOverride(sim, boom)

        c.post("/api/faults", json={"fault": "clear"})
        loop.call(crash)
        deadline = time.monotonic() + 5
        while loop.run_state != "fault" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert loop.run_state == "fault"
        assert any(a["kind"] == "fault" for a in c.get("/api/state").json()["alarms"])
        time.sleep(1.5)  # the recorder keeps polling: the crash and the retract samples reach the disk
        store = RunStore(tmp_path)
        run = store.read(run_id)
        assert len(run) > 1000 and store.get(run_id).status == "recording"
        assert any(k == "alarm" and "simulated controller crash" in d for _, k, d in run.events)
        c.app.state.runs.shutdown()
    assert RunStore(tmp_path).get(run_id).status == "complete"
