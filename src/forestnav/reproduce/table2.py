"""Table 2 / Fig. 7: the ablation on random 40% maps (section 3.2).

Design. For each grid size N in 20, 30, 40, 50: ``maps`` seeded random N x N
maps with exactly 40% obstacles, start at the top-left corner and goal at the
bottom-right (the paper's (1, N) and (N, 1)), kept free and connected by
:func:`~forestnav.maps.random_map`. On each map the paper's rows:

================  =====================================================
stage             planner configuration
================  =====================================================
traditional       ``astar`` (octile heuristic, no corner cutting)
opt1              ``improved`` with ``prune=none, smooth=false``
opt1+2            ``improved`` with ``smooth=false`` (``paper`` pruning)
opt1+2+3          ``improved`` (pruning + B-spline)
================  =====================================================

plus rows beyond the paper: ``opt1-steering`` (opt1 with the steering term
off), which isolates the steering heuristic; ``traditional-euclidean`` (A*
with the Euclidean instead of the octile heuristic; the paper does not say which
distance its traditional A* used, and the weaker Euclidean heuristic expands
more nodes, so it shows how much of a "reduction" depends on the baseline);
``opt1-k2`` and ``opt1+2+3-k2``, the paper's method at the steering weight
``k = 2`` (:data:`ALT_K`) beside the default ``k = 0.25`` that the Table 1
pipeline sweep selects (a greedier search, whose extra length pruning removes);
``bounded`` / ``bounded-search``, the ``improved_bounded`` pipeline and its
search alone (the heuristic's weight kept at least A*'s); and
``traditional+2+3``, traditional A* followed by the same pruning and B-spline
as opt1+2+3: the fair baseline for a flyable path, since a path that is to be
flown is pruned and smoothed whichever search found it. The paper compares its
pipeline only with bare A*; :data:`BASELINES` are the baselines its
opt1+2+3 and ``bounded`` are also judged against (:func:`summarize`,
``versus``).
Time is the planner's total time (search plus the post-processing of the
stage), the median of ``repeats`` runs.
Reductions are computed the paper's way: per size, ``(A* - stage) / A*`` of the
per-size means, then averaged over the four sizes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import forestnav.reproduce.paper as paper
from forestnav.batch.spec import MapSpec, RunSpec, build_map
from forestnav.maps.grid import GridMap
from forestnav.reproduce.common import (
    Context,
    Progress,
    group,
    mean,
    read_rows,
    write_json,
)

SIZES = [20, 30, 40, 50]
RATIO = 0.4
#: the other steering weight the ablation reports beside the default
ALT_K = 2.0
STAGES: dict[str, tuple[str, dict[str, Any]]] = {
    "traditional": ("astar", {}),
    "opt1": ("improved", {"prune": "none", "smooth": False}),
    "opt1+2": ("improved", {"smooth": False}),
    "opt1+2+3": ("improved", {}),
    "opt1-steering": ("improved", {"prune": "none", "smooth": False, "steering": False}),
    "traditional-euclidean": ("astar", {"heuristic": "euclidean"}),
    "opt1-k2": ("improved", {"prune": "none", "smooth": False, "k": ALT_K}),
    "opt1+2+3-k2": ("improved", {"k": ALT_K}),
    "bounded-search": ("improved_bounded", {"prune": "none", "smooth": False}),
    "bounded": ("improved_bounded", {}),
    "traditional+2+3": ("astar", {"prune": "paper", "smooth": True}),
}
#: the baselines of the verdicts: the paper's (octile A*, as we run it), the
#: Euclidean A* (what "distance-based" most likely meant), and the flyable A*
BASELINES = ("traditional", "traditional-euclidean", "traditional+2+3")
#: the stages judged against every baseline
JUDGED = ("opt1+2+3", "bounded")
PAPER_STAGES = ["traditional", "opt1", "opt1+2", "opt1+2+3"]
METRICS = {
    "time": "time_s",
    "search_time": "search_time_s",
    "nodes": "nodes",
    "turning_points": "turning_points",
    "length": "length",
    "total_turning_angle": "total_turning_angle_deg",
    "min_clearance_m": "min_clearance_m",
}


def specs(ctx: Context) -> list[RunSpec]:
    """Every run of the ablation: per size and map, each stage of :data:`STAGES`."""
    n_maps = 5 if ctx.quick else 50
    return [
        RunSpec.make(
            "table2",
            MapSpec("random", size, RATIO, seed),
            planner,
            params,
            repeats=ctx.repeats,
            labels={"pair": 0, "stage": stage},
            is_reference=stage == "traditional",
        )
        for size in SIZES
        for seed in range(n_maps)
        for stage, (planner, params) in STAGES.items()
    ]


def run(ctx: Context) -> list[dict[str, Any]]:
    """Run the ablation, streaming ``table2.csv``; write ``table2_paths.json``; returns the rows."""
    todo = specs(ctx)
    examples: dict[str, Any] = {}

    def keep_example(spec: RunSpec, row: dict[str, Any], result: Any) -> None:
        if spec.map.seed != 0:
            return
        built = build_map(spec.map)
        ex = examples.setdefault(
            str(spec.map.size),
            {
                "occupancy": np.packbits(built.grid.occupancy).tolist(),
                "shape": list(built.grid.shape),
                "start": list(built.start or ()),
                "goal": list(built.goal or ()),
                "paths": {},
            },
        )
        ex["paths"][dict(spec.labels)["stage"]] = result.path.tolist()

    with Progress(len(todo), "table2", ctx.progress) as bar:
        rows = ctx.run_specs(
            todo, ctx.out / "table2.csv", on_result=keep_example, progress=bar.update
        )
    write_json(ctx.out / "table2_paths.json", examples)
    return rows


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-size and overall means, the paper-style reductions and the collision count."""
    per_size: dict[str, dict[str, dict[str, float]]] = {}
    for (size, stage), rs in group(rows, "size", "stage"):
        ok = [r for r in rs if r["success"]]
        d = {name: mean(r[col] for r in ok) for name, col in METRICS.items()}
        d["success"] = len(ok) / len(rs)
        d["maps"] = len(rs)
        per_size.setdefault(str(size), {})[stage] = d
    stages = {}
    for stage in STAGES:
        rs = [r for r in rows if r["stage"] == stage and r["success"]]
        stages[stage] = {name: mean(r[col] for r in rs) for name, col in METRICS.items()}
    reduction = {
        stage: _reduction(per_size, stage, "traditional")
        for stage in STAGES
        if stage != "traditional"
    }
    versus = {
        base: {stage: _reduction(per_size, stage, base) for stage in JUDGED}
        for base in BASELINES
        if all(base in st for st in per_size.values())
    }
    maps = max((d["maps"] for s in per_size.values() for d in s.values()), default=0)
    return {
        "maps_per_size": int(maps),
        "stages": stages,
        "per_size": per_size,
        "reduction_pct": reduction,
        "versus_pct": versus,
        "paper_reduction_pct": paper.TABLE2_HEADLINE,
        "collisions": int(sum(bool(r["collision"]) for r in rows if r["success"])),
        "failures": int(sum(not r["success"] for r in rows)),
        "smoothing_fallbacks": int(sum(bool(r["smoothing_fallback"]) for r in rows)),
    }


