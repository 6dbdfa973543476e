"""Dependencies shared by the routers."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import Depends, Request, WebSocket
from fastapi.responses import Response

from app.live.loop import LiveLoop


def get_loop(request: Request) -> LiveLoop:
    """The live loop the app was built around (``app.state.loop``)."""
    return request.app.state.loop


def get_loop_ws(websocket: WebSocket) -> LiveLoop:
    return websocket.app.state.loop


LoopDep = Annotated[LiveLoop, Depends(get_loop)]
LoopWsDep = Annotated[LiveLoop, Depends(get_loop_ws)]


_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False, ensure_ascii=False).encode


def dumps(obj: Any) -> str:
    """Compact JSON, the same text as ``json.dumps(obj, separators=(",", ":"), ensure_ascii=False)``; the
    payloads are cleaned of NaN beforehand (JSON has none), so this refuses one. A dict is encoded member
    by member: the encoder holds the interpreter lock for as long as one call runs, and a body of
    thousands of samples in one call (tens of ms) would hold up the live loop; a column at a time, the
    lock passes to the loop between columns."""
    if isinstance(obj, dict) and all(type(k) is str for k in obj):
        return "{" + ",".join(_encode(k) + ":" + _encode(v) for k, v in obj.items()) + "}"
    return _encode(obj)


class JSONText(Response):
    """A JSON response encoded with :func:`json.dumps` directly: FastAPI's ``jsonable_encoder`` walks
    every element in Python and is far too slow for columns of thousands of samples. (FastAPI
    documents a non-JSONResponse body as a string; app.main's OpenAPI document corrects that.)"""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        return dumps(content).encode("utf-8")
