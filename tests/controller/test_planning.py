"""Offline force planning (controller/process/planning.py): the planned feeds hold the predicted force at
the reference where the feed limits let them, the prediction is the machine's own per-revolution mean
(checked against a headless run with force control off), and the planned program survives export and
import with its feeds and block numbers."""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import controller
from controller import load_scenario, simulate
from controller.plant.scan_file import read_scan
from controller.process.gcode import GcodeProgram, parse_gcode
from controller.process.gcode_export import export_planned, program_gcode
from controller.process.planning import ForceAlong, Plan, PlanError, PlanLimits, plan_feeds, planned_changes
from controller.run.scenario import Scenario, pass_time_s, with_program, with_scan

SCANS = Path(controller.__file__).parent / "scenarios" / "scans"  # installed with the package
SCAN = SCANS / "recontour-buildup.csv"


@pytest.fixture(scope="module")
def scanned() -> Scenario:
    """recontour on its scanned stock, without the repeat pass (the plan is of the first pass)."""
    return dataclasses.replace(with_scan(load_scenario("recontour"), read_scan(SCAN)), schedule=())


@pytest.fixture(scope="module")
def program(scanned: Scenario) -> GcodeProgram:
    """recontour's blocks as a G-code program (the repository holds no G-code of it)."""
    op = scanned.operating
    return parse_gcode(program_gcode(scanned.program(), op.feed_mm_s, op.spindle_rpm, "recontour"))


def plan_of(sc: Scenario, prog: GcodeProgram, **limits: float) -> Plan:
    return plan_feeds(prog.cuts, workpiece=sc.workpiece, cutting=sc.machine.cutting,
                      ae0_mm=sc.operating.ae0_mm, reference_n=sc.tuning.reference_n,
                      limits=PlanLimits(**limits))  # fmt: skip


def test_the_planned_force_is_the_reference_wherever_the_feed_can_reach_it(scanned, program) -> None:
    plan = plan_of(scanned, program)
    ref = scanned.tuning.reference_n
    reached = [b for b in plan.blocks if b.limit is None]
    assert {10, 30, 60} <= {b.parent for b in reached}
    # the weld's top and flanks (+70 µm, 10 % harder) need less than the least feed
    assert all(b.limit == "feed_min" for b in plan.blocks if 86.8 <= b.x_from_mm < 89.1)
    for b in reached:  # the whole block, not only its mean, within ±5 %
        assert abs(b.force_after_n / ref - 1.0) < 0.005, b
        assert ref * 0.95 < b.force_min_n <= b.force_max_n < ref * 1.05, b
    # block 30's unknown bump (the scan's, not the drawing's) needs a lower feed than the others
    assert plan.pieces_of(30)[0].planned_feed_mm_min < min(
        plan.pieces_of(10)[0].planned_feed_mm_min, plan.pieces_of(60)[0].planned_feed_mm_min
    )
    model = ForceAlong(scanned.workpiece, scanned.machine.cutting, scanned.operating.ae0_mm)
    for b in plan.blocks:
        if b.limit == "acceleration":  # lowered next to a slower block: below the reference, never above
            assert b.force_after_n <= ref * 1.005 and b.force_after_n > ref * 0.95, b
        elif b.limit == "feed_min":  # the least feed, and still above: closer than before, never further
            assert b.planned_feed_mm_min == 0.5 * b.programmed_feed_mm_min
            assert ref < b.force_after_n < b.force_before_n, b
    # the weld (+70 µm, 10 % harder): its edge forces alone, at no feed at all, are above the reference
    weld = next(b for b in plan.pieces_of(40) if b.x_from_mm <= 87.5 < b.x_to_mm)
    assert model.force_n(weld.x_from_mm, weld.x_to_mm, 0.0, 1e-3, 6000.0).mean() > ref * 1.1
    assert plan.cycle_time_after_s > plan.cycle_time_before_s == pytest.approx(1.2)


def test_a_wider_feed_range_reaches_the_small_build_up(scanned, program) -> None:
    plan = plan_of(scanned, program, feed_min_mm_min=60.0, feed_max_mm_min=900.0)
    ref = scanned.tuning.reference_n
    top = next(b for b in plan.pieces_of(20) if b.x_from_mm <= 83.1 < b.x_to_mm)
    assert top.limit is None and abs(top.force_after_n / ref - 1.0) < 0.005
    assert top.planned_feed_mm_min < 150.0
    for b in plan.blocks:
        if b.limit is None:
            assert abs(b.force_after_n / ref - 1.0) < 0.005, b
            # along the block too, but for a piece of the least length on a steep flank of the weld (at
            # 60 … 900 mm/min the force rises by 12 % over its 0.25 mm): that is what the length allows
            if b.length_mm >= 2 * PlanLimits().min_piece_mm:
                assert ref * 0.95 < b.force_min_n <= b.force_max_n < ref * 1.05, b


