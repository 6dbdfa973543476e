"""Error responses. Every refusal has the same shape, readable by people and programs:

    {"detail": [{"field": "wn_rad_s", "message": "must lie in [1, 500]", "allowed": "[1, 500]",
                 "loc": ["body", "wn_rad_s"], "type": "less_than_equal", "input": 900}]}

422: validation (pydantic, or the core's TuningError / ScenarioError / AlarmError), also for a number too
long for Python's integer parser (it is out of every allowed range); 400: a body that is not JSON at all;
415: a body sent without a JSON content type (also without any: see :func:`install`); 409: the command
does not fit the run state; 503: the loop is not running or is overloaded; 500: a bug (no stack trace is
sent). The statuses each operation can give are in the OpenAPI document (app/api/openapi.py).
"""

from __future__ import annotations

import functools
import json
import logging
import math
import typing
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.api.deps import JSONText
from app.api.schemas.requests import FIELD_RANGES, INTEGER_FIELDS
from app.live.loop import LoopConflictError, LoopUnavailableError
from controller import ScenarioError, TuningError
from controller.params import CoordinationError
from controller.process.nc import NcError
from controller.supervision.alarms import AlarmError

log = logging.getLogger("millforce.api")

_RANGE_TYPES = {"greater_than_equal", "less_than_equal", "greater_than", "less_than"}
_OPS = {"greater_than_equal": "≥", "less_than_equal": "≤", "greater_than": ">", "less_than": "<"}
_NUMBER_TYPES = {"float_type", "float_parsing", "int_type", "int_parsing", "int_from_float", "finite_number"}


def _num(v: float) -> str:
    """1000000 rather than 1e+06 for whole numbers (up to 2**32 − 1, the largest seed, digit by digit:
    rounded, a bound would not be the bound)."""
    if float(v).is_integer() and abs(v) < 2**32:
        return str(int(v))
    return f"{v:g}"


def _fmt_range(lo: float, hi: float) -> str:
    return f"[{_num(lo)}, {_num(hi)}]"


def _input(v: Any) -> Any:
    """The offending input, JSON-safe (NaN becomes the string 'NaN')."""
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, str | int | bool) or v is None:
        return v
    if isinstance(v, float):
        return v
    text = repr(v)
    return text if len(text) <= 200 else text[:200] + "…"


def _field(loc: tuple[Any, ...]) -> str:
    """The field a location names: the first name after 'body'/'query', with list indices appended."""
    parts = [p for p in loc if p not in ("body", "query", "path")]
    if not parts:
        return str(loc[0]) if loc else "body"
    out = str(parts[0])
    for p in parts[1:]:
        out += f"[{p}]" if isinstance(p, int) else f".{p}"
    return out


def declared_ranges(route: Any) -> dict[str, tuple[float, float]]:
    """(min, max) of each query or path parameter of ``route`` declared with both bounds."""
    out: dict[str, tuple[float, float]] = {}
    dependant = getattr(route, "dependant", None)
    for param in (*getattr(dependant, "query_params", ()), *getattr(dependant, "path_params", ())):
        bounds: dict[str, float] = {}
        for m in getattr(param.field_info, "metadata", ()):
            for key in ("ge", "gt", "le", "lt"):
                if getattr(m, key, None) is not None:
                    bounds[key[0]] = getattr(m, key)
        if "g" in bounds and "l" in bounds:
            out[param.alias] = (bounds["g"], bounds["l"])
    return out


def body_ranges(model: type[BaseModel] | None) -> dict[str, tuple[float, float]]:
    """(min, max) of each field of the body ``model`` declared with both bounds (a plugin's tunables:
    their names are not in FIELD_RANGES, and may be an API field's name)."""
    out: dict[str, tuple[float, float]] = {}
    for name, f in (model.model_fields if model is not None else {}).items():
        bounds = {
            k[0]: getattr(m, k) for m in f.metadata for k in ("ge", "le") if getattr(m, k, None) is not None
        }
        if "g" in bounds and "l" in bounds:
            out[name] = (bounds["g"], bounds["l"])
    return out


