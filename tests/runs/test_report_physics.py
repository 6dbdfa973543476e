"""The physics pages of a report: the spectrum figure holds the spectrum of the run's last whole
revolutions (the live API's window and numerics, against a direct projection of the recorded samples),
with the harmonic marks where the spindle speed puts them; the lobes figure holds the lobes of the
scenario's modes (computed again independently) and the run's operating points; without modes there is
no lobes page and the HTML says why."""

from __future__ import annotations

import html
import math

import numpy as np
import pytest

from app.cli.main import main
from app.runs.report import load_runs
from app.runs.report_physics import LOBES_POINTS, lobes_figure, run_spectrum, spectrum_figure
from app.runs.writer import record_result
from controller import scenario_from_dict, simulate
from controller.analysis.lobes import cut_of, lobes

# a cutter with runout (the spectrum's once-per-revolution line) and, a run of its own, the literature's
# one mode (the lobes; the vibrating tool is modelled without runout)
SCENARIO = {"name": "bench-runout", "duration_s": 0.6, "mode": "off",
            "machine": {"cutting": {"teeth": 2, "up_milling": False, "ktc_n_mm2": 600.0, "krc_n_mm2": 200.0,
                                    "runout_um": 5.0},
                        "dynamometer": {"noise_n": 0.0}},
            "operating": {"ae0_mm": 0.5, "x_start_mm": 80.0}, "workpiece": {"ap_mm": 1.5},
            "schedule": [{"at_s": 0.3, "spindle_rpm": 7000.0}]}  # fmt: skip
MODES = {**SCENARIO, "name": "bench-modes",
         "machine": {"cutting": {**SCENARIO["machine"]["cutting"], "runout_um": 0.0},
                     "dynamometer": {"noise_n": 0.0},
                     "structure": {"x": [{"frequency_hz": 922.0, "damping": 0.011,
                                          "mass_kg": 0.03993}]}}}  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    results = [simulate(scenario_from_dict(SCENARIO), seed=0), simulate("paper-fig7", seed=0, duration_s=0.3),
               simulate(scenario_from_dict(MODES), seed=0)]  # fmt: skip
    ids = [record_result(results[0], root, scenario_dict=SCENARIO), record_result(results[1], root),
           record_result(results[2], root, scenario_dict=MODES)]  # fmt: skip
    return root, ids, results


def by_gid(ax, gid):
    return [a for a in [*ax.lines, *ax.collections, *ax.texts] if a.get_gid() == gid]


def test_the_spectrum_page_holds_the_last_whole_revolutions(runs):
    root, ids, results = runs
    rr = load_runs(ids, root)
    b = run_spectrum(rr[0])
    # after the speed change at 0.3 s: 7000 1/min, 7 revolutions are 300 samples; 0.3 s less the first
    # revolution is 1457 samples, so 4 × 300
    assert b["ready"] and b["spindle_rpm"] == 7000.0 and b["samples"] == 1200 and b["revolutions"] == 28
    d = results[0].data
    x = d["ff_n"][-1200:]
    n = np.arange(1200)
    k1 = 2 * abs(np.exp(-2j * math.pi * n * 7000 / 60 * 2e-4) @ (x - x.mean())) / 1200
    assert b["channels"]["ff_n"]["harmonics_n"][0] == pytest.approx(k1, rel=1e-9)
    assert b["channels"]["force_n"]["harmonics_n"][0] < 1e-9 and b["noise_floor_n"] == 0.0
    fig = spectrum_figure(rr[:2])
    ax0, ax1 = fig.axes
    [line] = by_gid(ax0, "spectrum_ff_n")
    np.testing.assert_array_equal(line.get_xdata(), b["freq_hz"][1:])
    np.testing.assert_array_equal(
        line.get_ydata(), np.maximum(b["channels"]["ff_n"]["amplitude_n"][1:], 1e-4)
    )
    tooth = sorted(ln.get_xdata()[0] for ln in by_gid(ax0, "tooth_harmonic"))
    assert tooth == pytest.approx([2 * 7000 / 60 * k for k in range(1, len(tooth) + 1)])
    assert len(by_gid(ax0, "spindle_harmonic")) == len(tooth) + 1  # 21 harmonics up to 2500 Hz, 10 tooth
    assert not by_gid(ax0, "noise_floor") and ax0.get_yscale() == "log"  # a quiet dynamometer: none
    assert by_gid(ax1, "spectrum_force_n") and "paper-fig7" in ax1.get_title()
    # 0.3 s less the first revolution: 1450 samples, 29 revolutions of 50; σ = 0.5 N
    assert by_gid(ax1, "noise_floor")[0].get_ydata()[0] == pytest.approx(0.5 * math.sqrt(6 / 1450))


def test_the_lobes_page_holds_the_lobes_and_the_operating_points(runs):
    root, ids, results = runs
    rr = load_runs(ids, root)
    fig = lobes_figure(rr)
    [ax] = fig.axes  # only the run whose scenario has modes
    sc = results[2].scenario
    grid = np.linspace(5000.0, 25000.0, LOBES_POINTS)
    [sd] = by_gid(ax, "lobes_sd")
    np.testing.assert_array_equal(sd.get_xdata(), grid)
    some = slice(0, None, 16)  # computed again at a few of the speeds
    want = lobes(sc.structure, cut_of(sc.machine.cutting, 0.5), grid[some])
    np.testing.assert_allclose(sd.get_ydata()[some], np.where(np.isfinite(want.sd_mm), want.sd_mm, np.nan))
    [pts] = by_gid(ax, "operating")
    assert sorted(zip(pts.get_xdata(), pts.get_ydata(), strict=True)) == [(6000.0, 1.5), (7000.0, 1.5)]
    [last] = by_gid(ax, "operating_last")
    assert (last.get_xdata()[0], last.get_ydata()[0]) == (7000.0, 1.5)
    assert lobes_figure(rr[:2]) is None


def test_the_report_writes_the_pages_and_says_what_it_left_out(runs, tmp_path):
    root, ids, _ = runs
    out = tmp_path / "rep"
    assert main(["report", *ids, "--out", str(out), "--runs-dir", str(root)]) == 0
    assert (out / "spectrum.png").is_file() and (out / "lobes.png").is_file()
    page = (out / "metrics.html").read_text()
    assert 'src="spectrum.png"' in page and 'src="lobes.png"' in page
    one = tmp_path / "one"
    assert main(["report", ids[1], "--out", str(one), "--runs-dir", str(root)]) == 0
    assert (one / "spectrum.png").is_file() and not (one / "lobes.png").exists()
    said = html.unescape((one / "metrics.html").read_text())
    assert "No lobes: no run's scenario has [machine.structure]" in said
