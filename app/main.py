"""Composition root: wires the live loop, the routers, the error handlers and the static files.

``create_app(loop)`` serves a loop someone else starts and stops (``millforce serve``, tests); without a
loop it builds one on the ``demo`` scenario and runs it for the app's lifetime (``uvicorn --factory
app.main:create_app``). Extensions plug in without touching this file's callers: ``extra_routers`` are
mounted before the static files, and ``services`` (objects with ``start()`` and ``stop()``, for example
the viser scene) are started after the loop and stopped before it.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from typing import Protocol

from fastapi import APIRouter, FastAPI

from .api import errors, routes_control, routes_safety, routes_state, routes_static, routes_telemetry
from .loop import LiveLoop
from .security import install_security


class Service(Protocol):
    """Something that runs beside the loop for the app's lifetime (its own threads, its own port)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...


def create_app(
    loop: LiveLoop | None = None,
    *,
    extra_routers: Sequence[APIRouter] = (),
    services: Sequence[Service] = (),
    manage_loop: bool | None = None,
    token: str | None = None,
) -> FastAPI:
    """The FastAPI app around ``loop``. ``manage_loop``: start/stop the loop with the app (default:
    only when the app made the loop itself). ``token``: access token for writes and the WebSocket
    (app/security.py; None: open, for loopback)."""
    if loop is None:
        loop = LiveLoop("demo")
        manage_loop = True if manage_loop is None else manage_loop
    own_loop = bool(manage_loop)
    services = (*services, routes_safety.HealthWatch(loop))  # issue 7: a lagging loop raises an alarm

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if own_loop:
            loop.start()
        started: list[Service] = []
        try:
            for s in services:
                s.start()
                started.append(s)
            yield
        finally:
            for s in reversed(started):
                s.stop()
            if own_loop:
                loop.stop()

    app = FastAPI(
        title="millforce",
        summary="Adaptive cutting-force control on a simulated milling machine: the live service",
        version="0.1.0",
        lifespan=lifespan,
    )
    app.state.loop = loop
    errors.install(app)
    install_security(app, token)  # issue 7: token, same-origin CORS, body size limit
    routers = (routes_state.router, routes_control.router, routes_telemetry.router, routes_safety.router)
    for r in (*routers, *extra_routers):
        app.include_router(r)
    app.include_router(routes_static.router)
    app.mount("/", routes_static.static_files(), name="static")  # last: it answers every other path
    return app
