"""A scan file of either kind: a profile CSV (:mod:`controller.plant.scan`) or a PLY point cloud projected
onto the path (:mod:`controller.plant.point_cloud`): a file that begins with the PLY magic line or whose
name ends in ``.ply`` is read as a point cloud (a ``.ply`` file without the magic is refused as not a PLY
file), any other as a CSV."""

from __future__ import annotations

from pathlib import Path

from .point_cloud import MAX_CLOUD_BYTES, CloudProjection, is_point_cloud, read_cloud_scan
from .scan import MAX_SCAN_BYTES, Scan, ScanError, parse_scan

PLY_SUFFIX = ".ply"


def read_scan(path: str | Path, projection: CloudProjection | None = None) -> Scan:
    """The scan in a file: a PLY point cloud (at most MAX_CLOUD_BYTES) projected with ``projection``
    (default :class:`CloudProjection`), else a scan CSV (at most MAX_SCAN_BYTES); :class:`ScanError`
    naming the file (as given), the line and the column otherwise."""
    name = str(path)
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_CLOUD_BYTES:
            raise ScanError(name, 0, "", f"the file has {size} bytes, more than the {MAX_CLOUD_BYTES} a "
                                         "point cloud may have")  # fmt: skip
        with p.open("rb") as f:
            head = f.read(8)
        if size > MAX_SCAN_BYTES and not (is_point_cloud(head) or name.lower().endswith(PLY_SUFFIX)):
            raise ScanError(name, 0, "", f"the file has {size} bytes, more than the {MAX_SCAN_BYTES} a scan "
                                         "may have")  # fmt: skip
        data = p.read_bytes()
    except OSError as exc:
        raise ScanError(name, 0, "", f"cannot read it: {exc.strerror or exc}") from None
    return parse_scan_file(data, name, projection)


def parse_scan_file(data: bytes, name: str = "scan", projection: CloudProjection | None = None) -> Scan:
    """The scan in a file's bytes, of either kind; ``name`` names it in errors."""
    if is_point_cloud(data) or name.lower().endswith(PLY_SUFFIX):
        return read_cloud_scan(data, name, projection)
    if projection is not None:
        raise ScanError(name, 1, "", "a projection (a bin width) is for a PLY point cloud; this file is not "
                                     "one (no 'ply' line)")  # fmt: skip
    return parse_scan(data, name)
