"""Planner configuration helpers: validation and parsing of ``KEY=VALUE`` strings."""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from typing import Any, Literal, TypeVar, get_args, get_origin

from forestnav.errors import InvalidParameterError

__all__ = ["BaseConfig", "make_config"]

C = TypeVar("C", bound="BaseConfig")


@dataclasses.dataclass(frozen=True)
class BaseConfig:
    """Fields every planner accepts.

    Attributes
    ----------
    clearance_m
        Safety margin in metres: the planner runs on the map inflated by this
        radius (:meth:`GridMap.inflate`), so its path keeps at least this distance
        from every obstacle cell centre. 0 plans on the map as given.
    """

    clearance_m: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise InvalidParameterError(f"parameter {f.name} must be finite, got {v}")
        if self.clearance_m < 0:
            raise InvalidParameterError(f"clearance_m must be >= 0, got {self.clearance_m}")

    def as_dict(self) -> dict[str, Any]:
        """The fields as a new dict (cached per configuration: configs are frozen)."""
        return dict(_as_dict(self))


@functools.lru_cache(maxsize=512)
def _as_dict(cfg: BaseConfig) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def _convert(name: str, typ: Any, value: Any) -> Any:
    origin = get_origin(typ)
    if origin is Literal:
        choices = get_args(typ)
        if value not in choices:
            raise InvalidParameterError(
                f"parameter {name} must be one of {', '.join(map(str, choices))}, got {value!r}"
            )
        return value
    if origin is typing.Union or (
        origin is not None and str(origin) == "<class 'types.UnionType'>"
    ):
        args = [a for a in get_args(typ) if a is not type(None)]
        if value is None or (isinstance(value, str) and value.lower() in {"none", "null"}):
            return None
        return _convert(name, args[0], value)
    if typ is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in {"1", "true", "yes", "on"}:
            return True
        if isinstance(value, str) and value.lower() in {"0", "false", "no", "off"}:
            return False
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise InvalidParameterError(f"parameter {name} must be true or false, got {value!r}")
    if typ is int:
        try:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(value)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"parameter {name} must be an integer, got {value!r}"
            ) from None
    if typ is float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"parameter {name} must be a number, got {value!r}"
            ) from None
        if not math.isfinite(v):
            raise InvalidParameterError(f"parameter {name} must be finite, got {value!r}")
        return v
    if typ is str:
        return str(value)
    return value


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def make_config(cls: type[C], params: dict[str, Any] | None = None, *, planner: str = "") -> C:
    """Build a config from keyword values or strings, with one-line errors."""
    params = dict(params or {})
    hints = _hints(typing.cast(type, cls))
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        who = f" for planner {planner}" if planner else ""
        raise InvalidParameterError(
            f"unknown parameter {unknown[0]}{who}; known: {', '.join(sorted(names))}"
        )
    kwargs = {k: _convert(k, hints[k], v) for k, v in params.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise InvalidParameterError(str(exc)) from None
