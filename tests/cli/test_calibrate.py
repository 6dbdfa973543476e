"""``millforce calibrate``: coefficients from a simulated run and from dynamometer CSV files, the
[machine.cutting] table it writes, its PNG and JSON, and errors naming the file, column or flag."""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import main
from app.runs.files import read_csv_columns
from controller import scenario_from_dict
from controller.params import CuttingParams

# a 3-flute 12 mm cutter down milling the default material at four feeds, the slide centred (controller
# off; the overload limit above the cut's forces)
FEEDS_TOML = """
name = "calibration-feeds"
[machine.cutting]
teeth = 3
diameter_mm = 12.0
up_milling = false
[operating]
spindle_rpm = 5000.0
feed_mm_s = 5.0
ae0_mm = 1.0
x_start_mm = 0.0
[safety]
overload_limit_n = 500.0
overload_hard_n = 1000.0
[[schedule]]
at_s = 0.4
feed_mm_s = 10.0
[[schedule]]
at_s = 0.8
feed_mm_s = 15.0
[[schedule]]
at_s = 1.2
feed_mm_s = 20.0
"""
TRUE = CuttingParams()  # the scenario's material: the machine's default coefficients
Cap = pytest.CaptureFixture[str]
CUTTER = ["--teeth", "3", "--diameter", "12", "--down"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("calib")
    sc = tmp / "feeds.toml"
    sc.write_text(FEEDS_TOML, encoding="utf-8")
    out = tmp / "sim"
    assert main(["simulate", str(sc), "--controller", "off", "--duration", "1.6", "--out", str(out)]) == 0
    return out


def columns(run_dir: Path) -> dict[str, np.ndarray]:
    return read_csv_columns((run_dir / "data.csv").read_text(encoding="utf-8"))


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> Path:
    names = list(cols)
    rows = zip(*(cols[n] for n in names), strict=True)
    body = "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows)
    path.write_text(",".join(names) + "\n" + body, encoding="utf-8")
    return path


def dynamometer_csv(run_dir: Path, path: Path) -> Path:
    """The run's dynamometer channels as a plain recording (t_s, fx_n, fy_n, feed_per_tooth_mm)."""
    d = columns(run_dir)
    return write_csv(path, {"t_s": d["t_s"], "fx_n": d["ff_n"], "fy_n": d["ffn_n"],
                            "feed_per_tooth_mm": d["fz_mm"]})  # fmt: skip


def coefficients_of(doc: dict) -> np.ndarray:
    return np.array([doc["coefficients"][n]["value"] for n in ("ktc_n_mm2", "krc_n_mm2", "kte_n_mm",
                                                                "kre_n_mm")])  # fmt: skip


TRUE_K = np.array([TRUE.ktc_n_mm2, TRUE.krc_n_mm2, TRUE.kte_n_mm, TRUE.kre_n_mm])


def test_a_simulated_run_gives_the_machines_coefficients(run_dir: Path, tmp_path: Path,
                                                         capsys: Cap) -> None:  # fmt: skip
    toml_path, png = tmp_path / "cutting.toml", tmp_path / "fit.png"
    assert main(["calibrate", str(run_dir), *CUTTER, "--out", str(toml_path), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("calibrated from 4 cuts") and "3 teeth, D = 12 mm, down milling" in out
    assert "ktc_n_mm2" in out and "95 % [" in out and "residual" in out and f"wrote {toml_path}" in out
    table = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    cutting = scenario_from_dict({"name": "calibrated", **table}).machine.cutting
    assert (cutting.teeth, cutting.diameter_mm, cutting.up_milling) == (3, 12.0, False)
    got = np.array([cutting.ktc_n_mm2, cutting.krc_n_mm2, cutting.kte_n_mm, cutting.kre_n_mm])
    np.testing.assert_allclose(got, TRUE_K, rtol=0.02)
    assert png.stat().st_size > 10_000
    assert main(["calibrate", str(run_dir / "data.csv"), *CUTTER, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(coefficients_of(doc), got, rtol=1e-12)
    for name, t in zip(("ktc_n_mm2", "krc_n_mm2", "kte_n_mm", "kre_n_mm"), TRUE_K, strict=True):
        lo, hi = doc["coefficients"][name]["interval"]
        assert lo <= t <= hi, name
    assert doc["n_cuts"] == 4 and doc["dof"] == 2 * doc["n_observations"] - 4


def test_a_simulated_run_names_its_cutter(run_dir: Path, tmp_path: Path, capsys: Cap) -> None:
    """``simulate --out`` keeps what ran (config.json): calibrate reads the cutter from a scenario file's
    tables and from a built-in's name, without the cutter flags, and fits as with them; a folder
    without config.json asks for them."""
    from controller import load_scenario

    cfg = json.loads((run_dir / "config.json").read_text(encoding="utf-8"))
    assert cfg["scenario"] == "calibration-feeds" and cfg["controller"] == "off"
    assert cfg["scenario_dict"]["machine"]["cutting"]["teeth"] == 3
    assert main(["calibrate", str(run_dir), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(coefficients_of(doc), TRUE_K, rtol=0.02)  # the cutter's 3 teeth, 12 mm
    built = tmp_path / "built-in"
    assert main(["simulate", "spindle-change", "--out", str(built)]) == 0
    assert "config.json" in capsys.readouterr().out
    assert main(["calibrate", str(built)]) == 0
    cut = load_scenario("spindle-change").machine.cutting
    assert f"{cut.teeth} teeth, D = {cut.diameter_mm:g} mm" in capsys.readouterr().out
    (built / "config.json").unlink()
    assert main(["calibrate", str(built)]) == 2
    err = capsys.readouterr().err
    assert "--teeth: required for" in err and "it has no config.json beside it" in err


def test_csv_files_one_per_cut_with_fz_or_feed_give_the_same_fit(run_dir: Path, tmp_path: Path,
                                                                 capsys: Cap) -> None:  # fmt: skip
    one = dynamometer_csv(run_dir, tmp_path / "all.csv")
    flags = [*CUTTER, "--ae", "1.0", "--ap", "2.0", "--rpm", "5000", "--json"]
    assert main(["calibrate", str(one), *flags]) == 0
    whole = coefficients_of(json.loads(capsys.readouterr().out))
    np.testing.assert_allclose(whole, TRUE_K, rtol=0.02)
    # the same samples as one file per cut, without the feed column
    d = columns(run_dir)
    files, fz = [], []
    for i, c in enumerate(np.unique(d["fz_mm"])):
        sel = d["fz_mm"] == c
        files.append(str(write_csv(tmp_path / f"cut{i}.csv", {"t_s": d["t_s"][sel], "fx_n": d["ff_n"][sel],
                                                               "fy_n": d["ffn_n"][sel]})))  # fmt: skip
        fz.append(float(c))
    assert main(["calibrate", *files, *flags, "--fz", ",".join(map(repr, fz))]) == 0
    np.testing.assert_allclose(coefficients_of(json.loads(capsys.readouterr().out)), whole, rtol=1e-9)
    feeds = [repr(c * 3 * 5000.0 / 60.0) for c in fz]  # v_f = c · N · n
    assert main(["calibrate", *files, *flags, "--feed", ",".join(feeds)]) == 0
    np.testing.assert_allclose(coefficients_of(json.loads(capsys.readouterr().out)), whole, rtol=1e-9)


def test_csv_with_the_spindle_angle_needs_no_speed(tmp_path: Path, run_dir: Path,
                                                   capsys: Cap) -> None:  # fmt: skip
    d = columns(run_dir)
    angle = (2.0 * np.pi * 5000.0 / 60.0 * d["t_s"]) % (2.0 * np.pi)
    p = write_csv(tmp_path / "enc.csv", {"t_s": d["t_s"], "fx_n": d["ff_n"], "fy_n": d["ffn_n"],
                                        "feed_per_tooth_mm": d["fz_mm"], "angle_rad": angle})  # fmt: skip
    assert main(["calibrate", str(p), *CUTTER, "--ae", "1", "--ap", "2", "--whole-cut", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_observations"] == 4 and doc["dof"] == 4
    np.testing.assert_allclose(coefficients_of(doc), TRUE_K, rtol=0.02)


@pytest.mark.parametrize(("make", "argv", "words"), [
    (lambda t, r: write_csv(t / "a.csv", {"t_s": [1e-4, 2e-4], "fx_n": [1.0, 1.0]}), [],
     "a.csv: column fy_n: missing"),
    (lambda t, r: dynamometer_csv(r, t / "b.csv"), ["--ap", "2", "--rpm", "5000"], "--ae: required"),
    (lambda t, r: dynamometer_csv(r, t / "c.csv"), ["--ae", "1", "--ap", "2"], "--rpm: required"),
    (lambda t, r: write_csv(t / "d.csv", {"t_s": [1e-4, 2e-4], "fx_n": [1.0, 1.0], "fy_n": [1.0, 1.0]}),
     ["--ae", "1", "--ap", "2", "--rpm", "5000", "--fz", "0.1,0.2"], "--fz: 2 values for 1 files"),
    (lambda t, r: write_csv(t / "e.csv", {"t_s": np.arange(1, 101) * 2e-4, "fx_n": np.ones(100),
                                          "fy_n": np.ones(100), "feed_per_tooth_mm": np.full(100, 0.05)}),
     ["--ae", "1", "--ap", "2", "--rpm", "5000"], "e.csv: t_s: the cut at feed per tooth 0.05 mm"),
    (lambda t, r: write_csv(t / "f.csv", {"t_s": np.arange(1, 301) * 2e-4, "fx_n": np.ones(300),
                                          "fy_n": np.ones(300), "feed_per_tooth_mm": np.full(300, 0.05)}),
     ["--ae", "1", "--ap", "2", "--rpm", "5000"], "feed_per_tooth_mm: 1 distinct feed per tooth"),
    (lambda t, r: t / "missing.csv", [], "missing.csv: cannot read"),
])  # fmt: skip
def test_bad_input_names_the_file_column_or_flag(make: Callable[[Path, Path], Path], argv: list[str],
                                                 words: str, tmp_path: Path, run_dir: Path,
                                                 capsys: Cap) -> None:  # fmt: skip
    path = make(tmp_path, run_dir)
    assert main(["calibrate", str(path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("millforce calibrate: error: ") and words in err, err


@pytest.mark.parametrize(("argv", "flag"), [(["--teeth", "0"], "--teeth"), (["--ae", "-1"], "--ae"),
                                            (["--fz", "0.1,x"], "--fz"), (["--up", "--down"], "--down"),
                                            (["--skip-revs", "1.5"], "--skip-revs")])  # fmt: skip
def test_bad_flags_are_named(argv: list[str], flag: str, run_dir: Path,
                             capsys: Cap) -> None:  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(run_dir), *argv])
    assert exc.value.code == 2
    assert f"argument {flag}" in capsys.readouterr().err


def test_a_fit_the_machine_cannot_take_is_not_written(tmp_path: Path, capsys: Cap) -> None:
    # forces that fall as the feed grows: negative cutting coefficients
    t = np.arange(1, 201) * 2e-4
    c = np.r_[np.full(100, 0.05), np.full(100, 0.1)]
    p = write_csv(tmp_path / "odd.csv", {"t_s": t, "fx_n": 1.0 + 20.0 * c, "fy_n": 1.0 + 20.0 * c,
                                         "feed_per_tooth_mm": c})  # fmt: skip
    out = tmp_path / "cutting.toml"
    assert main(["calibrate", str(p), "--ae", "1", "--ap", "2", "--rpm", "6000", "--skip-revs", "0",
                 "--out", str(out)]) == 1  # fmt: skip
    assert "--out: ktc_n_mm2: fitted -" in capsys.readouterr().err and not out.exists()
