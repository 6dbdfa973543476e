"""The whole service under a real uvicorn on a free loopback port: HTTP, WebSocket, faults, shutdown."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable

import httpx
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from conftest import LiveServer, StepOverride, wait_for

TS = 0.0002


def _wait_for(pred: Callable[[], bool], timeout: float = 5.0) -> bool:
    return wait_for(pred, timeout, every=0.02)


def test_setpoint_change_shows_in_live_telemetry(live_server: LiveServer) -> None:
    with httpx.Client(base_url=live_server.url, timeout=5) as http:
        st = http.get("/api/state").json()
        assert st["run"] == "running" and st["scenario"] == "demo"
        seq0 = http.put("/api/setpoint", json={"force_n": 11.5}).json()["seq"]

        def seen() -> bool:
            tel = http.get("/api/telemetry", params={"since": seq0, "fields": "reference_n"}).json()
            return len(tel["reference_n"]) > 100 and set(tel["reference_n"]) == {11.5}

        assert _wait_for(seen)


def test_pause_step_resume_over_http(live_server: LiveServer) -> None:
    with httpx.Client(base_url=live_server.url, timeout=5) as http:
        p = http.post("/api/run", json={"action": "pause"}).json()
        time.sleep(0.05)
        assert http.get("/api/state").json()["k"] == p["k"]
        s = http.post("/api/run", json={"action": "step", "steps": 37}).json()
        assert s["k"] == p["k"] + 37 and s["t_s"] == pytest.approx(p["t_s"] + 37 * TS, abs=1e-12)
        r = http.post("/api/run", json={"action": "resume"}).json()
        assert r["run"] == "running"
        assert _wait_for(lambda: http.get("/api/state").json()["k"] > s["k"] + 100)


def test_bad_input_over_http_is_422_and_changes_nothing(live_server: LiveServer) -> None:
    with httpx.Client(base_url=live_server.url, timeout=5) as http:
        before = http.get("/api/state").json()
        r = http.patch("/api/tuning", json={"wn_rad_s": float("1e9")})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "wn_rad_s"
        r = http.put("/api/controller", json={"mode": "warp"})
        assert r.status_code == 422
        after = http.get("/api/state").json()
        assert after["tuning"] == before["tuning"] and after["mode"] == before["mode"]


def test_controller_and_scenario_switch_live(live_server: LiveServer) -> None:
    with httpx.Client(base_url=live_server.url, timeout=5) as http:
        st = http.put("/api/controller", json={"mode": "paper"}).json()
        assert st["mode"] == "paper" and st["mode_label"].startswith("paper")
        st = http.put("/api/scenario", json={"name": "paper-fig8"}).json()
        assert st["scenario"] == "paper-fig8" and st["mode"] == "paper" and st["run"] == "running"
        assert _wait_for(lambda: http.get("/api/state").json()["t_s"] > 0.05)


def test_websocket_delivers_frames_at_the_ui_rate(live_server: LiveServer) -> None:
    with connect(live_server.ws_url + "/ws/telemetry", open_timeout=5) as ws:
        first = json.loads(ws.recv(timeout=5))
        assert first["type"] == "frame" and "state" in first and "samples" in first
        t0 = time.monotonic()
        frames = []
        while time.monotonic() - t0 < 1.0:
            frames.append(json.loads(ws.recv(timeout=2)))
        n = len(frames)
    assert 20 <= n <= 40, n
    seqs = [s for f in frames for s in f["samples"]["seq"]]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # no sample twice, in order
    assert all(s % 10 == 0 for s in seqs)  # decimated (every=10 by default)
    assert len(seqs) > 100  # ~500 samples/s at 1x and every=10
    assert frames[-1]["state"]["k"] > first["state"]["k"]


def test_websocket_options_and_bad_query(live_server: LiveServer) -> None:
    url = live_server.ws_url + "/ws/telemetry"
    with connect(url + "?hz=10&every=50&fields=force_n,t_s", open_timeout=5) as ws:
        f = json.loads(ws.recv(timeout=5))
        f = json.loads(ws.recv(timeout=5))
        assert set(f["samples"]) == {"seq", "force_n", "t_s", "newest_seq"}
        assert all(s % 50 == 0 for s in f["samples"]["seq"])
    # refused at the handshake (closed before accept) or closed at once
    bad = url + "?fields=bogus"
    with pytest.raises((InvalidStatus, ConnectionClosed)), connect(bad, open_timeout=5) as ws:
        ws.recv(timeout=5)


def test_slow_websocket_client_does_not_hold_up_the_loop(live_server: LiveServer) -> None:
    url = live_server.ws_url + "/ws/telemetry?hz=60&every=1"
    with connect(url, open_timeout=5, close_timeout=0.5, max_size=None) as ws:
        ws.recv(timeout=5)
        k0 = live_server.loop.state()["k"]
        t0 = time.perf_counter()
        time.sleep(1.0)  # never read: the socket buffers fill and the sender waits, not the loop
        k1 = live_server.loop.state()["k"]
        wall = time.perf_counter() - t0
        assert (k1 - k0) * TS > 0.5 * wall, (k1 - k0) * TS / wall  # lenient: the machine is shared
        with httpx.Client(base_url=live_server.url, timeout=5) as http:
            assert http.get("/api/state").status_code == 200


def test_fault_in_a_step_while_the_api_keeps_answering(live_server: LiveServer) -> None:
    sim = live_server.loop.sim
    real = sim.step
    state = {"raised": False}

    def step_once_broken() -> None:
        if not state["raised"]:
            state["raised"] = True
            raise RuntimeError("injected fault")
        real()

    with httpx.Client(base_url=live_server.url, timeout=5) as http:
        live_server.loop.call(lambda s: setattr(live_server.loop, "sim", StepOverride(s, step_once_broken)))
        assert _wait_for(lambda: http.get("/api/state").json()["run"] == "fault")
        st = http.get("/api/state").json()
        assert any("RuntimeError: injected fault" in a["message"] for a in st["alarms"])
        st = http.post("/api/alarms/ack").json()
        assert all(a["acknowledged"] for a in st["alarms"]) and st["run"] == "fault"
        assert http.get("/api/events").json()["events"][-1]["kind"] in ("alarm", "command")
        r = http.post("/api/run", json={"action": "resume"})
        assert r.status_code == 409
        st = http.post("/api/run", json={"action": "reset"}).json()
        assert st["run"] == "paused" and st["alarms"] == []
        st = http.post("/api/run", json={"action": "start"}).json()
        assert st["run"] == "running"
        assert _wait_for(lambda: http.get("/api/state").json()["k"] > 50)


def test_shutdown_joins_all_threads_within_2_s_and_frees_the_port(
    make_live_server: Callable[..., LiveServer],
) -> None:
    threads_before = set(threading.enumerate())
    srv = make_live_server("demo", speed=1.0, running=True)
    port = srv.port
    ws = connect(srv.ws_url + "/ws/telemetry", open_timeout=5)
    ws.recv(timeout=5)
    with httpx.Client(base_url=srv.url, timeout=5) as http:
        assert http.get("/api/state").status_code == 200
    t0 = time.perf_counter()
    assert srv.stop(timeout=2.0)  # uvicorn's thread and the loop thread, joined
    ws.close()

    def new_threads() -> list[threading.Thread]:
        # also the event loop's worker threads and the websocket client's reader end
        return [t for t in set(threading.enumerate()) - threads_before if t.is_alive()]

    while new_threads() and time.perf_counter() - t0 < 2.0:
        time.sleep(0.01)
    elapsed = time.perf_counter() - t0
    assert not new_threads(), new_threads()
    assert elapsed < 2.0, elapsed
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))  # free again
