"""Run experiments, then draw figures and write the report from their files."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numba
import numpy as np

import forestnav.reproduce.table1 as table1
import forestnav.reproduce.table2 as table2
import forestnav.reproduce.table3 as table3
import forestnav.reproduce.table4 as table4
from forestnav import __version__
from forestnav.batch.engine import Executor, SerialExecutor
from forestnav.batch.store import Store
from forestnav.fileio import atomic_write
from forestnav.reproduce.common import Context, read_rows, write_json
from forestnav.reproduce.engine import StoreRunner
from forestnav.reproduce.html import write_report_html

EXPERIMENTS = ("table1", "table2", "table3", "table4")


def _summaries(ctx: Context, names: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if "table1" in names and (ctx.out / "table1.csv").exists():
        out["table1"] = table1.summarize(read_rows(ctx.out / "table1.csv"))
    if "table2" in names and (ctx.out / "table2.csv").exists():
        out["table2"] = table2.summarize(read_rows(ctx.out / "table2.csv"))
    if "table3" in names and (ctx.out / "table3.csv").exists():
        out["table3"] = table3.load_summary(ctx)
    if "table4" in names and (ctx.out / "table4.csv").exists():
        out["table4"] = table4.load_summary(ctx)
    return out


def reproduce(
    which: str | Sequence[str] = "all",
    out: str | Path = "results",
    *,
    quick: bool = False,
    cloud: str | Path | None = None,
    repeats: int = 3,
    progress: bool = True,
    log: Callable[[str], None] = print,
    workers: int | None = None,
    scheduler: str | None = None,
    store: str | Path | None = None,
) -> dict[str, Any]:
    """Run the chosen experiments into ``out``; write figures, report.md/.html, summary.json.

    Experiments that are not run this time but whose CSV is already in ``out``
    are kept in the report and the summary.

    With ``workers`` (a local Dask cluster of that many processes; 0: this
    process), ``scheduler`` (a Dask scheduler's address) or ``store``, the runs
    go through the batch engine into the results store ``store`` (default
    ``out/runs.sqlite``): each row is committed as it finishes, a rerun skips
    the runs already stored, and the CSVs, report and figures are written from
    the store (:class:`~forestnav.reproduce.engine.StoreRunner`).
    """
    names = (
        list(EXPERIMENTS) if which == "all" else [which] if isinstance(which, str) else list(which)
    )
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    ctx = Context(out=outp, quick=quick, progress=progress, repeats=repeats, log=log)
    with contextlib.ExitStack() as stack:
        if workers is not None or scheduler or store:
            ctx = _engine_context(ctx, stack, workers, scheduler, store)
        timings, figs = _run_all(ctx, names, cloud)
    present = [n for n in EXPERIMENTS if (outp / f"{n}.csv").exists()]

    summary = _summaries(ctx, present)
    prev_path = outp / "summary.json"
    prev = json.loads(prev_path.read_text()) if prev_path.exists() else {}
    doc = {**{k: v for k, v in prev.items() if k in EXPERIMENTS}, **_compact(summary)}
    doc["run"] = {
        "forestnav": __version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "quick": quick,
        "repeats": repeats,
        "seconds": timings,
    }
    write_json(prev_path, doc)
    md = _report(summary, doc["run"], figs)
    with atomic_write(outp / "report.md", "w") as fh:
        fh.write(md)
    write_report_html(outp, md)
    return doc


def _engine_context(
    ctx: Context,
    stack: contextlib.ExitStack,
    workers: int | None,
    scheduler: str | None,
    store: str | Path | None,
) -> Context:
    """The context whose runner goes through the batch engine into the store."""

    executor: Executor
    if scheduler or workers:
        # Dask: an optional extra (forestnav[dask])
        from forestnav.batch.dask_engine import DaskExecutor

        dask_executor = stack.enter_context(DaskExecutor(workers, scheduler=scheduler))
        if scheduler:  # reached (or refused in one line) before the store is created
            dask_executor.start()
        executor = dask_executor
    else:
        executor = SerialExecutor()
    st = stack.enter_context(Store(Path(store) if store else ctx.out / "runs.sqlite"))
    return dataclasses.replace(ctx, runner=StoreRunner(st, executor, log=ctx.log))


def _run_all(
    ctx: Context, names: Sequence[str], cloud: str | Path | None
) -> tuple[dict[str, float], list[str]]:
    log = ctx.log
    quick = ctx.quick
    timings: dict[str, float] = {}
    figs: list[str] = []
    for name in names:
        t0 = time.perf_counter()
        log(f"{name}: running{' (quick)' if quick else ''} ...")
        if name == "table1":
            table1.run(ctx)
            figs += table1.figures(ctx)
        elif name == "table2":
            table2.run(ctx)
            figs += table2.figures(ctx)
        elif name == "table3":
            table3.run(ctx, cloud)
            figs += table3.figures(ctx)
        elif name == "table4":
            table4.run(ctx)
            figs += table4.figures(ctx)
        timings[name] = time.perf_counter() - t0
        log(f"{name}: done in {timings[name]:.1f} s")
    return timings, figs


def _compact(summary: dict[str, Any]) -> dict[str, Any]:
    """summary.json: the issue's shape (the table1 grid is left in the CSV)."""
    out = dict(summary)
    if "table1" in out:
        out["table1"] = {k: v for k, v in out["table1"].items() if k != "grid"}
    return out


def _report(summary: dict[str, Any], run: dict[str, Any], figs: list[str]) -> str:
    parts = [
        "# forestnav: reproduction of the paper's experiments",
        "",
        "*The Improved A\\* Algorithm for Quadrotor UAVs under Forest Obstacle Avoidance Path "
        "Planning*, Appl. Sci. 2023, 13(7), 4290. Every number below comes from the CSV files "
        "beside this report; figures are drawn from those files.",
        "",
        f"Run: forestnav {run['forestnav']}, Python {run['python']}, numba {run['numba']}, "
        f"{run['machine']}; quick = {run['quick']}; time per run = median of {run['repeats']} "
        "repeats.",
        "",
        "Why times differ by orders of magnitude: the paper's times are MATLAB wall times; ours "
        "are compiled (numba) searches, so only ratios between algorithms can be compared.",
        "",
    ]
    if "table1" in summary:
        parts.append(table1.report(summary["table1"]))
    if "table2" in summary:
        parts.append(table2.report(summary["table2"]))
    if "table3" in summary:
        parts.append(table3.report(summary["table3"]))
    if "table4" in summary:
        parts.append(table4.report(summary["table4"]))
    if figs:
        parts += ["## Figures", ""] + [f"![{f}]({f})" for f in figs] + [""]
    return "\n".join(parts)
