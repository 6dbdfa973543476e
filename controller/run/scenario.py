"""Scenarios as data: TOML files (schema in docs/scenarios.md), built-ins shipped in ``scenarios/``.

A scenario fixes the machine, the operating point, the workpiece, the initial tuning and a schedule of
timed changes. Every error names the offending key, so a bad file gives one clear line.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..control.tuning import ALIASES, Tuning, TuningError, field_names
from ..params import (
    AxisParams,
    Coordination,
    CoordinationError,
    CuttingParams,
    DynamometerParams,
    GuideParams,
    MachineParams,
    OperatingPoint,
    SafetyParams,
    WearParams,
    check_feed,
    check_rpm,
)
from ..plant.guide_design import GuideDesignError, design_loop
from ..plant.point_cloud import CloudProjection
from ..plant.scan import Scan, ScanError
from ..plant.scan_file import read_scan
from ..plant.structure import ModalStructure, structure_from_dict
from ..plant.vibration import check_structure
from ..plant.workpiece import MaterialZone, Profile, Workpiece
from ..process.gcode import GcodeProgram
from ..process.nc import NcError, NcProgram, default_program
from ..process.teach import check_teach
from ..process.wear_monitor_params import WearMonitorParams
from ..supervision.alarms import check_fault
from ..supervision.chatter_params import ChatterSettings, chatter_settings
from .gcode_scenario import check_one_feed, nc_table, operating_of
from .registry import check_controller


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; the message names the key."""


# keys a schedule entry may set besides at_s: tunables, the mode, the operating point and faults
SCHEDULE_MACHINE_KEYS = ("spindle_rpm", "feed_mm_s")
SCHEDULE_FAULT_KEYS = ("fault",)
SCHEDULE_TEACH_KEYS = ("teach_in",)  # teach_in = factor: a teach-in cut (controller/process/teach.py)
# the coordination of the hybrid axis: its mode, its bandwidth, and a repeat pass of NC blocks
SCHEDULE_NC_KEYS = ("coordination", "recentre_rad_s", "repeat")


@dataclass(frozen=True)
class ScheduleEvent:
    at_s: float
    changes: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class MetricsSpec:
    """transient_s: metrics ignore the run before this time; step_x_mm: where the disturbance of
    interest (a step in the workpiece) lies, for the post-step metrics; steady_s: start of the steady
    window (after the axis has re-centred the slide) for the steady metrics, None: transient_s."""

    transient_s: float = 0.3
    step_x_mm: float | None = None
    steady_s: float | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    duration_s: float | None = 1.0  # None: endless (live); headless runs then need a duration
    default_duration_s: float = 1.0
    mode: str = "robust"
    machine: MachineParams = field(default_factory=MachineParams)
    operating: OperatingPoint = field(default_factory=OperatingPoint)
    workpiece: Workpiece = field(default_factory=Workpiece)
    tuning: Tuning = field(default_factory=Tuning)
    schedule: tuple[ScheduleEvent, ...] = ()
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    # overload limits and fault-detector thresholds (controller/supervision/overload.py)
    safety: SafetyParams = field(default_factory=SafetyParams)
    # names under which a teach-in stores its model (controller/process/teach.py)
    tool: str = "D10 z2 end mill"
    material: str = "Al7075-T6"
    coordination: Coordination = field(default_factory=Coordination)
    nc: NcProgram | None = None  # None: 5 mm blocks over the path the run covers (:meth:`program`)
    # modes of the tool point ([machine.structure]): the machine model's vibrating tool and the lobes;
    # None: a rigid tool
    structure: ModalStructure | None = None
    gcode: GcodeProgram | None = None  # the G-code program the blocks were read from ([nc] program)
    scan: Scan | None = None  # the measured stock the workpiece was read from ([workpiece] scan)
    # chatter detection and the reaction to it ([chatter]; detection on by default with the structure)
    chatter: ChatterSettings = field(default_factory=ChatterSettings)
    # the tool wear monitor's keys (controller/process/wear_monitor.py)
    wear_monitor: WearMonitorParams = field(default_factory=WearMonitorParams)

    @property
    def tool_id(self) -> str:
        """The tool's id for its wear record: ``T<n>`` of the NC program's first T word before a cut, else
        the scenario's ``tool`` name."""
        if self.gcode is not None:
            for c in self.gcode.cuts:
                if c.tool is not None:
                    return f"T{c.tool}"
        return self.tool

    def program(self) -> NcProgram:
        """The NC program: the scenario's blocks, or 5 mm blocks from x_start_mm over the path length
        (repeat_mm, else the longest feed times the duration, with the feed override's 150 %)."""
        if self.nc is not None:
            return self.nc
        x0 = self.operating.x_start_mm
        if self.workpiece.repeat_mm > 0:
            return default_program(x0, self.workpiece.repeat_mm)
        feeds = [self.operating.feed_mm_s] + [float(v) for ev in self.schedule for k, v in ev.changes
                                              if k == "feed_mm_s"]  # fmt: skip
        dur = self.duration_s or self.default_duration_s
        return default_program(x0, max(feeds) * 1.5 * dur + 1e-6)

    def with_tuning(self, **changes: Any) -> Scenario:
        return dataclasses.replace(self, tuning=self.tuning.replace(**changes))


