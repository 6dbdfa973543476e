"""Parameters of the machine and of its supervision: frozen dataclasses, validated on entry.

Kept apart from the per-sample modules that use them because those are compiled (setup.py) and a
compiled class checks the annotated type of each field before ``__post_init__`` runs: here a wrong
value is reported the way the docstrings promise, naming the field and the allowed range. Units are
in the names (µm, mm, s, N); positions + towards the material.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any


@dataclass(frozen=True)
class CuttingParams:
    """Cutter and material. Lengths in mm; K_tc, K_rc in N/mm²; K_te, K_re in N/mm (Al7075-T6).

    runout_um, runout_phase_deg: radial runout of the cutter (µm, ≥ 0) and its phase (degrees): tooth j,
    which trails tooth 0 by j pitches, has the radius R + runout·cos(phase − j·360°/teeth); see
    :mod:`controller.plant.cutting` for the chip it cuts. 0 (the default) is a true-running cutter.
    """

    diameter_mm: float = 10.0
    teeth: int = 2
    up_milling: bool = True
    ktc_n_mm2: float = 767.0
    krc_n_mm2: float = 168.8
    kte_n_mm: float = 27.7
    kre_n_mm: float = 26.6
    runout_um: float = 0.0
    runout_phase_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (self.diameter_mm > 0):
            raise ValueError(f"diameter_mm must be > 0, got {self.diameter_mm}")
        if not (isinstance(self.teeth, int) and 1 <= self.teeth <= 16):
            raise ValueError(f"teeth must be a whole number in [1, 16], got {self.teeth}")
        for name in ("ktc_n_mm2", "krc_n_mm2", "kte_n_mm", "kre_n_mm"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and ≥ 0, got {v}")
        for name, (lo, hi) in RUNOUT_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi)
            if problem is not None:
                raise ValueError(f"{name} = {v!r} is not allowed: {problem}")
            object.__setattr__(self, name, float(v))


# field -> (min, max) of the runout (scenario table [machine.cutting]). The chip model handles a tooth
# that leaves the cut at any feed, so the bound is the model's other assumption: every tooth enters and
# leaves at the nominal cutter's angles, which needs the runout small against the width of cut (0.2-0.4
# mm in the built-in scenarios); 50 µm is a badly clamped tool.
RUNOUT_RANGES: dict[str, tuple[float, float]] = {
    "runout_um": (0.0, 50.0),
    "runout_phase_deg": (-360.0, 360.0),
}


GUIDE_MODELS = ("linear", "magnetic")
# field -> (min, max) of the magnetic guide's physics (scenario table [machine.guide]; read with model =
# "magnetic", checked always); coil_turns is a whole number
GUIDE_RANGES: dict[str, tuple[float, float]] = {
    "mass_kg": (0.1, 1000.0),
    "bias_current_a": (0.01, 100.0),
    "max_current_a": (0.01, 100.0),
    "max_voltage_v": (1.0, 10_000.0),
    "coil_resistance_ohm": (0.0, 100.0),
    "coil_turns": (1, 10_000),
    "pole_area_mm2": (1.0, 100_000.0),
}


@dataclass(frozen=True)
class GuideParams:
    """tau_mag_s: time constant of the position loop; dead_time_s: transport delay (rounded to samples);
    travel_um: safety limit of the command, ±; air_gap_um: nominal gap at each magnet (slide centred).

    model: ``linear`` (the first order + dead time above, eq. 1) or ``magnetic`` (the magnet pair with
    its own position loop, :mod:`controller.plant.magnetic_guide`, whose small-signal response at the
    centre is that first order + dead time). The magnetic guide's physics, per side of the slide (four
    magnets, each a U-core with two pole faces, driven alike): mass_kg, the slide's moving mass in y;
    bias_current_a, the current in every coil with the slide centred; coil_turns, pole_area_mm2 (one
    pole face); max_current_a, max_voltage_v, the amplifier's limits per coil (currents lie in [0, max]:
    a magnet only pulls); coil_resistance_ohm. The bias must hold the slide at the travel limit:
    bias·(1 + travel/air_gap) ≤ max_current_a (the equilibrium current of the far magnet there), and the
    amplifier must drive its current limit through the coil: coil_resistance_ohm·max_current_a <
    max_voltage_v."""

    tau_mag_s: float = 0.005
    dead_time_s: float = 0.001
    travel_um: float = 200.0
    air_gap_um: float = 700.0
    model: str = "linear"
    mass_kg: float = 50.0
    bias_current_a: float = 2.0
    max_current_a: float = 4.0
    max_voltage_v: float = 100.0
    coil_resistance_ohm: float = 0.5
    coil_turns: int = 250
    pole_area_mm2: float = 1000.0

    def __post_init__(self) -> None:
        if not (self.tau_mag_s > 0 and math.isfinite(self.tau_mag_s)):
            raise ValueError(f"tau_mag_s must be > 0, got {self.tau_mag_s}")
        if not (0 <= self.dead_time_s <= 0.05):
            raise ValueError(f"dead_time_s must lie in [0, 0.05], got {self.dead_time_s}")
        if not (0 < self.travel_um <= 200.0):
            raise ValueError(f"travel_um must lie in (0, 200], got {self.travel_um}")
        if not (2 * self.travel_um < self.air_gap_um):
            raise ValueError("the travel must fit inside the air gap")
        if self.model not in GUIDE_MODELS:
            raise ValueError(f"model = {self.model!r} is not allowed: one of {', '.join(GUIDE_MODELS)}")
        for name, (lo, hi) in GUIDE_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi, integer=name == "coil_turns")
            if problem is not None:
                raise ValueError(f"{name} = {v!r} is not allowed: {problem}")
            object.__setattr__(self, name, int(v) if name == "coil_turns" else float(v))
        i_max = self.max_current_a
        if self.bias_current_a > i_max:
            raise ValueError(f"bias_current_a = {self.bias_current_a!r} is not allowed: above the "
                             f"amplifier's limit max_current_a = {i_max:g} A")  # fmt: skip
        hold_a = i_max / (1.0 + self.travel_um / self.air_gap_um)
        if self.bias_current_a > hold_a:
            raise ValueError(f"bias_current_a = {self.bias_current_a!r} is not allowed: at most "
                             f"{hold_a:.4g} A, max_current_a/(1 + travel_um/air_gap_um) (the far magnet's "
                             f"current holding the slide at the travel limit)")  # fmt: skip
        if not self.coil_resistance_ohm * i_max < self.max_voltage_v:
            raise ValueError(f"max_voltage_v = {self.max_voltage_v!r} is not allowed: it must exceed "
                             f"coil_resistance_ohm·max_current_a = {self.coil_resistance_ohm * i_max:g} V "
                             f"(the amplifier drives its current limit through the coil)")  # fmt: skip


@dataclass(frozen=True)
class DynamometerParams:
    """noise_n: standard deviation per channel and sample (N); bandwidth_hz: 0 means ideal."""

    noise_n: float = 0.5
    bandwidth_hz: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.noise_n) and self.noise_n >= 0):
            raise ValueError(f"noise_n must be finite and ≥ 0, got {self.noise_n}")
        if not (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz >= 0):
            raise ValueError(f"bandwidth_hz must be finite and ≥ 0, got {self.bandwidth_hz}")


MIN_RPM = 600.0  # sets the revolution-mean buffer: 500 samples at 5 kHz
MAX_RPM = 30000.0


@dataclass(frozen=True)
class OperatingPoint:
    """Spindle speed (rpm), feed velocity along the path (mm/s), nominal width of cut with the slide
    centred (mm) and the path position where the run starts (mm)."""

    spindle_rpm: float = 6000.0
    feed_mm_s: float = 10.0
    ae0_mm: float = 0.2
    x_start_mm: float = 80.0

    def __post_init__(self) -> None:
        check_rpm(self.spindle_rpm)
        check_feed(self.feed_mm_s)
        if not (0.0 < self.ae0_mm <= 10.0):
            raise ValueError(f"ae0_mm must lie in (0, 10], got {self.ae0_mm}")
        if not math.isfinite(self.x_start_mm):
            raise ValueError("x_start_mm must be finite")


def check_rpm(rpm: float) -> float:
    if not (MIN_RPM <= rpm <= MAX_RPM):
        raise ValueError(f"spindle_rpm must lie in [{MIN_RPM:g}, {MAX_RPM:g}], got {rpm}")
    return float(rpm)


def check_feed(feed: float) -> float:
    if not (0.0 <= feed <= 200.0):
        raise ValueError(f"feed_mm_s must lie in [0, 200], got {feed}")
    return float(feed)


STANDARD_GRAVITY_MM_S2 = 9806.65

# field -> (min, max) of the conventional axis (scenario table [machine.axis])
AXIS_RANGES: dict[str, tuple[float, float]] = {
    "kv_1_s": (0.1, 1000.0),
    "latency_s": (0.0, 0.1),
    "v_max_mm_s": (0.001, 1000.0),
    "a_max_g": (0.001, 100.0),
    "travel_um": (1.0, 100_000.0),
}


@dataclass(frozen=True)
class AxisParams:
    """The conventional Y axis under the slide carrier (coarse stage; positions in µm, + towards the
    material). kv_1_s: gain of its first-order position loop (1/s); latency_s: CNC command latency
    (rounded to samples); v_max_mm_s, a_max_g: velocity (mm/s) and acceleration (g = 9.80665 m/s²)
    limits; travel_um: position limit ± of its offset from the NC path. The acceleration must cover
    the loop's own braking, a_max ≥ kv·v_max, so that the axis never overshoots its command."""

    kv_1_s: float = 30.0
    latency_s: float = 0.004
    v_max_mm_s: float = 2.0
    a_max_g: float = 4.0
    travel_um: float = 2000.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in AXIS_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi)
            if problem is not None:
                raise ValueError(f"{name} = {v!r} is not allowed: {problem}")
            object.__setattr__(self, name, float(v))
        if self.a_max_g * STANDARD_GRAVITY_MM_S2 < self.kv_1_s * self.v_max_mm_s:
            least = self.kv_1_s * self.v_max_mm_s / STANDARD_GRAVITY_MM_S2
            raise ValueError(f"a_max_g = {self.a_max_g!r} is not allowed: at least kv_1_s·v_max_mm_s "
                             f"= {least:.4g} g (the position loop's braking)")  # fmt: skip

    @property
    def v_max_um_s(self) -> float:
        return self.v_max_mm_s * 1e3

    @property
    def a_max_um_s2(self) -> float:
        return self.a_max_g * STANDARD_GRAVITY_MM_S2 * 1e3


