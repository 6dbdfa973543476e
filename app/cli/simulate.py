"""``millforce simulate`` (a scenario headless, its metrics, optionally its samples) and ``millforce
scenarios`` (the built-in ones).

    millforce simulate SCENARIO [--controller NAME|MODULE:CLASS] [--seed N] [--duration S]
                       [--set KEY=VALUE ...] [--json] [--out DIR]
    millforce scenarios
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from app.cli.options import EXIT_OK, add_controller_flag, add_set_flag, fail, parse_set, resolve_flag


def _clean(obj: Any) -> Any:
    from app.jsonvalues import jsonable

    return jsonable(obj)


def write_outputs(result: Any, out: Path, config: dict[str, Any] | None = None) -> list[Path]:
    """data.csv (one row per sample), metrics.json, events.csv in ``out``; with ``config``, also
    config.json (what ran: the scenario's name and, for a scenario file, its tables as read), which
    ``millforce calibrate`` reads the cutter from."""
    from app.runs.writer import csv_lines

    out.mkdir(parents=True, exist_ok=True)
    names = list(result.data)
    data = out / "data.csv"
    with data.open("w", encoding="utf-8") as fh:
        fh.write(",".join(names) + "\n")
        fh.writelines(csv_lines(names, result.data))
    metrics = out / "metrics.json"
    metrics.write_text(json.dumps(_clean(result.metrics()), indent=2) + "\n", encoding="utf-8")
    events = out / "events.csv"
    with events.open("w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "kind", "detail"])
        for t_s, kind, detail in result.events:
            w.writerow([repr(float(t_s)), kind, detail])
    paths = [data, metrics, events]
    if config is not None:
        cfg = out / "config.json"
        cfg.write_text(json.dumps(_clean(config), indent=2) + "\n", encoding="utf-8")
        paths.append(cfg)
    return paths


def run_config(
    scenario_arg: str,
    name: str,
    controller: str,
    seed: int,
    overrides: dict[str, Any],
    duration_s: float | None,
) -> dict[str, Any]:
    """What a headless run was: the scenario (a built-in's name, or a file's tables as read, so that
    the run can be read back without the file), the controller, seed, duration and --set values."""
    config: dict[str, Any] = {"scenario": name, "controller": controller, "seed": seed,
                              "duration_s": duration_s, "set": overrides}  # fmt: skip
    path = Path(scenario_arg)
    if path.suffix == ".toml" and path.is_file():
        # load_scenario read it a moment ago; without its tables the run still names it
        with contextlib.suppress(OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            config["scenario_dict"] = tomllib.loads(path.read_text(encoding="utf-8"))
    return config


def cmd_simulate(args: argparse.Namespace) -> int:
    from controller import ScenarioError, TuningError, load_scenario, simulate
    from controller.run.registry import check_params, controller_spec

    try:
        controller = None if args.controller is None else resolve_flag("--controller", args.controller)
    except ValueError as exc:
        return fail("simulate", str(exc))
    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        return fail("simulate", f"SCENARIO: {exc}")
    own = [t.name for t in controller_spec(controller or sc.mode).tunables]
    try:
        overrides = parse_set(args.set, own)
    except ValueError as exc:
        return fail("simulate", str(exc))
    if args.duration is not None and not (math.isfinite(args.duration) and 0 < args.duration <= 3600):
        return fail("simulate", f"--duration: must lie in (0, 3600] s, got {args.duration:g}")
    try:
        sc.tuning.replace(**{k: v for k, v in overrides.items() if k not in own})
        check_params(controller or sc.mode, {k: v for k, v in overrides.items() if k in own})
    except TuningError as exc:
        return fail("simulate", f"--set {exc.field}: {exc}")
    try:
        result = simulate(sc, controller=controller, seed=args.seed, duration_s=args.duration, **overrides)
    except TuningError as exc:
        if exc.field == "mode":  # the controller could not be made
            return fail("simulate", f"--controller: must be {exc.allowed}")
        return fail("simulate", f"--set {exc.field}: {exc}")
    except ValueError as exc:
        return fail("simulate", str(exc))
    metrics = _clean(result.metrics())
    if args.out:
        try:
            config = run_config(args.scenario, sc.name, result.mode, args.seed, overrides, args.duration)
            paths = write_outputs(result, Path(args.out), config)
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


def cmd_scenarios(args: argparse.Namespace) -> int:
    from controller.run.scenario import describe_builtins

    items = describe_builtins()
    width = max((len(d["name"]) for d in items), default=0)
    for d in items:
        print(f"{d['name']:<{width}}  {d['description']}")
    return EXIT_OK


def add_parser(subparsers: Any) -> None:
    """Register simulate and scenarios."""
    p = subparsers.add_parser("simulate", help="run a scenario headless and print its metrics",
                              description="Simulate a scenario headless and print its metrics; with --out, "
                              "also write its samples, metrics and events into an output folder (not a "
                              "recorded run: 'millforce record' records one).")  # fmt: skip
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    add_controller_flag(p, "the scenario's (robust for the built-ins)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="noise seed (default 0)")
    p.add_argument("--duration", type=float, metavar="S", help="machine time (s; default: the scenario's)")
    add_set_flag(p)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument(
        "--out", metavar="DIR", help="output folder for data.csv, metrics.json, events.csv and config.json"
    )
    p.set_defaults(func=cmd_simulate)

    p = subparsers.add_parser(
        "scenarios",
        help="list the built-in scenarios",
        description="List the built-in scenarios with a line describing each.",
    )
    p.set_defaults(func=cmd_scenarios)