def _table(d: Mapping[str, Any], cls: type, where: str) -> Any:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"[{where}] must be a table")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        known = ", ".join(sorted(names))
        raise ScenarioError(f"[{where}] unknown key '{sorted(unknown)[0]}'; known: {known}")
    try:
        return cls(**d)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"[{where}] {exc}") from None


def _profile(v: Any, where: str) -> Profile:
    try:
        if isinstance(v, int | float) and not isinstance(v, bool):
            return Profile.constant(float(v))
        return Profile.of(v)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: a number or a list of [x_mm, value] points ({exc})") from None


def _schedule(entries: Any) -> tuple[ScheduleEvent, ...]:
    if not isinstance(entries, list):
        raise ScenarioError("[[schedule]] must be an array of tables")
    allowed = set(field_names()) | {"mode", *SCHEDULE_MACHINE_KEYS, *SCHEDULE_FAULT_KEYS,
                                    *SCHEDULE_TEACH_KEYS, *SCHEDULE_NC_KEYS}  # fmt: skip
    out = []
    for i, e in enumerate(entries):
        where = f"schedule[{i}]"
        if not isinstance(e, Mapping) or "at_s" not in e:
            raise ScenarioError(f"{where}: needs at_s")
        at = e["at_s"]
        if not (isinstance(at, int | float) and math.isfinite(at) and at >= 0):
            raise ScenarioError(f"{where}.at_s must be a time ≥ 0 in s")
        table: Mapping[str, Any] = e  # a TOML table (or JSON object): its keys are strings
        changes = {ALIASES.get(k, k): v for k, v in table.items() if k != "at_s"}  # deprecated names read
        for k, v in changes.items():
            if k not in allowed:
                raise ScenarioError(f"{where}: unknown key '{k}'; allowed: {', '.join(sorted(allowed))}")
            try:
                if k == "mode":
                    check_controller(v)
                elif k == "spindle_rpm":
                    check_rpm(v)
                elif k == "feed_mm_s":
                    check_feed(v)
                elif k == "fault":
                    check_fault(v)
                elif k == "teach_in":
                    check_teach(v)
                elif k == "coordination":
                    Coordination(mode=v)
                elif k == "recentre_rad_s":
                    Coordination(recentre_rad_s=v)
                elif k == "repeat":
                    check_repeat(v)
            except (TypeError, ValueError) as exc:
                raise ScenarioError(f"{where}.{k}: {exc}") from None
        tun = {k: v for k, v in changes.items() if k in field_names()}
        if tun:
            try:
                Tuning().replace(**tun)
            except TuningError as exc:
                raise ScenarioError(f"{where}: {exc}") from None
        out.append(ScheduleEvent(float(at), tuple(changes.items())))
    return tuple(sorted(out, key=lambda ev: ev.at_s))


def check_repeat(v: Any) -> list[int] | str:
    """A repeat request: "out_of_tolerance" or a non-empty list of block numbers (whole numbers)."""
    if v == "out_of_tolerance":
        return "out_of_tolerance"
    if isinstance(v, list) and v and all(isinstance(n, int) and not isinstance(n, bool) for n in v):
        return [int(n) for n in v]
    raise NcError("repeat", f'"out_of_tolerance" or a non-empty list of block numbers, got {v!r}')


