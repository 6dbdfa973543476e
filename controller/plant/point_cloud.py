"""The measured stock of a part from a point cloud (PLY): the cloud projected onto the tool path.

**The frame.** The cloud's vertices are points on the stock's flank, the face the tool's flank meets,
in the frame of the pass (registration to it is the scanner software's job), in millimetres:

- ``x``: along the path, the program's X (the feed direction);
- ``y``: radial, the stock surface's distance beyond the nominal stock surface towards the tool (+ more
  stock): a point at y = 0 lies where the tool on its planned radial position cuts the nominal width a_e0,
  so y is what the scan CSV calls ``ae_offset_mm``;
- ``z``: axial, the height above the floor of the pass (the tool's end at its planned depth, + up the
  tool): the tool cuts the stock from z = 0 up to the stock's top, so the top is the axial depth a_p.

Points at z ≤ 0 (the part below the pass) are not in the cut and are left out; other vertex properties
(normals, colour, intensity) and other elements (faces of a mesh) are ignored.

**The projection** (:class:`CloudProjection`). The points in the cut are binned along x into bins of
``bin_mm`` aligned to whole multiples of it (x in [i·bin, (i+1)·bin) is bin i), and each bin gives one
profile point at its centre:

1. the median m of the bin's y and its median absolute deviation; a point whose |y − m| exceeds
   ``outlier_mads`` × 1.4826 × MAD (at least ``min_spread_mm``) is an outlier (a reflection, a chip, spray)
   and is left out of the bin;
2. the stock: the points left, in order of z, fall into runs split where two neighbours are more than
   ``top_gap_mm`` apart; the stock is the run with the most points (a few isolated points above or below
   the flank — weld spatter, a stray return — are not);
3. ``ap_mm`` = the top of the stock: its highest z plus half its mean spacing in z (the edge lies between
   the highest point seen and where the next would be: for a scan line of evenly spaced points at any
   phase this is the edge on average);
4. ``ae_offset_mm`` = the median y of the stock's points (the flank's mean position over the depth; the
   model cuts one width per x);
5. a bin with fewer than ``min_points`` points in its stock is empty.

Between the profile points the stock is linear (a :class:`~controller.plant.workpiece.Profile`), beyond
the first and last the end values hold, as for a scan CSV. An empty stretch (bins without points, a
scanner's shadow) up to ``max_gap_mm`` long is bridged linearly; a longer one is refused, naming its x
range: the stock there is unknown, and a straight line over it would be a guess.

**Accuracy.** A profile point stands at its bin's centre for points anywhere in the bin: its binning
error is at most the change of the stock over half a bin (slope × bin/2), for the offset and the depth
alike. The depth's estimate of the edge, from k scan lines in a bin with their points every s in z, is
within s/2 of it for one line and between s·(1 − 1/2k) below and s/2k above it for k lines (on average
s/(k+1) − s/2k low: s/12 at k = 2, 3; points scattered at random are left lower, up to about half their
spacing). Probe noise of σ on y enters the offset as σ·√(π/2n) for n points in a bin (the median's).

**The file.** PLY (ASCII, binary little- or big-endian) read by ``plyfile`` (the optional extra ``ply``),
at most :data:`MAX_CLOUD_BYTES`. Refused, as a :class:`~controller.plant.scan.ScanError` naming the file,
the line (ASCII; 0 otherwise) and the property, and changing nothing: not a PLY file (no ``ply`` magic), a
header or a row that cannot be parsed, no ``vertex`` element or no ``x``, ``y`` or ``z`` property, a
coordinate that is not a finite number (the vertex named), fewer than two bins with points in the cut, a
gap longer than ``max_gap_mm``.
"""

from __future__ import annotations

import io
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .scan import Scan, ScanError

MAX_CLOUD_BYTES = 64 * 1024 * 1024
PLY_MAGIC = b"ply"
AXES = ("x", "y", "z")
MAX_BIN_MM = 10.0
MAD_TO_SIGMA = 1.4826  # the MAD of a normal distribution times this is its σ


