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


def dumps(obj: Any) -> str:
    """Compact JSON; the payloads are cleaned of NaN beforehand (JSON has none), so this refuses one."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False)


class JSONText(Response):
    """A JSON response encoded with :func:`json.dumps` directly: FastAPI's ``jsonable_encoder`` walks
    every element in Python and is far too slow for columns of thousands of samples. (FastAPI
    documents a non-JSONResponse body as a string; app.main's OpenAPI document corrects that.)"""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        return dumps(content).encode("utf-8")
