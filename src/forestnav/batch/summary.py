"""What a store holds, per map and planner configuration: a table, a CSV and figures.

Read from the store only; nothing here runs a planner. Maps are never pooled:
every number is of one map (a file name whose content changed between
campaigns is two maps, told apart by their content digest).

The metrics (:data:`METRICS`), per ``(map, config)``:

``runs``
    stored runs; ``success_rate`` the share with a path; ``failures`` the
    other statuses and their counts;
``median_time_s``
    median planner time over the runs that returned a result (every status but
    ``error``: a search that fails takes its time too);
``mean_length_m``, ``mean_turning_deg``, ``mean_clearance_m``
    means over the successful runs of the path length (metres), the total
    turning angle (the sum of the heading changes, degrees) and the path's
    closest approach to a raw obstacle (metres; ``min_clearance_m`` is the
    closest of all its runs);
``queries_solved``
    distinct queries with a path;
``length_vs_best``
    the paired comparison: over the ``common`` queries (those that every
    configuration on the map solved), the mean of the path length over the
    shortest length any configuration found for the same query (1 for the
    shortest planner on every query; a configuration that ran a query several
    times counts the mean of its lengths);
``mean_expanded``
    mean nodes expanded over the runs that returned a result;
``mean_rel_length``
    mean of ``length / optimal`` over the successful runs whose optimum is
    known (a scenario's ``optimal_length``; empty for random pairs);
``collisions``
    successful runs whose path the dense re-check found in collision;
``errors``
    runs with status ``error``.

Means over the successful runs hide how many there were: a planner that
solved one query in ten has its length from that one. The table prints the
success rate beside them, and the figures and the HTML page
(:mod:`forestnav.batch.report`) the count of values per configuration.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import statistics
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from forestnav.batch.store import Store
from forestnav.batch.tasks import ERROR
from forestnav.errors import StoreError
from forestnav.fileio import OutputSet

__all__ = [
    "METRICS",
    "SUMMARY_COLUMNS",
    "MapRuns",
    "Metric",
    "best_cells",
    "by_map",
    "figure_paths",
    "format_summary",
    "plot_store",
    "select_maps",
    "status_colours",
    "summarize",
    "summary_csv",
    "write_summary_csv",
]

SUCCESS = "success"


@dataclass(frozen=True)
class Metric:
    """One measured property of a run, as the summary, the figures and the page show it.

    ``column`` is the store column (``rel_length`` and ``vs_best`` are derived);
    values are multiplied by ``scale`` for display in ``unit``; ``solved``: taken
    over the successful runs only (else over every run with a result);
    ``lower``: smaller is better; ``log``: drawn on a log axis.
    """

    key: str
    column: str
    title: str
    unit: str = ""
    scale: float = 1.0
    solved: bool = True
    lower: bool = True
    log: bool = False

    @property
    def label(self) -> str:
        """The title with its unit."""
        return f"{self.title} ({self.unit})" if self.unit else self.title


#: the metrics of the figures and the page, in their order
METRICS: tuple[Metric, ...] = (
    Metric("time", "time_s", "planner time", "ms", 1e3, solved=False, log=True),
    Metric("length", "length_m", "path length", "m"),
    Metric("turning", "total_turning_angle_deg", "total turning angle", "deg"),
    Metric("clearance", "min_clearance_m", "closest approach to an obstacle", "m", lower=False),
    Metric("vs_best", "vs_best", "length / shortest of the same query"),
    Metric("rel_length", "rel_length", "length / optimal"),
    Metric("nodes", "expanded", "nodes expanded", solved=False, log=True),
)
_BY_KEY = {m.key: m for m in METRICS}

SUMMARY_COLUMNS = (
    "map",
    "config",
    "runs",
    "success_rate",
    "median_time_s",
    "mean_length_m",
    "mean_turning_deg",
    "mean_clearance_m",
    "min_clearance_m",
    "length_vs_best",
    "common",
    "queries_solved",
    "mean_expanded",
    "mean_rel_length",
    "collisions",
    "errors",
    "planner",
    "failures",
)


def _finite(values: Iterable[Any]) -> list[float]:
    out = []
    for v in values:
        if v is None or isinstance(v, str):
            continue
        f = float(v)
        if math.isfinite(f):
            out.append(f)
    return out


def _query(r: dict[str, Any]) -> tuple[Any, ...]:
    """A run's query: its start and goal cells (or voxels)."""
    return tuple(r.get(k) for k in ("start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z"))


