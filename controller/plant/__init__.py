"""The machine and its parts: the guide (linear, or the magnet pair with its position loop), Y axis,
cutting force, dynamometer, revolution mean, produced surface, workpiece."""

from __future__ import annotations

from .axis import ConventionalAxis
from .cutting import ForceModel, mean_force_per_rev
from .dynamometer import Dynamometer
from .guide import Guide, LinearGuide
from .machine import Machine
from .magnet_pair import MagnetPair
from .magnetic_guide import MagnetPairGuide, make_guide
from .revolution_mean import RevolutionMean
from .structure import ModalStructure, Mode
from .surface import Surface
from .workpiece import MaterialZone, Profile, Workpiece

__all__ = [
    "ConventionalAxis",
    "Dynamometer",
    "ForceModel",
    "Guide",
    "LinearGuide",
    "Machine",
    "MagnetPair",
    "MagnetPairGuide",
    "MaterialZone",
    "ModalStructure",
    "Mode",
    "Profile",
    "RevolutionMean",
    "Surface",
    "Workpiece",
    "make_guide",
    "mean_force_per_rev",
]
