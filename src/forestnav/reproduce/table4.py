"""Table 4 (beyond the paper): the Table 3 comparison in 3D, against 2D slices at the same heights.

Maps. The three shared clouds (the TLS pine plot ``treeiso_LPine1_demo.laz``, the
plantation plot ``TreeLS_square.laz`` and the MLS stand
``spanner_MLSSparseCloud.laz``) through ``ingest --3d``
(:func:`~forestnav.pointcloud.voxelmap.ingest_voxels`): voxels of
:data:`CELL_M` over the band :data:`BAND_M` above ground, a
:class:`~forestnav.batch.spec.MapSpec` of kind ``cloud3d``.

Queries. At each flight height of :data:`HEIGHTS_M`, two pairs across the plot
(near opposite corners, and the other diagonal), both ends at that height and
placed in the largest free region of the *band* map below, so that every variant
has a path.

Variants. Every planner keeps the same margin, :data:`CLEARANCE_M` (a ball in
3D, a disk in 2D):

* ``3d``: the 3D planners on the voxel map (A*, the paper's pipeline ``improved``
  with its 30 degree climb limit, ``improved_bounded``, Theta*, RRT), free to climb
  over undergrowth and duck under crowns;
* ``slice``: the 2D planners on the one layer at the flight height (the paper's
  method, at one height);
* ``band``: the 2D planners on the layers within the margin above and below the
  flight height, projected (a 2D map that knows what a flight at that height can
  touch).

A 2D path is flown at its height: it is lifted to the layer and measured like the
3D paths, in 3D. ``collision`` re-checks every path with the 3D walker against
the map inflated by the margin, so a slice path that passes under a branch that
reaches within the margin of the flight height counts as a collision. Lengths,
turning angles, climbs and clearances are in metres and degrees
(:func:`~forestnav.metrics.path_metrics`); ``nodes`` are the nodes expanded.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from forestnav.batch.rows import OUTCOME
from forestnav.batch.spec import MapSpec, RunSpec, build_voxels, grid_of
from forestnav.collision.checker import GridChecker
from forestnav.fileio import data_path
from forestnav.maps import read_voxel_yaml, save_voxel_map
from forestnav.maps.generate3d import free_voxel_near
from forestnav.maps.voxel import VoxelMap
from forestnav.planning.result import PlanResult
from forestnav.reproduce.common import Context, Progress, group, mean, write_json

__all__ = ["COLUMNS4", "figures", "load_summary", "report", "run", "summarize"]

CLOUDS = ("treeiso_LPine1_demo.laz", "TreeLS_square.laz", "spanner_MLSSparseCloud.laz")
BAND_M = (0.5, 6.0)
CELL_M = 0.2
CLEARANCE_M = 0.2
HEIGHTS_M = (1.0, 2.0, 3.0)
PLANNERS_3D: dict[str, dict[str, Any]] = {
    "astar": {},
    "improved": {},
    "improved_bounded": {},
    "theta_star": {},
    "rrt": {"step": 5.0, "goal_tolerance": 5.0},
}
PLANNERS_2D: dict[str, dict[str, Any]] = {"astar": {}, "improved": {}, "theta_star": {}}
LABELS = {
    "astar": "A*",
    "improved": "improved A* (the paper's)",
    "improved_bounded": "improved, bounded weight",
    "theta_star": "Theta*",
    "rrt": "RRT",
}

#: the CSV columns of table4.csv, with their types
COLUMNS4: dict[str, type] = {
    "experiment": str,
    "map": str,
    "variant": str,
    "planner": str,
    "pair": int,
    "height_m": float,
    "start_x": int,
    "start_y": int,
    "start_z": int,
    "goal_x": int,
    "goal_y": int,
    "goal_z": int,
    **OUTCOME,
    "length_m": float,
    "turning_points": int,
    "total_turning_angle_deg": float,
    "max_climb_deg": float,
    "climb_limit_deg": float,
    "total_ascent_m": float,
    "total_descent_m": float,
    "min_height_m": float,
    "max_height_m": float,
    "min_clearance_m": float,
    "collision": bool,
    "smoothing_fallback": bool,
    "params": str,
}


# -------------------------------------------------------------------- maps
def map_spec(name: str) -> MapSpec:
    """The ``cloud3d`` spec of a shared cloud."""
    return MapSpec("cloud3d", path=str(data_path("forest", name)), resolution=CELL_M, band=BAND_M)


def queries(vm: VoxelMap, quick: bool) -> list[dict[str, Any]]:
    """Start and goal voxels per height and pair, in the largest free region of the band map."""
    out = []
    heights = HEIGHTS_M[1:2] if quick else HEIGHTS_M
    for h in heights:
        z = vm.layer_of(h)
        ch = GridChecker(grid_of(vm, "band", z, CLEARANCE_M), CLEARANCE_M)
        lab = ch.components()
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        main = (lab == int(np.argmax(sizes)))[None]
        corners = [((0.05, 0.05), (0.95, 0.95)), ((0.95, 0.05), (0.05, 0.95))]
        for pair, (a, b) in enumerate(corners[:1] if quick else corners):
            s = free_voxel_near(main, (int(a[0] * vm.nx), int(a[1] * vm.ny), 0))
            g = free_voxel_near(main, (int(b[0] * vm.nx), int(b[1] * vm.ny), 0))
            out.append(
                {
                    "height_m": h,
                    "z": z,
                    "pair": pair,
                    "start": (s[0], s[1], z),
                    "goal": (g[0], g[1], z),
                }
            )
    return out


def specs(ctx: Context) -> list[RunSpec]:
    """Every run: per map, height and pair, the 3D planners and the 2D planners on both 2D maps."""
    out = []
    clouds = CLOUDS[1:2] if ctx.quick else CLOUDS
    rrt_seeds = 1 if ctx.quick else 5
    for name in clouds:
        spec = map_spec(name)
        if not Path(spec.path).is_file():
            ctx.log(f"table4: {spec.path} not found; skipped")
            continue
        vm = build_voxels(spec)
        for q in queries(vm, ctx.quick):
            labels = {
                "map": name.removesuffix(".laz"),
                "pair": q["pair"],
                "height_m": q["height_m"],
            }
            for variant, planners in (
                ("3d", PLANNERS_3D),
                ("slice", PLANNERS_2D),
                ("band", PLANNERS_2D),
            ):
                for planner, params in planners.items():
                    seeds = range(rrt_seeds) if planner == "rrt" else [None]
                    for sd in seeds:
                        p = {**params, "clearance_m": CLEARANCE_M}
                        if sd is not None:
                            p["seed"] = sd
                        out.append(
                            RunSpec.make(
                                "table4",
                                spec,
                                planner,
                                p,
                                start=q["start"],
                                goal=q["goal"],
                                repeats=1 if planner == "rrt" else ctx.repeats,
                                labels={**labels, "variant": variant},
                                reference=False,
                            )
                        )
    return out


def run(ctx: Context) -> list[dict[str, Any]]:
    """Run table 4; write ``table4.csv``, ``table4_paths.json`` and the maps' voxel files."""
    todo = specs(ctx)
    if not todo:
        ctx.log("table4: none of the shared clouds was found; nothing to run")
        return []
    paths: dict[str, Any] = {}
    maps: dict[str, str] = {}
    for sp in {t.map for t in todo}:
        name = Path(sp.path).name.removesuffix(".laz")
        save_voxel_map(build_voxels(sp), ctx.out / f"table4_{name}.yaml", extra={"source": sp.path})
        maps[name] = f"table4_{name}.yaml"

    def keep(spec: RunSpec, row: dict[str, Any], res: PlanResult) -> None:
        if not res.ok or dict(spec.params).get("seed", 0) != 0:
            return
        key = f"{row['map']}/{row['height_m']:g}/{row['pair']}"
        p = res.flags.get("flown", res.path)
        paths.setdefault(key, {})[f"{row['variant']}:{spec.planner}"] = np.asarray(p).tolist()

    with Progress(len(todo), "table4", ctx.progress) as bar:
        rows = ctx.run_specs(
            todo, ctx.out / "table4.csv", COLUMNS4, on_result=keep, progress=bar.update
        )
    write_json(
        ctx.out / "table4_paths.json", {"maps": maps, "paths": paths, "clearance_m": CLEARANCE_M}
    )
    return rows