TOP_KEYS = {"name", "description", "endless", "duration_s", "default_duration_s", "mode", "machine",
            "operating", "workpiece", "tuning", "schedule", "metrics", "safety", "tool",
            "material", "coordination", "nc", "chatter", "wear_monitor"}  # fmt: skip


def scenario_from_dict(
    d: Mapping[str, Any], *, name: str | None = None, base: Path | None = None
) -> Scenario:
    """Build and validate a scenario from the TOML-equivalent mapping; ``base``: the directory of the
    scenario file, which a relative ``[nc] program`` path is read from (None: no file, and no
    ``[nc] program`` either: a mapping from a request must not make the server read files)."""
    if not isinstance(d, Mapping):
        raise ScenarioError("a scenario must be a table")
    unknown = set(d) - TOP_KEYS
    if unknown:
        known = ", ".join(sorted(TOP_KEYS))
        raise ScenarioError(f"unknown key '{sorted(unknown)[0]}'; known: {known}")
    nm = d.get("name", name)
    if not isinstance(nm, str) or not nm:
        raise ScenarioError("name must be a non-empty string")
    m = dict(d.get("machine", {}))
    structure = None
    if "structure" in m:
        try:
            structure = structure_from_dict(m.pop("structure"))
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    try:
        machine = MachineParams(
            ts_s=float(m.pop("ts_s", 0.0002)),
            guide=_table(m.pop("guide", {}), GuideParams, "machine.guide"),
            axis=_table(m.pop("axis", {}), AxisParams, "machine.axis"),
            cutting=_table(m.pop("cutting", {}), CuttingParams, "machine.cutting"),
            dynamometer=_table(m.pop("dynamometer", {}), DynamometerParams, "machine.dynamometer"),
            wear=_table(m.pop("wear", {}), WearParams, "machine.wear"),
        )
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"[machine] {exc}") from None
    if m:
        raise ScenarioError(f"[machine] unknown key '{sorted(m)[0]}'")
    if not (1e-5 <= machine.ts_s <= 1e-2):
        raise ScenarioError("machine.ts_s must lie in [1e-5, 1e-2] s")
    if machine.guide.model == "magnetic":  # its position loop must exist for these magnets
        try:
            design_loop(machine.guide, machine.ts_s)
        except GuideDesignError as exc:
            raise ScenarioError(f"[machine.guide] {exc}") from None
    w = dict(d.get("workpiece", {}))
    zones = []
    for i, z in enumerate(w.pop("zones", [])):
        zones.append(_table(z, MaterialZone, f"workpiece.zones[{i}]"))
    if "scan_bin_mm" in w and "scan" not in w:
        raise ScenarioError("workpiece.scan_bin_mm: the bin width of a point-cloud scan; there is no scan")
    scan = _scan(w, base) if "scan" in w else None
    try:
        workpiece = Workpiece(
            ap_mm=_profile(w.pop("ap_mm", 2.0), "workpiece.ap_mm"),
            ae_offset_mm=_profile(w.pop("ae_offset_mm", 0.0), "workpiece.ae_offset_mm"),
            zones=tuple(zones),
            repeat_mm=float(w.pop("repeat_mm", 0.0)),
        )
        if scan is not None:
            workpiece = scan.workpiece(workpiece.zones, workpiece.repeat_mm)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"[workpiece] {exc}") from None
    if w:
        raise ScenarioError(f"[workpiece] unknown key '{sorted(w)[0]}'")
    tun = d.get("tuning", {})
    try:
        tuning = Tuning().replace(**dict(tun))
    except TuningError as exc:
        raise ScenarioError(f"[tuning] {exc}") from None
    duration = None if d.get("endless") else d.get("duration_s", 1.0)
    if duration is not None and not (isinstance(duration, int | float) and 0 < duration <= 3600):
        raise ScenarioError("duration_s must lie in (0, 3600] s (omit it with endless = true)")
    mode = d.get("mode", "robust")
    try:
        check_controller(mode)
    except TuningError as exc:
        raise ScenarioError(f"mode must be {exc.allowed}") from None
    default_duration = float(d.get("default_duration_s", duration or 1.0))
    names = {}
    for key in ("tool", "material"):
        if key in d:
            if not (isinstance(d[key], str) and d[key].strip() and len(d[key]) <= 100):
                raise ScenarioError(f"{key} must be a non-empty name of at most 100 characters")
            names[key] = d[key]
    coord = d.get("coordination", {})
    if not isinstance(coord, Mapping):
        raise ScenarioError("[coordination] must be a table")
    try:
        coordination = Coordination().replace(**dict(coord))
    except CoordinationError as exc:
        raise ScenarioError(f"[coordination] {exc}") from None
    nc = d.get("nc")
    program, gcode, operating = None, None, d.get("operating", {})
    if nc is not None:
        try:
            given = operating if isinstance(operating, Mapping) else {}
            program, gcode, by_program = nc_table(nc, base, given)
        except NcError as exc:
            raise ScenarioError(str(exc)) from None
        if isinstance(operating, Mapping):
            operating = {**operating, **by_program}
    schedule = _schedule(d.get("schedule", []))
    operating_point = _table(operating, OperatingPoint, "operating")
    try:
        chatter = chatter_settings(d.get("chatter"), structure=structure is not None,
                                   noise_n=machine.dynamometer.noise_n)  # fmt: skip
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if structure is not None:
        # every speed the run can have: the scenario's, the schedule's, the chatter reaction's fastest
        rpms = [operating_point.spindle_rpm] + [float(v) for ev in schedule for k, v in ev.changes
                                                if k == "spindle_rpm"]  # fmt: skip
        if chatter.reaction == "spindle_speed":
            rpms.append(chatter.rpm_max)
        try:
            check_structure(structure, machine.cutting, machine.ts_s, rpms)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    return Scenario(
        name=nm,
        description=str(d.get("description", "")),
        duration_s=None if duration is None else float(duration),
        default_duration_s=default_duration,
        mode=mode,
        machine=machine,
        operating=operating_point,
        workpiece=workpiece,
        tuning=tuning,
        schedule=schedule,
        metrics=_table(d.get("metrics", {}), MetricsSpec, "metrics"),
        safety=_table(d.get("safety", {}), SafetyParams, "safety"),  # errors name [safety] and the key
        **names,
        coordination=coordination,
        nc=program,
        structure=structure,
        gcode=gcode,
        scan=scan,
        chatter=chatter,
        wear_monitor=_table(d.get("wear_monitor", {}), WearMonitorParams, "wear_monitor"),
    )


