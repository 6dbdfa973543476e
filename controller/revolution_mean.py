"""The controlled variable: moving mean of F_f and F_fn over one spindle revolution, combined by eq. 18.

The window spans W = M + f samples (M whole, 0 ≤ f < 1): the last M samples and the last fraction f of
the sample before them. At 6000 rpm W = 50 exactly; at 8000 rpm W = 37.5, and rounding W would leave the
tooth-passing ripple in the mean (which the estimator then fits). So each sample arrives with its "tail":
the part of its value that falls in its last fraction f (computed exactly by the force model), and the
window sum is Σ(last M samples) + tail(sample k−M). Running sums make a sample O(1); they are recomputed
from the buffer every ``capacity`` samples against rounding drift, and whenever a non-finite sample has
left the window (the mean is NaN while one is inside: a dropout must not be averaged away silently).
"""

from __future__ import annotations

import math


class RevolutionMean:
    """Moving mean over a (fractional) number of samples. ``capacity``: the longest window + 1."""

    def __init__(self, capacity: int) -> None:
        if capacity < 2:
            raise ValueError("capacity must be ≥ 2")
        self.capacity = capacity
        self.reset(window_samples=1.0)

    def reset(self, window_samples: float, ff_n: float = 0.0, ffn_n: float = 0.0) -> None:
        """Empty the window and fill it as if (ff_n, ffn_n) had been measured for ever."""
        c = self.capacity
        self._f = [ff_n] * c
        self._n = [ffn_n] * c
        self._tf = [0.0] * c
        self._tn = [0.0] * c
        self._pos = 0
        self._count = 0
        self.set_window(window_samples, fill_tails=(ff_n, ffn_n))

    def set_window(self, window_samples: float, fill_tails: tuple[float, float] | None = None) -> None:
        """Change the window length (samples per revolution); e.g. after a spindle-speed change."""
        if not (1.0 <= window_samples <= self.capacity - 1):
            raise ValueError(
                f"window of {window_samples:.2f} samples outside [1, {self.capacity - 1}]"
            )
        m = int(window_samples)
        self.window = window_samples
        self.m = m
        self.frac = window_samples - m
        if fill_tails is not None:
            self._tf = [fill_tails[0] * self.frac] * self.capacity
            self._tn = [fill_tails[1] * self.frac] * self.capacity
        self._resum()

    def _resum(self) -> None:
        c, m, pos = self.capacity, self.m, self._pos
        idx = [(pos - 1 - i) % c for i in range(m)]
        self._sf = sum(self._f[i] for i in idx)
        self._sn = sum(self._n[i] for i in idx)

    def push(self, ff_n: float, ffn_n: float, tail_ff: float, tail_ffn: float) -> tuple[float, float]:
        """Add one sample (value and tail); returns the window means (F_f, F_fn)."""
        c = self.capacity
        pos = self._pos
        j = pos - self.m  # sample k−M: leaves the whole part, its tail enters
        if j < 0:
            j += c
        fj, nj = self._f[j], self._n[j]
        self._sf += ff_n - fj
        self._sn += ffn_n - nj
        self._f[pos] = ff_n
        self._n[pos] = ffn_n
        self._tf[pos] = tail_ff
        self._tn[pos] = tail_ffn
        pos += 1
        self._pos = pos if pos < c else 0
        self._count += 1
        sf, sn = self._sf, self._sn
        if not (math.isfinite(sf) and math.isfinite(sn)) or self._count >= c:
            self._count = 0
            self._resum()
            sf, sn = self._sf, self._sn
        w = self.window
        return (sf + self._tf[j]) / w, (sn + self._tn[j]) / w

    @staticmethod
    def combine(mean_ff: float, mean_ffn: float) -> float:
        """Eq. 18: F = √(F_f,mean² + F_fn,mean²)."""
        return math.hypot(mean_ff, mean_ffn)