def _rel_length(r: dict[str, Any]) -> float | None:
    if not r.get("success"):
        return None
    if r.get("rel_length") is not None:
        return float(r["rel_length"])
    if r.get("optimal") and r.get("length"):
        return float(r["length"]) / float(r["optimal"])
    return None


@dataclass
class MapRuns:
    """The runs of one map, by planner configuration (in name order, see :func:`by_map`).

    ``name`` is the map's label (its file name; with its digest's first
    characters when the store holds two maps of that name).
    """

    name: str
    configs: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    _best: dict[str, dict[tuple[Any, ...], float]] | None = None

    @property
    def runs(self) -> int:
        """Runs on the map."""
        return sum(len(rs) for rs in self.configs.values())

    def _lengths(self) -> dict[str, dict[tuple[Any, ...], float]]:
        """Per configuration, the mean successful length of each query it solved."""
        out: dict[str, dict[tuple[Any, ...], float]] = {}
        for c, rs in self.configs.items():
            per: dict[tuple[Any, ...], list[float]] = {}
            for r in rs:
                if r.get("success"):
                    v = _finite([r.get("length_m")])
                    if v:
                        per.setdefault(_query(r), []).append(v[0])
            out[c] = {q: statistics.fmean(v) for q, v in per.items()}
        return out

    def solved_queries(self) -> dict[str, set[tuple[Any, ...]]]:
        """Per configuration, the queries it solved."""
        return {c: set(v) for c, v in self._lengths().items()}

    def vs_best(self) -> dict[str, dict[tuple[Any, ...], float]]:
        """Per configuration, length / shortest of each common query (cached)."""
        if self._best is None:
            lengths = self._lengths()
            common = set.intersection(*(set(v) for v in lengths.values())) if lengths else set()
            out: dict[str, dict[tuple[Any, ...], float]] = {c: {} for c in lengths}
            for q in common:
                best = min(lengths[c][q] for c in lengths)
                if best > 0:
                    for c in lengths:
                        out[c][q] = lengths[c][q] / best
            self._best = out
        return self._best

    @property
    def common(self) -> int:
        """Queries every configuration solved (the ones :meth:`vs_best` compares)."""
        return len(next(iter(self.vs_best().values()), {}))

    def values(self, metric: Metric | str, config: str) -> list[float]:
        """The values of ``metric`` of one configuration's runs, in display units."""
        return [v for v, _ in self.pairs(metric, config)]

    def pairs(self, metric: Metric | str, config: str) -> list[tuple[float, dict[str, Any]]]:
        """Each value of :meth:`values` with the run it is of (for ``vs_best``: a run of the
        query, whose value is the ratio of the configuration's mean length on it)."""
        m = _BY_KEY[metric] if isinstance(metric, str) else metric
        rs = self.configs[config]
        if m.key == "vs_best":
            if len(self.configs) < 2:
                return []
            first: dict[tuple[Any, ...], dict[str, Any]] = {}
            for r in rs:
                first.setdefault(_query(r), r)
            return [(v, first[q]) for q, v in self.vs_best()[config].items()]
        out = []
        for r in rs:
            if r.get("status") == ERROR or (m.solved and not r.get("success")):
                continue
            raw = _rel_length(r) if m.key == "rel_length" else r.get(m.column)
            v = _finite([raw])
            if v and (not m.log or v[0] * m.scale > 0):
                out.append((v[0] * m.scale, r))
        return out

    def statuses(self, config: str) -> dict[str, int]:
        """Status -> count of one configuration's runs (success first, then by count)."""
        counts: dict[str, int] = {}
        for r in self.configs[config]:
            st = str(r.get("status") or "unknown")
            counts[st] = counts.get(st, 0) + 1
        return dict(sorted(counts.items(), key=lambda kv: (kv[0] != SUCCESS, -kv[1], kv[0])))


