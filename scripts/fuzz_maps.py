"""Run the reader and planner fuzz suites long: fresh random examples, round after round.

Each round runs ``tests/test_fuzz_maps.py`` (grid maps), ``tests/test_pointcloud_fuzz.py``
(point clouds and OctoMap) and ``tests/test_fuzz_plan.py`` (``plan()``) under
pytest with ``FORESTNAV_FUZZ_RANDOM=1`` (new examples, not the suite's fixed ones),
``FORESTNAV_FUZZ_EXAMPLES=--examples`` per test and a new ``--hypothesis-seed``.
It stops at the first failing round (printing pytest's report and the seed that
reproduces it) or when ``--minutes`` or ``--rounds`` are spent, then prints the
rounds run, the examples per reader and in total, and the elapsed time.
Exit code 0 when every round passed, 1 on a failure.

Usage: ``python scripts/fuzz_maps.py [--examples 5000] [--minutes 30] [--rounds 0] [-k EXPR]``
"""

from __future__ import annotations

import argparse
import os
import random
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUITES = [
    ROOT / "tests" / "test_fuzz_maps.py",
    ROOT / "tests" / "test_pointcloud_fuzz.py",
    ROOT / "tests" / "test_fuzz_plan.py",
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=5000, help="examples per test and round")
    ap.add_argument("--minutes", type=float, default=30.0, help="time budget (default 30)")
    ap.add_argument("--rounds", type=int, default=0, help="stop after N rounds (0: time only)")
    ap.add_argument("-k", default="", help="pytest -k expression: a subset of the readers")
    ap.add_argument("--seed", type=int, default=None, help="first round's seed (default random)")
    args = ap.parse_args(argv)
    if args.examples < 1 or args.minutes <= 0 or args.rounds < 0:
        ap.error("--examples must be >= 1, --minutes > 0 and --rounds >= 0")
    env = dict(os.environ, FORESTNAV_FUZZ_RANDOM="1", FORESTNAV_FUZZ_EXAMPLES=str(args.examples))
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**31)
    t0 = time.monotonic()
    rounds = examples = 0
    while True:
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *map(str, SUITES)]
        cmd += [f"--hypothesis-seed={seed}"] + (["-k", args.k] if args.k else [])
        run = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        rounds += 1
        last = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else ""
        print(f"round {rounds}: seed {seed}: {last}", flush=True)
        passed = re.search(r"(\d+) passed", last)
        examples += args.examples * int(passed.group(1)) if passed else 0
        if run.returncode != 0:
            print(run.stdout[-20000:], run.stderr[-5000:], sep="\n")
            print(f"FAILED in round {rounds}; reproduce with:")
            print(
                f"  FORESTNAV_FUZZ_RANDOM=1 FORESTNAV_FUZZ_EXAMPLES={args.examples} "
                f"pytest {' '.join(str(x.relative_to(ROOT)) for x in SUITES)} "
                f"--hypothesis-seed={seed}"
            )
            break
        seed = (seed * 1103515245 + 12345) % 2**31
        elapsed = time.monotonic() - t0
        if (args.rounds and rounds >= args.rounds) or elapsed / 60 >= args.minutes:
            break
    elapsed = time.monotonic() - t0
    print(
        f"{rounds} round(s) of {args.examples} examples per test: {examples} examples of "
        f"passing tests in {elapsed / 60:.1f} min"
    )
    return 0 if run.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
