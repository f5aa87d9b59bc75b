"""``forestnav batch``: a campaign on Dask into a resumable SQLite store; its summary and plot.

::

    forestnav batch SPEC.yaml --store STORE.sqlite [--workers N | --scheduler ADDR] [--json]
    forestnav batch --summary STORE.sqlite [--csv OUT.csv] [--html OUT.html] [--map NAME]
    forestnav batch --plot STORE.sqlite OUT.png|OUT.pdf [--map NAME]

A thin layer over :mod:`forestnav.batch`; Dask is imported only to run a campaign
with workers (``--workers 0`` runs it in this process).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from forestnav.batch import (
    SerialExecutor,
    Store,
    format_summary,
    load_campaign,
    plot_store,
    run_batch,
    summarize,
)
from forestnav.batch.report import summary_html
from forestnav.batch.summary import by_map, select_maps, summary_csv
from forestnav.batch.tasks import ERROR
from forestnav.cli.common import EXIT_OK, UsageError
from forestnav.errors import ForestnavError
from forestnav.fileio import OutputSet
from forestnav.reproduce.common import Progress

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Add ``batch`` to an argparse ``add_subparsers()`` object."""
    p = sub.add_parser(
        "batch",
        help="run a campaign (scenarios x planners) on Dask into a SQLite store",
        description=(
            "Run every query of a campaign spec with every planner configuration on a Dask "
            "cluster; each finished run is committed to the store at once, and a rerun skips "
            "the runs already stored. --summary and --plot read a store."
        ),
    )
    p.add_argument("spec", nargs="?", metavar="SPEC.yaml", help="campaign spec (YAML)")
    p.add_argument("--store", metavar="STORE.sqlite", help="results store (created if missing)")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local Dask cluster of N worker processes (default: the cores; 0: in this process)",
    )
    engine.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler's address"
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        metavar="S",
        help="with --scheduler: seconds to reach it, for its answer and for a first worker "
        "(default: Dask's distributed.comm.timeouts.connect, 30 s)",
    )
    p.add_argument("--chunk", type=int, metavar="N", help="runs per task (default: automatic)")
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run again the stored runs whose status is error",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--summary", metavar="STORE.sqlite", help="print the per-map, per-planner table")
    p.add_argument("--csv", metavar="OUT.csv", help="with --summary: also write it as CSV")
    p.add_argument(
        "--html",
        metavar="OUT.html",
        help="with --summary: also write one self-contained page (per map the table and a "
        "box plot per metric and planner, like OMPL's Planner Arena)",
    )
    p.add_argument(
        "--plot",
        nargs=2,
        metavar=("STORE.sqlite", "OUT.png"),
        help="draw, per map, the outcomes and the distributions of time, length, turning and "
        "clearance per planner: OUT.png for one map, OUT-<map>.png for each of several; a .pdf "
        "has one page per map",
    )
    p.add_argument(
        "--map",
        action="append",
        metavar="NAME",
        help="with --summary or --plot: only this map (its name in the summary; repeatable)",
    )


def _progress(total: int, enabled: bool) -> Any:
    return Progress(total, "batch", enabled)


