"""``millforce tools``: how far each tool has worn, from the records beside the recorded runs
(app.runs.tools; plugged into :mod:`app.cli.main`).

    millforce tools [--runs-dir DIR] [--json] [--forget TOOL]

One row per tool: its id, material, cut length (mm of feed path in the material over every run), the
force its first cut learned (N), the latest and the largest force growth at that cut's conditions (%),
the level (learning, ok, warning, alarm), the runs that cut with it and when the record was written.
``--forget TOOL``: a new tool in its place — its record goes, its next cut learns anew (while a live
server cuts with that tool, it writes the record again: forget it there between runs). Exit codes: 0
success, 2 bad flags (a tool id that is not one), 3 a tool without a record or an unreadable file.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from app.cli.options import EXIT_ERROR, EXIT_OK, add_runs_dir_flag, fail


def cmd_tools(args: argparse.Namespace) -> int:
    from app.runs.report import format_value
    from app.runs.tools import ToolStore
    from controller.process.tool_record import ToolRecordError

    store = ToolStore(args.runs_dir)
    if args.forget is not None:
        try:
            gone = store.forget(args.forget)
        except ToolRecordError as exc:
            return fail("tools", f"--forget: {exc}")
        except (OSError, ValueError) as exc:
            return fail("tools", f"{store.path}: {exc}", EXIT_ERROR)
        if not gone:
            return fail("tools", f"--forget: no record of tool {args.forget!r} in {store.path}", EXIT_ERROR)
        print(f"tool {args.forget} forgotten: its next cut learns anew ({store.path})")
        return EXIT_OK
    try:
        tools = store.entries()
    except (OSError, ValueError) as exc:
        return fail("tools", f"{store.path}: {exc}", EXIT_ERROR)
    if args.json:
        print(json.dumps(tools, indent=2, ensure_ascii=False))
        return EXIT_OK
    if not tools:
        print(f"no tool records in {store.path}")
        return EXIT_OK
    cols = ["tool", "material", "cut_mm", "learned_n", "growth_pct", "max_pct", "level", "runs", "updated"]
    rows = [[t["tool"], t["material"], t["cut_length_mm"], (t["reference"] or {}).get("force_n"),
             t["growth_pct"], t["max_growth_pct"], t["level"], t["runs"], (t["updated_at"] or "")[:19]]
            for t in tools]  # fmt: skip
    cells = [cols, *[[_cell(v, format_value) for v in row] for row in rows]]
    widths = [max(len(c[i]) for c in cells) for i in range(len(cols))]
    for c in cells:
        print("  ".join(s.ljust(w) for s, w in zip(c, widths, strict=True)).rstrip())
    print(f"{len(tools)} tool{'' if len(tools) == 1 else 's'} in {store.path}")
    return EXIT_OK


def _cell(v: Any, format_value: Any) -> str:
    if isinstance(v, float):
        return f"{v:.1f}" if abs(v) >= 100 else f"{v:.2f}"
    return str(format_value(v, missing="-"))


def add_parser(subparsers: Any) -> None:
    """Register ``tools`` on the ``millforce`` command."""
    p = subparsers.add_parser("tools", help="how far each tool has worn (its wear records)",
                              description="List the tool records of the runs directory: cut length, the "
                              "force the first cut learned, the force growth at its conditions and the "
                              "wear level, per tool (docs/tool-wear.md).")  # fmt: skip
    add_runs_dir_flag(p)
    p.add_argument("--json", action="store_true", help="JSON instead of a table")
    p.add_argument("--forget", metavar="TOOL", help="remove the record of TOOL (a new tool in its place)")
    p.set_defaults(func=cmd_tools)
