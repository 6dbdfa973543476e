"""Who may do what on the real service beyond loopback (tokens set): no token / viewer / operator on
reads, writes, the telemetry WebSocket, the relayed 3D scene (page and WebSocket) and the exports.

The service is composed as ``millforce serve --token T --viewer-token V`` composes it, with the viser
scene on a free loopback port; the relay's answers are compared with viser's own."""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.live.loop import LiveLoop
from app.main import create_app
from app.runs.writer import record_result
from controller import simulate

OPERATOR = "operator-secret"
VIEWER = "viewer-secret"
AS = {"none": {}, "viewer": {"Authorization": f"Bearer {VIEWER}"},
      "operator": {"Authorization": f"Bearer {OPERATOR}"}}  # fmt: skip


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def svc(make_loop: Callable[..., LiveLoop], tmp_path: Path) -> Iterator[tuple[TestClient, str]]:
    run_id = record_result(simulate("demo", duration_s=0.01), tmp_path)
    app = create_app(make_loop("demo"), runs_root=tmp_path, viser_port=free_port(), token=OPERATOR,
                     viewer_token=VIEWER)  # fmt: skip
    with TestClient(app) as c:
        yield c, run_id


# (method, path, body) → the status for no token, the viewer's, the operator's
MATRIX = [
    ("GET", "/api/state", None, (401, 200, 200)),
    ("GET", "/api/telemetry?since=0&limit=10", None, (401, 200, 200)),
    ("GET", "/api/events", None, (401, 200, 200)),
    ("GET", "/api/export.csv?seconds=1", None, (401, 200, 200)),
    ("GET", "/api/runs/{run}/data.csv", None, (401, 200, 200)),
    ("GET", "/api/runs/{run}/events.csv", None, (401, 200, 200)),
    ("GET", "/viser/", None, (401, 200, 200)),
    ("PUT", "/api/setpoint", {"force_n": 9.0}, (401, 403, 200)),
    ("POST", "/api/alarms/ack", {}, (401, 403, 200)),
    ("POST", "/api/recording", {"action": "stop"}, (401, 403, None)),  # operator: the route's own answer
]


@pytest.mark.parametrize(("method", "path", "body", "expected"), MATRIX, ids=[m[1] for m in MATRIX])
def test_http_matrix(svc: tuple[TestClient, str], method: str, path: str, body: object,
                     expected: tuple[int, int, int | None]) -> None:  # fmt: skip
    c, run_id = svc
    url = path.format(run=run_id)
    for who, want in zip(AS, expected, strict=True):
        r = c.request(method, url, json=body, headers=AS[who])
        if want is None:
            assert r.status_code not in (401, 403), (who, r.text)
        else:
            assert r.status_code == want, (who, url, r.status_code, r.text[:200])
        if want == 401:
            assert r.headers["www-authenticate"].startswith("Bearer")


def test_the_page_itself_is_open_for_the_login(svc: tuple[TestClient, str]) -> None:
    c, _ = svc
    r = c.get("/")
    assert r.status_code == 200 and 'id="login"' in r.text


def test_relayed_page_is_vipers_own(svc: tuple[TestClient, str]) -> None:
    c, _ = svc
    direct = c.get("/api/scene", headers=AS["viewer"]).json()["direct_url"]
    assert c.get("/viser/", headers=AS["viewer"]).content == httpx.get(direct, timeout=10).content
    r = c.get("/viser", headers=AS["viewer"], follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/viser/"


@pytest.mark.parametrize("path", ["/ws/telemetry", "/viser"])
def test_websockets_need_a_token_either_will_do(svc: tuple[TestClient, str], path: str) -> None:
    c, _ = svc
    with pytest.raises(WebSocketDisconnect) as exc, c.websocket_connect(path):
        pass
    assert exc.value.code == 1008
    with pytest.raises(WebSocketDisconnect), c.websocket_connect(f"{path}?token=wrong"):
        pass
    import viser

    for tok in (VIEWER, OPERATOR):
        # viser's page offers its version as the subprotocol; the relay passes viser's answer through
        with c.websocket_connect(f"{path}?token={tok}", subprotocols=[f"viser-v{viser.__version__}"]) as ws:
            first = ws.receive()
            assert first.get("bytes") or first.get("text"), first  # a telemetry frame / viser's first message


def test_the_token_cookie_of_the_scene_page_authorises_its_websocket(svc: tuple[TestClient, str]) -> None:
    """viser's page opens ws://host/viser without a query: the cookie its ?token= page load set does it."""
    import viser

    c, _ = svc
    assert c.get(f"/viser/?token={VIEWER}").status_code == 200
    with c.websocket_connect("/viser", subprotocols=[f"viser-v{viser.__version__}"]) as ws:
        assert ws.receive().get("bytes")
