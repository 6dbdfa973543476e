"""The ``millforce`` command: the parser of every subcommand and the entry point.

Pluggable: every module named in ``COMMAND_MODULES`` has ``add_parser(subparsers)``, which adds its
subcommands and sets ``func`` (``args -> exit code``) with ``set_defaults``. Keep heavy imports inside
``func`` so that ``millforce --help`` stays fast. Exit codes: 0 success, 2 bad flags or input (one
line on stderr naming the flag), others as the command documents.
"""

from __future__ import annotations

import importlib

from app import version
from app.cli.options import Parser

#: Modules that add subcommands; to add one, append its dotted name.
COMMAND_MODULES: list[str] = [
    "app.cli.serve",  # serve
    "app.cli.simulate",  # simulate, scenarios
    "app.cli.runs",  # session, record, runs, report, sweep
]


def build_parser() -> Parser:
    parser = Parser(prog="millforce",
                    description="Adaptive cutting-force control on a simulated milling machine.")
    parser.add_argument("--version", action="version", version=f"millforce {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``millforce`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))
