"""GET /api/scene: where the dashboard finds the viser scene (it runs on its own port)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from app.api.schemas import SceneOut


def make_router(scene: Any) -> APIRouter:
    """``scene``: an :class:`app.scene.viser_scene.SlideScene` (anything with ``port`` and ``url``).

    The port is read back from viser on every request: viser silently moves to the next free port when
    the asked one is busy. The scene binds to loopback only (viser has no access control), so the URL
    names 127.0.0.1 whatever address the API itself listens on."""
    router = APIRouter(tags=["scene"])

    @router.get("/api/scene", response_model=SceneOut)
    def scene_info(request: Request) -> dict[str, Any]:
        """The URL of the 3D scene (an iframe target) and its port."""
        return {"url": f"http://127.0.0.1:{scene.port}/", "port": scene.port, "loopback_only": True}

    return router