def _scan(w: dict[str, Any], base: Path | None) -> Scan:
    """``[workpiece] scan = "part.csv"`` (or a PLY point cloud, with ``scan_bin_mm`` its projection's bin
    width): the measured stock (path relative to the scenario file, as ``[nc] program``), in place of
    ``ap_mm`` and ``ae_offset_mm``; both keys removed from ``w``."""
    name = w.pop("scan")
    bin_mm = w.pop("scan_bin_mm", None)
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"workpiece.scan: the path of a scan CSV or PLY file, got {name!r}")
    given = [k for k in ("ap_mm", "ae_offset_mm") if k in w]
    if given:
        raise ScenarioError(f"workpiece.scan: the scan {name} gives the stock; remove workpiece.{given[0]}")
    projection = None
    if bin_mm is not None:
        try:
            projection = CloudProjection(bin_mm=bin_mm)
        except ValueError as exc:
            raise ScenarioError(f"workpiece.scan_{exc}") from None  # "bin_mm: must be …"
    if base is None:  # an inline table (an API request, a stored run) must not make the server read files
        raise ScenarioError("workpiece.scan: a scan file is read only for a scenario file, relative to it")
    path = Path(name)
    if not path.is_absolute():
        path = base / path
    try:
        scan = read_scan(path, projection)
    except ScanError as exc:
        raise ScenarioError(f"workpiece.scan: {exc}") from None
    return scan


def with_scan(sc: Scenario, scan: Scan) -> Scenario:
    """The scenario cutting the measured stock ``scan`` (its material zones and path repeat kept)."""
    wp = scan.workpiece(sc.workpiece.zones, sc.workpiece.repeat_mm)
    return dataclasses.replace(sc, workpiece=wp, scan=scan)