def describe(err: dict[str, Any], ranges: dict[str, tuple[float, float]] | None = None,
             body: dict[str, tuple[float, float]] | None = None) -> dict[str, Any]:  # fmt: skip
    """One pydantic error as {field, message, allowed?, loc, type, input}; ``ranges``: the route's own
    parameter ranges (:func:`declared_ranges`), before FIELD_RANGES; ``body``: its body's field ranges
    (:func:`body_ranges`), before FIELD_RANGES for a body field."""
    loc = tuple(err.get("loc", ()))
    typ = err.get("type", "")
    field = _field(loc)
    name = next((p for p in reversed(loc) if isinstance(p, str) and p not in ("body", "query")), field)
    base = field.split("[")[0].split(".")[0]
    own = ranges or {}
    rng = (
        (own.get(name) if loc[:1] in (("query",), ("path",)) else None)
        or ((body or {}).get(name) if loc[:1] == ("body",) else None)
        or FIELD_RANGES.get(name)
        or FIELD_RANGES.get(base)
    )
    ctx = err.get("ctx") or {}
    allowed: str | None = None
    if typ in _RANGE_TYPES or typ in _NUMBER_TYPES:
        kind = "a whole number" if (name in INTEGER_FIELDS or typ.startswith("int")) else "a number"
        if rng is not None:
            allowed = _fmt_range(*rng)
            message = f"must lie in {allowed}" if typ in _RANGE_TYPES else f"must be {kind} in {allowed}"
            if typ == "finite_number":
                message = f"must be a finite number in {allowed}"
        elif typ in _RANGE_TYPES:
            bound = next(iter(ctx.values()), "?")
            op = _OPS[typ]
            allowed = f"{op} {bound}"
            message = f"must be {allowed}"
        else:
            message = "must be a finite number" if typ == "finite_number" else f"must be {kind}"
    elif typ == "extra_forbidden":
        message = "unknown field"
    elif typ == "missing":
        message = "is required"
    elif typ in ("enum", "literal_error"):
        allowed = str(ctx.get("expected", ""))
        message = f"must be one of {allowed}"
    elif typ == "json_invalid":  # loc is ("body", character offset)
        pos = loc[1] if len(loc) > 1 else "?"
        field = "body"
        message = f"the body is not valid JSON ({ctx.get('error', 'parse error')} at character {pos})"
    elif typ in ("too_short", "too_long"):
        n = ctx.get("min_length") if typ == "too_short" else ctx.get("max_length")
        allowed = "four numbers [a1, a2, b0, b1]" if base == "theta0" else f"{n} items"
        message = f"must be {allowed}"
    else:
        message = str(err.get("msg", "invalid"))
        if message.startswith("Value error, "):
            message = message[len("Value error, ") :]
    out: dict[str, Any] = {"field": field, "message": message}
    if allowed is not None:
        out["allowed"] = allowed
    out["loc"] = [p if isinstance(p, str | int) else str(p) for p in loc]
    out["type"] = typ
    if "input" in err:
        out["input"] = _input(err["input"])
    return out


@functools.lru_cache(maxsize=256)
def _body_model(endpoint: Any) -> type[BaseModel] | None:
    """The endpoint's request-body model (an optional body's too), or None."""
    try:
        hints = typing.get_type_hints(endpoint)
    except Exception:
        return None
    for h in hints.values():
        for t in (h, *typing.get_args(h)):
            if isinstance(t, type) and issubclass(t, BaseModel):
                return t
    return None


def _body_fields(endpoint: Any) -> list[str]:
    """The field names of the endpoint's request-body model (for 'unknown field; allowed: …')."""
    model = _body_model(endpoint)
    return list(model.model_fields) if model is not None else []


def _is_json(content_type: str) -> bool:
    main = content_type.split(";", 1)[0].strip().lower()
    return main == "application/json" or (main.startswith("application/") and main.endswith("+json"))


INT_DIGITS_MAX = 4300  # Python's limit for parsing an integer literal (sys.get_int_max_str_digits)


def _long_number_errors(body: bytes, model: type[BaseModel] | None) -> list[dict[str, Any]]:
    """The refusal of a body holding an integer literal longer than Python parses: the body read again
    with such literals as ±inf and validated by the endpoint's model, so the field and its range are
    named; an infinite input is reported as the literal's length."""
    lengths: dict[float, int] = {}

    def parse_int(text: str) -> float | int:
        digits = len(text.lstrip("-"))
        if digits <= INT_DIGITS_MAX:
            return int(text)
        v = float("-inf") if text.startswith("-") else float("inf")
        lengths[v] = digits
        return v

    items: list[dict[str, Any]] = []
    try:
        obj = json.loads(body, parse_int=parse_int)
        if model is not None:
            model.model_validate(obj)
    except ValidationError as exc:
        items = [describe({**e, "loc": ("body", *e["loc"])}) for e in exc.errors()]
    except ValueError:
        items = []
    for it in items:
        v = it.get("input")
        if isinstance(v, str) and v in ("inf", "-inf"):
            it["input"] = f"a number of {lengths.get(float(v), INT_DIGITS_MAX + 1)} digits"
            if it.get("allowed"):
                it["message"] = f"must lie in {it['allowed']}"
    if not items:
        items = [{"field": "body", "message": f"holds a number of more than {INT_DIGITS_MAX} digits: "
                  "outside every allowed range", "loc": ["body"], "type": "number_too_long"}]  # fmt: skip
    return items


def _allowed_message(allowed: str) -> str:
    if allowed.startswith("["):
        return f"must lie in {allowed}"
    if allowed.startswith("unknown"):
        return allowed
    return f"must be {allowed}"


