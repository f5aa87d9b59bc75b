"""forestnav batch on Dask: a killed client resumes, a killed worker's tasks rerun, failures stay.

Every cluster runs on 127.0.0.1 and is started by the test that needs it; every
wait is bounded, and every process a test starts is killed at its end.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from conftest import require_data

pytest.importorskip("distributed")

from forestnav import GridMap
from forestnav.batch import Campaign, Store, load_campaign, run_batch
from forestnav.batch.dask_engine import DaskExecutor
from forestnav.batch.spec import MapSpec
from forestnav.batch.tasks import ERROR
from forestnav.maps.io import save_map

pytestmark = pytest.mark.slow

CLI = [sys.executable, "-c", "import sys; from forestnav.cli import main; sys.exit(main())"]


def campaign_spec(folder: Path, arena_lines: int = 160, pairs: int = 60) -> Path:
    """Moving AI arena scenarios (optimum known) plus slow far queries on a 512x512 map."""
    arena = require_data("movingai", "maps", "dao", "arena.map")
    scen = require_data("movingai", "scenarios", "dao", "arena.map.scen")
    big = require_data("movingai", "maps", "random", "random512-10-0.map")
    p = folder / "campaign.yaml"
    p.write_text(
        textwrap.dedent(
            f"""
            runs:
              - {{map: {arena}, scen: {scen}, limit: {arena_lines}}}
              - {{map: {big}, random: {{count: {pairs}, seed: 5, min_distance: 300}}}}
            planners:
              - {{name: astar}}
              - {{name: dijkstra}}
            """
        )
    )
    return p


def check_store(store: Path, campaign: Campaign) -> list[dict]:
    """Every run of the campaign exactly once, all solved, optimal costs where they are known."""
    db = sqlite3.connect(store)
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        keys = [r[0] for r in db.execute("SELECT key FROM runs")]
    finally:
        db.close()
    assert sorted(keys) == sorted(r.key for r in campaign.runs)
    with Store(store) as s:
        rows = s.rows()
    assert all(r["status"] == "success" for r in rows), {r["status"] for r in rows}
    known = [r for r in rows if r["optimal"] is not None]
    assert len(known) == sum(r.spec.optimal is not None for r in campaign.runs)
    # A* and Dijkstra are optimal: their costs are the Moving AI optima
    assert known and all(abs(r["cost"] - r["optimal"]) < 1e-3 for r in known)
    return rows


def count_rows(store: Path) -> int:
    if not store.exists():
        return 0
    try:
        db = sqlite3.connect(store, timeout=5)
        try:
            return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            db.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


def wait_for(cond: Callable[[], bool], timeout_s: float, what: str, step_s: float = 0.05) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


class Processes:
    """Processes a test starts, each in its own session; all killed at teardown."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.started: list[subprocess.Popen] = []

    def start(self, cmd: list[str], name: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "wb")
        p = subprocess.Popen(
            cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        self.started.append(p)
        return p

    def kill_group(self, p: subprocess.Popen) -> None:
        """Kill ``p``'s whole session (the client and the local cluster it started)."""
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=30)

    def stop_all(self) -> None:
        for p in self.started:
            self.kill_group(p)


@pytest.fixture
def procs(tmp_path) -> Iterator[Processes]:
    ps = Processes(tmp_path)
    try:
        yield ps
    finally:
        ps.stop_all()


def _alive(p: subprocess.Popen, folder: Path, name: str) -> None:
    if p.poll() is not None:
        log = (folder / f"{name}.log").read_text(errors="replace")[-2000:]
        raise AssertionError(f"{name} exited with {p.returncode}:\n{log}")


# ----------------------------------------------------------------- the client
def test_client_sigkill_mid_campaign_then_resume(tmp_path, procs):
    spec = campaign_spec(tmp_path, pairs=100)
    campaign = load_campaign(spec)
    total = len(campaign.runs)
    store = tmp_path / "runs.sqlite"
    cmd = [*CLI, "batch", str(spec), "--store", str(store), "--workers", "2", "--chunk", "2"]
    cmd += ["--json", "--no-progress"]
    client = procs.start(cmd, "client")

    def some_rows() -> bool:
        _alive(client, tmp_path, "client")
        return count_rows(store) >= 20

    wait_for(some_rows, 240, "the first committed rows")
    seen = time.time()
    os.kill(client.pid, signal.SIGKILL)  # the client only: no chance to clean up
    client.wait(timeout=30)
    stored = count_rows(store)
    procs.kill_group(client)  # the orphaned local cluster
    assert 20 <= stored < total, "the campaign finished before the client was killed"
    # rows are committed as their runs finish, not held back: the newest one is fresh
    with Store(store) as s:
        lag = seen - max(r["finished"] for r in s.rows())
    assert lag < 3.0, f"the newest committed row finished {lag:.1f} s before it was seen"

    with Store(store) as s:  # what was committed is intact and has no partial row
        rows = s.rows()
    assert len(rows) == stored and all(r["status"] == "success" for r in rows)

    out = subprocess.run(
        cmd, capture_output=True, timeout=600, start_new_session=True, stdin=subprocess.DEVNULL
    )
    assert out.returncode == 0, out.stderr.decode()[-2000:]
    doc = json.loads(out.stdout)
    assert (doc["total"], doc["skipped"], doc["ran"], doc["failed"]) == (
        total,
        stored,
        total - stored,
        0,
    )
    check_store(store, campaign)


