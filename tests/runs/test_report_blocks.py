"""Reports list the program's blocks: the NC block table a run ends with (``nc.json``, headless and live)
read back into ``blocks.csv``, ``blocks.md`` and the HTML, against the simulator's own table."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from app.cli.main import main
from app.runs.store import RunStore
from app.runs.writer import record_result
from controller import load_scenario, simulate
from controller.run.nc_blocks import nc_blocks


@pytest.fixture(scope="module")
def recontour(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, dict]:
    """recontour with its scheduled repeat: blocks out of tolerance on the pass, repeated into it."""
    root = tmp_path_factory.mktemp("runs")
    r = simulate("recontour", seed=0)
    assert r.nc is not None
    return root, record_result(r, root), r.nc


def test_the_run_keeps_its_block_table(recontour: tuple[Path, str, dict]) -> None:
    root, rid, nc = recontour
    run = RunStore(root).read(rid)
    assert run.nc == nc  # bit for bit through nc.json
    assert [b["status"] for b in nc["blocks"]] == [
        "repeated" if b["repeats"] else "in_tolerance" for b in nc["blocks"]]  # fmt: skip
    assert {b["number"] for b in nc["blocks"] if b["repeats"]} == {
        b["number"] for b in nc["history"][0] if not b["within_tolerance"]}  # fmt: skip


def test_the_report_lists_the_blocks(recontour: tuple[Path, str, dict], tmp_path: Path) -> None:
    root, rid, nc = recontour
    out = tmp_path / "rep"
    assert main(["report", rid, "--out", str(out), "--runs-dir", str(root)]) == 0
    with open(out / "blocks.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["number"]) for r in rows] == [b["number"] for b in nc["blocks"]]
    first = {b["number"]: b for b in nc["history"][0]}
    for r, b in zip(rows, nc["blocks"], strict=True):
        assert r["run"] == rid and r["status"] == b["status"] and int(r["repeats"]) == b["repeats"]
        assert float(r["x_from_mm"]) == b["x_from_mm"] and float(r["feed_mm_min"]) == 600.0
        assert float(r["max_stock_um"]) == b["max_stock_um"]
        # a repeated block shows why it was repeated: the pass's verdict
        assert r["first_pass"] == (first[b["number"]]["reason"] if b["repeats"] else "")
    repeated = [b["number"] for b in nc["blocks"] if b["status"] == "repeated"]
    md = (out / "blocks.md").read_text()
    summary = "6 blocks, tolerance ±20 µm, 6 in tolerance, 0 out of tolerance, repeated into tolerance: N" + (
        ", N".join(map(str, repeated))
    )
    assert summary in md and md.count("\n| ") == 1 + 6  # the header and six blocks
    assert "repeated, in tolerance" in md and "stock left" in md
    html = (out / "metrics.html").read_text()
    assert "<h2>NC blocks</h2>" in html and html.count("<tr class='st-") == 6


def test_a_run_without_a_table_says_so(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    rid = record_result(dataclasses.replace(simulate("paper-fig7", duration_s=0.05), nc=None), root)
    assert main(["report", rid, "--out", str(tmp_path / "rep"), "--runs-dir", str(root)]) == 0
    assert "no NC block table recorded" in (tmp_path / "rep" / "blocks.md").read_text()


def test_a_live_recording_keeps_the_table_at_its_end(tmp_path: Path) -> None:
    from app.live.loop import LiveLoop
    from app.runs.live_recorder import LiveRecorder

    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    with LiveLoop(sc, running=False) as loop:
        rec = LiveRecorder(loop, tmp_path)
        loop.run("step", 3250)  # 0.65 s: x 86.5 mm, block 40 being cut
        rid = rec.stop()
        taken: list[dict] = []
        loop.call(lambda sim: taken.append(nc_blocks(sim)))
    nc = RunStore(tmp_path).read(rid).nc
    assert nc == taken[0]
    assert [b["status"] for b in nc["blocks"]][3:] == ["cutting", "pending", "pending"]
