"""A preallocated, bounded ring buffer of telemetry samples: one writer (the loop thread), many readers.

Storage is one float64 array of shape (slots, columns), allocated once. Sample number ``seq`` (1, 2, …,
never reused, monotonic across resets and scenario switches) lives in slot ``(seq − 1) % slots``.

Readers take no lock. The writer fills rows first and publishes them by advancing ``written`` afterwards
(an int assignment, atomic under the GIL), so every row with ``seq ≤ written`` is complete. A reader
copies what it wants and then re-reads ``written``: rows the writer may have overwritten meanwhile are
dropped. The buffer has ``max_write`` spare slots beyond ``capacity`` so that a writer in the middle of a
write never touches the newest ``capacity`` published rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Columns as stored. The per-estimator columns let readers pick "the active estimator's θ" cheaply at
# read time (see DERIVED) instead of storing it twice.
STORED = (
    "t_s", "x_mm", "reference_n", "force_n", "ff_n", "ffn_n", "command_um", "slide_um", "saturated",
    "active", "trace_p0", "trace_p1",
    "theta0_a1", "theta0_a2", "theta0_b0", "theta0_b1", "theta1_a1", "theta1_a2", "theta1_b0", "theta1_b1",
    "reach_min_n", "reach_max_n", "run_id",
)  # fmt: skip

# Fields computed from the stored ones: the active estimator's trace P and θ = [a1, a2, b0, b1].
DERIVED = {
    "trace_p": ("trace_p0", "trace_p1"),
    "theta_a1": ("theta0_a1", "theta1_a1"),
    "theta_a2": ("theta0_a2", "theta1_a2"),
    "theta_b0": ("theta0_b0", "theta1_b0"),
    "theta_b1": ("theta0_b1", "theta1_b1"),
}

# Every field a reader may ask for, in the documented order (docs/api.md, telemetry).
FIELDS = (
    "t_s", "x_mm", "reference_n", "force_n", "ff_n", "ffn_n", "command_um", "slide_um", "saturated",
    "active", "trace_p", "theta_a1", "theta_a2", "theta_b0", "theta_b1", "reach_min_n", "reach_max_n",
    "trace_p0", "trace_p1",
    "theta0_a1", "theta0_a2", "theta0_b0", "theta0_b1", "theta1_a1", "theta1_a2", "theta1_b0", "theta1_b1",
    "run_id",
)  # fmt: skip

BOOL_FIELDS = frozenset({"saturated"})
INT_FIELDS = frozenset({"active", "run_id"})  # NaN (no estimator) is reported as null

DEFAULT_CAPACITY = 300_000  # 60 s at 5 kHz
DEFAULT_MAX_WRITE = 10_000  # the longest single write (2 s of samples)


class Ring:
    """Bounded telemetry store. ``capacity``: rows readers can see; ``max_write``: longest write."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY, max_write: int = DEFAULT_MAX_WRITE) -> None:
        if capacity < 1 or max_write < 1:
            raise ValueError("capacity and max_write must be ≥ 1")
        self.capacity = capacity
        self.max_write = max_write
        self.slots = capacity + max_write
        self.columns = STORED
        self.index = {c: i for i, c in enumerate(STORED)}
        self._buf = np.full((self.slots, len(STORED)), np.nan)
        self.written = 0  # seq of the newest published row (0: none yet)

    # -- writer (one thread only) ----------------------------------------------------------------
    def write(self, rows: np.ndarray | Sequence[Sequence[float]]) -> int:
        """Append rows (n × len(STORED), n ≤ max_write); returns the new newest seq."""
        arr = np.asarray(rows, dtype=float)
        n = len(arr)
        if n == 0:
            return self.written
        if n > self.max_write or arr.ndim != 2 or arr.shape[1] != len(STORED):
            raise ValueError(f"write takes at most {self.max_write} rows of {len(STORED)} columns")
        start = self.written % self.slots
        end = start + n
        if end <= self.slots:
            self._buf[start:end] = arr
        else:
            k = self.slots - start
            self._buf[start:] = arr[:k]
            self._buf[: n - k] = arr[k:]
        self.written += n  # publish only after the rows are complete
        return self.written

    # -- readers (any thread) ---------------------------------------------------------------------
    @property
    def oldest(self) -> int:
        """seq of the oldest row a reader can still get (``written + 1`` when empty)."""
        return max(1, self.written - self.capacity + 1)

    def read(
        self, since: int = 0, *, every: int = 1, fields: Sequence[str] = FIELDS, limit: int | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Rows with ``seq > since`` and ``seq % every == 0`` (decimation aligned to seq, so successive
        reads decimate consistently), oldest first, at most ``limit`` of them. Returns (seq, columns)."""
        unknown = [f for f in fields if f not in DERIVED and f not in self.index]
        if unknown:
            raise KeyError(unknown[0])
        if every < 1:
            raise ValueError("every must be ≥ 1")
        newest = self.written
        first = max(since + 1, newest - self.capacity + 1, 1)
        first += (-first) % every  # the first seq ≥ first that is a multiple of every
        if first > newest:
            return np.empty(0, dtype=np.int64), {f: np.empty(0) for f in fields}
        seq = np.arange(first, newest + 1, every, dtype=np.int64)
        if limit is not None and len(seq) > limit:
            seq = seq[:limit]
        rows = self._buf[(seq - 1) % self.slots]  # fancy indexing copies
        # rows older than this may have been overwritten while we copied
        valid = seq > self.written - self.capacity
        if not valid.all():
            seq = seq[valid]
            rows = rows[valid]
        out: dict[str, np.ndarray] = {}
        ix = self.index
        for f in fields:
            if f in DERIVED:
                c0, c1 = DERIVED[f]
                act = rows[:, ix["active"]]
                out[f] = np.where(act == 1.0, rows[:, ix[c1]], np.where(act == 0.0, rows[:, ix[c0]], np.nan))
            else:
                out[f] = rows[:, ix[f]]
        return seq, out


def column_list(name: str, values: np.ndarray) -> list:
    """A column as a JSON-ready list: bools for flags, ints for indices, None for NaN/inf."""
    if name in BOOL_FIELDS:
        return (values != 0.0).tolist()
    finite = np.isfinite(values)
    if name in INT_FIELDS:
        lst = np.where(finite, values, 0.0).astype(np.int64).tolist()
        if not finite.all():
            for i in np.flatnonzero(~finite).tolist():
                lst[i] = None
        return lst
    lst = values.tolist()
    if not finite.all():
        for i in np.flatnonzero(~finite).tolist():
            lst[i] = None
    return lst
