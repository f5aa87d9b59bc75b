"""forestnav batch without a cluster: spec expansion, keys, the store, the driver, the CLI."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forestnav import GridMap
from forestnav.batch import (
    SerialExecutor,
    Store,
    chunk_size,
    load_campaign,
    random_pairs,
    resolved_params,
    run_batch,
    run_key,
    summarize,
)
from forestnav.batch.engine import make_chunks
from forestnav.batch.spec import map_digest
from forestnav.batch.store import RUN_COLUMNS, SCHEMA_COLUMNS, SCHEMA_VERSION
from forestnav.batch.tasks import ERROR
from forestnav.cli import main
from forestnav.collision import GridChecker
from forestnav.errors import CampaignError, StoreError
from forestnav.maps import forest_map
from forestnav.maps.io import load_grid, read_scen, save_map

from conftest import require_data

CLI = [sys.executable, "-c", "import sys; from forestnav.cli import main; sys.exit(main())"]
ARENA = ("movingai", "maps", "dao", "arena.map")
ARENA_SCEN = ("movingai", "scenarios", "dao", "arena.map.scen")


def _grid() -> GridMap:
    occ = np.zeros((12, 16), bool)
    occ[2:10, 7] = True  # a wall with gaps at the top and bottom rows
    return GridMap(occ)


def write_spec(folder, body: str, name: str = "spec.yaml"):
    p = folder / name
    p.write_text(textwrap.dedent(body))
    return p


@pytest.fixture
def small(tmp_path):
    """A 16x12 map file and a two-planner campaign of random pairs on it."""
    save_map(_grid(), tmp_path / "wall.npy")
    spec = write_spec(
        tmp_path,
        """
        runs:
          - {map: wall.npy, random: {count: 6, seed: 3, min_distance: 5}}
        planners:
          - {name: astar}
          - {name: improved_astar, grid: {a: [1, 2], k: [0, 0.5]}}
        """,
    )
    return spec


# ----------------------------------------------------------------- campaign
def test_expansion_every_query_times_every_configuration(small):
    c = load_campaign(small)
    assert len(c.runs) == 6 * (1 + 4)
    assert len({r.key for r in c.runs}) == len(c.runs)
    configs = list(dict.fromkeys(r.config for r in c.runs))
    assert configs == [
        "astar",
        "improved_astar a=1 k=0",
        "improved_astar a=1 k=0.5",
        "improved_astar a=2 k=0",
        "improved_astar a=2 k=0.5",
    ]
    # the key is the map's content, the query, the planner and its *resolved* parameters
    r = c.runs[0]
    digest = map_digest(_grid())
    assert r.spec.map.digest == digest
    assert r.key == run_key(digest, r.spec.start, r.spec.goal, "astar", resolved_params("astar"))
    # pairs come from the largest component and respect min_distance, as drawn
    pairs = random_pairs(_grid(), 6, seed=3, min_distance=5)
    assert [(r.spec.start, r.spec.goal) for r in c.runs[:6]] == pairs
    assert all(np.hypot(s[0] - g[0], s[1] - g[1]) >= 5 for s, g in pairs)


def test_pairs_of_earlier_stores_are_drawn_again():
    # a campaign without clearance draws the pairs it drew before clearances were kept, so
    # the keys of the stores it wrote then still match
    assert random_pairs(_grid(), 6, seed=3, min_distance=5) == [
        ((13, 9), (15, 0)),
        ((1, 2), (12, 2)),
        ((1, 2), (11, 9)),
        ((7, 10), (0, 7)),
        ((7, 0), (1, 1)),
        ((15, 3), (2, 5)),
    ]


ENDPOINT_FAILURES = {"start_in_margin", "goal_in_margin", "start_blocked", "goal_blocked"}


@pytest.fixture
def forest(tmp_path):
    """A 12 x 10 m plantation of trunks in cells of 0.1 m, saved as a map file."""
    save_map(forest_map(12, 10, resolution=0.1, seed=4), tmp_path / "forest.yaml")
    grid = load_grid(tmp_path / "forest.yaml")
    assert grid.resolution == 0.1
    return grid


def test_random_pairs_keep_the_largest_clearance_of_the_campaign(forest, tmp_path, capsys):
    spec = write_spec(
        tmp_path,
        """
        runs:
          - {map: forest.yaml, random: {count: 40, seed: 2, min_distance: 30}}
        planners:
          - {name: astar}
          - {name: theta_star, params: {clearance_m: 0.2}}
          - {name: improved_astar, grid: {clearance_m: [0.1, 0.4]}}
        """,
    )
    c = load_campaign(spec)
    assert len(c.runs) == 4 * 40 and c.notes == ()
    pairs = [(r.spec.start, r.spec.goal) for r in c.runs[:40]]
    # every configuration gets the same queries
    for i in range(4):
        assert [(r.spec.start, r.spec.goal) for r in c.runs[40 * i : 40 * (i + 1)]] == pairs
    assert {r.source for r in c.runs} == {"random(seed=2, clearance_m=0.4)"}
    # the same seed without the clearance would have put ends inside the 0.4 m margin
    wide = GridChecker(forest, 0.4)
    plain = random_pairs(forest, 40, seed=2, min_distance=30)
    assert sum(not (wide.is_free(s) and wide.is_free(g)) for s, g in plain) >= 3
    assert all(wide.connected(s, g) for s, g in pairs)

    store = tmp_path / "s.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["ran"], doc["failed"]) == (160, 0)
    with Store(store) as s:
        rows = s.rows()
    assert not [r for r in rows if r["status"] in ENDPOINT_FAILURES]
    # the complete planners solve every query: its ends are connected under their margin
    assert all(r["status"] == "success" for r in rows if r["planner"] != "theta_star")
    assert sum(r["status"] == "success" for r in rows) >= 155


def test_random_clearance_may_be_fixed_but_not_below_the_planners(forest, tmp_path):
    body = """
        runs:
          - {{map: forest.yaml, random: {{count: 10, seed: 2, clearance_m: {c}}}}}
        planners:
          - {{name: astar, params: {{clearance_m: 0.3}}}}
        """
    fixed = load_campaign(write_spec(tmp_path, body.format(c=0.5)))
    check = GridChecker(forest, 0.5)
    assert all(check.is_free(r.spec.start) and check.is_free(r.spec.goal) for r in fixed.runs)
    with pytest.raises(CampaignError, match=r"0.2 m is below the largest .* 0.3 m \(astar") as e:
        load_campaign(write_spec(tmp_path, body.format(c=0.2)))
    assert "\n" not in str(e.value)
    with pytest.raises(CampaignError, match="must be finite"):
        load_campaign(write_spec(tmp_path, body.format(c=".inf")))


def test_scenario_queries_inside_the_margin_are_noted(tmp_path, capsys):
    m, s = require_data(*ARENA), require_data(*ARENA_SCEN)
    spec = write_spec(
        tmp_path,
        f"""
        runs:
          - {{map: {m}, scen: {s}, limit: 20}}
        planners:
          - {{name: astar}}
          - {{name: astar, params: {{clearance_m: 0.3}}}}
        """,
    )
    grid = load_grid(m)
    check = GridChecker(grid, 0.3)
    bad = sum(not (check.is_free(q.start) and check.is_free(q.goal)) for q in read_scen(s)[:20])
    assert bad > 0
    (note,) = load_campaign(spec).notes
    assert note.startswith(f"arena.map.scen: {bad} of 20 queries start or end within")
    store = tmp_path / "s.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["notes"] == [note]
    assert out.err == f"forestnav batch: note: {note}\n"
    with Store(store) as st_:
        failed = [r for r in st_.rows() if r["status"] in ENDPOINT_FAILURES]
    assert len(failed) == bad and {r["config"] for r in failed} == {"astar clearance_m=0.3"}


@given(
    seed=st.integers(0, 2**16),
    clearance=st.sampled_from([0.0, 0.15, 0.3, 0.5]),
    ratio=st.floats(0.0, 0.15),
)
def test_random_pairs_are_valid_and_connected_under_their_clearance(seed, clearance, ratio):
    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((24, 30)) < ratio, resolution=0.1)
    check = GridChecker(grid, clearance)
    try:
        pairs = random_pairs(grid, 8, seed=seed, clearance_m=clearance)
    except CampaignError:
        assert int(np.max(np.bincount(check.components().ravel())[1:], initial=0)) < 2
        return
    assert len(pairs) == 8
    for s, g in pairs:
        assert s != g and check.connected(s, g)


def test_key_follows_content_not_path(tmp_path, small):
    # the same map saved under another name and format gives the same keys
    save_map(_grid(), tmp_path / "copy.map")
    other = write_spec(
        tmp_path,
        """
        runs:
          - {map: copy.map, random: {count: 6, seed: 3, min_distance: 5}}
        planners:
          - {name: astar, params: {corner_cutting: false}}
        """,
        "other.yaml",
    )
    a = {r.key for r in load_campaign(small).runs if r.spec.planner == "astar"}
    b = {r.key for r in load_campaign(other).runs}
    assert a == b  # corner_cutting: false is the default: the same resolved configuration
    # one changed cell changes every key
    g = _grid()
    occ = g.occupancy.copy()
    occ[0, 0] = True
    save_map(GridMap(occ), tmp_path / "copy.map")
    assert not a & {r.key for r in load_campaign(other).runs}


def test_scenario_runs_carry_the_optimum(tmp_path):
    m, s = require_data(*ARENA), require_data(*ARENA_SCEN)
    spec = write_spec(
        tmp_path,
        f"""
        runs:
          - {{map: {m}, scen: {s}, limit: 7}}
        planners:
          - {{name: astar}}
        """,
    )
    c = load_campaign(spec)
    lines = read_scen(s)[:7]
    assert [(r.spec.start, r.spec.goal, r.spec.optimal) for r in c.runs] == [
        (sc.start, sc.goal, sc.optimal_length) for sc in lines
    ]
    assert [r.query for r in c.runs] == list(range(7))


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("runs: []\nplanners: [{name: astar}]", "runs must be a non-empty list"),
        ("runs: [{map: nope.map, random: {count: 1}}]\nplanners: [{name: astar}]", "not found"),
        ("runs: [{map: wall.npy, random: {count: 2}}]\nplanners: [{name: nope}]", "nope"),
        (
            "runs: [{map: wall.npy, random: {count: 2}}]\n"
            "planners: [{name: astar, params: {clearance_m: -1}}]",
            "clearance_m",
        ),
        (
            "runs: [{map: wall.npy, random: {count: 2}}]\nplanners: [{name: astar, grid: {w: 2}}]",
            "non-empty list",
        ),
        ("runs: [{map: wall.npy}]\nplanners: [{name: astar}]", "either scen"),
        (
            "runs: [{map: wall.npy, random: {count: 2}, limit: 3}]\nplanners: [{name: astar}]",
            "limit",
        ),
        (
            "runs: [{map: wall.npy, random: {count: 2, min_distance: 99}}]\n"
            "planners: [{name: astar}]",
            "lower min_distance",
        ),
        ("runs: [{map: wall.npy, random: {count: 1}}]\nplanner: []", "unknown key 'planner'"),
        (
            "runs: [{map: wall.npy, random: {count: 1000000000000}}]\nplanners: [{name: astar}]",
            "random.count: must be at most 1,000,000, got 1,000,000,000,000",
        ),
        (
            "runs: [{map: wall.npy, random: {count: 2}}]\nplanners: [{name: astar}]\n"
            "repeats: 1000000000000",
            "repeats: must be at most 1,000",
        ),
        ("runs: [a: b", "not valid YAML"),
        ('name: "\\U10010000"\nruns: []', "not valid YAML: (found invalid Unicode|chr)"),
        ("runs: " + "[" * 3000, "(exceeded maximum nesting depth at line 1|nested too deeply)"),
    ],
)
def test_malformed_specs_are_one_line_errors(tmp_path, body, message):
    save_map(_grid(), tmp_path / "wall.npy")
    spec = write_spec(tmp_path, body)
    with pytest.raises(CampaignError, match=message) as info:
        load_campaign(spec)
    assert "\n" not in str(info.value)


# -------------------------------------------------------------------- store
def test_store_schema_and_first_result_wins(tmp_path):
    path = tmp_path / "s.sqlite"
    with Store(path) as s:
        assert s.add([{"key": "a", "status": "success", "cost": 1.0}]) == 1
        assert s.add([{"key": "a", "status": "error"}, {"key": "b", "status": "no_path"}]) == 1
        assert s.rows("key = 'a'")[0]["status"] == "success"
        with pytest.raises(StoreError, match="unknown store columns"):
            s.add([{"key": "c", "colour": "red"}])
        assert s.count() == 2
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    cols = {r[1] for r in db.execute("PRAGMA table_info(runs)")}
    contract = {"key", "map", "planner", "params", "start_x", "start_y", "goal_x", "goal_y"}
    contract |= {"status", "cost", "length", "expanded", "time_s", "optimal"}
    assert contract <= cols
    db.close()


def test_store_refuses_other_files(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(StoreError, match="not a forestnav store"):
        Store(junk)
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE runs (x)")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="not a forestnav store"):
        Store(other)
    with pytest.raises(StoreError, match="not found"):
        Store(tmp_path / "missing.sqlite", create=False)


def _old_store(path, version: int = 1) -> None:
    """A store as forestnav wrote it with schema ``version`` (its columns of ``runs``)."""
    cols = ", ".join(f"{c} {RUN_COLUMNS[c][0]}" for c in SCHEMA_COLUMNS[1])
    db = sqlite3.connect(path)
    db.executescript(
        "CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT);"
        f"INSERT INTO meta VALUES ('schema', '{version}');"
        "CREATE TABLE experiments (id INTEGER PRIMARY KEY, name TEXT, spec TEXT, started REAL, "
        "forestnav TEXT, python TEXT, hostname TEXT, engine TEXT, workers INTEGER, "
        "runs_total INTEGER);"
        f"CREATE TABLE runs ({cols});"
        "CREATE TABLE paths (key TEXT PRIMARY KEY, path TEXT, stages TEXT);"
        "INSERT INTO runs (key, map, planner, status, length_m) "
        "VALUES ('old', 'a.map', 'astar', 'success', 4.5);"
    )
    db.commit()
    db.close()


def test_store_of_schema_1_is_read_as_it_is_and_migrated_to_write(tmp_path):
    path = tmp_path / "old.sqlite"
    _old_store(path)
    with Store(path, create=False) as s:  # reading changes nothing
        (row,) = s.rows()
        assert (row["key"], row["length_m"]) == ("old", 4.5) and "start_z" not in row
    db = sqlite3.connect(path)
    assert db.execute("SELECT value FROM meta WHERE name = 'schema'").fetchone() == ("1",)
    db.close()
    with Store(path) as s:  # a campaign opens it to write: the voxel columns are added
        assert s.add([{"key": "new", "planner": "astar", "start_z": 7, "variant": "3d"}]) == 1
        rows = {r["key"]: r for r in s.rows()}
    assert rows["old"]["length_m"] == 4.5 and rows["old"]["start_z"] is None
    assert (rows["new"]["start_z"], rows["new"]["variant"]) == (7, "3d")
    db = sqlite3.connect(path)
    assert db.execute("SELECT value FROM meta WHERE name = 'schema'").fetchone() == ("2",)
    assert [r[1] for r in db.execute("PRAGMA table_info(runs)")] == list(RUN_COLUMNS)
    db.close()
    newer = tmp_path / "newer.sqlite"
    _old_store(newer, version=SCHEMA_VERSION + 1)
    with pytest.raises(StoreError, match="written by a newer forestnav"):
        Store(newer)


def _page_size(data: bytes) -> int:
    size = int.from_bytes(data[16:18], "big")
    return 65536 if size == 1 else size


def _flip_pages(data: bytes) -> bytes:
    """The b-tree page headers of the second half of the file's pages, bits inverted."""
    out = bytearray(data)
    ps = _page_size(data)
    pages = len(data) // ps
    for page in range(pages // 2, pages):
        for i in range(8):
            out[page * ps + i] ^= 0xFF
    return bytes(out)


def _sqlite_finds_damage(path) -> bool:
    """SQLite's own verdict on a file, as an independent check that the damage is real."""
    try:
        db = sqlite3.connect(path)
        try:
            return db.execute("PRAGMA quick_check").fetchall() != [("ok",)]
        finally:
            db.close()
    except sqlite3.DatabaseError:
        return True


@pytest.fixture(scope="module")
def written_store(tmp_path_factory):
    """A store written by a real campaign (120 runs, tens of pages), and the campaign's spec."""
    folder = tmp_path_factory.mktemp("written")
    save_map(_grid(), folder / "wall.npy")
    spec = write_spec(
        folder,
        """
        runs:
          - {map: wall.npy, random: {count: 24, seed: 3, min_distance: 5}}
        planners:
          - {name: astar}
          - {name: improved_astar, grid: {a: [1, 2], k: [0, 0.5]}}
        """,
    )
    store = folder / "runs.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0", "--json"]) == 0
    data = store.read_bytes()
    assert len(data) // _page_size(data) >= 16
    return spec, data


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (_flip_pages, "is damaged (SQLite: Page "),
        (lambda data: data[: len(data) // 2], "is damaged (SQLite: "),
        (lambda data: b"forestnav? no: a text file\n" * 300, "is not a forestnav store"),
    ],
    ids=["flipped-bytes", "truncated", "not-sqlite"],
)
def test_damaged_store_is_refused_in_one_line_and_left_as_it_is(
    written_store, damage, message, tmp_path, capsys
):
    spec, data = written_store
    store = tmp_path / "runs.sqlite"
    bad = damage(data)
    store.write_bytes(bad)
    assert _sqlite_finds_damage(store)
    commands = [
        ["batch", "--summary", str(store)],
        ["batch", "--summary", str(store), "--json"],
        ["batch", "--plot", str(store), str(tmp_path / "out.png")],
        ["batch", str(spec), "--store", str(store), "--workers", "0"],
        ["batch", str(spec), "--store", str(store), "--workers", "0", "--retry-failed"],
    ]
    for argv in commands:
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        err = captured.err
        assert captured.out == ""
        assert err.startswith("forestnav batch: error: ") and message in err, (argv, err)
        assert err.count("\n") == 1 and "Traceback" not in err
        if "damaged" in message:
            assert f"sqlite3 {store} .recover" in err  # says how to salvage the rows
    # nothing was written: the file is byte for byte what it was, and no figure was made
    assert store.read_bytes() == bad
    assert not (tmp_path / "out.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs.sqlite"]
    with pytest.raises(StoreError, match=message.split(" (")[0]):
        Store(store, create=False)