def _builtin_dir() -> Any:
    return resources.files("controller") / "scenarios"


def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def _parse(text: str, where: str) -> dict[str, Any]:
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML ({exc})") from None
    return d


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    s = str(name_or_path)
    if s in builtin_names():
        text = (_builtin_dir() / f"{s}.toml").read_text(encoding="utf-8")
        return scenario_from_dict(_parse(text, s), name=s, base=Path(str(_builtin_dir())))
    p = Path(s)
    if not p.is_file():
        raise ScenarioError(
            f"no built-in scenario or file named '{s}'; built-ins: {', '.join(builtin_names())}"
        )
    return scenario_from_dict(_parse(p.read_text(encoding="utf-8"), str(p)), name=p.stem, base=p.parent)


def describe_builtins() -> list[dict[str, str]]:
    return [{"name": n, "description": load_scenario(n).description} for n in builtin_names()]


def with_program(sc: Scenario, prog: GcodeProgram, *, feeds: bool = False) -> Scenario:
    """The scenario cutting ``prog``: its blocks, and its first cut's feed, spindle speed and start.

    ``feeds``: a program whose blocks change F (a planned program) is cut at each block's feed: a
    ``feed_mm_s`` schedule entry at the time the tool reaches each block where the feed changes, the pass
    being continuous at the feeds of the blocks (a gap between blocks at the feed of the block before it).
    The time holds as long as nothing else changes the feed (no feed override, feed hold or repeat pass
    before the end of the pass); the scenario's own schedule must then not set ``feed_mm_s`` nor repeat
    blocks before the pass ends. Otherwise a program that changes F is refused (NcError naming its
    line)."""
    if not feeds:
        check_one_feed(prog)
        operating = dataclasses.replace(sc.operating, **operating_of(prog))
        return dataclasses.replace(sc, nc=prog.nc_program(), gcode=prog, operating=operating)
    first = prog.cuts[0]
    for c in prog.cuts[1:]:
        if abs(c.spindle_rpm - first.spindle_rpm) > 1e-9:
            raise NcError("program", f"line {c.line}, block {c.number}: the model runs a pass at one S "
                                     f"({first.spindle_rpm:g} rpm from line {first.line}, here "
                                     f"{c.spindle_rpm:g})")  # fmt: skip
    if any(k == "feed_mm_s" for ev in sc.schedule for k, _ in ev.changes):
        raise NcError("program", "the scenario's schedule sets feed_mm_s: the program's feeds set it here")
    end_s = pass_time_s(prog)
    early = next((ev for ev in sc.schedule if ev.at_s < end_s and any(k == "repeat" for k, _ in ev.changes)),
                 None)  # fmt: skip
    if early is not None:
        raise NcError("program", f"the scenario's schedule repeats blocks at t = {early.at_s:g} s, before "
                      f"the pass at the program's feeds ends at {end_s:.3f} s: the feeds are timed for a "
                      "pass without a repeat")  # fmt: skip
    events = []
    t_s = 0.0
    for prev, c in zip(prog.cuts, prog.cuts[1:], strict=False):
        t_s += (c.x_from_mm - prev.x_from_mm) / prev.feed_mm_s
        if abs(c.feed_mm_s - prev.feed_mm_s) > 1e-12:
            events.append(ScheduleEvent(t_s, (("feed_mm_s", c.feed_mm_s),)))
    operating = dataclasses.replace(sc.operating, **operating_of(prog))
    schedule = tuple(sorted((*sc.schedule, *events), key=lambda ev: ev.at_s))
    return dataclasses.replace(sc, nc=prog.nc_program(), gcode=prog, operating=operating, schedule=schedule)


def pass_time_s(prog: GcodeProgram) -> float:
    """The time of the pass over the program's cutting blocks (s): from the first cut's start to the last
    cut's end, each block and the gap before the next at its own feed (as :func:`with_program` cuts it)."""
    cuts = prog.cuts
    t_s = sum((b.x_from_mm - a.x_from_mm) / a.feed_mm_s for a, b in itertools.pairwise(cuts))
    return t_s + (cuts[-1].x_to_mm - cuts[-1].x_from_mm) / cuts[-1].feed_mm_s
