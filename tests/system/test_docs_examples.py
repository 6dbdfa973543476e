"""The code blocks of README.md and docs/*.md run as written, offline: Python blocks run in a fresh
interpreter, ``sh`` blocks line by line (``millforce`` is the command of this checkout, ``python`` this
interpreter), TOML blocks are loaded as the scenario or session files they show, JSON blocks parse (the
error body as the API's ``ErrorBody``). Blocks that talk to a server (``<!-- docs-test: live -->``) run
against a real server the test starts on a free loopback port, and a ``$ command`` there must print what
the block shows (``...`` standing for the rest). A block that cannot run here carries
``<!-- docs-test: KIND -->`` on the line before it, and KIND must be one of :data:`SKIPPED`, which says
why that kind is not run; a block with no mark and no language that runs fails the first test."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from app.api.schemas.responses import ErrorBody
from app.sessions.format import parse_session
from controller import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(
    r"(?:^ *<!-- docs-test: (?P<mark>[\w-]+) -->\n)?^(?P<indent> *)```(?P<lang>\w*)\n"
    r"(?P<body>.*?)^(?P=indent)```",
    re.M | re.S,
)
RUNS = {"python", "sh", "toml", "json"}  # languages this test runs
LIVE = "live"  # run against a server this test starts
SKIPPED = {
    "server": "starts a long-running server (millforce serve, a Dask scheduler): it does not end by itself; "
              "the servers are tested by tests/api and tests/system with servers on free ports",
    "install": "installs into the environment from the package index (network, and it changes the "
               "environment the tests run in)",
    "suite": "the developer's commands: an editable install, the whole suite, the checks (lint, types, "
             "import contracts), benchmarks; CI runs the suite and the checks, and a test running them "
             "would recurse",
    "benchmark": "a benchmark runs for minutes and prints figures (docs/speed.md), which are never asserted",
    "synopsis": "a command's usage with placeholders ([--flag VALUE], RUN), not a command line",
    "output": "what a program prints, a directory layout or an address space: not something to run",
    "illustration": "JSON with comments and ellipses (//, …) that shows a shape, not a parsable document",
    "opcua": "an OPC UA client fragment (top-level async with) against a running OPC UA server: "
             "tests/integrations/test_opcua.py runs such a client",
    "config": "configuration of another program (Prometheus), not read by millforce",
    "packaging": "a package's metadata (pyproject.toml), read by pip when it installs the package: the test "
                 "command installs examples/gspi, and its tests find the entry point it declares",
    "files": "reads the files of a run exported before (run.parquet, run.csv): tests/integrations/"
             "test_export.py exports a run both ways and reads it back as the block does",
}  # fmt: skip
DEFAULT_URL = re.compile(r"(https?://)?(127\.0\.0\.1|localhost):8000")


@dataclass(frozen=True)
class Block:
    path: Path
    line: int
    lang: str
    mark: str | None
    body: str

    @property
    def name(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks() -> list[Block]:
    out = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for m in BLOCK.finditer(text):
            line = text[: m.start("lang")].count("\n") + 1
            out.append(Block(path, line, m.group("lang"), m.group("mark"), m.group("body")))
    return out


ALL = blocks()
OFFLINE = [b for b in ALL if b.mark is None and b.lang in RUNS]
ONLINE = [b for b in ALL if b.mark == LIVE]


def test_every_block_is_run_or_marked_with_a_known_reason() -> None:
    assert len(ALL) > 30 and OFFLINE and ONLINE
    unknown = [(b.name, b.mark) for b in ALL if b.mark not in (None, LIVE, *SKIPPED)]
    assert unknown == [], f"marks without a reason in SKIPPED: {unknown}"
    unrun = [b.name for b in ALL if b.mark is None and b.lang not in RUNS]
    assert unrun == [], f"blocks neither run nor marked: {unrun}"
    assert all(b.lang in RUNS for b in ONLINE), [b.name for b in ONLINE if b.lang not in RUNS]


def env_for(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["MILLFORCE_RUNS"] = str(tmp / "runs")
    env["MPLBACKEND"] = "Agg"
    return env


def command(line: str) -> list[str]:
    """A documented command line as argv: ``millforce`` the command of this checkout, ``python`` this
    interpreter; the trailing comment dropped."""
    argv = shlex.split(line, comments=True)
    if argv[0] == "millforce":
        return [sys.executable, "-m", "app.cli", *argv[1:]]
    if argv[0] == "python":
        return [sys.executable, *argv[1:]]
    return argv


def run_block(block: Block, tmp: Path, url: str | None = None) -> None:
    body = block.body if url is None else DEFAULT_URL.sub(lambda m: (m.group(1) or "") + url.split("//")[1],
                                                          block.body)  # fmt: skip
    env = env_for(tmp)
    if block.lang == "python":
        done = subprocess.run([sys.executable, "-c", body], cwd=tmp, env=env, capture_output=True, text=True,
                              timeout=600)  # fmt: skip
        assert done.returncode == 0, f"{block.name}:\n{done.stderr[-3000:]}"
    elif block.lang == "sh":
        run_commands(block, body, tmp, env)
    elif block.lang == "toml":
        load_toml(block)
    elif block.lang == "json":
        obj = json.loads(body)
        if isinstance(obj, dict) and "detail" in obj:
            ErrorBody.model_validate(obj)
    else:  # pragma: no cover - excluded by the first test
        raise AssertionError(f"{block.name}: no way to run a {block.lang!r} block")


def run_commands(block: Block, body: str, tmp: Path, env: dict[str, str]) -> None:
    """Each line a command; a ``$ command`` is followed by the lines it must print."""
    lines = body.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line or line.startswith("#"):
            continue
        expected: list[str] = []
        if line.startswith("$ "):
            line = line[2:]
            while i < len(lines) and not lines[i].startswith("$ "):
                expected.append(lines[i])
                i += 1
        done = subprocess.run(command(line), cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{block.name}: {line}\n{done.stderr[-3000:]}"
        if expected:
            pattern = ".*".join(re.escape(part) for part in "\n".join(expected).split("..."))
            assert re.match(pattern, done.stdout, re.S), f"{block.name}: {line} printed {done.stdout[:500]!r}"


def load_toml(block: Block) -> Any:
    """A scenario file (docs/scenarios.md) or a session file (docs/sessions.md), loaded as the product
    loads them."""
    table = tomllib.loads(block.body)
    if block.path.name == "sessions.md":
        return parse_session(table, base_dir=ROOT)
    return scenario_from_dict(table)


@pytest.mark.parametrize("block", OFFLINE, ids=[b.name for b in OFFLINE])
def test_the_block_runs_offline(block: Block, tmp_path: Path) -> None:
    run_block(block, tmp_path)


def test_the_blocks_that_talk_to_a_server_run_against_one(make_live_server: Any, tmp_path: Path) -> None:
    assert shutil.which("curl"), "the README's curl example needs curl (Debian's curl package)"
    srv = make_live_server("demo", speed=1.0, running=True, runs_root=tmp_path / "runs")
    for block in ONLINE:
        run_block(block, tmp_path, srv.url)
