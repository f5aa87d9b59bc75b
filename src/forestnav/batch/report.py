"""A store as one HTML page that reads offline, laid out like OMPL's Planner Arena.

Per map: the summary table (:func:`~forestnav.batch.summary.summarize`), the
outcome of every configuration's runs by status, and one plot per metric
(:data:`~forestnav.batch.summary.METRICS`): a box per configuration (quartiles,
whiskers at the farthest values within 1.5 IQR, the median as a bar) over its
runs drawn as points, each with its query and value as a tooltip, and how many
values each box holds (a box over the solved runs hides the unsolved ones: the
outcome bars beside it say how many there were). Then the planner
configurations (their resolved parameters) and the campaign's invocations
(the ``experiments`` table, with each spec).

The page is one file: the plots are inline SVG drawn here (no matplotlib
needed), styles inline, no script, and nothing is fetched from anywhere.
Read from the store only; nothing here runs a planner.
"""

from __future__ import annotations

import html
import json
import math
import os
import statistics
import time
from collections.abc import Sequence
from typing import Any

from forestnav import __version__
from forestnav.batch.store import Store
from forestnav.batch.summary import (
    METRICS,
    SUCCESS,
    MapRuns,
    Metric,
    best_cells,
    by_map,
    cell,
    number,
    select_maps,
    status_colours,
    summarize,
)
from forestnav.fileio import OutputSet

__all__ = ["MAX_POINTS", "summary_html", "write_summary_html"]

#: most points drawn per box (evenly spaced in value order beyond that; the box uses all)
MAX_POINTS = 250

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; color: #1d2521; margin: 1.5em auto;
  max-width: 1500px; padding: 0 1.2em; }
