"""Table 3 / Fig. 8: the algorithms on real forest maps (sections 2.4, 3.3).

Maps (:data:`SITES`). The paper's map is a plantation with trees in rows, so
the first and main site is the shared plantation plot
(``forest/TreeLS_square.laz``: 32 stems on a ~3 x 3 m grid, undergrowth at
1-3 m); the second is the TLS pine plot (``forest/treeiso_LPine1_demo.laz``),
a sparse natural stand. Each cloud goes through the ingest pipeline
(:func:`~forestnav.pointcloud.ingest.build_forest_grid`): heights above
ground, the trunk band 1.0-1.6 m, radius outlier removal, voxels, projection
and re-rasterisation to 246 x 200 cells, as in the paper. ``--cloud FILE``
runs one site on that cloud instead. A missing cloud is replaced by a
generated plantation map of the same size (:func:`~forestnav.maps.forest_map`)
and the report says so.

Coordinates. Pairs are given the paper's way, 1-based with y counted from the
bottom (its random maps start at (1, N), the top-left): cell = (X - 1, 200 - Y).
On the TLS plot they are the paper's four pairs; on the plantation they are the
paper's pairs too, except that the third (``(8, 112) -> (206, 138)``, nearly
along a row there) is made steeper, ``(8, 60) -> (206, 140)``, so that every
pair crosses the rows of trees. An endpoint that falls in an obstacle or
outside the scanned area is moved to the nearest free cell of the largest free
region, and the report says so.

Algorithms: traditional A*, the fixed-weight A* of ref. [38], RRT (mean over
``rrt_seeds`` seeds), APF, the improved A* (Optimizations 1+2+3), and Theta*.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

import forestnav.reproduce.paper as paper
from forestnav.batch.spec import MapSpec, RunSpec, build_map
from forestnav.errors import InvalidParameterError
from forestnav.fileio import data_path
from forestnav.maps.grid import GridMap
from forestnav.maps.io import load_grid, save_ros_yaml
from forestnav.reproduce.common import (
    Context,
    Progress,
    group,
    mean,
    read_rows,
    write_json,
)


@dataclass(frozen=True)
class Site:
    """One map of the comparison: a key, the cloud (in the shared data) and its pairs."""

    key: str
    cloud: tuple[str, ...]
    pairs: tuple[tuple[tuple[int, int], tuple[int, int]], ...]
    title: str


PLANTATION_PAIRS = (
    paper.TABLE3_PAIRS[0],
    paper.TABLE3_PAIRS[1],
    ((8, 60), (206, 140)),  # the paper's third pair, steeper: it crosses the rows
    paper.TABLE3_PAIRS[3],
)
SITES = (
    Site(
        "plantation",
        ("forest", "TreeLS_square.laz"),
        PLANTATION_PAIRS,
        "the plantation plot (trees in rows, as the paper's map)",
    ),
    Site(
        "tls", ("forest", "treeiso_LPine1_demo.laz"), tuple(paper.TABLE3_PAIRS), "the TLS pine plot"
    ),
)
#: the runs of each pair: stage -> (planner, parameters); the paper's five, then
#: beyond the paper Theta* (the any-angle reference), the Euclidean A* (the
#: paper's "distance-based" A* as we most likely read it), A* followed by the
#: same pruning and B-spline as the paper's pipeline (the fair baseline for a
#: flyable path) and the bounded pipeline (the heuristic's weight kept >= A*'s)
ALGORITHMS: dict[str, tuple[str, dict[str, Any]]] = {
    "astar": ("astar", {}),
    "weighted_astar": ("weighted_astar", {}),
    "rrt": ("rrt", {}),
    "apf": ("apf", {}),
    "improved": ("improved", {}),
    "theta_star": ("theta_star", {}),
    "astar_euclidean": ("astar", {"heuristic": "euclidean"}),
    "astar_flyable": ("astar", {"prune": "paper", "smooth": True}),
    "improved_bounded": ("improved_bounded", {}),
}
LABELS = {
    "astar": "traditional A*",
    "weighted_astar": "A* of ref. [38] (w = 1.5)",
    "rrt": "RRT",
    "apf": "APF",
    "improved": "improved A* (the paper's)",
    "theta_star": "Theta* (beyond the paper)",
    "astar_euclidean": "A*, Euclidean heuristic (beyond the paper)",
    "astar_flyable": "A* + pruning + B-spline (beyond the paper)",
    "improved_bounded": "improved, bounded weight (beyond the paper)",
}
COLORS = {
    "astar": "tab:blue",
    "weighted_astar": "tab:purple",
    "rrt": "tab:red",
    "apf": "tab:olive",
    "improved": "tab:green",
    "theta_star": "tab:orange",
    "astar_euclidean": "tab:cyan",
    "astar_flyable": "tab:gray",
    "improved_bounded": "tab:brown",
}
#: what the Fig. 8 analogues draw, in drawing order (the paper's method last, on top)
FIG_STAGES = ("astar", "weighted_astar", "rrt", "apf", "theta_star", "astar_flyable", "improved")
#: the baselines the paper's method is judged against under each site's table
BASELINES = ("astar", "astar_euclidean", "astar_flyable")


def sites(cloud: str | Path | None) -> list[tuple[Site, MapSpec]]:
    """The sites to run and their map specs (``cloud``: one site on that cloud instead)."""
    if cloud:
        path = Path(cloud)
        if not path.is_file():
            raise InvalidParameterError(f"cloud not found: {path}; give an existing --cloud file")
        site = Site(path.stem, (), tuple(paper.TABLE3_PAIRS), f"`{path.name}`")
        return [(site, MapSpec("cloud", path=str(path), shape=paper.TABLE3_SHAPE))]
    out = []
    for i, site in enumerate(SITES):
        path = data_path(*site.cloud)
        if path.is_file():
            spec = MapSpec("cloud", path=str(path), shape=paper.TABLE3_SHAPE)
        else:
            spec = MapSpec("plantation", seed=i, shape=paper.TABLE3_SHAPE, resolution=0.2)
        out.append((site, spec))
    return out


def describe_map(site: Site, spec: MapSpec, log: Any = print) -> tuple[str, dict[str, Any]]:
    """The map's source and facts for the report, logged once."""
    built = build_map(spec)
    g = built.grid
    if spec.kind == "cloud":
        band = built.info["band_m"]
        log(
            f"table3: {site.key} map from {Path(spec.path).name}: {g.width}x{g.height} cells "
            f"of {g.resolution:.3f} m, band {band[0]:g}-{band[1]:g} m"
        )
        return spec.path, built.info
    w, h = paper.TABLE3_SHAPE
    log(
        f"table3: no point cloud at {data_path(*site.cloud)}: using a GENERATED plantation "
        f"map {w}x{h} for {site.key} (set FORESTNAV_DATA or pass --cloud)"
    )
    return "generated", {"source": "generated", "generator": f"forest_map(seed={spec.seed})"}


