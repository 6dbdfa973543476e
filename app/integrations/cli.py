"""The integrations' flags on the ``millforce`` command (a module of ``app.cli.main.COMMAND_MODULES``).

Adds to existing subcommands rather than new ones:

- ``serve --opcua [PORT] [--opcua-host HOST]``: the OPC UA server (extra ``opcua``; default port 4840,
  host 127.0.0.1; any other host needs the access token, as for ``--host``)
- ``serve --metrics``: Prometheus metrics at ``GET /metrics`` (extra ``metrics``)
- ``sweep ... --scheduler ADDRESS``, ``bench ... --scheduler ADDRESS``: the runs on an existing Dask cluster
  (extra ``cluster``)
- ``runs export RUN --format parquet|csv [--out FILE]``: a recorded run in the export schema
  (Parquet needs the extra ``parquet``)

A flag whose extra is not installed stops at parse time with one line naming the extra to install.
``serve`` (app/cli/serve.py) takes :func:`serve_extras` from its parser's defaults: the routers and
services it hands to :func:`app.main.create_app`, then :meth:`ServeExtras.install` on the finished app
(the metrics' WebSocket count, the console lines). ``sweep`` (app/cli/runs.py) takes its runner from
:func:`sweep_runner`, set the same way, and ``bench`` (app/cli/bench.py) its executor from
:func:`bench_executor`. The commands know nothing of this module.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from app.cli.options import EXIT_ERROR, EXIT_OK, fail, parse_port
from app.cli.serve import ServeExtras, cmd_serve
from app.integrations.extras import MissingExtraError, require

OPCUA_DEFAULT_PORT = 4840
OPCUA_MAX_HZ = 30.0  # the scene's rate: the OPC UA server reads the state at most this often


class _ExtraFlag(argparse.Action):
    """Stores the flag's value, after checking that its extra is installed (else a usage error)."""

    def __init__(self, *args: Any, extra: str, **kwargs: Any) -> None:
        self.extra = extra
        super().__init__(*args, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:  # fmt: skip
        try:
            require(self.extra, option_string or self.dest)
        except MissingExtraError as exc:
            parser.error(str(exc))
        setattr(namespace, self.dest, self.const if values is None else values)


class _ExtraSwitch(_ExtraFlag):
    """A switch (no value) that needs an extra."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, nargs=0, const=True, default=False, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:  # fmt: skip
        super().__call__(parser, namespace, None, option_string)


# -- serve -----------------------------------------------------------------------------------------
def _check_serve(args: argparse.Namespace) -> str | None:
    """The problem with the integration flags of ``serve`` (None: fine)."""
    from app.api.security import SecurityError, check_bind, resolve_token

    if args.opcua is not None:
        try:
            check_bind(args.opcua_host, resolve_token(args.token))
        except SecurityError as exc:
            return f"--opcua-host: {exc}"
        if not (math.isfinite(args.opcua_hz) and 1.0 <= args.opcua_hz <= OPCUA_MAX_HZ):
            return f"--opcua-hz: must lie in [1, {OPCUA_MAX_HZ:g}] (reads per second), got {args.opcua_hz:g}"
        if (args.opcua_cert is None) != (args.opcua_key is None):
            return "--opcua-cert and --opcua-key go together"
        for flag, path in (("--opcua-cert", args.opcua_cert), ("--opcua-key", args.opcua_key)):
            if path is not None and not Path(path).is_file():
                return f"{flag}: no such file: {path}"
    return None


def _cmd_serve(args: argparse.Namespace) -> int:
    problem = _check_serve(args)
    if problem is not None:
        return fail("serve", problem)
    return cmd_serve(args)


def serve_extras(loop: Any, args: argparse.Namespace) -> ServeExtras:
    """The integrations of ``serve``'s flags around ``loop`` (nothing without them). An OPC UA server is
    started here, before the loop thread runs; it stops with the app."""
    from app.api.security import VIEWER_TOKEN_ENV, resolve_token
    from app.main import _Closer

    out = ServeExtras()
    if getattr(args, "metrics", False):
        from app.integrations.metrics import MetricsService

        svc = MetricsService(loop)
        out.routers.append(svc.router)
        out.app_hooks.append(svc.install)
        out.urls.append("metrics    /metrics (Prometheus)")
    if getattr(args, "opcua", None) is not None:
        from app.integrations.opcua_server import OpcuaService

        viewer = resolve_token(getattr(args, "viewer_token", None), env_name=VIEWER_TOKEN_ENV)
        opc = OpcuaService(loop, host=args.opcua_host, port=args.opcua, token=resolve_token(args.token),
                           viewer_token=viewer, certificate=args.opcua_cert, private_key=args.opcua_key,
                           publish_hz=args.opcua_hz)  # fmt: skip
        # Started here, before the loop thread runs: asyncua builds its standard address space (seconds of
        # pure Python in this process), which would otherwise compete with the paced loop for the GIL.
        try:
            opc.start()
        except OSError as exc:
            reason = exc.strerror or exc
            raise SystemExit(fail("serve", f"--opcua: cannot listen on {opc.endpoint}: {reason}")) from None
        out.services.append(_Closer(opc.stop))  # stopped with the app
        out.urls.append(f"OPC UA     {opc.endpoint}")
    return out


# -- sweep -----------------------------------------------------------------------------------------
def sweep_runner(args: argparse.Namespace, local: Callable[..., Any]) -> Callable[..., Any]:
    """``local`` (app.runs.sweep.run_sweep), or its Dask counterpart when ``--scheduler`` is given (hook
    in ``app.cli.runs.cmd_sweep``)."""
    address = getattr(args, "scheduler", None)
    if address is None:
        return local
    from app.integrations.dask_sweep import dask_runner

    return dask_runner(address)


# -- bench -----------------------------------------------------------------------------------------
def bench_executor(args: argparse.Namespace) -> Callable[..., Any] | None:
    """None (the local processes), or the benchmark's runs on the Dask cluster of ``--scheduler`` (hook in
    ``app.cli.bench.cmd_bench``): app.integrations.dask_tasks.run_on_cluster, a failed connection a
    BenchError naming the flag."""
    address = getattr(args, "scheduler", None)
    if address is None:
        return None
    from app.integrations.dask_tasks import ClusterError, run_on_cluster
    from app.runs.bench import BenchError

    def execute(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]],
                on_outcome: Callable[[int, Any, str | None], None]) -> tuple[str, int]:  # fmt: skip
        try:
            where = run_on_cluster(fn, tasks, scheduler=address, on_outcome=on_outcome)
        except ClusterError as exc:
            raise BenchError(str(exc)) from None
        return f"the Dask cluster at {where.scheduler} ({where.workers} workers)", where.workers

    return execute


# -- runs export -----------------------------------------------------------------------------------
def cmd_export(args: argparse.Namespace) -> int:
    from app.integrations.export import export_run
    from app.runs.report import load_runs
    from app.runs.store import RunNotFoundError

    if args.format == "parquet":
        try:
            require("parquet", "--format parquet")
        except MissingExtraError as exc:
            return fail("runs export", str(exc))
    try:
        (run,) = load_runs([args.run], args.runs_dir)
    except RunNotFoundError as exc:
        hint = "give a run id from 'millforce runs' or a run folder"
        return fail("runs export", f"RUN: no run {exc} ({hint})", EXIT_ERROR)
    try:
        path = export_run(run, args.format, args.out)
    except OSError as exc:
        return fail("runs export", f"--out: cannot write {args.out}: {exc.strerror or exc}", EXIT_ERROR)
    print(path)
    return EXIT_OK


# -- registration ----------------------------------------------------------------------------------
def add_parser(subparsers: Any) -> None:
    """Add the flags to ``serve``, ``sweep`` and ``bench`` and ``export`` to ``runs`` (registered before)."""
    serve = subparsers.choices["serve"]
    serve.add_argument(
        "--opcua",
        nargs="?",
        const=OPCUA_DEFAULT_PORT,
        default=None,
        type=parse_port,
        metavar="PORT",
        action=_ExtraFlag,
        extra="opcua",
        help=f"also serve OPC UA on PORT (default {OPCUA_DEFAULT_PORT}; extra 'opcua')",
    )
    serve.add_argument("--opcua-host", default="127.0.0.1", metavar="HOST",
                       help="OPC UA address (default 127.0.0.1; another needs the token)")  # fmt: skip
    serve.add_argument(
        "--opcua-hz",
        type=float,
        default=OPCUA_MAX_HZ,
        metavar="HZ",
        help=f"OPC UA state reads per second, 1 to {OPCUA_MAX_HZ:g} (the default)",
    )
    serve.add_argument("--opcua-cert", metavar="FILE", default=None,
                       help="OPC UA server certificate (DER or PEM): encrypted endpoints")  # fmt: skip
    serve.add_argument("--opcua-key", metavar="FILE", default=None, help="private key of --opcua-cert (PEM)")
    serve.add_argument("--metrics", action=_ExtraSwitch, extra="metrics",
                       help="Prometheus metrics at GET /metrics (extra 'metrics')")  # fmt: skip
    serve.set_defaults(func=_cmd_serve, serve_extras=serve_extras)

    sweep = subparsers.choices["sweep"]
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        action=_ExtraFlag,
        extra="cluster",
        help="run on the Dask cluster at ADDRESS, e.g. tcp://host:8786 (extra 'cluster')",
    )
    sweep.set_defaults(sweep_runner=sweep_runner)

    bench = subparsers.choices["bench"]
    bench.add_argument("--scheduler", metavar="ADDRESS", default=None, action=_ExtraFlag, extra="cluster",
                       help="run on the Dask cluster at ADDRESS, e.g. tcp://host:8786 (extra 'cluster'; "
                       "--workers is then the cluster's)")  # fmt: skip
    bench.set_defaults(bench_executor=bench_executor)

    runs = subparsers.choices["runs"]
    sub = runs.add_subparsers(dest="runs_command", required=False, metavar="{export}")
    p = sub.add_parser("export", help="write a recorded run as Parquet or CSV (one schema for all runs)",
                       description="Write one recorded run (id, unique id prefix, 'latest' or run folder) "
                       "as Parquet or CSV in the export schema shared by every kind of run.")  # fmt: skip
    p.add_argument("run", metavar="RUN", help="run id, unique id prefix or 'latest' (see 'millforce runs'), "
                   "or a run folder")  # fmt: skip
    p.add_argument("--format", choices=("parquet", "csv"), default="parquet",
                   help="parquet (extra 'parquet') or csv (default parquet)")  # fmt: skip
    p.add_argument("--out", metavar="FILE", help="output file (default: RUN.FORMAT here)")
    p.add_argument(
        "--runs-dir",
        metavar="DIR",
        default=argparse.SUPPRESS,
        help="runs directory (default: $MILLFORCE_RUNS, else ./runs in the working directory)",
    )
    p.set_defaults(func=cmd_export)


__all__: Sequence[str] = ("ServeExtras", "add_parser", "bench_executor", "serve_extras", "sweep_runner")
