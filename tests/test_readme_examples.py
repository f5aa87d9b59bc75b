"""Every shell example of the README runs as written, against the shared data.

The README's ```sh blocks run in order, each as one ``bash -e`` script, in a
fresh folder laid out as a checkout is (``../shared/data`` beside it), with the
installed ``forestnav`` on the PATH; a ```yaml block whose first line is
``# NAME.yaml ...`` is written to that file first. A block that cannot run here
says why on the line before it, as ``<!-- example: not run: REASON -->`` (a
server that runs until Ctrl-C, a cluster at another address, the commands CI
itself runs); the test lists those reasons and fails on a block without one
that exits non-zero. The ```python blocks run afterwards, in the same folder
(they read the files the shell examples wrote: ``plot.yaml``, ``campaign.yaml``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from forestnav.fileio import data_dir

README = Path(__file__).resolve().parents[1] / "README.md"
SKIP = re.compile(r"<!--\s*example:\s*not run:\s*(.+?)\s*-->")
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```$", re.S | re.M)


def blocks() -> list[tuple[int, str, str, str | None]]:
    """``(line, language, text, reason not run)`` of every fenced block of the README."""
    text = README.read_text()
    out = []
    for m in BLOCK.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SKIP.search(before)
        out.append((line, m.group(1), m.group(2), skip.group(1) if skip else None))
    return out


def test_every_block_that_is_not_run_says_why():
    shell = [b for b in blocks() if b[1] == "sh"]
    assert len(shell) >= 10
    skipped = [(line, why) for line, _, _, why in shell if why is not None]
    assert all(len(why) > 15 for _, why in skipped), skipped
    assert len(skipped) <= 4, skipped  # the rest run


@pytest.mark.slow
def test_readme_shell_examples_run_as_written(tmp_path):
    data = data_dir()
    if not (data / "forest").is_dir() or not (data / "movingai").is_dir():
        pytest.skip(f"the shared data is not at {data} (set FORESTNAV_DATA)")
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(data.resolve())
    work = tmp_path / "checkout"
    work.mkdir()
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("FORESTNAV_DATA", None)  # as a new user has it: the default ../shared/data
    ran = 0
    for line, lang, text, why in blocks():
        if lang == "yaml":
            first = text.split("\n", 1)[0]
            name = re.match(r"#\s*(\S+\.ya?ml)\b", first)
            if name:
                (work / name.group(1)).write_text(text)
            continue
        if lang != "sh" or why is not None:
            continue
        proc = subprocess.run(
            ["bash", "-e", "-c", text],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert proc.returncode == 0, (
            f"README line {line}: exit {proc.returncode}\n{text}\n--- stderr ---\n"
            f"{proc.stderr[-3000:]}"
        )
        ran += 1
    assert ran >= 8
    for line, lang, text, why in blocks():
        if lang != "python" or why is not None:
            continue
        proc = subprocess.run(
            [sys.executable, "-c", text], cwd=work, env=env, capture_output=True, text=True,
            timeout=900,
        )  # fmt: skip
        assert proc.returncode == 0, (
            f"README line {line}: exit {proc.returncode}\n--- stderr ---\n{proc.stderr[-3000:]}"
        )
        ran += 1
    assert ran >= 10