def place(grid: GridMap, cell: tuple[int, int]) -> tuple[tuple[int, int], str]:
    """Move ``cell`` to the nearest free cell of the largest free region (with a note)."""
    labels = grid.components()
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = labels == int(np.argmax(sizes))
    x = min(max(cell[0], 0), grid.width - 1)
    y = min(max(cell[1], 0), grid.height - 1)
    if main[y, x] and (x, y) == tuple(cell):
        return (x, y), ""
    _, (iy, ix) = ndimage.distance_transform_edt(~main, return_indices=True)
    nx, ny = int(ix[y, x]), int(iy[y, x])
    why = "is an obstacle or unknown" if grid.occupancy[y, x] else "is cut off from the main region"
    return (nx, ny), f"cell {cell[0]},{cell[1]} {why}: moved to {nx},{ny}"


def pairs(grid: GridMap, site_pairs: Any = paper.TABLE3_PAIRS) -> list[dict[str, Any]]:
    """A site's start/goal pairs on ``grid``, each placed in the main free region."""
    out = []
    for ps, pg in site_pairs:
        s, ns = place(grid, paper.paper_to_cell(ps, grid.height))
        g, ng = place(grid, paper.paper_to_cell(pg, grid.height))
        out.append(
            {
                "paper_start": list(ps),
                "paper_goal": list(pg),
                "start": list(s),
                "goal": list(g),
                "notes": [n for n in (ns, ng) if n],
            }
        )
    return out


def _label(site: Site, spec: MapSpec) -> str:
    return Path(spec.path).name if spec.kind == "cloud" else f"generated-{site.key}"


