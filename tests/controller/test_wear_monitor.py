"""The tool wear monitor: its per-revolution edge estimate against the wear law, its growth against the
closed-form average force (controller.plant.average_force, written apart from the machine's per-sample
model and from the monitor's inversion), cutting conditions changed without being read as wear, the
warning and the alarm at their percentages over the worn-tool cut and not before, the alarm machinery,
the tool's record and the keys' errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import load_scenario, scenario_from_dict, simulate
from controller.params import (
    CuttingParams,
    DynamometerParams,
    MachineParams,
    OperatingPoint,
    WearParams,
)
from controller.plant.average_force import average_forces
from controller.plant.machine import Machine
from controller.plant.workpiece import MaterialZone, Profile, Workpiece
from controller.process.tool_record import ToolRecord, ToolRecordError, WearReference
from controller.process.wear_monitor import LEARNED, WearMonitor
from controller.process.wear_monitor_params import WearMonitorParams
from controller.run.scenario import ScenarioError, ScheduleEvent
from controller.run.simulator import Simulator

AP_MM = 2.0


def coefficients(cut: CuttingParams, dkte: float = 0.0, dkre: float = 0.0) -> list[float]:
    return [cut.ktc_n_mm2, cut.krc_n_mm2, cut.kte_n_mm + dkte, cut.kre_n_mm + dkre]


def closed_force(
    cut: CuttingParams, ae: float, ap: float, fz: float, k: float, dkte: float, dkre: float
) -> float:
    """|F̄| (N) by controller.plant.average_force for the coefficients × k with the edge ones raised."""
    ff, ffn = average_forces([k * c for c in coefficients(cut, dkte, dkre)], ae, ap, fz, teeth=cut.teeth,
                             diameter_mm=cut.diameter_mm, up_milling=cut.up_milling)  # fmt: skip
    return float(math.hypot(ff[0], ffn[0]))


def quiet_machine(wear: WearParams, *, rpm: float = 6000.0, up: bool = True, teeth: int = 2,
                  feed: float = 10.0, ae0: float = 0.2, wp: Workpiece | None = None) -> Machine:  # fmt: skip
    params = MachineParams(cutting=CuttingParams(up_milling=up, teeth=teeth), wear=wear,
                           dynamometer=DynamometerParams(noise_n=0.0))  # fmt: skip
    return Machine(params, wp or Workpiece(ap_mm=Profile.constant(AP_MM)),
                   OperatingPoint(spindle_rpm=rpm, feed_mm_s=feed, ae0_mm=ae0, x_start_mm=0.0),
                   np.random.default_rng(0))  # fmt: skip


def monitor_for(m: Machine, **keys: object) -> WearMonitor:
    wm = WearMonitor(WearMonitorParams(**keys), m.params.cutting, "T1", "Al7075-T6", m.ts_s)
    wm.set_revolution(m.samples_per_rev)
    return wm


# -- the estimate ------------------------------------------------------------------------------------
def edge_integrals(psi: float, d: float, lo: float, hi: float, teeth: int) -> np.ndarray:
    """∫ over [psi, psi + d] of the cutter rotation, summed over the teeth in [lo, hi], of the edge force
    per N/mm of K_te and of K_re and per mm of a_p: [[F_f, F_fn] by K_te, [F_f, F_fn] by K_re]
    = ∫ (−cos φ, sin φ), (−sin φ, −cos φ) dφ."""
    out = np.zeros((2, 2))
    for i in range(teeth):
        a = (psi + i * 2 * math.pi / teeth) % (2 * math.pi)
        for shift in (0.0, 2 * math.pi):  # the arc past 2π, seen from 0
            u, v = max(a, lo + shift) - shift, min(a + d, hi + shift) - shift
            if v > u:
                ds, dc = math.sin(v) - math.sin(u), math.cos(v) - math.cos(u)
                out += [[-ds, -dc], [dc, -ds]]
    return out


class LawTruth:
    """The edge increments the wear law puts into the machine's revolution mean, sample by sample over its
    window: a_p·(kte_per_vb, kre_per_vb)·VB_k times the closed-form edge integral of each sample's interval
    (each cut with the VB its interval began with; of the oldest, fractional sample only its newest part),
    solved with the edge columns of controller.plant.average_force for (ΔK_te, ΔK_re) (N/mm). The slide is
    held at ``slide_um``; the conditions stay."""

    def __init__(self, m: Machine, slide_um: float) -> None:
        from controller.plant.average_force import average_force_matrix
        from controller.plant.cutting import engagement

        self.m = m
        cut = m.params.cutting
        w = m.params.wear
        self.k = np.array([w.kte_per_vb_n_mm2, w.kre_per_vb_n_mm2])
        self.ae = m.ae0_mm + slide_um * 1e-3
        self.lo, self.hi = engagement(cut, self.ae)
        matrix = average_force_matrix(self.ae, AP_MM, m.fz_mm, teeth=cut.teeth,
                                      diameter_mm=cut.diameter_mm, up_milling=cut.up_milling)  # fmt: skip
        self.edge = matrix[0][:, 2:]  # (F_f, F_fn) per N/mm of K_te and of K_re
        spr = m.samples_per_rev
        self.whole = math.floor(spr + 1e-9)
        self.frac = spr - self.whole if spr - self.whole > 1e-9 else 0.0
        self.samples: list[tuple[float, float]] = []  # (start angle, VB) of each sample

    def before_step(self) -> None:
        self.samples.append((self.m.phi, self.m.vb_mm))

    def increments(self) -> np.ndarray:
        d = self.m._dphi
        window = [(psi, d, vb) for psi, vb in self.samples[-self.whole :]]
        if self.frac:
            psi, vb = self.samples[-self.whole - 1]
            window.append((psi + (1 - self.frac) * d, self.frac * d, vb))
        teeth = self.m.params.cutting.teeth
        added = sum(AP_MM * vb * self.k @ edge_integrals(psi, span, self.lo, self.hi, teeth)
                    for psi, span, vb in window) / (2 * math.pi)  # fmt: skip
        return np.linalg.solve(self.edge, added)

    def window_vb(self) -> float:
        return float(np.mean([vb for _, vb in self.samples[-self.whole :]]))


@pytest.mark.parametrize(("rpm", "up", "teeth", "ae0", "slide_um"),
                         [(6000.0, True, 2, 0.2, 0.0), (6000.0, False, 2, 0.3, 50.0),
                          (8000.0, True, 3, 0.5, -40.0), (5000.0, False, 4, 1.0, 120.0)])  # fmt: skip
def test_the_revolution_estimate_against_the_wear_law(rpm, up, teeth, ae0, slide_um):
    """Noise free, the slide held: each revolution's (ΔK_te, ΔK_re) is the law's (:class:`LawTruth`) to
    10⁻⁹, and near the law at the window's mean VB."""
    wear = WearParams(vb0_mm=0.03, rate_mm=0.8, exponent=0.6, kte_per_vb_n_mm2=120.0, kre_per_vb_n_mm2=280.0)
    m = quiet_machine(wear, rpm=rpm, up=up, teeth=teeth, ae0=ae0)
    wm = monitor_for(m, learn_revolutions=1)
    law = LawTruth(m, slide_um)
    checked = 0
    for k in range(600 + round(50 * m.samples_per_rev)):
        law.before_step()
        m.step(slide_um)
        if wm.sample(m):
            wm.evaluate(m, False)
            if k < 600:  # the slide has settled (the guide's 5 ms lag, 24 time constants)
                continue
            assert [wm.dkte_n_mm, wm.dkre_n_mm] == pytest.approx(law.increments(), rel=1e-9)
            vb = law.window_vb()
            assert [wm.dkte_n_mm, wm.dkre_n_mm] == pytest.approx([120.0 * vb, 280.0 * vb], rel=0.02)
            checked += 1
    assert checked > 40
    assert wm.run_cut_mm == m.cut_length_mm  # the same cut length, counted the same way


