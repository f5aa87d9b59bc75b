"""What a store holds, per map and planner configuration: a table, a CSV and a figure.

Read from the store only; nothing here runs a planner.

Per ``(map, config)``:

``runs``
    stored runs; ``success_rate`` the share with a path;
``median_time_s``
    median planner time over the runs that returned a result (not ``error``);
``mean_expanded``
    mean nodes expanded over the same runs;
``mean_rel_length``
    mean of ``length / optimal`` over the successful runs whose optimum is
    known (a scenario's ``optimal_length``; empty for random pairs);
``collisions``
    successful runs whose path the dense re-check found in collision;
``errors``
    runs with status ``error``.
"""

from __future__ import annotations

import csv
import io
import math
import os
import statistics
from collections.abc import Iterable, Sequence
from typing import Any

from forestnav.batch.store import Store
from forestnav.batch.tasks import ERROR
from forestnav.fileio import atomic_write

__all__ = ["SUMMARY_COLUMNS", "format_summary", "plot_store", "summarize", "write_summary_csv"]

SUMMARY_COLUMNS = (
    "map",
    "config",
    "runs",
    "success_rate",
    "median_time_s",
    "mean_expanded",
    "mean_rel_length",
    "collisions",
    "errors",
)


def _finite(values: Iterable[Any]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def summarize(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per ``(map, config)``, in first-stored order (module docstring).

    Examples
    --------
    >>> rows = [{"map": "m", "config": "astar", "status": "success", "success": 1,
    ...          "time_s": t, "expanded": 10, "length": 3.0, "optimal": 3.0, "collision": 0}
    ...         for t in (0.1, 0.3)]
    >>> s, = summarize(rows + [{"map": "m", "config": "astar", "status": "no_path",
    ...                          "success": 0, "time_s": 0.2, "expanded": 4}])
    >>> s["runs"], round(s["success_rate"], 3), s["median_time_s"], s["mean_expanded"]
    (3, 0.667, 0.2, 8.0)
    >>> s["mean_rel_length"], s["collisions"], s["errors"]
    (1.0, 0, 0)
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        label = r.get("config") or r.get("planner") or ""
        groups.setdefault((str(r.get("map")), str(label)), []).append(r)
    out = []
    for (m, config), rs in groups.items():
        ran = [r for r in rs if r.get("status") != ERROR]
        ok = [r for r in rs if r.get("success")]
        times = _finite(r.get("time_s") for r in ran)
        nodes = _finite(r.get("expanded") for r in ran)
        rel = _finite(
            r["length"] / r["optimal"] for r in ok if r.get("optimal") and r.get("length")
        )
        out.append(
            {
                "map": m,
                "config": config,
                "runs": len(rs),
                "success_rate": len(ok) / len(rs),
                "median_time_s": statistics.median(times) if times else None,
                "mean_expanded": statistics.fmean(nodes) if nodes else None,
                "mean_rel_length": statistics.fmean(rel) if rel else None,
                "collisions": sum(bool(r.get("collision")) for r in ok),
                "errors": sum(r.get("status") == ERROR for r in rs),
            }
        )
    return out


def _cell(key: str, v: Any) -> str:
    if v is None:
        return "-"
    if key == "success_rate":
        return f"{100 * v:.1f}%"
    if key == "median_time_s":
        return f"{1e3 * v:.3f} ms"
    if key == "mean_expanded":
        return f"{v:.1f}"
    if key == "mean_rel_length":
        return f"{v:.4f}"
    return str(v)


def format_summary(summary: Sequence[dict[str, Any]]) -> str:
    """A fixed-width table per map: one line per planner configuration."""
    heads = {
        "config": "planner",
        "runs": "runs",
        "success_rate": "success",
        "median_time_s": "median time",
        "mean_expanded": "mean nodes",
        "mean_rel_length": "length/optimal",
        "collisions": "collisions",
        "errors": "errors",
    }
    maps = list(dict.fromkeys(s["map"] for s in summary))
    parts = []
    for m in maps:
        rows = [list(heads.values())]
        for s in summary:
            if s["map"] == m:
                rows.append([_cell(k, s[k]) for k in heads])
        widths = [max(len(r[i]) for r in rows) for i in range(len(heads))]
        lines = [f"map {m}"]
        for r in rows:
            lines.append(
                "  ".join(
                    [r[0].ljust(widths[0])] + [r[i].rjust(widths[i]) for i in range(1, len(r))]
                )
            )
        parts.append("\n".join(lines))
    return "\n\n".join(parts) if parts else "the store holds no runs"


def write_summary_csv(path: str | os.PathLike[str], summary: Sequence[dict[str, Any]]) -> None:
    """The summary as CSV (:data:`SUMMARY_COLUMNS`; empty fields for unknown values), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for s in summary:
        w.writerow(["" if s[c] is None else s[c] for c in SUMMARY_COLUMNS])
    with atomic_write(path, "w") as fh:
        fh.write(buf.getvalue())


def plot_store(store: Store, path: str | os.PathLike[str]) -> None:
    """Box plots per planner configuration of time, nodes expanded and length / optimal.

    Runs with status ``error`` are left out; length / optimal uses the runs whose
    optimum is known (the panel says when there are none).
    """
    import matplotlib.pyplot as plt

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import save_figure

    rows = [r for r in store.iter_rows() if r.get("status") != ERROR]
    configs = list(dict.fromkeys(str(r.get("config") or r.get("planner")) for r in rows))
    panels = [
        ("time_s", "planner time (ms)", 1e3, True),
        ("expanded", "nodes expanded", 1.0, True),
        ("rel", "path length / optimal", 1.0, False),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(max(12.0, 1.2 * len(configs) * 3), 5.0))
    for ax, (col, title, scale, log) in zip(axes, panels, strict=True):
        data = []
        for c in configs:
            rs = [r for r in rows if str(r.get("config") or r.get("planner")) == c]
            if col == "rel":
                vals = _finite(
                    r["length"] / r["optimal"]
                    for r in rs
                    if r.get("success") and r.get("optimal") and r.get("length")
                )
            else:
                vals = [v * scale for v in _finite(r.get(col) for r in rs)]
                vals = [v for v in vals if v > 0] if log else vals
            data.append(vals)
        if any(data):
            ax.boxplot(
                [d if d else [math.nan] for d in data],
                showfliers=True,
                flierprops={"markersize": 2, "alpha": 0.4},
            )
            ax.set_xticks(range(1, len(configs) + 1), configs, rotation=30, ha="right")
            if log:
                ax.set_yscale("log")
            else:
                ax.ticklabel_format(axis="y", useOffset=False)
        else:
            ax.text(0.5, 0.5, "no values", ha="center", va="center", transform=ax.transAxes)
            ax.set_xticks([])
        ax.set_title(title)
        ax.grid(alpha=0.3, axis="y")
    n = len(rows)
    fig.suptitle(f"{store.path.name}: {n} runs, {len(configs)} planner configurations")
    fig.tight_layout()
    save_figure(fig, path)
