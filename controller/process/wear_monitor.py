"""Tool wear monitoring in the manner of industrial monitors (Caron TMAC, Marposs ARTIS): learn the force
of a tool's first cut, follow its growth at the same cutting conditions, raise a wear warning and then a
wear alarm at set percentages (scenario table ``[wear_monitor]``,
:class:`~controller.process.wear_monitor_params.WearMonitorParams`).

**What is measured.** Flank wear adds a rubbing force on the wear land: it raises the edge coefficients
K_te, K_re and leaves the shearing of the chip (K_tc, K_rc) as it is (docs/physics.md, tool wear). The
monitor estimates, once per spindle revolution, the edge coefficients the tool cuts with. The mechanistic
model's revolution-mean force is linear in the coefficients: with c = N·a_p·k/2π (N teeth, depth a_p,
the material's coefficient scale k) and the closed-form span integrals of
:func:`controller.plant.cutting.span_integral` over the engagement [φ_st, φ_ex] of the revolution's
mean width of cut a_e,

    (F̄_f, F̄_fn) = c·I(K_tc·f_z, K_rc·f_z, K_te, K_re) + c·ΔK_te·I(0, 0, 1, 0) + c·ΔK_re·I(0, 0, 0, 1)

so the measured revolution mean of F_f and F_fn minus the sharp tool's (the scenario's coefficients)
gives the two edge increments (ΔK_te, ΔK_re) from a 2×2 system (its determinant c²·(S² + C²), S and C
the sine and cosine differences over the engagement, is never 0 in the cut). They are properties of the
tool, not of the conditions: a change of depth, feed per tooth, width of cut or material (a known zone)
changes the force and the sharp force alike and leaves them.

**Growth.** The first ``learn_revolutions`` valid revolutions of a tool's first cut learn its reference:
the mean conditions (a_e, a_p, f_z, k) and the mean increments (ΔK_te0, ΔK_re0), and the force F_0 they
give there. Each later revolution's increments are carried to the reference conditions: the growth is
F(ΔK; reference) / F_0 − 1 (%), the force the tool would need now at the conditions of its first cut
over what it needed then; at unchanged conditions this is the measured force's growth. An exponential
mean over ``smoothing_revolutions`` smooths it. A tool with a record (:class:`ToolRecord`) starts from
its reference and does not learn.

**Valid revolutions** (else skipped): the tool in the material over the whole revolution with a mean
width of cut ≥ MIN_AE_MM, a feed, depth, feed per tooth and material that did not change within it, a
finite force, no fault detected. A revolution whose growth lies more than STEP_PCT from the smoothed
growth is a step, not wear (a hard inclusion, a broken tooth: the fault detectors' concern): skipped, its
onset reported.

**Levels.** learning → ok → warning (growth ≥ warning_pct) → alarm (≥ alarm_pct); a level is reached once
per run and never left within it (wear does not heal; noise does not make it flicker).

Assumptions: a true-running cutter (runout takes edge force away from arcs where a tooth leaves the
cut) and a known width of cut (on the machine: the CNC's positions and the planned or scanned stock).
Per sample the monitor adds the width of cut and the cut length (a few operations); the estimate costs a
few span integrals once per revolution.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Any, Final

from ..params import CuttingParams
from ..plant.cutting import TWO_PI, engagement, span_integral
from ..plant.machine import Machine
from .tool_record import ToolRecord, WearReference
from .wear_monitor_params import WearMonitorParams

MIN_AE_MM: Final = 0.02  # below this the edge terms are too small against the noise to estimate
STEP_PCT: Final = 15.0  # a revolution this far from the smoothed growth (percentage points) is a step
# what an evaluation reports (bits of its result)
LEARNED: Final = 1
WARNING: Final = 2
ALARM: Final = 4
STEP: Final = 8
LEVEL_NAMES: Final = ("learning", "ok", "warning", "alarm")


class WearMonitor:
    """The wear of one tool through a run. ``params``: the monitor's keys; ``cutting``: the coefficients
    the product knows (the sharp tool's); ``tool``, ``material``: the names its record carries;
    ``ts_s``: the sample time (s)."""

    def __init__(self, params: WearMonitorParams, cutting: CuttingParams, tool: str, material: str,
                 ts_s: float) -> None:  # fmt: skip
        self.params = params
        self.on = params.enabled
        self.tool = tool
        self.material = material
        self.ts_s = ts_s
        self.warning_pct = params.warning_pct
        self.alarm_pct = params.alarm_pct
        self._learn_n = params.learn_revolutions
        self._alpha = 1.0 / params.smoothing_revolutions
        self._teeth = cutting.teeth
        self._cutting = cutting
        self._ktc, self._krc = cutting.ktc_n_mm2, cutting.krc_n_mm2
        self._kte, self._kre = cutting.kte_n_mm, cutting.kre_n_mm
        self._block = 1
        self.start: ToolRecord | None = None
        self.reset(None)

    # -- set-up --------------------------------------------------------------------------------------
    def reset(self, start: ToolRecord | None) -> None:
        """A new run of the tool; ``start``: its record (its reference is used, its cut length
        continued), or None: a new tool, whose first cut learns."""
        self.start = start
        ref = start.reference if start is not None else None
        self.learned = ref is not None
        if ref is not None:
            self.ref_ae_mm, self.ref_ap_mm, self.ref_fz_mm = ref.ae_mm, ref.ap_mm, ref.fz_mm
            self.ref_k, self.ref_force_n = ref.k_scale, ref.force_n
            self.ref_dkte_n_mm, self.ref_dkre_n_mm = ref.dkte_n_mm, ref.dkre_n_mm
        else:
            self.ref_ae_mm = self.ref_ap_mm = self.ref_fz_mm = self.ref_k = self.ref_force_n = math.nan
            self.ref_dkte_n_mm = self.ref_dkre_n_mm = math.nan
        self.cut_before_mm = start.cut_length_mm if start is not None else 0.0
        self.run_cut_mm = 0.0  # cut in this run
        self.level = 1 if self.learned else 0
        self.growth_pct = math.nan  # smoothed
        self.max_growth_pct = math.nan
        self.rev_growth_pct = math.nan  # the latest valid revolution's, unsmoothed
        self.dkte_n_mm = self.dkre_n_mm = math.nan  # the latest valid revolution's increments
        self.revolutions = 0  # valid revolutions evaluated
        self.skipped = 0  # revolutions skipped (not valid)
        self.steps = 0  # revolutions skipped as a step
        self._in_step = False
        self._sums = [0.0] * 6  # learning: a_e, a_p, f_z, k, ΔK_te, ΔK_re
        self._learned_revs = 0
        self._n = 0
        self._sum_ae = 0.0
        self._engaged = 0
        self._ap0 = self._fz0 = self._k0 = math.nan  # the conditions at the revolution's first sample

    def adopt(self, start: ToolRecord) -> None:
        """The tool of a run under way is the one of ``start``: its reference and its cut length from now
        (learning ends, the smoothed growth starts again); this run's cut length is kept."""
        run_cut = self.run_cut_mm
        self.reset(start)
        self.run_cut_mm = run_cut

    def set_revolution(self, samples_per_rev: float) -> None:
        """A new spindle speed: revolutions of ``samples_per_rev`` samples; the one begun is dropped."""
        self._block = max(1, round(samples_per_rev))
        self._n = 0

    @property
    def cut_length_mm(self) -> float:
        """The tool's cut length over every run (mm): its record's and this run's."""
        return self.cut_before_mm + self.run_cut_mm

    # -- per sample ------------------------------------------------------------------------------------
    def sample(self, m: Machine) -> bool:
        """After a machine step: add its width of cut and cut length; True when a revolution is complete
        (then call :meth:`evaluate`)."""
        if self._n == 0:
            self._ap0, self._fz0, self._k0 = m.ap_mm, m.fz_mm, m.k_scale
            self._sum_ae = 0.0
            self._engaged = 0
        self._n += 1
        ae = m.ae_mm
        if ae > 0.0:  # as the machine counts its own cut length (controller.plant.machine)
            self._sum_ae += ae
            self._engaged += 1
            self.run_cut_mm += m.feed_mm_s * self.ts_s
        return self._n >= self._block

    def evaluate(self, m: Machine, fault_detected: bool) -> int:
        """The revolution just completed: its estimate, the growth and the level; returns what happened
        (bits LEARNED, WARNING, ALARM — the level reached —, STEP — the onset of a step)."""
        n = self._n
        self._n = 0
        ap, fz, k = m.ap_mm, m.fz_mm, m.k_scale
        ff, ffn = m.mean_ff_n, m.mean_ffn_n
        ae = self._sum_ae / n
        same = ap == self._ap0 and fz == self._fz0 and k == self._k0
        finite = ff - ff == 0.0 and ffn - ffn == 0.0
        if fault_detected or self._engaged != n or ae < MIN_AE_MM or not fz > 0.0 or not same or not finite:
            self.skipped += 1
            return 0
        dte, dre = self.edge_increments(ff, ffn, ae, ap, fz, k)
        if not self.learned:
            return self._learn(ae, ap, fz, k, dte, dre)
        g = (self.force_at_reference(dte, dre) / self.ref_force_n - 1.0) * 100.0
        out = 0
        if self.revolutions and abs(g - self.growth_pct) > STEP_PCT:
            self.skipped += 1
            self.steps += 1
            if not self._in_step:
                self._in_step = True
                self.rev_growth_pct = g
                out = STEP
            return out
        self._in_step = False
        self.revolutions += 1
        self.dkte_n_mm, self.dkre_n_mm = dte, dre
        self.rev_growth_pct = g
        s = g if self.revolutions == 1 else self.growth_pct + self._alpha * (g - self.growth_pct)
        self.growth_pct = s
        if not s <= self.max_growth_pct:  # NaN at first
            self.max_growth_pct = s
        if self.level < 2 and s >= self.warning_pct:
            self.level = 2
            out |= WARNING
        if self.level < 3 and s >= self.alarm_pct:
            self.level = 3
            out |= ALARM
        return out

    def _learn(self, ae: float, ap: float, fz: float, k: float, dte: float, dre: float) -> int:
        sums = self._sums
        for i, v in enumerate((ae, ap, fz, k, dte, dre)):
            sums[i] += v
        self._learned_revs += 1
        if self._learned_revs < self._learn_n:
            return 0
        n = float(self._learned_revs)
        self.ref_ae_mm, self.ref_ap_mm, self.ref_fz_mm, self.ref_k = (
            sums[0] / n,
            sums[1] / n,
            sums[2] / n,
            sums[3] / n,
        )
        self.ref_dkte_n_mm, self.ref_dkre_n_mm = sums[4] / n, sums[5] / n
        self.ref_force_n = self.force_at_reference(self.ref_dkte_n_mm, self.ref_dkre_n_mm)
        self.learned = True
        self.level = 1
        return LEARNED

    # -- the model ---------------------------------------------------------------------------------------
    def edge_increments(self, ff_n: float, ffn_n: float, ae_mm: float, ap_mm: float, fz_mm: float,
                        k_scale: float) -> tuple[float, float]:  # fmt: skip
        """(ΔK_te, ΔK_re) (N/mm) over the scenario's edge coefficients that make the revolution-mean
        forces (ff_n, ffn_n) (N) at these conditions (mm; k_scale the material's scale)."""
        lo, hi = engagement(self._cutting, ae_mm)
        c = self._teeth * ap_mm * k_scale / TWO_PI
        sf, sn = span_integral(self._ktc * fz_mm, self._krc * fz_mm, self._kte, self._kre, lo, hi)
        rf = ff_n - c * sf
        rn = ffn_n - c * sn
        tf, tn = span_integral(0.0, 0.0, 1.0, 0.0, lo, hi)
        ef, en = span_integral(0.0, 0.0, 0.0, 1.0, lo, hi)
        det = c * (tf * en - ef * tn)
        return (rf * en - ef * rn) / det, (tf * rn - rf * tn) / det

    def force_at_reference(self, dkte_n_mm: float, dkre_n_mm: float) -> float:
        """The revolution-mean force F (N) at the reference conditions with the edge coefficients raised
        by (dkte_n_mm, dkre_n_mm) N/mm."""
        lo, hi = engagement(self._cutting, self.ref_ae_mm)
        c = self._teeth * self.ref_ap_mm * self.ref_k / TWO_PI
        fz = self.ref_fz_mm
        sf, sn = span_integral(
            self._ktc * fz, self._krc * fz, self._kte + dkte_n_mm, self._kre + dkre_n_mm, lo, hi
        )
        return math.hypot(c * sf, c * sn)

    # -- what it knows ------------------------------------------------------------------------------------
    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]

    def reference(self) -> WearReference | None:
        if not self.learned:
            return None
        return WearReference(self.ref_ae_mm, self.ref_ap_mm, self.ref_fz_mm, self.ref_k, self.ref_dkte_n_mm,
                             self.ref_dkre_n_mm, self.ref_force_n)  # fmt: skip

    def record(self) -> ToolRecord:
        """The tool's record now: its reference, its cut length over every run, the growth this run
        measured (the record it started from: its growth until this run measures one)."""
        start = self.start
        growth: float | None = None if math.isnan(self.growth_pct) else self.growth_pct
        top: float | None = None if math.isnan(self.max_growth_pct) else self.max_growth_pct
        if start is not None:
            growth = start.growth_pct if growth is None else growth
            if start.max_growth_pct is not None and (top is None or start.max_growth_pct > top):
                top = start.max_growth_pct
        return ToolRecord(self.tool, self.material, self.cut_length_mm, self.reference(), growth, top,
                          self.level_name)  # fmt: skip

    def state(self) -> dict[str, Any]:
        """For the state (docs/api.md ``wear``): the record's fields and the monitor's own."""
        ref = self.reference()
        g, top = self.growth_pct, self.max_growth_pct
        return {
            "enabled": self.on, "tool": self.tool, "material": self.material, "level": self.level_name,
            "growth_pct": None if math.isnan(g) else g, "max_growth_pct": None if math.isnan(top) else top,
            "warning_pct": self.warning_pct, "alarm_pct": self.alarm_pct,
            "alarm_reaction": self.params.alarm_reaction,
            "cut_length_mm": self.cut_length_mm, "run_cut_length_mm": self.run_cut_mm,
            "learned_revolutions": self._learned_revs if self.start is None else None,
            "learn_revolutions": self._learn_n, "from_record": self.start is not None,
            "reference": None if ref is None else {
                "ae_mm": ref.ae_mm, "ap_mm": ref.ap_mm, "fz_mm": ref.fz_mm, "k_scale": ref.k_scale,
                "dkte_n_mm": ref.dkte_n_mm, "dkre_n_mm": ref.dkre_n_mm, "force_n": ref.force_n},
            "dkte_n_mm": None if math.isnan(self.dkte_n_mm) else self.dkte_n_mm,
            "dkre_n_mm": None if math.isnan(self.dkre_n_mm) else self.dkre_n_mm,
            "revolutions": self.revolutions, "skipped_revolutions": self.skipped,
            "step_revolutions": self.steps,
        }  # fmt: skip