def test_growth_against_the_closed_form_average_force_at_known_cut_lengths():
    """The unsmoothed growth of a revolution, every 2 mm of cut, against |F̄(K + ΔK)| / |F̄(K + ΔK0)| − 1 by
    controller.plant.average_force, ΔK the law's (:class:`LawTruth`) and ΔK0 their mean over the learning
    revolutions; and the learned force the closed form at ΔK0."""
    m = quiet_machine(WearParams(vb0_mm=0.02, rate_mm=0.7, exponent=0.5))
    cut = m.params.cutting
    wm = monitor_for(m, learn_revolutions=10)
    law = LawTruth(m, 0.0)
    learning: list[np.ndarray] = []
    checked = 0
    for k in range(1, 10_001):
        law.before_step()
        m.step(0.0)
        if not wm.sample(m):
            continue
        if wm.evaluate(m, False) & LEARNED or not wm.learned:
            learning.append(law.increments())
        if wm.learned and len(learning) == 10:
            dk0 = np.mean(learning, axis=0)
            f0 = closed_force(cut, 0.2, AP_MM, m.fz_mm, 1.0, *dk0)
            assert wm.ref_force_n == pytest.approx(f0, rel=1e-9)
            assert [wm.ref_dkte_n_mm, wm.ref_dkre_n_mm] == pytest.approx(dk0, rel=1e-9)
        if k % 1000 == 0:  # 2 mm of cut
            truth = (closed_force(cut, 0.2, AP_MM, m.fz_mm, 1.0, *law.increments()) / f0 - 1.0) * 100.0
            assert wm.rev_growth_pct == pytest.approx(truth, abs=1e-7)
            checked += 1
    assert checked == 10 and wm.rev_growth_pct > 40.0  # 20 mm of cut: VB 0.02 → 0.119 mm


