"""The chatter watch of a run: a :class:`ChatterDetector` on the measured force vector, the feed and the
feed-normal force together (:meth:`ChatterDetector.step_pair`: their non-synchronous energy against their
energy), so that chatter is seen whichever of them its mode drives most. What a run does with it:
:mod:`controller.run.chatter`. Forces in N, speeds in 1/min."""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from ..supervision.chatter import ChatterDetector
from ..supervision.chatter_params import ChatterSettings


class ChatterWatch:
    """The detector of one run (``on``: the settings' ``detect``) and whether chatter is detected."""

    def __init__(self, settings: ChatterSettings, ts_s: float) -> None:
        self.settings = settings
        self.on = settings.detect
        self.reaction = settings.reaction
        self.detector = ChatterDetector(settings.detector, ts_s)
        self.detected = False

    def reset(self) -> None:
        """A new run."""
        self.detector.reset()
        self.detected = False

    def restart(self) -> None:
        """The cut was changed on purpose: the comb afresh, the detection kept until it clears."""
        self.detector.restart()

    def update(self, ff_n: float, ffn_n: float, spindle_rpm: float) -> int:
        """One sample: +1 at the onset of chatter, −1 at its end, else 0."""
        now = self.detector.step_pair(ff_n, ffn_n, spindle_rpm)
        if now == self.detected:
            return 0
        self.detected = now
        return 1 if now else -1

    def describe(self) -> str:
        """What the detector judges now, for the event log."""
        det = self.detector
        return (f"non-synchronous {det.nonsync_rms_n:.2f} N rms > {det.threshold_n:.2f} N "
                f"({det.force_rms_n:.2f} N force rms) in the feed and feed-normal force")  # fmt: skip
