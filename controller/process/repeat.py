"""The repeat pass: re-cut NC blocks along the plan over the surface the pass left, then hand the tool
back to the force loop where the pass left off.

A state machine of its own over the machine (tool engaged or clear of the material, feed, path
position) and the deviation monitor's blocks (their x range and planned radial position, their record
started anew). Each sample the simulator asks :meth:`RepeatPass.tick`, which moves the parts and answers
what the simulator has to do about it (re-arm the fault detectors, log the result, give the feed back,
hand over to the force controller): one of the ``ACT_*`` codes.

Phases: APPROACH (tool clear of the material at a block's start, feed 0, position control onto the
plan until settled) → CUT (engaged, fed through the block at the programmed feed; a contiguous next block
is cut in the same go) → … → RETURN (clear of the material, back to where the pass left off and to its
radial command) → REENTER (engaged and fed on, the position held until the revolution mean holds only
cutting: a revolution, the guide's dead time and the sample between command and measurement) → done.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

from ..plant.machine import Machine
from .deviation import DeviationMonitor

# settled when the radial position has been within SETTLE_UM of its target for SETTLE_SAMPLES samples
# (at most SETTLE_MAX_S)
SETTLE_UM: Final = 0.1
SETTLE_SAMPLES: Final = 25
SETTLE_MAX_S: Final = 2.0

PHASE_NONE: Final = 0
PHASE_APPROACH: Final = 1
PHASE_CUT: Final = 2
PHASE_RETURN: Final = 3
PHASE_REENTER: Final = 4

ACT_NONE: Final = 0
ACT_ENTERED: Final = 1  # the tool entered the material for a block (or the next contiguous one)
ACT_CUT_ALL: Final = 2  # every listed block is cut: the records are final, the tool returns
ACT_BACK: Final = 3  # the tool is back in the cut where the pass left off: the feed is the simulator's again
ACT_DONE: Final = 4  # the revolution mean holds only cutting: the force controller takes over


class RepeatPass:
    """One repeat pass at a time. ``target_um``: the radial position the tool is held at (µm, the plan
    while cutting, the pass's last command when it returns); ``queue``: the monitor's block indices
    still to cut, the present one first."""

    def __init__(self, ts_s: float) -> None:
        self.ts_s = ts_s
        self.reset()

    def reset(self) -> None:
        self.phase = PHASE_NONE
        self.queue: list[int] = []
        self.block = -1
        self.target_um = 0.0
        self._resume_x_mm = 0.0
        self._resume_um = 0.0
        self._settle_n = 0
        self._since_k = 0

    @property
    def active(self) -> bool:
        return self.phase != PHASE_NONE

    @property
    def cutting(self) -> bool:
        """Fed through a block: the programmed feed is the pass's."""
        return self.phase == PHASE_CUT

    def start(self, machine: Machine, monitor: DeviationMonitor, blocks: list[int], radial_command_um: float,
              k: int) -> None:  # fmt: skip
        """Begin with the monitor's block indices ``blocks`` (path order) from the present position."""
        self._resume_x_mm = machine.x_mm
        self._resume_um = radial_command_um
        self.queue = list(blocks)
        machine.surface.new_pass()
        self._start_block(machine, monitor, self.queue[0], k)

    def _start_block(self, machine: Machine, monitor: DeviationMonitor, i: int, k: int) -> None:
        """The tool clear of the material at block i's start, on its planned path."""
        machine.engaged = False
        machine.set_feed(0.0)
        machine.move_to(monitor.x_range(i)[0])
        monitor.begin_repeat(i)
        self.block = i
        self.target_um = monitor.planned_of(i)
        self._enter(PHASE_APPROACH, k)

    def _enter(self, phase: int, k: int) -> None:
        self.phase = phase
        self._settle_n = 0
        self._since_k = k

    def _settled(self, machine: Machine, k: int) -> bool:
        near = abs(machine.radial_um - self.target_um) <= SETTLE_UM
        self._settle_n = self._settle_n + 1 if near else 0
        return self._settle_n >= SETTLE_SAMPLES or (k - self._since_k) * self.ts_s >= SETTLE_MAX_S

    def tick(self, machine: Machine, monitor: DeviationMonitor, k: int, cut_feed_mm_s: float) -> int:
        """Advance by one sample (k: the simulator's sample count); ``cut_feed_mm_s`` the feed a block
        is cut at (the programmed feed, 0 under a feed hold). Returns an ``ACT_*`` code."""
        phase = self.phase
        if phase == PHASE_APPROACH:
            if self._settled(machine, k):
                machine.engaged = True
                machine.set_feed(cut_feed_mm_s)
                self._enter(PHASE_CUT, k)
                return ACT_ENTERED
        elif phase == PHASE_CUT:
            i = self.block
            end = monitor.x_range(i)[1]
            if machine.x_mm >= end:
                q = self.queue
                q.pop(0)
                if q and monitor.x_range(q[0])[0] == end:  # the next block follows on: keep cutting
                    self.block = q[0]
                    self.target_um = monitor.planned_of(q[0])
                    monitor.begin_repeat(q[0])
                    return ACT_ENTERED
                if q:
                    self._start_block(machine, monitor, q[0], k)
                    return ACT_NONE
                machine.engaged = False
                machine.set_feed(0.0)
                machine.move_to(self._resume_x_mm)
                self.block = -1
                self.target_um = self._resume_um
                self._enter(PHASE_RETURN, k)
                return ACT_CUT_ALL
        elif phase == PHASE_RETURN:
            if self._settled(machine, k):
                machine.engaged = True
                self._enter(PHASE_REENTER, k)
                return ACT_BACK
        elif phase == PHASE_REENTER and k - self._since_k >= self.reenter_samples(machine):
            self.phase = PHASE_NONE
            return ACT_DONE
        return ACT_NONE

    @staticmethod
    def reenter_samples(machine: Machine) -> int:
        """Samples from re-entering the cut until the revolution mean holds only cutting: a revolution
        and the guide's dead time, and the sample between command and measurement."""
        return math.ceil(machine.samples_per_rev) + machine.guide.delay_steps + 2
