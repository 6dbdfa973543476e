"""Plugin controllers on the command line: ``--controller NAME|package.module:Class`` for simulate and
session, ``serve --plugin`` (repeatable) at start; a plugin's own tunables through ``--set``; every bad
plugin refused naming the flag (exit 2), nothing run."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from app.cli.main import main
from conftest import free_port, wait_for

TESTS = Path(__file__).resolve().parents[1]


def test_simulate_loads_a_module_path_and_takes_its_tunables(plugins, capsys) -> None:
    code = main(["simulate", "paper-fig7", "--controller", "faulty_plugins:Tuned", "--duration", "0.05",
                 "--set", "gain_um_per_n=0.3", "--set", "lam=0.95", "--json"])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    assert json.loads(out.out)["controller"] == "tuned"
    assert main(["simulate", "paper-fig7", "--controller", "tuned", "--duration", "0.02"]) == 0  # by name now
    assert "controller tuned" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (
            ["--controller", "faulty_plugins:NoRange"],
            "--controller: NoRange: tunable gain_um_per_n declares no range",
        ),
        (
            ["--controller", "faulty_plugins:CtorFails"],
            "--controller: must be a controller that can be made; "
            "ctor-fails raised RuntimeError: no hardware found",
        ),
        (["--controller", "no-such"], "--controller: must be one of robust, paper, fixed, off"),
        (
            ["--controller", "no_such_module:X"],
            "--controller: no_such_module:X: cannot import no_such_module",
        ),
        (
            ["--controller", "faulty_plugins:Tuned", "--set", "gain_um_per_n=3"],
            "--set gain_um_per_n: gain_um_per_n = 3 is not allowed: [0, 1]",
        ),
        (["--controller", "fixed", "--set", "gain_um_per_n=0.3"], "--set gain_um_per_n: unknown tunable"),
    ],
)
def test_simulate_refuses_a_bad_plugin_naming_the_flag(plugins, capsys, argv: list[str], says: str) -> None:
    assert main(["simulate", "paper-fig7", "--duration", "0.02", *argv]) == 2
    out = capsys.readouterr()
    assert out.out == "" and says in out.err and out.err.count("\n") == 1


def test_session_runs_under_the_controllers_given(plugins, capsys) -> None:
    # paper-fig7's expectations are for robust and fixed; under a holder they are judged as written
    code = main(["session", "paper-fig7", "--controller", "faulty_plugins:Tuned", "--controller", "fixed",
                 "--no-record"])  # fmt: skip
    out = capsys.readouterr().out
    assert code in (0, 1)
    lines = out.splitlines()
    assert any("tuned" in line for line in lines) and any("fixed" in line for line in lines)
    assert main(["session", "paper-fig7", "--controller", "faulty_plugins:NoStep", "--no-record"]) == 2
    assert "--controller: NoStep: NoStep does not implement step" in capsys.readouterr().err


def test_serve_loads_plugins_at_start_and_the_api_selects_them(tmp_path: Path) -> None:
    port = free_port()
    # the plugin module alone on the path (tests/ would shadow the package controller by tests/controller)
    lib = tmp_path / "lib"
    lib.mkdir()
    shutil.copy(TESTS / "faulty_plugins.py", lib)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(lib), os.environ.get("PYTHONPATH", "")])}
    env.pop("MILLFORCE_TOKEN", None)
    cmd = [sys.executable, "-m", "app.cli", "serve", "--no-scene", "--port", str(port), "--runs-dir",
           str(tmp_path), "--plugin", "faulty_plugins:Tuned", "--plugin", "faulty_plugins:Raises",
           "--controller", "tuned"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        url = f"http://127.0.0.1:{port}"

        def up() -> bool:
            try:
                return httpx.get(url + "/api/state", timeout=1.0).status_code == 200
            except httpx.HTTPError:
                return False

        assert wait_for(up, timeout=60.0), proc.stderr.read() if proc.poll() is not None else "not up"
        assert httpx.get(url + "/api/state").json()["mode"] == "tuned"
        names = [c["name"] for c in httpx.get(url + "/api/controllers").json()["controllers"]]
        assert {"tuned", "raises"} <= set(names)
        r = httpx.put(url + "/api/controller", json={"mode": "raises"})
        assert r.status_code == 200 and r.json()["mode"] == "raises"
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert "plugins    tuned, raises (from --plugin)" in out and "controller tuned" in out


def test_serve_refuses_a_bad_plugin_before_anything_starts(capsys, monkeypatch) -> None:
    monkeypatch.delenv("MILLFORCE_TOKEN", raising=False)
    assert main(["serve", "--no-scene", "--plugin", "faulty_plugins:NoRange"]) == 2
    assert "--plugin: NoRange: tunable gain_um_per_n declares no range" in capsys.readouterr().err
    assert main(["serve", "--no-scene", "--controller", "faulty_plugins:Nope"]) == 2
    assert "--controller: faulty_plugins:Nope: module faulty_plugins has no Nope" in capsys.readouterr().err
