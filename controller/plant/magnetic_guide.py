"""The magnetic guide as it is built: the magnet pair (:mod:`controller.plant.magnet_pair`), the slide's
mass, the amplifier's limits and the guide's own position loop (:mod:`controller.plant.guide_design`).

Per sample ts (positions in µm at the interface, SI inside):

1. the clamped command enters a transport delay of d − 1 samples (the loop's own lag is the d-th);
2. the position controller sets the control current from the slide's position and velocity at the
   sample's start, ic = Kp·(r − y) − Kd·v − (i0/g0)·r;
3. the amplifier: each coil's current goes to i0 ± ic as far as its voltage allows in one sample,
   L(g)·di/dt = V − R·i + i·L(g)·ġ/g (the coil's flux L(g)·i changes with its gap g too), |V| ≤
   max_voltage_v, and stays in [0, max_current_a] (a magnet only pulls); the current loop settling well
   inside the sample, the current is held over it;
4. the slide, m·ÿ = F(y, i+, i−) + F_load with the magnet force in full (not linearised) and the cut's
   force on the slide over the last interval, one classical Runge–Kutta step over ts (the fastest motion
   inside a sample with the current held, √(k_s/m) = 271 rad/s by default, is 0.054 rad a sample: the
   step's error is ~1e-9 of the motion), its interval mean integrated alongside;
5. retainer bearings stop the slide at ±RETAINER_FRACTION of the gap (an overloaded or saturated loop
   would otherwise pull the slide onto a magnet).

The slide-stuck fault freezes the slide where it is. At rest under a constant load the slide yields by
F/(k_i·Kp − k_s) from its command (:meth:`MagnetPairGuide.preload` finds the exact rest point).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from typing import Final

from ..params import GuideParams
from ..supervision.safety import safe_command
from .delay import DelayLine
from .guide import Guide, LinearGuide
from .guide_design import GuideLoop, design_loop
from .magnet_pair import MagnetPair

RETAINER_FRACTION: Final = 0.5  # the retainer bearings' clearance, a fraction of the nominal gap
PRELOAD_ITERATIONS: Final = 30


def make_guide(params: GuideParams, ts_s: float) -> Guide:
    """The guide ``params.model`` names: ``linear`` or ``magnetic``."""
    if params.model == "magnetic":
        return MagnetPairGuide(params, ts_s)
    return LinearGuide(params, ts_s)


class MagnetPairGuide(Guide):
    """The magnetic guide of the module docstring; ``loop``: its position loop (default: designed from
    ``params``, :func:`controller.plant.guide_design.design_loop`)."""

    def __init__(self, params: GuideParams, ts_s: float, loop: GuideLoop | None = None) -> None:
        super().__init__(params, ts_s)
        self.loop = design_loop(params, ts_s) if loop is None else loop
        self.pair = MagnetPair(params)
        # per-sample copies (the parameters and the loop are plain-Python objects)
        lp = self.loop
        self._kp, self._kd, self._rest = lp.kp_a_m, lp.kd_a_s_m, lp.rest_a_m
        self._stiffness = lp.stiffness_n_m
        self._i0 = params.bias_current_a
        self._imax = params.max_current_a
        self._vmax = params.max_voltage_v
        self._r_ohm = params.coil_resistance_ohm
        self._g0 = self.pair.gap0_m
        self._k = self.pair.k_n_m2_a2
        self._lg = self.pair.inductance_l_m
        self._inv_m = 1.0 / params.mass_kg
        self._h = ts_s
        self._retainer_m = RETAINER_FRACTION * self._g0
        self._delay = DelayLine(lp.transport_steps)
        self._y = 0.0  # m
        self._v = 0.0  # m/s
        self.reset()

    @property
    def velocity_m_s(self) -> float:
        return self._v

    def reset(self, position_um: float = 0.0) -> None:
        y = position_um * 1e-6
        self._y = y
        self._v = 0.0
        self.position_um = position_um
        self.command_um = position_um
        self._delay.reset(position_um)
        rest = self.pair.rest_current_a(y)
        self.coil_plus_a = self._i0 + rest
        self.coil_minus_a = self._i0 - rest

    def preload(self, load_n: float) -> None:
        """The exact rest point under ``load_n`` (Newton's method on the magnet force with the loop's
        current at rest, ic = Kp·(r − y) − (i0/g0)·r); currents within the amplifier's range."""
        pair = self.pair
        r = self.command_um * 1e-6
        y = r + load_n / self._stiffness
        ic = 0.0
        for _ in range(PRELOAD_ITERATIONS):
            ic = self._kp * (r - y) - self._rest * r
            f = pair.force_n(y, ic) + load_n
            df = pair.stiffness_n_m(y, ic) - self._kp * pair.current_gain_n_a(y, ic)
            dy = -f / df
            y += dy
            if abs(dy) < 1e-16:
                break
        ic = self._kp * (r - y) - self._rest * r
        self._y = y
        self._v = 0.0
        self.position_um = y * 1e6
        self.coil_plus_a = self._i0 + ic
        self.coil_minus_a = self._i0 - ic

    def _coil(self, last_a: float, want_a: float, gap_m: float, gap_rate_m_s: float) -> float:
        """The current one sample on from ``last_a`` towards ``want_a`` as the amplifier can drive it."""
        h = self._h
        lg = self._lg
        motional = last_a * gap_rate_m_s / gap_m  # i·ġ/g: the flux's change with the gap
        drop = self._r_ohm * last_a
        up = last_a + h * ((self._vmax - drop) * gap_m / lg + motional)
        down = last_a + h * ((-self._vmax - drop) * gap_m / lg + motional)
        i = want_a if want_a < up else up
        i = i if i > down else down
        imax = self._imax
        return 0.0 if i < 0.0 else imax if i > imax else i

    def _accel(self, y: float, plus_a: float, minus_a: float, load_n: float) -> float:
        a = plus_a / (self._g0 - y)
        b = minus_a / (self._g0 + y)
        return (self._k * (a * a - b * b) + load_n) * self._inv_m

    def step(self, command_um: float, load_n: float = 0.0) -> float:
        c = safe_command(command_um, self.command_um, self._travel_um)
        self.command_um = c
        r = self._delay.push(c) * 1e-6
        y = self._y
        if self.stuck:
            return y * 1e6
        v = self._v
        ic = self._kp * (r - y) - self._kd * v - self._rest * r
        g0 = self._g0
        i0 = self._i0
        ip = self._coil(self.coil_plus_a, i0 + ic, g0 - y, -v)
        im = self._coil(self.coil_minus_a, i0 - ic, g0 + y, v)
        self.coil_plus_a = ip
        self.coil_minus_a = im
        h = self._h
        hh = 0.5 * h
        f1 = self._accel(y, ip, im, load_n)
        v2 = v + hh * f1
        f2 = self._accel(y + hh * v, ip, im, load_n)
        v3 = v + hh * f2
        f3 = self._accel(y + hh * v2, ip, im, load_n)
        v4 = v + h * f3
        f4 = self._accel(y + h * v3, ip, im, load_n)
        h6 = h / 6.0
        y_new = y + h6 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v_new = v + h6 * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
        mean = y + h6 * (v + v2 + v3)
        lim = self._retainer_m
        if y_new > lim or y_new < -lim:  # on the retainer bearing: it stops there
            y_new = lim if y_new > lim else -lim
            v_new = 0.0
            mean = lim if mean > lim else -lim if mean < -lim else mean
        self._y = y_new
        self._v = v_new
        self.position_um = y_new * 1e6
        return mean * 1e6
