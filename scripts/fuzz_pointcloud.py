"""Run the point-cloud reader fuzz suite long: many random examples per reader.

``tests/test_pointcloud_fuzz.py`` runs a fixed, derandomised set of examples in
the normal test run; this script runs it with ``FORESTNAV_FUZZ_EXAMPLES`` examples
per reader and test, drawn afresh (``FORESTNAV_FUZZ_RANDOM=1``), and stops at the
first input that neither loads nor raises a ForestnavError (mutated OctoMaps are
also ingested on the tree's own voxels: a map at the tree's resolution, or one
line). Hypothesis then prints the shrunk failing bytes. ``scripts/fuzz_maps.py``
runs this suite too, with the map suites, within a time budget.

Run ``.venv/bin/python scripts/fuzz_pointcloud.py [--examples N] [-k EXPR]``
(``-k`` selects readers, e.g. ``-k "las or pcd"``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=5000, help="examples per test (5000)")
    ap.add_argument("-k", dest="select", default=None, help="pytest -k expression")
    args = ap.parse_args(argv)
    if args.examples < 1:
        ap.error("--examples must be >= 1")
    root = Path(__file__).resolve().parent.parent
    env = dict(os.environ, FORESTNAV_FUZZ_EXAMPLES=str(args.examples), FORESTNAV_FUZZ_RANDOM="1")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "--tb=short", "-p", "no:cacheprovider"]
    cmd.append(str(root / "tests" / "test_pointcloud_fuzz.py"))
    if args.select:
        cmd += ["-k", args.select]
    return subprocess.call(cmd, cwd=root, env=env)


if __name__ == "__main__":
    raise SystemExit(main())
