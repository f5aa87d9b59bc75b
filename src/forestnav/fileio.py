"""Files in and out: where the shared data lives, atomic writes, and writing several files as one.

Every file forestnav writes goes through :func:`atomic_write` (one file) or
:class:`OutputSet` (several files that succeed or fail together), so a failed
run never leaves a half-written file and never removes a file that existed
before it: new contents go to temporary files beside their targets, which are
renamed into place only when all of them are complete. A run killed before it
could remove its temporaries (SIGKILL) leaves them beside the targets; the next
write of the same target removes them (:func:`clean_stale_temporaries`).

JSON values (:func:`jsonable`: numpy, enums, paths and non-finite floats made
plain) are written with :func:`write_json`.

Data
----
Tests, benchmarks and experiments reach the Moving AI maps and forest clouds
through :func:`data_dir`: the environment variable ``FORESTNAV_DATA`` when set,
otherwise ``../shared/data`` relative to the project root (the folder that holds
``pyproject.toml``), falling back to ``../shared/data`` relative to the current
directory.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from forestnav.errors import OutputError

__all__ = [
    "OutputSet",
    "atomic_write",
    "clean_stale_temporaries",
    "data_dir",
    "data_path",
    "jsonable",
    "read_yaml_text",
    "write_json",
    "yaml_problem",
]


# ------------------------------------------------------------------------ data
def data_dir() -> Path:
    """The shared data folder (it may not exist; callers check)."""
    env = os.environ.get("FORESTNAV_DATA")
    if env:
        return Path(env).expanduser()
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file():
            return (parent / ".." / "shared" / "data").resolve()
    return (Path.cwd() / ".." / "shared" / "data").resolve()


def data_path(*parts: str) -> Path:
    """``data_dir() / parts``."""
    return data_dir().joinpath(*parts)


# ------------------------------------------------------------------------ YAML
#: libyaml's scanner when PyYAML was built with it: 400x faster on hostile nesting
#: (3,000 open brackets: 4 ms to refuse, where the Python scanner recurses for 1.9 s
#: to a RecursionError), the same documents otherwise (the constructor is the same)
_SAFE_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _UniqueKeyLoader(_SAFE_LOADER):
    """The safe loader, refusing a key given twice in one mapping: YAML's own rule,
    where PyYAML keeps the last silently (a map YAML with two ``image`` keys)."""

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                twice = key in seen
            except TypeError:  # an unhashable key: the base refuses it
                break
            if twice:
                raise yaml.constructor.ConstructorError(
                    None, None, f"the key {key!r} is given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_YAML_LOADER = _UniqueKeyLoader


def read_yaml_text(text: str) -> Any:
    """The document of ``text`` as ``yaml.safe_load`` reads it.

    Raises what PyYAML raises: ``yaml.YAMLError`` (libyaml's scanner refuses
    nesting deeper than 1,000 levels with one), ``ValueError`` for an escape
    beyond Unicode (``"\\U10010000"``), ``RecursionError`` from the Python
    scanner without libyaml.
    """
    return yaml.load(text, Loader=_YAML_LOADER)  # a safe loader (SafeLoader or its C twin)


def yaml_problem(exc: BaseException) -> str:
    """What :func:`read_yaml_text` refused, in one line: the parser's problem and where.

    >>> try:
    ...     read_yaml_text("a: [1, 2\\nb: 3")
    ... except yaml.YAMLError as exc:
    ...     print(yaml_problem(exc))
    did not find expected ',' or ']' at line 2, column 2
    """
    problem = getattr(exc, "problem", None)
    mark = getattr(exc, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


# ---------------------------------------------------------------------- output
def _read_umask() -> int:
    """The process umask (set and restored at once; read once, at import)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _check_folder(target: Path) -> None:
    folder = target.parent
    if not folder.exists():
        raise OutputError(f"cannot write {target}: folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputError(f"cannot write {target}: {folder} is not a folder")
    if target.is_dir():
        raise OutputError(f"cannot write {target}: it is a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(
            f"cannot write {target}: folder {folder} is not writable; write it to a folder "
            "you can write to"
        )


#: When this process started (the fileio import, before it wrote anything): temporaries of
#: a target older than this are left by an earlier run that died (a SIGKILL, a power loss)
_STARTED = time.time()


def _temporary_name(target: Path) -> re.Pattern[str]:
    """The names :func:`_temporary` gives the temporaries of ``target`` (mkstemp's 8 letters)."""
    return re.compile(rf"\.{re.escape(target.name)}\.[a-z0-9_]{{8}}\.tmp")


def clean_stale_temporaries(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries an earlier, killed run left beside ``target``; returns them.

    Only regular files named as this module names the temporaries of that very
    target (``.<name>.XXXXXXXX.tmp``) and last modified before this process
    started: another run's temporaries of other files, and this process's own,
    are never touched. Called before every write of a target.
    """
    t = Path(target)
    pattern = _temporary_name(t)
    removed: list[Path] = []
    try:
        entries = os.scandir(t.parent if str(t.parent) else ".")
    except OSError:
        return removed
    with entries:
        for entry in entries:
            if not pattern.fullmatch(entry.name):
                continue
            try:
                st = entry.stat(follow_symlinks=False)
                if stat.S_ISREG(st.st_mode) and st.st_mtime < _STARTED:
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
            except OSError:  # gone already, or not ours to remove: leave it
                continue
    return removed


def _temporary(target: Path) -> tuple[int, Path]:
    _check_folder(target)
    clean_stale_temporaries(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:  # a folder access() calls writable that is not (/sys, /proc, root)
        raise OutputError(
            f"cannot write {target}: {exc.strerror or exc} in folder {target.parent}; write it "
            "to a folder you can write to"
        ) from None
    os.chmod(tmp, 0o666 & ~_UMASK)  # the mode of a plain open, not mkstemp's 0600
    return fd, Path(tmp)


@contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched. The
    file gets the permissions a plain ``open`` would give it (``0o666`` less the
    umask), not the owner-only mode of a temporary file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "a.txt", "w") as fh:
    ...     _ = fh.write("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    target = Path(path)
    fd, tmp = _temporary(target)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class OutputSet:
    """Several output files written as one: all of them, or none.

    :meth:`check` validates every target before any work (folder exists and is
    writable, the target is not a folder, no target named twice); :meth:`open`
    gives a temporary file beside a target; :meth:`commit` renames all
    temporaries into place once every one is complete. Leaving the ``with``
    block by an exception (or calling :meth:`abort`) removes the temporaries,
    and no target, new or existing, is touched.

    A rename can still fail half-way through :meth:`commit` (a full disk between
    two renames cannot, as renames need no space, but a target folder removed
    by another process can); then the targets already renamed keep their new
    contents and the error names the first target that was not written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputSet([d / "a.txt", d / "b.txt"]) as out:
    ...     with out.open(d / "a.txt", "w") as fh:
    ...         _ = fh.write("a")
    ...     with out.open(d / "b.txt", "w") as fh:
    ...         _ = fh.write("b")
    ...     written = out.commit()
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']
    """

    def __init__(self, targets: Sequence[str | os.PathLike[str]] = ()) -> None:
        self._pending: dict[Path, Path] = {}
        self._planned: list[Path] = []
        self.committed: list[Path] = []
        for t in targets:
            self.add(t)

    def add(self, target: str | os.PathLike[str]) -> Path:
        """Declare (and check) one more target; returns it as a :class:`Path`."""
        p = Path(target)
        if any(os.path.abspath(p) == os.path.abspath(q) for q in self._planned):
            raise OutputError(f"{p} is named twice as an output; give each output its own file")
        _check_folder(p)
        self._planned.append(p)
        return p

    def check(self) -> None:
        """Re-check every declared target (for a long run between declaring and writing)."""
        for p in self._planned:
            _check_folder(p)

    @contextmanager
    def open(self, target: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
        """A temporary file for ``target`` (declared or not), kept until :meth:`commit`."""
        p = Path(target)
        if p not in self._planned:
            self.add(p)
        if p in self._pending:
            raise OutputError(f"{p} is written twice in one run")
        fd, tmp = _temporary(p)
        self._pending[p] = tmp
        with os.fdopen(fd, mode) as fh:
            yield fh

    def write_bytes(self, target: str | os.PathLike[str], data: bytes) -> None:
        """Stage ``data`` for ``target``."""
        with self.open(target, "wb") as fh:
            fh.write(data)

    def commit(self) -> list[Path]:
        """Rename every staged file into place; returns the targets in the order written."""
        for target, tmp in list(self._pending.items()):
            try:
                os.replace(tmp, target)
            except OSError as exc:
                self.abort()
                raise OutputError(
                    f"cannot write {target}: {exc.strerror or exc}; "
                    f"{len(self.committed)} other file(s) were already written"
                ) from None
            del self._pending[target]
            self.committed.append(target)
        return list(self.committed)

    def abort(self) -> None:
        """Remove every staged temporary file; no target is touched."""
        for tmp in self._pending.values():
            tmp.unlink(missing_ok=True)
        self._pending.clear()

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()


def write_json(path: str | os.PathLike[str], doc: Any) -> None:
    """Write ``doc`` as indented JSON, atomically (numpy values converted, NaN/inf as null)."""
    with atomic_write(path, "w") as fh:
        json.dump(jsonable(doc), fh, indent=1)
        fh.write("\n")


# ------------------------------------------------------------------------ JSON
def jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types; non-finite floats become ``None``.

    NumPy scalars and arrays, tuples, sets, paths and enums are converted;
    anything else unknown becomes its ``str``.

    Examples
    --------
    >>> jsonable({"a": np.float64(1.5), "b": (1, float("inf")), "c": np.arange(2)})
    {'a': 1.5, 'b': [1, None], 'c': [0, 1]}
    """
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, Enum):
        return jsonable(obj.value if isinstance(obj.value, int | float | str) else obj.name)
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        # whole numeric arrays in one C pass (paths have 10^5 points); the slow
        # element walk only where a NaN or an infinity must become None
        if obj.dtype.kind in "biu" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()
        return jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(v) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)
