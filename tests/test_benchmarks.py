"""The probes `make bench` runs in fresh processes still name what the package has.

The benchmarks are not collected by pytest and their timings are never asserted;
but their compile and start-up probes reach into the compiled kernels by name,
and a renamed kernel made `make bench` fail only after minutes of benchmarking.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import forestnav

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}", BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def _run(code: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(Path(forestnav.__file__).resolve().parents[1])}
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_bench_astar_compile_probe_runs():
    doc = _run(_module("bench_astar")._COMPILE_PROBE)
    assert set(doc) == {
        "import_s",
        "first_call_s",
        "first_call_cc_s",
        "later_call_s",
        "kernel_cache_hits",
        "kernel_cache_misses",
    }
    # the A* entry ran: it was loaded from the cache or compiled, once
    assert doc["kernel_cache_hits"] + doc["kernel_cache_misses"] == 1


@pytest.mark.slow
def test_bench_targets_startup_probe_runs():
    doc = _run(_module("bench_targets").PROBE)
    assert set(doc) == {"seconds", "compiled"} and doc["compiled"] >= 0