def test_splits_steps_and_rounding(scanned, program) -> None:
    limits = PlanLimits()
    plan = plan_of(scanned, program)
    model = ForceAlong(scanned.workpiece, scanned.machine.cutting, scanned.operating.ae0_mm)
    assert [c.number for c in program.cuts] == [10, 20, 30, 40, 50, 60]
    for cut in program.cuts:
        pieces = plan.pieces_of(cut.number)
        assert pieces[0].number == cut.number and pieces[0].x_from_mm == cut.x_from_mm
        assert pieces[-1].x_to_mm == cut.x_to_mm
        assert all(a.x_to_mm == b.x_from_mm for a, b in itertools.pairwise(pieces))
        whole = model.force_n(cut.x_from_mm, cut.x_to_mm, 0.0, 600.0, 6000.0)
        varies = whole.max() - whole.min() > 2 * limits.split_tolerance * 0.5 * (whole.max() + whole.min())
        assert (len(pieces) > 1) == varies, cut.number
        for p in pieces:
            assert p.length_mm >= limits.min_piece_mm - 1e-9
            assert p.x_to_mm * 1000 == pytest.approx(round(p.x_to_mm * 1000), abs=1e-6)  # on the µm grid
            assert p.planned_feed_mm_min == round(p.planned_feed_mm_min)  # whole mm/min
            assert p.planned_um == cut.planned_um  # the radial position as programmed
    assert [b.number for b in plan.pieces_of(40)] == [40, 41, 42, 43, 44]  # the next free numbers
    feeds = [b.planned_feed_mm_min for b in plan.blocks]
    assert max(abs(a - b) for a, b in itertools.pairwise(feeds)) <= limits.max_step_mm_min + 1e-9


def test_a_split_never_takes_a_number_in_use() -> None:
    sc = load_scenario("recontour")
    text = program_gcode(sc.program(), 10.0, 6000.0).replace("N50 ", "N41 ").replace("N40 ", "N40 ")
    prog = parse_gcode(text)
    plan = plan_feeds(prog.cuts, workpiece=sc.workpiece, cutting=sc.machine.cutting, ae0_mm=0.2,
                      reference_n=7.76, numbers_in_use=[42])  # fmt: skip
    numbers = [b.number for b in plan.blocks]
    assert len(numbers) == len(set(numbers)) and 42 not in numbers
    assert numbers[numbers.index(40) + 1] == 43


def test_the_prediction_is_the_simulated_revolution_mean_with_control_off(scanned, program) -> None:
    """The planner's model against the machine's: the planned program run headless, force control off
    (the tool stays on the plan), each block's steady part (after its first revolution) — the mean of the
    simulated revolution mean equals the predicted force within the dynamometer noise averaged over the
    part (4 σ; σ of a revolution mean 0.5 N/√50, about one independent value per revolution)."""
    plan = plan_of(scanned, program)
    planned = parse_gcode(export_planned(program, planned_changes(plan)))
    run = simulate(with_program(scanned, planned, feeds=True), controller="off",
                   duration_s=pass_time_s(planned), seed=3)  # fmt: skip
    assert np.abs(run.radial_um).max() == 0.0
    model = ForceAlong(scanned.workpiece, scanned.machine.cutting, scanned.operating.ae0_mm)
    noise = scanned.machine.dynamometer.noise_n
    samples_per_rev = 60.0 / 6000.0 / scanned.machine.ts_s
    for b in plan.blocks:
        start = b.x_from_mm + b.planned_feed_mm_min / b.spindle_rpm + 0.02  # one revolution in, and a sample
        part = (run.x_mm >= start) & (run.x_mm < b.x_to_mm)
        n = int(part.sum())
        assert n > samples_per_rev, b
        predicted = model.force_n(start, b.x_to_mm, b.planned_um, b.planned_feed_mm_min, b.spindle_rpm).mean()
        sigma = noise / math.sqrt(samples_per_rev) / math.sqrt(n / samples_per_rev)
        assert abs(run.force_n[part].mean() - predicted) < 4 * sigma + 0.002 * predicted, b
        assert np.allclose(run.fz_mm[part] * 2 * 6000.0, b.planned_feed_mm_min, rtol=1e-6)  # the block's F


