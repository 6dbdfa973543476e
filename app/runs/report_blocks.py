"""The NC blocks of recorded runs in a report: each run's program as it ended (``nc.json``, the table of
:func:`controller.run.nc_blocks.nc_blocks`), one row per block — number, G-code line, x range, planned
feed and radial position, status, repeats, the largest stock left and overcut, the time out of tolerance
and why not within it — as ``blocks.csv`` (a run column first), ``blocks.md`` and HTML tables."""

from __future__ import annotations

import csv
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from app.runs.store import RecordedRun

BLOCK_COLUMNS = ("number", "line", "x_from_mm", "x_to_mm", "feed_mm_min", "planned_um", "status", "repeats",
                 "max_stock_um", "max_overcut_um", "out_of_tolerance_s", "reason", "first_pass")  # fmt: skip
HEADINGS = ("N", "line", "x from (mm)", "x to (mm)", "F (mm/min)", "Y planned (µm)", "status", "repeats",
            "stock left (µm)", "overcut (µm)", "out of tol. (s)", "why not within",
            "first pass (before a repeat)")  # fmt: skip
STATUS_TEXT = {"pending": "pending", "cutting": "cutting", "in_tolerance": "in tolerance",
               "out_of_tolerance": "out of tolerance", "repeated": "repeated, in tolerance"}  # fmt: skip


def block_rows(run: RecordedRun) -> list[dict[str, Any]]:
    """The run's block records at its end, path order, each with ``first_pass``: for a block a repeat
    pass re-cut, its verdict before the first repeat ("within tolerance" or why not); empty for a run
    recorded without ``nc.json``."""
    nc = run.nc or {}
    history = nc.get("history") or [[]]
    first = {r.get("number"): r for r in history[0] if isinstance(r, dict)}
    out = []
    for b in nc.get("blocks") or []:
        if not isinstance(b, dict):
            continue
        before = first.get(b.get("number")) if b.get("repeats") else None
        verdict = None if before is None else (before.get("reason") or "within tolerance")
        out.append({**b, "first_pass": verdict})
    return out


def _cell(key: str, v: Any) -> str:
    if v is None:
        return "–"
    if key == "status":
        return STATUS_TEXT.get(str(v), str(v))
    if isinstance(v, float):
        return f"{v:.3f}" if key in ("x_from_mm", "x_to_mm", "out_of_tolerance_s") else f"{v:.1f}"
    return str(v)


def blocks_summary(run: RecordedRun) -> str:
    """One line: how many blocks, how many in tolerance, out of tolerance (named), repeated, not cut."""
    rows = block_rows(run)
    if not rows:
        return "no NC block table recorded"
    tol = (run.nc or {}).get("tolerance_um")
    by: dict[str, list[int]] = {}
    for b in rows:
        by.setdefault(str(b.get("status")), []).append(int(b["number"]))
    out = by.get("out_of_tolerance", [])
    parts = [f"{len(rows)} blocks", f"tolerance ±{tol:g} µm" if isinstance(tol, int | float) else ""]
    named = f" (N{', N'.join(map(str, out))})" if out else ""
    within = len(by.get("in_tolerance", [])) + len(by.get("repeated", []))
    parts += [f"{within} in tolerance", f"{len(out)} out of tolerance{named}"]
    if by.get("repeated"):
        parts.append(f"repeated into tolerance: N{', N'.join(map(str, by['repeated']))}")
    if by.get("pending"):
        parts.append(f"{len(by['pending'])} not cut")
    return ", ".join(p for p in parts if p)


def write_blocks(runs: Sequence[RecordedRun], outdir: Path) -> list[Path]:
    """``blocks.csv`` and ``blocks.md`` of ``runs`` in ``outdir``; the files written."""
    p_csv = outdir / "blocks.csv"
    with open(p_csv, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run", *BLOCK_COLUMNS])
        for run in runs:
            for b in block_rows(run):
                w.writerow([run.info.id, *("" if b.get(k) is None else b.get(k) for k in BLOCK_COLUMNS)])
    md: list[str] = []
    for run in runs:
        md += [f"## {run.info.id}", "", blocks_summary(run), ""]
        rows = block_rows(run)
        if rows:
            md += ["| " + " | ".join(HEADINGS) + " |", "|" + "---|" * len(HEADINGS)]
            md += ["| " + " | ".join(_cell(k, b.get(k)) for k in BLOCK_COLUMNS) + " |" for b in rows]
            md.append("")
    p_md = outdir / "blocks.md"
    p_md.write_text("\n".join(md), encoding="utf-8")
    return [p_csv, p_md]


def blocks_html(runs: Sequence[RecordedRun]) -> str:
    """The HTML section of the report: per run its summary line and its block table."""
    out = ["<h2>NC blocks</h2>"]
    th = "".join(f"<th>{html.escape(h)}</th>" for h in HEADINGS)
    for run in runs:
        out.append(f"<h3>{html.escape(run.info.id)}</h3><p>{html.escape(blocks_summary(run))}</p>")
        rows = block_rows(run)
        if rows:
            trs = "".join("<tr class='st-" + html.escape(str(b.get("status"))) + "'>"
                          + "".join(f"<td>{html.escape(_cell(k, b.get(k)))}</td>" for k in BLOCK_COLUMNS)
                          + "</tr>" for b in rows)  # fmt: skip
            out.append(f"<table><tr>{th}</tr>{trs}</table>")
    return "".join(out)
