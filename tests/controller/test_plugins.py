"""Plugin controllers: the registry (names, module paths, what a plugin must declare) and the guard (whatever
a plugin does, the command stays finite and within the travel, a fault becomes an alarm, the plugin is
switched off from the held command and the run goes on). The misbehaving plugins: tests/faulty_plugins.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import Simulator, TuningError, load_scenario, simulate
from controller.channels import POS
from controller.control.interface import ESTIMATE_CHANNELS
from controller.run import controllers, registry
from controller.run.recording import N_CHANNELS, record
from controller.run.registry import ControllerLoadError

AFTER = 100  # the faulty plugins behave for this many steps (tests/faulty_plugins.py)


def sim_of(name: str, **kw: object) -> Simulator:
    return Simulator(load_scenario("paper-fig7"), mode=name, seed=0, **kw)  # type: ignore[arg-type]


def run(sim: Simulator, n: int) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in record(sim, n).items()}


# -- the registry ------------------------------------------------------------------------------------
def test_a_module_path_loads_once_under_the_class_name(plugins) -> None:
    assert plugins.load("faulty_plugins:Raises") == "raises"
    assert plugins.load("faulty_plugins:Raises") == "raises"  # again: the same one
    assert registry.controller_names()[:4] == ("robust", "paper", "fixed", "off")
    assert "raises" in registry.controller_names()
    spec = registry.controller_spec("raises")
    assert not spec.builtin and spec.origin == "module path faulty_plugins:Raises"
    assert registry.resolve_controller("raises") == "raises"


def test_the_plugins_a_test_loads_are_gone_after_it() -> None:
    assert "raises" not in registry.controller_names()


def test_entry_points_load_once_and_a_bad_one_is_refused_with_its_reason(plugins, monkeypatch) -> None:
    import importlib.metadata as md

    eps = [md.EntryPoint(n, v, registry.GROUP) for n, v in [
        ("tuned", "faulty_plugins:Tuned"), ("no-range", "faulty_plugins:NoRange"),
        ("robust", "faulty_plugins:Raises"), ("other", "faulty_plugins:ReturnsNan"),
        ("gone", "no_such_module:Thing"),
    ]]  # fmt: skip
    monkeypatch.setattr(registry.metadata, "entry_points", lambda group: [e for e in eps if e.group == group])
    monkeypatch.setattr(registry, "_discovered", False)
    monkeypatch.setattr(registry, "_plugins", {})
    monkeypatch.setattr(registry, "_refused", {})
    assert registry.controller_names() == ("robust", "paper", "fixed", "off", "tuned")
    assert registry.controller_spec("tuned").origin == "entry point tuned = faulty_plugins:Tuned"
    why = {r["name"]: r["reason"] for r in registry.refused()}
    assert set(why) == {"no-range", "robust", "other", "gone"}
    assert "tunable gain_um_per_n declares no range" in why["no-range"]
    assert why["robust"] == "the name robust is taken (built-in)"
    assert "the class is named 'returns-nan', its entry point 'other'" in why["other"]
    assert "cannot import no_such_module:Thing: ModuleNotFoundError" in why["gone"]
    with pytest.raises(TuningError, match=r"the plugin no-range was refused at load: .*declares no range"):
        registry.check_controller("no-range")
    with pytest.raises(TuningError):
        simulate("paper-fig7", controller="no-range", duration_s=0.01)


def test_check_never_imports_a_module_path(plugins) -> None:
    with pytest.raises(TuningError) as exc:
        registry.check_controller("faulty_plugins:Raises")
    assert exc.value.field == "mode" and "module path" in exc.value.allowed
    assert "raises" not in registry.controller_names()  # nothing was imported or registered
    with pytest.raises(TuningError, match="one of robust, paper, fixed, off"):
        registry.check_controller("no-such-controller")
    with pytest.raises(TuningError, match="one of robust, paper, fixed, off"):
        registry.check_controller(["robust"])  # what a JSON or TOML value can be
    with pytest.raises(TuningError, match="module path"):
        simulate("paper-fig7", controller="faulty_plugins:Raises", duration_s=0.01)


@pytest.mark.parametrize(
    ("path", "says"),
    [
        ("faulty_plugins:NoRange", "tunable gain_um_per_n declares no range: give lo and hi"),
        ("faulty_plugins:BadDefault", "default 2.0 is not [0, 1]"),
        ("faulty_plugins:Shadows", "tunable xi has the name of a shared tunable"),
        ("faulty_plugins:PlainDict", "is not a controller.Tunable"),
        ("faulty_plugins:NoStep", "does not implement step"),
        ("faulty_plugins:NotAController", "is not a subclass of controller.ForceController"),
        ("faulty_plugins:Robust", "the name robust is a built-in controller's"),
        ("faulty_plugins:Missing", "module faulty_plugins has no Missing"),
        ("no_such_module:Thing", "cannot import no_such_module: ModuleNotFoundError"),
        ("faulty_plugins", "is no module path: give package.module:Class"),
    ],
)
def test_a_plugin_that_declares_wrong_is_refused_and_nothing_registers(plugins, path: str, says: str) -> None:
    before = registry.controller_names()
    with pytest.raises(ControllerLoadError, match=says.replace("(", r"\(").replace("[", r"\[")):
        plugins.load(path)
    assert registry.controller_names() == before


def test_a_constructor_that_fails_is_a_clear_error_and_changes_nothing(plugins) -> None:
    name = plugins.load("faulty_plugins:CtorFails")
    with pytest.raises(TuningError, match="ctor-fails raised RuntimeError: no hardware found") as exc:
        sim_of(name)
    assert exc.value.field == "mode"
    # on a running simulator: the mode, the controller and the run are as if nobody had asked
    sim, twin = sim_of("fixed"), sim_of("fixed")
    a = run(sim, 200)
    ctrl = sim.controller
    with pytest.raises(TuningError, match="no hardware found"):
        sim.set_mode(name)
    assert sim.mode == "fixed" and sim.controller is ctrl
    b = run(sim, 200)
    t = run(twin, 400)
    assert np.array_equal(np.concatenate([a["command_um"], b["command_um"]]), t["command_um"])


# -- the guard --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("path", "what"),
    [
        ("faulty_plugins:Raises", "step raised ZeroDivisionError: the plugin divided by zero"),
        ("faulty_plugins:ReturnsNan", "step returned nan, not a finite command"),
        ("faulty_plugins:ReturnsInf", "step returned -inf, not a finite command"),
        ("faulty_plugins:ReturnsNone", "step raised TypeError"),
        ("faulty_plugins:EstimatesRaise", "fill_estimates raised RuntimeError: no estimate today"),
    ],
)
def test_a_fault_is_an_alarm_the_command_is_held_and_the_plugin_switched_off(plugins, path: str,
                                                                             what: str) -> None:  # fmt: skip
    name = plugins.load(path)
    sim = sim_of(name)
    d = run(sim, 600)
    faults = [e for e in sim.events if e[1] == "controller_fault"]
    assert len(faults) == 1 and faults[0][2].startswith(f"{name}: ") and what in faults[0][2]
    (alarm,) = sim.alarms
    assert alarm["kind"] == "controller_fault" and alarm["severity"] == "warning"
    assert name in alarm["message"] and "switched off" in alarm["message"]
    assert sim.mode == "off"
    # the command the plugin's last good step gave is held from the faulty step on (off holds it)
    cmd = d["radial_command_um"]
    k = round(faults[0][0] / sim.ts_s)  # the faulty step's sample is k + 1 (1-based)
    assert np.all(np.isfinite(d["command_um"])) and np.all(np.abs(d["slide_um"]) <= 200.0)
    assert np.all(cmd[k:] == cmd[k - 1]) and cmd[k - 1] != cmd[k - 20]  # it moved before, not after
    assert np.all(np.isfinite(d["force_n"][k:]))  # the run went on


def test_a_finite_command_beyond_the_travel_is_clamped_not_a_fault(plugins) -> None:
    name = plugins.load("faulty_plugins:ReturnsHuge")
    sim = sim_of(name)
    d = run(sim, 600)
    assert sim.mode == name and not sim.alarms
    assert np.all(d["radial_command_um"][AFTER:] == 200.0) and np.all(d["command_um"] <= 200.0)
    assert np.all(d["slide_um"] <= 200.0)
    assert any(e[1] == "saturation_on" for e in sim.events)


def test_the_operator_chooses_again_after_a_fault(plugins) -> None:
    name = plugins.load("faulty_plugins:Raises")
    sim = sim_of(name)
    run(sim, 300)
    assert sim.mode == "off"
    sim.set_mode(name)  # the same plugin again: a new one, which behaves AFTER steps, then faults again
    run(sim, AFTER - 10)
    assert sim.mode == name
    run(sim, 200)
    assert sim.mode == "off" and sim.alarms[0]["count"] == 2  # counted in the unacknowledged alarm
    sim.set_mode("fixed")
    d = run(sim, 300)
    assert sim.mode == "fixed" and np.all(np.isfinite(d["command_um"]))


def test_a_plugin_writes_only_its_estimate_channels(plugins) -> None:
    name = plugins.load("faulty_plugins:WritesEverywhere")
    sim = sim_of(name)
    for _ in range(10):
        sim.step()
    out = [-1.0] * N_CHANNELS
    sim.fill_sample(out, 0)
    took = {n for n, at in POS.items() if at < N_CHANNELS and out[at] == 1e6}
    assert took == set(ESTIMATE_CHANNELS)


# -- a plugin's own tunables ------------------------------------------------------------------------
def test_own_tunables_are_validated_given_kept_and_reported(plugins) -> None:
    name = plugins.load("faulty_plugins:Tuned")
    sim = sim_of(name, params={name: {"gain_um_per_n": 0.5}})
    assert sim.controller.inner.given == {"gain_um_per_n": 0.5, "window_samples": 5.0}  # type: ignore[attr-defined]
    assert sim.snapshot()["controller_tuning"] == {"gain_um_per_n": 0.5, "window_samples": 5.0}
    with pytest.raises(TuningError) as exc:
        controllers.set_params(sim, name, {"gain_um_per_n": 0.1, "window_samples": 2.5})
    assert exc.value.field == "window_samples" and exc.value.allowed == "a whole number in [1, 100]"
    with pytest.raises(TuningError, match="unknown tunable of tuned; its own: gain_um_per_n, window_samples"):
        controllers.set_params(sim, name, {"lam": 0.9})
    assert sim.controller.inner.given["gain_um_per_n"] == 0.5  # type: ignore[attr-defined]  # nothing changed
    assert controllers.set_params(sim, name, {"window_samples": 7})["window_samples"] == 7.0
    sim.set_mode("fixed")
    sim.set_mode(name)  # a new controller, given what was set
    assert sim.controller.inner.given == {"gain_um_per_n": 0.5, "window_samples": 7.0}  # type: ignore[attr-defined]
    sim.reset()
    assert sim.controller.inner.given["window_samples"] == 7.0  # type: ignore[attr-defined]
    with pytest.raises(TuningError, match="its own: none"):
        controllers.set_params(sim, "fixed", {"ki_um_per_ns": 1.0})


def test_simulate_takes_a_plugins_own_tunables_as_overrides(plugins) -> None:
    name = plugins.load("faulty_plugins:Tuned")
    res = simulate("paper-fig7", controller=name, duration_s=0.01, gain_um_per_n=0.3, lam=0.95)
    assert res.mode == name
    with pytest.raises(TuningError, match="gain_um_per_n"):
        simulate("paper-fig7", controller=name, duration_s=0.01, gain_um_per_n=3.0)
    with pytest.raises(TypeError, match="unknown override 'gain_um_per_n'"):
        simulate("paper-fig7", controller="fixed", duration_s=0.01, gain_um_per_n=0.3)


def test_a_plugin_uses_only_the_shared_tunables_it_declares(plugins) -> None:
    name = plugins.load("faulty_plugins:Tuned")
    sim = sim_of(name)
    unused = registry.unused_tunables(name, sim.tuning)
    assert "wn_rad_s" not in unused and "reference_n" not in unused and "travel_um" not in unused
    assert unused["lam"] == "tuned does not use it; used by robust and paper"
    assert unused["ki_um_per_ns"] == "tuned does not use it; used by fixed"
    assert sim.snapshot()["mode_label"] == "tuned: a holder with two tunables"


@settings(max_examples=25, deadline=None)
@given(value=st.floats(allow_nan=True, allow_infinity=True))
def test_a_tunable_takes_exactly_the_numbers_in_its_range(value: float) -> None:
    from controller.control.tunable import Tunable, check_value

    t = Tunable("gain_um_per_n", 0.5, lo=0.0, hi=1.0)
    if math.isfinite(value) and 0.0 <= value <= 1.0:
        assert check_value(t, value) == value
    else:
        with pytest.raises(TuningError):
            check_value(t, value)
