"""The live loop's commands as the loop thread applies them, between batches of samples: tuning and speed,
a scenario switch, a run action and the reset, acknowledging alarms, the recovery after an alarm, the
taught model and the tool record a new run starts from, and the record of a run that ends. The caller's
thread has validated the arguments (:class:`app.live.loop.LiveLoop`); what does not fit the run state
raises :class:`app.live.commands.LoopConflictError` and changes nothing."""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from typing import Any

from app.live.commands import LoopConflictError
from app.live.faults import clear_fault
from app.live.host import LoopHost
from app.live.runstate import FAULT, FINISHED, PAUSED, RUNNING
from app.live.scenarios import merge_tuning
from controller import Scenario, Simulator
from controller.process.teach import TaughtModel
from controller.run.controllers import set_params as set_controller_params
from controller.supervision.alarms import AlarmError, acknowledged_detail


def set_reference(loop: LoopHost, force_n: float) -> None:
    """New set-point F_ref (N), logged."""
    loop.sim.set_tuning(reference_n=force_n)
    loop.sim.log("command", f"reference_n {force_n:g} N")


def set_tuning(loop: LoopHost, changes: Mapping[str, Any]) -> None:
    """Change tunables (validated as a whole by the caller), logged."""
    if changes:
        loop.sim.set_tuning(**changes)
        loop.sim.log("command", "tuning " + ", ".join(f"{k}={v}" for k, v in changes.items()))


def set_params(loop: LoopHost, name: str, changes: Mapping[str, Any]) -> None:
    """Change controller ``name``'s own tunables (validated by the caller), logged."""
    if changes:
        set_controller_params(loop.sim, name, changes)
        loop.sim.log("command", f"tuning of {name} " + ", ".join(f"{k}={v}" for k, v in changes.items()))


def set_speed(loop: LoopHost, factor: float | None) -> None:
    """Real-time factor (None: as fast as possible); pacing and health start over."""
    loop.speed = factor
    loop._restart_health()
    loop._log("command", "speed " + ("max" if factor is None else f"{factor:g}x"))


def start_from_taught(source: Callable[[str, str], TaughtModel | None] | None, sim: Simulator) -> None:
    """A new run of the known-plant loop starts its estimator from the model taught for the scenario's
    tool and material, when ``source`` (set by the app: the runs directory's models) has one."""
    if source is None or sim.controller.structure != "known plant":
        return
    model = source(sim.scenario.tool, sim.scenario.material)
    if model is not None:
        sim.use_model(model)


def start_run(loop: LoopHost, sim: Simulator) -> None:
    """A new run: its estimator from the taught model (:func:`start_from_taught`), its wear monitor from
    its tool's record when the loop keeps records (``tool_store``) and has one."""
    start_from_taught(loop.model_source, sim)
    store = loop.tool_store
    if store is not None and sim.wear.on:
        record = store.load(sim.wear.tool)
        if record is not None:
            sim.use_tool_record(record)


def end_run(loop: LoopHost) -> None:
    """The run ends (a reset, a scenario switch): its tool's record to the store, with the cut length to
    the last sample, so that the next run continues from it."""
    store = loop.tool_store
    wear = loop.sim.wear
    if store is not None and wear.on and wear.run_cut_mm > 0.0:
        store.save_run(wear.record(), loop.run_id)


def reset_run(loop: LoopHost) -> None:
    """Back to t = 0 as a new run; clears a fault (``fault``/``finished`` → ``paused``)."""
    end_run(loop)
    if loop.run_state == FAULT:
        # the simulator raised mid-step: its state is suspect, build a fresh one
        old = loop.sim
        loop.sim = Simulator(old.scenario, mode=old.mode, seed=old.seed, tuning=old.tuning, params=old.params)
    else:
        loop.sim.reset()
    start_run(loop, loop.sim)
    loop._tuning = loop.sim.tuning
    loop.run_id += 1
    loop._begin_run()
    clear_fault(loop)
    if loop.run_state in (FAULT, FINISHED):
        loop.run_state = PAUSED
    loop._log("command", f"reset (run {loop.run_id})")
    loop._restart_health()


