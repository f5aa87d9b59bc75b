"""Table 1 / Fig. 5 / Fig. 6: the parameter sweep of the segmented evaluation (section 3.1).

Design. ``maps`` seeded random 30 x 30 maps with 40% obstacles; on each, a
start and a goal drawn at random among the cells (at least 15 cells apart;
:func:`~forestnav.maps.random_map` keeps them free and connected). For every
``(a, b, k)`` of the grid, the improved search (``improved_astar``: Eq. 3 with
the dynamic weight and the steering heuristic, no post-processing) is run and
its search time (median of ``repeats`` runs), nodes traversed (expanded) and
path length relative to the optimal A* length on the same query are recorded.

Selection rule (the paper picks the shortest relative length, section 3.1): the
smallest mean relative length; among the configurations within 0.5% of it, the
fewest mean nodes traversed, then the shortest mean time.

Beyond the paper, the steering weight ``k`` is also chosen by what the whole
pipeline delivers: on the same maps and queries, ``improved`` (the paper's
pipeline: search, Fig. 2b pruning, B-spline) and ``improved_bounded`` run at the
paper's ``a = 2, b = 1`` for every ``k`` of :data:`PIPELINE_K`, recording nodes,
search time and the *final* (pruned and smoothed) length relative to the optimal
A* length. The rule: the fewest mean nodes among the ``k`` whose mean final
length is within 0.5% of the best ``k``'s (stage ``pipeline`` of the rows).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

import forestnav.reproduce.paper as paper
from forestnav.batch.spec import MapSpec, RunSpec
from forestnav.planning.grid_search import ImprovedAStarConfig
from forestnav.reproduce.common import Context, Progress, group, mean, read_rows

A_VALUES = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
B_VALUES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
K_VALUES = [0.0, 0.25, 0.5, 1.0, 2.0]
PIPELINE_K = [0.0, 0.25, 0.5, 1.0, 2.0, 4.0]
PIPELINE_PLANNERS = ["improved", "improved_bounded"]
SIZE = 30
RATIO = 0.4
TOLERANCE = 0.005


def queries(n_maps: int, seed0: int = 0) -> list[MapSpec]:
    """The sweep's maps, each with the start and goal it keeps (seeded, repeatable)."""
    out = []
    for seed in range(seed0, seed0 + n_maps):
        rng = np.random.default_rng([seed, 7])
        while True:
            sx, sy, gx, gy = (int(v) for v in rng.integers(0, SIZE, 4))
            if math.dist((sx, sy), (gx, gy)) >= SIZE / 2:
                break
        out.append(MapSpec("random", SIZE, RATIO, seed, start=(sx, sy), goal=(gx, gy)))
    return out


def specs(ctx: Context) -> list[RunSpec]:
    """Every run of the sweep: per map the optimal A*, then each (a, b, k)."""
    n_maps = 6 if ctx.quick else 100
    ks = [0.0, 0.5] if ctx.quick else K_VALUES
    grid_abk = list(itertools.product(A_VALUES, B_VALUES, ks))
    out = []
    for i, m in enumerate(queries(n_maps)):
        out.append(
            RunSpec.make(
                "table1",
                m,
                "astar",
                repeats=ctx.repeats,
                labels={"pair": i, "stage": "optimal"},
                is_reference=True,
            )
        )
        out += [
            RunSpec.make(
                "table1",
                m,
                "improved_astar",
                {"a": a, "b": b, "k": k},
                repeats=ctx.repeats,
                labels={"pair": i, "stage": "sweep"},
            )
            for a, b, k in grid_abk
        ]
        out += [
            RunSpec.make(
                "table1",
                m,
                planner,
                {"k": k},
                repeats=ctx.repeats,
                labels={"pair": i, "stage": "pipeline"},
            )
            for planner in PIPELINE_PLANNERS
            for k in ([0.0, 0.25, 2.0] if ctx.quick else PIPELINE_K)
        ]
    return out


