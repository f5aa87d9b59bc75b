"""`forestnav reproduce` on the batch engine: rows in the store, resumable, the same CSVs."""

from __future__ import annotations

import json

import pytest

from forestnav.batch import Store
from forestnav.cli import main
from forestnav.reproduce import reproduce
from forestnav.reproduce.common import read_rows

TIME_COLUMNS = {"time_s", "search_time_s"}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in rows]


def _quiet(msg: str) -> None:
    pass


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """table2 --quick the classic way (CSV streamed in this process)."""
    out = tmp_path_factory.mktemp("plain")
    reproduce("table2", out, quick=True, repeats=1, progress=False, log=_quiet)
    return _strip(read_rows(out / "table2.csv"))


def test_store_run_resumes_and_writes_the_same_csv(tmp_path, plain):
    logs: list[str] = []
    doc = reproduce(
        "table2", tmp_path, quick=True, repeats=1, progress=False, log=logs.append, workers=0
    )
    assert _strip(read_rows(tmp_path / "table2.csv")) == plain
    store = tmp_path / "runs.sqlite"
    with Store(store) as s:
        assert s.count() == len(plain)
        rows = s.rows()
        # an interrupted reproduction: a third of the runs never made it to the store
        lost = [r["key"] for r in rows[::3]]
        for k in lost:
            s.delete("key = ?", (k,))
        kept = {r["key"]: r["time_s"] for r in rows if r["key"] not in lost}
    (tmp_path / "table2.csv").unlink()
    logs.clear()
    doc2 = reproduce(
        "table2", tmp_path, quick=True, repeats=1, progress=False, log=logs.append, workers=0
    )
    assert any(f"{len(kept)} of {len(plain)} runs already in the store" in m for m in logs)
    with Store(store) as s:
        after = {r["key"]: r["time_s"] for r in s.rows()}
    assert len(after) == len(plain)
    assert all(after[k] == t for k, t in kept.items())  # stored rows were not run again
    assert _strip(read_rows(tmp_path / "table2.csv")) == plain
    # the report is built from the rows in the store, and its figures from the stored paths
    assert doc2["table2"]["maps_per_size"] == doc["table2"]["maps_per_size"] == 5
    paths = json.loads((tmp_path / "table2_paths.json").read_text())
    assert set(paths) == {"20", "30", "40", "50"}
    assert set(paths["20"]["paths"]) >= {"traditional", "opt1", "opt1+2", "opt1+2+3"}
    assert (tmp_path / "report.md").stat().st_size > 0


@pytest.mark.slow
def test_cli_reproduce_on_a_local_cluster(tmp_path, plain, capsys):
    pytest.importorskip("distributed")
    store = tmp_path / "elsewhere.sqlite"
    argv = ["reproduce", "table2", "--quick", "--repeats", "1", "--no-progress"]
    argv += ["--out", str(tmp_path), "--workers", "2", "--store", str(store)]
    assert main(argv) == 0
    assert "table2: opt1+2+3 vs A*" in capsys.readouterr().out
    assert _strip(read_rows(tmp_path / "table2.csv")) == plain
    with Store(store) as s:
        workers = {r["worker"] for r in s.rows()}
        assert s.count() == len(plain) and len(workers) == 2
        assert s.experiments()[-1]["engine"] == "dask-local"


def test_cli_reproduce_engine_options(tmp_path, capsys):
    argv = ["reproduce", "table2", "--out", str(tmp_path), "--workers", "-1"]
    assert main(argv) == 2 and "--workers" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*argv[:-1], "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert "not allowed" in capsys.readouterr().err