QUERY_FIELDS = frozenset({"fields"})  # core-validated query parameters


def error_body(field: str, message: str, *, type_: str, allowed: str | None = None,
               value: Any = None) -> dict[str, Any]:  # fmt: skip
    item: dict[str, Any] = {"field": field, "message": message}
    if allowed is not None:
        item["allowed"] = allowed
    item["loc"] = ["query" if field in QUERY_FIELDS else "body", field]
    item["type"] = type_
    if value is not None:
        item["input"] = _input(value)
    return {"detail": [item]}


def install(app: FastAPI) -> None:
    """Register the handlers on ``app``."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONText:
        # A body without a content type is refused like one with another type, not guessed to be JSON:
        # a page of another site can send such a body without a CORS preflight (a "simple request"), and
        # the OpenAPI document names application/json as the only type a body may have.
        ctype = request.headers.get("content-type")
        if not (ctype and _is_json(ctype)) and await request.body():  # FastAPI left the body unparsed
            said = f"not {ctype}" if ctype else "and the request has no Content-Type header"
            message = f"the body must be sent as JSON (Content-Type: application/json), {said}"
            body = error_body("content-type", message, type_="unsupported_media_type",
                              allowed="application/json", value=ctype)  # fmt: skip
            body["detail"][0]["loc"] = ["header", "content-type"]
            return JSONText(body, status_code=415)
        ranges = declared_ranges(request.scope.get("route"))
        body = body_ranges(_body_model(request.scope.get("endpoint")))
        items = [describe(e, ranges, body) for e in exc.errors()]
        broken = [it for it in items if it["type"] == "json_invalid"]
        if broken:  # not JSON at all: a malformed request (400), not a well-formed one with bad values
            return JSONText({"detail": broken}, status_code=400)
        # an extra field: say which fields the endpoint does take
        known = _body_fields(request.scope.get("endpoint"))
        for it in items:
            if it["type"] == "extra_forbidden" and known:
                it["message"] = f"unknown field; allowed: {', '.join(known)}"
        return JSONText({"detail": items}, status_code=422)

    async def _out_of_range(request: Request, exc: Exception) -> JSONText:
        # TuningError and CoordinationError both name the field, the value and what is allowed
        kind = "coordination_error" if isinstance(exc, CoordinationError) else "tuning_error"
        field, allowed, value = exc.field, exc.allowed, exc.value  # type: ignore[attr-defined]
        body = error_body(field, _allowed_message(allowed), type_=kind, allowed=allowed, value=value)
        return JSONText(body, status_code=422)

    app.add_exception_handler(TuningError, _out_of_range)
    app.add_exception_handler(CoordinationError, _out_of_range)

    @app.exception_handler(AlarmError)
    async def _alarm(request: Request, exc: AlarmError) -> JSONText:
        return JSONText(error_body("ids", str(exc), type_="alarm_error"), status_code=422)

    @app.exception_handler(ScenarioError)
    async def _scenario(request: Request, exc: ScenarioError) -> JSONText:
        return JSONText(error_body("scenario", str(exc), type_="scenario_error"), status_code=422)

    @app.exception_handler(NcError)
    async def _nc(request: Request, exc: NcError) -> JSONText:
        # a repeat while one runs does not fit the state (409); anything else is bad input (422)
        running = exc.field == "repeat" and "running" in str(exc)
        message = str(exc).removeprefix(f"{exc.field}: ")
        return JSONText(error_body(exc.field, message, type_="conflict" if running else "nc_error"),
                        status_code=409 if running else 422)  # fmt: skip

    @app.exception_handler(LoopConflictError)
    async def _conflict(request: Request, exc: LoopConflictError) -> JSONText:
        return JSONText(error_body(exc.field, exc.message, type_="conflict"), status_code=409)

    @app.exception_handler(LoopUnavailableError)
    async def _unavailable(request: Request, exc: LoopUnavailableError) -> JSONText:
        return JSONText(error_body("loop", str(exc), type_="unavailable"), status_code=503)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONText:
        cause = exc.__cause__
        if exc.status_code == 400 and isinstance(cause, ValueError) and "digits" in str(cause):
            items = _long_number_errors(await request.body(), _body_model(request.scope.get("endpoint")))
            return JSONText({"detail": items}, status_code=422)
        detail = exc.detail if isinstance(exc.detail, str) else "error"
        return JSONText({"detail": [{"field": None, "message": detail, "type": "http"}]},
                        status_code=exc.status_code, headers=getattr(exc, "headers", None))  # fmt: skip

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONText:
        log.exception("internal error on %s %s", request.method, request.url.path)
        return JSONText({"detail": [{"field": None, "message": "internal error", "type": "internal"}]},
                        status_code=500)  # fmt: skip
