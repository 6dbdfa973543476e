"""A session's program and scan (``program = "part.nc"``, ``scan = "blade.ply"``, relative to the session
file): the headless scenario is the scenario with the program and the scan, the inline table a live
server gets cuts the same, a planned program's feeds are kept, and bad input names the key and the file."""

from __future__ import annotations

import dataclasses
import re
import shutil
import textwrap
from pathlib import Path

import pytest

import controller
from app.cli.main import main
from app.runs.store import RunStore
from app.sessions.format import SessionError, load_session
from app.sessions.runner import run_session
from controller import load_scenario, scenario_from_dict
from controller.plant.scan_file import read_scan
from controller.process.gcode import parse_gcode, read_gcode
from controller.process.gcode_export import program_gcode
from controller.run.scenario import pass_time_s, with_program, with_scan

SCANS = Path(controller.__file__).parent / "scenarios" / "scans"
CELL = """
name = "cell"
duration_s = 1.0
[operating]
ae0_mm = 0.2
[[workpiece.zones]]
name = "weld build-up"
x_from_mm = 86.5
x_to_mm = 89.3
k_scale = 1.1
[tuning]
reference_n = 7.76
[coordination]
mode = "hybrid"
allowance_um = 10.0
tolerance_um = 20.0
"""


def programs(tmp: Path) -> tuple[str, str]:
    """part.nc (recontour's blocks at F600) and planned.nc (its feeds changed block by block)."""
    sc = load_scenario("recontour")
    text = program_gcode(sc.program(), sc.operating.feed_mm_s, sc.operating.spindle_rpm, "part")
    (tmp / "nc").mkdir(exist_ok=True)
    (tmp / "nc" / "part.nc").write_text(text)
    lines = text.splitlines()
    planned = [
        ln.split(" F")[0] + f" F{600 - 30 * i}" if ln.startswith("N") else ln for i, ln in enumerate(lines)
    ]
    (tmp / "nc" / "planned.nc").write_text("\n".join(planned) + "\n")
    return "nc/part.nc", "nc/planned.nc"


def session(tmp: Path, extra: str, *, program: str | None = None, scan: str | None = None) -> Path:
    (tmp / "cell.toml").write_text(CELL)
    shutil.copy(SCANS / "recontour-buildup.ply", tmp / "blade.ply")
    keys = ([f'program = "{program}"'] if program else []) + ([f'scan = "{scan}"'] if scan else [])
    body = textwrap.dedent(f"""
        name = "part"
        scenario = "cell.toml"
        controller = "robust"
        {chr(10).join(keys)}
        {extra}
        [[expect]]
        kind = "no_block_out_of_tolerance"
    """)
    p = tmp / "s.toml"
    p.write_text(body)
    return p


def test_the_session_cuts_its_program_over_its_scan_headless_and_inline_alike(tmp_path: Path) -> None:
    _, planned = programs(tmp_path)
    s = load_session(session(tmp_path, "duration_s = 2.4", program=planned, scan="blade.ply"))
    prog, scan = read_gcode(tmp_path / planned), read_scan(tmp_path / "blade.ply")
    cell = load_scenario(tmp_path / "cell.toml")
    truth = with_program(with_scan(cell, scan), prog, feeds=True)
    got = s.scenario()
    assert (got.nc, got.operating, got.workpiece, got.schedule) == (
        truth.nc, truth.operating, truth.workpiece, truth.schedule)  # fmt: skip
    assert got.gcode is not None and got.scan is not None and len(got.schedule) == 5  # a change per block
    # the table a live server gets (no files in it) makes the same scenario
    inline = scenario_from_dict(s.scenario_with_steps(), name="part")
    assert (inline.nc, inline.operating, inline.workpiece, inline.schedule) == (
        got.nc, got.operating, got.workpiece, got.schedule)  # fmt: skip
    # and the run cuts it: each block at its own feed (the feed per tooth: feed / (teeth · rev/s))
    rep = run_session(s, record=False)
    d = rep.runs[0].samples.data
    rev_s = got.operating.spindle_rpm / 60.0
    for c in prog.cuts:
        inside = (d["x_mm"] > c.x_from_mm + 0.05) & (d["x_mm"] < c.x_to_mm - 0.05)
        inside &= d["t_s"] < pass_time_s(prog)
        fz = c.feed_mm_s / (got.machine.cutting.teeth * rev_s)
        assert float(abs(d["fz_mm"][inside] - fz).max()) < 1e-9, c.number