def test_changed_conditions_are_not_read_as_wear():
    """A tool worn to a constant VB: depth steps, a harder zone, feed and speed changes and a moving slide
    change the force by tens of percent; the growth stays 0 (the revolutions across a change skipped)."""
    wp = Workpiece(ap_mm=Profile.of([[0.0, 2.0], [5.0, 2.0], [5.0, 2.6], [12.0, 2.6], [12.0, 1.5]]),
                   zones=(MaterialZone(8.0, 10.0, 1.3),))  # fmt: skip
    m = quiet_machine(WearParams(vb0_mm=0.1), wp=wp)
    wm = monitor_for(m, learn_revolutions=5)
    forces, growths = [], []
    for k in range(12_000):
        if k == 3000:
            m.set_feed(6.0)
        if k == 6000:
            m.set_spindle(8000.0)  # 37.5 samples per revolution
            wm.set_revolution(m.samples_per_rev)
        if k == 9000:
            m.set_feed(14.0)
        m.step(60.0 * math.sin(k / 1600.0))  # 2 s period: at most 1.9 µm per revolution
        forces.append(m.force_n)
        if wm.sample(m):
            wm.evaluate(m, False)
            if wm.revolutions:
                growths.append(wm.rev_growth_pct)
    assert max(forces) / min(forces) > 1.8
    assert len(growths) > 200 and wm.skipped > 3
    assert max(abs(g) for g in growths) < 0.3  # the slide moves within a revolution; the model takes its mean
    # a naive force ratio would read the harder zone alone as +30 %