def switch_scenario(
    loop: LoopHost,
    scenario: Scenario,
    explicit_tuning: Collection[str] | None,
    explicit_mode: bool,
    seed: int | None,
    source: str | Mapping[str, Any] | None,
) -> None:
    """A new simulator of ``scenario`` from t = 0, what changed logged (:meth:`LiveLoop.set_scenario`)."""
    old_tuning, old_mode = loop.sim.tuning.as_dict(), loop.sim.mode
    tuning = merge_tuning(loop.sim.tuning, scenario.tuning, explicit_tuning)
    mode = scenario.mode if explicit_mode else loop.sim.mode
    seed = loop.sim.seed if seed is None else seed
    sim = Simulator(scenario, mode=mode, seed=seed, tuning=tuning, params=loop.sim.params)
    end_run(loop)
    loop.scenario_source = source
    loop._install(sim, log=True)
    new_tuning = tuning.as_dict()
    changed = [f"{k} {old_tuning[k]} → {v}" for k, v in new_tuning.items() if old_tuning.get(k) != v]
    if mode != old_mode:
        changed.append(f"mode {old_mode} → {mode}")
    if changed:
        loop._log("scenario", "changed by the scenario: " + ", ".join(changed))
    clear_fault(loop)
    if loop.run_state in (FINISHED, FAULT):
        loop.run_state = PAUSED
    loop._restart_health()


def set_run(loop: LoopHost, state: str) -> None:
    """Into run state ``state`` (logged; pacing and health start over), unless already there."""
    if state != loop.run_state:
        loop.run_state = state
        loop._log("command", f"run {state}")
        loop._restart_health()


def run_action(loop: LoopHost, action: str, steps: int) -> None:
    """start | pause | resume | step | reset (:meth:`LiveLoop.run`)."""
    st = loop.run_state
    if action == "reset":
        reset_run(loop)
        return
    if st == FAULT and action in ("start", "resume", "step"):
        raise LoopConflictError("action", f"the loop is in fault; reset before '{action}'")
    if action == "pause":
        if st == RUNNING:
            set_run(loop, PAUSED)
    elif action == "start":
        if st == FINISHED:
            reset_run(loop)
        set_run(loop, RUNNING)
    elif action == "resume":
        if st == FINISHED:
            raise LoopConflictError("action", "the scenario has finished; 'start' or 'reset' it")
        set_run(loop, RUNNING)
    elif action == "step":
        if st == FINISHED:
            raise LoopConflictError("action", "the scenario has finished; 'reset' it to step again")
        if st == RUNNING:
            set_run(loop, PAUSED)
        left = steps
        while left > 0 and loop.run_state == PAUSED:
            n = min(left, loop._max_write)
            done = loop._advance(n)
            left -= n
            if done < n:
                break


def acknowledge(loop: LoopHost, ids: Collection[int] | None) -> None:
    """Acknowledge the loop's and the machine's alarms ``ids`` (:meth:`LiveLoop.acknowledge_alarms`)."""
    done, machine = loop._alarms.acknowledge(ids, loop.sim.alarm_book)
    for a in done:
        loop._append_event(loop.sim.t_s, "alarm", acknowledged_detail(a))
    if machine is None or machine:
        loop.sim.acknowledge_alarms(machine)


def recover(loop: LoopHost, mode: str) -> None:
    """Resume the cut after an alarm stopped it with controller ``mode`` (:meth:`LiveLoop.recover`)."""
    try:
        loop._alarms.require_acknowledged(loop.sim.alarm_book)
    except AlarmError as exc:
        raise LoopConflictError("alarms", str(exc)) from None
    if loop.run_state == FAULT:
        raise LoopConflictError("alarms", "the loop is in fault (the simulator raised); 'reset' it")
    try:
        loop.sim.recover(mode)
    except AlarmError as exc:  # nothing to recover from
        raise LoopConflictError("alarms", str(exc)) from None