def test_intact_store_passes_the_check_and_reads(written_store, tmp_path, capsys):
    spec, data = written_store
    store = tmp_path / "runs.sqlite"
    store.write_bytes(data)
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["skipped"] == 120
    assert main(["batch", "--summary", str(store), "--json"]) == 0
    assert sum(s["runs"] for s in json.loads(capsys.readouterr().out)) == 120


# ------------------------------------------------------------------- driver
def test_serial_campaign_resumes_and_summarizes(small, tmp_path):
    c = load_campaign(small)
    with Store(tmp_path / "s.sqlite") as store:
        # a first run stops after two chunks: what finished is stored
        first = c.runs[:9]
        counts = run_batch(first, store, SerialExecutor(), maps=c.maps, chunk=4)
        assert (counts.total, counts.ran, counts.skipped, counts.chunks) == (9, 9, 0, 3)
        counts = run_batch(c.runs, store, SerialExecutor(), maps=c.maps, chunk=4)
        assert (counts.total, counts.skipped, counts.ran, counts.failed) == (30, 9, 21, 0)
        rows = store.rows()
        assert sorted(r["key"] for r in rows) == sorted(r.key for r in c.runs)
        assert all(r["status"] == "success" and r["collision"] == 0 for r in rows)

        # A* is optimal: no configuration finds a cheaper path for the same query
        def q(r):
            return r["start_x"], r["start_y"], r["goal_x"], r["goal_y"]

        best = {q(r): r["cost"] for r in rows if r["planner"] == "astar"}
        assert all(r["cost"] >= best[q(r)] - 1e-9 for r in rows)
        assert len(store.experiments()) == 2
        s = summarize(store.iter_rows())
    assert [x["runs"] for x in s] == [6] * 5
    assert all(x["success_rate"] == 1.0 and x["mean_rel_length"] is None for x in s)


