"""The benchmark: every run of a suite (controller.run.suite) for each controller and seed, in local
worker processes (app.runs.tasks) or on a Dask cluster (app.integrations.dask_tasks), and the scorecard
of each controller (controller.run.scorecard).

Two parts, kept apart on purpose:

- the **scorecard** (:meth:`BenchResult.scorecard`, ``scorecard.json``): the suite, its fingerprint, the
  seeds, the design, and per controller its scorecard and every run's figures. A pure function of the
  suite, the seeds and the controllers: the same command gives the same bytes, wherever the runs went.
- the **timing** (:meth:`BenchResult.timing`, ``timing.json``): what was measured, not computed: the
  wall time, where the runs went, and each controller's CPU time per step. After each run its worker
  replays the run's measured force and reference into a fresh controller of the same name (open loop,
  the command ignored) and takes the process's CPU time over the calls (``time.process_time_ns``), less
  the same loop without the call; ``cpu_us_per_step`` is that total over the total steps.
  ``runs_cpu_s``: the CPU time of the runs themselves (simulation and figures) summed over the workers.

A controller is named as :func:`controller.run.simulate` takes it; :func:`check_controllers` builds each
once through the simulator (the path the runs take), so a name the core does not know fails before any
run, with the core's message.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app import version
from app.runs.tasks import run_local, worker_count
from controller import MODES, Simulator, native_core, scenario_from_dict
from controller.run.scorecard import scorecard
from controller.run.scoring import design_step, run_case
from controller.run.simulate import SimulationResult
from controller.run.suite import Case, Suite, SuiteError, fingerprint, get_suite

#: runs the tasks and calls on_outcome(index, result or None, error or None) as each finishes;
#: returns where they ran ("N local processes", the scheduler) and how many workers
Executor = Callable[[Callable[..., Any], Sequence[tuple[Any, ...]], Callable[[int, Any, str | None], None]],
                    tuple[str, int]]  # fmt: skip


class BenchError(ValueError):
    """Bad input (the message names the argument or flag) or failed runs."""


def check_controllers(names: Sequence[str]) -> list[str]:
    """The controller names, each built once through the simulator; BenchError naming the argument for
    one the core refuses, or for one given twice."""
    probe = scenario_from_dict({"name": "controller check"})  # the default cut
    seen: list[str] = []
    for name in names:
        if name in seen:
            raise BenchError(f"CONTROLLER {name!r}: given twice")
        try:
            Simulator(probe, mode=name)
        except Exception as exc:  # whatever the core raises for a name it cannot build (a plugin's own)
            raise BenchError(f"CONTROLLER {name!r}: {exc}") from None
        seen.append(name)
    return seen


def controller_cpu_ns(res: SimulationResult, controller: str, seed: int) -> tuple[int, int]:
    """(CPU ns, steps): the run's force and reference replayed into a fresh ``controller`` (module
    docstring)."""
    ctrl = Simulator(res.scenario, mode=controller, seed=seed).controller
    travel = res.scenario.tuning.travel_um
    ctrl.set_limits(-travel, travel)
    forces = res.data["force_n"].tolist()
    refs = res.data["reference_n"].tolist()
    step = ctrl.step
    t0 = time.process_time_ns()
    for f, r in zip(forces, refs, strict=True):
        step(f, r)
    t1 = time.process_time_ns()
    for f, r in zip(forces, refs, strict=True):  # noqa: B007 — the loop's own cost, subtracted
        pass
    t2 = time.process_time_ns()
    return max(0, (t1 - t0) - (t2 - t1)), len(forces)


def run_task(case: Case, controller: str, seed: int) -> dict[str, Any]:
    """One case for one controller and seed (runs in a worker): its figures, the gain family's step
    response, the controller's CPU time and the worker's pid."""
    t0 = time.process_time_ns()
    cr = run_case(case, controller, seed)
    run_ns = time.process_time_ns() - t0
    cpu_ns, steps = controller_cpu_ns(cr.results[0], controller, seed)
    return {"figures": cr.figures, "response": cr.response, "cpu_ns": cpu_ns, "steps": steps,
            "run_ns": run_ns, "pid": os.getpid()}  # fmt: skip


@dataclass
class BenchResult:
    suite: Suite
    seeds: list[int]
    controllers: list[str]
    families: list[str]
    design: dict[str, Any]
    # per controller: every run's record {family, case, seed, gain, figures}, in the suite's order
    runs: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    # per controller and gain: the smoothed step responses of the seeds (plots only)
    responses: dict[str, dict[float, list[np.ndarray]]] = field(default_factory=dict)
    cpu: dict[str, list[int]] = field(default_factory=dict)  # per controller: [CPU ns, steps]
    run_ns: int = 0  # the CPU time of the runs themselves (simulation and figures), all workers together
    pids: set[int] = field(default_factory=set)
    wall_s: float = 0.0
    where: str = ""
    workers: int = 0

    @property
    def complete(self) -> bool:
        """Every family of the suite ran (else the scorecard is of a part of it)."""
        return self.families == [f.name for f in self.suite.families]

    def scorecard(self) -> dict[str, Any]:
        """The deterministic part (module docstring), as JSON-able data."""
        rise = self.design.get("rise_time_s")
        design = {k: v for k, v in self.design.items() if k != "response"}
        return {
            "benchmark": "millforce bench",
            "millforce": version(),
            "suite": self.suite.name,
            "fingerprint": fingerprint(self.suite, self.seeds),
            "seeds": self.seeds,
            "families": self.families,
            "complete": self.complete,
            "design": design,
            "controllers": {
                c: {**scorecard(self.runs[c], rise if rise else float("nan")), "runs": self.runs[c]}
                for c in self.controllers
            },
        }

    def timing(self) -> dict[str, Any]:
        """The measured part (module docstring)."""
        return {
            "wall_s": self.wall_s,
            "where": self.where,
            "workers": self.workers,
            "worker_processes": len(self.pids),
            "native_core": native_core(),
            "cpu_us_per_step": {c: (ns / n / 1e3 if n else None) for c, (ns, n) in self.cpu.items()},
            "cpu_steps": {c: n for c, (_, n) in self.cpu.items()},
            "runs_cpu_s": self.run_ns / 1e9,
        }


def local_executor(jobs: int | None) -> Executor:
    """The runs in ``jobs`` local worker processes (default: CPU count; 1: in this process)."""
    n = worker_count(jobs)

    def execute(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]],
                on_outcome: Callable[[int, Any, str | None], None]) -> tuple[str, int]:  # fmt: skip
        run_local(fn, tasks, jobs=n, on_done=lambda i, r: on_outcome(i, r, None))
        return (f"{n} local process{'es' if n > 1 else ''}" if n > 1 else "this process"), n

    return execute


def _families(suite: Suite, only: Sequence[str] | None) -> list[str]:
    names = [f.name for f in suite.families]
    if not only:
        return names
    for name in only:
        if name not in names:
            raise BenchError(f"--family {name!r}: not a family of suite {suite.name}; families: "
                             f"{', '.join(names)}")  # fmt: skip
    return [n for n in names if n in only]


@dataclass
class BenchPlan:
    """The validated runs of a benchmark: (controller, seed, case) each, in the scorecard's order."""

    suite: Suite
    seeds: list[int]
    controllers: list[str]
    families: list[str]
    keys: list[tuple[str, int, Case]]
    design: dict[str, Any]