def by_map(rows: Iterable[dict[str, Any]]) -> list[MapRuns]:
    """The rows grouped per map (name and content digest), then per configuration.

    Maps and configurations come in name order (:func:`natural_key`), the runs
    of each in the order they were stored.
    """
    groups: dict[tuple[str, str], MapRuns] = {}
    for r in rows:
        key = (str(r.get("map")), str(r.get("map_digest") or ""))
        g = groups.get(key)
        if g is None:
            g = groups[key] = MapRuns(key[0])
        label = str(r.get("config") or r.get("planner") or "")
        g.configs.setdefault(label, []).append(r)
    names = [m for m, _ in groups]
    for (m, digest), g in groups.items():
        if names.count(m) > 1:
            g.name = f"{m} [{digest[:8] or 'no digest'}]"
    for g in groups.values():
        g.configs = {c: g.configs[c] for c in sorted(g.configs, key=natural_key)}
    return [groups[k] for k in sorted(groups, key=lambda k: natural_key(groups[k].name))]


def natural_key(text: str) -> tuple[Any, ...]:
    """Sort key that orders the numbers inside names by value (``a=2`` before ``a=10``).

    >>> sorted(["rrt", "astar k=10", "astar k=2", "astar"], key=natural_key)
    ['astar', 'astar k=2', 'astar k=10', 'rrt']
    """
    parts = re.split(r"(\d+(?:\.\d+)?)", text)
    return tuple((0, float(p), "") if i % 2 else (1, 0.0, p) for i, p in enumerate(parts))


def _mean(v: list[float]) -> float | None:
    return statistics.fmean(v) if v else None


