"""Amplitude spectra of sampled forces and the spindle's harmonics in them.

**Scaling.** :func:`amplitude_spectrum` removes the mean, applies a periodic (DFT-even) Hann window
w_n = ½ − ½ cos(2πn/N) and scales the one-sided DFT by 2/Σw (Σw = N/2): a sinusoid A·cos(2πf t + φ)
whose frequency lies on a bin (f = k/(N·Ts)) shows as A in that bin, and as A/2 in its two neighbours
(the Hann kernel is exactly three bins wide on the bin grid); the Nyquist bin (N even) is scaled by 1/Σw,
so A·cos(πn) shows as A; bin 0 holds |mean|. Off the grid a sinusoid shows in its nearest bin as
A·|sinc δ / (1 − δ²)| (δ the offset in bins, |δ| ≤ ½: at most 15.1 % low, the Hann window's scalloping)
plus the leakage of the other components.

**Whole revolutions.** Every forced component of a milling force repeats with the spindle: the tooth
harmonics k·N·f_sp and (with runout) the once-per-revolution ones k·f_sp, f_sp = n/60 (n in 1/min).
A window of m whole revolutions puts all of them on bins (bin k·m) and the scaling above gives their
amplitudes exactly; with m ≥ 2 no two harmonics share the three bins of the kernel.
:func:`whole_revolutions` picks such a length (the sample grid need not fit one revolution: 37.5
samples per revolution at 8000 rpm and Ts = 200 µs fit two).

**What the samples are.** A dynamometer sample here is the mean of the force over its 200 µs interval,
and every harmonic above the Nyquist frequency f_s/2 folds back: harmonic k of f_sp appears at
|k·f_sp − f_s·round(k·f_sp/f_s)|, attenuated by the interval mean's sinc(k·f_sp·Ts). Where f_s is a
whole multiple of f_sp (6000 rpm: 50×) the folded harmonics land on harmonics; elsewhere they do not,
and :func:`harmonic_marks` lists where the tooth harmonics fold to, so a forced peak between harmonics
is not taken for chatter. The spectrum is that of the samples, aliases included; the amplitude in a bin
is the sampled sequence's Fourier coefficient, not the continuous force's.

**Noise.** White noise of σ per sample gives each bin a mean square amplitude
(2σ)²·Σw²/(Σw)² = 6σ²/N with this window (:func:`noise_floor`, its root).

Units: the spectrum is in the unit of the signal (N for forces); frequencies in Hz; Ts in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

WINDOW = "hann"
MIN_SAMPLES = 4
# a window within this many samples of m·(samples per revolution) counts as whole: the spindle harmonics
# then lie within half of it in bins of theirs up to the Nyquist frequency (Hann: < 1e-4 low)
WHOLE_TOLERANCE = 0.02


def hann(n: int) -> FloatArray:
    """The periodic Hann window of n samples (w_0 = 0, symmetric about n/2; Σw = n/2)."""
    w: FloatArray = 0.5 - 0.5 * np.cos(2.0 * math.pi * np.arange(n) / n)
    return w


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum: ``freq_hz`` (0 … f_s/2, step ``resolution_hz``), ``amplitude`` (the
    signal's unit; see the module docstring for the scaling), the signal's ``mean``, the ``samples``
    transformed and the ``window``'s name."""

    freq_hz: FloatArray
    amplitude: FloatArray
    mean: float
    resolution_hz: float
    samples: int
    window: str = WINDOW

    def at(self, f_hz: float) -> float:
        """The amplitude in the bin nearest f_hz (Hz, in [0, f_s/2])."""
        if not (math.isfinite(f_hz) and 0.0 <= f_hz <= self.freq_hz[-1] + 0.5 * self.resolution_hz):
            raise ValueError(f"f_hz must lie in [0, {self.freq_hz[-1]:g}] Hz, got {f_hz!r}")
        return float(self.amplitude[min(len(self.amplitude) - 1, round(f_hz / self.resolution_hz))])