def test_a_step_is_not_wear():
    """A hard inclusion (the coefficients ×1.8) is a step: skipped and reported once, no wear alarm."""
    sim = Simulator(load_scenario("paper-fig7"), seed=1)
    for _ in range(2000):
        sim.step()
    sim.inject_fault("inclusion")
    for _ in range(2000):
        sim.step()
    kinds = [a["kind"] for a in sim.alarms]
    assert "tool_wear" not in kinds and "tool_wear_warning" not in kinds
    assert [k for _, k, _ in sim.events].count("wear_step") == 1
    assert sim.wear.steps > 10 and abs(sim.wear.growth_pct) < 2.0


# -- the warning and the alarm over the worn-tool cut ------------------------------------------------
def law_force(sc, wm: WearMonitor, cut_mm: np.ndarray) -> np.ndarray:
    """The wear law's revolution-mean force at the monitor's reference conditions after cut_mm of cut (N),
    by the closed-form average force."""
    from controller.plant.average_force import average_force_matrix

    w, cut, ref = sc.machine.wear, sc.machine.cutting, wm.reference()
    matrix = average_force_matrix(ref.ae_mm, ref.ap_mm, ref.fz_mm, teeth=cut.teeth,
                                  diameter_mm=cut.diameter_mm, up_milling=cut.up_milling)[0]  # fmt: skip
    vb = w.vb0_mm + w.rate_mm * (np.asarray(cut_mm) * 1e-3) ** w.exponent  # the law (WearParams.vb_mm)
    te, re = cut.kte_n_mm + w.kte_per_vb_n_mm2 * vb, cut.kre_n_mm + w.kre_per_vb_n_mm2 * vb
    k = np.stack([np.full_like(vb, cut.ktc_n_mm2), np.full_like(vb, cut.krc_n_mm2), te, re])
    ff, ffn = matrix @ (ref.k_scale * k)
    return np.hypot(ff, ffn)


def true_growth(sc, wm: WearMonitor, cut_mm: np.ndarray) -> np.ndarray:
    """The law's growth (%) over the force the monitor learned (the growth is measured against it)."""
    return (law_force(sc, wm, cut_mm) / wm.ref_force_n - 1.0) * 100.0


@pytest.mark.parametrize(("mode", "seed"), [("off", 0), ("robust", 1), ("fixed", 2)])
def test_warning_and_alarm_fire_at_their_percentages_not_before(mode, seed):
    """worn-tool (20 mm, VB 0.02 → 0.119 mm) under each kind of controller, the dynamometer's noise on:
    the learned force is the law's over the first cut's ten revolutions (within its noise, 1 %); the
    warning (15 %) and the alarm (30 %) are raised once each, in order, on the sample the smoothed growth
    crosses them, when the law's growth has reached them — not before, to within the noise (1 point),
    and late by at most the mean's lag (about five revolutions, 1 point at this tool's 20 %/s, + 1.5)."""
    sc = load_scenario("worn-tool")
    r = simulate(sc, controller=mode, seed=seed)
    sim = Simulator(sc, mode=mode, seed=seed)  # the same run, for the monitor's reference
    for _ in range(1000):
        sim.step()
    wm = sim.wear
    assert wm.learned and wm.params == WearMonitorParams()
    dx = sc.operating.feed_mm_s * sc.machine.ts_s
    cut_mm = dx * np.arange(1, len(r) + 1)
    assert wm.ref_force_n == pytest.approx(float(np.mean(law_force(sc, wm, cut_mm[:500]))), rel=0.01)
    truth = true_growth(sc, wm, cut_mm)
    alarms = [(t, d) for t, k, d in r.events if k == "alarm"]
    assert [d.split(" ≥ ")[1].split(" ")[0] for _, d in alarms] == ["warning", "alarm"]
    for (t_s, _), pct in zip(alarms, (wm.warning_pct, wm.alarm_pct), strict=True):
        i = round(t_s / sc.machine.ts_s) - 1
        assert r.tool_wear_pct[i] >= pct and r.tool_wear_pct[i - 1] < pct  # the sample that crossed
        assert pct - 1.0 <= truth[i] <= pct + 2.5
    ok = np.isfinite(r.tool_wear_pct)
    assert np.max(np.abs(r.tool_wear_pct[ok] - truth[ok])) < 3.0  # the channel follows the law throughout


