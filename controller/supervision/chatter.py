"""Chatter detection in the measured force: non-synchronous energy against the spindle-synchronous force.

Forced vibration in milling repeats with the spindle: the tooth-passing harmonics are multiples of
N·f_sp and runout adds the once-per-revolution ones, so **every multiple of the spindle frequency f_sp
is treated as forced**. Regenerative chatter appears at a frequency that is not (a Hopf boundary: near a
mode, between two spindle harmonics). The detector separates the two by time-synchronous averaging in
the angle domain and compares the energy that remains with the energy of the force:

1. **Synchronous estimate** ŝ_k: the force a whole number of revolutions back *at the same cutter
   angle* (a comb filter with zeros at every multiple of f_sp/lag). Each sample's angle θ_k is the
   running integral of the spindle speed, so the comb stays on the same tooth position through a slow
   speed change (a ramp). Of the lags m = 1 … ``max_lag_revs`` revolutions, the ``comb_revs`` whose
   sample grid lies closest to θ_k − 2πm are averaged (8000 rpm at 5 kHz is 37.5 samples per
   revolution: lag 2 falls exactly on a sample, lag 1 half-way); a lag within 10⁻⁶ of a sample takes
   that sample, others are interpolated in angle by the 4-point Lagrange polynomial. Until every lag is
   in the history only lags on the grid are taken (at 6000 rpm judging starts after one revolution).
2. **Non-synchronous energy** over the last ``window_revs`` revolutions, at least
   ``window_min_samples`` samples (running sums, O(1) per sample): the synchronous part is g·ŝ with
   g ∈ [0, 2] fitted by least squares over the window, so a change of the force level (the cut
   deepening, the tool entering the stock: the waveform scales) is not counted; R² = Σ(s − g ŝ)²/n.
   White sensor noise of σ = ``noise_n`` leaves (1 + g²/M)σ² in R² (M = ``comb_revs``), which is
   subtracted: E = √max(0, R² − (1 + g²/M)σ²) is the excess
   non-synchronous rms (N). A non-synchronous sine of amplitude A at a phase advance of ε revolutions
   per lag gives E ≈ A/√2 · 2|sin πε| (M = 1).
3. **Force energy** S = √(max(Σs², Σŝ²)/n), its mean included (N): the level the chatter is compared
   with, the larger of now and a lag back (the tool leaving or entering the cut is judged against the
   larger force).
4. **Decision**: a sample counts when E > max(``min_rms_n``, ``ratio`` · S); it trips when the samples
   counted in a row span more than the comb's memory, lag + the window, plus ``hold_revs``
   revolutions. A change of the forced force (a step in the cut, a feed change) shows in the residual
   for exactly that memory, since the new state is synchronous again; chatter persists. Samples where
   the lagged energy Σŝ² is below ``level_ratio`` × Σs² (the force building up from a much lower
   level, e.g. entering the stock over a few revolutions, which no scaling fits) count neither way.
   Once tripped, E < ``clear_fraction`` × the threshold for ``clear_revs`` revolutions clears.
   ``min_rms_n`` keeps pure noise (or a σ underestimated) at a light cut from tripping.

Sources: the ratio of non-synchronous to synchronous (tooth-passing) energy as the chatter indicator
follows the spectral approaches of Altintas' chatter detection (CutPro / Harmonizer-like tools) and
E. Kuljanic, G. Totis, M. Sortino, "Development of an intelligent multisensor chatter detection
system in milling", Mech. Syst. Signal Process. 23 (2009); the once-per-revolution view of the same
separation is T. L. Schmitz, "Chatter recognition by a statistical evaluation of the synchronously
sampled audio signal", J. Sound Vib. 262 (2003) (a stable cut repeats once per revolution, chatter does
not). The time-synchronous average in the angle domain is that of gear diagnostics (P. D. McFadden,
"A revised model for the extraction of periodic waveforms by time domain averaging", Mech. Syst. Signal
Process. 1, 1987). The combination (a comb of whole revolutions on the sample grid, the level fit, the
noise variance subtracted, the hold beyond the comb's memory) is our own.

Limits, stated honestly:

- A chatter frequency within a small fraction of a comb zero (a multiple of f_sp/lag) is
  indistinguishable from forced vibration by any synchronous method on these samples: it passes
  attenuated by 2|sin πε|. A **flip** (period-doubling) chatter repeats every two tooth periods, i.e.
  once per revolution with two teeth, and is seen only while it grows fast. At 16 000 rpm
  (18.75 samples per revolution: lag 4) a Hopf chatter at an odd multiple of f_sp/2 is on a comb zero:
  the aliases of the forced force land on the same frequencies, so the samples cannot separate them.
- A change of speed by more than ``speed_jump`` (relative) from one sample to the next restarts the
  comb: the detector is blind for a lag + the window (a detection stays on meanwhile;
  only the clear logic ends it). So is it after a non-finite sample (a dropout), at speeds below
  ``min_rpm`` (which also sizes the history) and at fewer than 4 samples per revolution.
- The measured samples are interval means of a force whose tooth-entry edges carry energy far above
  the 2.5 kHz Nyquist frequency of 200 µs sampling; that energy aliases onto multiples of f_sp only
  where a whole number of samples spans a whole number of revolutions. Where no lag up to
  ``max_lag_revs`` falls on the grid (e.g. 22 000 rpm: 13.64 samples per revolution) the interpolation
  leaves part of the forced pulse in the residual (the ratio threshold, not the noise, then limits the
  sensitivity); a band-limited signal (a sensor with an anti-aliasing filter) interpolates well up to
  about f_s/5.
- With few samples per revolution (12 at 25 000 rpm) the window spans several revolutions and saturated
  chatter makes its energies jump from window to window: detection takes longer
  (``benchmarks/bench_chatter.py``).

Cost: per sample O(``max_lag_revs``) (one history sample located, O(1) at constant speed, and
interpolated per candidate lag) plus O(1) for the running sums; 12–19 µs per sample in CPython
(``python benchmarks/bench_chatter.py``). The module is plain Python, not in the mypyc-compiled set:
it is not on the simulator's per-sample path until it is wired in (floats and lists only, mypy --strict
clean, so the marker line can be added then and checked by a build).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from .chatter_params import ChatterParams as ChatterParams

TWO_PI: Final = 2.0 * math.pi
# a lag whose target angle lies within this fraction of a sample of one takes that sample
_ON_GRID: Final = 1e-6
# fewer samples per revolution leave no 4-point stencil one revolution back (75 000 rpm at 5 kHz)
MIN_SAMPLES_PER_REV: Final = 4.0
# the fitted level g of the synchronous part is kept in [0, MAX_GAIN]: a cut may double its force within
# a window (entering the stock), and a residual that is most of the signal must not be fitted away
MAX_GAIN: Final = 2.0
_REBASE_RAD: Final = TWO_PI * 1e5  # angles are shifted back by whole turns beyond this (keeps them exact)


class ChatterDetector:
    """Per-sample chatter detector of one force channel sampled every ``ts_s`` (s).

    :meth:`step` takes one measured force sample (N, any sign convention: the method is linear) and the
    spindle speed over that sample (1/min) and returns whether chatter is detected. After each step,
    ``nonsync_rms_n`` (E, N), ``force_rms_n`` (S, N), ``threshold_n`` (N), ``lag_revs`` and
    ``over_revs`` (the revolutions the samples counted in a row span; it trips beyond lag_revs + the
    window + hold_revs) hold the quantities judged (NaN while warming up: ``ready`` is False)."""

    def __init__(self, params: ChatterParams, ts_s: float) -> None:
        if not (math.isfinite(ts_s) and 0.0 < ts_s <= 0.1):
            raise ValueError(f"ts_s must lie in (0, 0.1] s, got {ts_s!r}")
        self.params = params
        self.ts_s = ts_s
        # the parameters the per-sample path reads, copied (a plain-Python dataclass is slow to read there)
        self._min_rpm = params.min_rpm
        self._speed_jump = params.speed_jump
        self._max_lag = params.max_lag_revs
        self._comb = params.comb_revs
        self._window_revs = params.window_revs
        self._window_min = params.window_min_samples
        self._ratio = params.ratio
        self._min_rms = params.min_rms_n
        self._hold = params.hold_revs
        self._clear_revs = params.clear_revs
        self._clear_fraction = params.clear_fraction
        self._level_ratio = params.level_ratio
        # the best-aligned lags of a sample: distance from the grid, lag, sample before, fraction beyond
        self._best_d = [0.0] * params.comb_revs
        self._best_m = [0] * params.comb_revs
        self._best_j = [0] * params.comb_revs
        self._best_u = [0.0] * params.comb_revs
        # the same at a constant speed: samples back and fraction, kept from sample to sample
        self._c_off = [0] * params.comb_revs
        self._c_u = [0.0] * params.comb_revs
        self._cached = False
        max_per_rev = 60.0 / (params.min_rpm * ts_s)
        longest = max(params.max_lag_revs, params.window_revs)
        slack = params.window_min_samples + 8  # the least window, the interpolation stencil
        self.capacity = math.ceil(longest * max_per_rev * (1.0 + params.speed_jump)) + slack
        self._noise2 = params.noise_n**2
        self._v = [0.0] * self.capacity  # force samples (N), ring buffer by absolute sample number
        self._w = [0.0] * self.capacity  # the second channel's (step_pair; 0 with one channel)
        self._a = [0.0] * self.capacity  # their angles (rad), increasing
        # per judged sample s², s·ŝ, ŝ² (N²), by the number of the judged sample
        self._ss = [0.0] * self.capacity
        self._sy = [0.0] * self.capacity
        self._yy = [0.0] * self.capacity
        self.detected = False
        self.reset()

    def reset(self) -> None:
        """A new run: empty history, nothing detected."""
        self.detected = False
        self._restart()

    def restart(self) -> None:
        """The cut was changed on purpose (the tool brought into the cut, a repeat pass entering a
        block): start the comb afresh, blind for a lag + the window; a detection stays until cleared."""
        self._restart()

    def _restart(self) -> None:
        """Empty the history and the means (a speed step, a dropout); the detection state is kept."""
        self._k = 0  # samples since the restart (the history holds the last _hist of them)
        self._hist = 0
        self._theta = 0.0
        self._rpm = 0.0
        self._n_res = 0  # residuals since the restart
        self._wlen = 0  # residuals in the running sums
        self._sum_ss = self._sum_sy = self._sum_yy = 0.0
        # revolutions spanned by the samples counted in a row, and by those below the clearing level
        self.over_revs = self._under_revs = 0.0
        self.ready = False
        self.lag_revs = 0  # the longest lag of the comb at the last sample judged (rev; 0: none yet)
        self._cached = False
        self.nonsync_rms_n = self.force_rms_n = self.threshold_n = math.nan

    def _locate(self, m: int, target: float, per_rev: float) -> tuple[float, int, float]:
        """Where the target angle of the lag of m revolutions lies on the sample grid: (its distance from
        the grid in samples, the sample j before it, the fraction u beyond j; u = 0: on the sample j)."""
        cap = self.capacity
        a = self._a
        k = self._k  # the current sample is k (not yet stored); history is k − n … k − 1
        j = min(k - 3, max(k - self._hist + 1, math.floor(k - m * per_rev)))
        while j > k - self._hist + 1 and a[j % cap] > target:
            j -= 1
        while j < k - 3 and a[(j + 1) % cap] <= target:
            j += 1
        a0 = a[j % cap]
        u = (target - a0) / (a[(j + 1) % cap] - a0)
        if u < _ON_GRID:
            return u, j, 0.0
        if u > 1.0 - _ON_GRID:
            return 1.0 - u, j + 1, 0.0
        return min(u, 1.0 - u), j, u

    def _at(self, j: int, u: float) -> tuple[float, float]:
        """Both channels at fractional position u from sample j: the sample, or the 4-point Lagrange
        polynomial through j − 1, j, j + 1, j + 2."""
        cap = self.capacity
        v, w = self._v, self._w
        if u == 0.0:
            return v[j % cap], w[j % cap]
        um, u1, u2 = u + 1.0, u - 1.0, u - 2.0
        c0 = -u * u1 * u2
        c1 = 3.0 * um * u1 * u2
        c2 = -3.0 * um * u * u2
        c3 = um * u * u1
        i0, i1, i2, i3 = (j - 1) % cap, j % cap, (j + 1) % cap, (j + 2) % cap
        return ((c0 * v[i0] + c1 * v[i1] + c2 * v[i2] + c3 * v[i3]) / 6.0,
                (c0 * w[i0] + c1 * w[i1] + c2 * w[i2] + c3 * w[i3]) / 6.0)  # fmt: skip

    def step(self, force_n: float, spindle_rpm: float) -> bool:
        """Judge one sample: force_n (N) measured over the sample, spindle_rpm (1/min) over it."""
        return self._step(force_n, 0.0, spindle_rpm, 1)

    def step_pair(self, force_n: float, second_n: float, spindle_rpm: float) -> bool:
        """Judge one sample of a force vector, two channels (N, e.g. the feed and the feed-normal force):
        their non-synchronous energies are summed, and so are their energies and noise shares, with one
        level fitted to both (a deeper cut scales both)."""
        if second_n - second_n != 0.0:  # not finite
            return self._step(second_n, 0.0, spindle_rpm, 2)  # a dropout restarts the comb
        return self._step(force_n, second_n, spindle_rpm, 2)

    def _step(self, force_n: float, second_n: float, spindle_rpm: float, channels: int) -> bool:
        # x − x == 0.0: x is finite (math.isfinite is a Python call from compiled code)
        finite = force_n - force_n == 0.0 and spindle_rpm - spindle_rpm == 0.0
        if not (finite and spindle_rpm >= self._min_rpm):
            self._restart()
            return self.detected
        per_rev = 60.0 / (spindle_rpm * self.ts_s)  # samples per revolution
        if per_rev < MIN_SAMPLES_PER_REV:
            self._restart()
            return self.detected
        if self._k and abs(spindle_rpm - self._rpm) > self._speed_jump * self._rpm:
            self._restart()
        same_speed = self._k > 0 and spindle_rpm == self._rpm
        self._rpm = spindle_rpm
        theta = self._theta + TWO_PI * self.ts_s * spindle_rpm / 60.0 if self._k else 0.0
        if theta > _REBASE_RAD:
            shift = TWO_PI * math.floor((theta - TWO_PI * (2 * self._max_lag + 2)) / TWO_PI)
            self._a = [x - shift for x in self._a]
            theta -= shift
        self._theta = theta
        self._hist = min(self._k, self.capacity)
        cap = self.capacity
        if self._hist >= 4:
            self._judge(force_n, second_n, theta, per_rev, same_speed, channels)
        i = self._k % cap
        self._v[i] = force_n
        self._w[i] = second_n
        self._a[i] = theta
        self._k += 1
        return self.detected

    def _judge(self, force_n: float, second_n: float, theta: float, per_rev: float, same_speed: bool,
               channels: int) -> None:  # fmt: skip
        comb = self._comb
        sync = sync2 = 0.0
        k = self._k
        if same_speed and self._cached:
            # at a constant speed the comb's lags and their places on the grid stay: one sample on
            for i in range(comb):
                v1, v2 = self._at(k - self._c_off[i], self._c_u[i])
                sync += v1
                sync2 += v2
            lag = self.lag_revs
        else:
            self._cached = False
            # lags whose 4-point stencil lies in the history: the oldest sample two samples before the target
            oldest = self._a[(k - self._hist) % self.capacity] + 2.0 * TWO_PI / per_rev
            avail = min(self._max_lag, math.floor((theta - oldest) / TWO_PI))
            if avail < comb:
                return
            # the comb best-aligned lags, in order of their distance from the grid (all on the grid count
            # as equal, the shorter first)
            best_d, best_m, best_j, best_u = self._best_d, self._best_m, self._best_j, self._best_u
            count = 0
            for m in range(1, avail + 1):
                d, j, u = self._locate(m, theta - TWO_PI * m, per_rev)
                if d < _ON_GRID:
                    d = _ON_GRID
                if count < comb:
                    pos = count
                    count += 1
                elif d < best_d[comb - 1]:
                    pos = comb - 1
                else:
                    continue
                while pos > 0 and best_d[pos - 1] > d:
                    best_d[pos], best_m[pos] = best_d[pos - 1], best_m[pos - 1]
                    best_j[pos], best_u[pos] = best_j[pos - 1], best_u[pos - 1]
                    pos -= 1
                best_d[pos], best_m[pos], best_j[pos], best_u[pos] = d, m, j, u
            # until every lag is in the history only lags on the grid are taken
            if avail < self._max_lag and best_d[comb - 1] > _ON_GRID:
                return
            lag = 0
            for i in range(comb):
                v1, v2 = self._at(best_j[i], best_u[i])
                sync += v1
                sync2 += v2
                lag = best_m[i] if best_m[i] > lag else lag
                self._c_off[i] = k - best_j[i]
                self._c_u[i] = best_u[i]
            self._cached = avail == self._max_lag
            self.lag_revs = lag
        sync /= comb
        sync2 /= comb
        length = max(round(self._window_revs * per_rev), self._window_min)
        self._push_window(force_n * force_n + second_n * second_n, force_n * sync + second_n * sync2,
                          sync * sync + sync2 * sync2, length)  # fmt: skip
        if self._n_res < length:
            return
        self.ready = True
        n, ss, sy, yy = self._wlen, self._sum_ss, self._sum_sy, self._sum_yy
        # the synchronous part is g·ŝ, g fitted over the window: a change of the force level (the cut
        # deepening, the tool entering the stock) scales the waveform and is not chatter
        g = min(MAX_GAIN, max(0.0, sy / yy)) if yy > 0.0 else 0.0
        r2 = max(0.0, ss - 2.0 * g * sy + g * g * yy) / n  # Σ(s − g ŝ)² / n
        e = math.sqrt(max(0.0, r2 - (1.0 + g * g / comb) * self._noise2 * channels))
        s = math.sqrt(max(yy, ss) / n)
        thr = max(self._min_rms, self._ratio * s)
        self.nonsync_rms_n, self.force_rms_n, self.threshold_n = e, s, thr
        rev = 1.0 / per_rev
        if yy < self._level_ratio * ss:
            pass  # the force is building up from a lower level: the sample does not count either way
        elif e > thr:
            self.over_revs += rev
            self._under_revs = 0.0
        elif e < self._clear_fraction * thr:
            self._under_revs += rev
            self.over_revs = 0.0
        else:
            self.over_revs = self._under_revs = 0.0
        # a change of the forced force shows in the residual for the lag plus the window, chatter persists
        if not self.detected and self.over_revs > lag + length * rev + self._hold:
            self.detected = True
        elif self.detected and self._under_revs >= self._clear_revs:
            self.detected = False

    def _push_window(self, ss: float, sy: float, yy: float, length: int) -> None:
        """Add one sample's s², s·ŝ and ŝ² (N², summed over the channels) to the running sums over the
        last ``length`` samples judged (fewer while they are not there yet); O(1) amortised, also when the
        length changes with the speed."""
        cap = self.capacity
        q = self._n_res
        i = q % cap
        self._ss[i] = ss
        self._sy[i] = sy
        self._yy[i] = yy
        self._n_res = q + 1
        target = min(min(length, cap), self._n_res)  # two arguments each: compiled natively
        if i == cap - 1:  # now and then summed afresh against rounding drift
            idx = [(q - j) % cap for j in range(target)]
            self._sum_ss = sum(self._ss[j] for j in idx)
            self._sum_sy = sum(self._sy[j] for j in idx)
            self._sum_yy = sum(self._yy[j] for j in idx)
            self._wlen = target
            return
        self._sum_ss += self._ss[i]
        self._sum_sy += self._sy[i]
        self._sum_yy += self._yy[i]
        self._wlen += 1
        while self._wlen > target:
            old = (q - self._wlen + 1) % cap
            self._sum_ss -= self._ss[old]
            self._sum_sy -= self._sy[old]
            self._sum_yy -= self._yy[old]
            self._wlen -= 1
        while self._wlen < target:
            old = (q - self._wlen) % cap
            self._sum_ss += self._ss[old]
            self._sum_sy += self._sy[old]
            self._sum_yy += self._yy[old]
            self._wlen += 1


FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ChatterTrace:
    """The detector over a recording: per sample the decision, E (N), S (N), the threshold (N; NaN
    while not ready) and the revolutions counted in a row (rev), and the time of the first detection (s
    from the first sample; None: none)."""

    detected: npt.NDArray[np.bool_]
    nonsync_rms_n: FloatArray
    force_rms_n: FloatArray
    threshold_n: FloatArray
    over_revs: FloatArray
    first_s: float | None


def detect_chatter(force_n: npt.ArrayLike, spindle_rpm: npt.ArrayLike, ts_s: float,
                   params: ChatterParams | None = None) -> ChatterTrace:  # fmt: skip
    """Run :class:`ChatterDetector` over a recorded force (N, one value per sample of ts_s s) and the
    spindle speed (1/min: one value per sample, or one for all)."""
    f = np.asarray(force_n, dtype=float).ravel()
    n = np.broadcast_to(np.asarray(spindle_rpm, dtype=float), f.shape)
    det = ChatterDetector(params or ChatterParams(), ts_s)
    out = np.zeros(f.size, dtype=bool)
    e = np.full(f.size, math.nan)
    s = np.full(f.size, math.nan)
    thr = np.full(f.size, math.nan)
    over = np.zeros(f.size)
    for i, (fi, ni) in enumerate(zip(f.tolist(), n.tolist(), strict=True)):
        out[i] = det.step(fi, ni)
        e[i], s[i], thr[i], over[i] = det.nonsync_rms_n, det.force_rms_n, det.threshold_n, det.over_revs
    hits = np.flatnonzero(out)
    return ChatterTrace(out, e, s, thr, over, float(hits[0]) * ts_s if hits.size else None)
