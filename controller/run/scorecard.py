"""The scorecard of a controller on a benchmark suite: the figures of its runs (controller.run.scoring)
summarised, the same rule for every controller.

- ``steady_rms_error_n``: the median, over the runs of every family but ``gain`` (whose forces scale with
  the gain), of each run's steady RMS force error (N).
- ``step_rms_error_n``: the median of each such run's after-step RMS error, over the runs with steps (N).
- ``saturated_share``: the share of all samples of all runs with the command at a limit (fraction).
- per process gain (the ``gain`` family): the median over the seeds of the 10–90 % rise time over the
  design's (``rise_ratio``; a run that never reaches 90 % counts as never risen and is left out of the
  median, ``never_risen`` counts it) and of the overshoot (%); ``rise_ratio_min``/``max`` and
  ``overshoot_pct_max`` over the gains.
- ``alarms``: the alarms raised in all runs; ``alarms_unprovoked``: those in the runs without an
  injected fault (every family but ``sensor``), the ones a controller can be blamed for.

Medians and sums of the same figures in the same order give the same bits: the scorecard of a seed list
is a pure function of the runs' figures, whatever order or process computed them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

# the family whose runs are injected faults, and the one whose forces scale with the process gain
FAULT_FAMILY = "sensor"
GAIN_FAMILY = "gain"


def _median(values: Iterable[float | None]) -> float | None:
    x = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(np.asarray(x, dtype=float))) if x else None


def _share(runs: Sequence[Mapping[str, Any]]) -> float | None:
    n = sum(int(r["figures"]["samples"]) for r in runs)
    return sum(int(r["figures"]["saturated_samples"]) for r in runs) / n if n else None


def _summary(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return {
        "runs": len(runs),
        "steady_rms_error_n": _median(r["figures"]["steady_rms_error_n"] for r in runs),
        "step_rms_error_n": _median(r["figures"]["step_rms_error_n"] for r in runs),
        "saturated_share": _share(runs),
        "alarms": sum(int(r["figures"]["alarms"]) for r in runs),
    }


def gain_table(runs: Sequence[Mapping[str, Any]], design_rise_s: float) -> list[dict[str, Any]]:
    """Per process gain (ascending): rise_ratio and overshoot_pct medians over the seeds, never_risen."""
    out = []
    for g in sorted({float(r["gain"]) for r in runs if r.get("gain") is not None}):
        at = [r["figures"] for r in runs if r.get("gain") == g]
        rises = [f["rise_time_s"] for f in at]
        out.append({
            "gain": g,
            "rise_ratio": _median(None if v is None else v / design_rise_s for v in rises),
            "rise_time_s": _median(rises),
            "overshoot_pct": _median(f["overshoot_pct"] for f in at),
            "never_risen": sum(1 for v in rises if v is None),
            "runs": len(at),
        })  # fmt: skip
    return out


def scorecard(runs: Sequence[Mapping[str, Any]], design_rise_s: float) -> dict[str, Any]:
    """The scorecard of one controller from its runs: each ``{"family", "case", "seed", "gain",
    "figures"}`` (figures of :func:`controller.run.scoring.run_figures`, the gain family's with rise time
    and overshoot); ``design_rise_s``: the design's 10–90 % rise time (s)."""
    tracking = [r for r in runs if r["family"] != GAIN_FAMILY]
    gains = gain_table([r for r in runs if r["family"] == GAIN_FAMILY], design_rise_s)
    ratios = [g["rise_ratio"] for g in gains if g["rise_ratio"] is not None]
    overs = [g["overshoot_pct"] for g in gains if g["overshoot_pct"] is not None]
    families: dict[str, Any] = {}
    for r in runs:
        families.setdefault(r["family"], []).append(r)
    return {
        "steady_rms_error_n": _median(r["figures"]["steady_rms_error_n"] for r in tracking),
        "step_rms_error_n": _median(r["figures"]["step_rms_error_n"] for r in tracking),
        "saturated_share": _share(runs),
        "rise_ratio_min": min(ratios) if ratios else None,
        "rise_ratio_max": max(ratios) if ratios else None,
        "overshoot_pct_max": max(overs) if overs else None,
        "never_risen": sum(g["never_risen"] for g in gains),
        "alarms": sum(int(r["figures"]["alarms"]) for r in runs),
        "alarms_unprovoked": sum(int(r["figures"]["alarms"]) for r in runs if r["family"] != FAULT_FAMILY),
        "runs": len(runs),
        "gains": gains,
        "families": {name: _summary(fr) for name, fr in families.items()},
    }