def _reduction(
    per_size: dict[str, dict[str, dict[str, float]]], stage: str, base: str
) -> dict[str, float]:
    """The paper's reduction of ``stage`` against ``base``: per size ``(base - stage) / base``
    of the per-size means, averaged over the sizes (percent; positive = ``stage`` is less)."""
    red = {}
    for name in ("nodes", "time", "search_time", "turning_points", "length", "total_turning_angle"):
        vals = []
        for st in per_size.values():
            t = st.get(base, {}).get(name)
            v = st.get(stage, {}).get(name)
            if v is not None and t:
                vals.append(100.0 * (t - v) / t)
        red[name] = float(np.mean(vals)) if vals else float("nan")
    return red


_BASE_LABELS = {
    "traditional": "octile A* (our traditional row)",
    "traditional-euclidean": "Euclidean A*",
    "traditional+2+3": "A* + the same pruning and B-spline (flyable)",
}


def verdicts(s: dict[str, Any]) -> list[str]:
    """Markdown lines: the paper's claims (time, nodes, length, turning) against each baseline."""
    p = paper.TABLE2_HEADLINE
    lines = [
        "Against which A*? The paper's claims for opt1+2+3 (nodes -"
        f"{p['nodes']:.2f}%, time -{p['time']:.2f}%, length -{p['length']:.2f}%, total "
        f"turning angle -{p['total_turning_angle']:.2f}%) against each baseline we run "
        "(positive = fewer/faster/shorter than the baseline):",
        "",
        "| stage | versus | nodes | time | length | total turning angle | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for base, per in s.get("versus_pct", {}).items():
        for stage, red in per.items():
            held = [k for k in ("nodes", "time", "length", "total_turning_angle") if red[k] > 0]
            verdict = (
                "wins on every count"
                if len(held) == 4
                else (
                    "wins on " + ", ".join(k.replace("_", " ") for k in held)
                    if held
                    else "loses on every count"
                )
            )
            lines.append(
                f"| {stage} | {_BASE_LABELS.get(base, base)} | {red['nodes']:.2f}% | "
                f"{red['time']:.2f}% | {red['length']:.2f}% | "
                f"{red['total_turning_angle']:.2f}% | {verdict} |"
            )
    lines.append("")
    return lines


def figures(ctx: Context) -> list[str]:
    """One Fig. 7 analogue per size (the four stages on the seed-0 map) and a reduction chart."""
    import json

    import matplotlib.pyplot as plt

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import draw_map, draw_paths, save_figure

    files = []
    ex = json.loads((ctx.out / "table2_paths.json").read_text())
    for size, e in ex.items():
        h, w = e["shape"]
        occ = np.unpackbits(np.array(e["occupancy"], np.uint8))[: h * w].reshape(h, w) > 0
        grid = GridMap(occ)
        fig, axes = plt.subplots(1, 4, figsize=(18, 5))
        for ax, stage in zip(axes, PAPER_STAGES, strict=True):
            draw_map(ax, grid)
            p = np.asarray(e["paths"][stage])
            draw_paths(
                ax,
                {stage: p},
                e["start"],
                e["goal"],
                styles={
                    stage: {
                        "color": "tab:red",
                        "lw": 2.0,
                        "label": stage,
                        "marker": "o" if stage == "opt1+2" else None,
                        "ms": 3,
                    }
                },
            )
            ax.set_title(stage)
        fig.suptitle(f"Fig. 7 analogue: {size}x{size}, 40% obstacles, seed 0")
        name = f"table2_fig7_{size}.png"
        save_figure(fig, ctx.out / name)
        files.append(name)
    s = summarize(read_rows(ctx.out / "table2.csv"))
    names = ["nodes", "time", "length", "total_turning_angle"]
    ours = [s["reduction_pct"]["opt1+2+3"][n] for n in names]
    theirs = [paper.TABLE2_HEADLINE[n] for n in names]
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(names))
    ax.bar(x - 0.2, ours, 0.4, label="forestnav")
    ax.bar(x + 0.2, theirs, 0.4, label="paper")
    ax.set_xticks(x, names)
    ax.set_ylabel("mean reduction vs traditional A* (%)")
    ax.set_title("Optimizations 1+2+3 versus traditional A*")
    ax.legend()
    save_figure(fig, ctx.out / "table2_reductions.png")
    files.append("table2_reductions.png")
    return files