def amplitude_spectrum(x: npt.ArrayLike, ts_s: float) -> Spectrum:
    """The Hann-windowed amplitude spectrum of the samples x (any unit, one every ts_s s, all finite,
    at least MIN_SAMPLES)."""
    v = np.asarray(x, dtype=float).ravel()
    if v.size < MIN_SAMPLES:
        raise ValueError(f"a spectrum needs at least {MIN_SAMPLES} samples, got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ValueError("the samples must all be finite (a dropout's NaN has no spectrum)")
    if not (math.isfinite(ts_s) and ts_s > 0.0):
        raise ValueError(f"ts_s must be a sample time > 0 s, got {ts_s!r}")
    n = v.size
    mean = float(v.mean())
    w = hann(n)
    gain = float(w.sum())
    amp: FloatArray = np.abs(np.fft.rfft((v - mean) * w)) * (2.0 / gain)
    if n % 2 == 0:
        amp[-1] *= 0.5  # the Nyquist bin has no mirror image
    amp[0] = abs(mean)
    freq: FloatArray = np.asarray(np.fft.rfftfreq(n, ts_s), dtype=np.float64)
    return Spectrum(freq, amp, mean, 1.0 / (n * ts_s), n)


def noise_floor(sigma: float, n: int) -> float:
    """The root mean square amplitude a bin of :func:`amplitude_spectrum` shows for white noise of σ
    per sample over n samples (the unit of σ): 2σ·√(Σw²)/Σw = σ·√(6/n) for the Hann window."""
    if not (math.isfinite(sigma) and sigma >= 0.0) or n < MIN_SAMPLES:
        raise ValueError(f"sigma must be ≥ 0 and n ≥ {MIN_SAMPLES}, got {sigma!r}, {n!r}")
    return sigma * math.sqrt(6.0 / n)


def whole_revolutions(samples_per_rev: float, max_samples: int, *, min_revs: int = 2) -> tuple[int, int]:
    """(samples, revolutions): the longest window of at most max_samples samples that spans a whole
    number m ≥ min_revs of revolutions of samples_per_rev (> 0) samples each, within WHOLE_TOLERANCE of
    whole samples (harmonic k then lies k·e/samples_per_rev bins off its bin, e the miss in samples: at
    most e/2 up to the Nyquist frequency, whatever m). Where none does (a speed whose revolution is no
    simple fraction of the sample time), the m whose length lies closest to whole samples, the longer on
    a tie. (0, 0) when not even min_revs revolutions fit."""
    if not (math.isfinite(samples_per_rev) and samples_per_rev > 0.0):
        raise ValueError(f"samples_per_rev must be > 0, got {samples_per_rev!r}")
    if min_revs < 1:
        raise ValueError(f"min_revs must be ≥ 1, got {min_revs!r}")
    top = math.floor((max_samples + WHOLE_TOLERANCE) / samples_per_rev)
    if top < min_revs:
        return 0, 0
    m = np.arange(min_revs, top + 1)
    length = m * samples_per_rev
    miss = np.abs(length - np.round(length))
    whole = np.flatnonzero(miss <= WHOLE_TOLERANCE)
    # the longest whole one; else the closest to whole (np.argmin takes the first: search from the top)
    i = int(whole[-1]) if whole.size else len(m) - 1 - int(np.argmin(miss[::-1]))
    n = min(max_samples, round(float(length[i])))
    return n, int(m[i])


@dataclass(frozen=True)
class Harmonics:
    """The spindle's harmonics at n (1/min) with N teeth, sampled every Ts: the spindle frequency
    f_sp = n/60 and the tooth-passing frequency N·f_sp (Hz); ``spindle_hz`` every k·f_sp up to the Nyquist
    frequency (k = 1, 2, …; the tooth harmonics are those with k a multiple of N); ``aliases``
    (folded_hz, order) where each tooth harmonic between the Nyquist frequency and ``alias_limit_hz``
    folds to (order: its multiple of the tooth-passing frequency), leaving out those that land on an
    in-band spindle harmonic."""

    rpm: float
    teeth: int
    spindle_hz: float
    tooth_hz: float
    nyquist_hz: float
    harmonics_hz: tuple[float, ...]
    aliases: tuple[tuple[float, int], ...]
    alias_limit_hz: float

    @property
    def tooth_harmonics_hz(self) -> tuple[float, ...]:
        """The in-band tooth harmonics k·N·f_sp (Hz)."""
        return self.harmonics_hz[self.teeth - 1 :: self.teeth]


def folded(f_hz: float, fs_hz: float) -> float:
    """Where a component at f_hz (Hz, ≥ 0) appears when sampled at fs_hz: in [0, fs_hz/2]."""
    return abs(f_hz - fs_hz * round(f_hz / fs_hz))


def harmonic_marks(rpm: float, teeth: int, ts_s: float, *, alias_folds: float = 1.0) -> Harmonics:
    """The marks of a force spectrum at spindle speed rpm (1/min, > 0) with ``teeth`` teeth, sampled
    every ts_s (s): the spindle harmonics up to the Nyquist frequency and where the tooth harmonics up to
    ``alias_folds`` × the sampling frequency fold to (by default the first fold, from f_s/2 to f_s: beyond
    it the interval mean's sinc has cut a harmonic to a fifth or less, and the marks would crowd)."""
    if not (math.isfinite(rpm) and rpm > 0.0):
        raise ValueError(f"rpm must be a spindle speed > 0 1/min, got {rpm!r}")
    if not (isinstance(teeth, int) and teeth >= 1):
        raise ValueError(f"teeth must be a whole number ≥ 1, got {teeth!r}")
    if not (math.isfinite(ts_s) and ts_s > 0.0):
        raise ValueError(f"ts_s must be a sample time > 0 s, got {ts_s!r}")
    fs = 1.0 / ts_s
    nyq = 0.5 * fs
    f_sp = rpm / 60.0
    f_t = teeth * f_sp
    k_in = math.floor(nyq / f_sp * (1.0 + 1e-12))
    harm = tuple(k * f_sp for k in range(1, k_in + 1))
    limit = alias_folds * fs
    tol = 1e-6 * f_sp  # a fold this close to a spindle harmonic lands on it
    aliases = []
    for j in range(math.floor(nyq / f_t * (1.0 + 1e-12)) + 1, math.floor(limit / f_t) + 1):
        f = folded(j * f_t, fs)
        k = f / f_sp
        if abs(k - round(k)) * f_sp > tol:  # not on a spindle harmonic (nor on 0 Hz, the mean)
            aliases.append((f, j))
    return Harmonics(rpm, teeth, f_sp, f_t, nyq, harm, tuple(aliases), limit)


def peak_hold(freq_hz: FloatArray, amplitudes: FloatArray, max_points: int) -> tuple[FloatArray, FloatArray]:
    """At most max_points (≥ 2) points of spectra sharing the bins ``freq_hz`` (amplitudes: one row per
    spectrum), for drawing: consecutive bins in groups of g = ceil(bins / max_points), each row's largest
    amplitude in the group, placed at the group's middle frequency, so a peak keeps its height and moves
    by at most (g − 1)/2 bins (an average or a decimation would lower or drop it). Fewer bins come back
    unchanged."""
    if max_points < 2:
        raise ValueError(f"max_points must be ≥ 2, got {max_points!r}")
    a = np.atleast_2d(np.asarray(amplitudes, dtype=float))
    n = a.shape[1]
    if n != len(freq_hz):
        raise ValueError(f"amplitudes have {n} bins, freq_hz {len(freq_hz)}")
    if n <= max_points:
        return freq_hz, a
    group = math.ceil(n / max_points)
    pad = (-n) % group
    held: FloatArray = np.concatenate([a, np.full((a.shape[0], pad), -np.inf)], axis=1)
    held = held.reshape(a.shape[0], -1, group).max(axis=2)
    f = np.concatenate([freq_hz, np.full(pad, np.nan)]).reshape(-1, group)
    mid: FloatArray = np.nanmean(f, axis=1)
    return mid, held
