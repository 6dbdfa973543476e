"""The differential magnet pair of the guide in y: force, its linearisation, the coils' inductance.

SI inside (m, A, N, H); y is the slide's position, + towards the material, 0 centred. The magnets on the
+y side pull the slide towards +y across the gap g0 − y, those on the −y side towards −y across g0 + y.
The coils carry the bias current i0 plus and minus the control current ic (differential driving):

    F(y, ic) = k·[(i0 + ic)²/(g0 − y)² − (i0 − ic)²/(g0 + y)²]        (N, + towards the material)

Each side has MAGNETS_PER_SIDE U-core magnets driven alike, each with two pole faces of area A and N
turns; with the iron's reluctance neglected, a magnet's flux is Φ = μ0·N·i·A/(2g), the field in each gap
B = μ0·N·i/(2g) and its pull 2·B²A/(2μ0) = μ0·N²·A·i²/(4g²): k = MAGNETS_PER_SIDE·μ0·N²·A/4. A coil's
inductance is L(g) = N·Φ/i = μ0·N²·A/(2g).

Linearised at (y, ic): the current gain k_i = ∂F/∂ic and the negative stiffness k_s = ∂F/∂y (> 0: the
force grows towards the nearer magnet, which the guide's position loop must overcome). The current that
holds the slide at rest at y without load is exactly ic = −i0·y/g0 (both gaps then carry the same field
i0/g0); there k_i = 4k·i0/(g0² − y²) and k_s = 4k·i0²/(g0·(g0² − y²)), both g0²/(g0² − y²) times
their values at the centre, 4k·i0/g0² and 4k·i0²/g0³, and always k_s/k_i = i0/g0.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

from ..params import GuideParams

MU0: Final = 4e-7 * math.pi  # vacuum permeability (H/m); the SI value to 1e-10
MAGNETS_PER_SIDE: Final = 4


class MagnetPair:
    """The pair of one guide's ``params`` (their units: µm, mm², A); methods in SI."""

    def __init__(self, params: GuideParams) -> None:
        self.gap0_m = params.air_gap_um * 1e-6
        self.bias_a = params.bias_current_a
        turns = float(params.coil_turns)
        area_m2 = params.pole_area_mm2 * 1e-6
        self.k_n_m2_a2 = MAGNETS_PER_SIDE * MU0 * turns * turns * area_m2 / 4.0
        self._l_m = MU0 * turns * turns * area_m2 / 2.0  # a coil's L·g (H·m)

    def force_of_currents(self, y_m: float, plus_a: float, minus_a: float) -> float:
        """F (N) with the +y side's coils at ``plus_a`` and the −y side's at ``minus_a``."""
        a = plus_a / (self.gap0_m - y_m)
        b = minus_a / (self.gap0_m + y_m)
        return self.k_n_m2_a2 * (a * a - b * b)

    def force_n(self, y_m: float, control_a: float) -> float:
        """F (N) at the control current ``control_a`` (coils at i0 ± ic)."""
        return self.force_of_currents(y_m, self.bias_a + control_a, self.bias_a - control_a)

    def current_gain_n_a(self, y_m: float, control_a: float) -> float:
        """k_i = ∂F/∂ic at (y, ic) (N/A)."""
        g0, i0 = self.gap0_m, self.bias_a
        ga, gb = g0 - y_m, g0 + y_m
        return 2.0 * self.k_n_m2_a2 * ((i0 + control_a) / (ga * ga) + (i0 - control_a) / (gb * gb))

    def stiffness_n_m(self, y_m: float, control_a: float) -> float:
        """k_s = ∂F/∂y at (y, ic) (N/m; > 0 is the negative stiffness of the pair)."""
        g0, i0 = self.gap0_m, self.bias_a
        ga, gb = g0 - y_m, g0 + y_m
        a, b = i0 + control_a, i0 - control_a
        return 2.0 * self.k_n_m2_a2 * (a * a / (ga * ga * ga) + b * b / (gb * gb * gb))

    def rest_current_a(self, y_m: float) -> float:
        """The control current that holds the slide at rest at y without load (A): −i0·y/g0."""
        return -self.bias_a * y_m / self.gap0_m

    def inductance_h(self, gap_m: float) -> float:
        """A coil's inductance across the gap ``gap_m`` (H)."""
        return self._l_m / gap_m

    @property
    def inductance_l_m(self) -> float:
        """L·g of a coil (H·m): its inductance is this over the gap."""
        return self._l_m