@pytest.mark.parametrize("style", ["absolute", "incremental", "inch"])
def test_import_plan_export_import_gives_the_planned_blocks_back(style: str) -> None:
    sc = load_scenario("recontour")
    if style == "absolute":
        text = program_gcode(sc.program(), 10.0, 6000.0)
    elif style == "incremental":
        text = (
            "G21 G90 G17\nS6000 M3\nG0 X80 Y0 Z5\nG0 Z-2\nG91\nN10 G1 X2 F600 ; in\nN20 X2\nX2\n"
            "N40 X2\nN50 X2\nN60 X2\nG90 G0 Z5\nM30\n"
        )
    else:
        text = (
            "G20 G90 G17\nS6000 M3\nG0 X3.1496 Y0\nN10 G1 X3.2283 F23.6\nN20 X3.3071\nN30 X3.3858\n"
            "N40 X3.4646\nN50 X3.5433\nN60 X3.622\nM30\n"
        )
    prog = parse_gcode(text)
    res = 2.54 if prog.inch else 1.0
    grid_mm = 10.0**-prog.decimals * (25.4 if prog.inch else 1.0)
    plan = plan_feeds(prog.cuts, workpiece=sc.workpiece, cutting=sc.machine.cutting, ae0_mm=0.2,
                      reference_n=7.76,
                      limits=PlanLimits(feed_resolution_mm_min=res, x_resolution_mm=grid_mm))  # fmt: skip
    assert len(plan.blocks) > len(prog.cuts)  # the build-up splits blocks
    out = export_planned(prog, planned_changes(plan))
    again = parse_gcode(out)
    assert [c.number for c in again.cuts] == [b.number for b in plan.blocks]
    for c, b in zip(again.cuts, plan.blocks, strict=True):
        assert c.x_from_mm == pytest.approx(b.x_from_mm, abs=1e-9)
        assert c.x_to_mm == pytest.approx(b.x_to_mm, abs=1e-9)
        assert c.feed_mm_s * 60.0 == pytest.approx(b.planned_feed_mm_min, abs=1e-6)
        assert c.planned_um == b.planned_um and c.spindle_rpm == 6000.0
    changed = [ln for ln in out.splitlines() if "(planned: " in ln]
    assert changed and all(("F was" in ln or "piece" in ln or "restated" in ln) for ln in changed)
    assert any(f"piece 2 of {b.pieces} of N{b.parent}" in out for b in plan.blocks if b.piece == 2)
    # lines without a cut are as they were
    assert [ln for ln in out.splitlines() if "G1" not in ln and not ln.startswith("N")] == [
        ln for ln in text.splitlines() if "G1" not in ln and not ln.startswith(("N", "X"))
    ]


@pytest.mark.parametrize(("limits", "field"), [
    ({"feed_min_mm_min": 700.0, "feed_max_mm_min": 500.0}, "feed_min_mm_min"),
    ({"feed_min_mm_min": 500.0, "feed_max_mm_min": 500.0}, "feed_min_mm_min"),
    ({"feed_max_mm_min": -1.0}, "feed_max_mm_min"),
    ({"feed_min_mm_min": math.nan}, "feed_min_mm_min"),
    ({"max_step_mm_min": 0.0}, "max_step_mm_min"),
    ({"split_tolerance": 0.9}, "split_tolerance"),
])  # fmt: skip
def test_bad_limits_name_their_field(limits: dict[str, float], field: str) -> None:
    with pytest.raises(PlanError) as info:
        PlanLimits(**limits)
    assert info.value.field == field and str(info.value).startswith(field)


def test_a_feed_minimum_above_a_blocks_maximum_is_refused(program, scanned) -> None:
    with pytest.raises(PlanError, match=r"feed_min_mm_min: block 10 \(F 600 mm/min\): the feed range"):
        plan_of(scanned, program, feed_min_mm_min=950.0)
    with pytest.raises(PlanError, match="reference_n"):
        plan_feeds(program.cuts, workpiece=scanned.workpiece, cutting=scanned.machine.cutting, ae0_mm=0.2,
                   reference_n=-1.0)  # fmt: skip


def test_a_block_in_air_keeps_its_feed() -> None:
    sc = load_scenario("recontour")
    prog = parse_gcode("G21 G90\nS6000 M3\nG0 X80 Y-0.5\nN10 G1 X82 F600\nN20 X84 Y0\nM30\n")
    plan = plan_feeds(
        prog.cuts, workpiece=sc.workpiece, cutting=sc.machine.cutting, ae0_mm=0.2, reference_n=7.76
    )
    assert plan.blocks[0].limit == "no_cut" and plan.blocks[0].planned_feed_mm_min == 600.0
    assert plan.blocks[0].force_after_n == 0.0
