"""Headless simulation: run a scenario as fast as the machine allows and keep every sample."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.loop_analysis import loop_record
from ..analysis.metrics import compute_metrics, reachable_band
from ..analysis.plotting import PANELS, draw, label_column, new_figure
from ..channels import CHANNELS, FIELDS
from ..control.tuning import canonical, field_names
from ..process.tool_record import ToolRecord
from .nc_blocks import nc_blocks
from .recording import record
from .registry import check_controller, controller_spec
from .scenario import Scenario, load_scenario
from .simulator import Simulator

__all__ = ["FIELDS", "SimulationResult", "simulate"]


@dataclass
class SimulationResult:
    """Per-sample arrays (``result.data[name]`` or ``result.name``), the event log (t_s, kind,
    detail) and the configuration that made them."""

    scenario: Scenario
    mode: str
    seed: int
    data: dict[str, np.ndarray]
    events: list[tuple[float, str, str]] = field(default_factory=list)
    # the design in use at the end (controller.analysis.loop_analysis.loop_record); None without a model
    loop: dict[str, Any] | None = None
    # the NC block table at the end (controller.run.nc_blocks.nc_blocks): the program's blocks, their status
    nc: dict[str, Any] | None = None
    # the tool's wear record at the end (controller.process.wear_monitor); None with the monitor off
    tool: ToolRecord | None = None

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data", {})
        if name in data:
            column: np.ndarray = data[name]
            return column
        raise AttributeError(name)

    def metrics(self) -> dict[str, Any]:
        return compute_metrics(self.scenario, self.data, controller=self.mode, seed=self.seed)

    def to_frame(self) -> Any:
        """The per-sample arrays as a pandas DataFrame, one column per channel (needs pandas:
        ``pip install 'millforce[frame]'``)."""
        try:
            import pandas as pd
        except ImportError as exc:
            msg = "SimulationResult.to_frame needs pandas: pip install 'millforce[frame]'"
            raise ImportError(msg) from exc
        return pd.DataFrame(self.data)

    def title(self) -> str:
        return f"{self.scenario.name} · {self.mode} · seed {self.seed}"

    def plot(self, panels: Sequence[str] = PANELS, *, axes: Sequence[Any] | None = None,
             title: str | None = None, band: bool = True, labels: bool = True) -> Any:  # fmt: skip
        """The run's ``panels`` (controller.analysis.plotting.PANELS: force with the reachable band, slide,
        θ a and b, trace P), top to bottom, on new axes or on ``axes`` (one per panel: a column of a
        caller's grid); ``labels``: y labels and legends (off for the other columns of a grid). Returns
        the matplotlib Figure. Needs matplotlib (imported here, not by ``controller``)."""
        if axes is None:
            _, grid = new_figure(len(panels), 1)
            axes = list(grid[:, 0])
        t_band = None
        if band and "force" in panels and len(self):
            idx, lo, hi = reachable_band(self.scenario, self.data, every=max(25, len(self) // 2000))
            t_band = (self.data["t_s"][idx], lo, hi)
        draw(axes, self.data, panels, band=t_band, travel_um=self.scenario.tuning.travel_um, mode=self.mode)
        label_column(axes, panels, self.title() if title is None else title, first=labels, data=self.data)
        return axes[0].figure

    def __len__(self) -> int:
        return len(self.data["t_s"])


def simulate(
    scenario: Scenario | str,
    *,
    controller: str | None = None,
    seed: int = 0,
    duration_s: float | None = None,
    tool_record: ToolRecord | None = None,
    **overrides: Any,
) -> SimulationResult:
    """Run ``scenario`` (object, built-in name or TOML path) under ``controller`` (a built-in or a
    plugin's name, :mod:`controller.run.registry`; default: the scenario's mode, "robust" for the
    built-ins) for ``duration_s`` (default: the scenario's). ``overrides`` are tunables (``wn_rad_s=60``,
    ``lam=0.99`` …) applied on top of the scenario's tuning, and the plugin's own tunables by name.
    ``tool_record``: the tool's wear record the wear monitor starts from (None: the run's first cut
    learns it)."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    mode = check_controller(controller or sc.mode)
    own = {t.name for t in controller_spec(mode).tunables}
    overrides = canonical(overrides)
    unknown = set(overrides) - set(field_names()) - own
    if unknown:
        known = ", ".join([*field_names(), *sorted(own)])
        raise TypeError(f"unknown override '{sorted(unknown)[0]}'; tunables: {known}")
    params = {mode: {k: v for k, v in overrides.items() if k in own}}
    tuning = sc.tuning.replace(**{k: v for k, v in overrides.items() if k not in own})
    dur = duration_s if duration_s is not None else (sc.duration_s or sc.default_duration_s)
    if not (isinstance(dur, int | float) and 0 < dur <= 3600):
        raise ValueError(f"duration_s must lie in (0, 3600] s, got {dur!r}")
    sim = Simulator(sc, mode=mode, seed=seed, tuning=tuning, params=params)
    if tool_record is not None:
        sim.use_tool_record(tool_record)
    cols = record(sim, round(dur / sim.ts_s))
    data = {c.name: c.cast(cols[c.name]) for c in CHANNELS}
    loop = loop_record(sim.loop_polys(), sim.ts_s)
    tool = sim.wear.record() if sim.wear.on else None
    return SimulationResult(sc, sim.mode, seed, data, list(sim.events), loop, nc_blocks(sim), tool)