def summarize(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per ``(map, config)``, maps and configurations in name order.

    The order does not depend on the order the runs finished in (a campaign on
    Dask stores them as they come back); see the module docstring for the values.

    Examples
    --------
    >>> rows = [{"map": "m", "config": "astar", "status": "success", "success": 1,
    ...          "time_s": t, "expanded": 10, "length": 3.0, "optimal": 3.0, "collision": 0,
    ...          "length_m": 3.0, "start_x": 0, "goal_x": i}
    ...         for i, t in enumerate((0.1, 0.3))]
    >>> s, = summarize(rows + [{"map": "m", "config": "astar", "status": "no_path",
    ...                          "success": 0, "time_s": 0.2, "expanded": 4}])
    >>> s["runs"], round(s["success_rate"], 3), s["median_time_s"], s["mean_expanded"]
    (3, 0.667, 0.2, 8.0)
    >>> s["mean_rel_length"], s["mean_length_m"], s["failures"], s["collisions"], s["errors"]
    (1.0, 3.0, {'no_path': 1}, 0, 0)
    """
    out = []
    for mp in by_map(rows):
        best = mp.vs_best()
        solved = mp.solved_queries()
        for config, rs in mp.configs.items():
            ok = [r for r in rs if r.get("success")]
            ran = [r for r in rs if r.get("status") != ERROR]
            times = _finite(r.get("time_s") for r in ran)
            clear = _finite(r.get("min_clearance_m") for r in ok)
            statuses = mp.statuses(config)
            ratios = list(best[config].values()) if len(mp.configs) > 1 else []
            out.append(
                {
                    "map": mp.name,
                    "config": config,
                    "planner": str(rs[0].get("planner") or ""),
                    "runs": len(rs),
                    "success_rate": len(ok) / len(rs),
                    "median_time_s": statistics.median(times) if times else None,
                    "mean_length_m": _mean(_finite(r.get("length_m") for r in ok)),
                    "mean_turning_deg": _mean(
                        _finite(r.get("total_turning_angle_deg") for r in ok)
                    ),
                    "mean_clearance_m": _mean(clear),
                    "min_clearance_m": min(clear) if clear else None,
                    "length_vs_best": _mean(ratios),
                    "common": mp.common if len(mp.configs) > 1 else None,
                    "queries_solved": len(solved[config]),
                    "mean_expanded": _mean(_finite(r.get("expanded") for r in ran)),
                    "mean_rel_length": _mean(mp.values("rel_length", config)),
                    "collisions": sum(bool(r.get("collision")) for r in ok),
                    "errors": statuses.get(ERROR, 0),
                    "failures": {k: v for k, v in statuses.items() if k != SUCCESS},
                }
            )
    return out


#: the columns averaged over each configuration's own solved runs
_OWN_SOLVED = {"mean_length_m", "mean_turning_deg", "mean_clearance_m", "mean_rel_length"}

#: the text table's columns: summary key -> (heading, format, which value is best)
_TABLE: dict[str, tuple[str, str, str]] = {
    "config": ("planner", "", ""),
    "runs": ("runs", "", ""),
    "success_rate": ("success", "pct", "max"),
    "median_time_s": ("time ms", "ms", "min"),
    "mean_length_m": ("length m", ".2f", "min"),
    "mean_turning_deg": ("turning deg", ".1f", "min"),
    "mean_clearance_m": ("clearance m", ".3f", "max"),
    "length_vs_best": ("length/best", ".4f", "min"),
    "mean_expanded": ("nodes", ".0f", "min"),
    "mean_rel_length": ("length/optimal", ".4f", "min"),
    "collisions": ("collisions", "", ""),
    "errors": ("errors", "", ""),
}


def number(v: float) -> str:
    """A value with 3 significant digits, whole numbers from 100 up (no exponent there)."""
    return f"{v:.3g}" if abs(v) < 100 or not math.isfinite(v) else f"{v:.0f}"


def cell(fmt: str, v: Any) -> str:
    """A table cell of value ``v``: ``-`` for none, ``pct`` a percentage, ``ms`` seconds in
    milliseconds (:func:`number`), else ``format(v, fmt)``; the text table and the HTML
    page both write their cells with it."""
    if v is None:
        return "-"
    if fmt == "pct":
        return f"{100 * v:.1f}%"
    if fmt == "ms":
        return number(1e3 * v)
    return format(v, fmt) if fmt else str(v)


def _failures(f: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in f.items())


def best_cells(
    rows: Sequence[dict[str, Any]], rules: Mapping[str, str], own: Collection[str]
) -> list[set[str]]:
    """For each row of one map, the columns where its value is the best of ``rows``.

    ``rules``: column -> ``"max"`` or ``"min"`` (empty: not compared). ``own``: the
    means over each configuration's own solved runs, compared only when every
    configuration solved the same queries. Success is compared among all rows, the
    rest among the configurations that solved something (one that fails at once has
    the least time and nodes, and no best). Nothing is marked in a column whose
    values are all equal, or of a single row.
    """
    marks: list[set[str]] = [set() for _ in rows]
    if len(rows) < 2:
        return marks
    same = all(s.get("queries_solved") == s.get("common") for s in rows)
    solving = [i for i, s in enumerate(rows) if (s.get("success_rate") or 0) > 0]
    for k, rule in rules.items():
        if not rule or (k in own and not same):
            continue
        among = range(len(rows)) if k == "success_rate" or not solving else solving
        vals = {i: rows[i][k] for i in among if rows[i].get(k) is not None}
        if not vals or all(math.isclose(v, next(iter(vals.values()))) for v in vals.values()):
            continue
        top = max(vals.values()) if rule == "max" else min(vals.values())
        for i, v in vals.items():
            if math.isclose(v, top):
                marks[i].add(k)
    return marks


def format_summary(summary: Sequence[dict[str, Any]]) -> str:
    """A fixed-width table per map: one line per planner configuration.

    Columns without a value on a map are left out; ``*`` marks the best value
    of a column on the map (highest success and clearance, lowest of the rest)
    when the values differ. The means over each configuration's solved runs
    (length, turning, clearance, length/optimal) are marked only when every
    configuration solved the same queries: else they average different
    queries, and ``length/best`` (over the queries all solved) compares them.
    Each configuration's failed runs are listed by status below the table.
    """
    maps = list(dict.fromkeys(s["map"] for s in summary))
    parts = []
    for m in maps:
        rows = [s for s in summary if s["map"] == m]
        cols = [k for k in _TABLE if k == "config" or any(s.get(k) is not None for s in rows)]
        marks = best_cells(rows, {k: _TABLE[k][2] for k in cols}, _OWN_SOLVED)
        marked = set().union(*marks)
        table = [[_TABLE[k][0] for k in cols]]
        for s, mine in zip(rows, marks, strict=True):
            line = []
            for k in cols:
                text = cell(_TABLE[k][1], s.get(k))
                if k in mine:
                    text += "*"
                elif k in marked:
                    text += " "
                line.append(text)
            table.append(line)
        widths = [max(len(r[i]) for r in table) for i in range(len(cols))]
        runs = sum(s["runs"] for s in rows)
        common = rows[0].get("common")
        head = f"map {m}: {runs} runs, {len(rows)} planner configurations"
        if common is not None:
            head += f", {common} queries solved by every configuration (length/best)"
        lines = [head]
        for r in table:
            lines.append(
                "  ".join(
                    [r[0].ljust(widths[0])] + [r[i].rjust(widths[i]) for i in range(1, len(r))]
                )
            )
        failed = [(s["config"], s["failures"]) for s in rows if s.get("failures")]
        if failed:
            lines.append("failed runs:")
            lines += [f"  {c}: {_failures(f)}" for c, f in failed]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) if parts else "the store holds no runs"


def summary_csv(summary: Sequence[dict[str, Any]]) -> str:
    """The summary as CSV text (:data:`SUMMARY_COLUMNS`; empty fields for unknown values).

    ``failures`` is ``status:count`` pairs separated by spaces.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for s in summary:
        cells = []
        for c in SUMMARY_COLUMNS:
            v = s.get(c)
            if c == "failures":
                v = " ".join(f"{k}:{n}" for k, n in (v or {}).items())
            cells.append("" if v is None else v)
        w.writerow(cells)
    return buf.getvalue()


def write_summary_csv(path: str | os.PathLike[str], summary: Sequence[dict[str, Any]]) -> None:
    """:func:`summary_csv` into a file, atomically."""
    with OutputSet([path]) as out:
        out.write_bytes(path, summary_csv(summary).encode())
        out.commit()


# ------------------------------------------------------------------ figures
#: colours of the outcome bars: success, then the failures in order of count
STATUS_COLOURS = ("#3a8a4f", "#d9822b", "#c23b3b", "#7d5ba6", "#3f7fbf", "#8c8c8c", "#b8a23a")


def _stem(name: str) -> str:
    stem = Path(name.split(" [")[0]).stem or "map"
    tag = name.split(" [")[1].rstrip("]") if " [" in name else ""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem + (f"-{tag}" if tag else ""))


