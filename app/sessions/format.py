"""The session file (TOML, docs/sessions.md): parsing and checking it into a :class:`Session`, finding
the shipped examples."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from app.sessions.expectations import EXPECTATIONS, Expectation
from app.sessions.inputs import InputError, feeds_vary, inline_inputs, read_inputs, with_inputs
from controller import Scenario, ScenarioError, TuningError, builtin_names, scenario_from_dict
from controller.plant.scan import Scan
from controller.process.gcode import GcodeProgram
from controller.run.registry import check_controller, controller_names
from controller.run.scenario import pass_time_s


class SessionError(ValueError):
    """A session file that cannot be used; the message names the key."""


STEP_KEYS_NOTE = "any tunable (reference_n, wn_rad_s, xi, lam, ...), mode, spindle_rpm, feed_mm_s, fault"
SESSION_KEYS = {"name", "description", "scenario", "controller", "controllers", "seed", "duration_s",
                "tuning", "step", "expect", "program", "scan"}  # fmt: skip


@dataclass(frozen=True)
class Session:
    """A parsed session. ``scenario_dict`` is the scenario as a TOML-equivalent mapping *without* the
    session's steps; ``steps`` are schedule entries (``at_s`` + changes); ``program`` and ``scan`` what
    its ``program`` and ``scan`` keys read (:mod:`app.sessions.inputs`), the files as given in
    ``program_file`` and ``scan_file``."""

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
    program: GcodeProgram | None = None
    scan: Scan | None = None
    program_file: str | None = None
    scan_file: str | None = None

    def base_scenario(self) -> Scenario:
        """The scenario cutting the session's program over its scan, before its tuning and steps."""
        base = scenario_from_dict(self.scenario_dict, name=self.scenario_name)
        return with_inputs(base, self.program, self.scan)

    def scenario_with_steps(self) -> dict[str, Any]:
        """The scenario mapping with the session's program and scan written in (as an inline table holds
        them), its tuning and steps merged in (what a live server gets)."""
        d = dict(self.scenario_dict)
        if self.program is not None or self.scan is not None:
            base = scenario_from_dict(self.scenario_dict, name=self.scenario_name)
            d = inline_inputs(d, base, self.base_scenario(), program=self.program is not None,
                              scan=self.scan is not None)  # fmt: skip
        d["name"] = self.scenario_name
        d["tuning"] = {**dict(d.get("tuning", {})), **self.tuning}
        d["schedule"] = [*d.get("schedule", []), *self.steps]
        return d

    def scenario(self) -> Scenario:
        """The core scenario: the program and scan, session tuning applied, steps merged into its
        schedule."""
        base = self.base_scenario()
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
            names = ", ".join(controller_names())
            raise SessionError(f"{where}.controllers must be a non-empty list of {names}")
    else:
        return ("robust",) if required_key else None
    for v in vals:
        try:
            check_controller(v)
        except TuningError as exc:
            raise SessionError(f"{where}: controller must be {exc.allowed}, got {v!r}") from None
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
    try:
        program, scan = read_inputs(d, base_dir)
    except InputError as exc:
        raise SessionError(str(exc)) from None
    if program is not None and feeds_vary(program):
        end_s = pass_time_s(program)
        for i, s in enumerate(steps):
            if "feed_mm_s" in s:
                raise SessionError(f"step[{i}]: the program {d['program']} sets the feed block by block; a "
                                   "step may not set feed_mm_s")  # fmt: skip
            at = s.get("at_s")
            if "repeat" in s and isinstance(at, int | float) and at < end_s:
                raise SessionError(f"step[{i}]: a repeat at {at:g} s, before the pass over the program "
                                   f"{d['program']} at its feeds ends at {end_s:.3f} s")  # fmt: skip
    sess = Session(
        name=str(d.get("name", name)), description=str(d.get("description", "")), scenario_name=sname,
        scenario_source=source, scenario_dict=sdict, controllers=ctrls, seed=int(seed),
        duration_s=None if dur is None else float(dur), tuning=dict(tuning),
        steps=tuple(dict(s) for s in steps),
        expectations=tuple(_expectation(i, e) for i, e in enumerate(exps)), path=None,
        program=program, scan=scan, program_file=d.get("program"), scan_file=d.get("scan"),
    )  # fmt: skip
    try:
        sess.base_scenario()  # the program on this scenario: its refusal names the key
    except InputError as exc:
        raise SessionError(str(exc)) from None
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
