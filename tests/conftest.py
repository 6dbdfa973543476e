"""Shared fixtures: live loops, a TestClient, and a real uvicorn server on a free loopback port.

Reusable by any test module:

- ``free_port()``: a TCP port on 127.0.0.1 that was free a moment ago.
- ``make_loop(**kw)``: a started :class:`app.live.loop.LiveLoop` (default: ``demo``, paused, small ring),
  stopped at teardown.
- ``client``: a ``TestClient`` around a paused ``demo`` loop (``client.loop`` is the loop).
- ``make_live_server(**kw)`` / ``live_server``: the full app under uvicorn in a thread on 127.0.0.1, with
  ``.url``, ``.ws_url``, ``.port``, ``.loop``; shut down (threads joined) at teardown. ``runs_root``: serve
  the runs API (and live recording) on that folder.
- ``plugins``: the controller registry as it was, restored at teardown: the plugins a test loads by module
  path (``plugins.load("faulty_plugins:Raises")``, tests/faulty_plugins.py) are gone after it.
- ``require_example_plugin()``: at a module's top, for the tests of the example plugin (examples/gspi)
  through millforce: the test command installs it; where it is not installed the module is skipped,
  unless MILLFORCE_REQUIRE_EXAMPLE is set (.ci/run), which makes it an error.
"""

from __future__ import annotations

import socket
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest

warnings.filterwarnings("ignore", message=".*httpx.*", category=DeprecationWarning)

from fastapi.testclient import TestClient  # noqa: E402

from app.api.server import Server  # noqa: E402
from app.live.loop import LiveLoop  # noqa: E402
from app.main import create_app  # noqa: E402


def require_example_plugin() -> None:
    import importlib.util
    import os

    if importlib.util.find_spec("millforce_gspi") is None:
        why = "the example plugin is not installed: python -m pip install ./examples/gspi"
        if os.environ.get("MILLFORCE_REQUIRE_EXAMPLE"):
            raise RuntimeError(why + " (MILLFORCE_REQUIRE_EXAMPLE is set)")
        pytest.skip(why, allow_module_level=True)


class Plugins:
    """Loads plugin controllers for one test (controller.run.registry.load_controller)."""

    def load(self, path: str) -> str:
        from controller.run.registry import load_controller

        return load_controller(path)


@pytest.fixture
def plugins(monkeypatch: pytest.MonkeyPatch) -> Plugins:
    from controller.run import registry

    registry.discover()  # the installed entry points stay; what the test adds goes
    for name in ("_plugins", "_paths", "_refused"):
        monkeypatch.setattr(registry, name, dict(getattr(registry, name)))
    return Plugins()


TEST_RING = 50_000  # 10 s of samples: enough for any test, cheap to allocate


def wait_for(pred: Callable[[], bool], timeout: float = 5.0, every: float = 0.01) -> bool:
    """Poll ``pred`` until it holds or ``timeout`` s pass; returns its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(every)
    return pred()


class StepOverride:
    """Stands in for a Simulator whose ``step`` is replaced, e.g. by one that raises or stalls: an
    installed millforce has a compiled Simulator (setup.py), whose methods cannot be monkeypatched.
    Every other attribute, read or written, is the real simulator's."""

    def __init__(self, sim: Any, step: Callable[[], None]) -> None:
        object.__setattr__(self, "_sim", sim)
        object.__setattr__(self, "step", step)

    def __getattr__(self, name: str) -> Any:
        return getattr(object.__getattribute__(self, "_sim"), name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(object.__getattribute__(self, "_sim"), name, value)


def break_step(loop: LiveLoop, on_call: int = 3) -> None:
    """Make the live simulator's ``step`` raise ZeroDivisionError at its ``on_call``-th call from now (in
    the loop thread, between steps), so that the loop enters its fault state when it runs."""
    calls = {"n": 0}

    def install(sim: Any) -> None:
        real = sim.step

        def broken() -> None:
            calls["n"] += 1
            if calls["n"] == on_call:
                raise ZeroDivisionError("injected")
            real()

        loop.sim = StepOverride(sim, broken)  # type: ignore[assignment]

    loop.call(install)


def free_port() -> int:
    """A port on 127.0.0.1 that was free when asked (prefer binding port 0 where you can)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def make_loop() -> Iterator[Callable[..., LiveLoop]]:
    loops: list[LiveLoop] = []

    def make(scenario: str = "demo", **kw: Any) -> LiveLoop:
        kw.setdefault("running", False)
        kw.setdefault("ring_capacity", TEST_RING)
        loop = LiveLoop(scenario, **kw)
        loop.start()
        loops.append(loop)
        return loop

    yield make
    for loop in loops:
        loop.stop()


@pytest.fixture
def client(make_loop: Callable[..., LiveLoop]) -> Iterator[TestClient]:
    loop = make_loop("demo")
    with TestClient(create_app(loop, runs=False, scene=False)) as c:
        c.loop = loop  # type: ignore[attr-defined]
        yield c


@dataclass
class LiveServer:
    server: Server
    loop: LiveLoop

    @property
    def port(self) -> int:
        return self.server.port

    @property
    def url(self) -> str:
        return self.server.url

    @property
    def ws_url(self) -> str:
        return self.server.url.replace("http://", "ws://", 1)

    def stop(self, timeout: float = 2.0) -> bool:
        """Stop uvicorn (its lifespan stops the loop) and join both threads; True when in time."""
        ok = self.server.stop(timeout)
        return self.loop.stop(timeout) and ok


@pytest.fixture
def make_live_server() -> Iterator[Callable[..., LiveServer]]:
    servers: list[LiveServer] = []

    def make(scenario: str = "demo", *, runs_root: Any = None, **kw: Any) -> LiveServer:
        kw.setdefault("ring_capacity", TEST_RING)
        loop = LiveLoop(scenario, **kw)
        app = create_app(loop, runs=runs_root is not None, runs_root=runs_root, scene=False, manage_loop=True)
        srv = LiveServer(Server(app, "127.0.0.1", 0).start(), loop)
        servers.append(srv)
        return srv

    yield make
    for s in servers:
        s.stop()


@pytest.fixture
def live_server(make_live_server: Callable[..., LiveServer]) -> LiveServer:
    """The demo at 1× real time, running, behind a real uvicorn on 127.0.0.1."""
    return make_live_server("demo", speed=1.0, running=True)
