"""The simulated machine: guide → width of cut → milling force → dynamometer → mean per revolution.

One :meth:`Machine.step` advances the machine by one control interval ts_s: the guide applies the
(clamped) slide command after its dead time, the conventional Y axis its offset command after the CNC's
latency, the tool cuts with its mean radial position over the interval, r = Y + y (axis + slide), the
dynamometer measures the interval-averaged forces, and the revolution mean (eq. 18) is updated. On fresh
stock a_e = a_e0 + offset(x) + r; where an earlier pass left its surface S (:class:`Surface`),
a_e = r − S. Positions in µm (+ towards the material, 0 the nominal path), path position x in mm,
forces in N.

The tool point (``structure``, ``[machine.structure]``; None by default, a rigid tool): its modes vibrate
under the cutting force in sub-steps of each interval, the chip carries the surface the previous tooth
left (regeneration) and the width of cut the deflection, and the wall takes the deflection at the
instant a tooth generates it (:mod:`controller.plant.vibration`). Without it every interval is computed
as before, bit for bit.

Flank wear (``params.wear``, off by default): each interval with the tool in the material adds its feed
path to the cut length, the wear land VB follows its law, and the force model's edge coefficients follow
VB from the next interval on (:class:`~controller.params.WearParams`). A reset is a fresh start of the
run with the tool as the parameters describe it (VB = vb0_mm).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

import numpy as np

from ..params import MIN_RPM, MachineParams, OperatingPoint, check_feed, check_rpm
from .axis import ConventionalAxis
from .cutting import TWO_PI, ForceModel, mean_force_per_rev
from .dynamometer import Dynamometer
from .forced_response import PeriodicStart, periodic_start
from .magnetic_guide import make_guide
from .revolution_mean import RevolutionMean
from .structure import ModalStructure
from .surface import Surface
from .vibration import ToolVibration, check_structure
from .workpiece import Workpiece

# bound once: compiled code calls a math function without a native counterpart through the module's
# attribute on every call
_ACOS: Final = math.acos
_HYPOT: Final = math.hypot


class Faults:
    """Injected faults, read by the machine each sample (all off by default).

    dropout: the dynamometer delivers NaN; stale: it repeats its last value; spike_n: added once to the
    next sample; stuck: the slide stops moving; force_scale: multiplies the cutting force (0 = broken tool);
    k_scale: multiplies the cutting coefficients (a hard inclusion).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.dropout = False
        self.stale = False
        self.spike_n = 0.0
        self.force_scale = 1.0
        self.k_scale = 1.0
        self.active = False

    def refresh(self) -> None:
        """Recompute ``active`` (call after changing a fault; the machine only looks at ``active``)."""
        self.active = bool(self.names())

    def names(self) -> list[str]:
        out = [n for n in ("dropout", "stale") if getattr(self, n)]
        if self.spike_n:
            out.append("spike")
        if self.force_scale != 1.0:
            out.append("tool_breakage")
        if self.k_scale != 1.0:
            out.append("inclusion")
        return out