# field -> (min, max) of the tool wear (scenario table [machine.wear])
WEAR_RANGES: dict[str, tuple[float, float]] = {
    "vb0_mm": (0.0, 1.0),
    "rate_mm": (0.0, 100.0),
    "exponent": (0.05, 2.0),
    "kte_per_vb_n_mm2": (0.0, 10_000.0),
    "kre_per_vb_n_mm2": (0.0, 10_000.0),
}


@dataclass(frozen=True)
class WearParams:
    """Flank wear of the cutter along the cut (scenario table ``[machine.wear]``; off by default).

    The wear land grows with the cut length L (m of feed path with the tool in the material, counted from
    the start of the run): VB(L) = vb0_mm + rate_mm·L^exponent (mm), the empirical power law fitted to
    the initial and steady regions of flank-wear curves (not the accelerating end of tool life). The land
    rubs on the machined surface: the edge coefficients grow linearly with it, K_te + kte_per_vb_n_mm2·VB
    and K_re + kre_per_vb_n_mm2·VB (N/mm), while K_tc, K_rc (the shearing of the chip) stay. The
    slopes are the mean contact stresses on the land (N/mm² = MPa): by default 250 MPa normal (radial,
    half the flow stress of Al7075: the pressure falls off along the land) and 0.4 of it as friction
    (tangential), an assumption to be fitted to measurements; they act only with rate_mm or vb0_mm > 0.
    """

    vb0_mm: float = 0.0
    rate_mm: float = 0.0
    exponent: float = 0.5
    kte_per_vb_n_mm2: float = 100.0
    kre_per_vb_n_mm2: float = 250.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in WEAR_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi)
            if problem is not None:
                raise ValueError(f"{name} = {v!r} is not allowed: {problem}")
            object.__setattr__(self, name, float(v))

    @property
    def active(self) -> bool:
        return self.vb0_mm > 0.0 or self.rate_mm > 0.0

    def vb_mm(self, cut_length_mm: float) -> float:
        """Flank wear land width (mm) after cut_length_mm (mm) of cut."""
        return self.vb0_mm + self.rate_mm * float((cut_length_mm * 1e-3) ** self.exponent)