def figure_paths(path: str | os.PathLike[str], maps: Sequence[MapRuns]) -> list[Path]:
    """The PNG file of each map: ``path`` for one map, ``<stem>-<map>.png`` beside it for more.

    Examples
    --------
    >>> [p.name for p in figure_paths("out/d.png", [MapRuns("a.map"), MapRuns("b.yaml")])]
    ['d-a.png', 'd-b.png']
    """
    p = Path(path)
    if len(maps) == 1:
        return [p]
    out, seen = [], set()
    for mp in maps:
        name = f"{p.stem}-{_stem(mp.name)}"
        while name in seen:
            name += "_"
        seen.add(name)
        out.append(p.with_name(name + p.suffix))
    return out


def _panels(mp: MapRuns) -> list[Metric]:
    """The metrics drawn for a map: each that has a value for some configuration."""
    out = []
    for m in METRICS:
        if m.key == "nodes":
            continue  # in the table and the page; five panels and the outcome fit a row pair
        if any(mp.values(m, c) for c in mp.configs):
            out.append(m)
    return out


def map_figure(mp: MapRuns, title: str = "") -> Any:
    """One map's figure: outcomes per configuration and a box plot per metric.

    Configurations are rows (the same order in every panel); each metric's
    panel shows the box (quartiles, whiskers at 1.5 IQR), the median and the
    runs as points, and how many values each box holds when some runs have none.
    """
    # matplotlib: loaded only when a figure is drawn
    import matplotlib.pyplot as plt

    configs = list(mp.configs)
    panels = _panels(mp)
    # the outcome and up to five metrics in 2 x 3 panels; six metrics in 2 x 4
    ncols = min(3 if len(panels) <= 5 else 4, 1 + len(panels))
    nrows = math.ceil((1 + len(panels)) / ncols)
    row_h = 0.9 + 0.32 * len(configs)
    label_w = min(3.2, 0.9 + 0.075 * max(len(c) for c in configs))
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(label_w + 3.6 * ncols, 0.6 + row_h * nrows),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    ys = list(range(len(configs)))
    flat = list(axes.ravel())
    _outcome_panel(flat[0], mp, configs)
    for ax, m in zip(flat[1:], panels, strict=False):
        data = [mp.values(m, c) for c in configs]
        _box_panel(ax, m, data, [len(mp.configs[c]) for c in configs])
    for ax in flat[1 + len(panels) :]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_yticks(ys, configs)
    axes[0][0].set_ylim(len(configs) - 0.5, -0.5)
    for ax in flat:
        ax.tick_params(axis="y", length=0)
    fig.suptitle(title or f"{mp.name}: {mp.runs} runs, {len(configs)} planner configurations")
    return fig


