"""Scripted test sessions: a scenario, a controller, timed steps and expectations over time windows.

The file format is TOML and documented in docs/sessions.md. A session runs headless (the scenario with
the steps merged into its schedule, then :func:`controller.simulate`) or against a live server
(:mod:`app.client`); both produce the same :class:`Samples` and the same expectations are evaluated on
them, so a session gives the same verdict either way.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from controller import MODES, Scenario, ScenarioError, builtin_names, scenario_from_dict, simulate
from controller.channels import CHANNELS, FIELDS
from controller.metrics import reachable_band

if TYPE_CHECKING:
    from app.client import MillforceClient
    from controller import SimulationResult


class SessionError(ValueError):
    """A session file that cannot be used; the message names the key."""


# ------------------------------------------------------------------------------------------------
# expectations
# ------------------------------------------------------------------------------------------------
@dataclass
class Samples:
    """What expectations are evaluated on; arrays per sample (t_s in s, forces in N), and events.

    ``reach_t_s``/``reach_min_n``/``reach_max_n``/``reach_ref_n`` are the force range reachable over the
    travel, at the instants it is known (every 25th sample headless, every sample live).
    """

    t_s: np.ndarray
    force_n: np.ndarray
    reference_n: np.ndarray
    saturated: np.ndarray
    reach_t_s: np.ndarray
    reach_min_n: np.ndarray
    reach_max_n: np.ndarray
    reach_ref_n: np.ndarray
    events: list[tuple[float, str, str]] = field(default_factory=list)
    alarms: list[tuple[float, str, str]] = field(default_factory=list)  # (t_s, kind, message)
    data: Mapping[str, np.ndarray] = field(default_factory=dict)  # every channel (controller.CHANNELS)


ALARM_EVENT_KINDS = ("alarm", "fault")  # what `no_alarms` counts (an injected fault raises an alarm live)


@dataclass(frozen=True)
class Expectation:
    """One ``[[expect]]`` table. Window [from_s, to_s] in machine time (s); ``to_s`` None = the end."""

    kind: str
    from_s: float = 0.0
    to_s: float | None = None
    params: tuple[tuple[str, Any], ...] = ()
    controllers: tuple[str, ...] | None = None  # None: applies to every controller of the session
    name: str | None = None

    def param(self, key: str) -> Any:
        return dict(self.params)[key]

    def window(self) -> str:
        to = "end" if self.to_s is None else f"{self.to_s:g}"
        return f"[{self.from_s:g}, {to}] s"

    def label(self) -> str:
        if self.name:
            return self.name
        ps = ", ".join(f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in self.params)
        return f"{self.kind}({ps}) {self.window()}" if ps else f"{self.kind} {self.window()}"


@dataclass(frozen=True)
class Outcome:
    """One expectation evaluated on one controller's run: ``measured`` is the value it was judged on."""

    expectation: Expectation
    controller: str
    passed: bool
    measured: Any
    message: str

    def line(self) -> str:
        verdict = "PASS" if self.passed else "FAIL"
        return f"{verdict} [{self.controller}] {self.expectation.label()}: {self.message}"


def _window(s: Samples, e: Expectation) -> np.ndarray:
    hi = math.inf if e.to_s is None else e.to_s
    return (s.t_s >= e.from_s - 1e-9) & (s.t_s <= hi + 1e-9)


def _reach_window(s: Samples, e: Expectation) -> np.ndarray:
    hi = math.inf if e.to_s is None else e.to_s
    return (s.reach_t_s >= e.from_s - 1e-9) & (s.reach_t_s <= hi + 1e-9)


def _finite(x: np.ndarray) -> np.ndarray:
    return x[np.isfinite(x)]


def _x_rms_error_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    err = _finite(s.force_n[w] - s.reference_n[w])
    rms = float(np.sqrt(np.mean(err * err))) if len(err) else math.nan
    lim = float(e.param("value_n"))
    return rms < lim, rms, f"RMS error {rms:.4g} N, expected < {lim:g} N"


def _x_max_abs_error_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    err = _finite(s.force_n[w] - s.reference_n[w])
    m = float(np.max(np.abs(err))) if len(err) else math.nan
    lim = float(e.param("value_n"))
    return m < lim, m, f"max |error| {m:.4g} N, expected < {lim:g} N"