def specs(ctx: Context, site: Site, spec: MapSpec, placed: list[dict[str, Any]]) -> list[RunSpec]:
    """Every run of one site: per pair each algorithm (RRT once per seed)."""
    rrt_seeds = 3 if ctx.quick else 20
    label = _label(site, spec)
    out = []
    for i, pinfo in enumerate(placed):
        s, g = tuple(pinfo["start"]), tuple(pinfo["goal"])
        for name, (planner, params) in ALGORITHMS.items():
            seeds = range(rrt_seeds) if planner == "rrt" else [None]
            for sd in seeds:
                p = dict(params) if sd is None else {**params, "seed": sd}
                out.append(
                    RunSpec.make(
                        "table3",
                        spec,
                        planner,
                        p,
                        start=s,
                        goal=g,
                        repeats=1 if planner == "rrt" else ctx.repeats,
                        labels={"map": label, "pair": i, "stage": name},
                        is_reference=name == "astar",
                    )
                )
    return out


def run(ctx: Context, cloud: str | Path | None = None) -> list[dict[str, Any]]:
    """Run the comparison on every site.

    Writes ``table3.csv`` (every site; the ``map`` column tells them apart),
    ``table3_sites.json`` (the sites in order) and per site
    ``table3_<key>_map.yaml`` and ``table3_<key>_paths.json``. Returns the rows.
    """
    todo: list[RunSpec] = []
    paths: dict[str, dict[str, Any]] = {}
    labels: dict[str, str] = {}
    metas: dict[str, dict[str, Any]] = {}
    for site, spec in sites(cloud):
        source, info = describe_map(site, spec, ctx.log)
        grid = build_map(spec).grid
        save_ros_yaml(
            grid,
            ctx.out / f"table3_{site.key}_map.yaml",
            unknown=grid.meta.get("unknown"),
            extra={"source": source},
        )
        placed = pairs(grid, site.pairs)
        for i, pinfo in enumerate(placed):
            for n in pinfo["notes"]:
                ctx.log(f"table3: {site.key} pair {i + 1}: {n}")
        todo += specs(ctx, site, spec, placed)
        labels[_label(site, spec)] = site.key
        paths[site.key] = {str(i): {} for i in range(len(placed))}
        metas[site.key] = {
            "key": site.key,
            "title": site.title,
            "map": f"table3_{site.key}_map.yaml",
            "source": source,
            "label": _label(site, spec),
            "info": info,
            "pairs": placed,
        }

    def keep_paths(run: RunSpec, row: dict[str, Any], res: Any) -> None:
        if dict(run.params).get("seed", 0) != 0 and run.planner == "rrt":
            return
        stage = dict(run.labels)["stage"]
        ex = paths[labels[row["map"]]][str(row["pair"])]
        ex[stage] = res.path.tolist()
        if res.stages:
            ex[stage + ":stages"] = {k: v.tolist() for k, v in res.stages.items()}

    with Progress(len(todo), "table3", ctx.progress) as bar:
        rows = ctx.run_specs(
            todo, ctx.out / "table3.csv", on_result=keep_paths, progress=bar.update
        )
    for key, meta in metas.items():
        write_json(ctx.out / f"table3_{key}_paths.json", {**meta, "paths": paths[key]})
    write_json(ctx.out / "table3_sites.json", list(metas))
    return rows


def summarize(rows: list[dict[str, Any]], meta: dict[str, Any]) -> dict[str, Any]:
    """One site's summary: the ``summary.json`` shape of the issue, plus the reductions."""
    rows = [r for r in rows if r["map"] == meta.get("label", r["map"])]
    pairs = []
    for i, pinfo in enumerate(meta["pairs"]):
        res: dict[str, Any] = {}
        for (name,), rs in group([r for r in rows if r["pair"] == i], "stage"):
            ok = [r for r in rs if r["success"]]
            res[name] = {
                "time_s": mean(r["time_s"] for r in ok),
                "length": mean(r["length"] for r in ok),
                "total_turning_angle_deg": mean(r["total_turning_angle_deg"] for r in ok),
                "min_clearance_m": mean(r["min_clearance_m"] for r in ok),
                "success": len(ok) == len(rs),
                "success_rate": len(ok) / len(rs),
                "runs": len(rs),
                "nodes": mean(r["nodes"] for r in ok),
            }
        pairs.append(
            {
                "start": pinfo["start"],
                "goal": pinfo["goal"],
                "paper_start": pinfo["paper_start"],
                "paper_goal": pinfo["paper_goal"],
                "notes": pinfo["notes"],
                "results": res,
                "paper": paper.TABLE3[i],
            }
        )
    reductions: dict[str, dict[str, float]] = {}
    for other in [a for a in ALGORITHMS if a != "improved"]:
        red: dict[str, float] = {}
        for key, col in (
            ("time", "time_s"),
            ("nodes", "nodes"),
            ("length", "length"),
            ("total_turning_angle", "total_turning_angle_deg"),
        ):
            vals = []
            for p in pairs:
                o = p["results"].get(other, {}).get(col)
                v = p["results"].get("improved", {}).get(col)
                if o and v is not None and o == o and v == v:
                    vals.append(100.0 * (o - v) / o)
            red[key] = float(np.mean(vals)) if vals else float("nan")
        reductions[other] = red
    h = meta.get("info", {})
    return {
        "key": meta.get("key", ""),
        "title": meta.get("title", ""),
        "map": {
            "source": meta["source"],
            "width": int(paper.TABLE3_SHAPE[0]),
            "height": int(paper.TABLE3_SHAPE[1]),
            **h,
        },
        "pairs": pairs,
        "improved_reduction_pct": reductions,
        "paper_improved_reduction_pct": paper.TABLE3_HEADLINE,
        "collisions": int(sum(bool(r["collision"]) for r in rows if r["success"])),
    }


