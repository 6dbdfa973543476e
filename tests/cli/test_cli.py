"""The millforce command: exit codes, one-line errors, outputs, and `serve` started and stopped."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.cli.main import COMMAND_MODULES, build_parser, main
from controller import builtin_names

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)  # fmt: skip


def test_scenarios_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == builtin_names()
    assert all(len(line.split(maxsplit=1)) == 2 for line in out)  # each with a description


def test_simulate_json_prints_one_metrics_object(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-fig7", "--duration", "0.4", "--seed", "3", "--json"]) == 0
    out = capsys.readouterr().out.strip()
    assert len(out.splitlines()) == 1
    m = json.loads(out)
    assert m["scenario"] == "paper-fig7" and m["seed"] == 3 and m["duration_s"] == pytest.approx(0.4)
    assert m["rms_error_n"] > 0 and math_finite(m["mean_force_n"])


def math_finite(v: float) -> bool:
    return isinstance(v, float) and v == v and abs(v) != float("inf")


def test_simulate_set_changes_the_run(capsys: pytest.CaptureFixture[str]) -> None:
    main(["simulate", "paper-fig7", "--duration", "0.3", "--json"])
    base = json.loads(capsys.readouterr().out)
    main(["simulate", "paper-fig7", "--duration", "0.3", "--json", "--set", "reference_n=9", "--set",
          "theta0=[0.1, 0.1, 5, 5]"])  # fmt: skip
    changed = json.loads(capsys.readouterr().out)
    assert changed["mean_force_n"] < base["mean_force_n"] - 0.5  # tracks 9 N instead of 10.5 N


def test_simulate_out_writes_data_metrics_events(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    args = ["simulate", "paper-fig7", "--duration", "0.2", "--controller", "paper", "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "rms_error_n" in text and "wrote" in text
    with (out / "data.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:2] == ["t_s", "x_mm"] and "force_n" in rows[0]
    assert len(rows) == 1 + 1000
    assert float(rows[-1][0]) == pytest.approx(0.2)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "paper"
    with (out / "events.csv").open() as fh:
        ev = list(csv.reader(fh))
    assert ev[0] == ["t_s", "kind", "detail"] and len(ev) > 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "no-such-scenario"], "SCENARIO"),
        (["simulate", "demo", "--set", "wn_rad_s=900"], "--set wn_rad_s"),
        (["simulate", "demo", "--set", "omega=3"], "--set omega"),
        (["simulate", "demo", "--set", "lam"], "--set"),
        (["simulate", "demo", "--set", "lam=high"], "--set lam"),
        (["simulate", "demo", "--set", "xi=nan"], "--set xi"),
        (["simulate", "demo", "--duration", "-1"], "--duration"),
        (["simulate", "demo", "--seed", "x"], "--seed"),
        (["simulate", "demo", "--controller", "turbo"], "--controller"),
        (["serve", "--speed", "20"], "--speed"),
        (["serve", "--port", "70000"], "--port"),
        (["serve", "--scenario", "no-such"], "--scenario"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_flags_give_one_line_and_exit_2(
    args: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as ei:
        code = main(args)
        raise SystemExit(code)
    assert ei.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err and "error" in err


def test_bad_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[tuning]\nwn_rad_s = 9000\n')
    assert main(["simulate", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "wn_rad_s" in err
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    assert main(["simulate", str(broken)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    hot = tmp_path / "hot.toml"
    hot.write_text('name = "hot"\n[machine.guide]\nmodel = "magnetic"\nbias_current_a = 5.0\n')
    assert main(["simulate", str(hot)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bias_current_a = 5.0 is not allowed" in err, err


def test_command_modules_are_pluggable() -> None:
    assert COMMAND_MODULES[0] == "app.cli.serve"
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert {"serve", "simulate", "scenarios"} <= set(sub.choices)  # type: ignore[arg-type]


def test_python_m_app_cli_exit_codes() -> None:
    r = _run("simulate", "nope")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "SCENARIO" in r.stderr
    r = _run("scenarios")
    assert r.returncode == 0 and "paper-fig7" in r.stdout


def test_serve_prints_urls_answers_and_stops_on_ctrl_c() -> None:
    with socket.socket() as s:  # a port that is free now
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--speed", "2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        t_end = time.monotonic() + 30
        assert proc.stdout is not None
        while time.monotonic() < t_end:
            line = proc.stdout.readline()
            lines.append(line)
            if "Ctrl-C" in line or not line:
                break
        text = "".join(lines)
        m = re.search(r"dashboard\s+(http://127\.0\.0\.1:\d+)/", text)
        assert m, text
        url = m.group(1)
        assert url.endswith(f":{port}")
        assert "/docs" in text
        st = None
        for _ in range(100):
            try:
                st = httpx.get(url + "/api/state", timeout=2).json()
                break
            except httpx.TransportError:
                time.sleep(0.05)
        assert st is not None and st["scenario"] == "demo" and st["health"]["speed"] == 2
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
        assert time.monotonic() - t0 < 5
        assert proc.returncode == 0, err
        assert "stopped" in out
        assert "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with socket.socket() as s:  # the port is free again
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))


def test_serve_port_in_use_is_a_clear_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        r = _run("serve", "--port", str(port), timeout=60)
    assert r.returncode == 2
    assert "--port" in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr


def test_serve_wires_the_scene_and_the_runs_api(tmp_path):
    """`millforce serve` as a user starts it: /api/scene names the viser port, which really serves."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import httpx

    from conftest import free_port

    port, vport = free_port(), free_port()
    env = dict(os.environ, MILLFORCE_RUNS=str(tmp_path / "runs"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--viser-port", str(vport)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                scene = httpx.get(f"{base}/api/scene", timeout=2).json()
                break
            except httpx.HTTPError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise
                time.sleep(0.3)
        assert scene["port"] == vport and scene["direct_url"] == f"http://127.0.0.1:{vport}/"
        direct = httpx.get(scene["direct_url"], timeout=5)
        assert direct.status_code == 200 and "<html" in direct.text.lower()
        relayed = httpx.get(base + scene["url"], timeout=5)  # the same page through the main port
        assert relayed.status_code == 200 and relayed.text == direct.text
        assert httpx.get(f"{base}/api/runs", timeout=5).status_code == 200
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C, as an operator stops it
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "3D scene" in out and "stopped" in out


def test_version_flag_prints_the_package_version(capsys) -> None:  # type: ignore[no-untyped-def]
    import tomllib

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    want = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
    assert capsys.readouterr().out.startswith(f"millforce {want}")
