"""The command line an operator meets: help everywhere, one runs folder (absolute), one meaning of --out,
run ids by prefix or `latest`, a closed pipe ending quietly, a live session's verdict in `runs`."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli.main import EXIT_PIPE, build_parser, main
from app.runs.store import RunStore

ROOT = Path(__file__).resolve().parents[2]


def _walk(parser: argparse.ArgumentParser, path: str = "millforce"):
    """(command path, parser) for the root and every subcommand, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, f"{path} {name}")


def test_every_command_has_a_description_and_every_option_a_help() -> None:
    missing = []
    commands = list(_walk(build_parser()))
    assert len(commands) >= 9  # the root and its eight commands: the walk reached them
    for path, parser in commands:
        if not parser.description:
            missing.append(f"{path}: no description")
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                names = {a.dest for a in action._choices_actions}
                missing += [f"{path} {n}: no help" for n in action.choices if n not in names]
                missing += [f"{path} {a.dest}: no help" for a in action._choices_actions if not a.help]
            elif not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}: no help")
    assert missing == []


def test_out_is_an_output_folder_and_the_runs_folder_only_runs_dir() -> None:
    outs, runs_dirs = [], []
    for path, parser in _walk(build_parser()):
        for action in parser._actions:
            if "--out" in action.option_strings:
                outs.append((path, action.help))
            if "--runs-dir" in action.option_strings:
                runs_dirs.append(path.split()[-1])
    assert {"simulate", "report", "sweep"} <= {p.split()[-1] for p, _ in outs}
    # --out names where a command's output goes, never the runs folder
    assert all(re.search(r"output (folder|file)", h or "") for _, h in outs), outs
    assert all("runs" not in (h or "") for _, h in outs), outs
    # every command that reads or writes recorded runs takes --runs-dir
    assert {"serve", "session", "record", "runs", "report"} <= set(runs_dirs)
    assert "simulate" not in runs_dirs and "sweep" not in runs_dirs


def test_millforce_alone_prints_the_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    out = capsys.readouterr().out
    assert out.startswith("usage: millforce") and "simulate" in out and "--runs-dir" in out


def test_a_closed_pipe_ends_quietly() -> None:
    """`millforce simulate demo | head -1`: the reader goes away before the output is written."""
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "simulate", "demo", "--duration", "0.2"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the child has imported numpy, let alone printed
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_PIPE == 141
    assert err == ""  # no BrokenPipeError traceback, nothing at all


def _record(*args: str) -> int:
    return main(["record", "paper-fig7", "--duration", "0.05", *args])


def test_runs_folder_flag_env_and_default_are_one_absolute_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MILLFORCE_RUNS", raising=False)
    assert _record() == 0  # default: ./runs of the working directory
    assert f"recorded in {tmp_path / 'runs'}\n" in capsys.readouterr().out
    monkeypatch.setenv("MILLFORCE_RUNS", "env-runs")  # relative: resolved against the working directory
    assert _record() == 0
    assert f"recorded in {tmp_path / 'env-runs'}\n" in capsys.readouterr().out
    assert _record("--runs-dir", "flag-runs") == 0  # the flag wins over the variable
    assert f"recorded in {tmp_path / 'flag-runs'}\n" in capsys.readouterr().out
    for name in ("runs", "env-runs", "flag-runs"):
        assert len(RunStore(tmp_path / name).list()) == 1
    os.chdir(ROOT)  # from elsewhere, the variable's folder is where the runs are listed from
    monkeypatch.setenv("MILLFORCE_RUNS", str(tmp_path / "env-runs"))
    assert main(["runs"]) == 0
    assert capsys.readouterr().out.endswith(f"1 runs in {tmp_path / 'env-runs'}\n")


def test_run_ids_by_prefix_and_latest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = str(tmp_path / "runs")
    assert _record("--runs-dir", runs, "--seed", "1") == 0
    assert _record("--runs-dir", runs, "--seed", "2") == 0
    capsys.readouterr()
    store = RunStore(runs)
    newest, older = (r.id for r in store.list())
    assert store.get(newest).seed == 2
    common = newest[: next(i for i, (a, b) in enumerate(zip(newest, older, strict=True)) if a != b)]
    # an ambiguous prefix is an error naming the candidates
    assert main(["report", common, "--out", str(tmp_path / "r0"), "--runs-dir", runs]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and newest in err and older in err and "RUN" in err
    # a unique prefix and `latest` name one run
    assert main(["report", newest[: len(common) + 1], older[: len(common) + 1],
                 "--out", str(tmp_path / "r1"), "--runs-dir", runs]) == 0  # fmt: skip
    assert main(["report", "latest", "--out", str(tmp_path / "r2"), "--runs-dir", runs]) == 0
    capsys.readouterr()
    table = (tmp_path / "r2" / "metrics.csv").read_text()
    assert newest in table and older not in table
    assert main(["report", "nope", "--out", str(tmp_path / "r3"), "--runs-dir", runs]) == 3


def test_runs_shows_a_sessions_verdict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = tmp_path / "runs"
    store = RunStore(runs)
    assert _record("--runs-dir", str(runs)) == 0
    rid = store.list()[0].id
    store.set_verdict(rid[:20], "pass")
    capsys.readouterr()
    assert main(["runs", "--runs-dir", str(runs)]) == 0
    out = capsys.readouterr().out
    header, row = out.splitlines()[:2]
    cells = dict(zip(header.split(), row.split(), strict=False))
    assert cells["id"] == rid and cells["verdict"] == "pass" and cells["status"] == "complete"
    assert re.search(r"1 runs in /", out)
