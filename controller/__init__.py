"""millforce numerical core: the simulated hybrid-axis milling machine and its force controllers.

Pure numerics (numpy, scipy, the standard library): no clocks, threads, web or viser.
"""

from .channels import CHANNELS, NO_ESTIMATOR, Channel
from .control.design import DesignError, RSTDesign, pole_placement
from .control.interface import ForceController
from .control.poles import am_at_one, desired_poles
from .control.rls import RLS
from .control.tunable import Tunable
from .control.tuning import MODES, Tuning, TuningError
from .run import simulator as _simulator
from .run.registry import ControllerLoadError, controller_names, load_controller, resolve_controller
from .run.scenario import Scenario, ScenarioError, builtin_names, load_scenario, scenario_from_dict
from .run.simulate import FIELDS, SimulationResult, simulate
from .run.simulator import Simulator


def native_core() -> bool:
    """True when the per-sample modules run compiled by mypyc (setup.py), False when they run as the
    plain Python they are written in. Both give bit-identical results (tests/system/test_native.py)."""
    return not (_simulator.__file__ or "").endswith(".py")


__all__ = [
    "CHANNELS", "FIELDS", "MODES", "NO_ESTIMATOR", "RLS", "Channel", "ControllerLoadError", "DesignError",
    "ForceController", "RSTDesign", "Scenario", "ScenarioError", "SimulationResult", "Simulator", "Tunable",
    "Tuning", "TuningError", "am_at_one", "builtin_names", "controller_names", "desired_poles",
    "load_controller", "load_scenario", "native_core", "pole_placement", "resolve_controller",
    "scenario_from_dict", "simulate",
]  # fmt: skip