def plan_bench(controllers: Sequence[str] | None = None, *, suite: str = "v1", seeds: int = 5,
               families: Sequence[str] | None = None) -> BenchPlan:  # fmt: skip
    """The suite's runs for seeds 0..seeds−1 under each of ``controllers`` (default: the built-ins,
    controller.MODES), only its ``families`` when given; BenchError naming the argument or flag."""
    try:
        s = get_suite(suite)
    except SuiteError as exc:
        raise BenchError(f"--suite: {exc}") from None
    if not (isinstance(seeds, int) and seeds >= 1):
        raise BenchError(f"--seeds must be a whole number ≥ 1, got {seeds!r}")
    fams = _families(s, families)
    names = check_controllers(list(controllers) if controllers else list(MODES))
    seed_list = list(range(seeds))
    cases = {seed: [c for c in s.cases(seed) if c.family in fams] for seed in seed_list}
    gain_case = next((c for c in cases[0] if c.twin is not None), None)
    design = design_step(gain_case.scenario()) if gain_case is not None else {}
    keys = [(name, seed, case) for name in names for seed in seed_list for case in cases[seed]]
    return BenchPlan(s, seed_list, names, fams, keys, design)


def execute_plan(plan: BenchPlan, execute: Executor | None = None,
                 progress: Callable[[int], None] | None = None) -> BenchResult:  # fmt: skip
    """The plan's runs by ``execute`` (default: local processes, one per CPU), ``progress(1)`` after
    each; BenchError when any failed."""
    res = BenchResult(plan.suite, plan.seeds, plan.controllers, plan.families, plan.design)
    keys = plan.keys
    outcomes: list[dict[str, Any] | None] = [None] * len(keys)
    failures: list[str] = []

    def outcome(i: int, r: dict[str, Any] | None, err: str | None) -> None:
        name, seed, case = keys[i]
        if r is None:
            failures.append(f"{case.name} (seed {seed}) under {name}: {err}")
        outcomes[i] = r
        if progress:
            progress(1)

    t0 = time.perf_counter()
    tasks = [(case, name, seed) for name, seed, case in keys]
    res.where, res.workers = (execute or local_executor(None))(run_task, tasks, outcome)
    res.wall_s = time.perf_counter() - t0
    if failures:
        raise BenchError(f"{len(failures)} of {len(keys)} runs failed; the first: {failures[0]}")
    for (name, seed, case), r in zip(keys, outcomes, strict=True):
        assert r is not None
        record = {"family": case.family, "case": case.name, "seed": seed, "gain": case.gain}
        res.runs.setdefault(name, []).append({**record, "figures": r["figures"]})
        if r["response"] is not None and case.gain is not None:
            res.responses.setdefault(name, {}).setdefault(case.gain, []).append(r["response"])
        cpu = res.cpu.setdefault(name, [0, 0])
        cpu[0] += r["cpu_ns"]
        cpu[1] += r["steps"]
        res.run_ns += r["run_ns"]
        res.pids.add(r["pid"])
    return res


def run_bench(controllers: Sequence[str] | None = None, *, suite: str = "v1", seeds: int = 5,
              families: Sequence[str] | None = None, execute: Executor | None = None,
              progress: Callable[[int], None] | None = None) -> BenchResult:  # fmt: skip
    """:func:`plan_bench` and :func:`execute_plan` in one."""
    plan = plan_bench(controllers, suite=suite, seeds=seeds, families=families)
    return execute_plan(plan, execute, progress)
