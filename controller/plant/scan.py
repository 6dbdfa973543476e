"""The measured stock of a part: a scan profile along the tool path, read from CSV.

A scan is what a probe or a line scanner measured of the real part before it is cut: for each path
position x (mm) the deviation of the real from the nominal width of cut, ``ae_offset_mm`` (mm, + more
stock towards the tool: the tool at its planned radial position cuts a_e = a_e0 + offset), and the axial
depth of cut ``ap_mm`` (mm, > 0). It becomes the workpiece's :class:`Profile` of each, piecewise linear
between the measured points, the end values beyond them, in place of a scenario's piecewise profiles.

The file: UTF-8 (a byte-order mark is allowed) text, comma-separated, a header naming at least the
columns ``x_mm``, ``ae_offset_mm`` and ``ap_mm`` in any order (other columns are ignored), then one row per
point, x strictly increasing; blank lines and lines starting with ``#`` are skipped. Anything else — an
empty or binary file, a file over 10 MB, a missing column, a row with too few fields, a value that is not
a finite number, x not increasing, a depth ≤ 0, fewer than two points — is a :class:`ScanError` naming the
file, the line (1-based; 0: the file as a whole) and the column; nothing of such a file is used.

A point cloud (PLY) becomes such a profile by its projection onto the path
(:mod:`controller.plant.point_cloud`); :func:`controller.plant.scan_file.read_scan` reads a file of either
kind.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .workpiece import MaterialZone, Profile, Workpiece

SCAN_COLUMNS = ("x_mm", "ae_offset_mm", "ap_mm")
MAX_SCAN_BYTES = 10 * 1024 * 1024
# control characters a text file does not hold (tab, line feed, carriage return are text)
_BINARY = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")


class ScanError(ValueError):
    """A scan file that cannot be used: ``path`` (as given), ``line`` (1-based, 0: the file as a whole),
    ``column`` (its header name, "" when none) and ``reason``."""

    def __init__(self, path: str, line: int, column: str, reason: str) -> None:
        self.path = path
        self.line = line
        self.column = column
        self.reason = reason
        where = ", ".join(([f"line {line}"] if line else []) + ([f"column {column}"] if column else []))
        super().__init__(f"{path}: {where}: {reason}" if where else f"{path}: {reason}")


@dataclass(frozen=True)
class Scan:
    """A measured stock profile: ``x_mm`` strictly increasing, ``ae_offset_mm`` (mm, + more stock) and
    ``ap_mm`` (mm, > 0) at each point; ``source`` names the file it was read from."""

    source: str
    x_mm: tuple[float, ...]
    ae_offset_mm: tuple[float, ...]
    ap_mm: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.x_mm)

    def profiles(self) -> tuple[Profile, Profile]:
        """(ae_offset_mm, ap_mm) as workpiece profiles of x."""
        return (Profile(tuple(zip(self.x_mm, self.ae_offset_mm, strict=True))),
                Profile(tuple(zip(self.x_mm, self.ap_mm, strict=True))))  # fmt: skip

    def workpiece(self, zones: tuple[MaterialZone, ...] = (), repeat_mm: float = 0.0) -> Workpiece:
        """The workpiece with this stock (and the given material zones, path repeat)."""
        off, ap = self.profiles()
        return Workpiece(ap_mm=ap, ae_offset_mm=off, zones=zones, repeat_mm=repeat_mm)


def parse_scan(data: bytes, name: str = "scan") -> Scan:
    """A scan from the bytes of a file; ``name`` names it in errors."""
    if len(data) > MAX_SCAN_BYTES:
        raise ScanError(name, 0, "", f"{len(data)} bytes, more than the {MAX_SCAN_BYTES} a scan may have")
    if not data.strip():
        raise ScanError(name, 0, "", "the file is empty: a header (x_mm, ae_offset_mm, ap_mm) and rows")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ScanError(name, line, "", "not UTF-8 text (a binary file?)") from None
    m = _BINARY.search(text)
    if m is not None:
        line = text.count("\n", 0, m.start()) + 1
        raise ScanError(name, line, "", f"a control character {m.group()!r}: a binary file, not CSV text")
    header: dict[str, int] | None = None
    xs: list[float] = []
    offs: list[float] = []
    aps: list[float] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if header is None:
            names = [f.lower() for f in fields]
            for col in SCAN_COLUMNS:
                if col not in names:
                    if all(_is_number(f) for f in fields):
                        raise ScanError(name, number, col, "no header: the first row must name the columns "
                                                           f"{', '.join(SCAN_COLUMNS)}")  # fmt: skip
                    raise ScanError(name, number, col, f"missing from the header ({', '.join(fields)})")
            dup = next((n for n in SCAN_COLUMNS if names.count(n) > 1), None)
            if dup is not None:
                raise ScanError(name, number, dup, "named twice in the header")
            header = {col: names.index(col) for col in SCAN_COLUMNS}
            continue
        values: dict[str, float] = {}
        for col, at in header.items():
            if at >= len(fields):
                raise ScanError(name, number, col, f"missing: the row has {len(fields)} fields")
            try:
                v = float(fields[at])
            except ValueError:
                raise ScanError(name, number, col, f"{fields[at]!r} is not a number") from None
            if not math.isfinite(v):
                raise ScanError(name, number, col, f"{fields[at]!r} is not a finite number")
            values[col] = v
        x = values["x_mm"]
        if xs and not x > xs[-1]:
            how = "repeats" if x == xs[-1] else "is below"
            raise ScanError(name, number, "x_mm", f"x = {x:g} mm {how} the previous point's {xs[-1]:g} mm: x "
                                                  "must increase strictly")  # fmt: skip
        if not values["ap_mm"] > 0.0:
            raise ScanError(name, number, "ap_mm", f"an axial depth must be > 0 mm, got {values['ap_mm']:g}")
        xs.append(x)
        offs.append(values["ae_offset_mm"])
        aps.append(values["ap_mm"])
    if header is None:
        raise ScanError(name, 0, "", "no header: the first row must name the columns "
                                     f"{', '.join(SCAN_COLUMNS)}")  # fmt: skip
    if len(xs) < 2:
        raise ScanError(name, 0, "", f"{len(xs)} point(s): a scan needs at least two rows")
    return Scan(name, tuple(xs), tuple(offs), tuple(aps))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
