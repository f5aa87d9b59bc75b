"""Start-up: what a plain plan imports, and numba's linear algebra still there after it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

_PROBE = """
import json, sys
import numpy as np
import forestnav
from forestnav import GridMap, plan
r = plan(GridMap(np.zeros((8, 8), bool)), (0, 0), (7, 7))
before = "scipy.linalg" in sys.modules
import numba
@numba.njit
def dot(a, b):
    return np.dot(a, b)
v = float(dot(np.arange(3.0), np.arange(3.0)))  # numba's BLAS path imports scipy.linalg now
print(json.dumps({"ok": r.ok, "scipy_linalg": before, "dot": v}))
"""


def _run(env_extra: dict[str, str]) -> dict[str, object]:
    env = {"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin", **env_extra}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def test_a_plain_plan_does_not_import_scipy_linalg_and_numba_blas_still_works():
    got = _run({})
    assert got == {"ok": True, "scipy_linalg": False, "dot": 5.0}


def test_the_probe_can_be_kept():
    """FORESTNAV_BLAS_PROBE=1: numba's own start-up (it imports scipy.linalg for its probe)."""
    got = _run({"FORESTNAV_BLAS_PROBE": "1"})
    assert got == {"ok": True, "scipy_linalg": True, "dot": 5.0}
