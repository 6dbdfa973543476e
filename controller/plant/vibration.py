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
from .structure import ModalStructure, Mode

_ACOS: Final = math.acos  # bound once (machine.py says why)
_FMOD: Final = math.fmod
MIN_DELAY_SUBSTEPS: Final = 3.0  # the interpolation's stencil: two history samples on either side
_WHOLE: Final = 1e-9  # a delay within this of a whole number of sub-steps is that number
# a tooth farther than this from the sample's starting engagement cannot reach the engagement within the
# sample: the exit angle would have to move by it, the deflection by about a tenth of a millimetre in 200 µs
_NEAR_RAD: Final = 0.2
_NEAR_AE_MM: Final = 0.05  # a tool this far clear of the stock at the sample's start stays clear in it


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


class _Mode:
    """One mode's state (m, m/s) and its exact step (:meth:`Mode.zoh`) over the sub-step: a native
    object, so that the per-sample path reads and writes unboxed floats."""

    def __init__(self, mode: Mode, dt_s: float, in_x: bool) -> None:
        self.in_x = in_x
        self.a11, self.a12, self.a21, self.a22, self.b1, self.b2 = mode.zoh(dt_s)
        self.sigma = mode.damping * mode.omega_rad_s
        self.wd = mode.omega_rad_s * math.sqrt(1.0 - mode.damping * mode.damping)
        self.k = mode.stiffness_n_m
        self.p = 0.0
        self.v = 0.0


