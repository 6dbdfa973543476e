"""Python client of the millforce REST / WebSocket API (docs/api.md), for pytest, notebooks and sessions.

    from app.client import MillforceClient
    mf = MillforceClient("http://127.0.0.1:8000")
    mf.set_controller("paper"); mf.set_setpoint(12.0)
    tel = mf.telemetry(since=0, fields=["t_s", "force_n"])
    for frame in mf.stream(max_frames=30): print(frame["state"]["force_n"])

Every non-2xx answer raises :class:`ApiError` carrying the status code and the server's message (for
422, the field and its allowed range as the server names them).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from typing import Any, Literal, TypedDict

import httpx

RunAction = Literal["start", "pause", "resume", "step", "reset"]


class ApiError(RuntimeError):
    """A non-2xx response: ``status_code``, the server's ``message`` and the decoded ``body``."""

    def __init__(self, status_code: int, message: str, body: Any = None, *, method: str = "",
                 url: str = "") -> None:  # fmt: skip
        self.status_code = status_code
        self.message = message
        self.body = body
        self.method = method
        self.url = url
        super().__init__(f"{method} {url} → {status_code}: {message}".strip())


class Reachable(TypedDict):
    min_n: float
    max_n: float
    ok: bool


class Estimator(TypedDict):
    theta: list[float]  # [a1, a2, b0, b1]
    trace_p: float
    last_reset_step: int


class Alarm(TypedDict, total=False):
    kind: str
    message: str
    t_s: float
    acknowledged: bool


class State(TypedDict, total=False):
    """``GET /api/state`` (docs/api.md); ``total=False`` because servers may add keys."""

    seq: int
    t_s: float
    x_mm: float
    reference_n: float
    force_n: float
    ff_n: float
    ffn_n: float
    command_um: float
    slide_um: float
    saturated: bool
    travel_um: float
    air_gap_um: float
    ap_mm: float
    spindle_rpm: float
    feed_mm_s: float
    mode: str
    mode_label: str
    tuning: dict[str, Any]
    tuning_ranges: dict[str, list[float]]
    estimators: list[Estimator] | None
    active: int | None
    design: dict[str, Any] | None
    reachable: Reachable
    health: dict[str, Any]
    run: str  # "running" | "paused" | "fault"
    scenario: str
    alarms: list[Alarm]


class Event(TypedDict):
    id: int
    t_s: float
    kind: str
    detail: str


class ScenarioInfo(TypedDict):
    name: str
    description: str


class Frame(TypedDict):
    type: str
    state: State
    samples: dict[str, list[Any]]


def _message(resp: httpx.Response) -> tuple[str, Any]:
    """The server's message: FastAPI's ``detail`` (string or validation list), else the body text."""
    try:
        body = resp.json()
    except ValueError:
        return resp.text.strip() or resp.reason_phrase, resp.text
    detail = body.get("detail", body) if isinstance(body, dict) else body
    if isinstance(detail, list):  # pydantic validation errors: "field: message" each
        parts = []
        for d in detail:
            if isinstance(d, dict):
                loc = ".".join(str(x) for x in d.get("loc", ()) if x != "body")
                parts.append(f"{loc}: {d.get('msg', d)}" if loc else str(d.get("msg", d)))
            else:
                parts.append(str(d))
        return "; ".join(parts), body
    if isinstance(detail, dict):
        return str(detail.get("message", detail)), body
    return str(detail), body


