"""What every command shares: exit codes, the parser with one-line errors, the ``--set`` flag and its
parser, the ``--runs-dir`` flag, the ``--controller`` flag and what it names, and the parsers of ports and
speeds."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Collection
from typing import Any, NoReturn

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_ERROR = 0, 1, 2, 3


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage dump) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def fail(cmd: str, message: str, code: int = EXIT_USAGE) -> int:
    """Print one line naming the problem; returns ``code`` (default: the usage exit code)."""
    print(f"millforce {cmd}: error: {message}", file=sys.stderr)
    return code


def add_set_flag(p: argparse.ArgumentParser) -> None:
    """The ``--set KEY=VALUE`` flag (repeatable) of every command that takes tunable overrides."""
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="tunable override, e.g. lam=0.99 or theta0=[0.1,0.1,10,10] (repeatable)")  # fmt: skip


def add_runs_dir_flag(p: argparse.ArgumentParser) -> None:
    """The ``--runs-dir`` flag of every command that reads or writes recorded runs."""
    p.add_argument(
        "--runs-dir",
        metavar="DIR",
        default=None,
        help="runs directory (default: $MILLFORCE_RUNS, else ./runs in the working directory)",
    )


CONTROLLER_HELP = ("a built-in (robust, paper, fixed, off), an installed plugin's name, or a plugin's "
                   "module path package.module:Class (imported; docs/controllers.md)")  # fmt: skip


def add_controller_flag(p: argparse.ArgumentParser, default: str) -> None:
    """The ``--controller`` flag: a controller's name or a plugin's module path (:func:`resolve_flag`)."""
    p.add_argument("--controller", metavar="NAME", default=None,
                   help=f"controller: {CONTROLLER_HELP}; default {default}")  # fmt: skip


def resolve_flag(flag: str, text: str) -> str:
    """The name of the controller ``text`` names: a known name, or a module path, which is imported and
    registered (controller.run.registry.resolve_controller). ValueError naming ``flag`` and why not."""
    from controller import TuningError
    from controller.run.registry import ControllerLoadError, resolve_controller

    try:
        return resolve_controller(text)
    except TuningError as exc:
        raise ValueError(f"{flag}: must be {exc.allowed}") from None
    except ControllerLoadError as exc:
        raise ValueError(f"{flag}: {exc}") from None


def parse_set(items: list[str] | None, own: Collection[str] = ()) -> dict[str, Any]:
    """KEY=VALUE pairs: numbers, or JSON for lists (theta0=[0.1,0.1,10,10]); the keys are tunables, or
    ``own`` (the controller's own tunables). ValueError names the item."""
    from controller.control.tuning import ALIASES, field_names

    out: dict[str, Any] = {}
    known = [*field_names(), *own]
    for item in items or []:
        key, sep, text = item.partition("=")
        key = ALIASES.get(key.strip(), key.strip())  # a deprecated name stands for its current one
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        if key not in known:
            raise ValueError(f"--set {key}: unknown tunable; known: {', '.join(known)}")
        text = text.strip()
        value: Any
        try:
            value = int(text)
        except ValueError:
            try:
                value = float(text)
            except ValueError:
                try:
                    value = json.loads(text)
                except json.JSONDecodeError:
                    raise ValueError(f"--set {key}: {text!r} is not a number or a JSON list") from None
        out[key] = value
    return out


def parse_speed(text: str) -> float | None:
    """'1', '0.5', … in [0.1, 10], or 'max' / 'none' for as fast as possible."""
    from app.live.loop import SPEED_RANGE

    if text.strip().lower() in ("max", "none", "asap"):
        return None
    lo, hi = SPEED_RANGE
    try:
        v = float(text)
    except ValueError:
        msg = f"must be a number in [{lo:g}, {hi:g}] or 'max', got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise argparse.ArgumentTypeError(f"must lie in [{lo:g}, {hi:g}] (or 'max'), got {text}")
    return v


def parse_port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a port number in [0, 65535], got {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number in [0, 65535], got {v}")
    return v


def number(lo: float, hi: float, *, integer: bool = False, open_lo: bool = True) -> Any:
    """An argparse type: a number in (lo, hi] ([lo, hi] with open_lo False), whole if ``integer``."""
    shown = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
    what = "a whole number" if integer else "a number"

    def parse(text: str) -> float | int:
        try:
            v: float | int = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what} in {shown}, got {text!r}") from None
        if not (math.isfinite(v) and (lo < v if open_lo else lo <= v) and v <= hi):
            raise argparse.ArgumentTypeError(f"must lie in {shown}, got {text}")
        return v

    parse.__name__ = what
    return parse
