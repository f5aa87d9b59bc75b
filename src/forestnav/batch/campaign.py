"""Campaign specs: a YAML file expanded into runs, each with the key the store knows it by.

A campaign is every query of its ``runs`` entries times every planner
configuration of its ``planners`` entries::

    runs:
      - {map: maps/random512-10-0.map, scen: scen/random512-10-0.map.scen, limit: 200}
      - {map: plot.yaml, random: {count: 50, seed: 1, min_distance: 40}}
    planners:
      - {name: astar}
      - {name: improved_astar, grid: {a: [1, 2], k: [0, 0.5]}}
    repeats: 1          # timed repeats per run, the median is kept (optional)

* ``scen``: a Moving AI scenario file; ``limit: N`` takes its first N lines; each
  line's ``optimal_length`` is the run's ``optimal``.
* ``random``: ``count`` pairs drawn with ``numpy.random.default_rng(seed)`` among
  the cells that keep the campaign's clearance, in the largest component they
  form (4-connected: the planners' move rule without corner cutting), start and
  goal at least ``min_distance`` cells apart (Euclidean). The clearance is the
  largest ``clearance_m`` of the campaign's planner configurations (or
  ``random.clearance_m``, which may not be smaller): a pair that keeps it and is
  connected under it keeps every smaller margin and is connected under it too
  (a larger margin only blocks more cells), so every planner gets the *same*
  queries, none of which fails on its endpoints' margin, and the comparison is
  paired. Giving ``random.clearance_m`` keeps the pairs (and so the store's keys)
  when a planner with a larger clearance joins the campaign later.
* ``planners``: ``params`` are fixed, every combination of ``grid`` values is one
  more configuration. Parameters are validated before anything runs.

A scenario's queries are fixed: those whose start or goal lie inside a
configuration's margin are run (and fail with ``start_in_margin`` /
``goal_in_margin``), and :attr:`Campaign.notes` says how many there are.

Paths are relative to the spec file. Maps are read once, on the client: their
content digest (:func:`~forestnav.batch.spec.map_digest`) is part of every
run's :func:`run_key`, so a store keeps results apart by what the map *is*, not
where its file lies.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from forestnav import __version__
from forestnav.batch.spec import MapSpec, RunSpec, map_digest, provide_map
from forestnav.collision.checker import GridChecker
from forestnav.errors import CampaignError, ForestnavError
from forestnav.fileio import jsonable, read_yaml_text, yaml_problem
from forestnav.maps.grid import GridMap
from forestnav.maps.io import load_grid, read_scen
from forestnav.registry import get_planner

__all__ = [
    "BatchRun",
    "Campaign",
    "load_campaign",
    "parse_campaign",
    "random_pairs",
    "resolved_params",
    "run_key",
]

_TOP_KEYS = {"runs", "planners", "repeats", "name"}
_RUN_KEYS = {"map", "scen", "limit", "random"}
_RANDOM_KEYS = {"count", "seed", "min_distance", "clearance_m"}
_PLANNER_KEYS = {"name", "params", "grid"}


@dataclass(frozen=True)
class BatchRun:
    """One run of a campaign: what a worker executes and how the store knows it.

    ``spec`` is the :class:`~forestnav.batch.spec.RunSpec` (map, query,
    planner, parameters, the known ``optimal``); ``key`` its :func:`run_key`;
    ``config`` a short label of the planner configuration (the name and the
    parameters the spec gave); ``params`` the resolved configuration as JSON;
    ``source`` the scenario file (or ``random``) and ``query`` the line or draw
    index within it; ``keep_path``: store the path too (table ``paths``);
    ``extra`` more columns of the row (the experiments' labels).
    """

    spec: RunSpec
    key: str
    config: str
    params: str
    source: str = ""
    query: int = 0
    keep_path: bool = False
    extra: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign: its runs (unique keys, in spec order) and the maps they use.

    ``notes``: one line per scenario whose fixed queries will fail on a
    configuration's margin (see the module docstring).
    """

    name: str
    runs: list[BatchRun]
    maps: dict[MapSpec, GridMap] = field(default_factory=dict)
    text: str = ""
    duplicates: int = 0
    notes: tuple[str, ...] = ()


def resolved_params(planner: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every search, validity and post-processing field a plan with these parameters runs with.

    Defaults are filled in, so ``{}`` and the defaults spelt out resolve alike.

    Examples
    --------
    >>> p = resolved_params("astar", {"clearance_m": "0.2"})
    >>> p["clearance_m"], p["corner_cutting"], p["prune"]
    (0.2, False, 'none')
    >>> resolved_params("astar") == resolved_params("astar", {"corner_cutting": False})
    True
    """

    search, validity, post = get_planner(planner).configs(dict(params or {}))
    doc: dict[str, Any] = jsonable({**search.as_dict(), **validity.as_dict(), **post.as_dict()})
    return doc


def run_key(
    digest: str,
    start: Iterable[int],
    goal: Iterable[int],
    planner: str,
    params: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> str:
    """The store's key of a run: a hash of the map's content, the query, the planner, its
    resolved parameters (:func:`resolved_params`), the forestnav version and any ``extra``.

    Examples
    --------
    >>> k = run_key("ab" * 16, (0, 0), (3, 3), "astar", resolved_params("astar"))
    >>> len(k), k == run_key("ab" * 16, (0, 0), (3, 3), "astar", resolved_params("astar"))
    (32, True)
    >>> k == run_key("ab" * 16, (0, 0), (3, 2), "astar", resolved_params("astar"))
    False
    """
    doc = {
        "map": digest,
        "start": [int(v) for v in start],
        "goal": [int(v) for v in goal],
        "planner": planner,
        "params": jsonable(dict(params)),
        "forestnav": __version__,
    }
    if extra:
        doc["extra"] = jsonable(dict(extra))
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.blake2b(text.encode(), digest_size=16).hexdigest()


def random_pairs(
    grid: GridMap,
    count: int,
    *,
    seed: int = 0,
    min_distance: float = 0.0,
    clearance_m: float = 0.0,
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """``count`` seeded start/goal pairs that keep ``clearance_m`` and are connected under it.

    The cells are those of the largest component of the cells that keep the
    clearance (:class:`~forestnav.collision.GridChecker` of ``clearance_m``
    without corner cutting, whose 4-connected components hold a valid path
    between any two of their cells under either move rule). Cells are drawn
    uniformly with ``numpy.random.default_rng(seed)``; a pair is kept when its
    cells differ and lie at least ``min_distance`` cells apart. With
    ``clearance_m=0`` the pairs are those of the free cells themselves.

    Examples
    --------
    >>> occ = np.zeros((10, 10), bool); occ[:, 3] = True   # a wall: 3 and 6 columns
    >>> pairs = random_pairs(GridMap(occ), 5, seed=1, min_distance=3)
    >>> len(pairs), all(s[0] > 3 and g[0] > 3 for s, g in pairs)
    (5, True)
    >>> pairs == random_pairs(GridMap(occ), 5, seed=1, min_distance=3)
    True
    >>> wide = random_pairs(GridMap(occ), 5, seed=1, min_distance=3, clearance_m=1.5)
    >>> all(s[0] >= 6 and g[0] >= 6 for s, g in wide)   # 1.5 m (cells of 1 m) off the wall
    True
    """
    labels = GridChecker.for_map(grid, clearance_m).components()
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    if sizes.size < 2 or sizes.max() < 2:
        at = f" that keep clearance_m={clearance_m:g} m" if clearance_m > 0 else ""
        raise CampaignError(
            f"the map has no two connected free cells{at} to draw random pairs from"
            + ("; lower the planners' clearance_m" if at else "")
        )
    ys, xs = np.nonzero(labels == int(np.argmax(sizes)))
    rng = np.random.default_rng(seed)
    out: list[tuple[tuple[int, int], tuple[int, int]]] = []
    budget = 1000 * count + 1000
    while len(out) < count and budget > 0:
        budget -= 1
        i, j = (int(v) for v in rng.integers(0, xs.size, 2))
        if i == j or math.hypot(int(xs[i]) - int(xs[j]), int(ys[i]) - int(ys[j])) < min_distance:
            continue
        out.append(((int(xs[i]), int(ys[i])), (int(xs[j]), int(ys[j]))))
    if len(out) < count:
        raise CampaignError(
            f"found only {len(out)} of {count} random pairs at least {min_distance:g} cells "
            "apart in the largest free component; lower min_distance"
        )
    return out


def _fail(where: str, text: str) -> CampaignError:
    return CampaignError(f"{where}: {text}")


def _mapping(value: Any, where: str, keys: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(where, f"expected a mapping, got {type(value).__name__}")
    unknown = sorted(set(map(str, value)) - keys)
    if unknown:
        raise _fail(where, f"unknown key {unknown[0]!r}; known: {', '.join(sorted(keys))}")
    return value


def _dict(value: Any, where: str) -> dict[str, Any]:
    """A mapping of any keys (``None``: empty)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _fail(where, f"expected a mapping, got {type(value).__name__}")
    return {str(k): v for k, v in value.items()}


#: Timed repeats of a run (its median is kept): more says nothing more of its time.
MAX_REPEATS = 1000
#: Random pairs of one run entry: a typo of more would draw pairs for hours.
MAX_RANDOM_PAIRS = 1_000_000


def _int(value: Any, where: str, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _fail(where, f"must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise _fail(where, f"must be at most {maximum:,}, got {value:,}")
    return int(value)


def _file(base: Path, value: Any, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise _fail(where, f"must be a file path, got {value!r}")
    p = Path(value).expanduser()
    p = p if p.is_absolute() else base / p
    if not p.is_file():
        raise _fail(where, f"file not found: {p}")
    return p.resolve()


def _label(name: str, params: Mapping[str, Any]) -> str:
    if not params:
        return name
    return name + " " + " ".join(f"{k}={jsonable(v)}" for k, v in sorted(params.items()))


def _planner_configs(planners: Any, where: str) -> list[tuple[str, dict[str, Any]]]:
    if not isinstance(planners, list) or not planners:
        raise _fail(where, "planners must be a non-empty list of {name, params, grid}")
    out: list[tuple[str, dict[str, Any]]] = []
    for i, entry in enumerate(planners):
        w = f"{where}: planners[{i}]"
        e = _mapping(entry, w, _PLANNER_KEYS)
        if not isinstance(e.get("name"), str):
            raise _fail(w, "needs a planner name (see forestnav planners)")
        name = str(e["name"])
        try:
            get_planner(name)
        except ForestnavError as exc:
            raise _fail(w, str(exc)) from None
        fixed = _dict(e.get("params"), f"{w}.params")
        grid = _dict(e.get("grid"), f"{w}.grid")
        both = sorted(set(fixed) & set(grid))
        if both:
            raise _fail(w, f"parameter {both[0]!r} is in both params and grid")
        axes = []
        for k, values in grid.items():
            if not isinstance(values, list) or not values:
                raise _fail(f"{w}.grid.{k}", "must be a non-empty list of values")
            axes.append([(str(k), v) for v in values])
        for combo in itertools.product(*axes):
            params = fixed | dict(combo)
            try:
                resolved_params(str(name), params)
            except ForestnavError as exc:
                raise _fail(w, " ".join(str(exc).split())) from None
            out.append((str(name), params))
    return out


def parse_campaign(doc: Any, base: str | os.PathLike[str] = ".", *, name: str = "") -> Campaign:
    """Expand a campaign document (the parsed YAML) into runs; paths are relative to ``base``.

    Raises :class:`~forestnav.errors.CampaignError` (one line) for a malformed
    document, a missing file or an invalid planner parameter, before any run.
    """

    where = name or "campaign"
    top = _mapping(doc, where, _TOP_KEYS)
    runs_in = top.get("runs")
    if not isinstance(runs_in, list) or not runs_in:
        raise _fail(where, "runs must be a non-empty list of {map, scen, limit} or {map, random}")
    configs = _planner_configs(top.get("planners"), where)
    repeats = _int(top.get("repeats", 1), f"{where}: repeats", 1, MAX_REPEATS)
    title = str(top.get("name") or name or "campaign")
    basep = Path(base)
    maps: dict[MapSpec, GridMap] = {}
    runs: list[BatchRun] = []
    seen: set[str] = set()
    duplicates = 0
    resolved = [(n, p, json.dumps(resolved_params(n, p), sort_keys=True)) for n, p in configs]
    # the validity each configuration plans with: (clearance_m, corner_cutting) -> labels
    validity: dict[tuple[float, bool], list[str]] = {}
    for n, p, rjson in resolved:
        rp = json.loads(rjson)
        rule = (float(rp.get("clearance_m", 0.0)), bool(rp.get("corner_cutting", False)))
        validity.setdefault(rule, []).append(_label(n, p))
    largest = max(c for c, _ in validity)
    notes: list[str] = []
    for i, entry in enumerate(runs_in):
        w = f"{where}: runs[{i}]"
        e = _mapping(entry, w, _RUN_KEYS)
        map_path = _file(basep, e.get("map"), f"{w}.map")
        grid = load_grid(map_path)
        digest = map_digest(grid)
        mspec = MapSpec("file", path=str(map_path), digest=digest)
        maps[mspec] = grid
        provide_map(mspec, grid)
        queries: list[tuple[tuple[int, int], tuple[int, int], float | None]]
        if ("scen" in e) == ("random" in e):
            raise _fail(w, "give either scen (a Moving AI scenario file) or random, not both")
        if "scen" in e:
            scen_path = _file(basep, e["scen"], f"{w}.scen")
            lines = read_scen(scen_path)
            if "limit" in e:
                lines = lines[: _int(e["limit"], f"{w}.limit", 0) or len(lines)]
            for sc in lines[:1]:
                if (sc.width, sc.height) != (grid.width, grid.height):
                    raise _fail(
                        w,
                        f"{scen_path.name} is for a {sc.width}x{sc.height} map but "
                        f"{map_path.name} is {grid.width}x{grid.height}",
                    )
            queries = [(sc.start, sc.goal, sc.optimal_length) for sc in lines]
            source = scen_path.name
            notes += _margin_notes(grid, source, queries, validity)
        else:
            if "limit" in e:
                raise _fail(w, "limit applies to scen runs; use random.count")
            r = _mapping(e["random"], f"{w}.random", _RANDOM_KEYS)
            count = _int(r.get("count"), f"{w}.random.count", 1, MAX_RANDOM_PAIRS)
            seed = _int(r.get("seed", 0), f"{w}.random.seed", 0)
            dist = _number(r.get("min_distance", 0), f"{w}.random.min_distance")
            clearance = largest
            if "clearance_m" in r:
                clearance = _number(r["clearance_m"], f"{w}.random.clearance_m")
                if clearance < largest:
                    who = validity[max(validity, key=lambda v: v[0])][0]
                    raise _fail(
                        f"{w}.random.clearance_m",
                        f"{clearance:g} m is below the largest planner clearance, "
                        f"{largest:g} m ({who}): those runs would fail on their endpoints' "
                        "margin; raise it or leave it out",
                    )
            try:
                pairs = random_pairs(
                    grid, count, seed=seed, min_distance=dist, clearance_m=clearance
                )
            except CampaignError as exc:
                raise _fail(w, str(exc)) from None
            queries = [(s, g, None) for s, g in pairs]
            at = f", clearance_m={clearance:g}" if clearance > 0 else ""
            source = f"random(seed={seed}{at})"
        for planner, params, rjson in resolved:
            label = _label(planner, params)
            rparams = json.loads(rjson)
            for q, (s, g, opt) in enumerate(queries):
                key = run_key(digest, s, g, planner, rparams)
                if key in seen:
                    duplicates += 1
                    continue
                seen.add(key)
                spec = RunSpec.make(
                    title,
                    mspec,
                    planner,
                    params,
                    start=s,
                    goal=g,
                    repeats=repeats,
                    reference=False,
                    optimal=opt,
                )
                runs.append(BatchRun(spec, key, label, rjson, source, q))
    return Campaign(title, runs, maps, duplicates=duplicates, notes=tuple(notes))


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise _fail(where, f"must be a number >= 0, got {value!r}")
    if not math.isfinite(value):
        raise _fail(where, f"must be finite, got {value!r}")
    return float(value)


def _margin_notes(
    grid: GridMap,
    source: str,
    queries: Sequence[tuple[tuple[int, int], tuple[int, int], float | None]],
    validity: Mapping[tuple[float, bool], list[str]],
) -> list[str]:
    """One line per validity rule under which some of a scenario's queries cannot start or end."""
    out = []
    for (clearance, corner_cutting), labels in validity.items():
        if clearance <= 0:
            continue
        check = GridChecker.for_map(grid, clearance, corner_cutting=corner_cutting)
        bad = sum(not (check.is_free(s) and check.is_free(g)) for s, g, _ in queries)
        if bad:
            who = labels[0] + (f" and {len(labels) - 1} more" if len(labels) > 1 else "")
            out.append(
                f"{source}: {bad} of {len(queries)} queries start or end within "
                f"clearance_m={clearance:g} m of an obstacle; {who} will fail them "
                "(start_in_margin, goal_in_margin)"
            )
    return out


def load_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Read and expand a campaign spec file (YAML); see the module docstring for its keys."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise CampaignError(f"campaign spec not found: {p}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"cannot read campaign spec {p}: {exc}") from None
    try:
        doc = read_yaml_text(text)
    except (yaml.YAMLError, ValueError, OverflowError) as exc:  # ValueError: "\U10010000"
        raise CampaignError(f"{p.name}: not valid YAML: {yaml_problem(exc)}") from None
    except RecursionError:
        raise CampaignError(f"{p.name}: not valid YAML (nested too deeply)") from None
    c = parse_campaign(doc, p.resolve().parent, name=p.name)
    return Campaign(c.name, c.runs, c.maps, text, c.duplicates, c.notes)
