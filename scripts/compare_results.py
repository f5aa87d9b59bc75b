"""Compare two ``forestnav reproduce`` output folders: every CSV figure except times.

    python scripts/compare_results.py OLD_DIR NEW_DIR

Rows are matched by their identifying columns (experiment, map, size, seed,
stage, planner, pair) and their order within them; every other column except
wall times and the ``params`` text must be equal (floats to ``--rtol``,
default 0: exactly). A column empty in the old run and filled in the new one
(a value recorded now that was not before) is counted apart, not as a
difference. Prints the differences and exits 1 when there are any.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

KEY = ("experiment", "map", "size", "seed", "stage", "planner", "pair")
SKIP = {"time_s", "search_time_s", "params"}


def _rows(path: Path) -> dict[tuple[str, ...], dict[str, str]]:
    with open(path, newline="") as fh:
        out: dict[tuple[str, ...], dict[str, str]] = {}
        for r in csv.DictReader(fh):
            k = tuple(r.get(c, "") for c in KEY)
            n = 0
            while (*k, str(n)) in out:
                n += 1
            out[(*k, str(n))] = r
        return out


def _same(a: str, b: str, rtol: float) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    if math.isnan(x) and math.isnan(y):
        return True
    return math.isclose(x, y, rel_tol=rtol, abs_tol=0.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rtol", type=float, default=0.0)
    args = ap.parse_args()
    bad = 0
    for old in sorted(args.old.glob("*.csv")):
        new = args.new / old.name
        if not new.exists():
            print(f"{old.name}: missing in {args.new}")
            bad += 1
            continue
        a, b = _rows(old), _rows(new)
        if a.keys() != b.keys():
            print(
                f"{old.name}: rows differ ({len(a)} vs {len(b)}; "
                f"{len(a.keys() - b.keys())} only in old, {len(b.keys() - a.keys())} only in new)"
            )
            bad += 1
        diffs = filled = 0
        for k in sorted(a.keys() & b.keys()):
            for col, v in a[k].items():
                if col in SKIP or col not in b[k]:
                    continue
                if v == "" and b[k][col] != "":
                    filled += 1
                    continue
                if not _same(v, b[k][col], args.rtol):
                    if diffs < 10:
                        print(f"{old.name} {k[:7]} {col}: {v} -> {b[k][col]}")
                    diffs += 1
        print(f"{old.name}: {len(a)} rows, {diffs} differing values, {filled} newly recorded")
        bad += diffs
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