@dataclass(frozen=True)
class CloudProjection:
    """How a point cloud becomes a profile along the path (module docstring): ``bin_mm`` (mm, in (0, 10]) the
    bin width along x; ``min_points`` (≥ 1) the fewest points a bin needs; ``outlier_mads`` (> 0) the outlier
    bound in robust σ of y; ``min_spread_mm`` (≥ 0) the least outlier bound (mm, for a bin whose points
    agree exactly); ``top_gap_mm`` (> 0) the widest gap in z within the stock; ``max_gap_mm`` (≥ 0) the
    longest empty stretch along x that is bridged."""

    bin_mm: float = 0.05
    min_points: int = 3
    outlier_mads: float = 4.0
    min_spread_mm: float = 0.01
    top_gap_mm: float = 0.2
    max_gap_mm: float = 1.0

    def __post_init__(self) -> None:
        for name, lo, open_lo, hi, unit in (
            ("bin_mm", 0.0, True, MAX_BIN_MM, " mm"),
            ("min_points", 1, False, math.inf, ""),
            ("outlier_mads", 0.0, True, math.inf, ""),
            ("min_spread_mm", 0.0, False, math.inf, " mm"),
            ("top_gap_mm", 0.0, True, math.inf, " mm"),
            ("max_gap_mm", 0.0, False, math.inf, " mm"),
        ):
            v = getattr(self, name)
            kinds = int if name == "min_points" else int | float
            ok = not isinstance(v, bool) and isinstance(v, kinds) and math.isfinite(v)
            if not (ok and (v > lo if open_lo else v >= lo) and v <= hi):
                upper = f" and ≤ {hi:g}{unit}" if hi < math.inf else ""
                bound = f"{'>' if open_lo else '≥'} {lo:g}{unit}{upper}"
                raise ValueError(f"{name}: must be a number {bound}, got {v!r}")


def is_point_cloud(data: bytes) -> bool:
    """Whether the bytes begin as a PLY file does (the magic line ``ply``)."""
    head = data[:5]
    return head.startswith(PLY_MAGIC) and head[3:4] in (b"\n", b"\r")