# ----------------------------------------------------------------- the workers
def test_worker_killed_mid_campaign_its_tasks_rerun(tmp_path):
    campaign = load_campaign(campaign_spec(tmp_path, arena_lines=40, pairs=40))
    killed: list[tuple[int, int]] = []
    with Store(tmp_path / "runs.sqlite") as store, DaskExecutor(2) as ex:

        def kill_a_busy_worker(n: int) -> None:
            if killed:
                return
            busy = {w: ts for w, ts in ex.client.processing().items() if ts}
            if not busy:
                return
            pids = ex.client.run(os.getpid)
            victim = sorted(busy)[0]
            os.kill(pids[victim], signal.SIGKILL)  # the nanny starts a new one
            killed.append((pids[victim], len(busy[victim])))

        counts = run_batch(
            campaign.runs, store, ex, maps=campaign.maps, chunk=2, progress=kill_a_busy_worker
        )
        left = store.count()
    assert killed and killed[0][1] >= 1  # the worker died with tasks of its own
    assert (counts.ran, counts.failed, left) == (len(campaign.runs), 0, len(campaign.runs))
    rows = check_store(tmp_path / "runs.sqlite", campaign)
    assert len({r["worker"] for r in rows}) >= 2


def test_unreachable_scheduler_is_one_line_and_leaves_no_store(tmp_path):
    spec = campaign_spec(tmp_path, arena_lines=5, pairs=1)
    store = tmp_path / "runs.sqlite"
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"}
    cmd = [*CLI, "batch", str(spec), "--store", str(store), "--scheduler", "tcp://127.0.0.1:9"]
    out = subprocess.run(cmd, capture_output=True, timeout=120, env=env, stdin=subprocess.DEVNULL)
    err = out.stderr.decode()
    assert out.returncode == 2 and err.startswith("forestnav batch: error: cannot reach")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not list(tmp_path.glob("runs.sqlite*"))


def test_external_scheduler_and_two_workers_one_killed(tmp_path, procs):
    sched_file = tmp_path / "scheduler.json"
    sched = procs.start(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",
            "--scheduler-file",
            str(sched_file),
        ],
        "scheduler",
    )

    def scheduler_up() -> bool:
        _alive(sched, tmp_path, "scheduler")
        return sched_file.exists() and sched_file.stat().st_size > 0

    wait_for(scheduler_up, 60, "the scheduler file")
    address = json.loads(sched_file.read_text())["address"]
    assert address.startswith("tcp://127.0.0.1:")
    workers = [
        procs.start(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--name",
                f"w{i}",
            ],
            f"worker{i}",
        )
        for i in range(2)
    ]
    spec = campaign_spec(tmp_path, arena_lines=60, pairs=40)
    campaign = load_campaign(spec)
    store = tmp_path / "runs.sqlite"
    cmd = [*CLI, "batch", str(spec), "--store", str(store), "--scheduler", address]
    cmd += ["--chunk", "2", "--json", "--no-progress"]
    client = procs.start(cmd, "client")

    def some_rows() -> bool:
        for i, w in enumerate(workers):
            _alive(w, tmp_path, f"worker{i}")
        _alive(client, tmp_path, "client")
        return count_rows(store) >= 20

    wait_for(some_rows, 240, "the first committed rows")
    os.kill(workers[0].pid, signal.SIGKILL)  # no nanny: this worker is gone for good
    assert count_rows(store) < len(campaign.runs)
    wait_for(lambda: client.poll() is not None, 600, "the campaign to finish")
    assert client.returncode == 0, (tmp_path / "client.log").read_text()[-2000:]
    doc = json.loads((tmp_path / "client.log").read_text().strip().splitlines()[-1])
    assert (doc["ran"], doc["failed"], doc["engine"]) == (len(campaign.runs), 0, "dask")
    rows = check_store(store, campaign)
    pids = {int(r["worker"].rsplit(":", 1)[1]) for r in rows}
    assert pids <= {w.pid for w in workers} and workers[1].pid in pids


