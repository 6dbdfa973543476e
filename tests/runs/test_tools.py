"""The tool records beside the recorded runs (app.runs.tools): the store, and the live loop's hand-over of
its tool from one run to the next (the loop thread at a reset or a scenario switch, the keeper while it
cuts and when the server stops)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from app.live.loop import LiveLoop
from app.runs.tools import STORE_NAME, ToolKeeper, ToolStore
from controller import load_scenario
from controller.process.tool_record import ToolRecord, ToolRecordError, WearReference

TOOL = "D10 z2 end mill"  # worn-tool's
MM_PER_SAMPLE = 10.0 * 0.0002  # worn-tool's feed 10 mm/s at 200 µs


def record(cut_mm: float, tool: str = TOOL) -> ToolRecord:
    ref = WearReference(0.2, 2.0, 0.05, 1.0, 3.5, 8.5, 9.3)
    return ToolRecord(tool, "Al7075-T6", cut_mm, ref, 4.0, 5.0, "ok")


def test_the_store_keeps_one_record_per_tool_and_counts_its_runs(tmp_path: Path) -> None:
    store = ToolStore(tmp_path)
    assert store.entries() == [] and store.load(TOOL) is None
    assert store.save(record(3.0), run="r1")
    assert store.save(record(5.0), run="r1")  # the same run, further on
    assert store.save(record(1.0, "T2"), run="r1")
    assert store.save(record(8.0), run="r2")
    assert store.load(TOOL) == record(8.0)
    entries = {e["tool"]: e for e in store.entries()}
    assert list(entries) == ["D10 z2 end mill", "T2"]  # by tool id
    assert (entries[TOOL]["runs"], entries[TOOL]["last_run"], entries["T2"]["runs"]) == (2, "r2", 1)
    assert entries[TOOL]["updated_at"].endswith("+00:00")
    assert json.loads((tmp_path / STORE_NAME).read_text())[TOOL]["cut_length_mm"] == 8.0
    assert store.forget("T2") and not store.forget("T2")
    assert [e["tool"] for e in store.entries()] == [TOOL]
    with pytest.raises(ToolRecordError, match="tool = '' is not allowed"):
        store.forget("")


def test_an_older_record_of_the_same_run_is_not_stored(tmp_path: Path) -> None:
    store = ToolStore(tmp_path)
    store.save(record(6.0), run="live-1")
    assert not store.save(record(5.5), run="live-1")  # a snapshot from before the run ended
    assert store.load(TOOL).cut_length_mm == 6.0
    assert store.save(record(0.5), run="live-2")  # another run may start afresh (a forgotten tool)


def test_a_damaged_store(tmp_path: Path) -> None:
    (tmp_path / STORE_NAME).write_text("{not json")
    store = ToolStore(tmp_path)
    with pytest.raises(ValueError):
        store.entries()
    assert store.load(TOOL) is None  # a run learns its tool anew rather than fail
    assert store.save(record(1.0), run="r")  # the damaged file is replaced
    (tmp_path / STORE_NAME).write_text(json.dumps({TOOL: {"tool": TOOL, "material": "x", "cut_length_mm": -1},
                                                   "T2": record(2.0, "T2").as_dict()}))  # fmt: skip
    assert [e["tool"] for e in ToolStore(tmp_path).entries()] == ["T2"]  # the bad entry left out


def test_the_live_loop_hands_its_tool_over_between_runs(make_loop: Callable[..., LiveLoop],
                                                         tmp_path: Path) -> None:  # fmt: skip
    store = ToolStore(tmp_path)
    loop = make_loop("worn-tool")
    keeper = ToolKeeper(loop, store)
    loop.tool_store = keeper
    loop.run("step", 2000)
    st = loop.run("reset")  # the run ends: the loop thread hands its record over, to the last sample
    assert store.load(TOOL) is None  # in memory until the keeper's thread writes it
    assert keeper.load(TOOL).cut_length_mm == pytest.approx(2000 * MM_PER_SAMPLE, abs=1e-9)
    keeper.flush()
    assert store.load(TOOL).cut_length_mm == pytest.approx(2000 * MM_PER_SAMPLE, abs=1e-9)
    assert keeper.load(TOOL) == store.load(TOOL)
    w = st["wear"]
    assert w["from_record"] and w["level"] == "ok" and w["learned_revolutions"] is None
    assert (w["cut_length_mm"], w["run_cut_length_mm"]) == (pytest.approx(4.0), 0.0)
    assert w["reference"] == store.load(TOOL).reference.__dict__
    loop.run("step", 1000)
    assert keeper.keep() and not keeper.keep()  # saved once while it cuts; nothing new: not again
    assert store.load(TOOL).cut_length_mm == pytest.approx(6.0)
    loop.run("step", 500)
    st = loop.set_scenario(load_scenario("worn-tool"))  # a switch ends the run too
    assert st["wear"]["cut_length_mm"] == pytest.approx(7.0) and st["wear"]["from_record"]
    keeper.flush()
    entry = store.entries()[0]
    assert entry["runs"] == 2 and entry["last_run"] == keeper.run_label(2)


def test_the_keeper_gives_the_run_under_way_its_tools_record(make_loop: Callable[..., LiveLoop],
                                                             tmp_path: Path) -> None:  # fmt: skip
    store = ToolStore(tmp_path)
    store.save(record(10.0), run="earlier")
    loop = make_loop("worn-tool")
    loop.run("step", 300)  # the run the server started with, before the keeper
    keeper = ToolKeeper(loop, store, period_s=0.02)
    keeper.start()
    w = loop.state()["wear"]
    assert w["from_record"] and w["cut_length_mm"] == pytest.approx(10.0 + 300 * MM_PER_SAMPLE)
    assert w["reference"]["force_n"] == 9.3  # the record's reference, not a learned one
    loop.run("step", 500)
    keeper.stop()  # and once more when it stops
    assert store.load(TOOL).cut_length_mm == pytest.approx(10.0 + 800 * MM_PER_SAMPLE)
