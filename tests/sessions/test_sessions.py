"""Scripted sessions: expectations judged against independently computed numbers, exit codes, messages,
JUnit XML; steps land at the right sample."""

from __future__ import annotations

import re
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from app.cli.main import main
from app.runs.store import RunStore
from app.sessions.format import SessionError, load_session
from app.sessions.runner import run_session
from controller import load_scenario, simulate

DUR = 0.6


@pytest.fixture(scope="module")
def truth():
    """The run the session describes, simulated directly (no session code): off controller, seed 2."""
    r = simulate("paper-fig7", controller="off", seed=2, duration_s=DUR)
    t, f, ref = r.t_s, r.force_n, r.reference_n
    w = (t >= 0.45) & (t <= DUR)
    return {
        "rms": float(np.sqrt(np.mean((f[w] - ref[w]) ** 2))),
        "mean": float(np.mean(f[w])),
        "max": float(np.max(f)),
        "n": len(r),
    }


def write(tmp_path, body: str, name: str = "s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


def session_text(truth, *, rms_limit: float) -> str:
    return f"""
        name = "t"
        scenario = "paper-fig7"
        controller = "off"
        seed = 2
        duration_s = {DUR}

        [[expect]]
        kind = "rms_error_below"
        from_s = 0.45
        value_n = {rms_limit!r}

        [[expect]]
        kind = "mean_force_between"
        from_s = 0.45
        min_n = {truth["mean"] - 0.01!r}
        max_n = {truth["mean"] + 0.01!r}

        [[expect]]
        kind = "max_force_below"
        value_n = {truth["max"] + 1e-9!r}

        [[expect]]
        kind = "never_saturated"

        [[expect]]
        kind = "no_alarms"
    """


def test_passing_session_exit_0_and_records(tmp_path, truth, capsys):
    p = write(tmp_path, session_text(truth, rms_limit=truth["rms"] * 1.01))
    code = main(["session", str(p), "--runs-dir", str(tmp_path / "runs"), "--junit", str(tmp_path / "j.xml")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert out.count("PASS ") == 5 and "FAIL" not in out
    [run] = RunStore(tmp_path / "runs").list()
    assert (run.kind, run.verdict, run.controller, run.seed, run.n_samples) == (
        "session",
        "pass",
        "off",
        2,
        truth["n"],
    )
    root = ET.parse(tmp_path / "j.xml").getroot()
    assert root.tag == "testsuites" and root.get("tests") == "5" and root.get("failures") == "0"
    assert root.findall(".//failure") == []


def test_failing_expectation_one_line_with_measured_value(tmp_path, truth, capsys):
    limit = truth["rms"] * 0.9  # the real RMS error is above this: must fail
    p = write(tmp_path, session_text(truth, rms_limit=limit))
    code = main(["session", str(p), "--no-record", "--junit", str(tmp_path / "j.xml"), "-q"])
    out = capsys.readouterr().out
    assert code == 1
    fails = [ln for ln in out.splitlines() if ln.startswith("FAIL")]
    assert len(fails) == 1
    m = re.search(r"RMS error ([0-9.]+) N, expected < ([0-9.]+) N", fails[0])
    assert m and float(m.group(1)) == pytest.approx(truth["rms"], rel=1e-3)
    assert float(m.group(2)) == pytest.approx(limit, rel=1e-5)
    assert "PASS" not in out  # -q prints failures only
    root = ET.parse(tmp_path / "j.xml").getroot()
    assert root.get("failures") == "1"
    [failure] = root.findall(".//testcase/failure")
    assert failure.get("type") == "rms_error_below" and "RMS error" in failure.get("message")
    assert len(root.findall(".//testcase")) == 5


def test_steps_reference_and_fault_land_at_their_sample(tmp_path):
    p = write(
        tmp_path,
        """
        scenario = "paper-fig7"
        controller = "fixed"
        duration_s = 0.6

        [[step]]
        at_s = 0.2
        reference_n = 9.0

        [[step]]
        at_s = 0.4
        fault = "tool_breakage"

        [[expect]]
        name = "no force once the tool is broken"
        kind = "max_force_below"
        from_s = 0.5
        value_n = 0.5

        [[expect]]
        kind = "no_alarms"
        from_s = 0.45

        [[expect]]
        kind = "no_alarms"
    """,
    )
    rep = run_session(load_session(p), record=False)
    [a, b, c] = rep.outcomes
    assert a.passed and b.passed  # a broken tool cuts nothing; the fault event lies before 0.45 s
    assert not c.passed and "fault 'tool_breakage' at t = 0.4" in c.message
    s = rep.runs[0].samples
    ref = s.reference_n
    # the schedule applies a change before the step that starts at its time: sample k has t = k·Ts
    assert np.all(ref[s.t_s <= 0.2 + 1e-9] == 10.5) and np.all(ref[s.t_s > 0.2 + 1e-9] == 9.0)


def test_paper_fig8_is_unreachable(tmp_path):
    p = write(
        tmp_path,
        """
        scenario = "paper-fig8"
        controller = "off"
        duration_s = 0.6
        [[expect]]
        kind = "reachable_is"
        value = false
        [[expect]]
        kind = "reachable_is"
        value = true
    """,
    )
    rep = run_session(load_session(p), record=False)
    # DESIGN.md: at most 11.46 N at a_p = 2.0 mm over ±200 µm, far from 15.5 N
    assert [o.passed for o in rep.outcomes] == [True, False]
    assert "11.46" in rep.outcomes[1].message


def test_controllers_list_and_filters(tmp_path):
    p = write(
        tmp_path,
        """
        scenario = "paper-fig7"
        controllers = ["fixed", "off"]
        duration_s = 0.5
        [[expect]]
        kind = "never_saturated"
        [[expect]]
        kind = "saturated_fraction_above"
        controller = "off"
        value = 0.5
    """,
    )
    rep = run_session(load_session(p), record=False)
    assert [(o.controller, o.expectation.kind, o.passed) for o in rep.outcomes] == [
        ("fixed", "never_saturated", True),
        ("off", "never_saturated", True),
        ("off", "saturated_fraction_above", False),
    ]
    assert len(rep.junit().getroot().findall("testsuite")) == 2


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ('scenario = "paper-fig7"\n[[expect]]\nkind = "rms_below"\nvalue_n = 1', "expect[0].kind"),
        ('scenario = "paper-fig7"\n[[expect]]\nkind = "rms_error_below"', "needs value_n"),
        ('scenario = "nope"\n[[expect]]\nkind = "no_alarms"', "scenario"),
        ('scenario = "paper-fig7"\n[[step]]\nat_s = 0.1\nbogus = 1\n[[expect]]\nkind = "no_alarms"', "bogus"),
        ('scenario = "paper-fig7"\n[tuning]\nlam = 3\n[[expect]]\nkind = "no_alarms"', "lam"),
        ('scenario = "paper-fig7"\ncontroller = "pid"\n[[expect]]\nkind = "no_alarms"', "controller"),
        ('scenario = "paper-fig7"', "[[expect]]"),
    ],
)
def test_bad_session_one_line_exit_2(tmp_path, capsys, body, needle):
    p = write(tmp_path, body)
    with pytest.raises(SessionError, match=re.escape(needle)):
        load_session(p)
    assert main(["session", str(p), "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_bad_flag_exit_2_names_flag(capsys):
    with pytest.raises(SystemExit) as e:
        main(["session", "x.toml", "--seed", "abc"])
    assert e.value.code == 2
    assert "--seed" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["paper-fig7", "paper-fig8", "compare-controllers", "recontour"])
def test_shipped_sessions_pass_at_their_own_seed(name):
    # what `millforce session NAME` runs for a new user: every expectation of the examples must hold
    from app.sessions.format import resolve_session_path

    rep = run_session(load_session(resolve_session_path(name)), record=False)
    failed = [o.message for o in rep.outcomes if not o.passed]
    assert rep.passed and not failed, failed


def test_shipped_sessions_parse():
    from app.sessions.format import resolve_session_path

    for name in ("paper-fig7", "paper-fig8", "compare-controllers", "recontour"):
        s = load_session(resolve_session_path(name))
        assert s.expectations and s.scenario().name == load_scenario(s.scenario_name).name
    s = load_session(resolve_session_path("compare-controllers"))
    assert s.controllers == ("paper", "robust", "fixed", "off")


def test_no_block_out_of_tolerance_judges_the_block_records(tmp_path):
    """On `recontour` (headless): the first pass leaves blocks out of tolerance, which the expectation
    names (the blocks of the simulator's own records); after the repeat pass none are."""
    from controller import Simulator

    path = write(
        tmp_path,
        textwrap.dedent("""
        name = "recontour-check"
        scenario = "recontour"
        controller = "robust"
        [[expect]]
        kind = "no_block_out_of_tolerance"
        to_s = 1.2
        [[expect]]
        kind = "no_block_out_of_tolerance"
        from_s = 1.25
    """),
    )
    rep = run_session(load_session(path), record=False)
    first, after = rep.outcomes
    sim = Simulator(load_scenario("recontour"), mode="robust", seed=0)
    for _ in range(round(1.2 / sim.ts_s)):
        sim.step()
    assert not first.passed and first.measured == sorted(sim.out_of_tolerance()) and first.measured
    assert after.passed and after.measured == [] and "after the repeat pass" in after.message


def test_no_chatter_holds_before_the_depth_step_of_chatter_onset_and_fails_after_it(tmp_path):
    # the truth: the chatter channel of the same run simulated directly, and its chatter_detected event
    r = simulate("chatter-onset", controller="off", seed=3, duration_s=0.8)
    (onset,) = [t for t, kind, _ in r.events if kind == "chatter_detected"]
    flagged = int(np.sum(r.data["chatter"][r.t_s >= 0.4]))
    assert flagged > 0
    p = write(
        tmp_path,
        """
        scenario = "chatter-onset"
        controller = "off"
        duration_s = 0.8
        seed = 3

        [[expect]]
        kind = "no_chatter"
        to_s = 0.4

        [[expect]]
        kind = "no_chatter"
        from_s = 0.4
    """,
    )
    rep = run_session(load_session(p), record=False)
    before, after = rep.outcomes
    assert before.passed
    assert not after.passed
    m = re.search(r"chatter detected in (\d+) samples of \d+, first at t = ([0-9.]+) s", after.message)
    assert m and int(m.group(1)) == flagged
    # the channel is set from the sample the detector trips in: the event's time
    assert float(m.group(2)) == pytest.approx(onset, abs=1.5 * r.scenario.machine.ts_s)
