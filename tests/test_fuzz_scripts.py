"""``scripts/fuzz_maps.py`` keeps its time budget: a round past it is stopped, its group ended."""

from __future__ import annotations

import importlib.util
import os
import sys
import textwrap
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "fuzz_maps.py"


@pytest.fixture(scope="module")
def fuzz_maps() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fuzz_maps_script", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _gone(pid: int) -> bool:
    """True when ``pid`` no longer runs (exited, or a zombie waiting for its parent)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def test_a_round_past_its_budget_is_stopped_with_its_children(
    fuzz_maps: ModuleType, tmp_path: Path
) -> None:
    pids = tmp_path / "pids"
    code = textwrap.dedent(
        f"""
        import os, subprocess, sys, time
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        open({str(pids)!r}, "w").write(f"{{os.getpid()}} {{child.pid}}")
        time.sleep(600)
        """
    )
    run = fuzz_maps.run_round([sys.executable, "-c", code], dict(os.environ), 2.0, 1.0)
    assert run.returncode is None
    parent, child = (int(v) for v in pids.read_text().split())
    assert _gone(parent) and _gone(child)


def test_a_round_within_its_budget_reports_its_exit_code(fuzz_maps: ModuleType) -> None:
    run = fuzz_maps.run_round([sys.executable, "-c", "print('3 passed')"], dict(os.environ), 60)
    assert run.returncode == 0 and run.stdout.strip() == "3 passed"


def test_the_budget_stops_the_rounds(
    fuzz_maps: ModuleType, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    budgets: list[float] = []

    def stopped(cmd: list[str], env: dict[str, str], budget: float, grace: float) -> object:
        budgets.append(budget)
        assert grace <= 0.1 * 60 * 0.5 + 1e-9  # a tenth of the half-minute budget at most
        return fuzz_maps.Round(None, "", "")

    monkeypatch.setattr(fuzz_maps, "run_round", stopped)
    assert fuzz_maps.main(["--minutes", "0.5", "--seed", "7"]) == 0
    out = capsys.readouterr().out
    assert "round 1: seed 7: stopped at the 0.5-minute budget" in out
    assert "0 complete round(s)" in out
    assert len(budgets) == 1 and 0 < budgets[0] <= 30.0