def read_point_cloud(data: bytes, name: str = "scan.ply") -> npt.NDArray[np.float64]:
    """The vertices of a PLY file's bytes as an (n, 3) array of (x, y, z), mm; ``name`` names the file in
    errors (module docstring for what is refused)."""
    if len(data) > MAX_CLOUD_BYTES:
        raise ScanError(name, 0, "", f"{len(data)} bytes, more than the {MAX_CLOUD_BYTES} a point cloud may "
                                     "have")  # fmt: skip
    if not data.strip():
        raise ScanError(name, 0, "", "the file is empty: a PLY header and vertices")
    if not is_point_cloud(data):
        raise ScanError(name, 1, "", "not a PLY file: it must begin with the line 'ply'")
    try:
        import plyfile
    except ImportError:
        need = "reading a PLY point cloud needs plyfile: pip install 'millforce[ply]'"
        raise ScanError(name, 0, "", need) from None
    try:
        ply = plyfile.PlyData.read(io.BytesIO(data), mmap=False)
    except plyfile.PlyHeaderParseError as exc:
        raise ScanError(name, int(exc.line or 0), "", f"PLY header: {exc.message}") from None
    except plyfile.PlyElementParseError as exc:
        raise _row_error(name, data, exc) from None
    except (plyfile.PlyParseError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise ScanError(name, 0, "", f"not a readable PLY file ({exc})") from None
    names = [el.name for el in ply.elements]
    if "vertex" not in names:
        raise ScanError(name, 0, "", f"no 'vertex' element (elements: {', '.join(names) or 'none'})")
    vertex = ply["vertex"]
    props = [p.name for p in vertex.properties]
    for axis in AXES:
        if axis not in props:
            have = ", ".join(props) or "none"
            raise ScanError(name, 0, axis, f"the vertex element has no property {axis!r} (it has {have})")
    try:
        xyz = np.column_stack([np.asarray(vertex.data[a], dtype=np.float64) for a in AXES])
    except (TypeError, ValueError) as exc:
        raise ScanError(name, 0, "", f"vertex coordinates are not numbers ({exc})") from None
    bad = ~np.isfinite(xyz)
    if bad.any():
        row, col = (int(v) for v in np.argwhere(bad)[0])
        value = float(xyz[row, col])
        line = _ascii_row_line(data, "vertex", row)
        raise ScanError(name, line, AXES[col], f"vertex {row + 1}: {value!r} is not a finite number")
    return xyz


def _ascii_row_line(data: bytes, element: str, row: int) -> int:
    """The 1-based line of row ``row`` (0-based) of ``element`` in an ASCII PLY file, 0 in a binary one:
    after the header each row of each element is a line, the elements in their header order."""
    end = data.find(b"end_header")
    header = data[: max(end, 0)].decode("ascii", "replace").splitlines()
    if end < 0 or not any(h.split()[:2] == ["format", "ascii"] for h in header):
        return 0
    line = len(header) + 1 + row + 1
    for words in (h.split() for h in header):
        if len(words) == 3 and words[0] == "element":
            if words[1] == element:
                return line
            line += int(words[2]) if words[2].isdigit() else 0
    return 0


def _row_error(name: str, data: bytes, exc: Any) -> ScanError:
    """The ScanError of plyfile's error in a row of an element."""
    el, row = exc.element, exc.row
    prop = exc.prop.name if exc.prop is not None else ""
    if el is None or row is None:
        return ScanError(name, 0, prop, f"PLY data: {exc.message}")
    return ScanError(name, _ascii_row_line(data, el.name, row), prop, f"{el.name} {row + 1}: {exc.message}")


def project_cloud(
    xyz: npt.ArrayLike, name: str = "scan.ply", projection: CloudProjection | None = None
) -> Scan:
    """The stock profile of the points ``xyz`` ((n, 3): x, y, z in mm, the module's frame) along the path:
    one point per bin with points in the cut (module docstring); :class:`ScanError` on ``name`` when fewer
    than two bins have points or an empty stretch exceeds the projection's ``max_gap_mm``."""
    proj = projection or CloudProjection()
    pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(pts).all():
        raise ScanError(name, 0, "", "a vertex coordinate is not a finite number")
    pts = pts[pts[:, 2] > 0.0]
    if pts.shape[0] == 0:
        raise ScanError(name, 0, "z", "no point in the cut (z > 0 mm above the floor of the pass)")
    index = np.floor(pts[:, 0] / proj.bin_mm).astype(np.int64)
    order = np.argsort(index, kind="stable")
    index, pts = index[order], pts[order]
    starts = np.flatnonzero(np.diff(index, prepend=index[0] - 1))
    ends = np.append(starts[1:], index.size)
    xs: list[float] = []
    offs: list[float] = []
    aps: list[float] = []
    for a, b in zip(starts, ends, strict=True):
        point = _bin_point(pts[a:b, 1], pts[a:b, 2], proj)
        if point is not None:
            xs.append((float(index[a]) + 0.5) * proj.bin_mm)
            offs.append(point[0])
            aps.append(point[1])
    if len(xs) < 2:
        raise ScanError(name, 0, "", f"{len(xs)} bin(s) of {proj.bin_mm:g} mm along x with at least "
                                     f"{proj.min_points} points in the cut: a scan needs two")  # fmt: skip
    for x0, x1 in itertools.pairwise(xs):
        empty_mm = x1 - x0 - proj.bin_mm
        if empty_mm > proj.max_gap_mm + 1e-9:
            lo, hi = x0 + proj.bin_mm / 2, x1 - proj.bin_mm / 2
            raise ScanError(name, 0, "x", f"no points from x = {lo:.3f} to {hi:.3f} mm ({empty_mm:.3f} mm, "
                            f"longer than the {proj.max_gap_mm:g} mm bridged): the stock there is "
                            "unknown")  # fmt: skip
    return Scan(name, tuple(xs), tuple(offs), tuple(aps))


def _bin_point(
    y: npt.NDArray[np.float64], z: npt.NDArray[np.float64], proj: CloudProjection
) -> tuple[float, float] | None:
    """(ae_offset_mm, ap_mm) of one bin's points, or None when too few are left (steps 1–5)."""
    if y.size < proj.min_points:
        return None
    m = float(np.median(y))
    bound = max(proj.outlier_mads * MAD_TO_SIGMA * float(np.median(np.abs(y - m))), proj.min_spread_mm)
    keep = np.abs(y - m) <= bound
    order = np.argsort(z[keep], kind="stable")
    ys, zs = y[keep][order], z[keep][order]
    if zs.size < proj.min_points:
        return None
    # runs of z without a gap wider than top_gap_mm; the stock is the run with the most points
    cuts = np.flatnonzero(np.diff(zs) > proj.top_gap_mm) + 1
    first = np.concatenate(([0], cuts))
    last = np.concatenate((cuts, [zs.size])) - 1
    run = int(np.argmax(last - first))  # the first of the largest on a tie: the lower one
    lo, hi = int(first[run]), int(last[run])
    if hi - lo + 1 < proj.min_points:
        return None
    # the edge lies between the highest point and where the next would be: half a mean spacing above
    half_step = float(zs[hi] - zs[lo]) / (2 * (hi - lo)) if hi > lo else 0.0
    return float(np.median(ys[lo : hi + 1])), float(zs[hi]) + half_step


def read_cloud_scan(data: bytes, name: str = "scan.ply", projection: CloudProjection | None = None) -> Scan:
    """The stock profile of a PLY file's bytes (:func:`read_point_cloud`, then :func:`project_cloud`)."""
    return project_cloud(read_point_cloud(data, name), name, projection)