# ----------------------------------------------------------------- failures
def test_failing_runs_and_tasks_are_stored_not_retried(tmp_path):
    occ = np.zeros((12, 16), bool)
    occ[2:10, 7] = True
    save_map(GridMap(occ), tmp_path / "wall.npy")
    (tmp_path / "spec.yaml").write_text(
        "runs: [{map: wall.npy, random: {count: 6, seed: 3}}]\nplanners: [{name: astar}]\n"
    )
    c = load_campaign(tmp_path / "spec.yaml")
    # runs on a map that was not sent and whose file is gone: each run fails on the worker
    ghost = MapSpec("file", path=str(tmp_path / "gone.map"), digest="0" * 32)
    # a map sent with content that does not match its digest: the whole task fails
    wrong = MapSpec("file", path=str(tmp_path / "wall.npy"), digest="1" * 32)

    def moved(spec: MapSpec, tag: str) -> list:
        return [
            dataclasses.replace(r, spec=dataclasses.replace(r.spec, map=spec), key=r.key + tag)
            for r in c.runs[:3]
        ]

    runs = [*moved(ghost, "g"), *c.runs, *moved(wrong, "w")]
    maps = {**c.maps, wrong: GridMap(occ)}
    with Store(tmp_path / "runs.sqlite") as store, DaskExecutor(2) as ex:
        counts = run_batch(runs, store, ex, maps=maps, chunk=3)
        assert (counts.total, counts.ran, counts.failed) == (12, 12, 6)
        errors = {r["key"]: r["message"] for r in store.rows("status = ?", (ERROR,))}
        ok = store.rows("status = 'success'")
        assert len(ok) == 6
        assert all("MapFormatError" in errors[r.key + "g"] for r in c.runs[:3])
        assert all(
            errors[r.key + "w"].startswith("task failed: MapFormatError")
            and "digest" in errors[r.key + "w"]
            for r in c.runs[:3]
        )
        # stored, so a rerun does not try them again
        assert run_batch(runs, store, ex, maps=maps, chunk=3).ran == 0


# ------------------------------------------------------- a scheduler that is not one
class _FakeService:
    """A TCP service on 127.0.0.1 that is not Dask: it answers garbage, or never answers."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.conns: list[socket.socket] = []
        self.accepted = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:  # the accept timed out: look at stop again
                continue
            self.accepted += 1
            self.conns.append(conn)
            if self.mode == "garbage":
                try:  # an HTTP answer: its first 8 bytes read as a frame length are ~3 EiB
                    conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello" * 20)
                except OSError:
                    pass

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("garbage", "what answers there does not speak Dask's protocol (MemoryError)"),
        ("silent", "no Dask scheduler answered within 3 s"),
    ],
)
def test_scheduler_that_is_not_dask_is_one_line_in_bounded_time(tmp_path, mode, message):
    service = _FakeService(mode)
    try:
        spec = campaign_spec(tmp_path, arena_lines=5, pairs=1)
        store = tmp_path / "runs.sqlite"
        address = f"tcp://127.0.0.1:{service.port}"
        cmd = [*CLI, "batch", str(spec), "--store", str(store), "--scheduler", address]
        cmd += ["--connect-timeout", "2"]
        # without the bound, the silent service holds the client for ever: the 90 s
        # timeout of the subprocess would fail the test
        out = subprocess.run(cmd, capture_output=True, timeout=90, stdin=subprocess.DEVNULL)
    finally:
        service.close()
    err = out.stderr.decode()
    assert service.accepted >= 1  # the client did get through to it
    assert out.returncode == 2 and err.startswith(f"forestnav batch: error: cannot reach {address}")
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert "EiB" not in err
    assert not list(tmp_path.glob("runs.sqlite*"))


def test_identify_tells_a_scheduler_from_a_worker_and_waits_for_workers():
    from distributed import LocalCluster

    from forestnav.batch.dask_engine import EngineError, identify

    kw = {"threads_per_worker": 1, "processes": False, "protocol": "tcp", "host": "127.0.0.1"}
    with LocalCluster(n_workers=1, dashboard_address=None, **kw) as cluster:
        info = identify(cluster.scheduler_address, 10)
        assert info["type"] == "Scheduler" and info["n_workers"] == 1
        (worker,) = cluster.workers.values()
        with pytest.raises(EngineError, match="is a Dask Worker but is not a scheduler"):
            identify(worker.address, 10)
    with socket.create_server(("127.0.0.1", 0)) as s:
        free = s.getsockname()[1]  # closed below: nothing listens there
    with pytest.raises(EngineError, match=r"Timed out trying to connect .* after 1 s"):
        identify(f"tcp://127.0.0.1:{free}", 1)
    with LocalCluster(n_workers=0, dashboard_address=None, **kw) as empty:
        ex = DaskExecutor(scheduler=empty.scheduler_address, timeout_s=1)
        with pytest.raises(EngineError, match=r"has no workers \(waited 1 s\): start some"):
            ex.start()
        assert ex.client is None


# ------------------------------------------------------------------- Ctrl-C
def _session(pid: int) -> dict[int, str]:
    """Live processes of a session (zombies left out) and their command lines."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) != pid or fields[0] == "Z":  # session id, state
                continue
            out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
    return out