def status_colours(mp: MapRuns) -> dict[str, str]:
    """The statuses of a map's runs (success first, then as they come) and their colours."""
    order = [SUCCESS] if any(mp.statuses(c).get(SUCCESS) for c in mp.configs) else []
    for c in mp.configs:
        order += [st for st in mp.statuses(c) if st not in order]
    # success keeps its green whether or not it is there
    first = 0 if order[:1] == [SUCCESS] else 1
    return {st: STATUS_COLOURS[(i + first) % len(STATUS_COLOURS)] for i, st in enumerate(order)}


def _outcome_panel(ax: Any, mp: MapRuns, configs: list[str]) -> None:
    # matplotlib: loaded only when a figure is drawn
    from matplotlib.transforms import offset_copy

    colours = status_colours(mp)
    order = list(colours)
    for y, c in enumerate(configs):
        counts = mp.statuses(c)
        n = sum(counts.values())
        left = 0.0
        for st in order:
            share = 100.0 * counts.get(st, 0) / n
            if share:
                ax.barh(y, share, left=left, color=colours[st], height=0.7, label=st)
                left += share
        ok = counts.get(SUCCESS, 0)
        ax.text(101, y, f"{ok}/{n}", va="center", fontsize=8)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    # below the tick labels, whatever the panel's height: an offset in points
    below = offset_copy(ax.transAxes, fig=ax.figure, y=-16, units="points")
    ax.legend(
        uniq.values(),
        uniq.keys(),
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        bbox_transform=below,
        ncol=min(3, len(uniq)),
        frameon=False,
    )
    ax.set_xlim(0, 118)
    ax.set_xticks([0, 25, 50, 75, 100])
    ax.set_title("outcome (% of runs; solved/runs)", fontsize=10)
    ax.grid(alpha=0.3, axis="x")