def test_chunks_never_span_maps(small, tmp_path):
    save_map(_grid(), tmp_path / "b.map")
    occ = _grid().occupancy.copy()
    occ[0, 0] = True
    save_map(GridMap(occ), tmp_path / "c.map")
    spec = write_spec(
        tmp_path,
        """
        runs:
          - {map: wall.npy, random: {count: 5, seed: 1}}
          - {map: c.map, random: {count: 3, seed: 1}}
        planners: [{name: astar}]
        """,
        "two.yaml",
    )
    c = load_campaign(spec)
    chunks = make_chunks(c.runs, 4)
    assert [len(ch.runs) for ch in chunks] == [4, 1, 3]
    assert all(len({r.spec.map for r in ch.runs}) == 1 for ch in chunks)


def test_failing_run_is_stored_with_its_error_and_the_rest_goes_on(small, tmp_path, monkeypatch):
    import forestnav.batch.tasks as tasks

    c = load_campaign(small)
    bad = c.runs[2]
    real = tasks.execute

    def flaky(spec):
        if spec is bad.spec:
            raise RuntimeError("planner crashed")
        return real(spec)

    monkeypatch.setattr(tasks, "execute", flaky)
    with Store(tmp_path / "s.sqlite") as store:
        counts = run_batch(c.runs, store, SerialExecutor(), maps=c.maps, chunk=4)
        assert (counts.ran, counts.failed) == (30, 1)
        (row,) = store.rows("status = ?", (ERROR,))
        assert row["key"] == bad.key and row["message"] == "RuntimeError: planner crashed"
        assert store.count() == 30
        # a rerun skips it (it is stored) ...
        assert run_batch(c.runs, store, SerialExecutor(), maps=c.maps).ran == 0


