"""Parameters of chatter detection and of the reaction to it: validated frozen dataclasses, kept apart from
the compiled detector (:mod:`controller.supervision.chatter`, whose module docstring gives the method)
because a compiled class checks each field's annotated type before ``__post_init__`` could name the
field and range."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

from ..params import MAX_RPM, MIN_RPM, range_problem


def _check(name: str, value: float, lo: float, hi: float, unit: str, *, lo_open: bool = False) -> None:
    span = range_problem(value, lo, hi, lo_open=lo_open)
    if span is not None:
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{name} must lie in {span}{unit}, got {value!r}")


@dataclass(frozen=True)
class ChatterParams:
    """Parameters of :class:`ChatterDetector` (the module docstring gives the method).

    - window_revs: length of the energy window (rev, [1, 100]);
    - window_min_samples: the window's least number of samples (whole, [1, 10 000]): at high speed
      (12 samples per revolution at 25 000 rpm) a revolution holds too few for a steady energy;
    - comb_revs: lags averaged into the synchronous estimate (whole, [1, 16]);
    - max_lag_revs: longest whole-revolution lag searched for the best-aligned ones (whole,
      [comb_revs, 32]);
    - ratio: excess non-synchronous rms over the force rms S that counts (1, [0, 100]);
    - min_rms_n: excess non-synchronous rms that counts at least (N, [0, 1e6]);
    - noise_n: the sensor's noise σ per sample (N, [0, 1e6]), whose share is subtracted (the
      dynamometer's ``noise_n``);
    - hold_revs: how long the condition must hold beyond the comb's memory, lag + the window, to trip
      (rev, [0, 1000]);
    - clear_revs: how long E must stay below clear_fraction × the threshold to clear (rev, [0, 1000]);
    - clear_fraction: the clearing level (1, (0, 1]);
    - level_ratio: samples whose lagged energy is below this fraction of the present one count neither
      way (1, [0, 1]);
    - speed_jump: a relative speed change from one sample to the next that restarts the comb (1, (0, 1]);
    - min_rpm: lowest speed judged (1/min, [10, 1e6]; sizes the history)."""

    window_revs: float = 1.0
    window_min_samples: int = 30
    comb_revs: int = 1
    max_lag_revs: int = 4
    ratio: float = 0.2
    min_rms_n: float = 1.0
    noise_n: float = 0.5
    hold_revs: float = 1.0
    clear_revs: float = 5.0
    clear_fraction: float = 0.7
    level_ratio: float = 0.25
    speed_jump: float = 0.005
    min_rpm: float = 500.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{f.name} must be a number, got {v!r}")
        for name in ("comb_revs", "max_lag_revs", "window_min_samples"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"{name} must be a whole number, got {getattr(self, name)!r}")
        _check("window_revs", self.window_revs, 1.0, 100.0, "rev")
        _check("window_min_samples", self.window_min_samples, 1, 10000, "samples")
        _check("comb_revs", self.comb_revs, 1, 16, "rev")
        if not self.comb_revs <= self.max_lag_revs <= 32:
            raise ValueError(f"max_lag_revs must lie in [comb_revs = {self.comb_revs}, 32] rev, "
                             f"got {self.max_lag_revs!r}")  # fmt: skip
        _check("ratio", self.ratio, 0.0, 100.0, "")
        _check("min_rms_n", self.min_rms_n, 0.0, 1e6, "N")
        _check("noise_n", self.noise_n, 0.0, 1e6, "N")
        _check("hold_revs", self.hold_revs, 0.0, 1000.0, "rev")
        _check("clear_revs", self.clear_revs, 0.0, 1000.0, "rev")
        _check("clear_fraction", self.clear_fraction, 0.0, 1.0, "", lo_open=True)
        _check("level_ratio", self.level_ratio, 0.0, 1.0, "")
        _check("speed_jump", self.speed_jump, 0.0, 1.0, "", lo_open=True)
        _check("min_rpm", self.min_rpm, 10.0, 1e6, "1/min")


# what a detected chatter does besides its alarm: nothing more, the spindle speed moved to the nearest
# stable pocket of the lobes, or the width of cut reduced through the slide
CHATTER_REACTIONS = ("message", "spindle_speed", "width_of_cut")
SETTINGS_KEYS = ("detect", "reaction", "rpm_min", "rpm_max", "margin", "width_factor")


@dataclass(frozen=True)
class ChatterSettings:
    """Chatter detection in a run and the reaction to it (scenario table ``[chatter]``).

    - detect: run the detector on the measured feed and feed-normal force (the scenario's default: on
      with ``[machine.structure]``, off without);
    - reaction: one of :data:`CHATTER_REACTIONS`; ``spindle_speed`` needs the structure (the lobes);
    - rpm_min, rpm_max: the speeds ``spindle_speed`` may choose (1/min, within the machine's [600,
      30 000], rpm_min < rpm_max);
    - margin: the lobes' limit at the chosen speed must exceed the present depth by this factor (1, [1, 3]);
    - width_factor: ``width_of_cut`` reduces the width of cut to this fraction (1, (0, 1));
    - detector: the detector's parameters (:class:`ChatterParams`; its noise_n the dynamometer's)."""

    detect: bool = False
    reaction: str = "message"
    rpm_min: float = MIN_RPM
    rpm_max: float = MAX_RPM
    margin: float = 1.25
    width_factor: float = 0.7
    detector: ChatterParams = ChatterParams()

    def __post_init__(self) -> None:
        if not isinstance(self.detect, bool):
            raise ValueError(f"chatter.detect must be true or false, got {self.detect!r}")
        if self.reaction not in CHATTER_REACTIONS:
            raise ValueError(f"chatter.reaction must be one of {', '.join(CHATTER_REACTIONS)}, "
                             f"got {self.reaction!r}")  # fmt: skip
        for name in ("rpm_min", "rpm_max"):
            _check(f"chatter.{name}", getattr(self, name), MIN_RPM, MAX_RPM, "1/min")
        if not self.rpm_min < self.rpm_max:
            raise ValueError(f"chatter.rpm_min = {self.rpm_min:g} must lie below chatter.rpm_max = "
                             f"{self.rpm_max:g} 1/min")  # fmt: skip
        _check("chatter.margin", self.margin, 1.0, 3.0, "")
        span = range_problem(self.width_factor, 0.0, 1.0, lo_open=True)
        if span is not None or self.width_factor == 1.0:
            raise ValueError(f"chatter.width_factor must lie in (0, 1), got {self.width_factor!r}")
        if not isinstance(self.detector, ChatterParams):
            raise ValueError("chatter.detector must be a ChatterParams")


def chatter_settings(table: object, *, structure: bool, noise_n: float) -> ChatterSettings:
    """The settings of a scenario's ``[chatter]`` table (None or absent: the defaults): its keys are
    :data:`SETTINGS_KEYS` and the fields of :class:`ChatterParams` (flat); ``structure``: the scenario
    has ``[machine.structure]`` (detection's default; ``spindle_speed`` needs it); ``noise_n``: the
    dynamometer's σ (N, the detector's default). ValueError naming the key ``chatter.…``."""
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise ValueError("[chatter] must be a table")
    params = {f.name for f in fields(ChatterParams)}
    unknown = sorted(set(table) - set(SETTINGS_KEYS) - params)
    if unknown:
        known = ", ".join((*SETTINGS_KEYS, *sorted(params)))
        raise ValueError(f"[chatter] unknown key '{unknown[0]}'; known: {known}")
    given = {k: v for k, v in table.items() if k in params}
    given.setdefault("noise_n", noise_n)
    try:
        detector = ChatterParams(**given)
    except ValueError as exc:
        raise ValueError(f"chatter.{exc}") from None
    own = {k: v for k, v in table.items() if k in SETTINGS_KEYS}
    own.setdefault("detect", structure)
    settings = ChatterSettings(**own, detector=detector)
    if settings.reaction == "spindle_speed" and not structure:
        raise ValueError("chatter.reaction = 'spindle_speed' needs [machine.structure]: the lobes it moves "
                         "the speed by are those of the tool point's modes")  # fmt: skip
    return settings
