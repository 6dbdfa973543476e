"""The measured stock from a point cloud (PLY) projected onto the path: against a profile CSV sampled from
the same analytic surface, outliers, gaps, the file's errors, the scenario key and the shipped example."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import plyfile
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import controller
from controller import ScenarioError, load_scenario
from controller.plant.point_cloud import MAX_CLOUD_BYTES, CloudProjection, project_cloud, read_point_cloud
from controller.plant.scan import ScanError, parse_scan
from controller.plant.scan_file import parse_scan_file, read_scan
from controller.process.planning import Plan, plan_feeds
from controller.run.scenario import with_scan

SCANS = Path(controller.__file__).parent / "scenarios" / "scans"
BIN_MM = 0.05
DZ_MM = 0.04  # the point spacing in z along a scan line


# the surface: a smooth radial stock with a bump and an axial depth that waves; slopes in closed form
def offset_mm(x: np.ndarray) -> np.ndarray:
    return 0.03 * np.sin(0.8 * x) + 0.02 * np.exp(-0.5 * ((x - 85.0) / 0.4) ** 2)


def ap_mm(x: np.ndarray) -> np.ndarray:
    return 2.0 + 0.15 * np.cos(0.5 * x)


OFFSET_SLOPE = 0.03 * 0.8 + 0.02 * math.exp(-0.5) / 0.4  # max |d offset/dx| (the Gaussian's at 1 σ)
AP_SLOPE = 0.15 * 0.5


def flank(x_from: float, x_to: float, pitch_mm: float, rng: np.random.Generator) -> np.ndarray:
    """A line scanner's points on the surface's flank: a line every pitch_mm, on each evenly spaced points
    in z at a phase of its own from below the floor up to the top."""
    parts = []
    for x in np.arange(x_from, x_to, pitch_mm):
        z = np.arange(-0.3 + rng.uniform(0.0, DZ_MM), float(ap_mm(np.array(x))), DZ_MM)
        parts.append(np.column_stack([np.full(z.size, x), np.full(z.size, offset_mm(np.array(x))), z]))
    return np.concatenate(parts)


def ply_bytes(pts: np.ndarray, *, text: bool, byte_order: str = "<", faces: bool = False) -> bytes:
    v = np.empty(len(pts), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("intensity", "u1")])
    v["x"], v["y"], v["z"], v["intensity"] = pts[:, 0], pts[:, 1], pts[:, 2], 7
    els = [plyfile.PlyElement.describe(v, "vertex")]
    if faces:
        f = np.empty(2, dtype=[("vertex_indices", "i4", (3,))])
        f["vertex_indices"] = [[0, 1, 2], [1, 2, 3]]
        els.append(plyfile.PlyElement.describe(f, "face"))
    out = io.BytesIO()
    plyfile.PlyData(els, text=text, byte_order=byte_order).write(out)
    return out.getvalue()


def csv_of_the_surface(x_from: float, x_to: float) -> bytes:
    """The profile CSV of the same surface: its values at the bin centres."""
    x = (np.arange(math.floor(x_from / BIN_MM), math.ceil(x_to / BIN_MM)) + 0.5) * BIN_MM
    cols = (x.tolist(), offset_mm(x).tolist(), ap_mm(x).tolist())
    rows = [f"{a!r},{b!r},{c!r}" for a, b, c in zip(*cols, strict=True)]
    return ("x_mm,ae_offset_mm,ap_mm\n" + "\n".join(rows) + "\n").encode()


@pytest.mark.parametrize(("text", "byte_order", "lines"), [
    (True, "=", 1), (False, "<", 1), (False, ">", 1), (False, "<", 3),
])  # fmt: skip
def test_a_cloud_gives_the_workpiece_of_the_profile_of_the_same_surface(
    text: bool, byte_order: str, lines: int
) -> None:
    rng = np.random.default_rng(3)
    pts = flank(80.003, 90.0, BIN_MM / lines, rng)  # lines scan lines in each bin
    cloud = parse_scan_file(ply_bytes(pts, text=text, byte_order=byte_order), "blade.ply")
    csv = parse_scan(csv_of_the_surface(80.003, 90.0), "blade.csv")
    assert cloud.x_mm == pytest.approx(csv.x_mm[: len(cloud.x_mm)], abs=1e-12)  # the same bin centres
    a, b = cloud.workpiece(), csv.workpiece()
    x = np.linspace(80.1, 89.9, 2000)
    d_off = np.array([a.ae_offset_mm(v) - b.ae_offset_mm(v) for v in x])
    d_ap = np.array([a.ap_mm(v) - b.ap_mm(v) for v in x])
    # the binning error (a line anywhere in its bin stands at the centre) and, for the depth, the edge's
    # estimate (within s/2 of it for one line, s(1 − 1/2k) for k): between profile points both are linear
    assert np.abs(d_off).max() <= OFFSET_SLOPE * BIN_MM / 2 + 1e-9
    assert np.abs(d_ap).max() <= AP_SLOPE * BIN_MM / 2 + DZ_MM * (1 - 1 / (2 * lines)) + 1e-9
    assert abs(d_ap.mean()) < DZ_MM / 10  # the edge's estimate has no bias to speak of (s/12 at k = 3)
    # and not trivially: a profile read a bin off the surface breaks the bound
    assert np.abs(offset_mm(x + BIN_MM) - offset_mm(x)).max() > OFFSET_SLOPE * BIN_MM / 2


def test_outliers_spatter_and_the_part_below_the_floor_change_nothing() -> None:
    rng = np.random.default_rng(4)
    pts = flank(80.0, 84.0, 0.02, rng)  # 2 or 3 lines a bin, each at its own y
    pts = pts[pts[:, 2] > 0.0]
    clean = project_cloud(pts)
    # stray returns off the flank in y, spatter above the top, the part below the pass
    stray = pts[rng.choice(len(pts), 40, replace=False)].copy()
    stray[:, 1] += rng.choice([-1.0, 1.0], 40) * rng.uniform(0.05, 0.5, 40)
    spatter = pts[rng.choice(len(pts), 15, replace=False)].copy()
    spatter[:, 2] = ap_mm(spatter[:, 0]) + rng.uniform(0.3, 1.0, 15)
    below = pts[rng.choice(len(pts), 200, replace=False)].copy()
    below[:, 2] = -rng.uniform(0.0, 2.0, 200)
    below[:, 1] += rng.uniform(-1.0, 1.0, 200)
    dirty = project_cloud(rng.permutation(np.concatenate([pts, stray, spatter, below])))
    assert dirty == clean
    # without the outlier rule the strays move the offset: the rule is what holds it
    loose = project_cloud(np.concatenate([pts, stray]), projection=CloudProjection(outlier_mads=1e6))
    assert loose.ae_offset_mm != clean.ae_offset_mm


def test_noise_enters_the_offset_as_the_median_of_the_bin() -> None:
    rng = np.random.default_rng(5)
    pts = flank(80.0 + BIN_MM / 2, 90.0, BIN_MM, rng)  # a line at each bin's centre: no binning error
    sigma = 0.002
    noisy = pts + np.column_stack([np.zeros(len(pts)), rng.normal(0.0, sigma, len(pts)), np.zeros(len(pts))])
    s = project_cloud(noisy)
    x = np.array(s.x_mm)
    err = np.array(s.ae_offset_mm) - offset_mm(x)
    n = np.mean([np.count_nonzero((pts[:, 0] // BIN_MM == k) & (pts[:, 2] > 0)) for k in x // BIN_MM])
    # the median of n normal samples: σ·sqrt(π/2n) (large n)
    assert np.std(err) == pytest.approx(sigma * math.sqrt(math.pi / (2 * n)), rel=0.2)


def test_a_gap_is_bridged_up_to_the_limit_and_refused_beyond(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    pts = flank(80.0, 90.0, 0.05, rng)
    short = pts[(pts[:, 0] < 84.0) | (pts[:, 0] >= 84.8)]  # 0.8 mm without points: bridged
    s = project_cloud(short)
    assert not any(84.0 < v < 84.8 for v in s.x_mm)
    off = s.profiles()[0]
    lo, hi = max(v for v in s.x_mm if v < 84.0), min(v for v in s.x_mm if v > 84.8)
    assert off(84.4) == pytest.approx(off(lo) + (off(hi) - off(lo)) * (84.4 - lo) / (hi - lo))
    long = pts[(pts[:, 0] < 84.0) | (pts[:, 0] >= 85.5)]
    with pytest.raises(ScanError) as info:
        project_cloud(long, "blade.ply")
    e = info.value
    assert e.column == "x" and "no points from x = 84.000 to 85.500 mm" in str(e) and "1 mm bridged" in str(e)
    assert project_cloud(long, projection=CloudProjection(max_gap_mm=2.0)).x_mm[0] == s.x_mm[0]


def test_a_mesh_gives_its_vertices() -> None:
    rng = np.random.default_rng(7)
    pts = flank(80.0, 82.0, 0.05, rng)
    assert parse_scan_file(ply_bytes(pts, text=False, faces=True)) == project_cloud(pts, "scan")


# an ASCII header of 8 lines: the vertices' rows are lines 9 on
H = "ply\nformat ascii 1.0\ncomment a\nelement vertex 4\n"
H += "property float x\nproperty float y\nproperty float z\nend_header\n"
ASCII_X = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"


@pytest.mark.parametrize(("data", "line", "column", "says"), [
    (b"", 0, "", "the file is empty"),
    (b"plyx\n", 1, "", "not a PLY file"),
    (b"ply\nformat foo 1.0\nend_header\n", 2, "", "PLY header: don't understand format 'foo'"),
    ((H + "1 0 1\n2 0 1\n3 zz 1\n4 0 1\n").encode(), 11, "y", "vertex 3: malformed input"),
    ((H + "1 0 1\n2 0 1\n3 0\n").encode(), 11, "z", "vertex 3: early end-of-line"),
    ((H + "1 0 1\n2 0 1\n").encode(), 11, "", "vertex 3: early end-of-file"),
    ((H + "1 0 1\n2 0 1\n3 nan 1\n4 0 1\n").encode(), 11, "y", "vertex 3: nan is not a finite"),
    ((H + "1 0 1\n2 0 1\n3 0 inf\n4 0 1\n").encode(), 11, "z", "vertex 3: inf is not a finite"),
    (ASCII_X.replace(b"vertex", b"face") + b"end_header\n1\n", 0, "", "no 'vertex' element"),
    (ASCII_X + b"property float z\nend_header\n1 2\n", 0, "y", "no property 'y' (it has x, z)"),
    ((H + "1 0 1\n1.01 0 1\n1.02 0 1\n1.03 0 1\n").encode(), 0, "", "1 bin(s) of 0.05 mm"),
    ((H + "1 0 -1\n2 0 -1\n3 0 -1\n4 0 0\n").encode(), 0, "z", "no point in the cut"),
])  # fmt: skip
def test_bad_files_name_the_file_line_and_property(data: bytes, line: int, column: str, says: str) -> None:
    with pytest.raises(ScanError) as info:
        parse_scan_file(data, "blade.ply")
    e = info.value
    assert (e.line, e.column) == (line, column), str(e)
    assert says in str(e) and str(e).startswith("blade.ply: ")


def test_a_binary_cloud_names_the_vertex_of_a_bad_value() -> None:
    pts = np.array([[80.0, 0.0, 1.0], [80.1, 0.0, 1.0], [80.2, math.nan, 1.0]])
    with pytest.raises(ScanError, match=r"^b.ply: column y: vertex 3: nan is not a finite number$"):
        read_point_cloud(ply_bytes(pts, text=False), "b.ply")


def test_size_limits_and_missing_files(tmp_path: Path) -> None:
    big = tmp_path / "big.ply"
    with big.open("wb") as f:
        f.write(b"ply\n")
        f.truncate(MAX_CLOUD_BYTES + 1)
    with pytest.raises(ScanError, match=r"big\.ply: the file has \d+ bytes, more than the \d+ a point cloud"):
        read_scan(big)
    # a cloud may be larger than a CSV: 11 MB of PLY is read (and refused only for what it holds)
    mid = tmp_path / "mid.ply"
    mid.write_bytes(ASCII_X.replace(b"vertex 1", b"vertex 0") + b"end_header\n" + b" " * 11_000_000)
    with pytest.raises(ScanError, match="no property 'y'"):
        read_scan(mid)
    with pytest.raises(ScanError, match="cannot read it"):
        read_scan(tmp_path / "absent.ply")


def test_projection_parameters_are_checked() -> None:
    for kw, says in (({"bin_mm": 0.0}, "bin_mm: must be a number > 0 mm and ≤ 10 mm, got 0.0"),
                     ({"bin_mm": 11.0}, "≤ 10 mm"), ({"min_points": 0}, "min_points"),
                     ({"min_points": 2.5}, "min_points"), ({"bin_mm": "1"}, "bin_mm"),
                     ({"max_gap_mm": math.nan}, "max_gap_mm"),
                     ({"outlier_mads": True}, "outlier_mads")):  # fmt: skip
        with pytest.raises(ValueError, match=says):
            CloudProjection(**kw)  # type: ignore[arg-type]
    with pytest.raises(ScanError, match=r"a projection .* is for a PLY point cloud"):
        parse_scan_file(b"x_mm,ae_offset_mm,ap_mm\n80,0,2\n81,0,2\n", "b.csv", CloudProjection())


_VALID = ply_bytes(flank(80.0, 80.5, 0.05, np.random.default_rng(8)), text=True)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_mutated_or_random_file_is_read_or_refused_with_a_scan_error(data: st.DataObject) -> None:
    kind = data.draw(st.sampled_from(["mutate", "truncate", "random", "binary-body"]))
    raw = bytearray(_VALID)
    if kind == "mutate":
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    elif kind == "truncate":
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    elif kind == "random":
        raw = bytearray(b"ply\n" + data.draw(st.binary(max_size=400)))
    else:
        head = b"ply\nformat binary_little_endian 1.0\nelement vertex 30\nproperty double x\n"
        head += b"property float y\nproperty uchar z\nend_header\n"
        raw = bytearray(head + data.draw(st.binary(max_size=600)))
    try:
        s = parse_scan_file(bytes(raw), "m.ply")
    except ScanError as e:
        assert str(e).startswith("m.ply")
    else:
        assert len(s.x_mm) >= 2 and all(b > a for a, b in zip(s.x_mm, s.x_mm[1:], strict=False))
        assert all(math.isfinite(v) and v > 0 for v in s.ap_mm)


def scenario_file(tmp_path: Path, workpiece: str) -> Path:
    (tmp_path / "scans").mkdir(exist_ok=True)
    (tmp_path / "scans" / "blade.ply").write_bytes((SCANS / "recontour-buildup.ply").read_bytes())
    text = (Path(__file__).resolve().parents[2] / "controller" / "scenarios" / "recontour.toml").read_text()
    head, rest = text.split("[workpiece]", 1)
    rest = rest.split("[[workpiece.zones]]", 1)[1]
    path = tmp_path / "scan.toml"
    path.write_text(f"{head}[workpiece]\n{workpiece}\n[[workpiece.zones]]{rest}", encoding="utf-8")
    return path


def test_the_scenario_key_reads_a_cloud_relative_to_the_scenario_file(tmp_path: Path) -> None:
    sc = load_scenario(scenario_file(tmp_path, 'scan = "scans/blade.ply"'))
    s = read_scan(SCANS / "recontour-buildup.ply")
    assert sc.scan is not None and sc.scan.x_mm == s.x_mm and sc.workpiece.ap_mm == s.profiles()[1]
    wide = load_scenario(scenario_file(tmp_path, 'scan = "scans/blade.ply"\nscan_bin_mm = 0.2'))
    assert wide.scan is not None and wide.scan.x_mm[1] - wide.scan.x_mm[0] == pytest.approx(0.2)


@pytest.mark.parametrize(("workpiece", "says"), [
    ('scan = "scans/blade.ply"\nscan_bin_mm = -1', r"workpiece\.scan_bin_mm: must be a number > 0 mm"),
    ("scan_bin_mm = 0.1", r"workpiece\.scan_bin_mm: the bin width of a point-cloud scan; there is no scan"),
    ('scan = "scans/blade.ply"\nap_mm = 2.0', r"workpiece\.scan: .*remove workpiece\.ap_mm"),
])  # fmt: skip
def test_scenario_errors_name_the_key(tmp_path: Path, workpiece: str, says: str) -> None:
    with pytest.raises(ScenarioError, match=says):
        load_scenario(scenario_file(tmp_path, workpiece))


def test_the_shipped_cloud_plans_as_the_shipped_profile() -> None:
    """The example cloud (scripts/make_recontour_scan.py: the profile's stock seen by a line scanner, with
    stray returns and spatter) and the profile CSV give the same plan within a per cent per block."""
    base = load_scenario("recontour")
    from controller.process.gcode import parse_gcode
    from controller.process.gcode_export import program_gcode

    op = base.operating
    prog = parse_gcode(program_gcode(base.program(), op.feed_mm_s, op.spindle_rpm, "recontour"))
    plans = []
    for name in ("recontour-buildup.csv", "recontour-buildup.ply"):
        sc = with_scan(base, read_scan(SCANS / name))
        plans.append(plan_feeds(prog.cuts, workpiece=sc.workpiece, cutting=sc.machine.cutting,
                                ae0_mm=op.ae0_mm, reference_n=sc.tuning.reference_n))  # fmt: skip

    # per programmed block (the two plans split it alike or not): the force at the programmed feed
    def before(plan: Plan, parent: int) -> float:
        pieces = plan.pieces_of(parent)
        return sum(p.force_before_n * p.length_mm for p in pieces) / sum(p.length_mm for p in pieces)

    for cut in prog.cuts:
        n = cut.number
        assert before(plans[1], n) == pytest.approx(before(plans[0], n), rel=0.01), n
