"""Fault detectors: judge the measured signals, never the injected-fault flags. Pure: no clock, no threads.

:class:`FaultDetectors` watches one sample at a time and returns events ``(kind, detail)``: kind is
``"fault_detected"`` at the onset of a condition and ``"fault_cleared"`` when it ends. The conditions,
with their thresholds in :class:`controller.supervision.overload.SafetyParams`:

- ``dropout`` — the raw force or the mean force F is NaN or infinite.
- ``stale`` — the raw pair (F_f, F_fn) repeats bit-identically, non-zero, for more than
  ``stale_samples`` samples. A real dynamometer's noise makes consecutive samples differ; the tooth
  passing makes the noise-free signal differ too wherever it is non-zero.
- ``spike`` — a single raw sample deviates by more than ``spike_n`` (N, magnitude of the pair) from the
  sample at the same tooth position one revolution before **and** one revolution after, in the same
  direction, while its neighbours in time do not (each deviates by less than half as much). The raw
  signal jumps by ~100 N at every tooth entry, so a plain jump test cannot see a 25 N spike; the
  revolution-periodic comparison can, a step in the cut (which differs from one side only) does not
  trigger it, nor does a change of depth, feed or material (it moves every sample of a tooth pass). The
  comparison presumes the same cut in the three revolutions: where the width of cut at the sample lay
  beyond its value one revolution before and one after, on the same side, by more than
  ``SPIKE_SAME_CUT_UM``, the tool dipped into (or out of) the material for that revolution and a
  tooth's last sample, the one whose engagement ends within it, changed on its own (by ~0.5 N per µm
  of width, up to ~1.5 N/µm in a sliver of a cut): that difference is the cut's, not the sensor's, and
  is not judged (the paper's bursting loop moves the slide so 3–20 % of the time; the other
  controllers do not). It needs a whole number of samples per revolution (6000 rpm at 5 kHz: 50) and
  is inactive otherwise (``spike_active``); it reports one revolution and one sample late (10.2 ms at
  6000 rpm).
- ``stuck`` — commanded and actual slide differ by more than ``stuck_um`` while the slide does not move
  (< 1e-6 µm per sample), for longer than ``stuck_s``. A healthy guide closes any gap of 20 µm at
  ≥ 0.8 µm per sample (τ = 5 ms), so it never qualifies.
- ``tool_breakage`` — with the tool in the cut (actual width of cut > 0.02 mm), F falls below
  ``breakage_frac`` × its recent level (an exponential mean with time constant ``level_tau_s`` that was
  ≥ ``breakage_min_n``) for longer than ``breakage_s``. Ends when F is back above the fraction of the
  level it had at the onset.
- ``inclusion`` — F rises above (1 + ``inclusion_rise``) × its recent level (≥ ``inclusion_min_n``): a
  hard inclusion or a sudden harder material. Ends when F has come back below the rise threshold of the
  (meanwhile adapted) level. Call :meth:`FaultDetectors.rebase` after a deliberate change of the operating
  point (feed, spindle speed), which changes the force on purpose.
- ``lagging_loop`` — the live loop's health (tick lateness, real-time factor, overruns), judged by
  :func:`judge_loop_health`; the loop measures, this function decides.

The per-sample path (:meth:`FaultDetectors.update`) is a handful of float comparisons and list stores.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Final

from ..params import SafetyParams
from .alarms import CONDITIONS as CONDITIONS
from .alarms import LAGGING_LOOP

FAULT_DETECTED = "fault_detected"
FAULT_CLEARED = "fault_cleared"
# the width of cut at a spike candidate beyond both revolution neighbours' (same side) by more than this
# (µm): the cut changed for that revolution and is not judged (below it a tooth's last sample moves by at
# most ~7.5 N, half the default spike_n)
SPIKE_SAME_CUT_UM: Final = 5.0
IN_CUT_MM: Final = 0.02  # a width of cut (mm) above which the tool is in the cut

Event = tuple[str, str]  # (kind, detail); detail starts with the condition name


class FaultDetectors:
    """All per-sample detectors of one run. ``ts_s``: sample interval (s); ``samples_per_rev``: samples
    per spindle revolution (may be fractional; the spike detector then stays inactive)."""

    def __init__(self, params: SafetyParams, ts_s: float, samples_per_rev: float) -> None:
        self.params = params
        self.ts_s = ts_s
        self._stuck_n = max(1, math.ceil(params.stuck_s / ts_s))
        self._break_n = max(1, math.ceil(params.breakage_s / ts_s))
        self._alpha = min(1.0, ts_s / params.level_tau_s)
        # thresholds cached as plain attributes: the per-sample path reads them without indirection
        self._stale_n = params.stale_samples
        self._stuck_um = params.stuck_um
        self._spike_axis = params.spike_n / math.sqrt(2.0)
        self._lo_frac = params.breakage_frac
        self._hi_frac = 1.0 + params.inclusion_rise
        self.set_revolution(samples_per_rev)
        self.reset(math.nan)

    def set_revolution(self, samples_per_rev: float) -> None:
        """Resize the spike detector's window after a spindle-speed change."""
        m = round(samples_per_rev)
        self.spike_active = m >= 2 and abs(samples_per_rev - m) < 1e-9
        self._m = m if self.spike_active else 0
        # the candidate is the sample m + 1 back: its revolution neighbours and theirs in time are kept
        n = 2 * self._m + 3
        self._last = n - 1
        self._buf_f = [math.nan] * n  # raw F_f of the last 2m + 1 samples (NaN: not yet seen)
        self._buf_n = [math.nan] * n
        self._buf_ae = [math.nan] * n  # actual width of cut (mm) of the same samples
        self._pos = 0

    @property
    def spike_ready(self) -> bool:
        """Whether the spike detector would judge a spike in the next sample: active, with a whole
        history (for two revolutions after a reset or a re-engagement it has none)."""
        return self.spike_active and all(v - v == 0.0 for v in self._buf_f)

    def reset(self, force_n: float) -> None:
        """A new run; ``force_n`` is the first mean force (seeds the recent level)."""
        self.active: set[str] = set()
        self._prev_f = self._prev_n = math.nan
        self._same = 0
        self._stuck = 0
        self._low = 0
        self._break_ref = 0.0
        self._buf_f[:] = [math.nan] * len(self._buf_f)
        self._buf_n[:] = [math.nan] * len(self._buf_n)
        self._buf_ae[:] = [math.nan] * len(self._buf_ae)
        self._pos = 0
        self.level_n = force_n if math.isfinite(force_n) else math.nan
        self._level_hold = 0

    def hold_level(self, samples: int) -> None:
        """For the next ``samples`` samples the recent level follows the force and the level detectors
        (tool breakage, inclusion) stay quiet: the force is being brought back on purpose, e.g. into the
        cut after a recovery from a retract."""
        self._level_hold = samples

    def reengage(self, samples: int) -> None:
        """The tool is brought into the cut on purpose (a repeat pass enters a block or hands back to the
        force controller): for the next ``samples`` samples the level detectors stay quiet while the
        recent level follows the force, and the spike detector's revolution history starts afresh (a
        revolution half in and half out of the cut is no spike)."""
        self.hold_level(samples)
        self._buf_f[:] = [math.nan] * len(self._buf_f)
        self._buf_n[:] = [math.nan] * len(self._buf_n)
        self._buf_ae[:] = [math.nan] * len(self._buf_ae)

    def rebase(self, force_n: float) -> None:
        """The operating point was changed on purpose: restart the recent level from ``force_n`` (N)."""
        if math.isfinite(force_n):
            self.level_n = force_n

    # -- the per-sample path -------------------------------------------------------------------
    def update(
        self,
        force_n: float,
        ff_n: float,
        ffn_n: float,
        command_um: float,
        slide_um: float,
        prev_slide_um: float,
        ae_mm: float,
    ) -> list[Event] | None:
        """One sample: mean force F (N), raw pair (N), slide command and actual position now and one
        sample before (µm), actual width of cut (mm). Returns the events of this sample, or None.

        Written for speed (≈ 2 µs): the common healthy sample takes only the first comparison of each
        test; the rare branches do the work."""
        out: list[Event] | None = None
        active = self.active
        # dropout: x − x ≠ 0 exactly for NaN and ±inf
        bad = (force_n + ff_n + ffn_n) - (force_n + ff_n + ffn_n) != 0.0
        if (bad or active) and bad != ("dropout" in active):  # the healthy sample skips the set lookup
            out = self._toggle(out, "dropout", bad, "dynamometer delivers no finite value")
        # stale signal
        if ff_n == self._prev_f and ffn_n == self._prev_n and (ff_n != 0.0 or ffn_n != 0.0):
            self._same += 1
            if self._same == self._stale_n + 1:
                out = self._toggle(
                    out,
                    "stale",
                    True,
                    f"raw force identical for {self._same} samples ({ff_n:.3f}, {ffn_n:.3f}) N",
                )
        elif self._same:
            if self._same > self._stale_n:
                out = self._toggle(out, "stale", False, "raw force changes again")
            self._same = 0
        self._prev_f = ff_n
        self._prev_n = ffn_n
        # spike: the sample m + 1 back against one revolution before and after it
        m = self._m
        if m:
            bf, bn = self._buf_f, self._buf_n
            pos = self._pos
            bf[pos] = ff_n
            bn[pos] = ffn_n
            self._buf_ae[pos] = ae_mm
            self._pos = pos + 1 if pos < self._last else 0
            c = pos - m - 1  # negative indices wrap: the ring has 2m + 3 slots
            d2f = bf[c] - bf[c + m]
            d2n = bn[c] - bn[c + m]
            t = self._spike_axis  # |d| > spike_n needs one component beyond spike_n/√2: a cheap prefilter
            if not (-t < d2f < t and -t < d2n < t):
                out = self._spike(out, c, d2f, d2n)
        # stuck slide: a gap that the slide does not work on
        gap = command_um - slide_um
        if (gap > self._stuck_um or gap < -self._stuck_um) and -1e-6 < slide_um - prev_slide_um < 1e-6:
            self._stuck += 1
            if self._stuck == self._stuck_n + 1:
                out = self._toggle(
                    out,
                    "stuck",
                    True,
                    f"slide at {slide_um:+.1f} µm does not follow the command {command_um:+.1f} µm",
                )
        elif self._stuck:
            if self._stuck > self._stuck_n:
                out = self._toggle(out, "stuck", False, "slide follows the command again")
            self._stuck = 0
        # force level: tool breakage and inclusion, judged on a valid signal only
        if bad:
            return out
        if self._level_hold:
            self._level_hold -= 1
            self.level_n = force_n
            return out
        level = self.level_n
        if active or self._low or not (self._lo_frac * level <= force_n <= self._hi_frac * level):
            if "stale" in active:
                return out
            out = self._level(out, force_n, level, ae_mm)
            if "tool_breakage" in active:  # the level freezes so that the collapse stays visible
                return out
            level = self.level_n
        self.level_n = level + self._alpha * (force_n - level)
        return out

    def _spike(self, out: list[Event] | None, c: int, d2f: float, d2n: float) -> list[Event] | None:
        """Judge the candidate at ring index ``c`` (negative: wrapped), whose deviation from one revolution
        later is (d2f, d2n)."""
        m = self._m
        bf, bn = self._buf_f, self._buf_n
        d1f = bf[c] - bf[c - m]
        d1n = bn[c] - bn[c - m]
        thr2 = self.params.spike_n * self.params.spike_n
        e2 = d1f * d1f + d1n * d1n
        g2 = d2f * d2f + d2n * d2n
        if not (e2 > thr2 and g2 > thr2 and d1f * d2f + d1n * d2n > 0.0):
            return out
        # a single sample: its neighbours in time deviate (squared) by less than a quarter as much
        for j in (c - 1, c + 1):
            a = bf[j] - bf[j - m]
            b = bn[j] - bn[j - m]
            if 4.0 * (a * a + b * b) >= e2:
                return out
            a = bf[j] - bf[j + m]
            b = bn[j] - bn[j + m]
            if 4.0 * (a * a + b * b) >= g2:
                return out
        ba = self._buf_ae
        w1 = (ba[c] - ba[c - m]) * 1e3  # µm
        w2 = (ba[c] - ba[c + m]) * 1e3
        g = SPIKE_SAME_CUT_UM
        if ((w1 > g and w2 > g) or (w1 < -g and w2 < -g)) and not self._clear_of_teeth(c):
            return out  # the cut changed for that revolution, and a tooth's edge is near this sample
        out = out or []
        out.append((FAULT_DETECTED, f"spike: raw sample {m + 1} samples ago off its neighbours by "
                                    f"{math.hypot(d1f, d1n):.1f} N"))  # fmt: skip
        return out

    def _clear_of_teeth(self, c: int) -> bool:
        """No tooth near the candidate at ring index ``c``: one revolution before and after it the tool was
        in the cut (width above IN_CUT_MM, so a tooth's first sample is loud) and the sample and its
        neighbours in time were quiet, and so were its neighbours in its own revolution. A tooth's edge
        cannot then reach the candidate alone; the width of cut may have changed."""
        m = self._m
        ba = self._buf_ae
        if not (ba[c - m] > IN_CUT_MM and ba[c + m] > IN_CUT_MM):
            return False
        bf, bn = self._buf_f, self._buf_n
        q = 0.5 * self._spike_axis
        for j in (c - m - 1, c - m, c - m + 1, c - 1, c + 1, c + m - 1, c + m, c + m + 1):
            if not (-q < bf[j] < q and -q < bn[j] < q):
                return False
        return True

    def _level(
        self, out: list[Event] | None, force_n: float, level: float, ae_mm: float
    ) -> list[Event] | None:
        p = self.params
        active = self.active
        if level - level != 0.0:  # no valid level yet: start it here
            self.level_n = force_n
            return out
        if "tool_breakage" in active:
            if force_n > p.breakage_frac * self._break_ref:
                out = self._toggle(out, "tool_breakage", False, f"mean force back to {force_n:.2f} N")
                self._low = 0
        elif level >= p.breakage_min_n and force_n < p.breakage_frac * level and ae_mm > IN_CUT_MM:
            self._low += 1
            if self._low == 1:
                self._break_ref = level
            if self._low > self._break_n:
                out = self._toggle(
                    out,
                    "tool_breakage",
                    True,
                    f"mean force collapsed to {force_n:.2f} N "
                    f"from {self._break_ref:.2f} N with the tool in the cut",
                )
        else:
            self._low = 0
        rise = self._hi_frac
        if "inclusion" in active:
            if force_n < rise * level:
                out = self._toggle(out, "inclusion", False, f"mean force {force_n:.2f} N settled")
        elif level >= p.inclusion_min_n and force_n > rise * level:
            out = self._toggle(
                out,
                "inclusion",
                True,
                f"mean force rose to {force_n:.2f} N from "
                f"{level:.2f} N (> {rise:g}×): hard inclusion or harder material",
            )
        return out

    def _toggle(self, out: list[Event] | None, cond: str, on: bool, detail: str) -> list[Event]:
        if on:
            self.active.add(cond)
        else:
            self.active.discard(cond)
        out = out or []
        out.append((FAULT_DETECTED if on else FAULT_CLEARED, f"{cond}: {detail}"))
        return out