class MillforceClient:
    """Client of one millforce server. ``token``, when given, is sent as ``Authorization: Bearer``.
    ``timeout_s`` bounds every request (s). Usable as a context manager."""

    def __init__(self, base_url: str, token: str | None = None, *, timeout_s: float = 10.0,
                 transport: httpx.BaseTransport | None = None) -> None:  # fmt: skip
        self.base_url = base_url.rstrip("/")
        self.token = token
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout_s,
                                  transport=transport)  # fmt: skip

    # -- plumbing ------------------------------------------------------------------------------
    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> MillforceClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, method: str, path: str, *, json_body: Any = None,
                params: dict[str, Any] | None = None) -> httpx.Response:  # fmt: skip
        """One request; raises :class:`ApiError` for a non-2xx status."""
        try:
            query = {k: v for k, v in (params or {}).items() if v is not None}
            resp = self._http.request(method, path, json=json_body, params=query)
        except httpx.TransportError as exc:
            raise ApiError(0, f"cannot reach {self.base_url}: {exc}", method=method, url=path) from exc
        if resp.status_code >= 400:
            msg, body = _message(resp)
            raise ApiError(resp.status_code, msg, body, method=method, url=path)
        return resp

    def _json(self, method: str, path: str, **kw: Any) -> Any:
        return self.request(method, path, **kw).json()

    # -- reads ---------------------------------------------------------------------------------
    def state(self) -> State:
        return self._json("GET", "/api/state")

    def telemetry(self, since: int | None = None, every: int | None = None,
                  fields: Sequence[str] | None = None) -> dict[str, list[Any]]:  # fmt: skip
        """Columnar samples with ``seq > since``, every N-th (``seq`` always included)."""
        params = {"since": since, "every": every, "fields": ",".join(fields) if fields else None}
        return self._json("GET", "/api/telemetry", params=params)

    def channels(self) -> dict[str, Any]:
        """{"ts_s": sample time (s), "channels": [{name, unit, dtype, no_value, label}, ...]}."""
        return self._json("GET", "/api/channels")

    def events(self, since: int | None = None, limit: int | None = None) -> list[Event]:
        """Events with ``id > since``, oldest first (the server returns at most ``limit``, default 1000)."""
        return self.events_page(since, limit)["events"]

    def events_page(self, since: int | None = None, limit: int | None = None) -> dict[str, Any]:
        """The whole ``GET /api/events`` answer (``events`` plus ``oldest_id``/``newest_id`` if served)."""
        return self._json("GET", "/api/events", params={"since": since, "limit": limit})

    def scenarios(self) -> list[ScenarioInfo]:
        return self._json("GET", "/api/scenarios")["scenarios"]

    def export_csv(self, seconds: float | None = None) -> str:
        """The last ``seconds`` of samples as CSV text."""
        return self.request("GET", "/api/export.csv", params={"seconds": seconds}).text

    # -- writes (each returns the state it produced) -------------------------------------------
    def set_setpoint(self, force_n: float) -> State:
        return self._json("PUT", "/api/setpoint", json_body={"force_n": force_n})

    def set_tuning(self, **changes: Any) -> State:
        """``PATCH /api/tuning`` with any of wn_rad_s, xi, lam, reset_steps, p0, theta0, d, travel_um, …"""
        return self._json("PATCH", "/api/tuning", json_body=changes)

    def set_controller(self, mode: str) -> State:
        return self._json("PUT", "/api/controller", json_body={"mode": mode})

    def set_scenario(self, name: str | None = None, *, scenario: dict[str, Any] | None = None,
                     **extra: Any) -> State:  # fmt: skip
        """A built-in by ``name`` or an inline ``scenario`` table (the TOML-equivalent mapping)."""
        if (name is None) == (scenario is None):
            raise ValueError("give a scenario name or an inline scenario, not both")
        body: dict[str, Any] = {"name": name} if name is not None else {"scenario": scenario}
        body.update(extra)
        return self._json("PUT", "/api/scenario", json_body=body)

    def run(self, action: RunAction, steps: int | None = None) -> State:
        body: dict[str, Any] = {"action": action}
        if steps is not None:
            body["steps"] = int(steps)
        return self._json("POST", "/api/run", json_body=body)

    def start(self) -> State:
        return self.run("start")

    def pause(self) -> State:
        return self.run("pause")

    def resume(self) -> State:
        return self.run("resume")

    def step(self, steps: int = 1) -> State:
        return self.run("step", steps)

    def reset(self) -> State:
        return self.run("reset")

    def set_speed(self, factor: float | None) -> State:
        """Real-time factor 0.1 … 10, or None for as fast as possible."""
        return self._json("PUT", "/api/run/speed", json_body={"factor": factor})

    # -- recorded runs -------------------------------------------------------------------------
    def runs(self, **filters: Any) -> list[dict[str, Any]]:
        """Recorded runs, newest first (filters: kind, scenario, controller, limit)."""
        return self._json("GET", "/api/runs", params=filters)["runs"]

    def run_info(self, run_id: str) -> dict[str, Any]:
        """One run: index row, config, metrics, events."""
        return self._json("GET", f"/api/runs/{run_id}")

    def run_data_csv(self, run_id: str) -> str:
        return self.request("GET", f"/api/runs/{run_id}/data.csv").text

    def recording(self, action: Literal["start", "stop", "status"] = "status",
                  **extra: Any) -> dict[str, Any]:  # fmt: skip
        """Start/stop recording the live run (``POST /api/recording``) or read its status."""
        if action == "status":
            return self._json("GET", "/api/recording")
        return self._json("POST", "/api/recording", json_body={"action": action, **extra})

    # -- telemetry stream ----------------------------------------------------------------------
    def ws_url(self, path: str = "/ws/telemetry") -> str:
        base = self.base_url.replace("https://", "wss://", 1).replace("http://", "ws://", 1)
        return base + path + (f"?token={self.token}" if self.token else "")

    def stream(self, *, max_frames: int | None = None, timeout_s: float = 10.0) -> Iterator[Frame]:
        """Frames of ``WS /ws/telemetry`` (about 30/s), until ``max_frames`` or the server closes.
        Raises :class:`ApiError` (status 0) when no frame arrives within ``timeout_s``."""
        from websockets.exceptions import ConnectionClosed, InvalidStatus
        from websockets.sync.client import connect

        headers = {"Authorization": f"Bearer {self.token}"} if self.token else None
        try:
            ws = connect(self.ws_url(), additional_headers=headers, open_timeout=timeout_s)
        except InvalidStatus as exc:
            raise ApiError(exc.response.status_code, "websocket refused", url="/ws/telemetry") from exc
        except OSError as exc:
            raise ApiError(0, f"cannot reach {self.ws_url()}: {exc}", url="/ws/telemetry") from exc
        n = 0
        with ws:
            while max_frames is None or n < max_frames:
                try:
                    msg = ws.recv(timeout=timeout_s)
                except TimeoutError as exc:
                    msg_ = f"no telemetry frame within {timeout_s:g} s"
                    raise ApiError(0, msg_, url="/ws/telemetry") from exc
                except ConnectionClosed:
                    return
                frame = json.loads(msg)
                if isinstance(frame, dict) and frame.get("type") == "frame":
                    n += 1
                    yield frame