def test_a_ctrl_c_inside_compiled_code_stops_the_campaign_and_stores_no_error(
    small, tmp_path, monkeypatch, capsys
):
    """numba hands a Ctrl-C in a search on as a SystemError caused by it: the serial
    campaign stops (exit 130, one line) with the runs before it stored and no error row,
    and a rerun goes on from there."""
    import forestnav.batch.tasks as tasks

    c = load_campaign(small)
    real = tasks.execute
    calls = []

    def interrupted(spec):
        calls.append(spec)
        if len(calls) == 28:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt:
                raise SystemError("CPUDispatcher returned a result with an exception set")  # noqa: B904
        return real(spec)

    monkeypatch.setattr(tasks, "execute", interrupted)
    store = tmp_path / "s.sqlite"
    assert main(["batch", str(small), "--store", str(store), "--workers", "0"]) == 130
    assert capsys.readouterr().err.strip().endswith("interrupted")
    with Store(store) as s:
        assert s.rows("status = ?", (ERROR,)) == [] and 0 < s.count() < len(c.runs)
    monkeypatch.setattr(tasks, "execute", real)
    assert main(["batch", str(small), "--store", str(store), "--workers", "0"]) == 0
    with Store(store) as s:
        assert s.count() == len(c.runs) and s.rows("status = ?", (ERROR,)) == []


