"""The benchmark suite: a fixed, versioned set of runs that scores any force controller the same way.

A suite is data: the built-in scenarios it names and its families, each a rule that turns a seed into
scenario tables (controller.run.scenario.scenario_from_dict). Seed ``s`` of suite ``v1`` gives every
controller the same runs: the family parameters come from ``numpy.random.default_rng(
numpy.random.SeedSequence([SUITE_KEY, 1, s, i]))`` (1 the suite's number, ``i`` the family's position in
:data:`V1`'s families, in the order listed), each family drawing its parameters in the order its
function does; every run's dynamometer noise is seeded with ``s`` itself (the simulator's seed), so the
controllers compared meet the same noise. Drawn values are rounded to 4 decimals, so a case reads the
same in a scorecard as it runs.

**The versioning rule**: a published suite never changes. Changing what a family draws, its ranges, its
durations, the list of built-ins, or a built-in scenario file it names changes the runs: that is a new
suite (``v2``) beside the old one, never an edit of ``v1``. :func:`fingerprint` hashes a suite's cases
(the built-in files' text included), the scorecard carries it, and a test pins v1's.

Families of v1 (the runs of one seed; docs/benchmark.md says why each is there):

- ``builtin``: every built-in scenario of :data:`V1_BUILTINS` with its own duration (``demo``: its 6 s);
  its steps: the scenario's ``step_x_mm`` and its set-point changes.
- ``gain``: the process gain ×0.25, ×0.5, ×1, ×2, ×4 (all four cutting coefficients scaled), F_ref the
  gain × U(8.5, 9.5) N (the slide near +65 µm at every gain), a +10 % set-point step at U(0.55, 0.65) s
  seen for 0.6 s, and its twin without the step: the step response is the difference of the two runs
  (common random numbers: the same seed, so the same noise), as a fraction of the step.
- ``noise``: dynamometer noise σ log-uniform in [0.1, 2] N per channel, F_ref U(9.5, 11.5) N, no step.
- ``setpoint``: F_ref U(9, 11) N, then three steps at 0.45, 0.80 and 1.15 s (each ± U(0.05) s) to
  levels U(8, 12.5) N, each at least 1 N from the one before.
- ``zone``: a material zone from x U(82.5, 84.5) mm, U(1.5, 3) mm long, harder or softer with equal
  odds: cutting coefficients × 1 + U(0.1, 0.35) or × 1 − U(0.05, 0.15); F_ref U(9.5, 10.5) N.
- ``geometry``: a width-of-cut error ramp (from x U(82.5, 84) mm over U(1, 3) mm to ± U(10, 40) µm,
  held U(1, 2) mm, back over U(1, 3) mm) and a depth ramp (from x U(82.5, 86) mm over U(1, 3) mm to
  2 ± U(0.05, 0.2) mm), F_ref 10.5 N; its steps: where each ramp begins.
- ``spindle``: the spindle from 6000 rpm to U(4500, 5400) or U(6600, 9000) rpm (equal odds) at
  U(0.45, 0.65) s, the feed velocity kept; F_ref 10.5 N.
- ``sensor``: the dynamometer's faults, one run each, injected at U(0.5, 0.8) s: a dropout (NaN) for
  U(10, 40) ms, a stale (frozen) signal for U(20, 60) ms, a 25 N spike in one sample; F_ref 10.5 N. The
  measured force is not the force from the fault's onset to 20 ms after its end (the revolution mean
  still holds its samples): those samples are left out of the RMS figures; the after-step window from
  the onset judges the recovery.

The families cut the default machine and operating point (a_e0 0.2 mm, a_p 2 mm, 6000 rpm, 10 mm/s
from x = 80 mm, hybrid coordination) with the default tuning but F_ref; a controller's own tunables are
its defaults.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scenario import Scenario, load_scenario, scenario_from_dict

SUITE_KEY = 0x6D696C6C  # "mill": the first word of every suite's seed sequence
STEP_WINDOW_S = 0.3  # the after-step window: the force error judged as a step's response
SENSOR_AFTER_S = 0.02  # a revolution and more after a sensor fault ends: its samples still in the mean
GAINS = (0.25, 0.5, 1.0, 2.0, 4.0)
GAIN_STEP = 0.1  # the gain family's set-point step, a fraction of F_ref
GAIN_SEEN_S = 0.6  # how long the gain family sees the response after its step

V1_BUILTINS = ("demo", "hybrid-fig8", "material-zone", "paper-fig7", "paper-fig8", "recontour",
               "spindle-change", "unknown-geometry", "worn-tool")  # fmt: skip


class SuiteError(ValueError):
    """An unknown suite."""


@dataclass(frozen=True)
class Case:
    """One run of a suite for one seed. ``table``: the scenario table (None for a built-in, named by
    ``builtin``); ``steps_t_s``: times of set-point steps (s); ``steps_x_mm``: path positions of workpiece
    steps and disturbance onsets (mm); the after-step window starts at each. Gain family: ``twin`` is the
    table without the set-point step, ``step_t_s`` the step's time, ``gain`` the process-gain factor.
    ``blind_t_s``: intervals [from, to) in which the measured force is not the force (a sensor fault, and
    :data:`SENSOR_AFTER_S` after it while the revolution mean still holds its samples): left out of the
    RMS figures."""

    family: str
    name: str
    table: Mapping[str, Any] | None = None
    builtin: str | None = None
    steps_t_s: tuple[float, ...] = ()
    steps_x_mm: tuple[float, ...] = ()
    twin: Mapping[str, Any] | None = None
    step_t_s: float | None = None
    gain: float | None = None
    blind_t_s: tuple[tuple[float, float], ...] = ()

    def scenario(self) -> Scenario:
        if self.builtin is not None:
            return load_scenario(self.builtin)
        assert self.table is not None
        return scenario_from_dict(self.table)

    def twin_scenario(self) -> Scenario | None:
        return None if self.twin is None else scenario_from_dict(self.twin)

    def definition(self) -> dict[str, Any]:
        """What the case is, as JSON-able data (the built-in's file text for a built-in)."""
        out: dict[str, Any] = {"family": self.family, "name": self.name}
        if self.builtin is not None:
            out["builtin"] = self.builtin
            out["text"] = _builtin_text(self.builtin)
        else:
            out["table"] = self.table
        out.update(steps_t_s=list(self.steps_t_s), steps_x_mm=list(self.steps_x_mm), twin=self.twin,
                   step_t_s=self.step_t_s, gain=self.gain,
                   blind_t_s=[list(w) for w in self.blind_t_s])  # fmt: skip
        return out


Rng = np.random.Generator


@dataclass(frozen=True)
class Family:
    """A rule from the family's generator to its cases of one seed."""

    name: str
    description: str
    build: Callable[[Rng], list[Case]]


@dataclass(frozen=True)
class Suite:
    name: str
    number: int  # the second word of the seed sequence
    families: tuple[Family, ...]
    builtins: tuple[str, ...] = field(default=())

    def cases(self, seed: int) -> list[Case]:
        """The runs of ``seed`` in the suite's order (family by family)."""
        out: list[Case] = []
        for i, fam in enumerate(self.families):
            rng = np.random.default_rng(np.random.SeedSequence([SUITE_KEY, self.number, seed, i]))
            out.extend(fam.build(rng))
        return out


def _u(rng: Rng, lo: float, hi: float) -> float:
    return round(float(rng.uniform(lo, hi)), 4)


def _base(name: str, duration_s: float, reference_n: float, **extra: Any) -> dict[str, Any]:
    """The families' cut: default machine and operating point from x = 80 mm, F_ref ``reference_n``."""
    table: dict[str, Any] = {
        "name": name, "duration_s": duration_s,
        "operating": {"spindle_rpm": 6000.0, "feed_mm_s": 10.0, "ae0_mm": 0.2, "x_start_mm": 80.0},
        "workpiece": {"ap_mm": 2.0}, "tuning": {"reference_n": reference_n}, "metrics": {"transient_s": 0.3},
    }  # fmt: skip
    table.update(extra)
    return table


def _builtins(names: tuple[str, ...]) -> Callable[[Rng], list[Case]]:
    def build(rng: Rng) -> list[Case]:
        out = []
        for name in names:
            sc = load_scenario(name)
            refs = tuple(ev.at_s for ev in sc.schedule if any(k == "reference_n" for k, _ in ev.changes))
            xs = () if sc.metrics.step_x_mm is None else (sc.metrics.step_x_mm,)
            out.append(Case("builtin", name, builtin=name, steps_t_s=refs, steps_x_mm=xs))
        return out

    return build


def _gain(rng: Rng) -> list[Case]:
    out = []
    for g in GAINS:
        ref = round(g * _u(rng, 8.5, 9.5), 4)
        t_step = _u(rng, 0.55, 0.65)
        cut = {"ktc_n_mm2": 767.0 * g, "krc_n_mm2": 168.8 * g, "kte_n_mm": 27.7 * g, "kre_n_mm": 26.6 * g}
        # the supervision's force thresholds scale with the process (the overload limit would hold the feed)
        safety = {"overload_limit_n": 20.0 * max(g, 1.0), "overload_hard_n": 30.0 * max(g, 1.0),
                  "breakage_min_n": 2.0 * min(g, 1.0), "inclusion_min_n": 2.0 * min(g, 1.0)}  # fmt: skip
        name = f"gain-x{g:g}"
        dur = round(t_step + GAIN_SEEN_S, 4)
        twin = _base(name, dur, ref, machine={"cutting": cut}, safety=safety)
        table = {**twin, "schedule": [{"at_s": t_step, "reference_n": round(ref * (1 + GAIN_STEP), 4)}]}
        out.append(Case("gain", name, table, steps_t_s=(t_step,), twin=twin, step_t_s=t_step, gain=g))
    return out


def _noise(rng: Rng) -> list[Case]:
    sigma = round(float(np.exp(rng.uniform(np.log(0.1), np.log(2.0)))), 4)
    table = _base("noise", 1.2, _u(rng, 9.5, 11.5), machine={"dynamometer": {"noise_n": sigma}})
    return [Case("noise", "noise", table)]


def _setpoint(rng: Rng) -> list[Case]:
    start = level = _u(rng, 9.0, 11.0)
    schedule = []
    for t0 in (0.45, 0.80, 1.15):
        new = _u(rng, 8.0, 12.5)
        while abs(new - level) < 1.0:
            new = _u(rng, 8.0, 12.5)
        at = round(t0 + _u(rng, -0.05, 0.05), 4)
        schedule.append({"at_s": at, "reference_n": new})
        level = new
    table = _base("setpoint", 1.5, start, schedule=schedule)
    return [Case("setpoint", "setpoint", table, steps_t_s=tuple(e["at_s"] for e in schedule))]


def _zone(rng: Rng) -> list[Case]:
    x0 = _u(rng, 82.5, 84.5)
    x1 = round(x0 + _u(rng, 1.5, 3.0), 4)
    harder = bool(rng.random() < 0.5)
    k = round(1.0 + _u(rng, 0.1, 0.35), 4) if harder else round(1.0 - _u(rng, 0.05, 0.15), 4)
    zone = {"name": "harder" if harder else "softer", "x_from_mm": x0, "x_to_mm": x1, "k_scale": k}
    table = _base("zone", 1.2, _u(rng, 9.5, 10.5), workpiece={"ap_mm": 2.0, "zones": [zone]})
    return [Case("zone", "zone", table, steps_x_mm=(x0, x1))]


def _geometry(rng: Rng) -> list[Case]:
    a0 = _u(rng, 82.5, 84.0)
    a1 = round(a0 + _u(rng, 1.0, 3.0), 4)
    a2 = round(a1 + _u(rng, 1.0, 2.0), 4)
    a3 = round(a2 + _u(rng, 1.0, 3.0), 4)
    off = round((1 if rng.random() < 0.5 else -1) * _u(rng, 0.010, 0.040), 4)
    d0 = _u(rng, 82.5, 86.0)
    d1 = round(d0 + _u(rng, 1.0, 3.0), 4)
    depth = round(2.0 + (1 if rng.random() < 0.5 else -1) * _u(rng, 0.05, 0.2), 4)
    wp = {"ap_mm": [[0.0, 2.0], [d0, 2.0], [d1, depth]],
          "ae_offset_mm": [[0.0, 0.0], [a0, 0.0], [a1, off], [a2, off], [a3, 0.0]]}  # fmt: skip
    table = _base("geometry", 1.4, 10.5, workpiece=wp)
    return [Case("geometry", "geometry", table, steps_x_mm=tuple(sorted((a0, d0))))]


def _spindle(rng: Rng) -> list[Case]:
    at = _u(rng, 0.45, 0.65)
    rpm = _u(rng, 4500.0, 5400.0) if rng.random() < 0.5 else _u(rng, 6600.0, 9000.0)
    table = _base("spindle", 1.2, 10.5, schedule=[{"at_s": at, "spindle_rpm": rpm}])
    return [Case("spindle", "spindle", table, steps_t_s=(at,))]


def _sensor(rng: Rng) -> list[Case]:
    out = []
    for fault, lasting in (("dropout", (0.010, 0.040)), ("stale", (0.020, 0.060)), ("spike", None)):
        at = _u(rng, 0.5, 0.8)
        schedule: list[dict[str, Any]] = [{"at_s": at, "fault": fault}]
        end = at
        if lasting is not None:
            end = round(at + _u(rng, *lasting), 4)
            schedule.append({"at_s": end, "fault": "clear"})
        table = _base(f"sensor-{fault}", 1.2, 10.5, schedule=schedule)
        blind = ((at, round(end + SENSOR_AFTER_S, 4)),)
        out.append(Case("sensor", f"sensor-{fault}", table, steps_t_s=(at,), blind_t_s=blind))
    return out


V1 = Suite(
    "v1",
    1,
    (
        Family("builtin", "the built-in scenarios", _builtins(V1_BUILTINS)),
        Family("gain", "process gain ×0.25 … ×4 with a +10 % set-point step", _gain),
        Family("noise", "dynamometer noise σ 0.1 … 2 N", _noise),
        Family("setpoint", "three set-point steps", _setpoint),
        Family("zone", "a harder or softer material zone", _zone),
        Family("geometry", "width-of-cut and depth ramps", _geometry),
        Family("spindle", "a spindle-speed change", _spindle),
        Family("sensor", "dynamometer dropout, stale signal, spike", _sensor),
    ),
    V1_BUILTINS,
)

SUITES: dict[str, Suite] = {"v1": V1}


def get_suite(name: str) -> Suite:
    if name not in SUITES:
        raise SuiteError(f"unknown suite {name!r}; suites: {', '.join(SUITES)}")
    return SUITES[name]


def _builtin_text(name: str) -> str:
    from .scenario import _builtin_dir

    text: str = (_builtin_dir() / f"{name}.toml").read_text(encoding="utf-8")
    return text


def fingerprint(suite: Suite, seeds: list[int] | range) -> str:
    """SHA-256 of the suite's cases for ``seeds`` (their definitions as canonical JSON): equal fingerprints,
    the same runs."""
    data = [[c.definition() for c in suite.cases(s)] for s in seeds]
    blob = json.dumps({"suite": suite.name, "cases": data}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()
