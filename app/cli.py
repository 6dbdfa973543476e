"""The ``millforce`` command.

    millforce serve [--host 127.0.0.1] [--port 8000] [--viser-port 8080] [--scenario demo] [--speed 1]
                    [--controller MODE]
    millforce simulate SCENARIO [--controller C] [--seed N] [--duration S] [--set KEY=VALUE ...]
                       [--json] [--out DIR]
    millforce scenarios

Pluggable: every module named in ``COMMAND_MODULES`` has ``add_parser(subparsers)``, which adds its
subcommands and sets ``func`` (``args -> exit code``) with ``set_defaults``. Keep heavy imports inside
``func`` so that ``millforce --help`` stays fast. Exit codes: 0 success, 2 bad flags or input (one
line on stderr naming the flag), others as the command documents.
"""

from __future__ import annotations

import argparse
import csv
import gc
import importlib
import json
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from controller import MODES, native_core

EXIT_OK, EXIT_USAGE = 0, 2

#: Modules that add subcommands; to add one, append its dotted name.
COMMAND_MODULES: list[str] = [
    "app.cli",  # serve, simulate, scenarios (this module)
    "app.cli_sessions",  # session, record, runs, report, sweep
    "app.integrations.cli",  # serve --opcua/--metrics, sweep --scheduler, runs export (after the above)
]


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def fail(cmd: str, message: str) -> int:
    """Print one line naming the problem; returns the usage exit code."""
    print(f"millforce {cmd}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


# ================================================================================================
# serve
# ================================================================================================
def parse_speed(text: str) -> float | None:
    """'1', '0.5', … in [0.1, 10], or 'max' / 'none' for as fast as possible."""
    from .loop import SPEED_RANGE

    if text.strip().lower() in ("max", "none", "asap"):
        return None
    lo, hi = SPEED_RANGE
    try:
        v = float(text)
    except ValueError:
        msg = f"must be a number in [{lo:g}, {hi:g}] or 'max', got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise argparse.ArgumentTypeError(f"must lie in [{lo:g}, {hi:g}] (or 'max'), got {text}")
    return v


def parse_port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a port number in [0, 65535], got {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in [0, 65535], got {v}")
    return v


def serve_extras(loop: Any, args: argparse.Namespace) -> tuple[list[Any], list[Any], list[str]]:
    """(routers, services, URL lines) that ``serve`` adds around the core API.

    This is the hook for the 3D scene (``app.scene``, a service with start()/stop() on
    ``args.viser_port``; read its port back after start, viser moves to a free one) and other
    extensions: append to the lists here."""
    from .api import routes_runs, routes_scene
    from .integrations import cli as integrations

    runs = routes_runs.make_router(loop)
    routers: list[Any] = [runs]
    services: list[Any] = [_Closer(runs.service.shutdown)]  # close a live recording cleanly on exit
    urls: list[str] = [f"runs       {runs.service.root}"]
    if not args.no_scene:
        from .scene import SlideScene, builtin_scenario

        def scenario_fn(name: str) -> Any:
            sc = loop.scenario  # the loop's own (possibly inline) scenario draws the right workpiece
            return sc if sc.name == name else builtin_scenario(name)

        # loopback only, whatever --host says: viser has no access control (the token cannot guard it)
        scene = SlideScene(state_fn=loop.state, host="127.0.0.1", port=args.viser_port,
                           scenario_fn=scenario_fn)  # fmt: skip
        routers.append(routes_scene.make_router(scene))
        services.append(scene)
        urls.append(f"3D scene   {scene.url}/ (loopback only)")
    integrations.extend_serve(loop, args, routers, services, urls)  # OPC UA, metrics (app/integrations)
    return routers, services, urls


class _Closer:
    """A service whose stop() calls ``fn`` (start() does nothing)."""

    def __init__(self, fn: Any) -> None:
        self._fn = fn

    def start(self) -> None:
        pass

    def stop(self) -> None:
        self._fn()


def cmd_serve(args: argparse.Namespace) -> int:
    from controller import ScenarioError, TuningError

    from .integrations import cli as integrations
    from .loop import LiveLoop
    from .main import create_app
    from .security import SecurityError, check_bind, resolve_token
    from .server import Server

    token = resolve_token(args.token)  # issue 7: --token or MILLFORCE_TOKEN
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
    routers, services, urls = serve_extras(loop, args)
    app = create_app(loop, extra_routers=routers, services=services, manage_loop=True, token=token)
    integrations.install_app(app, args)  # the metrics' WebSocket count (app/integrations)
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
    for line in urls:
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


# ================================================================================================
# simulate
# ================================================================================================
def parse_set(items: list[str] | None) -> dict[str, Any]:
    """KEY=VALUE pairs: numbers, or JSON for lists (theta0=[0.1,0.1,10,10]). ValueError names the item."""
    from controller.tuning import field_names

    out: dict[str, Any] = {}
    known = field_names()
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        if key not in known:
            raise ValueError(f"--set {key}: unknown tunable; known: {', '.join(known)}")
        text = text.strip()
        value: Any
        try:
            value = int(text)
        except ValueError:
            try:
                value = float(text)
            except ValueError:
                try:
                    value = json.loads(text)
                except json.JSONDecodeError:
                    raise ValueError(f"--set {key}: {text!r} is not a number or a JSON list") from None
        out[key] = value
    return out


def _clean(obj: Any) -> Any:
    from .loop import jsonable

    return jsonable(obj)


def write_outputs(result: Any, out: Path) -> list[Path]:
    """data.csv (one row per sample), metrics.json, events.csv in ``out``."""
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    names = list(result.data)
    table = np.column_stack([np.asarray(result.data[n], dtype=float) for n in names])
    data = out / "data.csv"
    with data.open("w", encoding="utf-8") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.10g")
    metrics = out / "metrics.json"
    metrics.write_text(json.dumps(_clean(result.metrics()), indent=2) + "\n", encoding="utf-8")
    events = out / "events.csv"
    with events.open("w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "kind", "detail"])
        for t_s, kind, detail in result.events:
            w.writerow([f"{t_s:.6f}", kind, detail])
    return [data, metrics, events]


def cmd_simulate(args: argparse.Namespace) -> int:
    from controller import ScenarioError, TuningError, load_scenario, simulate

    try:
        overrides = parse_set(args.set)
    except ValueError as exc:
        return fail("simulate", str(exc))
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        return fail("simulate", f"SCENARIO: {exc}")
    if args.duration is not None and not (math.isfinite(args.duration) and 0 < args.duration <= 3600):
        return fail("simulate", f"--duration: must lie in (0, 3600] s, got {args.duration:g}")
    try:
        sc.tuning.replace(**overrides)
    except TuningError as exc:
        return fail("simulate", f"--set {exc.field}: {exc}")
    try:
        result = simulate(sc, controller=args.controller, seed=args.seed, duration_s=args.duration,
                          **overrides)
    except TuningError as exc:
        return fail("simulate", f"--set {exc.field}: {exc}")
    except ValueError as exc:
        return fail("simulate", str(exc))
    metrics = _clean(result.metrics())
    if args.out:
        try:
            paths = write_outputs(result, Path(args.out))
        except OSError as exc:
            return fail("simulate", f"--out: cannot write {args.out}: {exc.strerror or exc}")
    if args.json:
        print(json.dumps(metrics, separators=(", ", ": ")))
    else:
        n = len(result)
        dur = n * sc.machine.ts_s
        print(f"{sc.name}: {n} samples ({dur:g} s), controller {result.mode}, seed {args.seed}")
        width = max((len(k) for k in metrics), default=0)
        for k, v in metrics.items():
            text = f"{v:.6g}" if isinstance(v, float) else json.dumps(v)
            print(f"  {k:<{width}}  {text}")
    if args.out and not args.json:
        for p in paths:
            print(f"wrote {p}")
    return EXIT_OK


# ================================================================================================
# scenarios
# ================================================================================================
def cmd_scenarios(args: argparse.Namespace) -> int:
    from controller.scenario import describe_builtins

    items = describe_builtins()
    width = max((len(d["name"]) for d in items), default=0)
    for d in items:
        print(f"{d['name']:<{width}}  {d['description']}")
    return EXIT_OK


# ================================================================================================
# wiring
# ================================================================================================
def add_parser(subparsers: Any) -> None:
    """Register serve, simulate and scenarios."""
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

    p = subparsers.add_parser("simulate", help="run a scenario headless and print its metrics")
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    p.add_argument("--controller", choices=MODES, default=None, help="controller mode (default robust)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="noise seed (default 0)")
    p.add_argument("--duration", type=float, metavar="S", help="machine time (s; default: the scenario's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="tunable override (repeatable)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument("--out", metavar="DIR", help="write data.csv, metrics.json and events.csv here")
    p.set_defaults(func=cmd_simulate)

    p = subparsers.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=cmd_scenarios)


def _command_module(name: str) -> Any:
    if name in ("app.cli", __name__):  # this module, also when run as ``python -m app.cli``
        return sys.modules[__name__]
    return importlib.import_module(name)


def build_parser() -> Parser:
    parser = Parser(prog="millforce",
                    description="Adaptive cutting-force control on a simulated milling machine.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        _command_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``millforce`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