def test_failed_task_stores_every_run_of_it(small, tmp_path, monkeypatch):
    import forestnav.batch.engine as engine

    c = load_campaign(small)
    calls = {"n": 0}
    real = engine.run_chunk

    def sometimes(chunk, grid=None):
        calls["n"] += 1
        if calls["n"] == 2:
            raise MemoryError("worker ran out of memory")
        return real(chunk, grid)

    monkeypatch.setattr(engine, "run_chunk", sometimes)
    with Store(tmp_path / "s.sqlite") as store:
        counts = run_batch(c.runs, store, SerialExecutor(), maps=c.maps, chunk=4)
        assert (counts.ran, counts.failed) == (30, 4)
        errs = store.rows("status = ?", (ERROR,))
        assert {r["key"] for r in errs} == {r.key for r in c.runs[4:8]}
        assert all(r["message"].startswith("task failed: MemoryError") for r in errs)


# ---------------------------------------------------------------------- CLI
def test_cli_campaign_json_summary_plot_and_retry(small, tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    args = [str(small), "--store", str(store), "--workers", "0", "--json"]
    assert main(["batch", *args]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {k: doc[k] for k in ("total", "skipped", "ran", "failed")} == {
        "total": 30,
        "skipped": 0,
        "ran": 30,
        "failed": 0,
    }
    assert main(["batch", *args]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["skipped"], doc["ran"]) == (30, 0)

    csv_path = tmp_path / "sum.csv"
    assert main(["batch", "--summary", str(store), "--csv", str(csv_path)]) == 0
    text = capsys.readouterr().out
    assert "map wall.npy" in text and "improved_astar a=2 k=0.5" in text
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("map,config,runs,success_rate") and len(lines) == 6

    png = tmp_path / "dist.png"
    assert main(["batch", "--plot", str(store), str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert capsys.readouterr().out == f"wrote {png}\n"

    # --retry-failed runs the error rows again
    with Store(store) as s:
        s.add([])
        s.delete("key = ?", (load_campaign(small).runs[0].key,))
        s.add([{"key": load_campaign(small).runs[0].key, "status": ERROR}])
    assert main(["batch", *args]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0
    assert main(["batch", *args, "--retry-failed"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["batch"], "give one of"),
        (["batch", "SPEC"], "needs --store"),
        (["batch", "--summary", "missing.sqlite"], "store not found"),
        (["batch", "spec.yaml", "--store", "s.sqlite", "--workers", "-1"], "--workers"),
        (["batch", "--plot", "s.sqlite", "out.jpg"], ".png"),
        (["batch", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", "x"], "not allowed"),
        (["batch", "s.yaml", "--store", "s.sqlite", "--connect-timeout", "0"], "must be > 0"),
        (["batch", "s.yaml", "--store", "s.sqlite", "--connect-timeout", "5"], "--scheduler"),
        (["batch", "s.yaml", "--store", "s.sqlite", "--map", "a.map"], "--map goes with"),
        (["batch", "--csv", "s.csv"], "--csv goes with --summary"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) if "--scheduler" in argv else _nullcontext():
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_bad_spec_writes_no_store(tmp_path, capsys):
    spec = write_spec(tmp_path, "runs: [{map: nope.map, random: {count: 1}}]\nplanners: []")
    store = tmp_path / "s.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "0"]) == 2
    assert "batch: error:" in capsys.readouterr().err
    assert not store.exists()


def test_single_plan_paths_never_import_dask(tmp_path):
    save_map(_grid(), tmp_path / "m.npy")
    code = (
        "import sys; from forestnav.cli import main; "
        f"rc = main(['plan', {str(tmp_path / 'm.npy')!r}, '--start', '0,0', '--goal', '15,11', "
        "'--json']); "
        "import forestnav.batch; "
        "assert rc == 0, rc; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)


def _stderr_on_a_terminal(argv: list[str]) -> str:
    """Run the CLI with stderr on a pseudo-terminal (120 columns); what it wrote there."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    leader, follower = pty.openpty()
    # a new pty has 0 columns, into which tqdm fits no bar at all
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    try:
        proc = subprocess.run(
            [*CLI, *argv],
            stdout=subprocess.DEVNULL,
            stderr=follower,
            stdin=subprocess.DEVNULL,
            timeout=120,
            check=True,
        )
        assert proc.returncode == 0
        os.close(follower)
        follower = -1
        chunks = []
        while True:
            try:
                data = os.read(leader, 65536)
            except OSError:  # the terminal is closed once everything is read
                break
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks).decode(errors="replace")
    finally:
        os.close(leader)
        if follower != -1:
            os.close(follower)


def test_progress_bar_on_a_terminal_only(small, tmp_path):
    argv = [str(small), "--store", str(tmp_path / "a.sqlite"), "--workers", "0", "--chunk", "3"]
    shown = _stderr_on_a_terminal(["batch", *argv])
    # runs done of the total, elapsed<left and the rate (tqdm updates it at most every 0.1 s)
    assert shown.startswith("\rbatch:") and "| 0/30 [00:00<?, ?run/s]" in shown
    argv = [str(small), "--store", str(tmp_path / "b.sqlite"), "--workers", "0", "--no-progress"]
    assert "run/s" not in _stderr_on_a_terminal(["batch", *argv])
    out = subprocess.run(
        [*CLI, "batch", *argv[:-1]],
        capture_output=True,
        timeout=120,
        check=True,
    )
    assert out.stderr == b""  # not a terminal: no bar, and the store already has every run


@given(
    maps=st.lists(st.integers(0, 3), max_size=80),
    size=st.integers(1, 9),
)
def test_chunks_keep_order_respect_size_and_hold_one_map(maps, size):
    from forestnav.batch.campaign import BatchRun
    from forestnav.batch.spec import MapSpec, RunSpec

    runs = [
        BatchRun(RunSpec("x", MapSpec("file", path=f"m{m}"), "astar"), f"k{i}", "astar", "{}")
        for i, m in enumerate(maps)
    ]
    chunks = make_chunks(runs, size)
    assert [r.key for ch in chunks for r in ch.runs] == [r.key for r in runs]
    assert all(1 <= len(ch.runs) <= size for ch in chunks)
    assert all({r.spec.map for r in ch.runs} == {ch.map} for ch in chunks)
    # a chunk ends only when it is full or the next run is on another map
    for a, b in zip(chunks, chunks[1:]):
        assert len(a.runs) == size or a.map != b.map


@given(n=st.integers(0, 10**6), workers=st.integers(1, 512))
def test_chunk_rule_bounds(n, workers):
    from forestnav.batch.engine import MAX_CHUNK, TASKS_PER_WORKER

    c = chunk_size(n, workers)
    assert 1 <= c <= MAX_CHUNK
    # the smallest chunk that makes at most 4 tasks per worker, unless capped at MAX_CHUNK
    target = TASKS_PER_WORKER * workers
    if c < MAX_CHUNK:
        assert -(-n // c) <= target
    if c > 1:
        assert -(-n // (c - 1)) > target


def test_a_row_is_timed_warm_over_its_repeats():
    """One untimed call, then ``repeats`` timed ones whose medians the row keeps."""
    import numpy as np

    from forestnav import GridMap, plan
    from forestnav.batch.rows import timed

    grid = GridMap(np.zeros((6, 6), bool))
    calls = []

    def call():
        calls.append(1)
        return plan(grid, (0, 0), (5, 5), "astar")

    result, time_s, search_s = timed(call, 3)
    assert len(calls) == 4 and result.ok
    assert 0 < search_s <= time_s
