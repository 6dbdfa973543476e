"""The files a session brings: ``program = "part.nc"`` (a G-code NC program the session's scenario
cuts in place of its own blocks) and ``scan = "blade.ply"`` (the measured stock, a profile CSV or a PLY
point cloud, in place of its workpiece's profiles), each relative to the session file.

Headless the scenario gets them as :func:`controller.run.scenario.with_scan` and ``with_program`` give
them (a program whose blocks change F is cut at each block's feed, by feed changes in the schedule). A
live server gets the session's scenario as an inline table, which may not name files: there they are
written into the table — the scan as the workpiece's piecewise-linear profiles (what it is), the program
as its blocks, its first cut's feed, spindle speed and start, and its feed changes — so that both runs
cut the same."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controller import Scenario
from controller.plant.scan import Scan, ScanError
from controller.plant.scan_file import read_scan
from controller.process.gcode import GcodeProgram, read_gcode
from controller.process.nc import NcError
from controller.run.scenario import with_program, with_scan

INPUT_KEYS = ("program", "scan")


class InputError(ValueError):
    """A session's program or scan that cannot be used; the message names the key and the file."""


def _path(d: Mapping[str, Any], key: str, base_dir: Path | None) -> Path | None:
    name = d.get(key)
    if name is None:
        return None
    what = "a G-code program" if key == "program" else "a scan (CSV or PLY)"
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{key}: the path of {what} file, got {name!r}")
    if base_dir is None and not Path(name).is_absolute():
        raise InputError(f"{key}: {name} is relative to the session file, and this session has none")
    return Path(name) if Path(name).is_absolute() or base_dir is None else base_dir / name


def read_inputs(d: Mapping[str, Any], base_dir: Path | None) -> tuple[GcodeProgram | None, Scan | None]:
    """The session's program and scan (None where it names none); :class:`InputError` naming the key,
    the file and, where the file is at fault, its line and word or column."""
    prog = scan = None
    p = _path(d, "program", base_dir)
    if p is not None:
        try:
            prog = read_gcode(p)
        except NcError as exc:
            raise InputError(f"program: {d['program']}: {exc.args[0].removeprefix('program: ')}") from None
    s = _path(d, "scan", base_dir)
    if s is not None:
        try:
            scan = read_scan(s)
        except ScanError as exc:
            raise InputError(f"scan: {exc}") from None
    return prog, scan


def feeds_vary(prog: GcodeProgram) -> bool:
    """Whether the program's cutting blocks change F (a planned program)."""
    return len({c.feed_mm_s for c in prog.cuts}) > 1


def with_inputs(sc: Scenario, prog: GcodeProgram | None, scan: Scan | None) -> Scenario:
    """``sc`` cutting the scanned stock and the program (:class:`InputError` when the model cannot cut
    the program on this scenario, naming its line)."""
    if scan is not None:
        sc = with_scan(sc, scan)
    if prog is not None:
        try:
            sc = with_program(sc, prog, feeds=feeds_vary(prog))
        except NcError as exc:
            raise InputError(f"program: {exc.args[0].removeprefix('program: ')}") from None
    return sc


def inline_inputs(d: Mapping[str, Any], base: Scenario, cut: Scenario, *, program: bool,
                  scan: bool) -> dict[str, Any]:  # fmt: skip
    """The scenario mapping ``d`` (whose scenario is ``base``) with what ``cut`` = :func:`with_inputs` of
    it took from the program and the scan written in, as an inline table gives it."""
    out = dict(d)
    if scan:
        stock = ("ap_mm", "ae_offset_mm", "scan", "scan_bin_mm")
        w = {k: v for k, v in dict(out.get("workpiece", {})).items() if k not in stock}
        w["ap_mm"] = [list(p) for p in cut.workpiece.ap_mm.points]
        w["ae_offset_mm"] = [list(p) for p in cut.workpiece.ae_offset_mm.points]
        out["workpiece"] = w
    if program and cut.nc is not None:
        op = cut.operating
        out["nc"] = {"blocks": cut.nc.as_list()}
        out["operating"] = {**dict(out.get("operating", {})), "feed_mm_s": op.feed_mm_s,
                            "spindle_rpm": op.spindle_rpm, "x_start_mm": op.x_start_mm}  # fmt: skip
        added = Counter(cut.schedule) - Counter(base.schedule)  # the program's feed changes
        extra = []
        for ev in cut.schedule:
            if added[ev] > 0:
                added[ev] -= 1
                extra.append({"at_s": ev.at_s, **dict(ev.changes)})
        if extra:
            out["schedule"] = [*list(out.get("schedule", [])), *extra]
    return out