def run(ctx: Context) -> list[dict[str, Any]]:
    """Run the sweep, streaming ``table1.csv``; returns the rows."""
    todo = specs(ctx)
    with Progress(len(todo), "table1", ctx.progress) as bar:
        return ctx.run_specs(todo, ctx.out / "table1.csv", progress=bar.update)


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean time, nodes and relative length per (a, b, k), over the maps."""
    out = []
    for (a, b, k), rs in group([r for r in rows if r["stage"] == "sweep"], "a", "b", "k"):
        out.append(
            {
                "a": a,
                "b": b,
                "k": k,
                "maps": len(rs),
                "success": sum(bool(r["success"]) for r in rs),
                "time_s": mean(r["search_time_s"] for r in rs),
                "nodes": mean(r["nodes"] for r in rs),
                "rel_length": mean(r["rel_length"] for r in rs),
            }
        )
    return out


def select(agg: list[dict[str, Any]]) -> dict[str, Any]:
    """The configuration the sweep selects (module docstring)."""
    best = min(r["rel_length"] for r in agg)
    near = [r for r in agg if r["rel_length"] <= best * (1 + TOLERANCE)]
    return min(near, key=lambda r: (r["nodes"], r["time_s"]))


def pipeline_sweep(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (planner, k) of the ``pipeline`` stage: means of nodes, times and final lengths.

    ``rel_nodes`` is the mean nodes over the optimal A*'s mean nodes on the same maps.
    """
    opt = [r for r in rows if r["stage"] == "optimal" and r["success"]]
    astar_nodes = mean(r["nodes"] for r in opt)
    out = []
    pipe = [r for r in rows if r["stage"] == "pipeline"]
    for (planner, k), rs in group(pipe, "planner", "k"):
        ok = [r for r in rs if r["success"]]
        nodes = mean(r["nodes"] for r in ok)
        out.append(
            {
                "planner": planner,
                "k": k,
                "maps": len(rs),
                "success": len(ok),
                "collisions": sum(bool(r["collision"]) for r in ok),
                "nodes": nodes,
                "rel_nodes": nodes / astar_nodes if astar_nodes else float("nan"),
                "search_time_s": mean(r["search_time_s"] for r in ok),
                "time_s": mean(r["time_s"] for r in ok),
                "rel_length": mean(r["rel_length"] for r in ok),
                "turning_angle_deg": mean(r["total_turning_angle_deg"] for r in ok),
            }
        )
    return out