@dataclass(frozen=True)
class MachineParams:
    ts_s: float = 0.0002
    guide: GuideParams = field(default_factory=GuideParams)
    axis: AxisParams = field(default_factory=AxisParams)
    cutting: CuttingParams = field(default_factory=CuttingParams)
    dynamometer: DynamometerParams = field(default_factory=DynamometerParams)
    wear: WearParams = field(default_factory=WearParams)

    def __post_init__(self) -> None:
        g = self.guide
        if g.model == "magnetic" and self.ts_s > 0 and round(g.dead_time_s / self.ts_s) < 1:
            raise ValueError(f"dead_time_s = {g.dead_time_s!r} is not allowed with model = magnetic: at "
                             f"least one sample, ts_s = {self.ts_s:g} s (the guide's own loop takes a sample "
                             f"of the dead time)")  # fmt: skip


REACTIONS = ("message", "feed_hold", "retract")


def range_problem(
    v: Any, lo: float, hi: float, *, integer: bool = False, lo_open: bool = False
) -> str | None:
    """None when ``v`` is a finite number (not a bool) in [lo, hi] ((lo, hi] if ``lo_open``), a whole one
    if ``integer``; else what is allowed, for the message ("a number in [lo, hi]", "[lo, hi]", "a whole
    number in …")."""
    span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if isinstance(v, bool) or not isinstance(v, int | float):
        return f"a number in {span}"
    if not (math.isfinite(v) and (lo < v if lo_open else lo <= v) and v <= hi):
        return span
    if integer and int(v) != v:
        return f"a whole number in {span}"
    return None


