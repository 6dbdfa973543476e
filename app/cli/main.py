"""The ``millforce`` command: the parser of every subcommand and the entry point.

Pluggable: every module named in ``COMMAND_MODULES`` has ``add_parser(subparsers)``, which adds its
subcommands (each with a ``description`` and a ``help`` for every option) and sets ``func``
(``args -> exit code``) with ``set_defaults``. Keep heavy imports inside ``func`` so that
``millforce --help`` stays fast.

Exit codes: 0 success; 2 bad flags or input (one line on stderr naming the flag), and ``millforce``
with no command (it prints the help on stdout); 141 (128 + SIGPIPE, what a shell shows for a program a
closed pipe ended) when stdout is closed early, as in ``millforce simulate demo | head -1``, quietly;
others as the command documents.
"""

from __future__ import annotations

import importlib
import os
import sys

from app import version
from app.cli.options import EXIT_USAGE, Parser

EXIT_PIPE = 141  # 128 + SIGPIPE

#: Modules that add subcommands; to add one, append its dotted name.
COMMAND_MODULES: list[str] = [
    "app.cli.serve",  # serve
    "app.cli.simulate",  # simulate, scenarios
    "app.cli.runs",  # session, record, runs, report, sweep
    "app.cli.lobes",  # lobes
    "app.cli.nc",  # nc show, nc export
    "app.cli.calibrate",  # calibrate
    "app.cli.plan",  # plan
    "app.cli.tools",  # tools
    "app.cli.bench",  # bench
    "app.integrations.cli",  # serve --opcua/--metrics, sweep/bench --scheduler, runs export (after the above)
]


def build_parser() -> Parser:
    parser = Parser(prog="millforce",
                    description="Adaptive cutting-force control on a simulated milling machine.",
                    epilog="'millforce COMMAND --help' describes a command. Runs are kept in --runs-dir, "
                    "else $MILLFORCE_RUNS, else ./runs in the working directory.")  # fmt: skip
    parser.add_argument("--version", action="version", version=f"millforce {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``millforce`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a pipe closed early fails here rather than at the interpreter's exit
    except BrokenPipeError:
        # the reader is gone: nothing more can be said; point stdout at /dev/null so that the
        # interpreter's own flush at exit does not raise a second time
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_PIPE
    return code