def select_k(agg: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per planner, the ``k`` of the pipeline rule (module docstring)."""
    out = {}
    for planner in sorted({r["planner"] for r in agg}):
        rs = [r for r in agg if r["planner"] == planner]
        best = min(r["rel_length"] for r in rs)
        near = [r for r in rs if r["rel_length"] <= best * (1 + TOLERANCE)]
        out[planner] = min(near, key=lambda r: (r["nodes"], r["k"]))
    return out


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The numbers of the report and ``summary.json`` (from the CSV rows only)."""
    pipe = pipeline_sweep(rows)
    agg = aggregate(rows)
    sel = select(agg)
    paper_ab = [r for r in agg if r["a"] == 2.0 and r["b"] == 1.0]
    k_at_paper = select(paper_ab) if paper_ab else None
    opt = [r for r in rows if r["stage"] == "optimal"]
    table = []
    for b, (pt, pn) in paper.TABLE1.items():
        rs = [
            r
            for r in agg
            if r["a"] == 2.0 and r["b"] == b and k_at_paper and r["k"] == k_at_paper["k"]
        ]
        if rs:
            table.append(
                {
                    "b": b,
                    "time_s": rs[0]["time_s"],
                    "nodes": rs[0]["nodes"],
                    "rel_length": rs[0]["rel_length"],
                    "paper_time_s": pt,
                    "paper_nodes": pn,
                }
            )
    return {
        "maps": len(opt),
        "optimal_astar": {
            "time_s": mean(r["search_time_s"] for r in opt),
            "nodes": mean(r["nodes"] for r in opt),
        },
        "selected": {
            "a": sel["a"],
            "b": sel["b"],
            "k": sel["k"],
            "rel_length": sel["rel_length"],
            "nodes": sel["nodes"],
            "time_s": sel["time_s"],
        },
        "k_at_paper_ab": None
        if k_at_paper is None
        else {
            "a": 2.0,
            "b": 1.0,
            "k": k_at_paper["k"],
            "rel_length": k_at_paper["rel_length"],
            "nodes": k_at_paper["nodes"],
            "time_s": k_at_paper["time_s"],
        },
        "table1": table,
        "grid": agg,
        "pipeline": pipe,
        "pipeline_selected": select_k(pipe) if pipe else {},
    }


def figures(ctx: Context, rows: list[dict[str, Any]] | None = None) -> list[str]:
    """Fig. 5 (heat maps of time and nodes), Fig. 6 (relative length) and the k sweep."""
    import matplotlib.pyplot as plt

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import save_figure

    rows = rows if rows is not None else read_rows(ctx.out / "table1.csv")
    s = summarize(rows)
    agg = s["grid"]
    k_sel = s["k_at_paper_ab"]["k"] if s["k_at_paper_ab"] else 0.0
    at_k = [r for r in agg if r["k"] == k_sel]
    a_vals = sorted({r["a"] for r in at_k})
    b_vals = sorted({r["b"] for r in at_k})

    def mat(key: str) -> np.ndarray:
        m = np.full((len(a_vals), len(b_vals)), np.nan)
        for r in at_k:
            m[a_vals.index(r["a"]), b_vals.index(r["b"])] = r[key]
        return m

    files = []
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (key, label, scale) in zip(
        axes,
        [
            ("time_s", "mean search time (ms)", 1e3),
            ("nodes", "mean nodes traversed", 1.0),
            ("rel_length", "mean length / optimal", 1.0),
        ],
        strict=True,
    ):
        m = mat(key) * scale
        im = ax.imshow(m, origin="lower", cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(b_vals)), [f"{b:g}" for b in b_vals])
        ax.set_yticks(range(len(a_vals)), [f"{a:g}" for a in a_vals])
        ax.set_xlabel("b")
        ax.set_ylabel("a")
        ax.set_title(label)
        for (i, j), v in np.ndenumerate(m):
            txt = f"{v:.3f}" if key == "rel_length" else f"{v:.3g}"
            ax.text(j, i, txt, ha="center", va="center", fontsize=6.5, color="w")
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"Fig. 5 analogue: {s['maps']} random 30x30 maps, 40% obstacles, k = {k_sel:g}")
    save_figure(fig, ctx.out / "table1_fig5_heatmaps.png")
    files.append("table1_fig5_heatmaps.png")

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for a in a_vals:
        rs = sorted([r for r in at_k if r["a"] == a], key=lambda r: r["b"])
        ax.plot([r["b"] for r in rs], [r["rel_length"] for r in rs], "o-", label=f"a = {a:g}")
    ax.set_xlabel("b")
    ax.set_ylabel("mean path length / optimal A* length")
    ax.set_title(f"Fig. 6 analogue: relative length (k = {k_sel:g})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, ctx.out / "table1_fig6_relative_length.png")
    files.append("table1_fig6_relative_length.png")

    rs = sorted([r for r in agg if r["a"] == 2.0 and r["b"] == 1.0], key=lambda r: r["k"])
    if rs:
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        ax.plot([r["k"] for r in rs], [r["nodes"] for r in rs], "o-", color="tab:blue")
        ax.set_xlabel("steering weight k")
        ax.set_ylabel("mean nodes traversed", color="tab:blue")
        ax2 = ax.twinx()
        ax2.plot([r["k"] for r in rs], [r["rel_length"] for r in rs], "s--", color="tab:red")
        ax2.set_ylabel("mean length / optimal", color="tab:red")
        ax.set_title("steering weight k at a = 2, b = 1")
        save_figure(fig, ctx.out / "table1_k_sweep.png")
        files.append("table1_k_sweep.png")
    if s["pipeline"]:
        files.append(_tradeoff_figure(ctx, s))
    return files


def _tradeoff_figure(ctx: Context, s: dict[str, Any]) -> str:
    """Nodes against final length per k, for both pipelines, with the paper's point."""
    import matplotlib.pyplot as plt

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import save_figure

    fig, ax = plt.subplots(figsize=(7, 4.8))
    for planner, style, dy in zip(PIPELINE_PLANNERS, ("o-", "s--"), (4, -11), strict=True):
        rs = sorted([r for r in s["pipeline"] if r["planner"] == planner], key=lambda r: r["k"])
        if not rs:
            continue
        line = ax.plot(
            [r["rel_nodes"] for r in rs], [r["rel_length"] for r in rs], style, label=planner
        )[0]
        for r in rs:
            ax.annotate(
                f"k={r['k']:g}",
                (r["rel_nodes"], r["rel_length"]),
                textcoords="offset points",
                xytext=(4, dy),
                fontsize=7,
                color=line.get_color(),
            )
        sel = s["pipeline_selected"].get(planner)
        if sel:
            ax.plot(sel["rel_nodes"], sel["rel_length"], "*", ms=14, color=line.get_color())
    head = paper.TABLE2_HEADLINE
    ax.plot(
        1 - head["nodes"] / 100,
        1 - head["length"] / 100,
        "kX",
        ms=10,
        label="paper, opt1+2+3 vs A* (Table 2, its own maps)",
    )
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.axvline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel("mean nodes traversed / optimal A*'s")
    ax.set_ylabel("mean final length / optimal A* length")
    ax.set_title(f"k trade-off, {s['maps']} random 30x30 maps (a = 2, b = 1; star: selected k)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, ctx.out / "table1_k_tradeoff.png")
    return "table1_k_tradeoff.png"


def report(s: dict[str, Any]) -> str:
    """Markdown section: Table 1 beside the paper, and the selection."""
    sel, kp = s["selected"], s["k_at_paper_ab"]
    lines = [
        "## Table 1: parameter determination (section 3.1)",
        "",
        f"{s['maps']} seeded random 30x30 maps, 40% obstacles, random start/goal >= 15 cells "
        "apart; improved search only (Eq. 3 + steering), no post-processing. Time is the "
        "median of repeated runs of the compiled search; the paper's is MATLAB.",
        "",
        "| b (a = 2) | our time (ms) | our nodes | our length / optimal | paper time (s) | "
        "paper nodes |",
        "|---|---|---|---|---|---|",
    ]
    for r in s["table1"]:
        lines.append(
            f"| {r['b']:g} | {r['time_s'] * 1e3:.3f} | {r['nodes']:.1f} | "
            f"{r['rel_length']:.4f} | {r['paper_time_s']:.3f} | {r['paper_nodes']} |"
        )
    lines += [
        "",
        f"Optimal A* on the same queries: {s['optimal_astar']['nodes']:.1f} nodes, "
        f"{s['optimal_astar']['time_s'] * 1e3:.3f} ms.",
        "",
        f"**Selected by our sweep** (shortest mean relative length, then fewest nodes within "
        f"{TOLERANCE:.1%}): a = {sel['a']:g}, b = {sel['b']:g}, k = {sel['k']:g} "
        f"(length / optimal {sel['rel_length']:.4f}, {sel['nodes']:.1f} nodes).",
    ]
    if kp:
        lines.append(
            f"At the paper's a = 2, b = 1 the sweep selects k = {kp['k']:g} "
            f"(length / optimal {kp['rel_length']:.4f}, {kp['nodes']:.1f} nodes)."
        )
    if (sel["a"], sel["b"]) != (2.0, 1.0):
        lines.append(
            f"Our sweep does **not** reproduce the paper's choice a = 2, b = 1: on our maps "
            f"a = {sel['a']:g}, b = {sel['b']:g} gives shorter paths. The planner keeps the "
            "paper's a = 2, b = 1 as defaults (Eq. 8, so that `improved` is the paper's "
            "algorithm) and takes k from the sweep at a = 2, b = 1; pass `--set a=... "
            "--set b=...` to use the sweep's choice."
        )
    else:
        lines.append("Our sweep reproduces the paper's choice a = 2, b = 1.")
    lines.append("")
    if s.get("pipeline"):
        lines += _pipeline_report(s)
    return "\n".join(lines)


def _pipeline_report(s: dict[str, Any]) -> list[str]:
    """The k sweep of the whole pipeline (beyond the paper)."""

    default_k = ImprovedAStarConfig().k
    lines = [
        "### k chosen by the whole pipeline (beyond the paper)",
        "",
        "Same maps and queries, a = 2, b = 1; the final path is the pruned and smoothed one. "
        "Nodes and lengths are relative to the optimal A* on the same query. Rule: the fewest "
        f"nodes among the k whose mean final length is within {TOLERANCE:.1%} of the best.",
        "",
        "| planner | k | nodes | nodes / A* | search (ms) | total (ms) | final length / optimal "
        "| turning angle (deg) | success | collisions |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(s["pipeline"], key=lambda r: (r["planner"], r["k"])):
        mark = (
            " (selected)" if s["pipeline_selected"].get(r["planner"], {}).get("k") == r["k"] else ""
        )
        lines.append(
            f"| {r['planner']} | {r['k']:g}{mark} | {r['nodes']:.1f} | {r['rel_nodes']:.3f} | "
            f"{r['search_time_s'] * 1e3:.3f} | {r['time_s'] * 1e3:.3f} | {r['rel_length']:.4f} | "
            f"{r['turning_angle_deg']:.1f} | {r['success']}/{r['maps']} | {r['collisions']} |"
        )
    lines.append("")
    for planner, sel in s["pipeline_selected"].items():
        verdict = (
            "the planner's default"
            if sel["k"] == default_k
            else f"**not** the planner's default k = {default_k:g}"
        )
        lines.append(
            f"- {planner}: the rule selects k = {sel['k']:g} ({verdict}): "
            f"{sel['nodes']:.1f} nodes, final length {sel['rel_length']:.4f} x optimal."
        )
    lines.append("")
    return lines