def _box_panel(ax: Any, m: Metric, data: list[list[float]], runs: list[int]) -> None:
    # matplotlib: loaded only when a figure is drawn
    import matplotlib

    filled = [d if d else [math.nan] for d in data]
    # the keyword for horizontal boxes changed in matplotlib 3.10 (vert= is deprecated)
    horizontal: dict[str, Any] = (
        {"orientation": "horizontal"} if matplotlib.__version_info__ >= (3, 10) else {"vert": False}
    )
    ax.boxplot(
        filled,
        positions=list(range(len(data))),
        **horizontal,
        widths=0.6,
        showfliers=False,
        medianprops={"color": "#1d2521", "linewidth": 1.6},
        boxprops={"color": "#3073ba"},
        whiskerprops={"color": "#3073ba"},
        capprops={"color": "#3073ba"},
        patch_artist=True,
    )
    for patch in ax.patches:
        patch.set_facecolor("#cfe3f3")
    for y, d in enumerate(data):
        if not d:
            ax.text(0.5, y, "no values", va="center", ha="center", fontsize=8, color="#777",
                    transform=ax.get_yaxis_transform())  # fmt: skip
            continue
        # points spread by a fixed pattern (golden ratio), so that the figure is reproducible
        offsets = [((i * 0.618034) % 1.0 - 0.5) * 0.45 for i in range(len(d))]
        ax.scatter(d, [y + o for o in offsets], s=5, color="#1d2521", alpha=0.35, lw=0)
        if len(d) != runs[y]:
            ax.text(1.01, y, f"n={len(d)}", va="center", fontsize=7, color="#555",
                    transform=ax.get_yaxis_transform())  # fmt: skip
    if m.log:
        ax.set_xscale("log")
    else:
        ax.ticklabel_format(axis="x", useOffset=False)
    better = "lower is better" if m.lower else "higher is better"
    ax.set_title(f"{m.label}\n({better})", fontsize=10)
    ax.grid(alpha=0.3, axis="x")


def plot_store(
    store: Store, path: str | os.PathLike[str], *, maps: Sequence[str] | None = None
) -> list[Path]:
    """One figure per map (:func:`map_figure`): PNG files (:func:`figure_paths`) or one PDF.

    ``path`` ending in ``.pdf`` gets one page per map; ``.png`` one file per map.
    ``maps`` picks maps by name. Every file is written, or none. Returns the files.
    """
    # matplotlib: loaded only when a figure is drawn
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from forestnav.plotting import figure_png

    groups = select_maps(by_map(store.iter_rows()), maps)
    target = Path(path)
    if not groups:
        raise StoreError(f"{store.path} holds no runs to draw")
    with OutputSet() as out:
        if target.suffix.lower() == ".pdf":
            with out.open(target, "wb") as fh, PdfPages(fh) as pdf:
                for mp in groups:
                    fig = map_figure(mp)
                    pdf.savefig(fig, bbox_inches="tight")
                    plt.close(fig)
            return out.commit()
        files = figure_paths(target, groups)
        for f in files:
            out.add(f)
        for mp, f in zip(groups, files, strict=True):
            out.write_bytes(f, figure_png(map_figure(mp)))
        return out.commit()


def select_maps(groups: list[MapRuns], names: Sequence[str] | None) -> list[MapRuns]:
    """The maps named (all when ``names`` is empty); a one-line error for a name not stored."""
    if not names:
        return groups
    known = {g.name: g for g in groups}
    for n in names:
        if n not in known:
            have = ", ".join(known) or "none"
            raise StoreError(f"the store holds no map {n!r}; its maps: {have}")
    return [known[n] for n in names]
