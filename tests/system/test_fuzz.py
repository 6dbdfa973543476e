"""Fuzz of the whole API from its OpenAPI schema (schemathesis) against a real uvicorn server on
loopback: valid and invalid inputs for every operation; no 5xx, every refusal a 4xx with a message,
every body shaped as the schema documents it for its status, and the loop still runs in real time
afterwards. Bounded: a few examples per operation and generation mode, about 30 s in all on the
shared 2-core machine."""

from __future__ import annotations

import time
from typing import Any

import httpx
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import response_schema_conformance

EXAMPLES = {GenerationMode.POSITIVE: 6, GenerationMode.NEGATIVE: 6}
SKIP_PATHS = {"/ws/telemetry"}  # not HTTP; the WebSocket is covered by test_security and test_server


def message_of(body: Any) -> str:
    """The human-readable message of an error body ({"detail": [{"message": …}]} or {"detail": "…"})."""
    detail = body.get("detail") if isinstance(body, dict) else None
    if isinstance(detail, str):
        return detail
    if isinstance(detail, list) and detail and isinstance(detail[0], dict):
        return str(detail[0].get("message") or detail[0].get("msg") or "")
    return ""


def fuzz_operation(op: Any, mode: GenerationMode, n: int, url: str, seen: list[tuple[str, int]],
                   failures: list[str]) -> None:  # fmt: skip
    """``n`` generated requests of ``mode`` for ``op``; records (operation, status) and every failure."""

    @settings(max_examples=n, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(case=op.as_strategy(generation_mode=mode))
    def fuzz(case: schemathesis.Case) -> None:
        resp = case.call(base_url=url, timeout=15)
        code = resp.status_code
        seen.append((op.label, code))
        try:  # the body has the shape the schema documents for this status (where it documents one)
            case.validate_response(resp, checks=(response_schema_conformance,))
        except Exception as exc:  # schemathesis reports a failed check as an exception (group)
            failures.append(f"{op.label} → {code}: body does not match the schema: {str(exc)[:300]}")
        if code >= 500:
            failures.append(f"{op.label} → {code}: {resp.text[:200]}")
        elif code >= 400:
            try:
                body = resp.json()
            except ValueError:
                body = None
            if not message_of(body):
                failures.append(f"{op.label} → {code} without a message: {resp.text[:200]}")

    try:
        fuzz()
    except Unsatisfiable:
        # an operation without inputs (GET /api/state, POST /api/alarms/ack) has no invalid variant
        assert mode is GenerationMode.NEGATIVE, f"no valid request for {op.label}"


def test_fuzz_whole_api(make_live_server) -> None:  # type: ignore[no-untyped-def]
    srv = make_live_server("demo", speed=1.0, running=True)
    url = srv.url
    with httpx.Client(base_url=url, timeout=10) as http:
        before = measure_rtf(http)
    schema = schemathesis.openapi.from_url(url + "/openapi.json")
    seen: list[tuple[str, int]] = []
    failures: list[str] = []
    t_start = time.monotonic()
    for result in schema.get_all_operations():
        op = result.ok()
        if op.path in SKIP_PATHS:
            continue
        for mode, n in EXAMPLES.items():
            fuzz_operation(op, mode, n, url, seen, failures)
    assert seen, "the schema has no operations"
    assert not failures, "\n".join(failures[:10])
    assert any(400 <= c < 500 for _, c in seen) and any(c < 300 for _, c in seen)
    # afterwards: the loop is alive and runs at 1× again from a clean state, as fast as it did before
    with httpx.Client(base_url=url, timeout=10) as http:
        http.put("/api/run/speed", json={"factor": 1.0}).raise_for_status()
        http.put("/api/scenario", json={"name": "demo"}).raise_for_status()
        http.post("/api/run", json={"action": "start"}).raise_for_status()
        after = measure_rtf(http)
    # on an idle machine both are 1.00; the 2 cores are shared with other processes, so the criterion is
    # relative to the same server's figure before the fuzz (plus an absolute floor)
    assert after > 0.9 * before and after > 0.5, f"real-time factor {after:.3f} after, {before:.3f} before"
    assert time.monotonic() - t_start < 120


def measure_rtf(http: httpx.Client, seconds: float = 3.0) -> float:
    """Machine time over wall time across ``seconds`` of a running loop."""
    time.sleep(0.5)
    st0 = http.get("/api/state").json()
    w0 = time.monotonic()
    time.sleep(seconds)
    st1 = http.get("/api/state").json()
    wall = time.monotonic() - w0
    assert st1["run"] == "running" and st1["run_id"] == st0["run_id"]
    return (st1["t_s"] - st0["t_s"]) / wall