h1, h2, h3 { color: #24412f; margin-bottom: 0.3em; }
h2 { border-top: 2px solid #cfd6d1; padding-top: 0.6em; margin-top: 1.6em; }
nav a { margin-right: 1em; }
.sub { color: #5b6a61; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 13px; }
th, td { border: 1px solid #cfd6d1; padding: 3px 7px; text-align: right; }
td { white-space: nowrap; }
th { background: #eef2ef; vertical-align: bottom; max-width: 7.5em; }
.wide { overflow-x: auto; max-width: 100%; }
td:first-child, th:first-child { text-align: left; }
td.best { font-weight: 700; background: #e3f1e6; }
.plots { display: flex; flex-wrap: wrap; gap: 12px; }
.plot { border: 1px solid #dde3de; background: #fff; }
.plot h3 { font-size: 13px; margin: 4px 8px 0; color: #1d2521; }
.plot p { font-size: 12px; margin: 0 8px; color: #5b6a61; }
svg text { font: 11px system-ui, sans-serif; fill: #1d2521; }
svg .tick { fill: #5b6a61; }
pre { background: #f4f6f4; padding: 0.6em; overflow-x: auto; font-size: 12px; }
details { margin: 0.4em 0; }
.failed { font-size: 13px; color: #7a3b12; }
dl { display: grid; grid-template-columns: max-content auto; gap: 2px 12px; font-size: 13px; }
dt { font-weight: 600; }
"""

#: summary key -> (heading, tooltip, format, which is best, averaged over own solved runs)
_COLUMNS: dict[str, tuple[str, str, str, str, bool]] = {
    "config": ("planner", "planner name and the parameters the spec set", "", "", False),
    "runs": ("runs", "stored runs", "", "", False),
    "success_rate": ("success", "share of the runs with a path", "pct", "max", False),
    "median_time_s": (
        "time (ms)",
        "median planner time over the runs with a result",
        "ms",
        "min",
        False,
    ),
    "mean_length_m": ("length (m)", "mean path length of the solved runs", ".2f", "min", True),
    "mean_turning_deg": (
        "turning (deg)",
        "mean total turning angle of the solved runs",
        ".1f",
        "min",
        True,
    ),
    "mean_clearance_m": (
        "clearance (m)",
        "mean of each solved path's closest approach to an obstacle",
        ".3f",
        "max",
        True,
    ),
    "min_clearance_m": (
        "least clearance (m)",
        "the closest any solved path came to an obstacle",
        ".3f",
        "max",
        True,
    ),
    "length_vs_best": (
        "length / shortest",
        "mean over the queries every configuration solved of the length over the "
        "shortest length found for that query",
        ".4f",
        "min",
        False,
    ),
    "mean_expanded": ("nodes", "mean nodes expanded", ".0f", "min", False),
    "mean_rel_length": (
        "length / optimal",
        "mean length over the known optimum (scenario runs)",
        ".4f",
        "min",
        True,
    ),
    "collisions": ("collisions", "solved paths the dense re-check refused", "", "", False),
    "errors": ("errors", "runs that raised (status error)", "", "", False),
}


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


# ---------------------------------------------------------------- the axes
def _nice_ticks(lo: float, hi: float, log: bool) -> list[float]:
    """Round tick values covering ``[lo, hi]`` (decades, with 2 and 5 on short log ranges)."""
    if log:
        a, b = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
        steps = (1.0,) if b - a > 2 else (1.0, 2.0, 5.0)
        ticks = [m * 10.0**k for k in range(a, b + 1) for m in steps]
        inside = [t for t in ticks if lo <= t <= hi]
        return inside if len(inside) >= 2 else [lo, hi]
    if hi <= lo:
        return [lo]
    raw = (hi - lo) / 5
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step) * step
    ticks = []
    t = first
    while t <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(t) < 1e-12 * step else t)
        t += step
    return ticks


def _tick_texts(ticks: Sequence[float], log: bool) -> list[str]:
    """Tick labels: as many decimals as the step needs (linear), plain numbers (log).

    >>> _tick_texts([0.25, 0.5, 0.75], False), _tick_texts([0.1, 1, 10, 1e6], True)
    (['0.25', '0.50', '0.75'], ['0.1', '1', '10', '1e+06'])
    """
    if log or len(ticks) < 2:
        return [f"{t:g}" for t in ticks]
    step = min(abs(b - a) for a, b in zip(ticks, ticks[1:], strict=False)) or 1.0
    decimals = 0
    while decimals < 8 and abs(step * 10**decimals - round(step * 10**decimals)) > 1e-6:
        decimals += 1
    return [f"{t:.{decimals}f}" for t in ticks]


class _Axis:
    """Value -> pixel on ``[x0, x1]`` for the data range (padded), linear or log."""

    def __init__(self, values: Sequence[float], x0: float, x1: float, log: bool) -> None:
        lo, hi = min(values), max(values)
        self.log = log
        if log:
            lo, hi = math.log10(lo), math.log10(hi)
        pad = (hi - lo) * 0.05 or (abs(hi) * 0.1 if hi else 1.0)
        self.lo, self.hi = lo - pad, hi + pad
        self.x0, self.x1 = x0, x1

    def __call__(self, v: float) -> float:
        u = math.log10(v) if self.log else v
        return self.x0 + (u - self.lo) / (self.hi - self.lo) * (self.x1 - self.x0)

    def ticks(self) -> list[float]:
        lo, hi = (10.0**self.lo, 10.0**self.hi) if self.log else (self.lo, self.hi)
        return _nice_ticks(lo, hi, self.log)


def _box(values: Sequence[float]) -> tuple[float, float, float, float, float]:
    """Whisker low, first quartile, median, third quartile, whisker high (Tukey, 1.5 IQR)."""
    v = sorted(values)
    if len(v) == 1:
        return v[0], v[0], v[0], v[0], v[0]
    q1, med, q3 = statistics.quantiles(v, n=4, method="inclusive")
    reach = 1.5 * (q3 - q1)
    low = min(x for x in v if x >= q1 - reach)
    high = max(x for x in v if x <= q3 + reach)
    return low, q1, med, q3, high


def _drawn(values: list[tuple[float, str]]) -> list[tuple[float, str]]:
    """At most :data:`MAX_POINTS` points, evenly spaced in value order."""
    if len(values) <= MAX_POINTS:
        return values
    ranked = sorted(values)
    step = (len(ranked) - 1) / (MAX_POINTS - 1)
    return [ranked[round(i * step)] for i in range(MAX_POINTS)]


_LABEL_W = 190
_PLOT_W = 330
_ROW_H = 22
_TOP = 8
_BOTTOM = 34


def _label(text: str, limit: int = 30) -> str:
    short = text if len(text) <= limit else text[: limit - 1] + "…"
    return f"<text x='{_LABEL_W - 8}' text-anchor='end'>{_e(short)}<title>{_e(text)}</title></text>"


def _frame(n: int) -> tuple[int, int, float]:
    height = _TOP + _ROW_H * n + _BOTTOM
    width = _LABEL_W + _PLOT_W + 70
    return width, height, _TOP + _ROW_H * n


def metric_svg(mp: MapRuns, metric: Metric) -> tuple[str, int]:
    """One metric's box-and-point plot of a map (SVG) and the number of points drawn."""
    configs = list(mp.configs)
    points: dict[str, list[tuple[float, str]]] = {c: _points(mp, metric, c) for c in configs}
    every = [v for c in configs for v, _ in points[c]]
    width, height, base = _frame(len(configs))
    x0, x1 = _LABEL_W + 6, _LABEL_W + _PLOT_W
    axis = _Axis(every, x0, x1, metric.log)
    parts = [
        f"<svg width='{width}' height='{height}' viewBox='0 0 {width} {height}' role='img' "
        f"aria-label='{_e(metric.label)}'>",
        f"<rect x='{x0 - 6}' y='{_TOP - 4}' width='{x1 - x0 + 12}' height='{base - _TOP + 8}' "
        "fill='#fbfcfb' stroke='#cfd6d1'/>",
    ]
    ticks = axis.ticks()
    for t, text in zip(ticks, _tick_texts(ticks, metric.log), strict=True):
        x = axis(t)
        if x0 - 6 <= x <= x1 + 6:
            parts.append(
                f"<line x1='{x:.1f}' x2='{x:.1f}' y1='{_TOP - 4}' y2='{base + 4}' "
                "stroke='#e3e8e4'/>"
                f"<text class='tick' x='{x:.1f}' y='{base + 17}' text-anchor='middle'>"
                f"{text}</text>"
            )
    parts.append(
        f"<text x='{(x0 + x1) / 2:.0f}' y='{height - 3}' text-anchor='middle'>"
        f"{_e(metric.label)}{' (log scale)' if metric.log else ''}</text>"
    )
    drawn = 0
    for i, c in enumerate(configs):
        y = _TOP + _ROW_H * i + _ROW_H / 2
        parts.append(f"<g transform='translate(0 {y:.1f})'>{_label(c)}")
        vals = [v for v, _ in points[c]]
        runs = len(mp.configs[c])
        note = f"n={len(vals)}" if len(vals) != runs else ""
        if not vals:
            parts.append(
                f"<text x='{(x0 + x1) / 2:.0f}' y='4' text-anchor='middle' class='tick'>"
                f"no values (of {runs} runs)</text></g>"
            )
            continue
        lo, q1, med, q3, hi = (axis(v) for v in _box(vals))
        parts.append(
            f"<line x1='{lo:.1f}' x2='{hi:.1f}' y1='0' y2='0' stroke='#3073ba'/>"
            f"<line x1='{lo:.1f}' x2='{lo:.1f}' y1='-5' y2='5' stroke='#3073ba'/>"
            f"<line x1='{hi:.1f}' x2='{hi:.1f}' y1='-5' y2='5' stroke='#3073ba'/>"
            f"<rect x='{q1:.1f}' y='-7' width='{max(q3 - q1, 1):.1f}' height='14' "
            "fill='#cfe3f3' stroke='#3073ba'/>"
            f"<line x1='{med:.1f}' x2='{med:.1f}' y1='-7' y2='7' stroke='#1d2521' "
            "stroke-width='2'/>"
        )
        shown = _drawn(points[c])
        for k, (v, what) in enumerate(shown):
            dy = ((k * 0.618034) % 1.0 - 0.5) * 10  # a fixed spread (golden ratio)
            parts.append(
                f"<circle class='run' cx='{axis(v):.1f}' cy='{dy:.1f}' r='2' fill='#1d2521' "
                f"fill-opacity='0.4'><title>{_e(c)}: {_e(what)}: {number(v)}"
                f"{' ' + metric.unit if metric.unit else ''}</title></circle>"
            )
        drawn += len(shown)
        if len(shown) < len(vals):
            note = f"n={len(vals)}, {len(shown)} drawn"
        if note:
            parts.append(f"<text x='{x1 + 8}' y='4' class='tick'>{note}</text>")
        parts.append("</g>")
    parts.append("</svg>")
    return "".join(parts), drawn


def _query_text(r: dict[str, Any]) -> str:
    s = ",".join(str(r[k]) for k in ("start_x", "start_y", "start_z") if r.get(k) is not None)
    g = ",".join(str(r[k]) for k in ("goal_x", "goal_y", "goal_z") if r.get(k) is not None)
    src = f"{r['source']} #{r['query']}: " if r.get("source") and r.get("query") is not None else ""
    return f"{src}({s}) to ({g})"


def _points(mp: MapRuns, metric: Metric, config: str) -> list[tuple[float, str]]:
    """The values of a metric for one configuration with the query of each run."""
    return [(v, _query_text(r)) for v, r in mp.pairs(metric, config)]


def outcome_svg(mp: MapRuns) -> str:
    """The share of each configuration's runs per status, as stacked bars (SVG)."""
    configs = list(mp.configs)
    colour = status_colours(mp)
    order = list(colour)
    width, height, base = _frame(len(configs))
    height += 18 * math.ceil(len(order) / 3)
    x0, x1 = _LABEL_W + 6, _LABEL_W + _PLOT_W
    parts = [
        f"<svg width='{width}' height='{height}' viewBox='0 0 {width} {height}' role='img' "
        "aria-label='outcome'>"
    ]
    for t in (0, 25, 50, 75, 100):
        x = x0 + (x1 - x0) * t / 100
        parts.append(
            f"<line x1='{x:.1f}' x2='{x:.1f}' y1='{_TOP - 4}' y2='{base + 4}' stroke='#e3e8e4'/>"
            f"<text class='tick' x='{x:.1f}' y='{base + 17}' text-anchor='middle'>{t}%</text>"
        )
    for i, c in enumerate(configs):
        y = _TOP + _ROW_H * i + _ROW_H / 2
        counts = mp.statuses(c)
        n = sum(counts.values())
        parts.append(f"<g transform='translate(0 {y:.1f})'>{_label(c)}")
        left = float(x0)
        for st in order:
            k = counts.get(st, 0)
            if not k:
                continue
            w = (x1 - x0) * k / n
            parts.append(
                f"<rect class='outcome' data-status='{_e(st)}' x='{left:.1f}' y='-8' "
                f"width='{w:.1f}' height='16' fill='{colour[st]}'><title>{_e(c)}: {_e(st)} "
                f"{k} of {n} ({100 * k / n:.1f}%)</title></rect>"
            )
            left += w
        parts.append(
            f"<text x='{x1 + 8}' y='4' class='tick'>{counts.get(SUCCESS, 0)}/{n}</text></g>"
        )
    for j, st in enumerate(order):
        lx = x0 + (j % 3) * 150
        ly = base + 32 + 18 * (j // 3)
        parts.append(
            f"<rect x='{lx}' y='{ly - 9}' width='10' height='10' fill='{colour[st]}'/>"
            f"<text x='{lx + 14}' y='{ly}'>{_e(st)}</text>"
        )
    parts.append("</svg>")
    return "".join(parts)


# ---------------------------------------------------------------- the page
def _table(rows: list[dict[str, Any]]) -> str:
    cols = [k for k in _COLUMNS if k == "config" or any(s.get(k) is not None for s in rows)]
    own = {k for k in cols if _COLUMNS[k][4]}
    marks = best_cells(rows, {k: _COLUMNS[k][3] for k in cols}, own)
    head = "".join(f"<th title='{_e(_COLUMNS[k][1])}'>{_e(_COLUMNS[k][0])}</th>" for k in cols)
    body = []
    for s, mine in zip(rows, marks, strict=True):
        cells = []
        for k in cols:
            v = s.get(k)
            cls = " class='best'" if k in mine else ""
            cells.append(f"<td{cls}>{_e(cell(_COLUMNS[k][2], v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<div class='wide'><table class='summary'><tr>{head}</tr>{''.join(body)}</table></div>"


def _map_section(i: int, mp: MapRuns, rows: list[dict[str, Any]]) -> str:
    common = rows[0].get("common")
    sub = f"{mp.runs} runs, {len(mp.configs)} planner configurations"
    if common is not None:
        sub += f"; {common} queries solved by every configuration (compared in length / shortest)"
    parts = [
        f"<section class='map' id='map-{i}'><h2>{_e(mp.name)}</h2><p class='sub'>{_e(sub)}</p>",
        _table(rows),
        "<p class='sub'>Bold: the best of a column (the means over each configuration's own "
        "solved runs only when all solved the same queries).</p>",
    ]
    failed = [(s["config"], s["failures"]) for s in rows if s.get("failures")]
    if failed:
        items = "".join(
            f"<li>{_e(c)}: {_e(', '.join(f'{k} {v}' for k, v in f.items()))}</li>"
            for c, f in failed
        )
        parts.append(f"<div class='failed'>Failed runs by status:<ul>{items}</ul></div>")
    parts.append("<div class='plots'>")
    parts.append(
        "<div class='plot' data-metric='outcome'><h3>outcome</h3><p>share of the runs per "
        f"status; solved/runs</p>{outcome_svg(mp)}</div>"
    )
    for m in METRICS:
        if not any(mp.values(m, c) for c in mp.configs):
            continue
        svg, _ = metric_svg(mp, m)
        over = "solved runs" if m.solved else "runs with a result"
        better = "lower is better" if m.lower else "higher is better"
        parts.append(
            f"<div class='plot' data-metric='{m.key}'><h3>{_e(m.label)}</h3>"
            f"<p>over the {over}; {better}</p>{svg}</div>"
        )
    parts.append("</div></section>")
    return "".join(parts)


def _configurations(groups: Sequence[MapRuns]) -> str:
    seen: dict[str, str] = {}
    for mp in groups:
        for c, rs in mp.configs.items():
            seen.setdefault(c, str(rs[0].get("params") or "{}"))
    rows = []
    for c, params in seen.items():
        try:
            text = json.dumps(json.loads(params), sort_keys=True, indent=1)
        except ValueError:
            text = params
        rows.append(f"<details><summary>{_e(c)}</summary><pre>{_e(text)}</pre></details>")
    return "<h2 id='configurations'>Planner configurations</h2>" + "".join(rows)


def _when(t: Any) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(float(t))) if t else "-"


def _experiments(experiments: Sequence[dict[str, Any]]) -> str:
    if not experiments:
        return ""
    keys = ("id", "name", "started", "forestnav", "python", "hostname", "engine", "workers")
    head = "".join(f"<th>{k}</th>" for k in (*keys, "runs in the campaign"))
    body = []
    for e in experiments:
        cells = [_when(e.get(k)) if k == "started" else e.get(k) for k in keys]
        body.append(
            "<tr>" + "".join(f"<td>{_e(v)}</td>" for v in [*cells, e.get("runs_total")]) + "</tr>"
        )
    specs = []
    for e in experiments:
        if e.get("spec"):
            specs.append(
                f"<details><summary>spec of invocation {_e(e['id'])} ({_e(e.get('name'))})"
                f"</summary><pre>{_e(e['spec'])}</pre></details>"
            )
    return (
        "<h2 id='campaigns'>Invocations</h2><p class='sub'>Each run of a campaign into this "
        "store (the experiments table); a rerun adds a row and runs only what was missing.</p>"
        f"<table><tr>{head}</tr>{''.join(body)}</table>{''.join(specs)}"
    )


def summary_html(
    groups: Sequence[MapRuns],
    experiments: Sequence[dict[str, Any]] = (),
    *,
    title: str = "campaign",
) -> str:
    """The page of these maps' runs (see the module docstring)."""
    sections = []
    summary = summarize(r for mp in groups for rs in mp.configs.values() for r in rs)
    for i, mp in enumerate(groups):
        rows = [s for s in summary if s["map"] == mp.name]
        sections.append(_map_section(i, mp, rows))
    runs = sum(mp.runs for mp in groups)
    configs = len({c for mp in groups for c in mp.configs})
    nav = "".join(f"<a href='#map-{i}'>{_e(mp.name)}</a>" for i, mp in enumerate(groups))
    nav += "<a href='#configurations'>configurations</a>"
    if experiments:
        nav += "<a href='#campaigns'>invocations</a>"
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{_e(title)}: planner comparison</title><style>{_STYLE}</style></head><body>"
        f"<h1>{_e(title)}</h1><p class='sub'>{runs} runs on {len(groups)} maps, {configs} "
        f"planner configurations; written by forestnav {_e(__version__)} from the store, "
        "every number per map (never pooled).</p>"
        f"<nav>{nav}</nav>{''.join(sections)}{_configurations(groups)}"
        f"{_experiments(experiments)}</body></html>\n"
    )


def write_summary_html(
    store: Store,
    path: str | os.PathLike[str],
    *,
    maps: Sequence[str] | None = None,
    title: str | None = None,
) -> None:
    """Write the page of a store (all of it, or the maps named), atomically."""
    groups = select_maps(by_map(store.iter_rows()), maps)
    page = summary_html(groups, store.experiments(), title=title or store.path.name)
    with OutputSet([path]) as out:
        out.write_bytes(path, page.encode())
        out.commit()
