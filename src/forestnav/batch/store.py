"""The results store: one SQLite file, one row per run, committed as each run comes back.

Modelled on OMPL's benchmark database (the one Planner Arena reads): a table
``experiments`` with one row per invocation (what ran, where, with which
version) and a table ``runs`` with one row per run and its measured properties
as columns. forestnav's ``runs`` are keyed by :func:`~forestnav.batch.campaign.run_key`
(the map's content, the query, the planner and its resolved parameters, the
forestnav version), so a rerun skips what is already there and the same run
is never stored twice.

The file is in WAL mode: the client commits a transaction per finished task,
readers (``--summary``, a second terminal) never block it, and a client killed
at any moment leaves every committed row intact and no partial one (a
transaction is all or nothing). ``synchronous=NORMAL``: a committed row
survives the process being killed; after a power cut the last transactions
may be lost, never the file's consistency.

A store written by an older forestnav (schema 1: no columns for runs on voxel
maps) is read as it is, and migrated when a campaign opens it to write: the
columns of the newer schemas are added (``ALTER TABLE ... ADD COLUMN``, empty
for the old rows), nothing else changes. A store of a newer schema is refused.

Every open runs SQLite's ``PRAGMA quick_check`` first (the structure of every
page: a damaged or truncated file, a file that is no database), before a
campaign writes a row or a summary reads one, and refuses a store that fails
it with a one-line :class:`~forestnav.errors.StoreError` that says how to
salvage its rows. Any later SQLite error (the file damaged while open, a lock
held too long) is a one-line ``StoreError`` too, never a traceback.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any

from forestnav import __version__
from forestnav.errors import StoreError

__all__ = ["RUN_COLUMNS", "SCHEMA_COLUMNS", "SCHEMA_VERSION", "Store", "schema_sql"]

SCHEMA_VERSION = 2

#: column -> (SQLite type, meaning); the ``runs`` table, in this order
RUN_COLUMNS: dict[str, tuple[str, str]] = {
    "key": ("TEXT PRIMARY KEY", "hash of map content, query, planner, resolved params, version"),
    "experiment_id": ("INTEGER", "the invocation that stored the run (experiments.id)"),
    "experiment": ("TEXT", "campaign name (or table1/2/3 for forestnav reproduce)"),
    "map": ("TEXT", "map file name (or the generated map's label)"),
    "map_digest": ("TEXT", "content hash of the map (shape, cell size, origin, occupancy)"),
    "source": ("TEXT", "scenario file name, or random(seed=S)"),
    "query": ("INTEGER", "index of the query in its source (scen line, random draw)"),
    "planner": ("TEXT", "registered planner name"),
    "config": ("TEXT", "planner name and the parameters the spec set"),
    "params": ("TEXT", "resolved configuration as JSON (every field, defaults included)"),
    "start_x": ("INTEGER", "start cell column"),
    "start_y": ("INTEGER", "start cell row (from the top)"),
    "goal_x": ("INTEGER", "goal cell column"),
    "goal_y": ("INTEGER", "goal cell row"),
    "status": ("TEXT", "lowercase status name (success, no_path, ..., error)"),
    "success": ("INTEGER", "1 for a path, else 0"),
    "message": ("TEXT", "why the run failed (planner message or the error)"),
    "cost": ("REAL", "cost of the path (octile cost for the A* family)"),
    "length": ("REAL", "path length in cells"),
    "length_m": ("REAL", "path length in metres"),
    "optimal": ("REAL", "optimal cost of the query when known (scen optimal_length)"),
    "rel_length": ("REAL", "length / optimal"),
    "expanded": ("INTEGER", "nodes expanded (RRT, APF: iterations)"),
    "generated": ("INTEGER", "nodes generated"),
    "waypoints": ("INTEGER", "points of the returned path"),
    "turning_points": ("INTEGER", "turning points (forestnav.metrics)"),
    "total_turning_angle_deg": ("REAL", "sum of heading changes, degrees"),
    "min_clearance_m": ("REAL", "smallest distance to a raw obstacle, metres"),
    "max_curvature_per_m": ("REAL", "largest Menger curvature, 1/m"),
    "time_s": ("REAL", "planner wall time, seconds (median of the repeats)"),
    "search_time_s": ("REAL", "search stage wall time, seconds"),
    "collision": ("INTEGER", "1 when the dense re-check found the path in collision"),
    "smoothing_fallback": ("INTEGER", "1 when smoothing fell back to the polyline"),
    "size": ("INTEGER", "map width in cells (reproduce: the generator's size)"),
    "seed": ("INTEGER", "map seed (reproduce)"),
    "attempt": ("INTEGER", "map generator attempt (reproduce)"),
    "pair": ("INTEGER", "query label (reproduce)"),
    "stage": ("TEXT", "row label (reproduce)"),
    "a": ("REAL", "improved A* parameter a, when the planner has it"),
    "b": ("REAL", "improved A* parameter b"),
    "k": ("REAL", "improved A* steering weight k"),
    "run_seed": ("INTEGER", "seed of a stochastic planner"),
    "repeats": ("INTEGER", "timed repeats"),
    "worker": ("TEXT", "host:pid of the process that ran it"),
    "finished": ("REAL", "when the run finished, Unix seconds"),
    "forestnav": ("TEXT", "forestnav version"),
    # schema 2: runs on voxel maps (forestnav reproduce table4)
    "start_z": ("INTEGER", "start voxel layer (runs on a voxel map)"),
    "goal_z": ("INTEGER", "goal voxel layer"),
    "variant": ("TEXT", "the map a voxel run planned on: 3d, or the 2D slice or band"),
    "height_m": ("REAL", "flight height above ground of the query, metres"),
    "max_climb_deg": ("REAL", "steepest climb or descent of the path, degrees"),
    "climb_limit_deg": ("REAL", "the planner's climb limit, degrees (0: none)"),
    "total_ascent_m": ("REAL", "sum of the path's climbs, metres"),
    "total_descent_m": ("REAL", "sum of the path's descents, metres"),
    "min_height_m": ("REAL", "lowest point of the path above ground, metres"),
    "max_height_m": ("REAL", "highest point of the path above ground, metres"),
}
#: the columns each schema version added to ``runs`` (a store is migrated by adding them)
SCHEMA_COLUMNS = {1: tuple(RUN_COLUMNS)[: list(RUN_COLUMNS).index("start_z")]}
SCHEMA_COLUMNS[2] = tuple(c for c in RUN_COLUMNS if c not in SCHEMA_COLUMNS[1])

_EXPERIMENT_COLUMNS = {
    "id": "INTEGER PRIMARY KEY",
    "name": "TEXT",
    "spec": "TEXT",
    "started": "REAL",
    "forestnav": "TEXT",
    "python": "TEXT",
    "hostname": "TEXT",
    "engine": "TEXT",
    "workers": "INTEGER",
    "runs_total": "INTEGER",
}


def schema_sql() -> str:
    """The ``CREATE`` statements of the store (what the README documents)."""
    runs = ",\n  ".join(f"{k} {t}" for k, (t, _) in RUN_COLUMNS.items())
    exps = ",\n  ".join(f"{k} {t}" for k, t in _EXPERIMENT_COLUMNS.items())
    return (
        "CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT);\n"
        f"CREATE TABLE IF NOT EXISTS experiments (\n  {exps}\n);\n"
        f"CREATE TABLE IF NOT EXISTS runs (\n  {runs}\n);\n"
        "CREATE INDEX IF NOT EXISTS runs_by_map ON runs (map, planner, config);\n"
        "CREATE TABLE IF NOT EXISTS paths (\n  key TEXT PRIMARY KEY REFERENCES runs (key),\n"
        "  path TEXT,\n  stages TEXT\n);\n"
    )


def _sql_value(v: Any) -> Any:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, dict | list | tuple):
        return json.dumps(v)
    return v


class Store:
    """A results store (SQLite, WAL); open it with ``with Store(path) as s:``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "runs.sqlite"
    >>> with Store(path) as s:
    ...     s.add([{"key": "k1", "planner": "astar", "status": "success", "cost": 2.0}])
    1
    >>> with Store(path) as s:  # a rerun: the key is there already
    ...     s.add([{"key": "k1", "planner": "astar", "status": "success"}]), s.keys()
    (0, {'k1'})
    """

    def __init__(self, path: str | os.PathLike[str], *, create: bool = True) -> None:
        self.path = Path(path)
        if not create and not self.path.is_file():
            raise StoreError(f"store not found: {self.path}")
        if self.path.is_dir():
            raise StoreError(f"store {self.path} is a folder, not a SQLite file")
        if create and not self.path.parent.is_dir():
            raise StoreError(f"cannot create store {self.path}: folder {self.path.parent} missing")
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open store {self.path}: {exc}") from None
        try:
            with self._sql():
                self._check()
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=NORMAL")
                self._setup(create)
        except BaseException:
            self._db.close()
            raise

    def _check(self) -> None:
        """Refuse a file that fails ``PRAGMA quick_check`` (before anything reads or writes it)."""
        found = [str(r[0]) for r in self._db.execute("PRAGMA quick_check(2)")]
        if found != ["ok"]:
            # the first problem names its page (the others say the same of other pages)
            lines = [x.strip() for f in found for x in f.splitlines()]
            first = next((x for x in lines if x and not x.startswith("***")), "quick_check failed")
            raise StoreError(self._damaged(first))

    def _damaged(self, why: str) -> str:
        p = self.path
        return (
            f"store {p} is damaged (SQLite: {why[:120]}); it was left as it is: salvage its "
            f"rows with 'sqlite3 {p} .recover | sqlite3 NEW.sqlite' and use that, or give a "
            "new --store"
        )

    @contextmanager
    def _sql(self) -> Iterator[None]:
        """SQLite errors as one-line :class:`StoreError` s that say what to do."""
        try:
            yield
        except sqlite3.DatabaseError as exc:
            text = " ".join(str(exc).split())
            if "not a database" in text:
                raise StoreError(
                    f"{self.path} is not a forestnav store (SQLite: {text}): give the store a "
                    "campaign wrote, or a new file name"
                ) from None
            if "locked" in text or "busy" in text:
                raise StoreError(
                    f"store {self.path} is locked by another process ({text}); wait for it or "
                    "use another store"
                ) from None
            if isinstance(exc, sqlite3.OperationalError) and "malformed" not in text:
                raise StoreError(f"store {self.path}: {text}") from None
            raise StoreError(self._damaged(text)) from None

    def _setup(self, create: bool) -> None:
        tables = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master")}
        if "runs" in tables:
            row = None
            if "meta" in tables:
                row = self._db.execute("SELECT value FROM meta WHERE name='schema'").fetchone()
            if row is None:
                raise StoreError(f"{self.path} has a runs table but is not a forestnav store")
            version = int(row[0])
            if version > SCHEMA_VERSION:
                raise StoreError(
                    f"{self.path} has store schema {version}, written by a newer forestnav "
                    f"(this one reads schemas up to {SCHEMA_VERSION}); upgrade forestnav or "
                    "use a new store"
                )
            if version < SCHEMA_VERSION and create:
                self._migrate(version)
            return
        if not create:
            raise StoreError(f"{self.path} is not a forestnav store (no runs table)")
        self._db.executescript("BEGIN IMMEDIATE;\n" + schema_sql() + "COMMIT;")
        with self._transaction() as db:
            db.execute(
                "INSERT OR IGNORE INTO meta VALUES ('schema', ?), ('created_by', ?)",
                (str(SCHEMA_VERSION), f"forestnav {__version__}"),
            )

    def _migrate(self, version: int) -> None:
        """Add the columns of the newer schemas (nullable: the old rows keep their values)."""
        with self._transaction() as db:
            have = {r[1] for r in db.execute("PRAGMA table_info(runs)")}
            for v in range(version + 1, SCHEMA_VERSION + 1):
                for col in SCHEMA_COLUMNS[v]:
                    if col not in have:
                        db.execute(f"ALTER TABLE runs ADD COLUMN {col} {RUN_COLUMNS[col][0]}")
            db.execute("UPDATE meta SET value = ? WHERE name = 'schema'", (str(SCHEMA_VERSION),))

    class _Tx:
        def __init__(self, db: sqlite3.Connection) -> None:
            self.db = db

        def __enter__(self) -> sqlite3.Connection:
            if not self.db.in_transaction:
                self.db.execute("BEGIN IMMEDIATE")
            return self.db

        def __exit__(self, typ: type[BaseException] | None, *_: object) -> None:
            if not self.db.in_transaction:
                return
            self.db.execute("ROLLBACK" if typ is not None else "COMMIT")

    def _transaction(self) -> Store._Tx:
        return Store._Tx(self._db)

    # ------------------------------------------------------------------ write
    def begin_experiment(
        self, name: str, *, spec: str = "", engine: str = "", workers: int = 0, runs_total: int = 0
    ) -> int:
        """Record an invocation (like OMPL's ``experiments`` row); returns its id."""
        with self._sql(), self._transaction() as db:
            cur = db.execute(
                "INSERT INTO experiments (name, spec, started, forestnav, python, hostname, "
                "engine, workers, runs_total) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    name,
                    spec,
                    time.time(),
                    __version__,
                    platform.python_version(),
                    socket.gethostname(),
                    engine,
                    workers,
                    runs_total,
                ),
            )
            return int(cur.lastrowid or 0)

    def add(
        self,
        rows: Sequence[Mapping[str, Any]],
        paths: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> int:
        """Insert rows (and paths by key) in one transaction; returns the rows that were new.

        A row whose key is already stored is left as it was (the first result wins).
        Unknown columns are an error.
        """
        if not rows:
            return 0
        cols = list(RUN_COLUMNS)
        unknown = {c for r in rows for c in r} - set(cols)
        if unknown:
            raise StoreError(f"unknown store columns {sorted(unknown)}")
        sql = (
            f"INSERT OR IGNORE INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})"
        )
        new = 0
        with self._sql(), self._transaction() as db:
            for r in rows:
                cur = db.execute(sql, [_sql_value(r.get(c)) for c in cols])
                new += cur.rowcount
            for key, p in (paths or {}).items():
                db.execute(
                    "INSERT OR IGNORE INTO paths (key, path, stages) VALUES (?, ?, ?)",
                    (key, json.dumps(p.get("path")), json.dumps(p.get("stages") or {})),
                )
        return new

    def delete(self, where: str, args: Sequence[Any] = ()) -> int:
        """Delete the runs matching an SQL condition (and their paths); returns the count."""
        with self._sql(), self._transaction() as db:
            db.execute(f"DELETE FROM paths WHERE key IN (SELECT key FROM runs WHERE {where})", args)
            return int(db.execute(f"DELETE FROM runs WHERE {where}", args).rowcount)

    # ------------------------------------------------------------------- read
    def keys(self) -> set[str]:
        """Keys of every stored run."""
        with self._sql():
            return {r[0] for r in self._db.execute("SELECT key FROM runs")}

    def count(self) -> int:
        """Number of stored runs."""
        with self._sql():
            return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def rows(self, where: str = "1", args: Sequence[Any] = ()) -> list[dict[str, Any]]:
        """Stored runs matching an SQL condition, as dicts (booleans as 0/1), in key order."""
        return list(self.iter_rows(where, args))

    def iter_rows(self, where: str = "1", args: Sequence[Any] = ()) -> Iterator[dict[str, Any]]:
        """Like :meth:`rows`, one at a time."""
        with self._sql():
            cur = self._db.execute(f"SELECT * FROM runs WHERE {where} ORDER BY rowid", args)
            names = [d[0] for d in cur.description]
            for r in cur:
                yield dict(zip(names, r, strict=True))

    def paths(self, keys: Iterable[str]) -> dict[str, dict[str, Any]]:
        """Stored paths by key (``{"path": [[x, y], ...], "stages": {...}}``)."""
        out = {}
        with self._sql():
            for k in keys:
                r = self._db.execute(
                    "SELECT path, stages FROM paths WHERE key = ?", (k,)
                ).fetchone()
                if r is not None:
                    out[k] = {"path": json.loads(r[0]), "stages": json.loads(r[1])}
        return out

    def experiments(self) -> list[dict[str, Any]]:
        """The ``experiments`` rows."""
        with self._sql():
            cur = self._db.execute("SELECT * FROM experiments ORDER BY id")
            names = [d[0] for d in cur.description]
            return [dict(zip(names, r, strict=True)) for r in cur]

    # -------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(
        self,
        typ: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
