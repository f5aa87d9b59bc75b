"""``forestnav reproduce``: the command-line face of :func:`forestnav.reproduce.reproduce`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from forestnav.batch.campaign import MAX_REPEATS
from forestnav.errors import InvalidParameterError
from forestnav.reproduce.runner import EXPERIMENTS, reproduce


def add_reproduce_parser(sub: Any) -> None:
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's experiments (Tables 1-3) and the 3D comparison (Table 4)",
        description="Run the paper's experiments; write CSV, figures, report.md and summary.json.",
    )
    p.add_argument("experiment", choices=[*EXPERIMENTS, "all"], help="which experiment")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--quick", action="store_true", help="a small run that finishes in seconds")
    p.add_argument(
        "--cloud",
        help="point cloud for table3 (default: the shared plantation plot, then the TLS plot)",
    )
    p.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="timed repeats per run, the median is kept (default 3)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="run on a local Dask cluster of N worker processes (0: this process), into the "
        "store; an interrupted run resumes",
    )
    engine.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask scheduler"
    )
    p.add_argument(
        "--store",
        metavar="STORE.sqlite",
        help="results store of the runs (default OUT/runs.sqlite with --workers/--scheduler)",
    )


def run_reproduce(args: argparse.Namespace) -> int:
    if not 1 <= args.repeats <= MAX_REPEATS:
        raise InvalidParameterError(
            f"--repeats must be in [1, {MAX_REPEATS}] (timed repeats, the median is kept), "
            f"got {args.repeats}"
        )
    if args.workers is not None and args.workers < 0:
        raise InvalidParameterError(f"--workers must be >= 0, got {args.workers}")
    if args.workers or args.scheduler:
        # Dask: an optional extra (forestnav[dask])
        from forestnav.batch.dask_engine import quiet_logs, require_dask

        require_dask()
        quiet_logs()
    doc = reproduce(
        args.experiment,
        args.out,
        quick=args.quick,
        cloud=args.cloud,
        repeats=args.repeats,
        progress=not args.no_progress,
        log=lambda m: print(m, file=sys.stderr),
        workers=args.workers,
        scheduler=args.scheduler,
        store=args.store,
    )
    _print(doc)
    print(f"report: {args.out}/report.md  summary: {args.out}/summary.json")
    return 0


def _print(doc: dict[str, Any]) -> None:
    if "table1" in doc:
        s = doc["table1"]["selected"]
        print(
            f"table1: selected a={s['a']:g} b={s['b']:g} k={s['k']:g} "
            f"(length/optimal {s['rel_length']:.4f})"
        )
    if "table2" in doc:
        r = doc["table2"]["reduction_pct"]["opt1+2+3"]
        p = doc["table2"]["paper_reduction_pct"]
        print(
            "table2: opt1+2+3 vs A*  "
            + "  ".join(
                f"{k} {r[k]:.1f}% (paper {p[k]:.1f}%)"
                for k in ("nodes", "time", "length", "total_turning_angle")
            )
        )
        print(f"table2: collisions {doc['table2']['collisions']}")
    for site in doc.get("table3", {}).get("sites", []):
        for i, p in enumerate(site["pairs"]):
            res = p["results"]
            print(
                f"table3 {site['key']} pair {i + 1}: "
                + "  ".join(
                    f"{n} {r['length']:.1f}/{r['total_turning_angle_deg']:.0f}deg"
                    for n, r in res.items()
                    if r["length"] == r["length"]
                )
            )
    if "table4" in doc:
        for mp, entries in doc["table4"]["maps"].items():
            print(
                f"table4 {mp}: "
                + "  ".join(
                    f"{k} {e['length_m']:.1f}m/{e['collisions']}coll"
                    for k, e in entries.items()
                    if k.endswith(":improved")
                )
            )