def _x_mean_force_between(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    f = _finite(s.force_n[w])
    m = float(np.mean(f)) if len(f) else math.nan
    lo, hi = float(e.param("min_n")), float(e.param("max_n"))
    return lo <= m <= hi, m, f"mean force {m:.4g} N, expected in [{lo:g}, {hi:g}] N"


def _x_max_force_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    f = _finite(s.force_n[w])
    m = float(np.max(f)) if len(f) else math.nan
    lim = float(e.param("value_n"))
    return m < lim, m, f"max force {m:.4g} N, expected < {lim:g} N (never reached)"


def _x_never_saturated(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    sat = s.saturated[w]
    n = int(np.sum(sat))
    first = f", first at t = {float(s.t_s[w][np.argmax(sat)]):.4f} s" if n else ""
    return n == 0, n, f"{n} saturated samples of {len(sat)}{first}, expected none"


def _sat_fraction(s: Samples, w: np.ndarray) -> float:
    return float(np.mean(s.saturated[w]))


def _x_saturated_fraction_above(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    fr, lim = _sat_fraction(s, w), float(e.param("value"))
    return fr > lim, fr, f"saturated {fr:.1%} of the time, expected more than {lim:.1%}"


def _x_saturated_fraction_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    fr, lim = _sat_fraction(s, w), float(e.param("value"))
    return fr < lim, fr, f"saturated {fr:.1%} of the time, expected less than {lim:.1%}"


def _x_reachable_is(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    rw = _reach_window(s, e)
    ref, lo, hi = s.reach_ref_n[rw], s.reach_min_n[rw], s.reach_max_n[rw]
    ok = (ref >= lo) & (ref <= hi)
    reachable = bool(np.all(ok))
    want = bool(e.param("value"))
    worst = f", reachable max {float(np.min(hi)):.4g} N" if len(hi) else ""
    return (reachable == want, reachable,
            f"reference reachable throughout: {str(reachable).lower()} ({float(np.mean(ok)):.0%} of the "
            f"window{worst}), expected {str(want).lower()}")  # fmt: skip


def _x_no_alarms(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    hi = math.inf if e.to_s is None else e.to_s
    hits = sorted({(round(t, 6), k, d) for t, k, d in [*s.alarms, *s.events]
                   if k in ALARM_EVENT_KINDS and e.from_s - 1e-9 <= t <= hi + 1e-9})  # fmt: skip
    first = f", first {hits[0][1]} '{hits[0][2]}' at t = {hits[0][0]:.4f} s" if hits else ""
    return not hits, len(hits), f"{len(hits)} alarms{first}, expected none"


Check = Callable[[Samples, Expectation, np.ndarray], tuple[bool, Any, str]]
# kind -> (check, required parameters with their types)
EXPECTATIONS: dict[str, tuple[Check, dict[str, type]]] = {
    "rms_error_below": (_x_rms_error_below, {"value_n": float}),
    "max_abs_error_below": (_x_max_abs_error_below, {"value_n": float}),
    "mean_force_between": (_x_mean_force_between, {"min_n": float, "max_n": float}),
    "max_force_below": (_x_max_force_below, {"value_n": float}),
    "never_saturated": (_x_never_saturated, {}),
    "saturated_fraction_above": (_x_saturated_fraction_above, {"value": float}),
    "saturated_fraction_below": (_x_saturated_fraction_below, {"value": float}),
    "reachable_is": (_x_reachable_is, {"value": bool}),
    "no_alarms": (_x_no_alarms, {}),
}


def evaluate(samples: Samples, expectations: Sequence[Expectation], controller: str) -> list[Outcome]:
    """Judge each expectation that applies to ``controller`` on ``samples``."""
    out = []
    for e in expectations:
        if e.controllers is not None and controller not in e.controllers:
            continue
        check, _ = EXPECTATIONS[e.kind]
        w = _window(samples, e)
        if not np.any(w):
            out.append(Outcome(e, controller, False, None, f"no samples in the window {e.window()}"))
            continue
        ok, measured, msg = check(samples, e, w)
        out.append(Outcome(e, controller, bool(ok), measured, msg))
    return out


# ------------------------------------------------------------------------------------------------
# the session file
# ------------------------------------------------------------------------------------------------
STEP_KEYS_NOTE = "any tunable (reference_n, wn_rad_s, xi, lam, ...), mode, spindle_rpm, feed_mm_s, fault"
SESSION_KEYS = {"name", "description", "scenario", "controller", "controllers", "seed", "duration_s",
                "tuning", "step", "expect"}  # fmt: skip


@dataclass(frozen=True)
class Session:
    """A parsed session. ``scenario_dict`` is the scenario as a TOML-equivalent mapping *without* the
    session's steps; ``steps`` are schedule entries (``at_s`` + changes)."""

    name: str
    description: str
    scenario_name: str
    scenario_source: str  # "builtin" | "file" | "inline"
    scenario_dict: dict[str, Any]
    controllers: tuple[str, ...]
    seed: int
    duration_s: float | None
    tuning: dict[str, Any]
    steps: tuple[dict[str, Any], ...]
    expectations: tuple[Expectation, ...]
    path: Path | None = None

    def scenario_with_steps(self) -> dict[str, Any]:
        """The scenario mapping with the session's tuning and steps merged in (what a live server gets)."""
        d = dict(self.scenario_dict)
        d["name"] = self.scenario_name
        d["tuning"] = {**dict(d.get("tuning", {})), **self.tuning}
        d["schedule"] = [*d.get("schedule", []), *self.steps]
        return d

    def scenario(self) -> Scenario:
        """The core scenario: session tuning applied, steps merged into its schedule."""
        base = scenario_from_dict(self.scenario_dict, name=self.scenario_name)
        base = base.with_tuning(**self.tuning) if self.tuning else base
        # validate the steps with the core's own schedule rules (same messages as scenario files)
        try:
            extra = scenario_from_dict({"name": "steps", "schedule": list(self.steps)}).schedule
        except ScenarioError as exc:
            raise SessionError(str(exc).replace("schedule[", "step[")) from None
        merged = tuple(sorted((*base.schedule, *extra), key=lambda ev: ev.at_s))
        return dataclasses.replace(base, schedule=merged)


def _builtin_dict(name: str) -> dict[str, Any]:
    text = (resources.files("controller") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _num(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SessionError(f"{where} must be a number, got {v!r}")
    return float(v)


def _expectation(i: int, d: Any) -> Expectation:
    where = f"expect[{i}]"
    if not isinstance(d, Mapping):
        raise SessionError(f"{where} must be a table")
    kind = d.get("kind")
    if kind not in EXPECTATIONS:
        raise SessionError(f"{where}.kind must be one of {', '.join(EXPECTATIONS)}, got {kind!r}")
    _, required = EXPECTATIONS[kind]
    known = {"kind", "from_s", "to_s", "controller", "controllers", "name", *required}
    unknown = set(d) - known
    if unknown:
        raise SessionError(
            f"{where}: unknown key '{sorted(unknown)[0]}' for {kind}; known: {', '.join(sorted(known))}"
        )
    params = []
    for k, typ in required.items():
        if k not in d:
            raise SessionError(f"{where}: {kind} needs {k}")
        if typ is bool:
            if not isinstance(d[k], bool):
                raise SessionError(f"{where}.{k} must be true or false, got {d[k]!r}")
            params.append((k, d[k]))
        else:
            params.append((k, _num(d[k], f"{where}.{k}")))
    from_s = _num(d.get("from_s", 0.0), f"{where}.from_s")
    to_s = None if d.get("to_s") is None else _num(d["to_s"], f"{where}.to_s")
    if from_s < 0 or (to_s is not None and to_s < from_s):
        raise SessionError(f"{where}: need 0 ≤ from_s ≤ to_s, got from_s = {from_s:g}, to_s = {to_s}")
    ctrls = _controllers(d, where, required_key=False)
    return Expectation(kind, from_s, to_s, tuple(params), ctrls, d.get("name"))


def _controllers(d: Mapping[str, Any], where: str, *, required_key: bool) -> tuple[str, ...] | None:
    if "controller" in d and "controllers" in d:
        raise SessionError(f"{where}: give controller or controllers, not both")
    if "controller" in d:
        vals: Any = [d["controller"]]
    elif "controllers" in d:
        vals = d["controllers"]
        if not isinstance(vals, list) or not vals:
            raise SessionError(f"{where}.controllers must be a non-empty list of {', '.join(MODES)}")
    else:
        return ("robust",) if required_key else None
    for v in vals:
        if v not in MODES:
            raise SessionError(f"{where}: controller must be one of {', '.join(MODES)}, got {v!r}")
    return tuple(vals)


def parse_session(d: Mapping[str, Any], *, name: str = "session", base_dir: Path | None = None) -> Session:
    """Validate a session mapping (the parsed TOML); paths are relative to ``base_dir``."""
    unknown = set(d) - SESSION_KEYS
    if unknown:
        raise SessionError(f"unknown key '{sorted(unknown)[0]}'; known: {', '.join(sorted(SESSION_KEYS))}")
    sc = d.get("scenario")
    if isinstance(sc, str):
        if sc in builtin_names():
            sdict, sname, source = _builtin_dict(sc), sc, "builtin"
        else:
            p = Path(sc) if Path(sc).is_absolute() or base_dir is None else base_dir / sc
            if not p.is_file():
                raise SessionError(f"scenario: no built-in scenario or file named '{sc}'; "
                                   f"built-ins: {', '.join(builtin_names())}")  # fmt: skip
            try:
                sdict = tomllib.loads(p.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError as exc:
                raise SessionError(f"scenario {p}: not valid TOML ({exc})") from None
            sname, source = str(sdict.get("name", p.stem)), "file"
    elif isinstance(sc, Mapping):
        sdict, source = dict(sc), "inline"
        sname = str(sdict.get("name", f"{name}-scenario"))
    else:
        raise SessionError("scenario must be a built-in name, a path to a scenario file, or an inline table")
    try:
        scenario_from_dict(sdict, name=sname)
    except ScenarioError as exc:
        raise SessionError(f"scenario: {exc}") from None
    ctrls = _controllers(d, "session", required_key=True)
    assert ctrls is not None
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SessionError(f"seed must be a whole number ≥ 0, got {seed!r}")
    dur = d.get("duration_s")
    if dur is not None and not (0 < _num(dur, "duration_s") <= 3600):
        raise SessionError(f"duration_s must lie in (0, 3600] s, got {dur!r}")
    tuning = d.get("tuning", {})
    if not isinstance(tuning, Mapping):
        raise SessionError("[tuning] must be a table")
    steps = d.get("step", [])
    if not isinstance(steps, list) or not all(isinstance(s, Mapping) for s in steps):
        raise SessionError(f"[[step]] must be an array of tables (at_s plus {STEP_KEYS_NOTE})")
    exps = d.get("expect", [])
    if not isinstance(exps, list) or not exps:
        raise SessionError("a session needs at least one [[expect]] table")
    sess = Session(
        name=str(d.get("name", name)), description=str(d.get("description", "")), scenario_name=sname,
        scenario_source=source, scenario_dict=sdict, controllers=ctrls, seed=int(seed),
        duration_s=None if dur is None else float(dur), tuning=dict(tuning),
        steps=tuple(dict(s) for s in steps),
        expectations=tuple(_expectation(i, e) for i, e in enumerate(exps)), path=None,
    )  # fmt: skip
    try:
        sess.scenario()  # validates the tuning and the steps against the core's rules
    except ScenarioError as exc:
        raise SessionError(f"[tuning] {exc}" if "tuning" in str(exc) else str(exc)) from None
    except ValueError as exc:
        raise SessionError(f"[tuning] {exc}") from None
    for e in sess.expectations:
        if e.controllers is not None and not set(e.controllers) <= set(ctrls):
            extra = sorted(set(e.controllers) - set(ctrls))[0]
            raise SessionError(
                f"expectation '{e.label()}' names controller '{extra}' the session does not run"
            )
    return sess


def load_session(path: str | Path) -> Session:
    """Read a session TOML file (see docs/sessions.md)."""
    p = Path(path)
    if not p.is_file():
        raise SessionError(f"no session file '{p}'")
    try:
        d = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SessionError(f"{p}: not valid TOML ({exc})") from None
    return dataclasses.replace(parse_session(d, name=p.stem, base_dir=p.parent), path=p)


def shipped_sessions_dir() -> Path | None:
    """The example sessions, installed with the package (``app/sessions/examples/``)."""
    p = Path(__file__).resolve().parent / "examples"
    return p if p.is_dir() else None


def resolve_session_path(arg: str) -> Path:
    """A session file by path, or a shipped example by name (``paper-fig7``)."""
    p = Path(arg)
    if p.is_file():
        return p
    shipped = shipped_sessions_dir()
    if shipped is not None:
        for cand in (shipped / arg, shipped / f"{arg}.toml"):
            if cand.is_file():
                return cand
    raise SessionError(f"no session file '{arg}'")


# ------------------------------------------------------------------------------------------------
# running
# ------------------------------------------------------------------------------------------------
@dataclass
class ControllerRun:
    """One controller's part of a session: its outcomes, the recorded run id and the samples."""

    controller: str
    outcomes: list[Outcome]
    samples: Samples
    run_id: str | None = None
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.outcomes)


@dataclass
class SessionReport:
    session: Session
    runs: list[ControllerRun]
    where: str  # "headless" or the live URL

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.runs)

    @property
    def outcomes(self) -> list[Outcome]:
        return [o for r in self.runs for o in r.outcomes]

    def failures(self) -> list[Outcome]:
        return [o for o in self.outcomes if not o.passed]

    def junit(self) -> ET.ElementTree:
        """JUnit XML: one testsuite per controller, one testcase per expectation."""
        root = ET.Element("testsuites", name=self.session.name, tests=str(len(self.outcomes)),
                          failures=str(len(self.failures())))  # fmt: skip
        for r in self.runs:
            suite = ET.SubElement(root, "testsuite", name=f"{self.session.name}[{r.controller}]",
                                  tests=str(len(r.outcomes)),
                                  failures=str(sum(not o.passed for o in r.outcomes)),
                                  errors="0", time=f"{r.wall_s:.3f}")  # fmt: skip
            props = ET.SubElement(suite, "properties")
            for k, v in (("scenario", self.session.scenario_name), ("controller", r.controller),
                         ("seed", self.session.seed), ("where", self.where),
                         ("run_id", r.run_id or "")):  # fmt: skip
                ET.SubElement(props, "property", name=k, value=str(v))
            for o in r.outcomes:
                case = ET.SubElement(suite, "testcase", classname=f"{self.session.name}.{r.controller}",
                                     name=o.expectation.label())  # fmt: skip
                if not o.passed:
                    ET.SubElement(case, "failure", message=o.message, type=o.expectation.kind).text = o.line()
                ET.SubElement(case, "system-out").text = o.line()
        ET.indent(root)
        return ET.ElementTree(root)

    def write_junit(self, path: str | Path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.junit().write(path, encoding="utf-8", xml_declaration=True)


def samples_from_result(result: SimulationResult) -> Samples:
    """Samples of a headless run; the reachable band from the force model every 25th sample."""
    d = result.data
    idx, lo, hi = reachable_band(result)
    return Samples(
        t_s=d["t_s"], force_n=d["force_n"], reference_n=d["reference_n"],
        saturated=d["saturated"].astype(bool),
        reach_t_s=d["t_s"][idx], reach_min_n=lo, reach_max_n=hi, reach_ref_n=d["reference_n"][idx],
        events=list(result.events), data=d,
    )  # fmt: skip


def samples_from_columns(cols: Mapping[str, Sequence[Any]], events: list[tuple[float, str, str]],
                         alarms: list[tuple[float, str, str]] | None = None) -> Samples:  # fmt: skip
    """Samples from columnar telemetry (the live server's fields, including reach_min_n/reach_max_n)."""
    t = np.asarray(cols["t_s"], dtype=float)

    def col(k: str) -> np.ndarray:
        return np.array([math.nan if v is None else v for v in cols[k]], dtype=float)

    ref = col("reference_n")
    data = {c.name: c.cast(col(c.name)) for c in CHANNELS if c.name in cols}
    return Samples(t_s=t, force_n=col("force_n"), reference_n=ref,
                   saturated=np.asarray(cols["saturated"], dtype=bool), reach_t_s=t,
                   reach_min_n=col("reach_min_n"), reach_max_n=col("reach_max_n"), reach_ref_n=ref,
                   events=events, alarms=alarms or [], data=data)  # fmt: skip


def run_headless(session: Session, controller: str, *, seed: int | None = None) -> SimulationResult:
    """Simulate one controller's part of the session (session tuning in the scenario, steps in its
    schedule)."""
    return simulate(session.scenario(), controller=controller, seed=session.seed if seed is None else seed,
                    duration_s=session.duration_s)  # fmt: skip


def run_session(session: Session, *, seed: int | None = None, live: str | MillforceClient | None = None,
                runs_root: str | Path | None = None, record: bool = True) -> SessionReport:  # fmt: skip
    """Run every controller of ``session`` headless (default) or on the live server at ``live``;
    record each run (kind ``session``) unless ``record`` is false."""
    import time

    from app.runs.recorder import record_result

    runs: list[ControllerRun] = []
    if live is not None:
        from app.client import MillforceClient

        client = MillforceClient(live) if isinstance(live, str) else live
        for c in session.controllers:
            t0 = time.perf_counter()
            samples, run_id = run_live(client, session, c, seed=seed, record=record)
            runs.append(ControllerRun(c, evaluate(samples, session.expectations, c), samples, run_id,
                                      time.perf_counter() - t0))  # fmt: skip
        return SessionReport(session, runs, client.base_url)
    for c in session.controllers:
        t0 = time.perf_counter()
        result = run_headless(session, c, seed=seed)
        samples = samples_from_result(result)
        outcomes = evaluate(samples, session.expectations, c)
        wall = time.perf_counter() - t0
        run_id = None
        if record:
            run_id = record_result(
                result, runs_root, kind="session", scenario_dict=session.scenario_with_steps(),
                verdict="pass" if all(o.passed for o in outcomes) else "fail",
                label=session.name, session=session.name,
                session_file=str(session.path) if session.path else None,
                scenario_source=session.scenario_source,
                outcomes=[{"expectation": o.expectation.label(), "passed": o.passed, "measured": o.measured,
                           "message": o.message} for o in outcomes],
            )  # fmt: skip
        runs.append(ControllerRun(c, outcomes, samples, run_id, wall))
    return SessionReport(session, runs, "headless")


LIVE_FIELDS = (*FIELDS, "reach_min_n", "reach_max_n")  # every channel, and the reachable band
TELEMETRY_CHUNK = 50_000  # samples per POST /api/run step (the server's limit)


def live_scenario(session: Session, controller: str) -> dict[str, Any]:
    """The inline scenario a live server gets: the session's steps in its schedule (applied by the
    server's simulator at the same sample as headless), the *full* tuning (a server keeps a user's
    tunables the scenario does not set) and mode, and the run's duration."""
    sc = session.scenario()
    d = session.scenario_with_steps()
    d["tuning"] = sc.tuning.as_dict()
    d["mode"] = controller
    d.pop("endless", None)
    d["duration_s"] = session.duration_s or sc.duration_s or sc.default_duration_s
    return d


def run_live(client: MillforceClient, session: Session, controller: str, *, seed: int | None = None,
             record: bool = True) -> tuple[Samples, str | None]:  # fmt: skip
    """One controller's part of the session on a live server: pause, install the scenario (steps in its
    schedule, seed), step exactly the run's samples, read every sample back from ``/api/telemetry``.
    With ``record``, the server records the run (``POST /api/recording``) into its runs directory."""
    from app.client import ApiError

    d = live_scenario(session, controller)
    ts = scenario_from_dict(d).machine.ts_s
    n = round(float(d["duration_s"]) / ts)
    client.pause()
    page = client.events_page()
    ev0 = int(page["newest_id"]) if "newest_id" in page else max([0, *(e["id"] for e in page["events"])])
    while "newest_id" not in page and page["events"]:  # a server without newest_id: page to the end
        page = client.events_page(since=ev0)
        ev0 = max([ev0, *(e["id"] for e in page["events"])])
    st = client.set_scenario(scenario=d, seed=session.seed if seed is None else seed)
    seq0 = int(st["seq"])
    run_id = None
    if record:
        try:
            run_id = client.recording("start", label=session.name).get("run_id")
        except ApiError as exc:
            if exc.status_code != 409:  # 409: someone records already; that recording has our samples
                raise
    try:
        left = n
        while left > 0:
            k = min(left, TELEMETRY_CHUNK)
            client.step(k)
            left -= k
    finally:
        if run_id is not None:
            client.recording("stop")
    cols: dict[str, list[Any]] = {f: [] for f in LIVE_FIELDS}
    since = seq0
    while since < seq0 + n:
        tel = client.telemetry(since=since, fields=list(LIVE_FIELDS))
        got = tel.get("seq", [])
        if not got:
            break
        for f in LIVE_FIELDS:
            cols[f].extend(tel[f])
        since = int(got[-1])
    if len(cols["t_s"]) != n:
        raise SessionError(f"live server returned {len(cols['t_s'])} samples for a run of {n}")
    events: list[tuple[float, str, str]] = []
    while True:  # the server pages its event log
        page = client.events(since=ev0)
        if not page:
            break
        events += [(float(e["t_s"]), str(e["kind"]), str(e.get("detail", ""))) for e in page]
        ev0 = int(page[-1]["id"])
    return samples_from_columns(cols, events), run_id
