"""The physics pages of a run report (app/runs/report.py): the force spectrum of each run's last whole
revolutions, and the stability lobes of each run whose scenario has ``[machine.structure]`` modes with the
operating points the run went through.

- ``spectrum.png``  per run, the amplitude spectrum (N over Hz, log scale) of the measured F_f, F_fn and
                    the controlled revolution mean F over the run's last at most SPECTRUM_S s at one
                    spindle speed (the window and the numerics are the live API's: app/live/spectrum.py,
                    controller/analysis/spectrum.py), the tooth-passing and spindle harmonics, the folded
                    tooth harmonics and the noise floor marked, the once-per-revolution amplitudes written in
- ``lobes.png``     per run with modes, a_lim over spindle speed by semi-discretisation (unstable above,
                    shaded) and the zero-order solution for the scenario's cutter and nominal width of cut,
                    with the (spindle speed, a_p) the run cut at and the last one marked

Every artist carries a ``gid`` naming what it shows (``spectrum_ff_n``, ``tooth_harmonic``,
``spindle_harmonic``, ``alias``, ``noise_floor``, ``lobes_sd``, ``lobes_zoa``, ``operating``,
``operating_last``), so tests can find the data in a figure.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.live.spectrum import CHANNELS, spectrum_body
from app.runs.metrics import scenario_of
from app.runs.store import RecordedRun

SPECTRUM_S = 1.0
LOBES_POINTS = 81
RPM_RANGE = (5000.0, 25000.0)  # widened to hold the run's speeds 10 % inside either end
FLOOR_N = 1e-4  # the spectrum's log axis starts here
COLUMN_W_IN = 4.6
ROW_H_IN = 3.2
LABEL = {"ff_n": "F_f measured", "ffn_n": "F_fn measured", "force_n": "F mean (controlled)"}
SHORT = {"ff_n": "F_f", "ffn_n": "F_fn", "force_n": "F"}
MARKS = ("marks: tooth-passing harmonics (green), spindle harmonics (red, dashed), where the tooth "
         "harmonics above the Nyquist frequency fold to (grey, dotted), the dynamometer's noise floor "
         "(dashed)")  # fmt: skip
COLOUR = {"ff_n": "tab:blue", "ffn_n": "tab:purple", "force_n": "tab:orange"}


def _title(run: RecordedRun) -> str:
    c = run.config
    return f"{c.get('scenario', '?')} · {c.get('controller', '?')} · seed {c.get('seed', '?')}"


def run_spectrum(run: RecordedRun) -> dict[str, Any]:
    """The spectrum body (as GET /api/spectrum's) of the run's last SPECTRUM_S s, or one with ready false
    and the reason (no spindle speed recorded, no scenario, too few revolutions)."""
    d = run.data
    sc = scenario_of(run.config)
    ts = float(run.config.get("ts_s") or (sc.machine.ts_s if sc else 0.0))
    base = {"ready": False, "samples": 0}
    if sc is None or ts <= 0.0:
        return {**base, "reason": "the run's scenario cannot be read back"}
    if any(c not in d for c in ("t_s", *CHANNELS)):
        return {**base, "reason": "the run has no force channels"}
    cols = {c: d[c] for c in ("t_s", *CHANNELS)}
    if "run_id" in d:
        cols["run_id"] = d["run_id"]
    if "spindle_rpm" in d:
        cols["spindle_rpm"] = d["spindle_rpm"]
    elif not any("spindle_rpm" in dict(e.changes) for e in sc.schedule):
        cols["spindle_rpm"] = np.full(len(d["t_s"]), sc.operating.spindle_rpm)  # recorded before the channel
    else:
        return {**base, "reason": "the run has no spindle_rpm channel and its schedule changes the speed"}
    return spectrum_body(cols, CHANNELS, ts_s=ts, teeth=sc.machine.cutting.teeth,
                         noise_n=sc.machine.dynamometer.noise_n, seconds=SPECTRUM_S,
                         max_points=25_001)  # fmt: skip


def spectrum_figure(runs: Sequence[RecordedRun]) -> Any:
    """The spectra side by side, one column per run, the amplitude axis shared; the matplotlib Figure."""
    from matplotlib.figure import Figure  # type: ignore[import-not-found, unused-ignore]

    fig = Figure(figsize=(COLUMN_W_IN * len(runs), ROW_H_IN + 1.1), layout="constrained")
    axes = fig.subplots(1, len(runs), sharey=True, squeeze=False)[0]
    fig.suptitle(
        "Force spectrum of the last whole revolutions"
        if len(runs) == 1
        else "Force spectrum of the last whole revolutions: measured F_f, F_fn and the controlled mean F"
    )
    fig.supxlabel(MARKS, fontsize=7, wrap=True)
    for j, (ax, run) in enumerate(zip(axes, runs, strict=True)):
        ax.set_title(_title(run), fontsize=9)
        b = run_spectrum(run)
        ax.set_xlabel("frequency (Hz)")
        if j == 0:
            ax.set_ylabel("amplitude (N)")
        ax.set_yscale("log")
        if not b["ready"]:
            ax.text(0.5, 0.5, f"no spectrum:\n{b['reason']}", ha="center", va="center",
                    transform=ax.transAxes, color="0.4", fontsize=8, wrap=True)  # fmt: skip
            ax.set_ylim(FLOOR_N, 100.0)
            continue
        f = np.asarray(b["freq_hz"])[1:]
        for name, ch in b["channels"].items():
            ax.plot(f, np.maximum(np.asarray(ch["amplitude_n"])[1:], FLOOR_N), lw=0.7, color=COLOUR[name],
                    label=LABEL[name], gid=f"spectrum_{name}")  # fmt: skip
        for k, h in enumerate(b["harmonics_hz"], 1):
            tooth = k % b["teeth"] == 0
            ax.axvline(h, color="tab:green" if tooth else "tab:red", alpha=0.45 if tooth else 0.35,
                       lw=0.8, ls="-" if tooth else "--",
                       gid="tooth_harmonic" if tooth else "spindle_harmonic")  # fmt: skip
        for a in b["aliases"]:
            ax.axvline(a["freq_hz"], color="0.5", lw=0.7, ls=":", gid="alias")
        if b["noise_floor_n"] > 0:
            ax.axhline(b["noise_floor_n"], color="0.3", lw=0.8, ls="--", gid="noise_floor")
        ax.set_xlim(0.0, b["nyquist_hz"])
        ax.set_ylim(FLOOR_N, None)
        once = ", ".join(f"{SHORT[n]} {ch['harmonics_n'][0]:.3g} N" for n, ch in b["channels"].items())
        window = f"{b['spindle_rpm']:g} 1/min, {b['revolutions']} rev, Δf {b['resolution_hz']:.3g} Hz"
        ax.text(0.01, 0.01, f"{window}\n1×/rev {b['spindle_hz']:.4g} Hz: {once}", transform=ax.transAxes,
                fontsize=7, va="bottom", bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})  # fmt: skip
        if j == 0:
            ax.legend(fontsize=7, loc="upper right")
    return fig


@functools.lru_cache(maxsize=8)
def _lobes(structure: Any, cut: Any, lo: float, hi: float) -> Any:
    """The lobes of one structure and cut over LOBES_POINTS speeds from lo to hi (1/min), computed once
    per process (runs of one scenario in a report, reports in one session)."""
    from controller.analysis.lobes import lobes

    return lobes(structure, cut, np.linspace(lo, hi, LOBES_POINTS))


def _lobes_of(run: RecordedRun) -> tuple[Any, Any] | None:
    """(scenario, Lobes) of a run whose scenario has modes, over speeds that hold every speed it cut at;
    None without modes."""
    from controller.analysis.lobes import cut_of

    sc = scenario_of(run.config)
    if sc is None or sc.structure is None:
        return None
    rpm = run.data.get("spindle_rpm")
    speeds = rpm[np.isfinite(rpm)] if rpm is not None and len(rpm) else np.array([sc.operating.spindle_rpm])
    lo = max(100.0, min(RPM_RANGE[0], float(speeds.min()) / 1.1))
    hi = min(100000.0, max(RPM_RANGE[1], float(speeds.max()) * 1.1))
    cut = cut_of(sc.machine.cutting, sc.operating.ae0_mm)
    return sc, _lobes(sc.structure, cut, lo, hi)


def lobes_figure(runs: Sequence[RecordedRun]) -> Any | None:
    """The lobes of the runs whose scenario has modes, one column each, with the run's operating points;
    the matplotlib Figure, or None when no run's scenario has modes."""
    from matplotlib.figure import Figure  # type: ignore[import-not-found, unused-ignore]

    found = [(run, got) for run in runs if (got := _lobes_of(run)) is not None]
    if not found:
        return None
    from matplotlib.ticker import MaxNLocator  # type: ignore[import-not-found, unused-ignore]

    fig = Figure(figsize=(COLUMN_W_IN * len(found), ROW_H_IN + 0.9), layout="constrained")
    axes = fig.subplots(1, len(found), squeeze=False)[0]
    fig.suptitle("Stability lobes and the run's operating points")
    for j, (ax, (run, (sc, lb))) in enumerate(zip(axes, found, strict=True)):
        ax.set_title(_title(run), fontsize=9)
        sd = np.where(np.isfinite(lb.sd_mm), lb.sd_mm, np.nan)
        ap = run.data.get("ap_mm", np.empty(0))
        rpm = run.data.get("spindle_rpm", np.full(len(ap), sc.operating.spindle_rpm))
        cut = bool(len(ap)) and bool(np.isfinite(ap).any())
        top_ap = float(np.nanmax(ap)) if cut else 0.0
        low = float(np.nanmin(sd)) if np.isfinite(sd).any() else lb.ap_max_mm
        top = min(lb.ap_max_mm, max(2.5 * low, 1.5 * top_ap, 0.5))
        ax.plot(lb.rpm, sd, color="tab:blue", lw=1.2, label="a_lim semi-discretisation", gid="lobes_sd")
        ax.plot(lb.rpm, np.where(np.isfinite(lb.zoa_mm), lb.zoa_mm, np.nan), color="0.4", lw=1.0, ls="--",
                label="a_lim zero-order", gid="lobes_zoa")  # fmt: skip
        ax.fill_between(lb.rpm, np.minimum(sd, top), top, where=np.isfinite(sd), color="tab:red", alpha=0.12,
                        lw=0, label="unstable")  # fmt: skip
        if cut:
            pts = np.unique(np.column_stack([rpm, ap])[np.isfinite(ap) & np.isfinite(rpm)], axis=0)
            ax.plot(
                pts[:, 0], pts[:, 1], "o", ms=3, color="tab:green", label="operating points", gid="operating"
            )
            ax.plot(
                [rpm[-1]], [ap[-1]], "o", ms=7, mfc="none", mec="k", label="at the end", gid="operating_last"
            )
        ax.set_xlim(lb.rpm[0], lb.rpm[-1])
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.set_ylim(0.0, top)
        ax.set_xlabel("spindle speed (1/min)")
        if j == 0:
            ax.set_ylabel("axial depth a_p, a_lim (mm)")
        cutp = sc.machine.cutting
        ax.text(0.01, 0.99, f"{cutp.teeth} teeth, {'up' if cutp.up_milling else 'down'} milling, "
                f"a_e {sc.operating.ae0_mm:g} mm", transform=ax.transAxes, fontsize=7, va="top")  # fmt: skip
        ax.legend(fontsize=6.5, loc="upper right")
    return fig


def write_physics(runs: Sequence[RecordedRun], outdir: Path, dpi: int) -> tuple[list[Path], list[str]]:
    """Write spectrum.png and, where a run's scenario has modes, lobes.png into outdir; (the files written,
    lines for the HTML report: what was left out and why)."""
    written = []
    p = outdir / "spectrum.png"
    spectrum_figure(runs).savefig(p, dpi=dpi)
    written.append(p)
    notes = []
    fig = lobes_figure(runs)
    if fig is None:
        notes.append("No lobes: no run's scenario has [machine.structure] modes of the tool point.")
    else:
        p = outdir / "lobes.png"
        fig.savefig(p, dpi=dpi)
        written.append(p)
    return written, notes