def judge_loop_health(
    health: Mapping[str, Any],
    *,
    speed: float | None = 1.0,
    min_rtf_ratio: float = 0.95,
    max_lateness_p99_ms: float = 25.0,
    prev_overruns: int = 0,
    min_new_overruns: int = 5,
    prev_dropped_s: float = 0.0,
) -> list[Event]:
    """The live loop's health figures → ``lagging_loop`` events (empty when healthy).

    ``health`` as the loop reports it: ``rtf`` (machine/wall time), ``lateness_p99_ms`` (ms, may be
    None), ``overruns`` (count since start), ``last_overruns`` (the latest names the controller that ran,
    which the overrun finding repeats). Lagging means any of: the real-time factor below
    ``min_rtf_ratio`` × the requested ``speed`` (not judged when ``speed`` is None, as fast as possible,
    or when rtf is 0, not stepping); the 99th percentile of tick lateness above ``max_lateness_p99_ms``
    (2.5 ticks of 10 ms); at least ``min_new_overruns`` overruns since ``prev_overruns`` (the count at the
    previous judgement); machine time dropped since ``prev_dropped_s`` (``dropped_s``: a stall longer than
    the loop's catch-up allowance, the live view froze). The machine's physics runs in machine time, so
    jitter harms only the live view's pacing: a single late tick that the loop caught up with is not an
    operator's alarm (it used to be, and every browser start-up on a 2-core machine latched one).
    """
    out: list[Event] = []
    rtf = health.get("rtf")
    if speed is not None and isinstance(rtf, int | float) and rtf > 0.0 and rtf < min_rtf_ratio * speed:
        out.append(
            (FAULT_DETECTED, f"{LAGGING_LOOP}: real-time factor {rtf:.3f} < {min_rtf_ratio * speed:.3f}")
        )
    lat = health.get("lateness_p99_ms")
    if isinstance(lat, int | float) and lat > max_lateness_p99_ms:
        out.append(
            (FAULT_DETECTED, f"{LAGGING_LOOP}: tick lateness p99 {lat:.1f} ms > {max_lateness_p99_ms:g} ms")
        )
    ov = health.get("overruns")
    dropped = health.get("dropped_s")
    if isinstance(dropped, int | float) and dropped > prev_dropped_s + 1e-9:
        out.append(
            (
                FAULT_DETECTED,
                f"{LAGGING_LOOP}: {1e3 * (dropped - prev_dropped_s):.0f} ms of machine "
                "time dropped (the loop stalled past its catch-up allowance)",
            )
        )
    if isinstance(ov, int) and ov - prev_overruns >= min_new_overruns:
        last = health.get("last_overruns") or [{}]
        ran = last[-1].get("controller") if isinstance(last[-1], dict) else None
        under = f"; controller {ran}" if isinstance(ran, str) and ran else ""
        out.append((FAULT_DETECTED, f"{LAGGING_LOOP}: {ov - prev_overruns} overrun(s) (ticks missed{under})"))
    return out
