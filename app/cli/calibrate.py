"""``millforce calibrate``: the cutting-force coefficients of the machine's model from measured forces.

    millforce calibrate FILE [FILE ...] [--teeth N] [--diameter MM] [--up | --down] [--ae MM] [--ap MM]
                        [--rpm RPM] [--fz MM[,MM ...] | --feed MM_S[,MM_S ...]] [--skip-revs N]
                        [--revs-per-mean N] [--whole-cut] [--out cutting.toml] [--png fit.png] [--json]

A FILE is a dynamometer recording (CSV with ``t_s, fx_n, fy_n`` and optionally ``feed_per_tooth_mm`` per
row and ``angle_rad``; F_x along the feed, F_y feed-normal, in N) or a recorded run (its folder or its
``data.csv``: F_f, F_fn, feed per tooth, a_e and a_p from its channels, the cutter from its scenario).
The fit is :func:`controller.analysis.calibration.fit_coefficients` over the average force of every
revolution of every cut (a cut: a run of rows at one feed per tooth).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from app.cli.options import EXIT_FAILED, EXIT_OK, fail, number


def _numbers(text: str) -> list[float]:
    """'0.05,0.1': positive numbers, one per file."""
    out = []
    msg = f"must be numbers > 0 separated by commas, got {text!r}"
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(msg) from None
        if not (math.isfinite(v) and v > 0.0):
            raise argparse.ArgumentTypeError(msg)
        out.append(v)
    return out


def run_cutter(path: Path) -> Any:
    """The cutter (CuttingParams) of a recorded run's scenario, from the ``config.json`` beside its data
    (the scenario's source, else a built-in scenario of that name); None when there is none to read."""
    from controller import ScenarioError, builtin_names, load_scenario, scenario_from_dict

    cfg = (path if path.is_dir() else path.parent) / "config.json"
    try:
        config = json.loads(cfg.read_text(encoding="utf-8"))
        if config.get("scenario_dict"):
            return scenario_from_dict(config["scenario_dict"]).machine.cutting
        if config.get("scenario") in builtin_names():
            return load_scenario(config["scenario"]).machine.cutting
    except (OSError, ValueError, ScenarioError, AttributeError):
        return None
    return None


def plot_fit(obs: Any, cal: Any, path: str, title: str) -> None:
    """Measured average forces per observation and the fitted model's, over the feed per tooth."""
    import numpy as np
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.subplots()
    whole = obs.whole_cuts()
    order = np.argsort(whole.feed_per_tooth_mm)
    ff, ffn = cal.predict(whole.ae_mm, whole.ap_mm, whole.feed_per_tooth_mm)
    for name, measured, cut_mean, fitted, color in (("F̄_f", obs.ff_n, whole.ff_n, ff, "C0"),
                                                    ("F̄_fn", obs.ffn_n, whole.ffn_n, ffn, "C1")):  # fmt: skip
        key = "ff" if name == "F̄_f" else "ffn"
        ax.plot(obs.feed_per_tooth_mm, measured, ".", ms=3, alpha=0.35, color=color,
                label=f"{name} measured (per mean)", gid=f"measured_{key}")  # fmt: skip
        ax.plot(whole.feed_per_tooth_mm[order], cut_mean[order], "o", mfc="none", color=color,
                label=f"{name} measured (per cut)", gid=f"cut_{key}")  # fmt: skip
        ax.plot(whole.feed_per_tooth_mm[order], fitted[order], "-", color=color, label=f"{name} fitted",
                gid=f"fitted_{key}")  # fmt: skip
    ax.set_xlabel("feed per tooth c (mm)")
    ax.set_ylabel("average force per revolution (N)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=110)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from controller.analysis.calibration import (
        COEFFICIENTS,
        UNITS,
        AverageForces,
        CalibrationError,
        fit_coefficients,
        read_recording_csv,
        segment_recording,
    )
    from controller.params import CuttingParams

    try:
        recs = [read_recording_csv(f) for f in args.files]
    except CalibrationError as exc:
        return fail("calibrate", str(exc))
    runs = [r for r in recs if r.kind == "run"]
    # the cutter: the flags, else the first run's scenario, else the machine's default cutter
    cutters = [c for c in (run_cutter(Path(r.path)) for r in runs) if c is not None]
    base = cutters[0] if cutters else CuttingParams()
    if runs and not cutters:
        # the machine's default cutter would be a guess: its teeth also turn the path into revolutions
        unset = [f for f, v in (("--teeth", args.teeth), ("--diameter", args.diameter),
                                ("--up or --down", args.up)) if v is None]  # fmt: skip
        if unset:
            folder = Path(runs[0].path)
            folder = folder if folder.is_dir() else folder.parent
            why = ("it has no config.json beside it" if not (folder / "config.json").is_file() else
                   "its config.json names no scenario whose [machine.cutting] can be read (not a "
                   "built-in one, no source kept)")  # fmt: skip
            return fail("calibrate", f"{unset[0]}: required for {runs[0].path}: {why}")
    teeth = args.teeth if args.teeth is not None else base.teeth
    diameter = args.diameter if args.diameter is not None else base.diameter_mm
    up = args.up if args.up is not None else base.up_milling
    per_file = args.fz if args.fz is not None else args.feed
    flag = "--fz" if args.fz is not None else "--feed"
    needs = [r for r in recs if r.feed_per_tooth_mm is None]
    if per_file is not None and len(per_file) != len(needs):
        return fail("calibrate", f"{flag}: {len(per_file)} values for {len(needs)} files without a "
                    "feed_per_tooth_mm column (one value per such file, in order)")  # fmt: skip
    if needs and per_file is None:
        return fail(
            "calibrate",
            f"--fz: {needs[0].path} has no feed_per_tooth_mm column: give the feed "
            "per tooth of each such file (--fz MM,...) or its feed rate (--feed MM_S,... with --rpm)",
        )
    parts = []
    given = iter(per_file or [])
    for r in recs:
        kw: dict[str, Any] = {}
        if r.kind == "run":
            kw["ae_mm"] = r.ae_mm if args.ae is None else args.ae
            kw["ap_mm"] = r.ap_mm if args.ap is None else args.ap
        else:
            for name, v in (("--ae", args.ae), ("--ap", args.ap)):
                if v is None:
                    return fail("calibrate", f"{name}: required for {r.path} (a recording without the run's "
                                "width and depth of cut channels)")  # fmt: skip
            kw["ae_mm"], kw["ap_mm"] = args.ae, args.ap
        if r.feed_per_tooth_mm is not None:
            kw["feed_per_tooth_mm"] = r.feed_per_tooth_mm
        elif args.fz is not None:
            kw["feed_per_tooth_mm"] = next(given)
        else:
            kw["feed_mm_s"] = next(given)
        if r.angle_rad is not None:
            kw["angle_rad"] = r.angle_rad
        elif args.rpm is not None:
            kw["spindle_rpm"] = args.rpm
        elif r.kind == "run":
            try:
                kw["spindle_rpm"] = r.spindle_rpm(teeth)
            except CalibrationError as exc:
                return fail("calibrate", str(exc))
        else:
            return fail("calibrate", f"--rpm: required for {r.path} (no angle_rad column to find the "
                        "revolutions by)")  # fmt: skip
        try:
            parts.append(segment_recording(r.t_s, r.fx_n, r.fy_n, teeth=teeth,
                                           skip_revolutions=args.skip_revs,
                                           revolutions_per_mean=args.revs_per_mean, **kw))  # fmt: skip
        except CalibrationError as exc:
            return fail("calibrate", f"{r.path}: {exc}")
    obs = AverageForces.concatenate(parts)
    if args.whole_cut:
        obs = obs.whole_cuts()
    try:
        cal = fit_coefficients(obs, teeth=teeth, diameter_mm=diameter, up_milling=up)
    except CalibrationError as exc:
        return fail("calibrate", str(exc))
    cutter = f"{teeth} teeth, D = {diameter:g} mm, {'up' if up else 'down'} milling"
    if args.json:
        print(json.dumps(_finite(cal.as_dict())))
    else:
        pct = f"{100 * cal.confidence:g} %"
        print(f"calibrated from {cal.n_cuts} cuts, {cal.n_observations} average forces (feeds per tooth "
              f"{', '.join(f'{c:g}' for c in cal.feeds_per_tooth_mm)} mm); {cutter}")  # fmt: skip
        for name, v, se, (lo, hi), unit in zip(COEFFICIENTS, cal.coefficients, cal.standard_errors,
                                               cal.intervals, UNITS, strict=True):  # fmt: skip
            print(f"  {name:<10s} {v:12.6g} {unit:<5s}  s.e. {se:9.3g}   {pct} [{lo:.6g}, {hi:.6g}]")
        dof = f"{cal.dof} degrees of freedom" if cal.dof else "no degrees of freedom left: no intervals"
        print(f"residual {cal.residual_rms_n:.4g} N rms (σ = {cal.residual_std_n:.4g} N, {dof})")
    if args.png:
        try:
            plot_fit(obs, cal, args.png, f"calibration: {cutter}")
        except OSError as exc:
            return fail("calibrate", f"--png: cannot write {args.png}: {exc.strerror or exc}")
        if not args.json:
            print(f"wrote {args.png}")
    if args.out:
        try:
            text = cal.toml()
        except CalibrationError as exc:
            return fail("calibrate", f"--out: {exc}; not written", EXIT_FAILED)
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as exc:
            return fail("calibrate", f"--out: cannot write {args.out}: {exc.strerror or exc}")
        if not args.json:
            print(f"wrote {args.out}")
    return EXIT_OK


def _finite(obj: Any) -> Any:
    """JSON has no NaN: None where a figure is undefined (no degrees of freedom)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def add_parser(subparsers: Any) -> None:
    desc = ("Identify the cutting-force coefficients K_tc, K_rc, K_te, K_re of the machine's mechanistic "
            "model from dynamometer recordings at two or more feeds per tooth: the average force of every "
            "revolution is linear in the feed per tooth (Altintas, ch. 2), fitted by least squares; prints "
            "each coefficient with its standard error and 95 %% interval and the residual, and writes a "
            "[machine.cutting] table for a scenario file.")  # fmt: skip
    p = subparsers.add_parser(
        "calibrate", help="cutting-force coefficients from measured forces", description=desc
    )
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="recording CSV (t_s, fx_n, fy_n [, feed_per_tooth_mm] [, angle_rad]) or a recorded "
                   "run (its folder or data.csv)")  # fmt: skip
    p.add_argument(
        "--teeth",
        type=number(1, 16, integer=True, open_lo=False),
        default=None,
        metavar="N",
        help="flutes of the cutter (default: the run's scenario, else 2)",
    )
    p.add_argument(
        "--diameter",
        type=number(0.0, 1000.0),
        default=None,
        metavar="MM",
        help="cutter diameter (mm; default: the run's scenario, else 10)",
    )
    way = p.add_mutually_exclusive_group()
    way.add_argument(
        "--up",
        dest="up",
        action="store_const",
        const=True,
        default=None,
        help="up milling (default: the run's scenario, else up)",
    )
    way.add_argument("--down", dest="up", action="store_const", const=False, help="down milling")
    p.add_argument(
        "--ae",
        type=number(0.0, 1000.0),
        default=None,
        metavar="MM",
        help="radial width of cut (mm; required for a CSV; a run's own channels otherwise)",
    )
    p.add_argument(
        "--ap",
        type=number(0.0, 1000.0),
        default=None,
        metavar="MM",
        help="axial depth of cut (mm; required for a CSV; a run's own channels otherwise)",
    )
    p.add_argument(
        "--rpm",
        type=number(0.0, 1e6),
        default=None,
        metavar="RPM",
        help="spindle speed (1/min; needed for a CSV without angle_rad; a run's from its path)",
    )
    feeds = p.add_mutually_exclusive_group()
    feeds.add_argument(
        "--fz",
        type=_numbers,
        default=None,
        metavar="MM[,MM...]",
        help="feed per tooth of each file without a feed_per_tooth_mm column (mm, in order)",
    )
    feeds.add_argument(
        "--feed",
        type=_numbers,
        default=None,
        metavar="MM_S[,MM_S...]",
        help="feed rate of each file without a feed_per_tooth_mm column (mm/s; with --rpm)",
    )
    p.add_argument(
        "--skip-revs",
        type=number(0, 1000, integer=True, open_lo=False),
        default=1,
        metavar="N",
        help="revolutions left out at the start of each cut (default 1)",
    )
    p.add_argument("--revs-per-mean", type=number(1, 1000, integer=True, open_lo=False), default=1,
                   metavar="N", help="revolutions per average force (default 1; choose N revolutions that "
                   "are a whole number of samples when one is not)")  # fmt: skip
    p.add_argument("--whole-cut", action="store_true", help="one average force per cut instead")
    p.add_argument("--out", metavar="cutting.toml", help="output file for the [machine.cutting] table (TOML)")
    p.add_argument("--png", metavar="fit.png", help="draw measured and fitted average forces to this PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object (null: no interval)")
    p.set_defaults(func=cmd_calibrate)
