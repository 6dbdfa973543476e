"""The force controller of a mode: the one place a controller's name and its tuning become a controller
object, built-in or plugin (:mod:`controller.run.registry`), and where a plugin's own tunables are set."""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..control.adaptive import AdaptiveController
from ..control.baseline import FixedGainController, OffController
from ..control.gain_adaptive import GainAdaptiveController
from ..control.interface import ForceController
from ..control.tuning import Tuning
from ..plant.machine import Machine
from .host import SimulatorHost
from .registry import check_controller, check_params, is_builtin, make_plugin, params_of

_NO_PARAMS: dict[str, dict[str, float]] = {}


def make_controller(mode: str, tuning: Tuning, ts_s: float, machine: Machine | None = None,
                    params: Mapping[str, Mapping[str, float]] = _NO_PARAMS) -> ForceController:  # fmt: skip
    """The controller of ``mode`` (any name :func:`controller.run.registry.check_controller` knows);
    ``robust`` with ``tuning.known_plant`` needs the ``machine`` whose guide and revolution it knows, and
    a plugin is told the machine's samples per revolution. ``params``: per controller name, the values of
    its own tunables set so far (a plugin's; the rest at their defaults)."""
    check_controller(mode)
    if not is_builtin(mode):
        rev = machine.samples_per_rev if machine is not None else 1.0
        return make_plugin(mode, tuning, ts_s, rev, params_of(mode, params))
    if mode == "robust" and tuning.known_plant:
        if machine is None:
            raise ValueError("the known-plant controller needs the machine")
        return GainAdaptiveController(tuning, ts_s, tau_mag_s=machine.params.guide.tau_mag_s,
                                      dead_steps=machine.guide.delay_steps,
                                      samples_per_rev=machine.samples_per_rev)  # fmt: skip
    if mode == "robust":
        return AdaptiveController(tuning, ts_s, robust=True)
    if mode == "paper":
        return AdaptiveController(tuning, ts_s, robust=False)
    if mode == "fixed":
        return FixedGainController(tuning, ts_s)
    return OffController(tuning, ts_s)


def set_params(sim: SimulatorHost, name: str, changes: Mapping[str, Any]) -> dict[str, float]:
    """Change controller ``name``'s own tunables on ``sim`` (validated as a whole: TuningError names the
    field, nothing changes), kept for the run's life (a reset, a switch away and back keep them) and
    applied from the next sample while ``name`` runs; returns every own tunable of ``name`` now."""
    checked = check_params(name, changes)
    sim.params[name] = {**sim.params.get(name, {}), **checked}
    values = params_of(name, sim.params)
    if name == sim.mode:
        sim.controller.set_params(values)
    return values
