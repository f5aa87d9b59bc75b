"""Batch benchmark: one campaign serially, on a 1-worker and on a 2-worker Dask LocalCluster.

The campaign: the first ``--runs`` lines (default 2,000) of the Moving AI
scenario ``random512-40-0.map.scen`` with A* (every run's cost is checked
against the scenario's optimum). Each engine runs it into a fresh store:

* ``serial``: :class:`~forestnav.batch.SerialExecutor`, this process;
* ``dask 1`` / ``dask 2``: a LocalCluster of 1 / 2 worker processes, chunks by
  the default rule (:func:`~forestnav.batch.chunk_size`);
* ``dask 1, chunk 1``: one run per task, on the first ``--unchunked`` runs, to
  show what a task costs without chunking.

Cluster start-up is timed apart (it is paid once per campaign). The overhead
per task is ``(wall(dask 1) - wall(serial)) / tasks``: the same runs in one
process either way, so the difference is what Dask adds (scheduling, sending
chunks and rows, the client's commits). Every number is the median of
``--repeats`` runs (after a warm-up campaign in each process).

Run ``.venv/bin/python benchmarks/bench_batch.py [--runs N] [--repeats N] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import environment, fmt, markdown_table, median, write_json
from forestnav.batch import Campaign, SerialExecutor, Store, load_campaign, run_batch
from forestnav.batch.tasks import warm_up
from forestnav.fileio import data_path

MAP = ("movingai", "maps", "random", "random512-40-0.map")
SCEN = ("movingai", "scenarios", "random", "random512-40-0.map.scen")


def campaign(folder: Path, runs: int) -> Campaign:
    spec = folder / "bench.yaml"
    spec.write_text(
        textwrap.dedent(
            f"""
            runs:
              - {{map: {data_path(*MAP)}, scen: {data_path(*SCEN)}, limit: {runs}}}
            planners:
              - {{name: astar}}
            """
        )
    )
    return load_campaign(spec)


def one(c: Campaign, folder: Path, executor: Any, chunk: int | None = None) -> dict[str, Any]:
    """Run the campaign into a fresh store; wall time, tasks, planner times, checks."""
    store_path = folder / f"s{time.perf_counter_ns()}.sqlite"
    with Store(store_path) as store:
        t0 = time.perf_counter()
        counts = run_batch(c.runs, store, executor, maps=c.maps, chunk=chunk)
        wall = time.perf_counter() - t0
        rows = store.rows()
    assert counts.ran == len(c.runs) and counts.failed == 0, counts
    bad = [r for r in rows if r["status"] != "success" or abs(r["cost"] - r["optimal"]) > 1e-3]
    assert not bad, f"{len(bad)} runs off their optimum"
    times = [r["time_s"] for r in rows]
    return {
        "wall_s": wall,
        "tasks": counts.chunks,
        "chunk": counts.chunk_size,
        "planner_median_ms": 1e3 * statistics.median(times),
        "planner_total_s": sum(times),
    }


def summarize(trials: list[dict[str, Any]]) -> dict[str, Any]:
    out = {k: median([t[k] for t in trials]) for k in trials[0] if k not in ("tasks", "chunk")}
    out["tasks"], out["chunk"] = trials[0]["tasks"], trials[0]["chunk"]
    return out


def main(argv: list[str] | None = None) -> int:
    from forestnav.batch.dask_engine import DaskExecutor

    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000, help="scenario lines (default 2000)")
    ap.add_argument("--unchunked", type=int, default=500, help="runs of the chunk-1 case")
    ap.add_argument("--repeats", type=int, default=3, help="timed campaigns per engine")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    args = ap.parse_args(argv)
    if not data_path(*MAP).is_file():
        print("Moving AI data not found; set FORESTNAV_DATA", file=sys.stderr)
        return 2
    res: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        c = campaign(folder, args.runs)
        small = Campaign(c.name, c.runs[: args.unchunked], c.maps)
        warm_up("astar", ())
        one(Campaign(c.name, c.runs[:200], c.maps), folder, SerialExecutor())
        res["serial"] = summarize([one(c, folder, SerialExecutor()) for _ in range(args.repeats)])
        res["serial (first runs)"] = summarize(
            [one(small, folder, SerialExecutor()) for _ in range(args.repeats)]
        )
        for n in (1, 2):
            with DaskExecutor(n) as ex:
                t0 = time.perf_counter()
                ex.start()
                startup = time.perf_counter() - t0
                one(Campaign(c.name, c.runs[:200], c.maps), folder, ex)  # warm the workers
                res[f"dask {n}"] = summarize([one(c, folder, ex) for _ in range(args.repeats)])
                res[f"dask {n}"]["startup_s"] = startup
                if n == 1:
                    res["dask 1 (first runs)"] = summarize(
                        [one(small, folder, ex) for _ in range(args.repeats)]
                    )
                    res["dask 1, chunk 1"] = summarize(
                        [one(small, folder, ex, chunk=1) for _ in range(args.repeats)]
                    )
    serial = res["serial"]["wall_s"]
    for name, r in res.items():
        few = "chunk 1" in name or "first" in name
        base = res["serial (first runs)" if few else "serial"]
        r["runs"] = len(small.runs) if few else len(c.runs)
        r["per_run_ms"] = 1e3 * r["wall_s"] / r["runs"]
        r["speedup"] = base["wall_s"] / r["wall_s"]
        if name.startswith("dask 1"):
            # what Dask adds to the same runs in one worker process, per task
            r["overhead_ms_per_task"] = 1e3 * (r["wall_s"] - base["wall_s"]) / r["tasks"]
    # the cost of one more task: chunk 1 against the default chunks on the same runs
    one_task = res["dask 1, chunk 1"]
    chunked = res["dask 1 (first runs)"]
    extra_tasks = one_task["tasks"] - chunked["tasks"]
    per_task = 1e3 * (one_task["wall_s"] - chunked["wall_s"]) / max(1, extra_tasks)
    rows = [
        [
            name,
            r["runs"],
            r["tasks"] or "-",
            r["chunk"] or "-",
            fmt(r["wall_s"], 3),
            fmt(r["per_run_ms"], 3),
            fmt(r["planner_median_ms"], 3),
            f"{r['speedup']:.2f}x",
            fmt(r.get("overhead_ms_per_task"), 3) if "overhead_ms_per_task" in r else "-",
            fmt(r.get("startup_s"), 3) if "startup_s" in r else "-",
        ]
        for name, r in res.items()
    ]
    print(
        f"A* on the first {args.runs} lines of random512-40-0.map.scen; "
        f"median of {args.repeats} campaigns; serial wall {serial:.2f} s; "
        f"one more task costs {per_task:.2f} ms (chunk 1 vs default chunks, "
        f"{len(small.runs)} runs on 1 worker)\n"
    )
    print(
        markdown_table(
            [
                "engine",
                "runs",
                "tasks",
                "runs/task",
                "wall [s]",
                "per run [ms]",
                "planner median [ms]",
                "vs serial",
                "Dask overhead/task [ms]",
                "cluster start [s]",
            ],
            rows,
        )
    )
    if args.json:
        env = environment(["numpy", "numba", "dask"])
        write_json(args.json, {"environment": env, "per_task_ms": per_task, **res})
    return 0


if __name__ == "__main__":
    sys.exit(main())
