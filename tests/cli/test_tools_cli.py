"""``millforce tools``, and ``millforce record`` keeping the run's tool record."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli.main import main


def test_record_keeps_the_tool_and_tools_lists_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = str(tmp_path)
    assert main(["record", "worn-tool", "--controller", "off", "--duration", "0.6", "--runs-dir", runs]) == 0
    out = capsys.readouterr().out
    assert "tool D10 z2 end mill: 6.0 mm cut, force growth +" in out
    assert main(["record", "worn-tool", "--controller", "off", "--duration", "0.4", "--runs-dir", runs]) == 0
    assert "tool D10 z2 end mill: 10.0 mm cut" in capsys.readouterr().out  # continued from its record
    assert main(["tools", "--runs-dir", runs]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["tool", "material", "cut_mm", "learned_n", "growth_pct", "max_pct", "level",
                                "runs", "updated"]  # fmt: skip
    assert lines[1].startswith("D10 z2 end mill  Al7075-T6  10.00") and " 2 " in lines[1]
    assert lines[-1] == f"1 tool in {tmp_path / 'tools.json'}"
    assert main(["tools", "--runs-dir", runs, "--json"]) == 0
    (tool,) = json.loads(capsys.readouterr().out)
    assert tool["cut_length_mm"] == pytest.approx(10.0) and tool["runs"] == 2
    assert tool["reference"]["ae_mm"] == pytest.approx(0.2) and tool["level"] in ("ok", "warning")


def test_forget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = str(tmp_path)
    assert main(["tools", "--runs-dir", runs]) == 0
    assert capsys.readouterr().out.startswith("no tool records in ")
    assert main(["record", "worn-tool", "--controller", "off", "--duration", "0.3", "--runs-dir", runs]) == 0
    assert main(["tools", "--runs-dir", runs, "--forget", "T9"]) == 3
    assert "--forget: no record of tool 'T9'" in capsys.readouterr().err
    assert main(["tools", "--runs-dir", runs, "--forget", ""]) == 2
    assert "--forget: tool = '' is not allowed" in capsys.readouterr().err
    assert main(["tools", "--runs-dir", runs, "--forget", "D10 z2 end mill"]) == 0
    assert "forgotten" in capsys.readouterr().out
    assert main(["tools", "--runs-dir", runs, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == []


def test_a_bad_monitor_table_names_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A warning above the alarm: exit 2 naming the key, no run recorded, no tool record written."""
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[wear_monitor]\nwarning_pct = 40.0\nalarm_pct = 20.0\n')
    runs = tmp_path / "runs"
    assert main(["record", str(bad), "--runs-dir", str(runs)]) == 2
    err = capsys.readouterr().err
    assert "[wear_monitor] warning_pct = 40 is not allowed: below alarm_pct = 20" in err
    assert not (runs / "tools.json").exists() and main(["runs", "--runs-dir", str(runs)]) == 0
    assert capsys.readouterr().out.startswith("no runs in ")
