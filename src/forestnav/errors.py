"""Typed errors of forestnav.

Every error raised for bad input derives from :class:`ForestnavError` and carries a
one-line message that says what is wrong and what to do; the CLI prints that line
and exits with code 2.
"""

from __future__ import annotations

__all__ = [
    "CampaignError",
    "ForestnavError",
    "InvalidParameterError",
    "MapFormatError",
    "OutputError",
    "PointCloudError",
    "ProblemError",
    "ResourceLimitError",
    "StoreError",
    "is_interrupt",
]


class ForestnavError(ValueError):
    """Base class: bad input that the user can fix.

    ``field`` names the parameter or option field the message is about, when
    there is one (``"altitude_m"``, ``"clearance_m"``); front ends use it to
    speak of their own spelling (the CLI's ``--altitude``). ``also`` names the
    other fields the message mentions (told in the front end's spelling too).
    """

    def __init__(
        self, message: str = "", *, field: str | None = None, also: tuple[str, ...] = ()
    ) -> None:
        super().__init__(message)
        self.field = field
        self.also = tuple(also)


class MapFormatError(ForestnavError):
    """A map file is missing, unreadable or malformed."""


class ProblemError(ForestnavError):
    """A planning problem is malformed (non-finite or non-numeric coordinates)."""


class InvalidParameterError(ForestnavError):
    """A planner, parameter or option value is unknown or out of range."""


class OutputError(ForestnavError):
    """An output file cannot be written (missing or read-only folder, a folder in its place)."""


class PointCloudError(ForestnavError):
    """A point cloud is empty, unreadable, malformed or filters to nothing."""


class ResourceLimitError(ForestnavError):
    """A request would exceed a hard limit (memory, item count, time); nothing was allocated."""


class CampaignError(ForestnavError):
    """A campaign spec (``forestnav batch SPEC.yaml``) is malformed or names missing files."""


class StoreError(ForestnavError):
    """A results store is not a forestnav store, is of another schema, or cannot be opened."""


def is_interrupt(exc: BaseException) -> bool:
    """True for a Ctrl-C, and for an error made of one: compiled (numba) code hands a
    ``KeyboardInterrupt`` on as a ``SystemError`` ("returned a result with an exception
    set") caused by it, and Python before 3.12 one raised while a class is created as a
    ``RuntimeError``. Follows the chain of causes and contexts, a few links deep."""
    seen: BaseException | None = exc
    for _ in range(8):
        if seen is None:
            return False
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False
