"""Shared machinery of the experiments: their context, progress and grouping of rows.

The rows themselves (one run -> one typed CSV row, CSV in and out) are
:mod:`forestnav.batch.rows`, whose names are also available from here.

Experiments write data (CSV rows, path files); figures and reports read those
files and never re-run a planner.
"""

from __future__ import annotations

import math
import statistics
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forestnav.batch.rows import COLUMNS, format_row, read_rows, run_row, write_rows
from forestnav.batch.spec import run_specs
from forestnav.fileio import write_json

__all__ = [
    "COLUMNS",
    "Progress",
    "format_row",
    "mean",
    "read_rows",
    "run_row",
    "write_json",
    "write_rows",
]


def mean(values: Iterable[Any]) -> float:
    """Mean of the non-None values (NaN when there are none)."""
    v = [float(x) for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return statistics.fmean(v) if v else math.nan


class Progress:
    """A tqdm progress bar when stderr is a terminal (and tqdm is installed), else silent."""

    def __init__(self, total: int, desc: str, enabled: bool = True) -> None:
        self._bar: Any = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover
                return
            self._bar = tqdm(total=total, desc=desc, unit="run", leave=False)

    def update(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class Context:
    """Options shared by the experiments."""

    out: Path
    quick: bool = False
    progress: bool = True
    repeats: int = 3
    log: Callable[[str], None] = print
    #: runs a list of specs into a CSV, like :func:`~forestnav.batch.spec.run_specs`
    #: (the default); :class:`~forestnav.reproduce.engine.StoreRunner` runs them on an
    #: engine into a results store and writes the CSV from the store
    runner: Callable[..., list[dict[str, Any]]] | None = None

    def run_specs(
        self, specs: Any, csv_path: Path, columns: Iterable[str] = COLUMNS, **kw: Any
    ) -> list[dict[str, Any]]:
        """Run ``specs`` into ``csv_path`` (with ``columns``) with this context's runner."""
        runner = self.runner or run_specs
        return runner(specs, csv_path, columns, **kw)


def group(
    rows: Sequence[dict[str, Any]], *keys: str
) -> Iterator[tuple[tuple[Any, ...], list[dict[str, Any]]]]:
    """Group rows by the values of ``keys`` (in first-seen order)."""
    out: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    yield from out.items()
