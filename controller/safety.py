"""The one place where a slide command is made safe: finite and inside ±travel.

Every controller's output passes through :func:`safe_command` before it reaches the guide (the
simulator and the live loop call it), and the guide applies the same clamp to whatever it is given.
"""

from __future__ import annotations


def safe_command(command_um: float, last_um: float, travel_um: float) -> float:
    """``command_um`` clamped to ±travel_um; a NaN or infinite command holds ``last_um`` instead."""
    if command_um - command_um != 0.0:  # NaN or ±inf
        command_um = last_um
    if command_um > travel_um:
        return travel_um
    if command_um < -travel_um:
        return -travel_um
    return command_um
