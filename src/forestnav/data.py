"""Where the shared benchmark data lives.

All tests, benchmarks and experiments reach the Moving AI maps and forest clouds
through :func:`data_dir`: the environment variable ``FORESTNAV_DATA`` when set,
otherwise ``../shared/data`` relative to the project root (the folder that holds
``pyproject.toml``), falling back to ``../shared/data`` relative to the current
directory.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["data_dir", "data_path"]


def data_dir() -> Path:
    """Return the data folder (it may not exist; callers check)."""
    env = os.environ.get("FORESTNAV_DATA")
    if env:
        return Path(env).expanduser()
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file():
            return (parent / ".." / "shared" / "data").resolve()
    return (Path.cwd() / ".." / "shared" / "data").resolve()


def data_path(*parts: str) -> Path:
    """Return ``data_dir() / parts``."""
    return data_dir().joinpath(*parts)
