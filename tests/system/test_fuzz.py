"""The whole API against its own OpenAPI document (schemathesis, property-based) on a real uvicorn server on
loopback: valid and invalid inputs for every operation of the document (each test fuzzes a part, and the
parts cover every operation); every response conforms to the document: its status code is one the
operation declares, its content type and headers the declared ones, its body the declared schema for
that status; invalid data is refused (a 4xx with a message, never accepted); no 5xx; and the loop still
runs in real time afterwards. With a token set, a request without one gets the declared 401 and the
viewer's token on a write the declared 403. Bounded: a few examples per operation and generation mode,
under a minute in all on the shared 2-core machine."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import httpx
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from app.api.server import Server
from app.live.loop import LiveLoop
from app.main import create_app
from conftest import TEST_RING, free_port

EXAMPLES = {GenerationMode.POSITIVE: 6, GenerationMode.NEGATIVE: 6}
# every response against the document: status code, content type, headers, body; invalid data refused
CHECKS = (status_code_conformance, content_type_conformance, response_headers_conformance,
          response_schema_conformance, negative_data_rejection)  # fmt: skip
RUNS_PATHS = ("/api/runs", "/api/recording", "/api/scene", "/api/tools")  # test_fuzz_runs_recording_and_scene


def message_of(body: Any) -> str:
    """The human-readable message of an error body ({"detail": [{"message": …}]} or {"detail": "…"})."""
    detail = body.get("detail") if isinstance(body, dict) else None
    if isinstance(detail, str):
        return detail
    if isinstance(detail, list) and detail and isinstance(detail[0], dict):
        return str(detail[0].get("message") or detail[0].get("msg") or "")
    return ""


def fuzz_operation(op: Any, mode: GenerationMode, n: int, url: str, seen: list[tuple[str, int]],
                   failures: list[str], headers: dict[str, str] | None = None) -> None:  # fmt: skip
    """``n`` generated requests of ``mode`` for ``op``; records (operation, status) and every failure."""

    @settings(max_examples=n, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(case=op.as_strategy(generation_mode=mode))
    def fuzz(case: schemathesis.Case) -> None:
        resp = case.call(base_url=url, timeout=15, headers=headers)
        code = resp.status_code
        seen.append((op.label, code))
        try:  # status, content type, headers and body as the document declares them for this status
            case.validate_response(resp, checks=CHECKS)
        except Exception as exc:  # schemathesis reports a failed check as an exception (group)
            failures.append(f"{op.label} → {code}: not as the document declares: {str(exc)[:400]}")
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


def in_scope(path: str, under: tuple[str, ...], besides: tuple[str, ...] = ()) -> bool:
    return path.startswith(under) and not path.startswith(besides)


def fuzz_api(url: str, *, under: tuple[str, ...] = ("/",), besides: tuple[str, ...] = (),
             examples: dict[GenerationMode, int] = EXAMPLES,
             headers: dict[str, str] | None = None) -> list[tuple[str, int]]:  # fmt: skip
    """Every operation of the server's document whose path starts with one of ``under`` and none of
    ``besides``; (operation, status) of each request. Asserts that none failed a check and that every
    operation in scope was called."""
    schema = schemathesis.openapi.from_url(url + "/openapi.json")
    seen: list[tuple[str, int]] = []
    failures: list[str] = []
    scope = set()
    for result in schema.get_all_operations():
        op = result.ok()
        if not in_scope(op.path, under, besides):
            continue
        scope.add(op.label)
        for mode, n in examples.items():
            fuzz_operation(op, mode, n, url, seen, failures, headers)
    assert scope, "the document has no operations in scope"
    assert {label for label, _ in seen} == scope, scope - {label for label, _ in seen}
    assert not failures, "\n".join(failures[:10])
    return seen


def test_fuzz_whole_api(make_live_server) -> None:  # type: ignore[no-untyped-def]
    srv = make_live_server("demo", speed=1.0, running=True)
    url = srv.url
    with httpx.Client(base_url=url, timeout=10) as http:
        before = measure_rtf(http)
    seen = fuzz_api(url, besides=RUNS_PATHS)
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


def test_fuzz_runs_recording_and_scene(tmp_path: Path) -> None:
    """The runs API, the live recording and the scene's address on a paused loop (a recording the fuzz
    leaves open records nothing while the rest runs), served as ``millforce serve`` composes it (runs
    and scene); a recorded run to read back exists from the start."""
    loop = LiveLoop("demo", running=False, ring_capacity=TEST_RING)
    app = create_app(loop, runs_root=tmp_path, viser_port=free_port(), manage_loop=True)
    srv = Server(app, "127.0.0.1", 0).start()
    try:
        with httpx.Client(base_url=srv.url, timeout=10) as http:
            http.post("/api/recording", json={"action": "start"}).raise_for_status()
            http.post("/api/run", json={"action": "step", "steps": 500}).raise_for_status()
            http.post("/api/recording", json={"action": "stop"}).raise_for_status()
        seen = fuzz_api(srv.url, under=RUNS_PATHS)
    finally:
        srv.stop(2.0)
        loop.stop(2.0)
    ok = {op for op, c in seen if c == 200}
    assert ok >= {"GET /api/runs", "GET /api/recording", "POST /api/recording", "GET /api/scene",
                  "GET /api/tools"}, ok  # fmt: skip


def test_the_fuzz_tests_cover_every_operation(tmp_path: Path) -> None:
    """The two servers above, each fuzzed in its scope, together serve every operation of the whole
    service's document (as ``millforce serve`` composes it)."""

    def operations(**kw: Any) -> set[tuple[str, str]]:
        loop = LiveLoop("demo", running=False, ring_capacity=1000)  # never started: only the document is read
        doc = create_app(loop, viser_port=free_port(), **kw).openapi()
        return {(m.upper(), p) for p, methods in doc["paths"].items() for m in methods}

    every = operations(runs_root=tmp_path / "a")
    whole = {(m, p) for m, p in operations(runs=False, scene=False) if in_scope(p, ("/",), RUNS_PATHS)}
    runs = {(m, p) for m, p in operations(runs_root=tmp_path / "b") if in_scope(p, RUNS_PATHS)}
    assert len(every) > 30 and whole.isdisjoint(runs)
    assert every - (whole | runs) == set()


def test_fuzz_with_tokens_gets_the_declared_refusals(make_loop: Any, tmp_path: Path) -> None:
    """With a token set: without one every operation is a 401 (with its WWW-Authenticate header), the
    viewer's token on a write a 403, each as the document declares it."""
    loop = make_loop("demo")
    app = create_app(loop, runs_root=tmp_path, scene=False, token="op-secret", viewer_token="view-secret")
    srv = Server(app, "127.0.0.1", 0).start()
    try:
        few = {GenerationMode.POSITIVE: 2}
        anonymous = fuzz_api(srv.url, examples=few)
        viewer = fuzz_api(srv.url, examples=few, headers={"Authorization": "Bearer view-secret"})
    finally:
        srv.stop(2.0)
    assert {c for _, c in anonymous} == {401}
    writes = {c for op, c in viewer if not op.startswith("GET ")}
    assert writes == {403} and any(c == 200 for op, c in viewer if op.startswith("GET "))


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