def test_the_alarm_reaction_and_acknowledgement():
    sc = dataclasses.replace(load_scenario("worn-tool"), wear_monitor=WearMonitorParams(
        warning_pct=5.0, alarm_pct=10.0, alarm_reaction="feed_hold"))  # fmt: skip
    sim = Simulator(sc, mode="robust", seed=0)
    while not sim.alarms:
        sim.step()
    (warn,) = sim.alarms
    assert (
        warn["kind"] == "tool_wear_warning" and warn["severity"] == "notice" and warn["reaction"] == "message"
    )
    assert sim.acknowledge_alarms() == 1
    while len(sim.alarms) < 2:
        sim.step()
    alarm = sim.alarms[1]
    assert (
        alarm["kind"] == "tool_wear" and alarm["severity"] == "warning" and alarm["reaction"] == "feed_hold"
    )
    assert sim.machine.feed_mm_s == 0.0 and sim.snapshot()["feed_hold"]
    for _ in range(2000):  # the feed held: no cut, no growth, no new alarm
        sim.step()
    assert len(sim.alarms) == 2 and sim.snapshot()["wear"]["level"] == "alarm"
    sim.acknowledge_alarms()
    assert sim.machine.feed_mm_s == 10.0
    for _ in range(2000):
        sim.step()
    assert len(sim.alarms) == 2  # a level is reached once per run
    sim.reset()  # a new run of a new tool (no record): it learns again
    assert sim.wear.level_name == "learning" and sim.alarms == []


# -- the record ---------------------------------------------------------------------------------------
def test_a_run_starts_from_the_tools_record():
    sc = load_scenario("worn-tool")
    first = Simulator(sc, mode="off", seed=0)
    for _ in range(10_000):
        first.step()
    rec = first.wear.record()
    assert rec.tool == "D10 z2 end mill" and rec.level == "alarm" and rec.cut_length_mm == pytest.approx(20.0)
    assert ToolRecord.from_dict(rec.as_dict()) == rec
    again = Simulator(sc, mode="off", seed=0)
    again.use_tool_record(rec)
    for _ in range(100):
        again.step()
    wm = again.wear
    assert wm.learned and wm.reference() == rec.reference  # no learning: the first cut's reference
    assert wm.growth_pct < 0.0  # the simulated tool is new again (VB = vb0_mm): below its first cut's mean
    for _ in range(900):
        again.step()
    assert wm.cut_length_mm == pytest.approx(22.0)
    assert wm.record().max_growth_pct == rec.max_growth_pct
    again.reset()
    assert again.wear.start is rec  # kept over resets, as the start model is
    with pytest.raises(ToolRecordError, match="tool = 'T9' is not allowed: the run's tool is"):
        again.use_tool_record(dataclasses.replace(rec, tool="T9"))


@pytest.mark.parametrize(("change", "message"), [
    ({"cut_length_mm": -1.0}, r"^cut_length_mm = -1.0 is not allowed: a finite length ≥ 0 \(mm\)$"),
    ({"level": "worn"}, r"^level = 'worn' is not allowed: one of learning, ok, warning, alarm$"),
    ({"growth_pct": math.nan}, r"^growth_pct = nan is not allowed"),
    ({"tool": ""}, r"^tool = '' is not allowed: a non-empty printable name"),
    ({"colour": 1}, r"^unknown field 'colour'"),
    ({"reference": {"ae_mm": 0.2}}, r"^reference must be an object with ae_mm, ap_mm"),
])  # fmt: skip
def test_a_bad_record_names_the_field(change, message):
    good = ToolRecord(
        "T1", "Al7075-T6", 3.0, WearReference(0.2, 2.0, 0.05, 1.0, 2.0, 5.0, 9.3), 4.0, 5.0, "ok"
    )
    with pytest.raises(ToolRecordError, match=message):
        ToolRecord.from_dict({**good.as_dict(), **change})
    with pytest.raises(ToolRecordError, match=r"^reference.force_n = 0.0 is not allowed: > 0$"):
        WearReference(0.2, 2.0, 0.05, 1.0, 2.0, 5.0, 0.0)


