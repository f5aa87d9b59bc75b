"""Collection rules for the whole tree (the tests and the docstring examples under src/)."""

from __future__ import annotations

from importlib import import_module

import pytest

# Modules whose import needs an optional extra: without it their docstring
# examples are reported as skipped, with the extra that would run them.
_NEEDS = {("serve", "app.py"): ("starlette", "pip install -e '.[serve]'")}


@pytest.hookimpl(tryfirst=True)
def pytest_make_collect_report(collector: pytest.Collector) -> pytest.CollectReport | None:
    path = getattr(collector, "path", None)
    if path is None:
        return None
    need = _NEEDS.get((path.parent.name, path.name))
    if need is None:
        return None
    try:
        import_module(need[0])
    except ImportError:
        pass
    else:
        return None
    reason = f"Skipped: {path.name} needs {need[0]} ({need[1]})"
    return pytest.CollectReport(collector.nodeid, "skipped", (str(path), 0, reason), [])