def report(s: dict[str, Any]) -> str:
    """Markdown section: Table 2 beside the paper, the reductions and the gaps."""
    lines = [
        "## Table 2: ablation on random 40% maps (section 3.2)",
        "",
        f"{s['maps_per_size']} seeded maps per size, start top-left, goal bottom-right. "
        "Ours: means over the maps (time in ms, compiled). Paper: one map per size "
        "(time in s, MATLAB). Turning points of the smoothed curve count kinks only "
        "(heading change > 30 degrees at a sample, see `forestnav.metrics`).",
        "",
        "| size | stage | time (ms) | search (ms) | nodes | turning pts | length "
        "| turning angle (deg) | min clearance (m) | paper: time (s) | nodes | turning pts "
        "| length | angle |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for size, st in s["per_size"].items():
        for stage in STAGES:
            d = st.get(stage)
            if d is None:
                continue
            pp = paper.TABLE2.get(int(size), {}).get(stage)
            ptxt = (
                f"{pp[0]:.2f} | {pp[1]} | {pp[2]} | {pp[3]:.2f} | {pp[4]:.2f}"
                if pp
                else "- | - | - | - | -"
            )
            lines.append(
                f"| {size} | {stage} | {d['time'] * 1e3:.3f} | {d['search_time'] * 1e3:.3f} | "
                f"{d['nodes']:.1f} | "
                f"{d['turning_points']:.1f} | {d['length']:.2f} | "
                f"{d['total_turning_angle']:.1f} | {d['min_clearance_m']:.3f} | {ptxt} |"
            )
    lines += [
        "",
        "Average reduction versus traditional A* (paper's averaging over sizes):",
        "",
        "| stage | nodes | time | search time | turning points | length | total turning angle |",
        "|---|---|---|---|---|---|---|",
    ]
    for stage, red in s["reduction_pct"].items():
        lines.append(
            f"| {stage} | {red['nodes']:.2f}% | {red['time']:.2f}% | "
            f"{red['search_time']:.2f}% | "
            f"{red['turning_points']:.2f}% | {red['length']:.2f}% | "
            f"{red['total_turning_angle']:.2f}% |"
        )
    p = paper.TABLE2_HEADLINE
    lines.append(
        f"| paper, opt1+2+3 | {p['nodes']:.2f}% | {p['time']:.2f}% | - | - | "
        f"{p['length']:.2f}% | {p['total_turning_angle']:.2f}% |"
    )
    ours = s["reduction_pct"]["opt1+2+3"]
    lines += ["", "Where we agree and where we do not (opt1+2+3 versus the paper's headline):", ""]
    for name in ("nodes", "time", "length", "total_turning_angle"):
        gap = ours[name] - p[name]
        verdict = (
            "reproduced (within 5 points)"
            if abs(gap) <= 5
            else ("better than the paper" if gap > 0 else "**not reproduced**")
        )
        lines.append(
            f"- {name}: ours {ours[name]:.2f}%, paper {p[name]:.2f}% "
            f"({gap:+.2f} points): {verdict}."
        )
    alt = s["reduction_pct"].get("opt1+2+3-k2")
    if alt:
        lines.append(
            f"- at k = {ALT_K:g} (row opt1+2+3-k2): nodes {alt['nodes']:.2f}%, total turning "
            f"angle {alt['total_turning_angle']:.2f}%, length {alt['length']:.2f}% fewer/less/"
            "shorter than traditional A*; the default k comes from the Table 1 pipeline sweep."
        )
    ps = s["per_size"]
    for size in ("40", "50"):
        st = ps.get(size, {})
        if "opt1" in st and "traditional" in st:
            o, t = st["opt1"]["search_time"], st["traditional"]["search_time"]
            lines.append(
                f"- search time of opt1 at {size}x{size}: {o * 1e3:.4f} ms against traditional "
                f"A*'s {t * 1e3:.4f} ms ({o / t:.2f}x)."
            )
    lines += ["", *verdicts(s)]
    lines += ["Likely reasons for the gaps:", ""]
    ours_t = [ps[z]["traditional"]["nodes"] for z in ps if "traditional" in ps[z]]
    ours_o = [ps[z]["opt1"]["nodes"] for z in ps if "opt1" in ps[z]]
    pap_t = [paper.TABLE2[int(z)]["traditional"][1] for z in ps if int(z) in paper.TABLE2]
    pap_o = [paper.TABLE2[int(z)]["opt1"][1] for z in ps if int(z) in paper.TABLE2]
    if ours_t and pap_t:
        lines.append(
            f"- nodes: our traditional A* (octile heuristic, ties to the deeper node) expands "
            f"{np.mean(ours_t):.0f} nodes on average over the sizes, the paper's "
            f"{np.mean(pap_t):.0f} (on 50x50 it expands 1166 of about 1500 free cells, i.e. "
            "almost a uniform-cost search); our Optimization 1 expands "
            f"{np.mean(ours_o):.0f} against the paper's {np.mean(pap_o):.0f}. So our baseline "
            f"expands {np.mean(ours_t) / np.mean(pap_t):.2f}x the paper's and our improved "
            f"search {np.mean(ours_o) / np.mean(pap_o):.2f}x: most of the gap in the reduction "
            "is the stronger baseline. The paper does not state its A* heuristic or tie-breaking, "
            "and its maps are not published (the `traditional-euclidean` row shows the effect "
            "of a weaker heuristic)."
        )
    lines += [
        "- time: not comparable in kind. Our searches are compiled and take microseconds; "
        "the measured time is dominated by fixed per-call costs and, for opt1+2+3, by the "
        "pruning and B-spline verification, which the paper's MATLAB timing hides behind its "
        "search time (its time falls with the node count). The `search` column isolates the "
        "search itself.",
        "- length: our paths start from optimal A* paths and the B-spline stays within "
        "R = 0.6 cells of the pruned polyline (Eq. 7), so most of the length gain comes from "
        "pruning; a smaller gain than the paper's means its traditional A* paths were further "
        "from the shortest polyline than ours.",
        "- total turning angle: a curve that follows the pruned polyline turns through the same "
        "total angle at each corner, so smoothing hardly changes it; nearly all of the "
        "reduction comes from pruning, as in the paper's own opt1+2 -> opt1+2+3 rows.",
    ]
    lines += [
        "",
        f"Collisions on a dense re-check of every final path: {s['collisions']}; "
        f"failed runs: {s['failures']}; smoothing fallbacks: {s['smoothing_fallbacks']}.",
        "",
    ]
    return "\n".join(lines)
