"""One way between records and JSON: :func:`to_json` and :func:`from_json`, over ``dataclasses.fields`` and type hints.

A record (a dataclass) becomes a JSON-ready dict of its fields in their order: nested records become
dicts, tuples and lists lists, enums their values, paths strings, numpy scalars and arrays Python
numbers and lists. :func:`from_json` reads such a dict back into the record, by the field types: a
nested record from its dict, a tuple from a list, an enum from its value, ``X | None`` as either. An
unknown key or a wrong shape is one line that names it (``where.key``) and what is allowed; what the
record's own checks refuse is prefixed the same way.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from scpg.errors import ConfigError

R = TypeVar("R")

#: Nesting a record may have (a JSON document nested deeper is refused, not recursed into).
MAX_DEPTH = 32


#: Types that JSON takes as they are (checked by exact type first: a control loop converts a record a step).
_AS_IS = frozenset({float, int, str, bool, type(None)})


@functools.lru_cache(maxsize=None)
def _names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def to_json(record, *, omit_none: bool = False, shallow: bool = False) -> dict:
    """The JSON-ready dict of a record's fields (``omit_none``: the fields that are None left out; ``shallow``:
    the values as they are, for a record whose fields are JSON already, converted every control step)."""
    names = _names(type(record))
    if shallow and not omit_none:
        return {name: getattr(record, name) for name in names}
    out = {}
    for name in names:
        value = getattr(record, name)
        if value is None and omit_none:
            continue
        out[name] = value if shallow or type(value) in _AS_IS else _plain(value)
    return out


def _plain(x):
    kind = type(x)
    if kind in _AS_IS:
        return x
    if kind is dict:
        return {k: v if type(v) in _AS_IS else _plain(v) for k, v in x.items()}
    if kind is list or kind is tuple:
        return [v if type(v) in _AS_IS else _plain(v) for v in x]
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return to_json(x)
    if isinstance(x, enum.Enum):
        return x.value
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, Path):
        return str(x)
    if hasattr(x, "tolist") and hasattr(x, "dtype"):       # numpy scalars and arrays, without importing numpy
        return x.tolist()
    return x


def from_json(cls: type[R], data, where: str | None = None, what: str = "a field") -> R:
    """The record ``cls`` of a dict written by :func:`to_json` (or by hand); errors name ``where.key``."""
    return _record(cls, data, where or cls.__name__, what, 0)


def _record(cls, data, where: str, what: str, depth: int):
    if depth > MAX_DEPTH:
        raise ConfigError(f"{where} is nested deeper than {MAX_DEPTH}; allowed: at most {MAX_DEPTH} levels")
    if not isinstance(data, dict):
        raise ConfigError(f"{where} = {_short(data)} is not a table; allowed: a table of {cls.__name__}'s fields")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(known), key=str)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]} is not {what}; allowed: {', '.join(sorted(known))}")
    kwargs = {k: _value(hints[k], v, f"{where}.{k}", depth + 1) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise ConfigError(f"{where}.{err}") from None
    except TypeError as err:                    # a required field missing
        raise ConfigError(f"{where}: {err}") from None


def _value(kind, x, where: str, depth: int) -> Any:
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if x is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        return _value(options[0], x, where, depth) if len(options) == 1 else x
    if dataclasses.is_dataclass(kind):
        return _record(kind, x, where, "a field", depth)
    if isinstance(kind, type) and issubclass(kind, enum.Enum):
        try:
            return kind(x)
        except ValueError:
            raise ConfigError(f"{where} = {_short(x)} is not allowed; allowed: "
                              f"{', '.join(repr(k.value) for k in kind)}") from None
    if origin is tuple:
        if not isinstance(x, (list, tuple)):
            raise ConfigError(f"{where} = {_short(x)} is not a list; allowed: a list")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], v, f"{where}[{i}]", depth + 1) for i, v in enumerate(x))
        if args and len(args) != len(x):
            raise ConfigError(f"{where} has {len(x)} entries; allowed: {len(args)}")
        return tuple(_value(a, v, f"{where}[{i}]", depth + 1) for i, (a, v) in enumerate(zip(args, x))) if args \
            else tuple(x)
    if kind is Path and isinstance(x, str):
        return Path(x)
    return x


def _short(x) -> str:
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def finite(x):
    """A JSON-ready copy of ``x`` (dicts, lists and tuples walked; numpy scalars and arrays as Python numbers and
    lists) in which NaN and ±inf are None: JSON has no NaN, and a strict reader refuses the ``NaN`` token."""
    kind = type(x)
    if kind is float:
        return x if x - x == 0.0 else None                 # NaN and ±inf: x - x is NaN
    if kind is dict or isinstance(x, Mapping):
        return {k: finite(v) for k, v in x.items()}
    if kind is list or kind is tuple:
        return [finite(v) for v in x]
    if hasattr(x, "tolist") and hasattr(x, "dtype"):       # numpy, without importing numpy
        return finite(x.tolist())
    return x


def dumps(x, **kwargs) -> str:
    """``json.dumps`` of :func:`finite` ``(x)``, refusing NaN (``allow_nan=False``): the text every strict JSON reader
    takes. ``kwargs`` go to ``json.dumps`` (``indent``, ``default`` for other objects)."""
    import json

    return json.dumps(finite(x), allow_nan=False, **kwargs)
