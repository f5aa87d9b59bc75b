"""What every ``forestnav`` subcommand shares: exit codes, one-line errors, value parsers."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from forestnav.errors import ForestnavError, InvalidParameterError
from forestnav.limits import parse_size, set_memory_limit

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_NO_PATH",
    "EXIT_OK",
    "Parser",
    "UsageError",
    "check_output",
    "error_text",
    "join_negative_values",
    "parse_sets",
    "parse_xy",
    "report_error",
]

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT = 0, 1, 2


class UsageError(ForestnavError):
    """A malformed command-line value."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> Any:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def join_negative_values(argv: Sequence[str], options: frozenset[str]) -> list[str]:
    """``["--start", "-0.2,0.5"]`` -> ``["--start=-0.2,0.5"]`` for the options that take numbers.

    argparse reads a value that starts with ``-`` and is not a plain negative
    number (``-33.9,151.2``) as an option, so ``--geo-origin -33.9,151.2`` would
    fail with "expected one argument"; joining the pair keeps both spellings working.

    >>> join_negative_values(["m.yaml", "--start", "-1,2", "--json"], frozenset({"--start"}))
    ['m.yaml', '--start=-1,2', '--json']
    """
    out: list[str] = []
    i = 0
    args = list(argv)
    while i < len(args):
        a = args[i]
        nxt = args[i + 1] if i + 1 < len(args) else None
        if a in options and nxt is not None and nxt.startswith("-") and _numeric(nxt):
            out.append(f"{a}={nxt}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def _numeric(text: str) -> bool:
    """True for ``-1,2``, ``-0.5:3``, ``-1e3``: numbers joined by , or : (one leading minus)."""
    for part in text.replace(":", ",").split(","):
        try:
            float(part)
        except ValueError:
            return False
    return True


def parse_xy(text: str, what: str, dims: int = 2) -> tuple[float, ...]:
    """Parse ``X,Y`` (``dims`` numbers) with a one-line error."""
    parts = text.replace(" ", "").split(",")
    names = "X,Y" if dims == 2 else "X,Y,Z"
    count = {2: "two", 3: "three"}.get(dims, str(dims))
    try:
        if len(parts) != dims:
            raise ValueError
        values = tuple(float(v) for v in parts)
    except ValueError:
        raise UsageError(f"{what} must be {names} ({count} numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"{what} must be finite numbers, got {text!r}")
    return values


def parse_sets(items: Sequence[str] | None) -> dict[str, str]:
    """``KEY=VALUE`` strings to a dict (values are parsed later by the planner's config)."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def check_output(path: str, suffixes: tuple[str, ...], option: str) -> Path:
    """``path`` as an output of ``option``: its suffix one of ``suffixes``, its folder there."""
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise InvalidParameterError(f"{option} must end in {' or '.join(suffixes)}, got {p.name}")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidParameterError(f"{option}: folder {folder} does not exist")
    return p


def error_text(exc: ForestnavError, flags: dict[str, str] | None = None) -> str:
    """The one line of ``exc``, its ``field`` told in its command-line spelling from ``flags``."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    for field in (getattr(exc, "field", None), *getattr(exc, "also", ())):
        if flags and field in flags:
            text = re.sub(rf"(parameter )?\b{re.escape(field)}\b", flags[field], text)
    return text


def report_error(command: str, exc: BaseException, flags: dict[str, str] | None = None) -> int:
    """Print one line for ``exc`` on stderr; return exit code 2.

    A :class:`~forestnav.errors.ForestnavError` whose ``field`` has a command-line
    spelling in ``flags`` is told in that spelling (``altitude_m`` -> ``--altitude``).
    """
    if isinstance(exc, ForestnavError):
        text = error_text(exc, flags)
    elif isinstance(exc, OSError):
        where = f": {exc.filename}" if exc.filename else ""
        text = f"{exc.strerror or exc}{where}"
    else:  # pragma: no cover - callers pass only the two kinds above
        text = str(exc)
    print(f"forestnav {command}: error: {text}", file=sys.stderr)
    return EXIT_BAD_INPUT


def add_max_memory(p: argparse.ArgumentParser) -> None:
    """The ``--max-memory SIZE`` option of the commands that allocate by the input's size."""
    p.add_argument(
        "--max-memory",
        metavar="SIZE",
        help="refuse any allocation above SIZE (e.g. 4G, 512M; default: FORESTNAV_MAX_MEMORY, "
        "else half the available memory)",
    )


def apply_max_memory(args: argparse.Namespace) -> None:
    """Set the memory limit from ``--max-memory`` when it was given."""
    if getattr(args, "max_memory", None) is not None:
        set_memory_limit(parse_size(args.max_memory))
