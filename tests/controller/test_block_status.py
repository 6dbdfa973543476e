"""Each NC block's status (controller.process.deviation.STATUSES) along a pass and a repeat, judged against
where the tool is (the machine's x against the block's range), the record's own verdict and the repeat
pass's queue; the block table's planned feed and G-code line against the program."""

from __future__ import annotations

import dataclasses
import typing

from controller import Simulator, load_scenario
from controller.process.deviation import STATUSES
from controller.process.gcode import parse_gcode
from controller.process.gcode_export import program_gcode
from controller.run.nc_blocks import nc_blocks
from controller.run.scenario import with_program


def expected(sim: Simulator, r: dict[str, typing.Any], repeated: set[int]) -> str:
    """The status the definition gives, from the machine, the record and what was repeated."""
    x = sim.machine.x_mm
    if not r["cut"]:
        return "pending"
    if not r["within_tolerance"]:
        return "out_of_tolerance"
    if r["x_from_mm"] <= x < r["x_to_mm"]:
        return "cutting"
    return "repeated" if r["number"] in repeated else "in_tolerance"


def test_statuses_follow_the_tool_the_records_and_the_repeat() -> None:
    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    sim = Simulator(sc, seed=0)
    seen: dict[int, set[str]] = {n: set() for n in sim.monitor.numbers}
    repeated: set[int] = set()
    queued_seen = False
    for k in range(6250 + 6000):
        if k == 6250:  # the pass is through block 60: repeat the blocks out of tolerance, and block 10
            bad = sim.out_of_tolerance()
            assert {40, 50} <= set(bad)
            sim.repeat([10, *bad])
        sim.step()
        if k % 25:
            continue
        if sim.repeating:
            # a block the repeat pass has started on counts one repeat; the rest keep the pass's record
            done = set(sim.monitor.numbers) - set(sim.repeat_blocks)
            now = sim.repeat_blocks[:1]
            repeated |= {n for n in [10, *bad] if n in done or n in now}
        table = nc_blocks(sim)["blocks"]
        x = sim.machine.x_mm
        if any(0.0 < x - e < 0.005 for r in table for e in (r["x_from_mm"], r["x_to_mm"])):
            continue  # the sample's x has advanced past the cut it recorded: just past an edge, either block
        for r in table:
            want = expected(sim, r, repeated)
            # the block the repeat pass approaches (tool clear of it, record anew) has not been cut yet
            assert r["status"] == want, (k, r, x)
            assert r["repeats"] == (1 if r["number"] in repeated else 0), (k, r)
            seen[r["number"]].add(r["status"])
            if sim.repeating and r["number"] in sim.repeat_blocks[1:] and r["number"] in bad:
                assert r["status"] == "out_of_tolerance"  # queued: the pass's verdict until it is re-cut
                queued_seen = True
    assert queued_seen
    assert not sim.repeating and sim.out_of_tolerance() == []
    for n in [10, *bad]:  # the repeat approaches each with its record anew: pending again
        assert seen[n] >= {"pending", "cutting", "repeated"}, (n, seen[n])
    for n in bad:
        assert "out_of_tolerance" in seen[n]
    assert seen[30] == {"pending", "cutting", "in_tolerance"}
    assert set().union(*seen.values()) == set(STATUSES)


def test_an_overcut_block_stays_out_of_tolerance_after_its_repeat() -> None:
    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    sc = dataclasses.replace(sc.with_tuning(reference_n=10.0),
                             coordination=sc.coordination.replace(allowance_um=60.0))  # fmt: skip
    sim = Simulator(sc, seed=0)
    for _ in range(6250):
        sim.step()
    table = {r["number"]: r for r in nc_blocks(sim)["blocks"]}
    over = [n for n, r in table.items() if r["status"] == "out_of_tolerance" and "overcut" in r["reason"]]
    assert over
    sim.repeat(over[:1])
    while sim.repeating:
        sim.step()
    r = next(r for r in nc_blocks(sim)["blocks"] if r["number"] == over[0])
    assert r["repeats"] == 1 and r["status"] == "out_of_tolerance" and "overcut" in r["reason"]


def test_the_table_carries_the_programs_feed_and_line() -> None:
    sc = dataclasses.replace(load_scenario("recontour"), schedule=())
    op = sc.operating
    text = program_gcode(sc.program(), op.feed_mm_s, op.spindle_rpm, "recontour").replace("F600", "F450")
    prog = parse_gcode(text)
    table = nc_blocks(Simulator(with_program(sc, prog), seed=0))["blocks"]
    assert [r["number"] for r in table] == [c.number for c in prog.cuts]
    assert [r["line"] for r in table] == [c.line for c in prog.cuts]
    for r, c in zip(table, prog.cuts, strict=True):
        assert text.splitlines()[r["line"] - 1].startswith(f"N{c.number} ")
        assert r["feed_mm_min"] == 450.0 and r["status"] == "pending"
    own = nc_blocks(Simulator(sc, seed=0))["blocks"]
    assert all(r["line"] is None and r["feed_mm_min"] == op.feed_mm_s * 60.0 for r in own)


def test_the_api_schema_names_every_status() -> None:
    from app.api.schemas.views import NcBlockOut

    assert typing.get_args(NcBlockOut.model_fields["status"].annotation) == STATUSES
