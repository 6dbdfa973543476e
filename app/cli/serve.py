"""``millforce serve``: the live loop, the API, the dashboard, the recorded runs and the 3D scene, as
:func:`app.main.create_app` wires them.

    millforce serve [--host 127.0.0.1] [--port 8000] [--viser-port 8080] [--no-scene] [--scenario demo]
                    [--speed 1] [--controller MODE] [--token TOKEN] [--log-level warning]
"""

from __future__ import annotations

import argparse
import gc
import sys
from typing import Any

from app.cli.options import EXIT_OK, fail, parse_port, parse_speed
from controller import MODES, native_core


def cmd_serve(args: argparse.Namespace) -> int:
    from app.api.security import SecurityError, check_bind, resolve_token
    from app.api.server import Server
    from app.live.loop import LiveLoop
    from app.main import create_app
    from controller import ScenarioError, TuningError

    token = resolve_token(args.token)  # --token or MILLFORCE_TOKEN
    try:
        check_bind(args.host, token)  # a non-loopback host needs a token
    except SecurityError as exc:
        return fail("serve", f"--host: {exc}")
    try:
        loop = LiveLoop(args.scenario, mode=args.controller, speed=args.speed, running=True)
    except ScenarioError as exc:
        return fail("serve", f"--scenario: {exc}")
    except TuningError as exc:
        return fail("serve", f"--controller: {exc}")
    app = create_app(loop, scene=not args.no_scene, viser_port=args.viser_port, manage_loop=True, token=token)
    try:
        server = Server(app, args.host, args.port, log_level=args.log_level)
    except OSError as exc:
        reason = exc.strerror or exc
        return fail("serve", f"--host/--port: cannot listen on {args.host}:{args.port}: {reason}")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"millforce serve: warning: listening on {args.host}, reachable from other machines",
              file=sys.stderr)
    speed = "as fast as possible" if args.speed is None else f"{args.speed:g}x real time"
    core = "compiled core" if native_core() else "plain-Python core"
    print(f"millforce: scenario {loop.scenario.name}, controller {loop.sim.mode}, {speed}, {core}")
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
                              description="Start the live loop, the REST/WebSocket API and the dashboard.")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=parse_port, default=8000, help="HTTP port (default 8000; 0: any free one)")
    p.add_argument("--viser-port", type=parse_port, default=8080,
                   help="3D scene port (default 8080; viser moves to the next free one)")
    p.add_argument("--no-scene", action="store_true", help="do not start the viser 3D scene")
    p.add_argument("--scenario", default="demo", help="built-in scenario or TOML path (default demo)")
    p.add_argument("--speed", type=parse_speed, default=1.0,
                   help="real-time factor in [0.1, 10], or 'max' (default 1)")  # fmt: skip
    p.add_argument("--controller", choices=MODES, default=None,
                   help="controller mode (default: the scenario's, robust for the built-ins)")  # fmt: skip
    p.add_argument("--token", default=None, metavar="TOKEN",
                   help="access token for writes and the WebSocket (default: $MILLFORCE_TOKEN); "
                        "required when --host is not loopback")  # fmt: skip
    p.add_argument("--log-level", default="warning", help="uvicorn log level (default warning)",
                   choices=("critical", "error", "warning", "info", "debug"))
    p.set_defaults(func=cmd_serve)
