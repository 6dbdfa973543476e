"""The controllers: ``GET /api/controllers`` lists every one the server knows with what it declares, and
``PATCH /api/controllers/{name}/tuning`` (one route per plugin with tunables of its own, each with its
body's ranges in the OpenAPI document) sets a plugin's own tunables. Selecting one is ``PUT
/api/controller`` (routes_control). The routes are made when the app is, after the server loaded its
plugins (``millforce serve --plugin``; the entry points: here, at the latest): no request imports code."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import JSONText, LoopDep
from app.api.schemas.controllers import ControllersOut, controller_info, params_model, tuning_path
from app.api.schemas.responses import errors, json_body
from app.api.schemas.state import StateOut
from controller.run.registry import ControllerSpec, controllers, discover, refused


def _tuning_route(router: APIRouter, spec: ControllerSpec) -> None:
    body_model = params_model(spec)

    def patch(body: Any, loop: LoopDep) -> JSONText:
        return JSONText(loop.set_params(spec.name, **body.changes()))

    patch.__annotations__["body"] = body_model  # FastAPI reads the body's model from the annotation
    names = ", ".join(f"{t.name} ({t.unit}, {t.lo:g} … {t.hi:g})" for t in spec.tunables)
    router.add_api_route(
        tuning_path(spec.name), patch, methods=["PATCH"], response_class=JSONText,
        responses={**json_body(StateOut, "The state the change produced"), **errors(503)},
        summary=f"Change {spec.name}'s own tunables", name=f"patch_tuning_of_{spec.name.replace('-', '_')}",
        description=f"{spec.label}. Its tunables: {names}. Applied from the next sample while it runs, kept "
                    "for when it is selected otherwise. Out of range: 422 naming the field and the range.",
    )  # fmt: skip


def make_router() -> APIRouter:
    """The routes for the controllers known now (the entry points are loaded here if not yet)."""
    discover()
    router = APIRouter(prefix="", tags=["control"])

    @router.get("/api/controllers", response_class=JSONText, summary="The controllers and their tunables",
                responses=json_body(ControllersOut))  # fmt: skip
    def get_controllers() -> JSONText:
        """Every controller PUT /api/controller selects (the built-ins, then the plugins), each with its
        own tunables (units, ranges, defaults; set at ``tuning_path``) and the shared tunables it reads;
        and the installed plugins refused at load, with the reason."""
        return JSONText({"controllers": [controller_info(s) for s in controllers()], "refused": refused()})

    for spec in controllers():
        if spec.tunables:
            _tuning_route(router, spec)
    return router
