"""The OpenAPI document (``GET /openapi.json``): FastAPI's, completed so that a generated client can trust
it. Every operation declares every status code the server can give it, each with the error body
(``ErrorBody``):

- what follows from what the operation takes, declared here for all alike: 400 (the body is not JSON),
  415 (a body without ``Content-Type: application/json``) and 422 (invalid input) where it takes a body,
  422 where it takes parameters, 404 where its path names a run; 413 (the body size limit of
  app/api/security.py) and 500 (a bug) everywhere; 403 on every write (a foreign ``Origin``; with tokens
  also the viewer's token) and, when the server has a token, 401 with ``WWW-Authenticate`` on every
  operation, which then requires the bearer scheme;
- what only some operations can give (409 conflicts, 503 while the loop is unavailable), declared by
  the route itself (:func:`app.api.schemas.responses.errors`).

JSONText bodies are documented as JSON (their declared shape), and ``fields`` of ``GET /api/telemetry``
as what it is: comma-separated channel names (``style: form, explode: false``), each from the list.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from app.api.schemas.responses import ERROR_TEXT, ErrorBody
from app.api.security import GUARDED_PREFIXES, SAFE_METHODS
from app.live.ring import FIELDS

METHODS = frozenset({"get", "put", "post", "patch", "delete", "head", "options", "trace"})
ERROR_REF = {"$ref": "#/components/schemas/ErrorBody"}
BEARER = {"type": "http", "scheme": "bearer",
          "description": "the operator token of `millforce serve --token` (reads and writes) or the viewer "
                         "token of `--viewer-token` (reads only); docs/security.md"}  # fmt: skip
CHALLENGE = {"WWW-Authenticate": {"description": 'Bearer realm="millforce"', "schema": {"type": "string"}}}


def operation_id(route: APIRoute) -> str:
    """An operation's id: its function's name (``get_state``, ``patch_tuning``), unique in the app, which
    is what a client generated from the document names its functions."""
    return route.name


def _error(code: int, description: str | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"description": description or ERROR_TEXT[code],
                           "content": {"application/json": {"schema": ERROR_REF}}}  # fmt: skip
    if code == 401:
        out["headers"] = CHALLENGE
    return out


def _guarded(path: str) -> bool:
    return any(path == p or path.startswith(p + "/") for p in GUARDED_PREFIXES)


def declared_codes(path: str, method: str, op: dict[str, Any], *, guarded: bool) -> set[int]:
    """The refusals ``method path`` can give by what it takes (see the module docstring)."""
    codes = {413, 500}
    if "requestBody" in op:
        codes |= {400, 415, 422}
    if op.get("parameters"):
        codes.add(422)
    if "{run_id}" in path:
        codes.add(404)
    if method.upper() not in SAFE_METHODS:
        codes.add(403)
    if guarded and _guarded(path):
        codes.add(401)
    return codes


def _fields_parameter(op: dict[str, Any]) -> None:
    """``fields``: comma-separated names from the channel list (default: all), or from the operation's
    own list (``openapi_extra={"x-fields": [...]}``, taken out of the document here)."""
    names = op.pop("x-fields", None)
    for p in op.get("parameters", []):
        if p["name"] == "fields" and p["in"] == "query":
            p["style"], p["explode"] = "form", False
            p["schema"] = {"type": "array", "items": {"type": "string", "enum": list(names or FIELDS)},
                           "title": "Fields"}  # fmt: skip
            p["description"] = ("comma-separated channel names, in any order (absent or empty: all; "
                                "GET /api/channels lists them with their units)") if names is None else (
                                f"comma-separated names from {', '.join(names)}, in any order (absent or "
                                "empty: all)")  # fmt: skip


def build(app: FastAPI, *, guarded: bool) -> dict[str, Any]:
    """The document of ``app``; ``guarded``: the server has an access token."""
    schema = get_openapi(title=app.title, version=app.version, summary=app.summary,
                         description=app.description, routes=app.routes)  # fmt: skip
    components = schema.setdefault("components", {})
    components["securitySchemes"] = {"bearerToken": BEARER}
    defs = components.setdefault("schemas", {})
    if "ErrorBody" not in defs:
        body = ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
        defs.update(body.pop("$defs", {}))
        defs["ErrorBody"] = body
    for path, ops in schema["paths"].items():
        for method, op in ops.items():
            if method not in METHODS:
                continue
            responses = op.setdefault("responses", {})
            for resp in responses.values():
                body = resp.get("content", {}).get("application/json", {}).get("schema")
                if body is not None and body.get("type") == "string":  # a JSONText body is JSON
                    del body["type"]
            for code in sorted(declared_codes(path, method, op, guarded=guarded)):
                kept = responses.get(str(code), {}).get("description")
                fastapi_default = kept in (None, "Validation Error")
                responses[str(code)] = _error(code, None if fastapi_default else kept)
            if guarded and _guarded(path):
                op["security"] = [{"bearerToken": []}]
            _fields_parameter(op)
    for unused in ("HTTPValidationError", "ValidationError"):  # FastAPI's 422 body, replaced by ErrorBody
        defs.pop(unused, None)
    return schema


def install(app: FastAPI, *, guarded: bool) -> None:
    """Serve :func:`build`'s document (built once) as ``app.openapi()``."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = build(app, guarded=guarded)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
