"""Parameters with units, ranges and docs, declared once and validated in one place.

Every planner, post-processing stage, validity setting and export option is a
frozen dataclass whose fields are declared with :func:`param`: the default, the
unit, the allowed range and a one-line doc live beside the field, once. The
CLI's ``forestnav planners``, the registry's JSON, the page's forms and any
other front end read them through :func:`parameters`; :class:`BaseConfig`
checks types, choices and ranges on construction, and :func:`make_config` builds
a config from keyword values or ``KEY=VALUE`` strings with one-line errors that
name the parameter.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass
from typing import Any, Literal, TypeVar, get_args, get_origin

from forestnav.errors import InvalidParameterError

__all__ = ["INT_MAX", "BaseConfig", "ParamInfo", "make_config", "param", "parameters"]


C = TypeVar("C", bound="BaseConfig")


#: largest integer parameter (the compiled kernels use signed 64-bit counters)
INT_MAX = 2**62


def param(
    default: Any,
    doc: str,
    *,
    unit: str = "",
    min: float | None = None,
    max: float | None = None,
    min_open: bool = False,
    max_open: bool = False,
    factory: Any = None,
) -> Any:
    """A config field with its doc, unit and range (``min``/``max`` inclusive unless ``*_open``).

    ``factory`` makes a fresh default per instance (a mutable or object default;
    ``default`` is then ignored).
    """
    meta = {
        "doc": doc,
        "unit": unit,
        "min": min,
        "max": max,
        "min_open": min_open,
        "max_open": max_open,
    }
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@dataclass(frozen=True)
class ParamInfo:
    """What a front end needs to show and check one parameter."""

    name: str
    type: str
    default: Any
    doc: str
    unit: str = ""
    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False
    choices: tuple[Any, ...] | None = None

    def range_text(self) -> str:
        """The range as text, e.g. ``(0, inf)`` or ``[1, 8]`` (empty when unbounded)."""
        if self.min is None and self.max is None:
            return ""
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        left = "(" if self.min_open or self.min is None else "["
        right = ")" if self.max_open or self.max is None else "]"
        return f"{left}{lo}, {hi}{right}"


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _type_name(t: Any) -> tuple[str, tuple[Any, ...] | None]:
    if get_origin(t) is Literal:
        choices = get_args(t)
        return "|".join(str(a) for a in choices), choices
    return getattr(t, "__name__", None) or str(t).replace("typing.", ""), None


_PARAMS: dict[type, tuple[ParamInfo, ...]] = {}


def parameters(cls: type) -> tuple[ParamInfo, ...]:
    """The :class:`ParamInfo` of every field of a config class, in field order (cached)."""
    if cls not in _PARAMS:
        _PARAMS[cls] = _describe(cls)
    return _PARAMS[cls]


def _describe(cls: type) -> tuple[ParamInfo, ...]:
    hints = _hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        tname, choices = _type_name(hints[f.name])
        m = f.metadata
        out.append(
            ParamInfo(
                f.name,
                tname,
                None if f.default is dataclasses.MISSING else f.default,
                m.get("doc", ""),
                m.get("unit", ""),
                m.get("min"),
                m.get("max"),
                bool(m.get("min_open", False)),
                bool(m.get("max_open", False)),
                choices,
            )
        )
    return tuple(out)


def _check_range(info: ParamInfo, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return
    if isinstance(v, float) and not math.isfinite(v):
        raise InvalidParameterError(
            f"parameter {info.name} must be finite, got {v}", field=info.name
        )
    lo, hi = info.min, info.max
    if isinstance(v, int) and hi is None:
        hi = INT_MAX
    bad_lo = lo is not None and (v < lo or (info.min_open and v == lo))
    bad_hi = hi is not None and (v > hi or (info.max_open and v == hi))
    if bad_lo or bad_hi:
        rng = info.range_text() or f"[{lo if lo is not None else '-inf'}, {hi}]"
        if isinstance(v, int) and info.max is None:
            # the integer cap of the compiled counters, not the documented open range
            rng = f"[{lo if lo is not None else '-inf'}, {INT_MAX}] (2^62)"
        unit = f" {info.unit}" if info.unit else ""
        raise InvalidParameterError(
            f"parameter {info.name} must be in {rng}{unit}, got {v!r}", field=info.name
        )


@dataclass(frozen=True)
class BaseConfig:
    """Base of every config: checks each field's type, choices and range on construction."""

    def __post_init__(self) -> None:
        for info in parameters(type(self)):
            v = getattr(self, info.name)
            if info.choices is not None and v not in info.choices:
                raise InvalidParameterError(
                    f"parameter {info.name} must be one of "
                    f"{', '.join(map(str, info.choices))}, got {v!r}",
                    field=info.name,
                )
            _check_range(info, v)

    def as_dict(self) -> dict[str, Any]:
        """The fields as a new dict (computed once per configuration: configs are frozen).

        Kept in the instance's own ``__dict__`` (not a field: equality, hashing
        and ``dataclasses.replace`` ignore it), so that a plan's call costs no
        hash of the configuration.
        """
        memo = self.__dict__.get("_fields")
        if memo is None:
            memo = self.__dict__["_fields"] = dataclasses.asdict(self)
        return dict(memo)


def _convert(name: str, typ: Any, value: Any) -> Any:
    origin = get_origin(typ)
    if origin is Literal:
        choices = get_args(typ)
        for c in choices:  # exact match, or the text of a choice (CLI strings: "8")
            if (value == c and type(value) is type(c)) or (
                isinstance(value, str) and not isinstance(c, str) and value.strip() == str(c)
            ):
                return c
        raise InvalidParameterError(
            f"parameter {name} must be one of {', '.join(map(str, choices))}, got {value!r}",
            field=name,
        )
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
        raise InvalidParameterError(
            f"parameter {name} must be true or false, got {value!r}", field=name
        )
    if typ is int:
        try:
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            if isinstance(value, str):
                text = value.strip()
                v = int(text) if text.lstrip("+-").isdigit() else float(text)
                if isinstance(v, float) and not v.is_integer():
                    raise ValueError
                return int(v)
            return int(value)
        except (TypeError, ValueError, OverflowError):
            raise InvalidParameterError(
                f"parameter {name} must be an integer, got {value!r}", field=name
            ) from None
    if typ is float:
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            raise InvalidParameterError(
                f"parameter {name} must be a number, got {value!r}", field=name
            ) from None
        if not math.isfinite(v):
            raise InvalidParameterError(
                f"parameter {name} must be finite, got {value!r}", field=name
            )
        return v
    if typ is str:
        return str(value)
    return value


def make_config(cls: type[C], params: dict[str, Any] | None = None, *, planner: str = "") -> C:
    """Build a config from keyword values or strings, with one-line errors.

    Examples
    --------
    >>> from forestnav.planning.config import PostConfig
    >>> make_config(PostConfig, {"prune": "paper", "smooth": "true"}).smooth
    True
    >>> make_config(PostConfig, {"radius": "-1"})
    Traceback (most recent call last):
    ...
    forestnav.errors.InvalidParameterError: parameter radius must be in [0, inf) cells, got -1.0
    """
    params = dict(params or {})
    hints = _hints(typing.cast(type, cls))
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        who = f" for planner {planner}" if planner else ""
        raise InvalidParameterError(
            f"unknown parameter {unknown[0]}{who}; known: {', '.join(sorted(names))}",
            field=unknown[0],
        )
    kwargs = {k: _convert(k, hints[k], v) for k, v in params.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise InvalidParameterError(str(exc)) from None
