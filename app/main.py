"""The one wiring root: builds the whole service, the live loop, the API routers, the recorded runs, the
3D scene, the error handlers, the security layer and the static files.

``create_app()`` alone is what ``millforce serve`` serves (``uvicorn --factory app.main:create_app``): a
loop on the ``demo`` scenario run for the app's lifetime, the runs API on ``$MILLFORCE_RUNS`` (or
``./runs``, absolute) and the viser scene on port 8080 (viser moves to the next free one). Callers that
start and stop a loop themselves pass it; tests switch off what they do not need (``runs=False``,
``scene=False``). ``extra_routers`` are mounted before the static files; ``services`` (objects with
``start()`` and ``stop()``) are started after the loop and stopped before it.
"""

from __future__ import annotations

import os
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from typing import Any, Protocol

from fastapi import APIRouter, FastAPI

from app import version
from app.api import (
    errors,
    methods,
    openapi,
    routes_adaptive,
    routes_control,
    routes_controllers,
    routes_lobes,
    routes_nc,
    routes_nc_program,
    routes_runs,
    routes_safety,
    routes_scene,
    routes_spectrum,
    routes_state,
    routes_static,
    routes_structure,
    routes_telemetry,
    routes_tools,
    routes_viser,
)
from app.api.security import install_security
from app.live.loop import LiveLoop
from app.runs.taught import TaughtModels
from app.runs.tools import ToolKeeper, ToolStore
from controller import Scenario

DEFAULT_VISER_PORT = 8080


class Service(Protocol):
    """Something that runs beside the loop for the app's lifetime (its own threads, its own port)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...


class _Closer:
    """A service whose stop() calls ``fn`` (start() does nothing)."""

    def __init__(self, fn: Callable[[], object]) -> None:
        self._fn = fn

    def start(self) -> None:
        pass

    def stop(self) -> None:
        self._fn()


def create_app(
    loop: LiveLoop | None = None,
    *,
    runs: bool = True,
    runs_root: str | os.PathLike[str] | None = None,
    scene: bool = True,
    viser_port: int = DEFAULT_VISER_PORT,
    extra_routers: Sequence[APIRouter] = (),
    services: Sequence[Service] = (),
    manage_loop: bool | None = None,
    token: str | None = None,
    viewer_token: str | None = None,
) -> FastAPI:
    """The FastAPI app around ``loop`` (None: a loop on ``demo``, started and stopped with the app).

    ``runs``: serve the recorded runs in ``runs_root`` (default ``$MILLFORCE_RUNS`` or ``./runs``, absolute)
    and record the live loop on request. ``scene``: the viser 3D scene on ``viser_port``, loopback only.
    ``manage_loop``: start/stop the loop with the app (default: only when the app made the loop
    itself). ``token``: the operator's access token (reads and writes; app/api/security.py; None: open,
    for loopback); ``viewer_token``: a read-only one beside it. ``app.state`` holds ``loop``, ``runs``
    (the RunsService or None), ``scene`` (the SlideScene or None) and ``urls``
    (lines naming where runs and scene are, for the console)."""
    if loop is None:
        loop = LiveLoop("demo")
        manage_loop = True if manage_loop is None else manage_loop
    own_loop = bool(manage_loop)
    live = loop
    routers: list[APIRouter] = [routes_state.router, routes_control.router, routes_telemetry.router,
                                routes_safety.router, routes_adaptive.router, routes_nc.router,
                                routes_nc_program.router,
                                routes_adaptive.make_analysis_route(), routes_lobes.router,
                                routes_spectrum.router, routes_structure.router,
                                routes_controllers.make_router()]  # fmt: skip
    all_services: list[Service] = list(services)
    urls: list[str] = []
    runs_service = slide_scene = None
    if not runs:
        routers.append(routes_tools.make_router(None))
    if runs:
        runs_router = routes_runs.make_router(loop, runs_root)
        runs_service = runs_router.service  # type: ignore[attr-defined]
        routers.append(runs_router)
        loop.model_source = TaughtModels(runs_service.root).load  # a new run starts from a taught model
        tools = ToolStore(runs_service.root)
        keeper = ToolKeeper(loop, tools)  # and from its tool's wear record, kept there
        loop.tool_store = keeper
        routers.append(routes_tools.make_router(tools))
        all_services.append(keeper)
        all_services.append(_Closer(runs_service.shutdown))  # close a live recording cleanly on exit
        urls.append(f"runs       {runs_service.root}")
        urls += [f"           run {r} was cut short: marked interrupted"
                 for r in runs_service.store.recovered]  # fmt: skip
    if scene:
        from app.scene.viser_scene import SlideScene, builtin_scenario

        def scenario_fn(name: str) -> Scenario | None:
            sc = live.scenario  # the loop's own (possibly inline) scenario draws the right workpiece
            return sc if sc.name == name else builtin_scenario(name)

        # loopback only, whatever the API listens on: viser has no access control (no token guards it)
        from app.live.surface import read_surface

        def surface_fn() -> dict[str, Any] | None:
            return read_surface(live, 1000) if live.alive else None

        slide_scene = SlideScene(state_fn=loop.state, host="127.0.0.1", port=viser_port,
                                 scenario_fn=scenario_fn, surface_fn=surface_fn)  # fmt: skip
        routers += [routes_scene.make_router(slide_scene), routes_viser.make_router(slide_scene)]
        all_services.append(slide_scene)
        urls.append(f"3D scene   /viser/ on this server (viser itself: {slide_scene.url}/, loopback only)")
    all_services.append(routes_safety.HealthWatch(loop))  # a lagging loop raises an alarm

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if own_loop:
            live.start()
        started: list[Service] = []
        try:
            for s in all_services:
                s.start()
                started.append(s)
            yield
        finally:
            for s in reversed(started):
                s.stop()
            if own_loop:
                live.stop()

    app = FastAPI(
        title="millforce",
        summary="Adaptive cutting-force control on a simulated milling machine: the live service",
        version=version(),
        lifespan=lifespan,
        generate_unique_id_function=openapi.operation_id,  # a generated client's function names
        docs_url=None,  # routes_static serves /docs from the installed Swagger UI (no CDN)
        redoc_url=None,
    )
    app.state.loop = loop
    app.state.runs = runs_service
    app.state.scene = slide_scene
    app.state.urls = urls
    errors.install(app)
    install_security(app, token, viewer_token=viewer_token)  # tokens, same-origin CORS, body size limit
    for r in (*routers, *extra_routers):
        app.include_router(r)
    app.include_router(routes_static.router)
    openapi.install(app, guarded=token is not None)  # every status code, constraint and unit
    # last: it answers every other path (405 with Allow for a path the API has with other methods)
    app.mount("/", methods.MethodGate(routes_static.static_files()), name="static")
    return app
