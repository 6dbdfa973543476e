"""The tool point's vibration in the cut: the modes of ``[machine.structure]`` driven by the cutting force,
the regenerative chip, and the surface the vibrating tool leaves (surface location error).

Each sample of ts_s is cut in ``substeps`` sub-steps dt = ts_s/substeps. Per sub-step:

1. the tool point's displacement q = (x, y) at the sub-step's middle (each mode's position extrapolated
   with its velocity: a force held from the sub-step's start would lag by dt/2 and act as a negative
   damping, see :mod:`controller.analysis.regenerative`);
2. the same one tooth period τ = 60/(nN) back, from the history of those middles: τ follows the spindle
   speed and is in general no whole number of sub-steps, so the 4-point Lagrange polynomial interpolates
   (exact at whole numbers, e.g. 200 sub-steps at 6000 rpm with two teeth; its weights change only with
   the speed);
3. the force over the sub-step's cutter rotation in closed form (:meth:`ForceModel.chip_integral`) with
   the chip h = (f_z + Δx) sin φ + Δy cos φ, Δq = q(t) − q(t − τ) (the surface the previous tooth left),
   and the engagement of the width of cut the tool point reaches, a_e + s·y (s = +1 in up milling, where
   the material lies at +Y, −1 in down milling): the interval mean of the sample is the sum over its
   sub-steps, so the dynamometer still sees exact interval means, no point samples;
4. every mode advanced exactly over dt with that sub-step's mean force held (zero-order hold,
   :meth:`controller.plant.structure.Mode.zoh`: the closed form of the matrix exponential, exact for any
   dt; the sub-steps are what resolve the coupling of force and vibration, whose phase sets the
   stability, not the modes' own response).

The force on the tool (F_x, F_y) = (F_f, F_fn) deflects it: q = G F, so the static deflection is F/k
(away from the material, F_fn < 0 in up milling). A mode at or above the Nyquist frequency 1/(2 dt) of
the sub-step is refused, and so is a tooth period shorter than three sub-steps (the interpolation needs
the history on both sides).

The wall is generated where a tooth points into the material, normal to it (φ = 0 in up milling, π in
down milling): the radial deflection s·y at the instants a tooth passes there is the surface location
error of the wall it cuts, held until the next tooth (``surface_um``; the machine adds it to the tool's
radial position in the produced surface).

Cost per sample: ``substeps`` × (the modes' 6 multiply-adds each, two 4-point interpolations, and the
closed-form chip integral with an arccos for the engagement when a tooth is in the cut).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

from ..params import MIN_RPM, CuttingParams
from .cutting import TWO_PI, ForceModel
from .structure import ModalStructure

_ACOS: Final = math.acos  # bound once (machine.py says why)
_FMOD: Final = math.fmod
MIN_DELAY_SUBSTEPS: Final = 3.0  # the interpolation's stencil: two history samples on either side
_WHOLE: Final = 1e-9  # a delay within this of a whole number of sub-steps is that number


def check_structure(structure: ModalStructure, cutting: CuttingParams, ts_s: float,
                    rpms: list[float]) -> None:  # fmt: skip
    """ValueError naming the key when the machine model cannot vibrate ``structure`` with this cutter,
    sample ts_s (s) and the spindle speeds rpms (1/min): a mode above the sub-step's Nyquist frequency,
    a tooth period shorter than three sub-steps, or runout (not modelled with the vibrating tool)."""
    if cutting.runout_um > 0.0:
        raise ValueError("machine.structure: the vibrating tool is modelled without runout "
                         "(machine.cutting.runout_um must be 0)")  # fmt: skip
    vib = ToolVibration(structure, ts_s, cutting.teeth, cutting.diameter_mm, cutting.up_milling)
    for rpm in rpms:
        vib.set_spindle(rpm)


class ToolVibration:
    """The modes of ``structure`` at the tool point of a cutter with ``teeth`` straight teeth of
    ``diameter_mm`` (mm), up or down milling, sampled every ``ts_s`` (s). Displacements in m inside,
    µm outside (``x_um``, ``y_um``: the force frame's X feed, Y feed-normal; ``surface_um``: radial, +
    towards the material)."""

    def __init__(self, structure: ModalStructure, ts_s: float, teeth: int, diameter_mm: float,
                 up_milling: bool) -> None:  # fmt: skip
        n = structure.substeps
        self.substeps = n
        self.dt_s = ts_s / n
        structure.check_substep(self.dt_s)
        self.teeth = teeth
        self._pitch = TWO_PI / teeth
        self._two_over_d = 2.0 / diameter_mm
        self._up = up_milling
        self._sign = 1.0 if up_milling else -1.0
        self._gen = 0.0 if up_milling else math.pi  # where a tooth generates the wall
        self._nx = len(structure.x)
        self._nm = len(structure.x) + len(structure.y)
        coef = [mode.zoh(self.dt_s) for _, mode in structure.modes()]
        self._a11 = [c[0] for c in coef]
        self._a12 = [c[1] for c in coef]
        self._a21 = [c[2] for c in coef]
        self._a22 = [c[3] for c in coef]
        self._b1 = [c[4] for c in coef]
        self._b2 = [c[5] for c in coef]
        modes = [mode for _, mode in structure.modes()]
        self._sigma = [m.damping * m.omega_rad_s for m in modes]
        self._wd = [m.omega_rad_s * math.sqrt(1.0 - m.damping * m.damping) for m in modes]
        self._k_n_m = [m.stiffness_n_m for m in modes]
        self._pos = [0.0] * self._nm
        self._vel = [0.0] * self._nm
        longest = 60.0 / (MIN_RPM * teeth) / self.dt_s
        self.capacity = math.ceil(longest) + 8
        self._hx = [0.0] * self.capacity  # the middles' displacements (m), by sub-step number
        self._hy = [0.0] * self.capacity
        self.delay_substeps = 0.0
        self._off = 0  # the stencil's base lies this many sub-steps back
        self._w0 = self._w1 = self._w2 = self._w3 = 0.0  # its Lagrange weights
        self.reset()

    def reset(self) -> None:
        """At rest on a perfect surface: no displacement, no history."""
        for i in range(self._nm):
            self._pos[i] = 0.0
            self._vel[i] = 0.0
        for i in range(self.capacity):
            self._hx[i] = 0.0
            self._hy[i] = 0.0
        self._k = 0  # sub-steps since the reset, mod capacity
        self.x_um = self.y_um = 0.0
        # the regeneration Δq = q(t) − q(t − τ) at the last sub-step's middle (µm): 0 in a periodic cut
        self.regen_x_um = self.regen_y_um = 0.0
        self.surface_um = 0.0

    def set_spindle(self, rpm: float) -> None:
        """The tooth period at rpm (1/min) as the delay; ValueError when it spans fewer than three
        sub-steps (machine.structure.substeps must then be larger)."""
        delay = 60.0 / (rpm * self.teeth) / self.dt_s
        if delay < MIN_DELAY_SUBSTEPS:
            raise ValueError(f"machine.structure.substeps = {self.substeps}: the tooth period at {rpm:g} "
                             f"1/min spans {delay:.2f} sub-steps of {self.dt_s:g} s, fewer than "
                             f"{MIN_DELAY_SUBSTEPS:g}")  # fmt: skip
        whole = round(delay)
        if abs(delay - whole) < _WHOLE * delay:
            delay = float(whole)
        self.delay_substeps = delay
        base = math.floor(delay)
        if delay == base:  # on the grid: the sample itself
            self._off = base
            self._w0, self._w1, self._w2, self._w3 = 0.0, 1.0, 0.0, 0.0
            return
        # the delayed instant lies u after the sample base back, u in (0, 1): through base + 1 … base − 2
        self._off = base + 1
        u = 1.0 - (delay - base)
        um, u1, u2 = u + 1.0, u - 1.0, u - 2.0
        self._w0 = -u * u1 * u2 / 6.0
        self._w1 = um * u1 * u2 / 2.0
        self._w2 = -um * u * u2 / 2.0
        self._w3 = um * u * u1 / 6.0

    def _y_after(self, t_s: float, force_n: float) -> float:
        """The Y displacement (m) t_s (s) into the present sub-step, its force force_n (N) held: the
        modes' exact step over t_s (the closed form of :meth:`Mode.zoh`, position row only)."""
        y = 0.0
        for i in range(self._nx, self._nm):
            sigma, wd, k = self._sigma[i], self._wd[i], self._k_n_m[i]
            decay = math.exp(-sigma * t_s)
            c, s = math.cos(wd * t_s), math.sin(wd * t_s)
            a11 = decay * (c + sigma / wd * s)
            y += a11 * self._pos[i] + decay * s / wd * self._vel[i] + (1.0 - a11) / k * force_n
        return y

    def interval(self, model: ForceModel, phi: float, dphi: float, frac: float, ae_mm: float,
                 engaged: bool) -> tuple[float, float, float, float]:  # fmt: skip
        """Cut one sample from cutter angle phi over dphi (rad) with the width of cut ae_mm (mm) of the
        tool's radial position without its deflection; returns ∫ (F_f, F_fn) dφ over the sample and over
        its last fraction ``frac`` (N·rad), and leaves the modes at the sample's end. engaged=False: the
        tool is clear of the material (no force; the modes ring out)."""
        n = self.substeps
        dps = dphi / n
        dt = self.dt_s
        half = 0.5 * dt
        nx, nm = self._nx, self._nm
        pos, vel = self._pos, self._vel
        a11, a12, a21, a22, b1, b2 = self._a11, self._a12, self._a21, self._a22, self._b1, self._b2
        hx, hy = self._hx, self._hy
        cap = self.capacity
        off = self._off
        w0, w1, w2, w3 = self._w0, self._w1, self._w2, self._w3
        sign = self._sign
        two_over_d = self._two_over_d
        diameter_mm = 2.0 / two_over_d
        up = self._up
        tail_at = (1.0 - frac) * n if frac > 0.0 else float(n)  # where the tail begins, in sub-steps
        s_tail = math.floor(tail_at)
        gen_ahead = _FMOD(self._gen - phi + 2.0 * TWO_PI, self._pitch)  # the next tooth at the wall
        sf = sn = tf = tn = 0.0
        rx = ry = 0.0
        k = self._k
        a0 = phi
        for s in range(n):
            xm = ym = 0.0
            for i in range(nx):
                xm += pos[i] + half * vel[i]
            for i in range(nx, nm):
                ym += pos[i] + half * vel[i]
            j = k - off
            if j < 0:
                j += cap  # j − 1 = −1 is the ring's last entry too
            j1 = j + 1 if j + 1 < cap else j + 1 - cap
            j2 = j1 + 1 if j1 + 1 < cap else j1 + 1 - cap
            xd = w0 * hx[j - 1] + w1 * hx[j] + w2 * hx[j1] + w3 * hx[j2]
            yd = w0 * hy[j - 1] + w1 * hy[j] + w2 * hy[j1] + w3 * hy[j2]
            hx[k] = xm
            hy[k] = ym
            rx = xm - xd
            ry = ym - yd
            k = k + 1 if k + 1 < cap else 0
            fx = fy = 0.0
            if engaged:
                # the stock's outer surface is where it is; a slot's far wall is the previous tooth's
                ae = ae_mm + sign * ym * 1e3 if ae_mm < diameter_mm else ae_mm
                if ae > 0.0:
                    c = 1.0 - ae * two_over_d
                    phi_ex = math.pi if c <= -1.0 else _ACOS(c)
                    lo, hi = (0.0, phi_ex) if up else (math.pi - phi_ex, math.pi)
                    dx_mm = rx * 1e3
                    dy_mm = ry * 1e3
                    ix, iy = model.chip_integral(a0, dps, lo, hi, dx_mm, dy_mm)
                    sf += ix
                    sn += iy
                    if s > s_tail:
                        tf += ix
                        tn += iy
                    elif s == s_tail:  # the tail begins inside this sub-step
                        u = tail_at - s_tail
                        if u == 0.0:  # the whole sub-step
                            tf += ix
                            tn += iy
                        else:
                            t0 = a0 + u * dps
                            px, py = model.chip_integral(t0 - TWO_PI if t0 >= TWO_PI else t0,
                                                         (1.0 - u) * dps, lo, hi, dx_mm, dy_mm)  # fmt: skip
                            tf += px
                            tn += py
                    fx = ix / dps
                    fy = iy / dps
            if gen_ahead < dps:  # a tooth passes the wall in this sub-step: its deflection is the wall's
                self.surface_um = sign * self._y_after(gen_ahead / dps * dt, fy) * 1e6
                gen_ahead += self._pitch
            gen_ahead -= dps
            for i in range(nm):
                f = fx if i < nx else fy
                p = pos[i]
                v = vel[i]
                pos[i] = a11[i] * p + a12[i] * v + b1[i] * f
                vel[i] = a21[i] * p + a22[i] * v + b2[i] * f
            a0 += dps
            if a0 >= TWO_PI:
                a0 -= TWO_PI
        self._k = k
        x = y = 0.0
        for i in range(nx):
            x += pos[i]
        for i in range(nx, nm):
            y += pos[i]
        self.x_um = x * 1e6
        self.y_um = y * 1e6
        self.regen_x_um = rx * 1e6
        self.regen_y_um = ry * 1e6
        return sf, sn, tf, tn