def _metas(ctx: Context) -> list[dict[str, Any]]:
    keys = json.loads((ctx.out / "table3_sites.json").read_text())
    return [json.loads((ctx.out / f"table3_{k}_paths.json").read_text()) for k in keys]


def figures(ctx: Context) -> list[str]:
    """One Fig. 8 analogue per site and pair, drawn from the saved maps and paths."""
    import matplotlib.pyplot as plt

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import draw_map, draw_paths, save_figure

    files = []
    for meta in _metas(ctx):
        grid = load_grid(ctx.out / meta["map"])
        for i, pinfo in enumerate(meta["pairs"]):
            fig, ax = plt.subplots(figsize=(11, 8.5))
            draw_map(ax, grid, unknown=grid.meta.get("unknown"))
            got = meta["paths"][str(i)]
            ps = {n: np.asarray(got[n]) for n in FIG_STAGES if n in got}
            draw_paths(
                ax,
                ps,
                pinfo["start"],
                pinfo["goal"],
                styles={
                    n: {
                        "color": COLORS.get(n, "k"),
                        "lw": 2.6 if n == "improved" else 1.4,
                        "label": LABELS.get(n, n),
                    }
                    for n in ps
                },
            )
            ax.set_title(
                f"Fig. 8 analogue, {meta['key']} pair {i + 1}: paper "
                f"{tuple(pinfo['paper_start'])} -> {tuple(pinfo['paper_goal'])}; cells "
                f"{tuple(pinfo['start'])} -> {tuple(pinfo['goal'])}"
            )
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
            name = f"table3_{meta['key']}_fig8_pair{i + 1}.png"
            save_figure(fig, ctx.out / name)
            files.append(name)
    return files


def load_summary(ctx: Context) -> dict[str, Any]:
    """Summary from the written files only: the main site's, with every site under ``sites``."""
    rows = read_rows(ctx.out / "table3.csv")
    per = [summarize(rows, meta) for meta in _metas(ctx)]
    return {**per[0], "sites": per}


def report(s: dict[str, Any]) -> str:
    """Markdown section: Table 3 on every site, beside the paper."""
    parts = ["## Table 3: the forest maps (sections 2.4, 3.3)", ""]
    for site in s.get("sites", [s]):
        parts.append(_site_report(site))
    return "\n".join(parts)


def _verdicts(s: dict[str, Any]) -> list[str]:
    """The paper's headline claims against each baseline of :data:`BASELINES`, in words."""
    head = paper.TABLE3_HEADLINE["astar"]
    out = [
        f"Verdict. The paper claims its method is {head['time']:.2f}% faster, "
        f"{head['length']:.2f}% shorter and turns {head['total_turning_angle']:.2f}% less "
        "than traditional A*. On this map, the paper's pipeline against each baseline "
        "(the mean over the pairs of the ratio improved / baseline: below 1 is less):",
        "",
    ]
    red = s["improved_reduction_pct"]
    for base in BASELINES:
        r = red.get(base)
        if not r:
            continue
        parts = []
        for key, word in (
            ("time", "time"),
            ("nodes", "nodes"),
            ("length", "length"),
            ("total_turning_angle", "total turning angle"),
        ):
            v = r.get(key, float("nan"))
            if v == v:
                parts.append(f"{word} {1.0 - v / 100.0:.2f}x")
        out.append(f"- against {LABELS.get(base, base)}: " + ", ".join(parts) + ".")
    fly = red.get("astar_flyable", {})
    if fly:
        t = fly.get("time", float("nan"))
        out.append(
            "- so for a path that is to be flown (pruned and smoothed either way), the paper's "
            + (
                "search pays for itself here in time."
                if t > 0
                else "search does not pay for itself here: A* followed by the same pruning and "
                "B-spline is faster."
            )
        )
    out.append("")
    return out


