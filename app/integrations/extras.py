"""The optional extras of the package and the message a flag gives when its extra is not installed."""

from __future__ import annotations

import importlib
from types import ModuleType

#: extra name -> the modules it provides (import names), as declared in pyproject.toml
EXTRAS: dict[str, tuple[str, ...]] = {
    "opcua": ("asyncua",),
    "metrics": ("prometheus_client",),
    "cluster": ("distributed",),
    "parquet": ("pyarrow", "pandas"),
    # the core's point-cloud scans (controller/plant/point_cloud.py names the extra in its own message)
    "ply": ("plyfile",),
}


class MissingExtraError(ImportError):
    """A feature was asked for whose optional dependency is not installed; the message names the flag
    and the extra to install."""


def require(extra: str, flag: str) -> list[ModuleType]:
    """Import the modules of ``extra`` (MissingExtraError when one is absent, naming ``flag``)."""
    out = []
    for name in EXTRAS[extra]:
        try:
            out.append(importlib.import_module(name))
        except ImportError:
            raise MissingExtraError(
                f"{flag} needs the optional extra '{extra}' ({name} is not installed): "
                f"pip install 'millforce[{extra}]'"
            ) from None
    return out