class _Point:
    """The tool point's displacement (m) at one sub-step's middle: a ring entry, rewritten in place."""

    def __init__(self) -> None:
        self.x = 0.0
        self.y = 0.0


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
        self._diameter_mm = diameter_mm
        self._up = up_milling
        self._sign = 1.0 if up_milling else -1.0
        self._gen = 0.0 if up_milling else math.pi  # where a tooth generates the wall
        self._modes = [_Mode(m, self.dt_s, d == "x") for d, m in structure.modes()]
        self._y_modes = [m for m in self._modes if not m.in_x]
        longest = 60.0 / (MIN_RPM * teeth) / self.dt_s
        self.capacity = math.ceil(longest) + 8
        self._ring = [_Point() for _ in range(self.capacity)]  # the middles, by sub-step number
        self.delay_substeps = 0.0
        self._off = 0  # the stencil's base lies this many sub-steps back
        self._w0 = self._w1 = self._w2 = self._w3 = 0.0  # its Lagrange weights
        self.reset()

    def reset(self) -> None:
        """At rest on a perfect surface: no displacement, no history."""
        for m in self._modes:
            m.p = 0.0
            m.v = 0.0
        for q in self._ring:
            q.x = 0.0
            q.y = 0.0
        self._k = 0  # sub-steps since the reset, mod capacity
        self.x_um = self.y_um = 0.0
        # the regeneration Δq = q(t) − q(t − τ) at the last sub-step cut (µm): 0 in a periodic cut
        self.regen_x_um = self.regen_y_um = 0.0
        self.surface_um = 0.0

    def history_times(self) -> list[float]:
        """The instants (s, before t = 0) whose displacements the history needs to start a cut: the
        middles of the sub-steps one tooth period and the interpolation's stencil back."""
        return [(-j + 0.5) * self.dt_s for j in range(1, min(self.capacity - 1, self._off + 3) + 1)]

    def start(self, pos_m: tuple[float, ...], vel_m_s: tuple[float, ...], history_x_m: tuple[float, ...],
              history_y_m: tuple[float, ...], wall_um: float) -> None:  # fmt: skip
        """Start from the given state instead of at rest (a periodic response:
        :func:`controller.plant.forced_response.periodic_start`): each mode's position and velocity, the
        displacements at :meth:`history_times`, the wall's deflection (µm)."""
        for m, p, v in zip(self._modes, pos_m, vel_m_s, strict=True):
            m.p = p
            m.v = v
        cap = self.capacity
        for j, (x, y) in enumerate(zip(history_x_m, history_y_m, strict=True), start=1):
            q = self._ring[(self._k - j) % cap]
            q.x = x
            q.y = y
        x = y = 0.0
        for m in self._modes:
            if m.in_x:
                x += m.p
            else:
                y += m.p
        self.x_um = x * 1e6
        self.y_um = y * 1e6
        self.surface_um = wall_um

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
        for m in self._y_modes:
            decay = math.exp(-m.sigma * t_s)
            c, s = math.cos(m.wd * t_s), math.sin(m.wd * t_s)
            a11 = decay * (c + m.sigma / m.wd * s)
            y += a11 * m.p + decay * s / m.wd * m.v + (1.0 - a11) / m.k * force_n
        return y

    def _engagement(self, ae_mm: float) -> tuple[float, float]:
        """Entry and exit angle (rad) at width of cut ae_mm (mm, > 0)."""
        c = 1.0 - ae_mm * self._two_over_d
        phi_ex = math.pi if c <= -1.0 else _ACOS(c)
        return (0.0, phi_ex) if self._up else (math.pi - phi_ex, math.pi)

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
        modes = self._modes
        ring = self._ring
        cap = self.capacity
        off = self._off
        w0, w1, w2, w3 = self._w0, self._w1, self._w2, self._w3
        sign = self._sign
        pitch = self._pitch
        slot = ae_mm >= self._diameter_mm  # the far wall is the previous tooth's: the engagement stays
        tail_at = (1.0 - frac) * n if frac > 0.0 else float(n)  # where the tail begins, in sub-steps
        s_tail = math.floor(tail_at)
        gen_ahead = _FMOD(self._gen - phi + 2.0 * TWO_PI, pitch)  # the next tooth at the wall
        # the displacement at the sample's start and at the first sub-step's middle
        y0 = xm = ym = 0.0
        for m in modes:
            if m.in_x:
                xm += m.p + half * m.v
            else:
                y0 += m.p
                ym += m.p + half * m.v
        # a tooth is near the cut when its sub-step arc comes within NEAR_RAD of the engagement at the
        # sample's start: only then is the engagement, the delayed surface and the chip computed
        ae0 = ae_mm if slot else ae_mm + sign * y0 * 1e3
        near_w = -1.0  # the window's width (rad; < 0: no cut)
        near_at = 0.0  # the tooth ahead's angle to the window's start, + one arc (rad, mod pitch)
        if engaged and ae0 > -_NEAR_AE_MM:
            lo0, hi0 = self._engagement(ae0 if ae0 > 1e-9 else 1e-9)
            near_w = hi0 - lo0 + 2.0 * _NEAR_RAD + dps
            near_at = _FMOD(phi - (lo0 - _NEAR_RAD) + dps + 2.0 * TWO_PI, pitch)
        always = near_w >= pitch
        sf = sn = tf = tn = 0.0
        k = self._k
        a0 = phi
        x = y = 0.0
        for s in range(n):
            here = ring[k]
            here.x = xm
            here.y = ym
            fx = fy = 0.0
            if always or (near_w > 0.0 and near_at < near_w):
                ae = ae_mm if slot else ae_mm + sign * ym * 1e3
                if ae > 0.0:
                    lo, hi = self._engagement(ae)
                    j = k - off
                    if j < 0:
                        j += cap  # j − 1 = −1 is the ring's last entry too
                    j1 = j + 1 if j + 1 < cap else j + 1 - cap
                    j2 = j1 + 1 if j1 + 1 < cap else j1 + 1 - cap
                    qm, q0, q1, q2 = ring[j - 1], ring[j], ring[j1], ring[j2]
                    rx = xm - (w0 * qm.x + w1 * q0.x + w2 * q1.x + w3 * q2.x)
                    ry = ym - (w0 * qm.y + w1 * q0.y + w2 * q1.y + w3 * q2.y)
                    self.regen_x_um = rx * 1e6
                    self.regen_y_um = ry * 1e6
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
            k = k + 1 if k + 1 < cap else 0
            if gen_ahead < dps:  # a tooth passes the wall in this sub-step: its deflection is the wall's
                self.surface_um = sign * self._y_after(gen_ahead / dps * dt, fy) * 1e6
                gen_ahead += pitch
            gen_ahead -= dps
            x = y = xm = ym = 0.0  # at the sub-step's end, and the next one's middle
            for m in modes:
                p = m.p
                v = m.v
                if m.in_x:
                    p1 = m.a11 * p + m.a12 * v + m.b1 * fx
                    v1 = m.a21 * p + m.a22 * v + m.b2 * fx
                    x += p1
                    xm += p1 + half * v1
                else:
                    p1 = m.a11 * p + m.a12 * v + m.b1 * fy
                    v1 = m.a21 * p + m.a22 * v + m.b2 * fy
                    y += p1
                    ym += p1 + half * v1
                m.p = p1
                m.v = v1
            a0 += dps
            if a0 >= TWO_PI:
                a0 -= TWO_PI
            near_at += dps
            if near_at >= pitch:
                near_at -= pitch
        self._k = k
        self.x_um = x * 1e6
        self.y_um = y * 1e6
        return sf, sn, tf, tn