class Machine:
    """The plant. ``rng`` feeds the dynamometer noise (pass a seeded ``numpy.random.Generator``)."""

    def __init__(
        self,
        params: MachineParams,
        workpiece: Workpiece,
        operating: OperatingPoint,
        rng: np.random.Generator,
        surface: Surface | None = None,
        structure: ModalStructure | None = None,
    ) -> None:
        self.params = params
        self.workpiece = workpiece
        self.operating = operating
        self.ts_s = params.ts_s
        self.guide = make_guide(params.guide, params.ts_s)
        self.axis = ConventionalAxis(params.axis, params.ts_s)
        self.surface = surface if surface is not None else Surface(0.0, 0)
        self.force_model = ForceModel(params.cutting)
        self.dynamometer = Dynamometer(params.dynamometer, params.ts_s, rng)
        capacity = int(60.0 / MIN_RPM / params.ts_s) + 2
        self.mean = RevolutionMean(capacity)
        self.faults = Faults()
        self._two_over_d = 2.0 / params.cutting.diameter_mm
        self._up = params.cutting.up_milling
        # the cut's force on the slide is F_fn towards the material: the force model's y points into the
        # material in up milling, away from it in down milling
        self._load_sign = 1.0 if self._up else -1.0
        self.slide_load_n = 0.0  # the cut's force on the slide over the last interval (N, noise-free)
        self._repeat_mm = workpiece.repeat_mm  # endless passes: back by repeat_mm at x_start + repeat_mm
        self._wrap_at_mm = operating.x_start_mm + workpiece.repeat_mm
        self.ff_n = self.ffn_n = self.mean_ff_n = self.mean_ffn_n = self.force_n = 0.0
        self.ae_mm = 0.0
        self.radial_um = 0.0  # mean radial tool position of the last interval, axis + slide
        self.produced_um = 0.0  # the surface the last interval left at its x
        self.engaged = True  # False: the tool is positioned clear of the material (no cut, no mark)
        self._bin = -1
        wear = params.wear
        self._wear_on = wear.active
        self._vb0_mm, self._wear_rate_mm, self._wear_n = wear.vb0_mm, wear.rate_mm, wear.exponent
        self._dkte, self._dkre = wear.kte_per_vb_n_mm2, wear.kre_per_vb_n_mm2
        self._kte0, self._kre0 = params.cutting.kte_n_mm, params.cutting.kre_n_mm  # the sharp tool's
        self.cut_length_mm = 0.0  # feed path cut with the tool in the material since the reset
        self.vb_mm = 0.0  # flank wear land width
        # the vibrating tool point (controller.plant.vibration; None: a rigid tool)
        self.vibration: ToolVibration | None = None
        if structure is not None:
            cut = params.cutting
            check_structure(structure, cut, params.ts_s, [operating.spindle_rpm])
            self.vibration = ToolVibration(structure, params.ts_s, cut.teeth, cut.diameter_mm, cut.up_milling)
        self._structure = structure
        self._start: PeriodicStart | None = None  # the last periodic start and the cut it was for
        self._start_key = (math.nan,) * 7
        self._vibrating = False
        self.vibration_x_um = self.vibration_y_um = 0.0  # the tool point's displacement (force frame)
        self.reset()

    # -- operating point -------------------------------------------------------------------------
    def set_spindle(self, rpm: float) -> None:
        if self.vibration is not None:
            self.vibration.set_spindle(check_rpm(rpm))
        self.spindle_rpm = check_rpm(rpm)
        self._dphi = TWO_PI * rpm / 60.0 * self.ts_s
        self._update_fz()
        self._frac = self._boundary_fraction()

    def set_feed(self, feed_mm_s: float) -> None:
        self.feed_mm_s = check_feed(feed_mm_s)
        self._dx = feed_mm_s * self.ts_s
        self._update_fz()

    def _update_fz(self) -> None:
        self.fz_mm = self.feed_mm_s * 60.0 / (self.params.cutting.teeth * self.spindle_rpm)

    def _boundary_fraction(self) -> float:
        """Fraction of a sample by which a revolution exceeds whole samples (0 at 6000 rpm, 0.5 at
        8000 rpm); rounding noise of a whole number counts as whole (it would cost a tail per sample)."""
        spr = self.samples_per_rev
        frac = spr - math.floor(spr)
        return 0.0 if frac < 1e-9 or frac > 1.0 - 1e-9 else frac

    @property
    def samples_per_rev(self) -> float:
        return 60.0 / self.spindle_rpm / self.ts_s

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> float:
        """Back to the start of the path with the slide centred and the cut in steady state (one
        revolution of noise-free samples pre-rolled into the window); returns the first F (N)."""
        op = self.operating
        self.t_s = 0.0
        self.step_index = 0
        self.x_mm = op.x_start_mm
        self.phi = 0.0
        self.ae0_mm = op.ae0_mm
        self.guide.reset(0.0)
        self.guide.stuck = False
        self.axis.reset(0.0)
        self.surface.reset()
        self.passes = 0  # completed passes of an endless path
        self.engaged = True
        self.dynamometer.reset()
        self.faults.reset()
        self.spindle_rpm = op.spindle_rpm
        self.feed_mm_s = op.feed_mm_s
        self._dphi = TWO_PI * op.spindle_rpm / 60.0 * self.ts_s
        self._dx = op.feed_mm_s * self.ts_s
        self._update_fz()
        self._enter_segment(self.x_mm)
        self._cond_ap = self._cond_fz = self._cond_k = math.nan  # conditions set in the force model
        self.cut_length_mm = 0.0
        self.vb_mm = self._vb0_mm
        if self._wear_on:
            self._set_wear_edge()
        self.mean.reset()
        self._frac = self._boundary_fraction()
        # pre-roll: the revolution before t = 0, cut with the slide centred (by a rigid tool)
        self._vibrating = False
        n_pre = math.ceil(self.samples_per_rev) + 1
        self.phi = (-n_pre * self._dphi) % TWO_PI
        for _ in range(n_pre):
            self._cut(0.0, noise=False)
            self.phi = (self.phi + self._dphi) % TWO_PI
        self.phi = 0.0
        self._bin = -1
        self.guide.preload(self.mean_ffn_n * self._load_sign)  # the slide yields under the cut's mean force
        vib = self.vibration
        structure = self._structure
        if vib is not None and structure is not None:  # the tool point in the steady cut of the pre-roll
            vib.reset()
            vib.set_spindle(self.spindle_rpm)
            ae = self.nominal_ae_mm
            if self.engaged and ae > 0.0 and self.ap_mm > 0.0:
                # the same cut as at the last reset (a simulator resets its new machine once more): the
                # same start, computed once
                kte, kre = self.edge_n_mm
                key = (self.spindle_rpm, ae, self._cond_ap, self._cond_fz, self._cond_k, kte, kre)
                start = self._start
                if start is None or key != self._start_key:
                    start = periodic_start(structure, self.force_model, rpm=self.spindle_rpm, ae_mm=ae,
                                           up=self._up, diameter_mm=self.params.cutting.diameter_mm,
                                           times_s=vib.history_times())  # fmt: skip
                    self._start, self._start_key = start, key
                vib.start(start.pos_m, start.vel_m_s, start.history_x_m, start.history_y_m, start.wall_um)
            self._vibrating = True
            self.vibration_x_um = vib.x_um
            self.vibration_y_um = vib.y_um
        return self.force_n

    def _enter_segment(self, x_mm: float) -> None:
        # the segment's numbers, copied: the Segment is a plain-Python object, slow to read from the
        # compiled per-sample path
        seg = self.workpiece.segment(x_mm)
        self._seg_lo = seg.x_lo_mm
        self._seg_hi = seg.x_hi_mm
        self._ap0, self._ap1, self._off0, self._off1 = seg.ap0, seg.ap1, seg.off0, seg.off1
        self._k_seg = seg.k_scale

    @property
    def ap_mm(self) -> float:
        return self._ap0 + self._ap1 * self.x_mm

    @property
    def ae_offset_mm(self) -> float:
        return self._off0 + self._off1 * self.x_mm

    @property
    def nominal_ae_mm(self) -> float:
        """Width of cut with the slide centred, a_e0 + offset(x) (mm), summed as the cut sums it."""
        return self.ae0_mm + self._off0 + self._off1 * self.x_mm

    @property
    def k_scale(self) -> float:
        return self._k_seg

    @property
    def slide_um(self) -> float:
        return self.guide.position_um

    @property
    def command_um(self) -> float:
        return self.guide.command_um

    @property
    def axis_um(self) -> float:
        return self.axis.position_um

    @property
    def axis_command_um(self) -> float:
        return self.axis.command_um

    def move_to(self, x_mm: float) -> None:
        """Put the tool at path position x_mm (a positioning move between cuts: no time passes)."""
        self.x_mm = x_mm
        self._enter_segment(x_mm)

    @property
    def edge_n_mm(self) -> tuple[float, float]:
        """The edge coefficients (K_te, K_re) the tool cuts with now (N/mm): raised by its wear."""
        if not self._wear_on:
            return self._kte0, self._kre0
        return self._kte0 + self._dkte * self.vb_mm, self._kre0 + self._dkre * self.vb_mm

    def _set_wear_edge(self) -> None:
        vb = self.vb_mm
        self.force_model.set_edge(self._kte0 + self._dkte * vb, self._kre0 + self._dkre * vb)

    def steady_force(self, slide_um: float) -> tuple[float, float, float]:
        """Steady-state revolution mean (F_f, F_fn, F) here and now with the slide held at slide_um."""
        return mean_force_per_rev(
            self.params.cutting,
            ae_mm=self.ae0_mm + self.ae_offset_mm + slide_um * 1e-3,
            ap_mm=self.ap_mm,
            fz_mm=self.fz_mm,
            k_scale=self.k_scale * self.faults.k_scale * self.faults.force_scale,
            edge_n_mm=self.edge_n_mm if self._wear_on else None,
        )

    def small_signal_gain(self, slide_um: float, step_um: float = 1.0) -> float:
        """dF/dy of the steady revolution mean here and now at slide_um (N/µm), central difference."""
        hi = self.steady_force(slide_um + step_um)[2]
        lo = self.steady_force(slide_um - step_um)[2]
        return (hi - lo) / (2.0 * step_um)

    def reachable_range(self, travel_um: float | None = None) -> tuple[float, float]:
        """(min, max) of the steady mean force F over the slide travel here and now (N)."""
        lim = self.params.guide.travel_um if travel_um is None else travel_um
        return self.force_range(-lim, lim)

    def force_range(self, lo_um: float, hi_um: float) -> tuple[float, float]:
        """(min, max) of the steady mean force F with the tool's radial position in [lo_um, hi_um] (N)."""
        vals = [self.steady_force(lo_um + (hi_um - lo_um) * i / 8)[2] for i in range(9)]
        return min(vals), max(vals)

    # -- the step ------------------------------------------------------------------------------
    def step(self, command_um: float, axis_command_um: float = math.nan) -> float:
        """Advance one interval with the given slide command and Y axis offset command (NaN: the axis
        holds its last command); returns the new mean force F (N)."""
        y = self.guide.step(command_um, self.slide_load_n)
        r = self.axis.step(axis_command_um) + y
        self._cut(r, noise=True)
        if self._wear_on and self.ae_mm > 0.0:  # ae_mm is 0 while not engaged
            self.cut_length_mm += self._dx
            self.vb_mm = self._vb0_mm + self._wear_rate_mm * math.pow(self.cut_length_mm * 1e-3, self._wear_n)
            self._set_wear_edge()
        i = self._bin
        if i >= 0 and self.engaged:
            self.surface.mark(i, self.produced_um)
        phi = self.phi + self._dphi
        self.phi = phi - TWO_PI if phi >= TWO_PI else phi
        x = self.x_mm + self._dx
        rep = self._repeat_mm
        if rep > 0.0 and x >= self._wrap_at_mm:
            x -= rep
            self.passes += 1
            self.surface.reset()  # the next pass cuts a new part
        self.x_mm = x
        self.step_index += 1
        self.t_s = self.step_index * self.ts_s
        return self.force_n

    def _cut(self, radial_um: float, *, noise: bool) -> None:
        """Force of one interval with the tool at radial_um, measured, into the revolution mean."""
        x = self.x_mm
        if not (self._seg_lo <= x < self._seg_hi):
            self._enter_segment(x)
        faults = self.faults
        k = self._k_seg
        if faults.active:
            k *= faults.k_scale * faults.force_scale
        stock_ae = self.ae0_mm + self._off0 + self._off1 * x
        ae = stock_ae + radial_um * 1e-3
        surf = self.surface
        i = surf.index(x) if surf.n_bins else -1
        before = surf.before[i] if i >= 0 else math.nan
        if before == before:  # an earlier pass left its surface here
            ae = (radial_um - before) * 1e-3
        else:
            before = -stock_ae * 1e3
        self._bin = i
        self.radial_um = radial_um
        self.produced_um = radial_um if radial_um > before else before
        if not self.engaged:
            ae = 0.0
        model = self.force_model
        ap = self._ap0 + self._ap1 * x
        fz = self.fz_mm
        if ap != self._cond_ap or fz != self._cond_fz or k != self._cond_k:  # constant along most of the path
            self._cond_ap, self._cond_fz, self._cond_k = ap, fz, k
            model.set_conditions(ap_mm=ap, fz_mm=fz, k_scale=k)
        dphi = self._dphi
        phi = self.phi
        frac = self._frac
        vib = self.vibration
        if vib is not None and self._vibrating:  # the vibrating tool: sub-steps, regenerative chip
            sf, sn, tf, tn = vib.interval(model, phi, dphi, frac, ae, self.engaged)
            self.vibration_x_um = vib.x_um
            self.vibration_y_um = vib.y_um
            wall = radial_um + vib.surface_um
            self.produced_um = wall if wall > before else before
        else:
            # engagement(), inlined: this runs 5000 times a second
            if ae <= 0.0:
                lo = hi = 0.0
            else:
                c = 1.0 - ae * self._two_over_d
                phi_ex = math.pi if c <= -1.0 else _ACOS(c)
                lo, hi = (0.0, phi_ex) if self._up else (math.pi - phi_ex, math.pi)
            sf, sn = model.integral(phi, dphi, lo, hi)
            if frac > 0.0:
                tail_phi = phi + (1.0 - frac) * dphi
                tf, tn = model.integral(tail_phi - TWO_PI if tail_phi >= TWO_PI else tail_phi,
                                        frac * dphi, lo, hi)  # fmt: skip
            else:
                tf = tn = 0.0
        ff = sf / dphi
        ffn = sn / dphi
        self.slide_load_n = ffn * self._load_sign
        tf /= dphi
        tn /= dphi
        if noise:
            dyn = self.dynamometer
            if dyn.ideal:
                nf, nn = dyn.noise_pair()
                ff += nf
                ffn += nn
                tf += frac * nf
                tn += frac * nn
            else:  # a filtered signal has no exact tail: weight it
                ff, ffn = dyn.measure(ff, ffn)
                tf, tn = frac * ff, frac * ffn
            if faults.active:
                ff, ffn = self._faulty_measurement(ff, ffn)
        self.ff_n = ff
        self.ffn_n = ffn
        self.ae_mm = ae
        mf, mn = self.mean.push(ff, ffn, dphi, tf, tn, frac)
        self.mean_ff_n = mf
        self.mean_ffn_n = mn
        self.force_n = _HYPOT(mf, mn)

    def _faulty_measurement(self, mf: float, mn: float) -> tuple[float, float]:
        f = self.faults
        if f.dropout:
            return math.nan, math.nan
        if f.stale:
            return self.ff_n, self.ffn_n
        if f.spike_n:
            s = f.spike_n
            f.spike_n = 0.0
            f.refresh()
            return mf + s, mn + s
        return mf, mn
