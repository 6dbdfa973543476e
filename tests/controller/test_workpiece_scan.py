"""The measured stock: a scan CSV (x_mm, ae_offset_mm, ap_mm) as the workpiece, ``[workpiece] scan``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import controller
from controller import ScenarioError, load_scenario, simulate
from controller.plant.scan import MAX_SCAN_BYTES, ScanError, parse_scan
from controller.plant.scan_file import read_scan
from controller.plant.workpiece import Profile
from controller.run.scenario import with_scan

SCANS = Path(controller.__file__).parent / "scenarios" / "scans"  # installed with the package
SCAN = SCANS / "recontour-buildup.csv"
GOOD = "x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0.01,2.1\n82,0.02,2.0\n"


def test_a_scan_becomes_the_workpieces_profiles() -> None:
    s = parse_scan(GOOD.encode(), "good.csv")
    off, ap = s.profiles()
    assert off(80.5) == pytest.approx(0.005) and ap(81.5) == pytest.approx(2.05)
    assert off(70.0) == 0.0 and off(99.0) == 0.02  # the end values beyond the points
    wp = s.workpiece()
    assert wp.ae_offset_mm == off and wp.ap_mm == ap


def test_columns_in_any_order_extra_columns_comments_and_a_bom() -> None:
    text = "\ufeff# probe run 3\nap_mm, quality, X_MM ,ae_offset_mm\n\n2.0,ok,80,0.0\n2.0,ok,81,0.01\n"
    s = parse_scan(text.encode("utf-8"), "f.csv")
    assert s.x_mm == (80.0, 81.0) and s.ae_offset_mm == (0.0, 0.01) and s.ap_mm == (2.0, 2.0)


@pytest.mark.parametrize(("text", "line", "column", "says"), [
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,nan,2\n", 3, "ae_offset_mm", "not a finite number"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0,inf\n", 3, "ap_mm", "not a finite number"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n79,0,2\n", 3, "x_mm", "is below the previous"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n80,0,2\n", 3, "x_mm", "repeats the previous"),
    ("x_mm,ap_mm\n80,2\n81,2\n", 1, "ae_offset_mm", "missing from the header"),
    ("80,0,2\n81,0,2\n", 1, "x_mm", "no header"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0\n", 3, "ap_mm", "the row has 2 fields"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0.0x,2\n", 3, "ae_offset_mm", "'0.0x' is not a number"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0,0\n", 3, "ap_mm", "must be > 0"),
    ("x_mm,ae_offset_mm,ap_mm,x_mm\n80,0,2,1\n", 1, "x_mm", "named twice"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n", 0, "", "at least two rows"),
    ("x_mm,ae_offset_mm,ap_mm\n", 0, "", "at least two rows"),
    ("", 0, "", "empty"),
    ("  \n\n", 0, "", "empty"),
    ("x_mm,ae_offset_mm,ap_mm\n80,0,2\n\x00\x01\x02", 3, "", "binary"),
])  # fmt: skip
def test_bad_input_names_the_file_line_and_column(text: str, line: int, column: str, says: str) -> None:
    with pytest.raises(ScanError) as info:
        parse_scan(text.encode("utf-8"), "blade.csv")
    e = info.value
    assert (e.line, e.column) == (line, column)
    assert says in str(e) and str(e).startswith("blade.csv: ")
    if line:
        assert f"line {line}" in str(e)
    if column:
        assert f"column {column}" in str(e)


def test_not_utf8_and_too_large_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ScanError, match="line 2: not UTF-8"):
        parse_scan(b"x_mm,ae_offset_mm,ap_mm\n80,0,2\xff\n", "b.csv")
    big = tmp_path / "big.csv"
    with big.open("wb") as f:
        f.truncate(MAX_SCAN_BYTES + 1)
    with pytest.raises(ScanError, match=r"big\.csv: the file has \d+ bytes, more than"):
        read_scan(big)
    with pytest.raises(ScanError, match="cannot read it"):
        read_scan(tmp_path / "absent.csv")


def test_the_recontour_scan_differs_from_the_nominal_stock() -> None:
    s = read_scan(SCAN)
    wp = load_scenario("recontour").workpiece
    x = np.array(s.x_mm)
    dev_um = (np.array(s.ae_offset_mm) - [wp.ae_offset_mm(v) for v in x]) * 1e3
    bump = (x > 84.7) & (x < 85.3)
    assert dev_um[bump].mean() > 8.0  # the unknown bump of block 30
    assert np.abs(dev_um[(x > 80) & (x < 82)]).max() < 6.0  # elsewhere the noise only
    assert s.ap_mm[-1] - s.ap_mm[0] == pytest.approx(0.030, abs=0.01)  # the tilt


def scenario_file(tmp_path: Path, workpiece: str) -> Path:
    (tmp_path / "scans").mkdir(exist_ok=True)
    (tmp_path / "scans" / "blade.csv").write_bytes(SCAN.read_bytes())
    text = (Path(__file__).resolve().parents[2] / "controller" / "scenarios" / "recontour.toml").read_text()
    head, rest = text.split("[workpiece]", 1)
    rest = rest.split("[[workpiece.zones]]", 1)[1]
    path = tmp_path / "scan.toml"
    path.write_text(f"{head}[workpiece]\n{workpiece}\n[[workpiece.zones]]{rest}", encoding="utf-8")
    return path


def test_the_scenario_key_reads_the_scan_relative_to_the_scenario_file(tmp_path: Path) -> None:
    sc = load_scenario(scenario_file(tmp_path, 'scan = "scans/blade.csv"'))
    s = read_scan(SCAN)
    assert sc.scan is not None and sc.scan.x_mm == s.x_mm
    assert sc.workpiece.ae_offset_mm == s.profiles()[0] and sc.workpiece.ap_mm == s.profiles()[1]
    assert sc.workpiece.zones == load_scenario("recontour").workpiece.zones  # zones stay the scenario's
    assert with_scan(load_scenario("recontour"), s).workpiece == sc.workpiece


@pytest.mark.parametrize(("workpiece", "says"), [
    ('scan = "scans/absent.csv"', "workpiece.scan: .*absent.csv: cannot read it"),
    ('scan = "scans/blade.csv"\nap_mm = 2.0', "workpiece.scan: .*remove workpiece.ap_mm"),
    ("scan = 3", "workpiece.scan: the path of a scan CSV or PLY file"),
])  # fmt: skip
def test_scenario_errors_name_the_key(tmp_path: Path, workpiece: str, says: str) -> None:
    with pytest.raises(ScenarioError, match=says):
        load_scenario(scenario_file(tmp_path, workpiece))


def test_a_bad_scan_names_its_line_in_the_scenario_error(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, 'scan = "scans/blade.csv"')
    lines = SCAN.read_text().splitlines()
    lines[10] = lines[10].split(",")[0] + ",nan," + lines[10].split(",")[2]
    (tmp_path / "scans" / "blade.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ScenarioError, match=r"scans/blade.csv: line 11, column ae_offset_mm: 'nan'"):
        load_scenario(path)


def test_an_inline_scenario_may_not_name_a_scan() -> None:
    from controller import scenario_from_dict

    with pytest.raises(ScenarioError, match=r"workpiece\.scan: a scan file is read only for a scenario file"):
        scenario_from_dict({"name": "x", "workpiece": {"scan": "blade.csv"}})


def test_the_run_cuts_the_scanned_stock() -> None:
    """The machine's stock, its produced surface and the block records are against the scan."""
    base = dataclasses.replace(load_scenario("recontour"), schedule=())
    scanned = with_scan(base, read_scan(SCAN))
    r = simulate(scanned, controller="off", duration_s=0.55, seed=0)  # x 80 … 85.5: block 30's bump
    off, _ = scanned.scan.profiles()  # type: ignore[union-attr]
    expect = np.array([scanned.operating.ae0_mm + off(float(x)) for x in r.x_mm])
    # the recorded x has advanced past the sample's cut: off a measured point the line is the same
    points = np.array(scanned.scan.x_mm)  # type: ignore[union-attr]
    clear = np.min(np.abs(r.x_mm[:, None] - points[None, :]), axis=1) > 0.005
    assert clear.mean() > 0.7
    assert np.allclose(r.nominal_ae_mm[clear], expect[clear], atol=1e-9)
    nominal = simulate(base, controller="off", duration_s=0.55, seed=0)
    x = r.x_mm
    bump = (x > 84.9) & (x < 85.1)
    # force control off: the tool stays on the plan, so the stock is cut down to it and the surface is the
    # plan; the force shows the bump the nominal stock does not have
    assert r.force_n[bump].mean() > nominal.force_n[bump].mean() + 0.1
    assert np.abs(r.deviation_um).max() < 1e-9


def test_a_long_scan_is_fast_to_cut() -> None:
    """Thousands of points: the machine finds its segment without sorting them every few samples."""
    x = np.linspace(80.0, 90.0, 5001)
    prof = Profile(tuple((float(v), 0.0) for v in x))
    sc = load_scenario("recontour")
    wp = dataclasses.replace(sc.workpiece, ae_offset_mm=prof)
    assert wp.segment(85.0011).x_lo_mm == pytest.approx(85.0, abs=1e-9)
