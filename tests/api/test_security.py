"""app.api.security: token on writes and WebSockets, same-origin CORS, 413, generic 500, bind check."""

from __future__ import annotations

import time

import pytest
from fastapi import FastAPI, Request, WebSocket
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.api.security import COOKIE, SecurityError, check_bind, install_security, resolve_token

TOKEN = "s3cret-token"
VIEWER = "look-only-token"


def make_app(token: str | None, **kw: object) -> FastAPI:
    app = FastAPI()

    @app.get("/api/state")
    def state() -> dict[str, bool]:
        return {"ok": True}

    @app.post("/api/echo")
    async def echo(request: Request) -> dict[str, int]:
        return {"n": len(await request.body())}

    @app.get("/api/boom")
    def boom() -> None:
        raise RuntimeError("secret internals /etc/passwd")

    @app.websocket("/ws/telemetry")
    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()
        await websocket.send_json({"type": "frame"})
        await websocket.close()

    install_security(app, token, **kw)  # type: ignore[arg-type]
    return app


@pytest.fixture
def c() -> TestClient:
    return TestClient(make_app(TOKEN), raise_server_exceptions=False)


def test_write_needs_the_token(c: TestClient) -> None:
    r = c.post("/api/echo", content=b"{}")
    assert r.status_code == 401 and "token" in r.json()["detail"][0]["message"]
    assert r.headers["www-authenticate"].startswith("Bearer")
    assert c.post("/api/echo", content=b"{}", headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert c.post("/api/echo", content=b"{}", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    assert c.post(f"/api/echo?token={TOKEN}", content=b"{}").status_code == 200


def test_reads_of_data_need_a_token_the_page_does_not(c: TestClient) -> None:
    assert c.get("/api/state").status_code == 401
    assert c.get("/api/state", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    assert c.get("/index.html").status_code == 404  # not 401: the page (the login) is open
    assert TestClient(make_app(None)).get("/api/state").status_code == 200  # loopback without tokens


def test_query_token_sets_a_cookie_that_authorises_later_writes(c: TestClient) -> None:
    r = c.get(f"/api/state?token={TOKEN}")
    assert r.status_code == 200
    sc = r.headers["set-cookie"]
    assert sc.startswith(f"{COOKIE}={TOKEN};") and "HttpOnly" in sc and "SameSite=Strict" in sc
    assert c.post("/api/echo", content=b"{}").status_code == 200  # the client now sends the cookie
    c.cookies.clear()
    assert c.post("/api/echo", content=b"{}").status_code == 401
    v = TestClient(make_app(TOKEN, viewer_token=VIEWER))
    assert v.get(f"/api/state?token={VIEWER}").headers["set-cookie"].startswith(f"{COOKIE}={VIEWER};")
    assert v.get("/api/state").status_code == 200  # the viewer's cookie reads
    assert v.post("/api/echo", content=b"{}").status_code == 403  # and does not write


def test_websocket_refused_without_token(c: TestClient) -> None:
    with pytest.raises(WebSocketDisconnect) as exc, c.websocket_connect("/ws/telemetry"):
        pass
    assert exc.value.code == 1008
    with c.websocket_connect(f"/ws/telemetry?token={TOKEN}") as ws:
        assert ws.receive_json() == {"type": "frame"}
    with c.websocket_connect("/ws/telemetry", headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        assert ws.receive_json() == {"type": "frame"}


def test_websocket_from_a_foreign_origin_refused_even_without_token() -> None:
    c = TestClient(make_app(None))
    with (
        pytest.raises(WebSocketDisconnect),
        c.websocket_connect("/ws/telemetry", headers={"Origin": "http://evil.example"}),
    ):
        pass
    with c.websocket_connect("/ws/telemetry", headers={"Origin": "http://testserver"}) as ws:
        assert ws.receive_json()["type"] == "frame"


def test_no_token_on_loopback_means_open_writes() -> None:
    c = TestClient(make_app(None))
    assert c.post("/api/echo", content=b"{}").status_code == 200


def test_oversize_body_413_by_length_and_by_stream(c: TestClient) -> None:
    h = {"Authorization": f"Bearer {TOKEN}"}
    assert c.post("/api/echo", content=b"x" * 65536, headers=h).status_code == 200
    r = c.post("/api/echo", content=b"x" * 65537, headers=h)
    assert r.status_code == 413 and "larger than" in r.json()["detail"][0]["message"]

    def chunks():  # no Content-Length: chunked transfer
        for _ in range(20):
            yield b"y" * 8192

    assert c.post("/api/echo", content=chunks(), headers=h).status_code == 413


def test_cors_preflight_from_foreign_origin_refused(c: TestClient) -> None:
    pre = {"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"}
    r = c.options("/api/echo", headers=pre)
    assert r.status_code == 403 and "access-control-allow-origin" not in r.headers
    # a foreign write is refused even with the token (it would ride on the cookie in a browser)
    r = c.post(
        "/api/echo",
        content=b"{}",
        headers={"Origin": "http://evil.example", "Authorization": f"Bearer {TOKEN}"},
    )
    assert r.status_code == 403
    # a foreign read is answered without the CORS header: the foreign page cannot read it
    r = c.get("/api/state", headers={"Origin": "http://evil.example", "Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers
    # same origin and explicitly allowed origins pass
    same = {"Origin": "http://testserver", "Access-Control-Request-Method": "POST"}
    assert c.options("/api/echo", headers=same).status_code == 204
    allowed = TestClient(make_app(TOKEN, allowed_origins=["http://ui.example"]))
    r = allowed.options("/api/echo", headers={**pre, "Origin": "http://ui.example"})
    assert r.status_code == 204 and r.headers["access-control-allow-origin"] == "http://ui.example"


def test_500_has_no_stack_trace(c: TestClient) -> None:
    r = c.get("/api/boom", headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 500
    assert "Traceback" not in r.text and "passwd" not in r.text and "RuntimeError" not in r.text
    assert r.json()["detail"][0]["message"].startswith("internal error")


def test_bind_check_and_token_resolution() -> None:
    for host in ("127.0.0.1", "localhost", "::1"):
        check_bind(host, None)
    with pytest.raises(SecurityError, match="--token"):
        check_bind("0.0.0.0", None)
    check_bind("0.0.0.0", "t")
    check_bind("0.0.0.0", "t", "v")
    with pytest.raises(SecurityError, match="operator token"):
        check_bind("127.0.0.1", None, "v")
    with pytest.raises(SecurityError, match="differ"):
        check_bind("127.0.0.1", "t", "t")
    assert resolve_token(None, {"MILLFORCE_VIEWER_TOKEN": "v"}, env_name="MILLFORCE_VIEWER_TOKEN") == "v"
    assert resolve_token(None, {"MILLFORCE_TOKEN": " abc "}) == "abc"
    assert resolve_token("cli", {"MILLFORCE_TOKEN": "env"}) == "cli"
    assert resolve_token(None, {}) is None and resolve_token("", {"MILLFORCE_TOKEN": ""}) is None


# -- the real service --------------------------------------------------------------------------
def service(make_loop, token: str | None = TOKEN) -> TestClient:  # type: ignore[no-untyped-def]
    from app.main import create_app

    loop = make_loop("paper-fig7", running=False)
    return TestClient(create_app(loop, runs=False, scene=False, token=token))


def test_service_writes_need_the_token(make_loop) -> None:  # type: ignore[no-untyped-def]
    with service(make_loop) as c:
        assert c.get("/api/state", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
        assert c.put("/api/setpoint", json={"force_n": 9.0}).status_code == 401
        assert c.post("/api/faults", json={"fault": "spike"}).status_code == 401
        h = {"Authorization": f"Bearer {TOKEN}"}
        r = c.put("/api/setpoint", json={"force_n": 9.0}, headers=h)
        assert r.status_code == 200 and r.json()["reference_n"] == 9.0
        with pytest.raises(WebSocketDisconnect), c.websocket_connect("/ws/telemetry"):
            pass
        with c.websocket_connect(f"/ws/telemetry?token={TOKEN}") as ws:
            assert ws.receive_json()["type"] == "frame"
        assert c.put("/api/setpoint", content=b" " * 70_000, headers=h).status_code == 413


def test_service_fault_injection_validated_detected_and_shown(make_loop) -> None:  # type: ignore[no-untyped-def]
    with service(make_loop, token=None) as c:
        r = c.post("/api/faults", json={"fault": "meteor"})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "fault"
        assert c.post("/api/faults", json={"fault": "lag", "lag_ms": 1e6}).status_code == 422
        assert c.post("/api/faults", json={"fault": "tool_breakage"}).status_code == 200
        st = c.post("/api/run", json={"action": "step", "steps": 300}).json()
        assert "tool_breakage" in st["faults_detected"] and st["retracted"] and st["mode"] == "off"
        assert any(a["kind"] == "tool_breakage" for a in st["alarms"])
        evs = c.get("/api/events").json()["events"]
        assert any(e["kind"] == "fault_detected" and e["detail"].startswith("tool_breakage") for e in evs)
        assert any(e["kind"] == "alarm" for e in evs)


def test_cli_refuses_public_host_without_token(capsys: pytest.CaptureFixture[str], monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from app.cli.main import main

    monkeypatch.delenv("MILLFORCE_TOKEN", raising=False)
    assert main(["serve", "--host", "0.0.0.0", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "--token" in err and "0.0.0.0" in err and "MILLFORCE_TOKEN" in err


def test_service_lag_injection_raises_a_lagging_loop_alarm(make_loop) -> None:  # type: ignore[no-untyped-def]
    from app.main import create_app

    loop = make_loop("demo", running=True, speed=1.0)
    with TestClient(create_app(loop, runs=False, scene=False)) as c:  # the lifespan starts the health watch
        before = loop.overruns
        assert c.post("/api/faults", json={"fault": "lag", "lag_ms": 200}).status_code == 200
        assert loop.overruns > before  # a 200 ms stall is a missed tick
        deadline = time.monotonic() + 5.0
        dropped: list[dict] = []  # 200 ms > the 100 ms catch-up allowance (a busy host may add others)
        while time.monotonic() < deadline and not dropped:
            alarms = c.get("/api/state").json()["alarms"]
            dropped = [a for a in alarms if a["kind"] == "lagging_loop" and "dropped" in a["message"]]
            time.sleep(0.1)
        assert dropped
        evs = c.get("/api/events").json()["events"]
        assert any(e["kind"] == "fault_detected" and e["detail"].startswith("lagging_loop") for e in evs)
        assert any(e["kind"] == "fault" and e["detail"].startswith("lag:") for e in evs)