def test_ctrl_c_is_one_line_exit_130_and_closes_the_cluster(tmp_path, procs):
    spec = campaign_spec(tmp_path, arena_lines=10, pairs=200)
    store = tmp_path / "runs.sqlite"
    cmd = [*CLI, "batch", str(spec), "--store", str(store), "--workers", "2", "--chunk", "2"]
    cmd += ["--no-progress"]
    client = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )
    procs.started.append(client)

    def running() -> bool:
        if client.poll() is not None:
            raise AssertionError(f"the client exited early: {client.stderr.read().decode()}")
        return count_rows(store) >= 6

    wait_for(running, 240, "the first committed rows")
    workers = {p: c for p, c in _session(client.pid).items() if "spawn_main" in c}
    assert len(workers) == 2, _session(client.pid)
    os.killpg(client.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground group
    out, err = client.communicate(timeout=120)
    assert client.returncode == 130
    assert err.decode() == "forestnav batch: interrupted\n" and out == b""
    # the cluster is closed: none of its worker processes is left (one caught in the
    # middle of its exit, its command line already gone, is given a few seconds)

    def left() -> dict[int, str]:
        return {p: c for p, c in _session(client.pid).items() if "resource_tracker" not in c}

    deadline = time.monotonic() + 10.0
    while left() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not left(), left()
    db = sqlite3.connect(store)
    try:  # what was committed is intact
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        n, ok = db.execute("SELECT COUNT(*), SUM(status = 'success') FROM runs").fetchone()
    finally:
        db.close()
    assert n >= 6 and ok == n


def test_a_cluster_closed_on_an_interrupt_logs_nothing_and_restores_the_levels():
    """While an interrupted campaign tears its cluster down, Dask's loggers are muted (the
    command line says "interrupted" in one line); their levels come back afterwards."""
    import logging

    from forestnav.batch.dask_engine import _silenced

    seen: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            seen.append(record.getMessage())

    lg = logging.getLogger("distributed.test-silenced")
    parent = logging.getLogger("distributed")
    before = parent.level
    keep = Keep()
    lg.addHandler(keep)
    try:
        with _silenced("distributed"):
            lg.error("a worker was lost")
            lg.critical("the comm closed")
        assert seen == [] and parent.level == before
        parent.setLevel(logging.ERROR)
        lg.error("after")
        assert seen == ["after"]
    finally:
        lg.removeHandler(keep)
        parent.setLevel(before)


def test_an_interrupted_run_mutes_dask_before_it_cancels_and_until_the_cluster_closes(tmp_path):
    """The tasks an interrupted run cancels make the scheduler and the client's gathering
    thread log errors from their own threads ("Couldn't gather keys"), before the ``with``
    block's exit is reached: the run mutes Dask's loggers first, and close() restores them."""
    import logging

    from forestnav.batch.engine import make_chunks

    campaign = load_campaign(campaign_spec(tmp_path, arena_lines=10, pairs=40))
    parent = logging.getLogger("distributed")
    before = parent.level
    ex = DaskExecutor(1)
    with ex:
        gen = ex.run(make_chunks(campaign.runs, 2), campaign.maps)
        next(gen)
        assert parent.level == before  # a running campaign's errors still reach the log
        cluster = ex._cluster
        assert cluster is not None
        worker_pids = [w.pid for w in cluster.workers.values()]  # the nannies' processes
        assert len(worker_pids) == 1 and all(worker_pids)
        with pytest.raises(KeyboardInterrupt):
            gen.throw(KeyboardInterrupt)
        assert ex.client is not None and parent.level > logging.CRITICAL
    assert ex.client is None and parent.level == before
    # the cluster this executor started is closed with it: its worker process is gone
    assert cluster.status.name == "closed"
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(Path(f"/proc/{p}").exists() for p in worker_pids):
        time.sleep(0.05)
    assert not any(Path(f"/proc/{p}").exists() for p in worker_pids)
    # a run that finishes mutes nothing
    with DaskExecutor(1) as ex2:
        assert len(list(ex2.run(make_chunks(campaign.runs[:4], 2), campaign.maps))) == 2
        assert parent.level == before