def test_a_recorded_session_run_lists_the_programs_blocks(tmp_path: Path) -> None:
    part, _ = programs(tmp_path)
    path = session(tmp_path, "duration_s = 1.3", program=part, scan="blade.ply")
    assert main(["session", str(path), "--runs-dir", str(tmp_path / "runs"), "-q"]) in (0, 1)
    store = RunStore(tmp_path / "runs")
    run = store.read(store.resolve("latest"))
    prog = read_gcode(tmp_path / part)
    blocks = run.nc["blocks"]  # type: ignore[index]
    assert [(b["number"], b["line"], b["feed_mm_min"]) for b in blocks] == [
        (c.number, c.line, 600.0) for c in prog.cuts]  # fmt: skip
    # the recorded scenario is the inline one: a run can be re-made without the files
    again = scenario_from_dict(run.config["scenario_dict"], name="part")
    assert again.nc == load_session(path).scenario().nc


@pytest.mark.parametrize(("keys", "extra", "says"), [
    ({"program": "nc/absent.nc"}, "", r"program: nc/absent\.nc: .*cannot read"),
    ({"scan": "absent.ply"}, "", r"scan: .*absent\.ply: cannot read it"),
    ({"program": "nc/bad.nc"}, "", r"program: nc/bad\.nc: line 2, G2: an arc"),
    ({"scan": "bad.csv"}, "", r"scan: .*bad\.csv: line 3, column ap_mm"),
    ({"program": "nc/planned.nc"}, "[[step]]\nat_s = 0.5\nfeed_mm_s = 5.0",
     r"step\[0\]: the program nc/planned\.nc sets the feed block by block"),
    ({"program": "nc/planned.nc"}, '[[step]]\nat_s = 1.0\nrepeat = "out_of_tolerance"',
     r"step\[0\]: a repeat at 1 s, before the pass over the program nc/planned\.nc at its feeds ends at "
     r"1\.957 s"),
])  # fmt: skip
def test_bad_programs_and_scans_name_the_key_and_the_file(
    tmp_path: Path, keys: dict[str, str], extra: str, says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    programs(tmp_path)
    (tmp_path / "nc" / "bad.nc").write_text("G21 G90\nN10 G2 X1 Y1 I1 J0 F100\n")
    (tmp_path / "bad.csv").write_text("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0,nan\n")
    path = session(tmp_path, extra, **keys)
    with pytest.raises(SessionError, match=says):
        load_session(path)
    assert main(["session", str(path), "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(says, err[0]), err


def test_a_planned_program_on_a_scenario_that_repeats_mid_pass_is_refused(tmp_path: Path) -> None:
    """recontour repeats at 1.25 s; a planned program's pass lasts longer: its feeds would be mistimed."""
    _, planned = programs(tmp_path)
    body = f'scenario = "recontour"\nprogram = "{planned}"\n[[expect]]\nkind = "no_alarms"\n'
    (tmp_path / "r.toml").write_text(body)
    with pytest.raises(SessionError, match=r"program: the scenario's schedule repeats blocks at t = 1\.25 s"):
        load_session(tmp_path / "r.toml")
    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    assert with_program(sc, parse_gcode((tmp_path / planned).read_text()), feeds=True).gcode is not None


def test_a_session_without_a_file_may_not_name_relative_files() -> None:
    from app.sessions.format import parse_session

    with pytest.raises(SessionError, match=r"program: part\.nc is relative to the session file"):
        parse_session({"scenario": "recontour", "program": "part.nc", "expect": [{"kind": "no_alarms"}]})
    with pytest.raises(SessionError, match="scan: the path of a scan"):
        parse_session({"scenario": "recontour", "scan": 3, "expect": [{"kind": "no_alarms"}]})