class SafetyError(ValueError):
    """A safety parameter outside its range; the message names the field."""


# field -> (min, max); every SafetyParams float field is range-checked
SAFETY_RANGES: dict[str, tuple[float, float]] = {
    "overload_limit_n": (0.1, 1000.0),
    "overload_hold_s": (0.0, 60.0),
    "overload_hard_n": (0.1, 2000.0),
    "stale_samples": (2, 100_000),
    "spike_n": (0.1, 1000.0),
    "stuck_um": (0.1, 400.0),
    "stuck_s": (0.001, 10.0),
    "breakage_frac": (0.0, 1.0),
    "breakage_min_n": (0.01, 1000.0),
    "breakage_s": (0.0, 10.0),
    "inclusion_rise": (0.01, 10.0),
    "inclusion_min_n": (0.01, 1000.0),
    "level_tau_s": (0.001, 10.0),
}


@dataclass(frozen=True)
class SafetyParams:
    """Overload protection and fault detection thresholds (scenario table ``[safety]``).

    overload_limit_n, overload_hold_s, overload_hard_n, overload_reaction: see :class:`OverloadMonitor`
    (defaults: 20 N for > 50 ms, 30 N at once, feed hold; the default cut peaks near 14.3 N with the
    slide at +200 µm on a 2.5 mm step, so only a fault or a bad set-point reaches them).
    stale_samples: a non-zero raw force pair repeated bit-identically for more than this many samples
    is a frozen signal (noise makes two real samples differ). spike_n: a raw sample that deviates by
    more than this (N, |ΔF_f, ΔF_fn|) from the same tooth position one revolution before *and* one
    revolution after is a spike. stuck_um, stuck_s: commanded and actual slide differ by more than
    stuck_um while the slide does not move, for longer than stuck_s. breakage_frac, breakage_min_n,
    breakage_s: the mean force falls below breakage_frac × its recent level (which was ≥ breakage_min_n)
    with the tool in the cut, for longer than breakage_s. inclusion_rise, inclusion_min_n: the mean force
    rises above (1 + inclusion_rise) × its recent level (≥ inclusion_min_n). level_tau_s: time constant
    of that "recent level" (an exponential mean of F).
    """

    overload_limit_n: float = 20.0
    overload_hold_s: float = 0.05
    overload_hard_n: float = 30.0
    overload_reaction: str = "feed_hold"
    stale_samples: int = 20
    spike_n: float = 15.0
    stuck_um: float = 20.0
    stuck_s: float = 0.02
    breakage_frac: float = 0.25
    breakage_min_n: float = 2.0
    breakage_s: float = 0.004
    inclusion_rise: float = 0.4
    inclusion_min_n: float = 2.0
    level_tau_s: float = 0.05

    def __post_init__(self) -> None:
        for name, (lo, hi) in SAFETY_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi, integer=name == "stale_samples")
            if problem is not None:
                raise SafetyError(f"{name} = {v!r} is not allowed: {problem}")
        object.__setattr__(self, "stale_samples", int(self.stale_samples))
        if self.overload_reaction not in REACTIONS:
            raise SafetyError(
                f"overload_reaction = {self.overload_reaction!r}: one of {', '.join(REACTIONS)}"
            )
        if not self.overload_hard_n >= self.overload_limit_n:
            raise SafetyError("overload_hard_n must be ≥ overload_limit_n")

    def replace(self, **changes: Any) -> SafetyParams:
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            name = sorted(unknown)[0]
            raise SafetyError(f"{name}: unknown key; known: {', '.join(f.name for f in fields(self))}")
        return SafetyParams(**{**asdict(self), **changes})

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


