"""The REST API at its edges: a body that is not JSON, a number too long to parse, which events a limit
keeps, and docs/api.md naming every route the app serves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from starlette.routing import BaseRoute, Route, WebSocketRoute

from app.live.loop import LiveLoop
from app.main import create_app
from conftest import free_port

DOCS = Path(__file__).resolve().parents[2] / "docs" / "api.md"


@pytest.mark.parametrize("ctype", ["text/plain", "application/x-www-form-urlencoded",
                                   "text/html; charset=utf-8", None])  # fmt: skip
def test_a_json_body_without_a_json_content_type_is_a_415_naming_the_header(
    client: TestClient, ctype: str | None
) -> None:
    """Also a body without any content type: a cross-site page can send one without a CORS preflight,
    and the OpenAPI document names application/json as the only media type (docs/api.md, Errors)."""
    before = client.get("/api/state").json()["tuning"]
    headers = {} if ctype is None else {"Content-Type": ctype}
    r = client.patch("/api/tuning", content=b'{"wn_rad_s": 55}', headers=headers)
    assert r.status_code == 415, r.text
    (item,) = r.json()["detail"]
    assert item["field"] == "content-type" and item["allowed"] == "application/json"
    assert item["loc"] == ["header", "content-type"] and item.get("input") == ctype
    assert "JSON" in item["message"] and "pydantic" not in r.text
    assert ctype is not None or "no Content-Type" in item["message"]
    assert client.get("/api/state").json()["tuning"] == before
    # the same body as JSON (and as +json) is taken
    for ok in ("application/json", "application/merge-patch+json"):
        r = client.patch("/api/tuning", content=b'{"wn_rad_s": 55}', headers={"Content-Type": ok})
        assert r.status_code == 200 and r.json()["tuning"]["wn_rad_s"] == 55


@pytest.mark.parametrize("digits", [4301, 5000, 60_000])
@pytest.mark.parametrize(("method", "path", "field", "template", "allowed"), [
    ("patch", "/api/tuning", "wn_rad_s", '{"wn_rad_s": %s}', "[1, 500]"),
    ("put", "/api/setpoint", "force_n", '{"force_n": -%s}', None),
    ("post", "/api/run", "steps", '{"action": "step", "steps": %s}', "[1, 50000]"),
])  # fmt: skip
def test_a_number_of_any_length_out_of_range_is_a_422_naming_the_field(
    client: TestClient, digits: int, method: str, path: str, field: str, template: str, allowed: str | None
) -> None:
    before = client.get("/api/state").json()
    body = (template % ("9" * digits)).encode()
    r = client.request(method.upper(), path, content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text[:300]
    (item,) = r.json()["detail"]
    assert item["field"] == field and item["loc"] == ["body", field]
    assert item["input"] == f"a number of {digits} digits"
    lo, hi = client.get("/api/state").json()["tuning_ranges"]["reference_n"]
    want = allowed or f"[{lo:g}, {hi:g}]"
    assert item["allowed"] == want and item["message"] == f"must lie in {want}"
    after = client.get("/api/state").json()
    assert after["tuning"] == before["tuning"] and after["k"] == before["k"]


def test_a_long_number_in_a_field_without_a_range_names_the_field(client: TestClient) -> None:
    r = client.post("/api/alarms/ack", content=b'{"ids": [%s]}' % (b"1" * 5000),
                    headers={"Content-Type": "application/json"})  # fmt: skip
    assert r.status_code == 422, r.text[:300]
    assert r.json()["detail"][0]["field"] == "ids[0]"


def test_every_event_limit_returns_the_newest_unless_asked_for_the_oldest(client: TestClient) -> None:
    client.put("/api/controller", json={"mode": "paper"})  # its covariance resets: dozens of events a second
    client.post("/api/run", json={"action": "step", "steps": 5000})
    full = client.get("/api/events?collapse=false&limit=10000").json()
    ids = [e["id"] for e in full["events"]]
    assert len(ids) > 20 and ids == list(range(ids[0], ids[0] + len(ids)))
    newest = client.get("/api/events?collapse=false&limit=5").json()
    assert [e["id"] for e in newest["events"]] == ids[-5:]  # the newest five, oldest first
    assert newest["newest_id"] == ids[-1]
    every = "/api/events?collapse=false"
    assert [e["id"] for e in client.get(f"{every}&limit=5&order=newest").json()["events"]] == ids[-5:]
    oldest = client.get("/api/events?collapse=false&limit=5&order=oldest").json()
    assert [e["id"] for e in oldest["events"]] == ids[:5]
    # paging forward with order=oldest visits every id once
    seen: list[int] = []
    since = 0
    while page := client.get(f"{every}&since={since}&limit=7&order=oldest").json()["events"]:
        seen += [e["id"] for e in page]
        since = page[-1]["id"]
    assert seen[: len(ids)] == ids
    # since and the newest limit together: the newest after since
    mid = ids[len(ids) // 2]
    assert [e["id"] for e in client.get(f"{every}&since={mid}&limit=3").json()["events"]] == ids[-3:]
    r = client.get("/api/events?order=middle")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "order"


def test_the_collapsed_log_counts_every_event_once_and_pages_by_the_latest(client: TestClient) -> None:
    client.put("/api/controller", json={"mode": "paper"})  # covariance resets and switches, 40 a second
    client.post("/api/run", json={"action": "step", "steps": 5000})
    every = client.get("/api/events?collapse=false&limit=10000").json()["events"]
    log = client.get("/api/events?limit=10000").json()
    entries = log["events"]
    assert sum(e["count"] for e in entries) == len(every)  # each event counted in exactly one entry
    assert len(entries) < len(every) // 4
    ids = [e["id"] for e in entries]
    assert ids == sorted(ids) and log["newest_id"] == every[-1]["id"] == ids[-1]
    by_id = {e["id"]: e for e in every}
    for e in entries:  # the latest event's id, time and detail; the first one's id and time
        assert by_id[e["id"]]["detail"] == e["detail"] and by_id[e["id"]]["t_s"] == e["t_s"]
        assert by_id[e["first_id"]]["t_s"] == e["first_t_s"] <= e["t_s"]
        assert e["level"] in ("alarm", "warning", "info")
    resets = [e for e in entries if e["kind"] == "cov_reset"]
    assert len(resets) == 1 and resets[0]["count"] == sum(1 for e in every if e["kind"] == "cov_reset")
    # paging forward with since visits each entry once, at its latest
    seen: list[int] = []
    since = 0
    while page := client.get(f"/api/events?since={since}&limit=3&order=oldest").json()["events"]:
        seen += [e["id"] for e in page]
        since = page[-1]["id"]
    assert seen == ids
    # a repeat after `since` brings its entry back with the new count
    client.post("/api/run", json={"action": "step", "steps": 500})
    again = client.get(f"/api/events?since={ids[-1]}").json()["events"]
    reset = next(e for e in again if e["kind"] == "cov_reset")
    assert reset["first_id"] == resets[0]["first_id"] and reset["count"] > resets[0]["count"]
    r = client.get("/api/events?collapse=maybe")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "collapse"


def _operations(routes: list[BaseRoute]) -> list[str]:
    """'METHOD /path' of every HTTP route and 'WS /path' of every WebSocket route, included routers too."""
    out: list[str] = []
    for route in routes:
        inner = getattr(route, "original_router", None)
        if inner is not None:
            out += _operations(inner.routes)
        elif isinstance(route, Route):
            out += [f"{m} {route.path}" for m in sorted((route.methods or set()) - {"HEAD"})]
        elif isinstance(route, WebSocketRoute) or type(route).__name__ == "APIWebSocketRoute":
            out.append(f"WS {route.path}")  # type: ignore[attr-defined]
    return out


def test_docs_name_every_route_the_app_serves(tmp_path: Path) -> None:
    loop = LiveLoop("demo", running=False, ring_capacity=1000)  # never started: only the routes are read
    app = create_app(loop, runs_root=tmp_path, viser_port=free_port())
    docs = DOCS.read_text("utf-8")
    # a plugin's tuning route is one per plugin (the example, when installed): documented as its template
    served = [re.sub(r"^PATCH /api/controllers/[^/]+/tuning$", "PATCH /api/controllers/{name}/tuning", s)
              for s in _operations(app.routes)]  # fmt: skip
    assert {"GET /api/runs", "GET /api/recording", "POST /api/recording", "GET /api/scene",
            "POST /api/alarms/recover"} <= set(served), served  # fmt: skip
    missing = [s for s in served if not re.search(re.escape(s) + r"(?![\w/{-])", docs)]
    assert missing == [], f"docs/api.md does not document {missing}"