def test_the_tool_id_is_the_programs_t_word(tmp_path):
    (tmp_path / "part.nc").write_text("T7 M6\nS6000 M3\nG0 X0 Y0\nG1 X20 F600\nG0 Y-5\nM30\n")
    (tmp_path / "sc.toml").write_text('name = "p"\n[nc]\nprogram = "part.nc"\n')
    assert load_scenario(tmp_path / "sc.toml").tool_id == "T7"
    assert load_scenario("worn-tool").tool_id == "D10 z2 end mill"  # no program: the scenario's tool
    assert Simulator(load_scenario(tmp_path / "sc.toml")).wear.tool == "T7"


@pytest.mark.parametrize(("keys", "message"), [
    ({"warning_pct": 40.0}, "warning_pct = 40 is not allowed: below alarm_pct = 30 (the warning comes"),
    ({"warning_pct": 30.0}, "warning_pct = 30 is not allowed: below alarm_pct = 30"),
    ({"alarm_pct": 0.0}, "alarm_pct = 0.0 is not allowed: (0, 1000]"),
    ({"warning_pct": -5.0}, "warning_pct = -5.0 is not allowed: (0, 1000]"),
    ({"learn_revolutions": 0}, "learn_revolutions = 0 is not allowed: [1, 1000]"),
    ({"smoothing_revolutions": 2.5}, "smoothing_revolutions = 2.5 is not allowed: a whole number in [1,"),
    ({"alarm_reaction": "retract"}, "alarm_reaction = 'retract' is not allowed: one of message, feed_hold"),
    ({"enabled": "yes"}, "enabled = 'yes' is not allowed: true or false"),
    ({"warn_pct": 10.0}, "unknown key 'warn_pct'; known: alarm_pct, alarm_reaction, enabled"),
])  # fmt: skip
def test_bad_monitor_keys_are_refused_naming_the_key(keys, message):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"name": "x", "wear_monitor": keys})
    assert str(err.value).startswith(f"[wear_monitor] {message}")


def test_off_means_no_estimate_and_no_alarm():
    sc = dataclasses.replace(load_scenario("worn-tool"), wear_monitor=WearMonitorParams(enabled=False))
    r = simulate(sc, controller="off", seed=0)
    assert np.all(np.isnan(r.tool_wear_pct)) and not [e for e in r.events if e[1] in ("alarm", "wear")]


def test_a_speed_change_is_not_read_as_wear():
    """worn-tool with the spindle from 6000 to 8000 rpm at 0.5 s (f_z 0.05 → 0.0375 mm, 37.5 samples per
    revolution): the growth at the reference conditions follows the law across it."""
    sc = load_scenario("worn-tool")
    sc = dataclasses.replace(sc, schedule=(ScheduleEvent(0.5, (("spindle_rpm", 8000.0),)),))
    r = simulate(sc, controller="off", seed=0)
    sim = Simulator(sc, mode="off", seed=0)
    for _ in range(3000):
        sim.step()
    assert sim.wear._block == 38  # 37.5 samples per revolution at 8000 rpm
    dx = sc.operating.feed_mm_s * sc.machine.ts_s
    truth = true_growth(sc, sim.wear, dx * np.arange(1, len(r) + 1))
    assert sim.machine.fz_mm == pytest.approx(0.0375)
    ok = np.isfinite(r.tool_wear_pct)
    assert np.max(np.abs(r.tool_wear_pct[ok] - truth[ok])) < 3.0