# ----------------------------------------------------------------- summary
def read_rows4(path: str | Path) -> list[dict[str, Any]]:
    """The rows of ``table4.csv`` with their types."""
    import csv

    def parse(typ: type, text: str) -> Any:
        if text == "":
            return None
        if typ is bool:
            return text == "true"
        return typ(text)

    with open(path, newline="") as fh:
        return [
            {k: parse(COLUMNS4.get(k, str), v) for k, v in r.items()} for r in csv.DictReader(fh)
        ]


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per map, variant and planner: means over the queries (and seeds), success and collisions."""
    out: dict[str, Any] = {"maps": {}, "collisions": {}}
    for (mp, variant, planner), rs in group(rows, "map", "variant", "planner"):
        ok = [r for r in rs if r["success"]]
        entry = {
            "runs": len(rs),
            "success_rate": len(ok) / len(rs),
            "collisions": sum(bool(r["collision"]) for r in ok),
            **{
                k: mean(r[k] for r in ok)
                for k in (
                    "length_m", "total_turning_angle_deg", "max_climb_deg", "total_ascent_m",
                    "nodes", "time_s", "min_clearance_m",
                )
            },
        }  # fmt: skip
        out["maps"].setdefault(mp, {})[f"{variant}:{planner}"] = entry
    for (variant,), rs in group(rows, "variant"):
        out["collisions"][variant] = sum(bool(r["collision"]) for r in rs if r["success"])
    return out


def load_summary(ctx: Context) -> dict[str, Any]:
    """The summary from the written CSV only."""
    return summarize(read_rows4(ctx.out / "table4.csv"))


def _heights() -> str:
    return ", ".join(f"{h:g}" for h in HEIGHTS_M)


def report(s: dict[str, Any]) -> str:
    """Markdown section: per map, every planner in 3D and in the two 2D variants."""
    lines = [
        "## Table 4 (beyond the paper): 3D voxel maps versus 2D slices at the same heights",
        "",
        f"Maps: the shared clouds through `ingest --3d`, {CELL_M:g} m voxels over "
        f"{BAND_M[0]:g}-{BAND_M[1]:g} m above ground; margin {CLEARANCE_M:g} m for every "
        f"planner (a ball in 3D, a disk in 2D); flights at {_heights()} m above ground, "
        "two pairs across each plot. `slice`: the 2D planners on the one layer at the flight "
        "height; `band`: on the layers within the margin above and below it, "
        "projected. 2D paths are flown at their height and measured, and re-checked, in 3D "
        "(collisions: a segment the 3D walker refuses with the margin). Means over the "
        "queries (RRT: over seeds too); times in ms.",
        "",
    ]
    for mp, entries in s["maps"].items():
        lines += [
            f"### {mp}",
            "",
            "| variant | planner | length (m) | turning (deg) | max climb (deg) | ascent (m) | "
            "nodes | time (ms) | min clearance (m) | success | collisions |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for key, e in entries.items():
            variant, planner = key.split(":")
            lines.append(
                f"| {variant} | {LABELS.get(planner, planner)} | {e['length_m']:.2f} | "
                f"{e['total_turning_angle_deg']:.1f} | {e['max_climb_deg']:.1f} | "
                f"{e['total_ascent_m']:.2f} | {e['nodes']:.0f} | {e['time_s'] * 1e3:.2f} | "
                f"{e['min_clearance_m']:.3f} | {e['success_rate']:.0%} | {e['collisions']} |"
            )
        lines.append("")
    c = s["collisions"]
    lines += [
        "Collisions in 3D (paths with a refused segment): "
        + ", ".join(f"{k} {v}" for k, v in c.items())
        + ". A slice path keeps the margin only from what lies in its own layer; the band "
        "and the 3D planners keep it from everything within reach.",
        "",
    ]
    return "\n".join(lines)


def figures(ctx: Context) -> list[str]:
    """Per map, the first query: the 3D pipeline's path and the slice's, in 3D and in profile."""
    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting import save_figure

    # matplotlib: loaded only when a figure is drawn
    from forestnav.plotting3d import figure3d

    if not (ctx.out / "table4_paths.json").exists():
        return []
    meta = json.loads((ctx.out / "table4_paths.json").read_text())
    files = []
    styles = {
        "3d:improved": {"color": "tab:red", "lw": 2.0, "label": "3D improved (pipeline)"},
        "3d:astar": {"color": "tab:orange", "lw": 1.2, "ls": "--", "label": "3D A*"},
        "slice:improved": {"color": "tab:blue", "lw": 1.6, "label": "2D slice improved, flown"},
        "band:improved": {"color": "tab:purple", "lw": 1.2, "ls": ":", "label": "2D band improved"},
    }
    done: set[str] = set()
    for key, paths in meta["paths"].items():
        mp = key.split("/")[0]
        if mp in done or "3d:improved" not in paths:
            continue
        done.add(mp)
        vm = read_voxel_yaml(ctx.out / meta["maps"][mp])
        chosen = {k: paths[k] for k in styles if k in paths}
        fig = figure3d(vm, chosen, title=f"Table 4, {mp}: {key}", styles=styles)
        name = f"table4_{mp}.png"
        save_figure(fig, ctx.out / name)
        files.append(name)
    return files