def _check_figure(path: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in (".png", ".pdf"):
        raise UsageError(f"--plot writes a .png or .pdf file, got {p.name}")
    return p


def _reading(args: argparse.Namespace) -> int:
    if args.summary:
        with Store(args.summary, create=False) as store:
            groups = select_maps(by_map(store.iter_rows()), args.map)
            experiments = store.experiments()
        summary = summarize(r for g in groups for rs in g.configs.values() for r in rs)
        with OutputSet() as files:  # the CSV and the page: both, or neither
            if args.csv:
                files.write_bytes(args.csv, summary_csv(summary).encode())
            if args.html:
                page = summary_html(groups, experiments, title=Path(args.summary).name)
                files.write_bytes(args.html, page.encode())
            files.commit()
        if args.json:
            print(json.dumps(summary))
        else:
            print(format_summary(summary))
        return EXIT_OK
    out = _check_figure(args.plot[1])
    with Store(args.plot[0], create=False) as store:
        written = plot_store(store, out, maps=args.map)
    if args.json:
        print(json.dumps({"wrote": [str(w) for w in written]}))
    else:
        for w in written:
            print(f"wrote {w}")
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    """Run ``forestnav batch`` for parsed ``args``; returns the exit code."""
    if args.csv and not args.summary:
        raise UsageError("--csv goes with --summary")
    if args.html and not args.summary:
        raise UsageError("--html goes with --summary")
    modes = sum(bool(v) for v in (args.spec, args.summary, args.plot))
    if modes != 1:
        raise UsageError(
            "give one of SPEC.yaml (with --store), --summary STORE or --plot STORE PNG"
        )
    if args.html and Path(args.html).suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--html writes an .html file, got {Path(args.html).name}")
    if args.map and args.spec:
        raise UsageError("--map goes with --summary or --plot")
    if not args.spec:
        return _reading(args)
    if not args.store:
        raise UsageError("a campaign needs --store STORE.sqlite")
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers must be >= 0, got {args.workers}")
    if args.connect_timeout is not None and not (0 < args.connect_timeout < 1e6):
        raise UsageError(f"--connect-timeout must be > 0 seconds, got {args.connect_timeout:g}")
    if args.connect_timeout is not None and not args.scheduler:
        raise UsageError("--connect-timeout goes with --scheduler")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk must be >= 1, got {args.chunk}")

    campaign = load_campaign(args.spec)
    for note in campaign.notes:
        print(f"forestnav batch: note: {note}", file=sys.stderr)
    executor: Any
    if args.workers == 0:
        executor = SerialExecutor()
    else:
        # Dask: an optional extra (forestnav[dask])
        from forestnav.batch.dask_engine import DaskExecutor, quiet_logs, require_dask

        require_dask()
        quiet_logs()
        executor = DaskExecutor(
            args.workers, scheduler=args.scheduler, timeout_s=args.connect_timeout
        )
    new_store = not Path(args.store).exists()
    try:
        with Store(args.store) as store:
            if args.retry_failed:
                store.delete("status = ?", (ERROR,))
            todo = len(campaign.runs) - len(store.keys() & {r.key for r in campaign.runs})
            show = not args.no_progress and todo > 0
            with _enter(executor), _progress(todo, show) as bar:
                counts = run_batch(
                    campaign.runs,
                    store,
                    executor,
                    maps=campaign.maps,
                    name=campaign.name,
                    spec_text=campaign.text,
                    chunk=args.chunk,
                    progress=bar.update,
                )
    except ForestnavError:
        if new_store:  # e.g. the cluster was not reached: leave no empty store behind
            _remove_if_empty(Path(args.store))
        raise
    if args.json:
        doc = {**counts.as_dict(), "store": str(args.store), "notes": list(campaign.notes)}
        print(json.dumps(doc))
    else:
        print(
            f"batch {campaign.name}: {counts.total} runs: {counts.skipped} skipped (stored), "
            f"{counts.ran} ran, {counts.failed} failed; store {args.store} "
            f"({counts.seconds:.1f} s on {counts.engine}, {counts.workers} workers)"
        )
    return EXIT_OK


def _remove_if_empty(path: Path) -> None:
    try:
        with Store(path, create=False) as store:
            empty = store.count() == 0
    except ForestnavError:
        return
    if empty:
        for suffix in ("", "-wal", "-shm"):
            path.with_name(path.name + suffix).unlink(missing_ok=True)


class _enter:
    """``with`` for an executor that may or may not be a context manager."""

    def __init__(self, executor: Any) -> None:
        self.executor = executor

    def __enter__(self) -> Any:
        enter = getattr(self.executor, "__enter__", None)
        return enter() if enter is not None else self.executor

    def __exit__(self, *exc: object) -> None:
        leave = getattr(self.executor, "__exit__", None)
        if leave is not None:
            leave(*exc)
