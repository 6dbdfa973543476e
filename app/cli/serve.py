"""``millforce serve``: the live loop, the API, the dashboard, the recorded runs and the 3D scene, as
:func:`app.main.create_app` wires them.

    millforce serve [--host 127.0.0.1] [--port 8000] [--viser-port 8080] [--no-scene] [--scenario demo]
                    [--speed 1] [--controller NAME] [--plugin MODULE:CLASS ...] [--token TOKEN]
                    [--runs-dir DIR] [--log-level warning]

The plugins (``--plugin``, and the installed entry points of ``millforce.controllers``) are loaded here,
before the app is made: the API selects among them and never imports code.
"""

from __future__ import annotations

import argparse
import gc
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.cli.options import (
    CONTROLLER_HELP,
    EXIT_OK,
    add_runs_dir_flag,
    fail,
    parse_port,
    parse_speed,
    resolve_flag,
)
from controller import native_core


@dataclass
class ServeExtras:
    """What a plug-in adds to ``serve`` (app/integrations/cli.py: ``--opcua``, ``--metrics``):
    ``routers`` and ``services`` for :func:`app.main.create_app`, then :meth:`install` on the app it made.
    A plug-in sets ``serve_extras`` (``(loop, args) -> ServeExtras``) among the parser's defaults."""

    routers: list[Any] = field(default_factory=list)
    services: list[Any] = field(default_factory=list)
    urls: list[str] = field(default_factory=list)  # console lines, added to ``app.state.urls``
    app_hooks: list[Callable[[Any], None]] = field(default_factory=list)  # applied to the finished app

    def install(self, app: Any) -> Any:
        """Apply the app hooks (before the app serves) and add the console lines; returns ``app``."""
        for hook in self.app_hooks:
            hook(app)
        app.state.urls.extend(self.urls)
        return app


def cmd_serve(args: argparse.Namespace) -> int:
    from app.api.security import VIEWER_TOKEN_ENV, SecurityError, check_bind, resolve_token
    from app.api.server import Server
    from app.live.loop import LiveLoop
    from app.live.priority import set_server_priority
    from app.main import create_app
    from controller import ScenarioError, TuningError

    token = resolve_token(args.token)  # --token or MILLFORCE_TOKEN
    viewer_token = resolve_token(args.viewer_token, env_name=VIEWER_TOKEN_ENV)
    try:
        check_bind(args.host, token, viewer_token)  # a non-loopback host needs a token
    except SecurityError as exc:
        flag = "--viewer-token" if viewer_token and "viewer" in str(exc) else "--host"
        return fail("serve", f"{flag}: {exc}")
    from controller.run.registry import discover, refused

    discover()  # the installed plugins, then the ones named here
    try:
        plugins = [resolve_flag("--plugin", p) for p in args.plugin or ()]
        mode = None if args.controller is None else resolve_flag("--controller", args.controller)
    except ValueError as exc:
        return fail("serve", str(exc))
    server_nice = set_server_priority()  # before any thread starts: they all inherit it
    try:
        loop = LiveLoop(args.scenario, mode=mode, speed=args.speed, running=True)
    except ScenarioError as exc:
        return fail("serve", f"--scenario: {exc}")
    except TuningError as exc:
        return fail("serve", f"--controller: {exc}")
    loop.stats.server_nice = server_nice
    plugin = getattr(args, "serve_extras", None)  # --opcua, --metrics (app/integrations)
    extras = ServeExtras() if plugin is None else plugin(loop, args)
    app = extras.install(create_app(loop, scene=not args.no_scene, viser_port=args.viser_port, token=token,
                                    viewer_token=viewer_token, extra_routers=extras.routers,
                                    services=extras.services, manage_loop=True,
                                    runs_root=args.runs_dir))  # fmt: skip
    try:
        server = Server(app, args.host, args.port, log_level=args.log_level)
    except OSError as exc:
        reason = exc.strerror or exc
        return fail("serve", f"--host/--port: cannot listen on {args.host}:{args.port}: {reason}")
    for r in refused():  # once the server can start: an error above stays the one line on stderr
        print(f"millforce serve: warning: plugin {r['name']} not loaded ({r['origin']}): {r['reason']}",
              file=sys.stderr)  # fmt: skip
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"millforce serve: warning: listening on {args.host}, reachable from other machines",
            file=sys.stderr,
        )
    speed = "as fast as possible" if args.speed is None else f"{args.speed:g}x real time"
    core = "compiled core" if native_core() else "plain-Python core"
    print(f"millforce: scenario {loop.scenario.name}, controller {loop.sim.mode}, {speed}, {core}")
    if plugins:
        print(f"  plugins    {', '.join(plugins)} (from --plugin)")
    print(f"  dashboard  {server.url}/")
    print(f"  API docs   {server.url}/docs")
    for line in app.state.urls:
        print(f"  {line}")
    print("  Ctrl-C to stop", flush=True)
    # Everything built so far lives as long as the server: move it out of the cyclic collector's
    # reach, so that a full collection walks only what requests create (shorter pauses of the loop).
    gc.collect()
    gc.freeze()
    try:
        server.run()  # lifespan starts the loop and the services, and stops them on the way out
    except KeyboardInterrupt:
        pass  # uvicorn has shut down already; it re-raises the signal for us
    finally:
        loop.stop()
    print("millforce: stopped", flush=True)
    return EXIT_OK


def add_parser(subparsers: Any) -> None:
    """Register serve."""
    p = subparsers.add_parser("serve", help="run the live machine, the API and the dashboard",
                              description="Start the live loop, the REST/WebSocket API, the dashboard and "
                              "the 3D scene; live recordings go to the runs directory.")  # fmt: skip
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=parse_port, default=8000, help="HTTP port (default 8000; 0: any free one)")
    p.add_argument(
        "--viser-port",
        type=parse_port,
        default=8080,
        help="3D scene port (default 8080; viser moves to the next free one)",
    )
    p.add_argument("--no-scene", action="store_true", help="do not start the viser 3D scene")
    p.add_argument("--scenario", default="demo", help="built-in scenario or TOML path (default demo)")
    p.add_argument("--speed", type=parse_speed, default=1.0,
                   help="real-time factor in [0.1, 10], or 'max' (default 1)")  # fmt: skip
    p.add_argument("--controller", metavar="NAME", default=None,
                   help=f"controller at start: {CONTROLLER_HELP}; default: the scenario's, robust for the "
                   "built-ins")  # fmt: skip
    p.add_argument("--plugin", action="append", metavar="MODULE:CLASS",
                   help="load a plugin controller at start (repeatable): a subclass of "
                   "controller.ForceController; then selectable by its name")  # fmt: skip
    p.add_argument(
        "--token",
        default=None,
        metavar="TOKEN",
        help="operator token: reads and writes (default: $MILLFORCE_TOKEN); with it set, "
        "every read of data needs a token too; required when --host is not loopback",
    )
    p.add_argument(
        "--viewer-token",
        default=None,
        metavar="TOKEN",
        help="viewer token: reads only (default: $MILLFORCE_VIEWER_TOKEN); needs --token",
    )
    add_runs_dir_flag(p)
    p.add_argument(
        "--log-level",
        default="warning",
        help="uvicorn log level (default warning)",
        choices=("critical", "error", "warning", "info", "debug"),
    )
    p.set_defaults(func=cmd_serve)