def _site_report(s: dict[str, Any]) -> str:
    """One site's tables beside the paper."""
    m = s["map"]
    src = m["source"]
    lines = [f"### {s.get('title') or s.get('key', 'map')}", ""]
    if src == "generated":
        lines.append(
            "**No point cloud was available: this run used a GENERATED plantation map "
            "(246x200 cells of 0.2 m), not a real scan.**"
        )
    else:
        lines.append(
            f"Map: `{Path(src).name}` through the ingest pipeline, band "
            f"{m.get('band_m', ['?', '?'])[0]}-{m.get('band_m', ['?', '?'])[1]} m above ground, "
            f"re-rasterised to {m['width']}x{m['height']} cells of {m.get('cell_m', 0):.3f} m "
            f"(obstacles {m.get('obstacle_fraction', 0):.1%} of cells, outside the scan "
            f"{m.get('unknown_fraction', 0):.1%})."
        )
    lines += [
        "Paper coordinates (1-based, y from the bottom) map to cells as (X - 1, 200 - Y). "
        "The paper's obstacle layout is not published, so only the shape of the comparison "
        "can be reproduced, not the numbers; times are ours (compiled, ms) versus MATLAB (s).",
        "",
    ]
    for i, p in enumerate(s["pairs"]):
        lines.append(
            f"#### Pair {i + 1}: paper {tuple(p['paper_start'])} -> "
            f"{tuple(p['paper_goal'])}, cells {tuple(p['start'])} -> {tuple(p['goal'])}"
        )
        for n in p["notes"]:
            lines.append(f"- {n}")
        lines += [
            "",
            "| algorithm | time (ms) | length (cells) | turning angle (deg) | "
            "min clearance (m) | success | paper time (s) | paper length | paper angle |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for name, r in p["results"].items():
            pp = p["paper"].get(name)
            ptxt = f"{pp[0]:.2f} | {pp[1]:.2f} | {pp[2]:.2f}" if pp else "- | - | -"
            succ = "yes" if r["success"] else f"{r['success_rate']:.0%} of {r['runs']}"
            if r["success_rate"] and r["runs"] > 1:
                succ = f"{r['success_rate']:.0%} of {r['runs']} seeds"
            lines.append(
                f"| {LABELS.get(name, name)} | {r['time_s'] * 1e3:.2f} | {r['length']:.2f} | "
                f"{r['total_turning_angle_deg']:.2f} | {r['min_clearance_m']:.3f} | {succ} | "
                f"{ptxt} |"
            )
        lines.append("")
    lines += [
        "Average reduction of the improved A* versus each algorithm (ours / paper):",
        "",
        "| versus | time | nodes | length | total turning angle |",
        "|---|---|---|---|---|",
    ]
    for other, red in s["improved_reduction_pct"].items():
        pp = s["paper_improved_reduction_pct"].get(other) or {}

        def cell(key: str, red: dict[str, float] = red, pp: dict[str, float] = pp) -> str:
            theirs = f"{pp[key]:.2f}%" if key in pp else "-"
            return f"{red.get(key, float('nan')):.2f}% / {theirs}"

        lines.append(
            f"| {LABELS.get(other, other)} | {cell('time')} | {cell('nodes')} | "
            f"{cell('length')} | {cell('total_turning_angle')} |"
        )
    lines += ["", *_verdicts(s)]
    lines += [
        "",
        'Notes: the paper\'s Table 3 header names the weighted A* "reference [39]" while its '
        "text says [38] (Cao et al.); we use a fixed weight w = 1.5 because the paper gives "
        "none. RRT figures are means over the successful seeds. APF here is a compiled "
        "discrete descent with a virtual-obstacle escape, so it is fast, unlike the paper's "
        "slowest-of-all APF. Theta* is not in the paper; it is the any-angle reference that "
        "the improved pipeline's length should be compared with.",
    ]
    if m["source"] != "generated" and s.get("key") == "tls":
        lines.append(
            f"The TLS plot has {m.get('obstacle_fraction', 0):.1%} obstacle cells (a "
            "handful of trunks in a 15 x 12 m plot), much sparser than the paper's plantation "
            "map, so every planner's path is nearly straight and the turning-angle differences "
            "are driven by the few trunks and the scan's unknown border."
        )
    lines += ["", f"Collisions on a dense re-check of every path: {s['collisions']}.", ""]
    return "\n".join(lines)
