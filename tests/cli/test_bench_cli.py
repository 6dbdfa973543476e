"""``millforce bench``: the same command gives the same scorecard bytes (in worker processes or in this
one), the measured part apart; its four outputs; bad input gets one line naming the argument or flag,
and nothing is written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli.main import main

SMALL = ["fixed", "robust", "--seeds", "1", "--family", "setpoint", "--family", "sensor", "-q"]  # 8 runs


@pytest.fixture(scope="module")
def twice(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    a = tmp_path_factory.mktemp("bench-a")
    b = tmp_path_factory.mktemp("bench-b")
    assert main(["bench", *SMALL, "--workers", "2", "--out", str(a)]) == 0
    assert main(["bench", *SMALL, "--workers", "1", "--out", str(b)]) == 0
    return a, b


def test_the_same_command_gives_the_same_scorecard_bit_for_bit(twice: tuple[Path, Path]) -> None:
    a, b = twice
    assert (a / "scorecard.json").read_bytes() == (b / "scorecard.json").read_bytes()
    head = "## Measured"
    md_a, md_b = ((p / "scorecard.md").read_text() for p in twice)
    assert md_a.split(head)[0] == md_b.split(head)[0]  # every table but the measured one
    ta, tb = (json.loads((p / "timing.json").read_text()) for p in twice)
    assert (ta["workers"], tb["workers"]) == (2, 1)
    assert ta["worker_processes"] == 2 and tb["worker_processes"] == 1  # the runs went where they were sent
    assert ta["where"] == "2 local processes" and tb["where"] == "this process"
    for t in (ta, tb):
        assert set(t["cpu_us_per_step"]) == {"fixed", "robust"} and all(
            v > 0 for v in t["cpu_us_per_step"].values()
        )
        assert t["wall_s"] > 0


def test_the_scorecard_says_what_ran(twice: tuple[Path, Path]) -> None:
    card = json.loads((twice[0] / "scorecard.json").read_text())
    assert card["suite"] == "v1" and card["seeds"] == [0] and card["families"] == ["setpoint", "sensor"]
    assert card["complete"] is False and len(card["fingerprint"]) == 64
    assert "wall_s" not in json.dumps(card) and "cpu" not in json.dumps(card)  # nothing measured in it
    assert list(card["controllers"]) == ["fixed", "robust"]
    runs = card["controllers"]["robust"]["runs"]
    names = ["setpoint", "sensor-dropout", "sensor-stale", "sensor-spike"]
    assert [(r["case"], r["seed"]) for r in runs] == [(n, 0) for n in names]
    robust = card["controllers"]["robust"]
    assert robust["alarms"] == sum(r["figures"]["alarms"] for r in runs) >= 2  # the dropout's and the stale's
    assert robust["alarms_unprovoked"] == sum(r["figures"]["alarms"] for r in runs if r["family"] != "sensor")
    assert card["design"] == {}  # no gain family: no design to compare against
    md = (twice[0] / "scorecard.md").read_text()
    assert "millforce bench fixed robust --suite v1 --seeds 1 --family setpoint --family sensor" in md
    assert "not the whole suite's scorecard" in md


def test_the_page_embeds_its_plots(twice: tuple[Path, Path]) -> None:
    page = (twice[0] / "scorecard.html").read_text()
    assert page.startswith("<!doctype html>") and page.count('src="data:image/png;base64,') == 1
    assert "<td>robust</td>" in page and "CPU µs per controller step" in page


def test_an_unknown_controller_is_named_and_nothing_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "never"
    assert main(["bench", "robust", "pid-of-mine", "--seeds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("millforce bench: error: CONTROLLER 'pid-of-mine':") and "robust" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_controller_given_twice_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "fixed", "fixed", "--out", str(tmp_path / "x")]) == 2
    assert "CONTROLLER 'fixed': given twice" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("seeds", ["0", "-3", "2.5", "many", "1001"])
def test_bad_seeds_name_the_flag(seeds: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bench", "fixed", "--seeds", seeds, "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --seeds:" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


BAD = [(["--suite", "v0"], "--suite: unknown suite 'v0'; suites: v1"),
       (["--family", "chatter"], "--family 'chatter': not a family")]  # fmt: skip


@pytest.mark.parametrize(("args", "named"), BAD)
def test_a_bad_suite_or_family_is_named(args: list[str], named: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    assert main(["bench", "fixed", *args, "--out", str(tmp_path / "x")]) == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_an_out_that_is_a_file_is_named_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "taken"
    out.write_text("mine")
    assert main(["bench", "fixed", "--out", str(out)]) == 2
    assert f"--out: {out} is a file, not a folder" in capsys.readouterr().err
    assert out.read_text() == "mine"


def test_bad_workers_name_the_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "fixed", "--workers", "0", "--out", str(tmp_path / "x")])
    assert "argument --workers:" in capsys.readouterr().err


def test_the_readme_table_is_the_one_the_command_prints(twice: tuple[Path, Path]) -> None:
    """The README's controllers table has the generator's header and one row per controller, in the order
    of the command beside it (its figures come from running that command: docs/benchmark.md)."""
    from app.runs.bench_report import controllers_table

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    command = "millforce bench robust paper fixed off gs-pi --suite v1 --seeds 5"
    after = readme.split(command, 1)[1]
    rows = [ln for ln in after.split("\n\n", 2)[1].splitlines()]
    card = json.loads((twice[0] / "scorecard.json").read_text())
    gains = [{"gain": g} for g in (0.25, 0.5, 1.0, 2.0, 4.0)]
    card["controllers"] = {n: {**card["controllers"]["fixed"], "gains": gains} for n in command.split()[2:7]}
    generated = controllers_table(card)
    assert rows[:2] == generated[:2]
    names = [f"`{n}`" for n in command.split()[2:7]]
    assert [r.split("|")[1].strip() for r in rows[2:]] == names
