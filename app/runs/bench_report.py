"""The benchmark's outputs: ``scorecard.json`` (deterministic), ``timing.json`` (measured), ``scorecard.md``
(the tables; the measured figures in a section of their own at the end) and ``scorecard.html`` (the
tables and the plots, PNGs embedded: the step responses at each process gain against the design, rise
time and overshoot over the gain, the RMS errors per family).

:func:`controllers_table` is the README's controllers table: every column deterministic, so the command
it names reproduces it bit for bit.
"""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.jsonvalues import jsonable
from app.runs.bench import BenchResult
from controller.run.scoring import RESPONSE_BEFORE_S

DPI = 100


def _num(v: float | None, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{v * 100:.1f} %"


def command(res: BenchResult) -> str:
    """The command that reproduces the scorecard."""
    fams = "" if res.complete else "".join(f" --family {f}" for f in res.families)
    names = " ".join(res.controllers)
    return f"millforce bench {names} --suite {res.suite.name} --seeds {len(res.seeds)}{fams}"


def controllers_table(card: dict[str, Any]) -> list[str]:
    """The scorecard's main table, one row per controller (Markdown lines)."""
    gains = [g["gain"] for g in next(iter(card["controllers"].values()))["gains"]]
    span = f"×{gains[0]:g}…×{gains[-1]:g}" if gains else "no gain family"
    lines = [
        f"| controller | steady RMS error (N) | after-step RMS error (N) | saturated | rise time / design "
        f"({span}) | overshoot, max over gains (%) | never risen | alarms (unprovoked) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, c in card["controllers"].items():
        lo, hi = c["rise_ratio_min"], c["rise_ratio_max"]
        rise = "–" if lo is None else f"{lo:.2f}–{hi:.2f}"
        lines.append(f"| `{name}` | {_num(c['steady_rms_error_n'])} | {_num(c['step_rms_error_n'])} | "
                     f"{_pct(c['saturated_share'])} | {rise} | {_num(c['overshoot_pct_max'], 1)} | "
                     f"{c['never_risen']} | {c['alarms']} ({c['alarms_unprovoked']}) |")  # fmt: skip
    return lines


def _family_table(card: dict[str, Any], key: str, fmt: Any) -> list[str]:
    names = list(card["controllers"])
    lines = ["| family | " + " | ".join(f"`{n}`" for n in names) + " |", "|---" * (len(names) + 1) + "|"]
    for fam in card["families"]:
        cells = [fmt(card["controllers"][n]["families"][fam][key]) for n in names]
        lines.append(f"| {fam} | " + " | ".join(cells) + " |")
    return lines


def _gain_table(card: dict[str, Any], key: str, digits: int) -> list[str]:
    names = list(card["controllers"])
    lines = ["| gain | " + " | ".join(f"`{n}`" for n in names) + " |", "|---" * (len(names) + 1) + "|"]
    rows = {n: {g["gain"]: g for g in card["controllers"][n]["gains"]} for n in names}
    for g in sorted(next(iter(rows.values()))):
        lines.append(f"| ×{g:g} | " + " | ".join(_num(rows[n][g][key], digits) for n in names) + " |")
    return lines


def _sections(res: BenchResult, card: dict[str, Any]) -> list[tuple[str, list[str]]]:
    out = [("Scorecard", controllers_table(card))]
    if card["design"]:
        out.append(("Rise time / design per process gain (median over the seeds)",
                    _gain_table(card, "rise_ratio", 2)))  # fmt: skip
        out.append(("Overshoot per process gain (%, median over the seeds)",
                    _gain_table(card, "overshoot_pct", 1)))  # fmt: skip
    per_family = (("Steady RMS error per family (N, median over the runs)", "steady_rms_error_n", _num),
                  ("After-step RMS error per family (N, median over the runs)", "step_rms_error_n", _num),
                  ("Saturated share per family", "saturated_share", _pct),
                  ("Alarms per family", "alarms", str))  # fmt: skip
    out += [(title, _family_table(card, key, fmt)) for title, key, fmt in per_family]
    return out


def _header(res: BenchResult, card: dict[str, Any]) -> list[str]:
    d = card["design"]
    seeds = f"{res.seeds[0]}–{res.seeds[-1]}" if len(res.seeds) > 1 else str(res.seeds[0])
    lines = [f"Suite {res.suite.name} (fingerprint `{card['fingerprint'][:16]}`), seeds {seeds}, millforce "
             f"{card['millforce']}; reproduce: `{command(res)}`."]  # fmt: skip
    if not res.complete:
        lines.append(f"Only the families {', '.join(res.families)}: not the whole suite's scorecard.")
    if d:
        lines.append(f"The design (ωn {d['wn_rad_s']:g} rad/s, ξ {d['xi']:g} on the known guide and "
                     f"revolution mean): 10–90 % rise time {d['rise_time_s'] * 1e3:.1f} ms, overshoot "
                     f"{d['overshoot_pct']:.2f} %.")  # fmt: skip
    return lines


def _timing_lines(timing: dict[str, Any]) -> list[str]:
    lines = ["| controller | CPU µs per controller step |", "|---|---|"]
    for name, us in timing["cpu_us_per_step"].items():
        lines.append(f"| `{name}` | {_num(us, 2)} |")
    core = "compiled" if timing["native_core"] else "plain Python"
    lines.append("")
    lines.append(f"Wall time {timing['wall_s']:.1f} s on {timing['where']} ({core} core).")
    return lines


def markdown(res: BenchResult, card: dict[str, Any], timing: dict[str, Any]) -> str:
    lines = [f"# millforce bench: suite {res.suite.name}", "", *_header(res, card), ""]
    for title, table in _sections(res, card):
        lines += [f"## {title}", "", *table, ""]
    lines += ["## Measured (not part of the deterministic scorecard: timing.json)", ""]
    lines += _timing_lines(timing)
    return "\n".join(lines) + "\n"


# -- HTML ------------------------------------------------------------------------------------------
def _png(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def responses_figure(res: BenchResult) -> Any:
    """One panel per process gain: each controller's step response (median over the seeds) and the
    design's, against the time since the step."""
    plt = _pyplot()
    gains = sorted({g for per in res.responses.values() for g in per})
    size = (3.0 * len(gains), 3.0)
    fig, axes = plt.subplots(1, len(gains), figsize=size, sharey=True, layout="constrained")
    axes = np.atleast_1d(axes)
    ts = res.design["response_ts_s"]
    design = res.design.get("response")
    for ax, g in zip(axes, gains, strict=True):
        if design is not None:
            t = np.arange(len(design)) * ts - RESPONSE_BEFORE_S
            ax.plot(t * 1e3, design, "k--", lw=1.2, label="design")
        for name in res.controllers:
            runs = res.responses.get(name, {}).get(g)
            if not runs:
                continue
            n = min(len(r) for r in runs)
            med = np.median(np.vstack([r[:n] for r in runs]), axis=0)
            ax.plot((np.arange(n) * ts - RESPONSE_BEFORE_S) * 1e3, med, lw=1.0, label=name)
        ax.set_title(f"process gain ×{g:g}", fontsize=9)
        ax.set_xlabel("time since the step (ms)")
        ax.axhline(1.0, color="0.6", lw=0.6)
        ax.set_ylim(-0.3, 2.0)
        ax.set_xlim(-RESPONSE_BEFORE_S * 1e3, 300.0)  # the rise and the settling; the rest is flat
    axes[0].set_ylabel("force change / step")
    axes[-1].legend(fontsize=7)
    return fig


def gains_figure(card: dict[str, Any]) -> Any:
    """Rise time over the design's and overshoot, over the process gain (log axis)."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(8.0, 3.0), layout="constrained")

    def col(rows: list[dict[str, Any]], key: str) -> list[float]:
        return [np.nan if r[key] is None else r[key] for r in rows]

    for name, c in card["controllers"].items():
        g = [r["gain"] for r in c["gains"]]
        a.plot(g, col(c["gains"], "rise_ratio"), "o-", label=name)
        b.plot(g, col(c["gains"], "overshoot_pct"), "o-", label=name)
    a.axhline(1.0, color="k", ls="--", lw=1.0, label="design")
    b.axhline(card["design"].get("overshoot_pct") or 0.0, color="k", ls="--", lw=1.0, label="design")
    gains = [r["gain"] for c in card["controllers"].values() for r in c["gains"]]
    for ax, label in ((a, "10–90 % rise time / design's"), (b, "overshoot (%)")):
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(set(gains)), [f"×{g:g}" for g in sorted(set(gains))])
        ax.set_xlabel("process gain (× nominal)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    return fig  # fmt: skip


def families_figure(card: dict[str, Any]) -> Any:
    """Steady and after-step RMS error per family, one bar per controller (log axis)."""
    plt = _pyplot()
    fams = card["families"]
    names = list(card["controllers"])
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 3.2), layout="constrained")
    width = 0.8 / max(1, len(names))
    x = np.arange(len(fams))
    for ax, key, title in zip(axes, ("steady_rms_error_n", "step_rms_error_n"),
                              ("steady RMS error (N)", "after-step RMS error (N)"), strict=True):  # fmt: skip
        for j, n in enumerate(names):
            vals = [card["controllers"][n]["families"][f][key] for f in fams]
            ax.bar(x + j * width, [np.nan if v is None else v for v in vals], width, label=n)
        ax.set_xticks(x + width * (len(names) - 1) / 2, fams, rotation=30, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel(title)
    axes[0].legend(fontsize=7)
    return fig


def _html_table(lines: Sequence[str]) -> str:
    rows = [[cell.strip() for cell in ln.strip("|").split("|")] for ln in lines if not ln.startswith("|---")]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    cells = ("".join(f"<td>{html.escape(c.strip('`'))}</td>" for c in r) for r in rows[1:])
    body = "".join(f"<tr>{r}</tr>" for r in cells)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def page(res: BenchResult, card: dict[str, Any], timing: dict[str, Any]) -> str:
    parts = [f"<h1>millforce bench: suite {html.escape(res.suite.name)}</h1>"]
    parts += [f"<p>{html.escape(line)}</p>" for line in _header(res, card)]
    for title, table in _sections(res, card):
        parts += [f"<h2>{html.escape(title)}</h2>", _html_table(table)]
    figures = []
    if res.responses:
        figures.append(("Set-point step responses at each process gain", responses_figure(res)))
        figures.append(("Rise time and overshoot over the process gain", gains_figure(card)))
    figures.append(("RMS force error per family", families_figure(card)))
    for title, fig in figures:
        parts += [f"<h2>{html.escape(title)}</h2>", f'<img alt="{html.escape(title)}" src="{_png(fig)}">']
    timing_lines = _timing_lines(timing)
    parts += ["<h2>Measured (not part of the deterministic scorecard)</h2>", _html_table(timing_lines[:-2]),
              f"<p>{html.escape(timing_lines[-1])}</p>"]  # fmt: skip
    style = ("body{font-family:sans-serif;max-width:72em;margin:1em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:.5em 0}"
             "td,th{border:1px solid #bbb;padding:.2em .5em;text-align:right}"
             "td:first-child,th:first-child{text-align:left}img{max-width:100%}")  # fmt: skip
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>millforce bench '
            f"{html.escape(res.suite.name)}</title><style>{style}</style></head><body>"
            + "".join(parts) + "</body></html>\n")  # fmt: skip


def write_outputs(res: BenchResult, out: str | Path) -> list[Path]:
    """scorecard.json, timing.json, scorecard.md and scorecard.html in ``out`` (created)."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    card = jsonable(res.scorecard())
    timing = jsonable(res.timing())
    files = {
        "scorecard.json": json.dumps(card, indent=1) + "\n",
        "timing.json": json.dumps(timing, indent=1) + "\n",
        "scorecard.md": markdown(res, card, timing),
        "scorecard.html": page(res, card, timing),
    }
    paths = []
    for name, text in files.items():
        p = folder / name
        p.write_text(text, encoding="utf-8")
        paths.append(p)
    return paths