COORDINATION_MODES = ("slide", "hybrid", "hybrid+feed")
COORDINATION_RANGES: dict[str, tuple[float, float]] = {
    "recentre_rad_s": (0.01, 40.0),
    "allowance_um": (0.0, 100_000.0),
    "tolerance_um": (0.1, 10_000.0),
    "feed_min": (0.5, 1.0),
    "feed_max": (1.0, 1.5),
    "feed_rate_1_s": (0.01, 100.0),
}


class CoordinationError(ValueError):
    """A coordination parameter outside its range. ``field`` names it, ``allowed`` the range."""

    def __init__(self, field: str, value: Any, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is not allowed: {allowed}")


@dataclass(frozen=True)
class Coordination:
    """How the coarse Y axis and the fine slide share the radial tool position (scenario table
    ``[coordination]``; switchable live).

    mode: ``slide`` (the Y axis follows the NC path only: the paper's machine), ``hybrid`` (Y re-centres
    the slide), ``hybrid+feed`` (and the feed override is a third lever at the axis's limit).
    recentre_rad_s: bandwidth of the re-centring law, Y velocity = recentre_rad_s · slide position; well
    below the force loop's ωn. feedforward: subtract the axis motion, as it will arrive, from the slide
    command (the force loop does not see it). allowance_um: how far beyond the planned contour the tool
    may go (µm, the finishing allowance; the clamp of the force loop never exceeds it). tolerance_um:
    |produced − planned| above this triggers the deviation event of the NC block. feed_min, feed_max:
    range of the feed override (fractions of the programmed feed); feed_rate_1_s: its rate of change
    (fraction per s).
    """

    mode: str = "hybrid"
    recentre_rad_s: float = 4.0
    feedforward: bool = True
    allowance_um: float = 300.0
    tolerance_um: float = 20.0
    feed_min: float = 0.5
    feed_max: float = 1.5
    feed_rate_1_s: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in COORDINATION_MODES:
            raise CoordinationError("mode", self.mode, f"one of {', '.join(COORDINATION_MODES)}")
        for name, (lo, hi) in COORDINATION_RANGES.items():
            v = getattr(self, name)
            problem = range_problem(v, lo, hi)
            if problem is not None:
                raise CoordinationError(name, v, problem)
            object.__setattr__(self, name, float(v))
        if not isinstance(self.feedforward, bool):
            raise CoordinationError("feedforward", self.feedforward, "true or false")

    def replace(self, **changes: Any) -> Coordination:
        """A validated copy with some fields changed; unknown fields raise CoordinationError."""
        known = [f.name for f in fields(self)]
        unknown = set(changes) - set(known)
        if unknown:
            name = sorted(unknown)[0]
            raise CoordinationError(name, changes[name], f"unknown key; known: {', '.join(known)}")
        return Coordination(**{**asdict(self), **changes})

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
