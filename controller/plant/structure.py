"""Modal structure of the tool point: modes per direction and their receptance (FRF).

Directions as everywhere in the core: X along the feed, Y radial (feed-normal). Each direction carries
zero or more independent modes; a mode is a single-degree-of-freedom oscillator
m ẍ + 2ζ√(km) ẋ + k x = F with natural frequency f_n (Hz), damping ratio ζ (1) and modal stiffness
k (N/m), its modal mass m = k/ω_n² (kg, ω_n = 2π f_n). The receptance of a mode is

    G(iω) = 1 / (k (1 − r² + 2iζr)),  r = ω/ω_n   (m/N),

and a direction's receptance is the sum over its modes (the modes act in parallel on the same point).
A positive force gives a positive displacement in the same direction.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

DIRECTIONS = ("x", "y")
MODE_KEYS = ("frequency_hz", "damping", "stiffness_n_m", "mass_kg")
DEFAULT_SUBSTEPS = 8  # 25 µs at the 200 µs sample: 43 sub-steps per period of a 922 Hz mode
MAX_SUBSTEPS = 64


@dataclass(frozen=True)
class Mode:
    """One mode: natural frequency (Hz), damping ratio (1, in [0, 1)), modal stiffness (N/m)."""

    frequency_hz: float
    damping: float
    stiffness_n_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0.0):
            raise ValueError(f"frequency_hz must be a finite number > 0 Hz, got {self.frequency_hz}")
        if not (math.isfinite(self.damping) and 0.0 <= self.damping < 1.0):
            raise ValueError(f"damping must be a ratio in [0, 1), got {self.damping}")
        if not (math.isfinite(self.stiffness_n_m) and self.stiffness_n_m > 0.0):
            raise ValueError(f"stiffness_n_m must be a finite number > 0 N/m, got {self.stiffness_n_m}")

    @classmethod
    def from_mass(cls, frequency_hz: float, damping: float, mass_kg: float) -> Mode:
        """The mode of modal mass mass_kg (kg): k = m ω_n²."""
        if not (math.isfinite(mass_kg) and mass_kg > 0.0):
            raise ValueError(f"mass_kg must be a finite number > 0 kg, got {mass_kg}")
        omega = 2.0 * math.pi * frequency_hz
        return cls(frequency_hz, damping, mass_kg * omega * omega)

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.frequency_hz

    @property
    def mass_kg(self) -> float:
        return self.stiffness_n_m / self.omega_rad_s**2

    def zoh(self, dt_s: float) -> tuple[float, float, float, float, float, float]:
        """The exact step of the mode over dt_s (s) with the force held over it (zero-order hold):
        (a11, a12, a21, a22, b1, b2) with x' = a11 x + a12 v + b1 F, v' = a21 x + a22 v + b2 F (x in m,
        v in m/s, F in N). The closed form of the matrix exponential of the underdamped oscillator
        (σ = ζω_n, ω_d = ω_n√(1 − ζ²)); the held force shifts the rest position to F/k, so
        b1 = (1 − a11)/k and b2 = −a21/k."""
        w = self.omega_rad_s
        sigma = self.damping * w
        wd = w * math.sqrt(1.0 - self.damping * self.damping)
        decay = math.exp(-sigma * dt_s)
        c, s = math.cos(wd * dt_s), math.sin(wd * dt_s)
        a11 = decay * (c + sigma / wd * s)
        a12 = decay * s / wd
        a21 = -decay * w * w / wd * s
        a22 = decay * (c - sigma / wd * s)
        k = self.stiffness_n_m
        # 1 − a11 without the cancellation of 1 − decay·cos (a11 → 1 for a short step)
        half = math.sin(0.5 * wd * dt_s)
        one_minus_a11 = -math.expm1(-sigma * dt_s) + decay * (2.0 * half * half - sigma / wd * s)
        return a11, a12, a21, a22, one_minus_a11 / k, -a21 / k

    def frf(self, omega_rad_s: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """Receptance G(iω) (m/N) at angular frequencies omega_rad_s (rad/s)."""
        r = np.asarray(omega_rad_s, dtype=float) / self.omega_rad_s
        g: npt.NDArray[np.complex128] = 1.0 / (self.stiffness_n_m * (1.0 - r * r + 2j * self.damping * r))
        return g


@dataclass(frozen=True)
class ModalStructure:
    """Modes of the X (feed) and Y (feed-normal) directions; at least one mode in all. substeps: the
    machine model integrates the modes in this many sub-steps of each sample (whole, in [1, 64];
    :mod:`controller.plant.vibration`)."""

    x: tuple[Mode, ...] = ()
    y: tuple[Mode, ...] = ()
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self) -> None:
        for name in DIRECTIONS:
            modes = getattr(self, name)
            if not (isinstance(modes, tuple) and all(isinstance(m, Mode) for m in modes)):
                raise ValueError(f"{name} must be a tuple of Mode")
        if not (self.x or self.y):
            raise ValueError("the structure needs at least one mode (in x or y)")
        n = self.substeps
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_SUBSTEPS:
            raise ValueError(f"substeps must be a whole number in [1, {MAX_SUBSTEPS}], got {n!r}")

    def modes(self) -> list[tuple[str, Mode]]:
        """Every mode with its direction, X modes first."""
        return [("x", m) for m in self.x] + [("y", m) for m in self.y]

    def frf(self, direction: str, omega_rad_s: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """Receptance (m/N) of one direction ('x' or 'y'): the sum over its modes; 0 without modes."""
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be 'x' or 'y', got {direction!r}")
        w = np.asarray(omega_rad_s, dtype=float)
        g: npt.NDArray[np.complex128] = np.zeros(w.shape, dtype=complex)
        for mode in getattr(self, direction):
            g = g + mode.frf(w)
        return g

    def check_substep(self, dt_s: float, *, where: str = "machine.structure") -> None:
        """Raise ValueError naming the mode's key when a mode lies at or above the Nyquist frequency
        1/(2 dt_s) of a time-domain sub-step dt_s (s)."""
        nyquist_hz = 0.5 / dt_s
        for direction in DIRECTIONS:
            for i, mode in enumerate(getattr(self, direction)):
                if mode.frequency_hz >= nyquist_hz:
                    raise ValueError(f"{where}.{direction}[{i}].frequency_hz = {mode.frequency_hz} Hz lies "
                                     f"above the Nyquist frequency {nyquist_hz:.1f} Hz of the {dt_s:g} s "
                                     "sub-step")  # fmt: skip


def _mode(d: Any, where: str) -> Mode:
    if not isinstance(d, Mapping):
        raise ValueError(f"{where} must be a table with frequency_hz, damping and stiffness_n_m or mass_kg")
    unknown = sorted(set(d) - set(MODE_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key '{unknown[0]}' (allowed: {', '.join(MODE_KEYS)})")
    for key in ("frequency_hz", "damping"):
        if key not in d:
            raise ValueError(f"{where}.{key} is missing")
    if ("stiffness_n_m" in d) == ("mass_kg" in d):
        raise ValueError(f"{where} needs exactly one of stiffness_n_m and mass_kg")
    values = {}
    for key, v in d.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{where}.{key} must be a number, got {v!r}")
        values[key] = float(v)
    try:
        if "mass_kg" in values:
            return Mode.from_mass(values["frequency_hz"], values["damping"], values["mass_kg"])
        return Mode(values["frequency_hz"], values["damping"], values["stiffness_n_m"])
    except ValueError as exc:
        key = str(exc).split(" ", 1)[0]
        raise ValueError(f"{where}.{key}{str(exc)[len(key) :]}") from None


def structure_from_dict(d: Any, where: str = "machine.structure") -> ModalStructure:
    """The structure of a scenario table: ``x`` and ``y`` are arrays of tables, each with
    ``frequency_hz`` (Hz), ``damping`` (1) and ``stiffness_n_m`` (N/m) or ``mass_kg`` (kg); ``substeps``
    (optional) the machine model's sub-steps per sample.
    Errors name the key, e.g. ``machine.structure.y[0].damping must be a ratio in [0, 1), got -0.1``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where} must be a table with arrays of modes x and y")
    unknown = sorted(set(d) - {*DIRECTIONS, "substeps"})
    if unknown:
        raise ValueError(f"{where}: unknown key '{unknown[0]}' (allowed: x, y, substeps)")
    substeps = d.get("substeps", DEFAULT_SUBSTEPS)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= MAX_SUBSTEPS:
        raise ValueError(f"{where}.substeps must be a whole number in [1, {MAX_SUBSTEPS}], got {substeps!r}")
    modes: dict[str, tuple[Mode, ...]] = {}
    for direction in DIRECTIONS:
        entries = d.get(direction, [])
        if not isinstance(entries, Iterable) or isinstance(entries, str | Mapping):
            raise ValueError(f"{where}.{direction} must be an array of tables")
        modes[direction] = tuple(_mode(e, f"{where}.{direction}[{i}]") for i, e in enumerate(entries))
    if not (modes["x"] or modes["y"]):
        raise ValueError(f"{where} needs at least one mode in {where}.x or {where}.y")
    return ModalStructure(x=modes["x"], y=modes["y"], substeps=substeps)
