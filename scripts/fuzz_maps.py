"""Run the reader and planner fuzz suites long: fresh random examples, round after round.

Each round runs ``tests/test_fuzz_maps.py`` (grid maps, the grid and voxel maps
forestnav writes with their ground rasters damaged or pointed at hostile paths,
scen files naming several maps), ``tests/test_pointcloud_fuzz.py`` (point clouds,
OctoMap files read and ingested on their own voxels) and ``tests/test_fuzz_plan.py``
(``plan()``) under pytest with ``FORESTNAV_FUZZ_RANDOM=1`` (new examples, not the
suite's fixed ones), ``FORESTNAV_FUZZ_EXAMPLES=--examples`` per test and a new
``--hypothesis-seed``. It stops at the first failing round (printing pytest's
report and the seed that reproduces it), after ``--rounds`` rounds, or at the
``--minutes`` budget: a round still running then is stopped (its process group
ended) so that the script returns within the budget, and its examples are not
counted. It prints the rounds run, the examples of passing tests in complete
rounds, and the elapsed time. Exit code 0 when no round failed, 1 on a failure.

Usage: ``python scripts/fuzz_maps.py [--examples 5000] [--minutes 30] [--rounds 0] [-k EXPR]``
"""

from __future__ import annotations

import argparse
import os
import random
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUITES = [
    ROOT / "tests" / "test_fuzz_maps.py",
    ROOT / "tests" / "test_pointcloud_fuzz.py",
    ROOT / "tests" / "test_fuzz_plan.py",
]

#: seconds kept in hand at the budget's end: a stopped round's process group gets
#: this long to exit after SIGTERM before SIGKILL, and the script to report
GRACE_S = 5.0


@dataclass
class Round:
    """What one pytest run gave: its exit code (``None``: stopped at the budget) and output."""

    returncode: int | None
    stdout: str
    stderr: str


def run_round(
    cmd: list[str], env: dict[str, str], budget_s: float, grace_s: float = GRACE_S
) -> Round:
    """Run ``cmd`` in its own process group for at most ``budget_s`` seconds.

    Past the budget the group gets SIGTERM, then SIGKILL after ``grace_s``
    seconds, and the round comes back with ``returncode`` ``None``.
    """
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group: the budget ends pytest and its children
    )
    try:
        out, err = proc.communicate(timeout=max(budget_s, 0.0))
        return Round(proc.returncode, out, err)
    except subprocess.TimeoutExpired:
        pass
    out, err = "", ""
    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            out, err = proc.communicate(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
        # the leader is gone; its children may still be ending (or ignore SIGTERM)
        if _group_ended(proc.pid, grace_s if sig == signal.SIGTERM else 5.0):
            break
    return Round(None, out or "", err or "")


def _group_ended(pgid: int, wait_s: float) -> bool:
    """Wait up to ``wait_s`` seconds for every process of group ``pgid`` to end."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            os.killpg(pgid, 0)  # any member left (zombies count until reaped)
        except ProcessLookupError:
            return True
        if _only_zombies(pgid) or time.monotonic() >= deadline:
            return _only_zombies(pgid)
        time.sleep(0.02)


def _only_zombies(pgid: int) -> bool:
    """True when every process left in group ``pgid`` has exited (zombies, Linux /proc)."""
    proc = Path("/proc")
    if not proc.is_dir():  # pragma: no cover - not Linux: trust the signal
        return False
    for d in proc.iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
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
    grace = min(GRACE_S, 6.0 * args.minutes)  # at most a tenth of the budget
    deadline = t0 + 60.0 * args.minutes - grace
    rounds = examples = 0
    failed = False
    while True:
        budget = deadline - time.monotonic()
        if budget <= 0:
            break
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *map(str, SUITES)]
        cmd += [f"--hypothesis-seed={seed}"] + (["-k", args.k] if args.k else [])
        run = run_round(cmd, env, budget, grace)
        if run.returncode is None:
            print(
                f"round {rounds + 1}: seed {seed}: stopped at the {args.minutes:g}-minute budget "
                "(its examples are not counted)",
                flush=True,
            )
            break
        rounds += 1
        last = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else ""
        print(f"round {rounds}: seed {seed}: {last}", flush=True)
        passed = re.search(r"(\d+) passed", last)
        examples += args.examples * int(passed.group(1)) if passed else 0
        if run.returncode != 0:
            failed = True
            print(run.stdout[-20000:], run.stderr[-5000:], sep="\n")
            print(f"FAILED in round {rounds}; reproduce with:")
            print(
                f"  FORESTNAV_FUZZ_RANDOM=1 FORESTNAV_FUZZ_EXAMPLES={args.examples} "
                f"pytest {' '.join(str(x.relative_to(ROOT)) for x in SUITES)} "
                f"--hypothesis-seed={seed}"
            )
            break
        seed = (seed * 1103515245 + 12345) % 2**31
        if args.rounds and rounds >= args.rounds:
            break
    elapsed = time.monotonic() - t0
    print(
        f"{rounds} complete round(s) of {args.examples} examples per test: {examples} examples "
        f"of passing tests in {elapsed / 60:.1f} min"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
