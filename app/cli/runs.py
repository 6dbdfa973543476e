"""CLI commands for scripted sessions, recorded runs, reports and sweeps (plugged into :mod:`app.cli.main`).

    millforce session FILE [--live URL] [--seed N] [--controller NAME ...] [--runs-dir DIR] [--junit FILE]
    millforce record SCENARIO [--controller C] [--seed N] [--duration S] [--set NAME=VALUE ...]
    millforce runs [--runs-dir D] [--json] [--kind K] [--scenario S] [--controller C] [--limit N]
    millforce report RUN [RUN ...] --out DIR
    millforce sweep SCENARIO --grid NAME=V1,V2 [--grid ...] [--seeds N] [--jobs N] [--out DIR]

The runs directory is ``--runs-dir``, else ``$MILLFORCE_RUNS``, else ``./runs``, always printed as an
absolute path; ``--out`` is always an output folder. A RUN is a full run id, a unique prefix of one,
``latest``, or the path of a run folder. Exit codes: 0 success (a session: every expectation holds), 1 a
session expectation failed, 2 bad flags or input (one line naming the flag or key; an ambiguous run
prefix lists the candidates), 3 the work could not be done (server unreachable, a run missing).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from app.cli.options import (
    CONTROLLER_HELP,
    EXIT_ERROR,
    EXIT_FAILED,
    EXIT_OK,
    add_runs_dir_flag,
    add_set_flag,
    fail,
    parse_set,
    resolve_flag,
)
from controller import MODES


def open_store(args: argparse.Namespace) -> Any:
    """The runs store of ``--runs-dir``; runs whose writer died are marked interrupted (said on stderr)."""
    from app.runs.store import RunStore

    store = RunStore(args.runs_dir)
    for run_id in store.recovered:
        print(f"millforce: run {run_id} was cut short; marked interrupted", file=sys.stderr)
    return store


# -- session ---------------------------------------------------------------------------------------
def cmd_session(args: argparse.Namespace) -> int:
    from app.client import ApiError
    from app.sessions.format import SessionError, load_session, resolve_session_path
    from app.sessions.runner import run_session

    try:
        chosen = tuple(resolve_flag("--controller", c) for c in args.controller or ())
    except ValueError as exc:
        return fail("session", str(exc))
    try:
        session = load_session(resolve_session_path(args.file))
    except SessionError as exc:
        return fail("session", str(exc))
    if chosen:  # instead of the file's; an expectation kept for other controllers does not apply
        session = dataclasses.replace(session, controllers=tuple(dict.fromkeys(chosen)))
    root = None if args.no_record or args.live else open_store(args).root
    try:
        if args.live:
            from app.client import MillforceClient

            with MillforceClient(args.live, token=args.token) as client:
                report = run_session(session, seed=args.seed, live=client, record=not args.no_record)
        else:
            report = run_session(session, seed=args.seed, runs_root=root, record=not args.no_record)
    except SessionError as exc:
        return fail("session", str(exc))
    except ApiError as exc:
        return fail("session", f"live server: {exc}", EXIT_ERROR)
    for o in report.outcomes:
        if not o.passed or not args.quiet:
            print(o.line())
    if args.junit:
        report.write_junit(args.junit)
    n, bad = len(report.outcomes), len(report.failures())
    runs = ", ".join(f"{r.controller}: {r.run_id}" for r in report.runs if r.run_id)
    where = "headless" if report.where == "headless" else f"live {report.where}"
    verdict = "PASSED" if report.passed else "FAILED"
    seed = session.seed if args.seed is None else args.seed
    tail = f"; runs {runs}" if runs else ""
    if runs and root is not None:
        tail += f" in {root}"
    print(f"session {session.name} {verdict}: {n - bad}/{n} expectations hold ({where}, seed {seed}){tail}")
    return EXIT_OK if report.passed else EXIT_FAILED


# -- record ----------------------------------------------------------------------------------------
def cmd_record(args: argparse.Namespace) -> int:
    from app.runs.tools import ToolStore
    from app.runs.writer import record_result
    from controller import ScenarioError, TuningError, load_scenario, simulate

    root = open_store(args).root
    tools = ToolStore(root)
    try:
        sc = load_scenario(args.scenario)
        sets = parse_set(args.set)
        sc = sc.with_tuning(**sets) if sets else sc
        start = tools.load(sc.tool_id) if sc.wear_monitor.enabled else None  # the tool's wear so far
        res = simulate(sc, controller=args.controller, seed=args.seed, duration_s=args.duration,
                       tool_record=start)  # fmt: skip
    except (ScenarioError, TuningError, ValueError) as exc:
        return fail("record", str(exc))
    run_id = record_result(res, root, kind="headless", label=args.label)
    m = res.metrics()
    print(f"{run_id}  rms_error_n={m['rms_error_n']:.4g}  saturated_fraction={m['saturated_fraction']:.3g}")
    if res.tool is not None:
        tools.save(res.tool, run=run_id)
        g = res.tool.growth_pct
        print(
            f"tool {res.tool.tool}: {res.tool.cut_length_mm:.1f} mm cut, force growth "
            + ("not yet measured" if g is None else f"{g:+.1f} %")
            + f", {res.tool.level}"
        )
    print(f"recorded in {root}")
    return EXIT_OK


# -- runs ------------------------------------------------------------------------------------------
def cmd_runs(args: argparse.Namespace) -> int:
    from app.runs.report import format_value

    store = open_store(args)
    if not (store.root / "index.sqlite").is_file() and not args.json:
        print(f"no runs in {store.root}")
        return EXIT_OK
    runs = store.list(kind=args.kind, scenario=args.scenario, controller=args.controller, limit=args.limit)
    if args.json:
        print(json.dumps([r.as_dict() for r in runs], indent=2))
        return EXIT_OK
    cols = ["id", "kind", "scenario", "controller", "seed", "started", "dur_s", "status", "verdict",
            "rms_n", "sat_frac", "reach"]  # fmt: skip
    rows = [[r.id, r.kind, r.scenario, r.controller, r.seed, r.started_at[:19], r.duration_s, r.status,
             r.verdict, r.metrics.get("rms_error_n"), r.metrics.get("saturated_fraction"),
             r.metrics.get("reachable")] for r in runs]  # fmt: skip
    cells = [cols, *[[format_value(v, missing="-") for v in row] for row in rows]]
    widths = [max(len(c[i]) for c in cells) for i in range(len(cols))]
    for c in cells:
        print("  ".join(s.ljust(w) for s, w in zip(c, widths, strict=True)).rstrip())
    print(f"{len(runs)} runs in {store.root}")
    return EXIT_OK


# -- report ----------------------------------------------------------------------------------------
def cmd_report(args: argparse.Namespace) -> int:
    from app.runs.report import load_runs, write_report
    from app.runs.store import AmbiguousRunError, RunNotFoundError

    store = open_store(args)
    try:
        runs = load_runs(args.runs, store.root)
    except AmbiguousRunError as exc:
        return fail("report", f"RUN {exc}; give more of the id")
    except RunNotFoundError as exc:
        hint = "give a run id or prefix from 'millforce runs', 'latest', or a run folder"
        return fail("report", f"RUN: {exc} ({hint})", EXIT_ERROR)
    for p in write_report(runs, args.out):
        print(p)
    return EXIT_OK


# -- sweep -----------------------------------------------------------------------------------------
def cmd_sweep(args: argparse.Namespace) -> int:
    from app.runs.sweep import (
        SWEEP_METRICS,
        Progress,
        SweepError,
        default_metric,
        grid_points,
        parse_grid,
        run_sweep,  # fmt: skip
        sweep_warnings,
        write_csv,
        write_heatmap,
        write_points_csv,
    )
    from controller import ScenarioError

    try:
        grid = parse_grid(args.grid or [])
        metric = args.metric or default_metric(args.scenario)
        if metric not in SWEEP_METRICS:
            raise SweepError(f"--metric must be one of {', '.join(SWEEP_METRICS)}, got {metric!r}")
        axes = list(grid)
        x = args.x or axes[0]
        y = args.y or (next((a for a in axes if a != x), None))
        for flag, a in (("--x", x), ("--y", y)):
            if a is not None and a not in grid:
                raise SweepError(f"{flag} {a!r} is not a grid axis ({', '.join(axes)})")
        if x == y:
            raise SweepError("--x and --y must differ")
        if args.jobs is not None and args.jobs < 1:
            raise SweepError(f"--jobs must be ≥ 1, got {args.jobs}")
        if args.duration is not None and not 0 < args.duration <= 3600:
            raise SweepError(f"--duration must lie in (0, 3600] s, got {args.duration}")
        total = len(grid_points(grid)) * args.seeds
        for warning in sweep_warnings(args.scenario, grid, args.controller):
            print(f"millforce sweep: warning: {warning}", file=sys.stderr)
        prog = Progress(total) if not args.quiet else None
        # a plug-in (app.cli.main.COMMAND_MODULES) may set the runner: sweep --scheduler, on a Dask cluster
        hook = getattr(args, "sweep_runner", None)
        runner = run_sweep if hook is None else hook(args, run_sweep)
        res = runner(args.scenario, grid, seeds=args.seeds, jobs=args.jobs, controller=args.controller,
                     duration_s=args.duration, progress=prog.update if prog else None)  # fmt: skip
    except (SweepError, ScenarioError) as exc:
        return fail("sweep", str(exc))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for p in (write_csv(res, out / "sweep.csv"), write_points_csv(res, out / "points.csv"),
              write_heatmap(res, out / "heatmap.png", metric, x, y)):  # fmt: skip
        print(p)
    print(f"{total} runs in {res.wall_s:.1f} s on {len(res.pids)} worker processes (--jobs {res.jobs})")
    return EXIT_OK


# -- registration ----------------------------------------------------------------------------------
def add_parser(subparsers: Any) -> None:
    """Register session, record, runs, report and sweep on the ``millforce`` command."""
    p = subparsers.add_parser("session", help="run a scripted test session (TOML; see docs/sessions.md)",
                              description="Run a session headless (default) or against a live server; exit 0 "
                              "only when every expectation holds. Each controller's run is recorded with "
                              "its verdict (headless: in --runs-dir; live: in the server's runs "
                              "directory).")  # fmt: skip
    p.add_argument("file", metavar="FILE", help="session file, or the name of a shipped example (paper-fig7)")
    p.add_argument("--live", metavar="URL", help="run on the server at URL (e.g. http://127.0.0.1:8000)")
    p.add_argument("--token", metavar="TOKEN", help="API token for --live")
    p.add_argument("--seed", type=int, metavar="N", help="noise seed (default: the session's)")
    p.add_argument("--controller", action="append", metavar="NAME",
                   help=f"run the session under this controller instead of the file's (repeatable): "
                   f"{CONTROLLER_HELP}")  # fmt: skip
    add_runs_dir_flag(p)
    p.add_argument("--no-record", action="store_true", help="do not record the runs")
    p.add_argument("--junit", metavar="FILE", help="write JUnit XML (one testcase per expectation)")
    p.add_argument("-q", "--quiet", action="store_true", help="print failed expectations only")
    p.set_defaults(func=cmd_session)

    p = subparsers.add_parser("record", help="simulate a scenario headless and record the run",
                              description="Simulate a scenario headless and record it as a run of kind "
                              "'headless' in the runs directory; prints the run id and its metrics. The "
                              "run's tool starts from its wear record there and leaves it updated "
                              "(millforce tools).")  # fmt: skip
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    p.add_argument("--controller", choices=MODES, help="controller mode (default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="noise seed (default 0)")
    p.add_argument("--duration", type=float, metavar="S", help="machine time to simulate (s)")
    add_set_flag(p)
    p.add_argument("--label", help="free label stored with the run")
    add_runs_dir_flag(p)
    p.set_defaults(func=cmd_record)

    p = subparsers.add_parser("runs", help="list recorded runs",
                              description="List the recorded runs of the runs directory, newest first: "
                              "kind, scenario, controller, status (recording, complete, interrupted), "
                              "a session's verdict and the metrics.")  # fmt: skip
    add_runs_dir_flag(p)
    p.add_argument("--json", action="store_true", help="JSON instead of a table")
    p.add_argument("--kind", choices=("headless", "session", "live"), help="only runs of this kind")
    p.add_argument("--scenario", metavar="NAME", help="only runs of this scenario")
    p.add_argument("--controller", choices=MODES, help="only runs of this controller mode")
    p.add_argument("--limit", type=int, metavar="N", help="at most N runs (the newest)")
    p.set_defaults(func=cmd_runs)

    p = subparsers.add_parser("report", help="PNG plots and a metrics table of recorded runs, side by side",
                              description="Plot recorded runs side by side (force, slide, estimates, "
                              "covariance) and tabulate their metrics, into the output folder "
                              "--out.")  # fmt: skip
    p.add_argument(
        "runs",
        nargs="+",
        metavar="RUN",
        help="run id, unique id prefix or 'latest' (see 'millforce runs'), or a run folder",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for the PNGs and tables")
    add_runs_dir_flag(p)
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser("sweep", help="a grid of tunables × seeds in parallel worker processes",
                              description="Simulate every point of a grid of tunables for several seeds in "
                              "worker processes; write sweep.csv, points.csv and a heatmap into the "
                              "output folder --out.")  # fmt: skip
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    p.add_argument("--grid", action="append", metavar="NAME=V1,V2,...", help="a grid axis (repeat)")
    p.add_argument("--seeds", type=int, default=5, metavar="N", help="seeds 0..N-1 per point (default 5)")
    p.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: CPU count)")
    p.add_argument("--controller", choices=MODES, help="controller mode (default: the scenario's)")
    p.add_argument("--duration", type=float, metavar="S", help="machine time per run (s)")
    p.add_argument("--out", default="sweep-out", metavar="DIR", help="output folder (default sweep-out)")
    p.add_argument("--metric", help="heatmap metric (default: post-step RMS error when there is a step)")
    p.add_argument("--x", metavar="AXIS", help="heatmap x axis (default: the first grid axis)")
    p.add_argument("--y", metavar="AXIS", help="heatmap y axis (default: the second grid axis)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd_sweep)
