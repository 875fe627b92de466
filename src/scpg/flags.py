"""Flags from a config record's fields: every field of the record has one, by construction.

A field declares its flag in its metadata (:func:`option`): the help line (a string, or a
function giving one, for choices read from a registry), and where the flag differs from the
field, its name, a parser, a metavar, a negated switch (``--no-video`` for ``video``), or the
mutually exclusive group it belongs to (``exclusive``). A field that holds a record of its own
declares it with :func:`nested`: its leaves are flags too, each keeping its own, and the parsed
values are put back together into that record. :func:`add_options` adds one flag per leaf and
refuses a record with a field that has none; :func:`options_of` reads the parsed values back into
the record's keyword arguments.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any, Callable

from scpg.errors import ConfigError


def option(help: str | Callable[[], str], *, flag: str | None = None, parse: Callable[[str], Any] | None = None,
           metavar: str | None = None, negate: str | None = None, required: bool = False,
           choices: tuple | None = None, exclusive: str | None = None, positional: bool = False) -> dict:
    """A field's flag, as dataclass metadata: ``field(default=..., metadata=option("..."))``. The flags of
    fields with the same ``exclusive`` name are mutually exclusive; a ``positional`` field is an argument, not
    a flag."""
    return {"cli": {"help": help, "flag": flag, "parse": parse, "metavar": metavar, "negate": negate,
                    "required": required, "choices": choices, "exclusive": exclusive, "positional": positional}}


def nested(record: type) -> dict:
    """A field that holds a ``record`` of its own, as dataclass metadata: each of its fields is a flag."""
    return {"cli_nested": record}


class LazyHelp(str):
    """A help line made only when argparse prints it (its choices may come from a registry that imports)."""

    def __new__(cls, make: Callable[[], str]):
        text = super().__new__(cls, "...")
        text.make = make
        return text

    def __mod__(self, params):
        return self.make() % params


def flag_name(f) -> str:
    spec = f.metadata["cli"]
    return spec["negate"] or spec["flag"] or "--" + f.name.replace("_", "-")


def _kind(f) -> Callable | None:
    """The parser of a field's type: bool, int, float or str (the annotation a string, or the type itself)."""
    text = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", None) or str(f.type)
    if text.startswith("bool"):
        return bool
    for name, kind in (("int", int), ("float", float), ("str", str)):
        if text.split(" | ")[0] == name:
            return kind
    return None


def add_options(parser: argparse.ArgumentParser, cls, skip: tuple[str, ...] = (), defaults: dict | None = None,
                only: tuple[str, ...] | None = None, _groups: dict | None = None) -> None:
    """One flag per field of dataclass ``cls`` (except ``skip``; or ``only`` those), the leaves of :func:`nested`
    fields in their place; ``defaults`` replace the record's own."""
    groups = {} if _groups is None else _groups
    for f in fields(cls):
        if f.name in skip or (only is not None and f.name not in only):
            continue
        if "cli_nested" in f.metadata:
            add_options(parser, f.metadata["cli_nested"], skip, defaults, None, groups)
            continue
        if "cli" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no flag (metadata=option(...))")
        spec = f.metadata["cli"]
        target = parser
        if spec.get("exclusive"):
            if spec["exclusive"] not in groups:
                groups[spec["exclusive"]] = parser.add_mutually_exclusive_group()
            target = groups[spec["exclusive"]]
        default = (defaults or {}).get(f.name, f.default if f.default is not MISSING else None)
        if spec.get("positional"):
            text = LazyHelp(spec["help"]) if callable(spec["help"]) else spec["help"]
            target.add_argument(f.name, type=spec["parse"] or _kind(f) or str, help=text, metavar=spec["metavar"])
            continue
        if spec["negate"] or _kind(f) is bool:
            text = LazyHelp(spec["help"]) if callable(spec["help"]) else spec["help"]
            target.add_argument(spec["negate"] or flag_name(f), dest=f.name,
                                action="store_false" if spec["negate"] else "store_true", help=text)
            continue
        shown = "" if default in (None, "") else f" (default {default:g})" if isinstance(default, float) \
            else f" (default {default})"
        if callable(spec["help"]):
            text = LazyHelp(lambda make=spec["help"], shown=shown: make() + ("" if "(default" in make() else shown))
        else:
            text = spec["help"] + ("" if "(default" in spec["help"] else shown)
        kwargs = {"dest": f.name, "help": text, "metavar": spec["metavar"], "choices": spec["choices"]}
        if spec["required"]:
            kwargs["required"] = True
        else:
            kwargs["default"] = default
        target.add_argument(flag_name(f), type=spec["parse"] or _kind(f) or str, **kwargs)


def options_of(args: argparse.Namespace, cls, skip: tuple[str, ...] = ()) -> dict:
    """The keyword arguments of ``cls`` that the parsed ``args`` hold (one per field, except ``skip``); a
    :func:`nested` field is its record, made of its leaves."""
    out = {}
    for f in fields(cls):
        if f.name in skip:
            continue
        record = f.metadata.get("cli_nested")
        out[f.name] = record(**options_of(args, record, skip)) if record is not None else getattr(args, f.name)
    return out


def out_path(text: str) -> Path:
    """An ``--out`` path; an empty one (which ``Path`` reads as the current folder) is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"--out = {text!r} is empty; allowed: a path")
    return Path(text)


def comma_items(field: str, text: str | None, what: str = "names") -> tuple[str, ...] | None:
    """A comma-separated list (``None`` stays ``None``): no empty item, no item twice; else one line naming
    ``field``."""
    if text is None:
        return None
    items = tuple(x.strip() for x in text.split(","))
    if not text.strip() or any(not x for x in items):
        raise ConfigError(f"{field} = {text!r} has an empty item; allowed: comma-separated {what}, e.g. "
                          f"{'1,2' if what != 'names' else 'a,b'}")
    twice = next((x for i, x in enumerate(items) if x in items[:i]), None)
    if twice is not None:
        raise ConfigError(f"{field} = {text!r} names {twice} twice; allowed: each item once")
    return items


def comma_numbers(field: str, text: str | None, integer: bool = False) -> tuple[float, ...] | None:
    """A comma-separated list of numbers (``integer``: whole ones; ``None`` stays ``None``), each once; else a
    one-line error naming ``field``."""
    items = comma_items(field, text, "integers" if integer else "numbers")
    if items is None:
        return None
    try:
        values = tuple(float(x) for x in items)
    except ValueError:
        raise ConfigError(f"{field} = {text!r} is not a comma-separated list of numbers") from None
    bad = next((x for x, v in zip(items, values) if integer and (not math.isfinite(v) or v != int(v))), None)
    if bad is not None:
        raise ConfigError(f"{field} = {text!r}: {bad} is not an integer; allowed: comma-separated integers")
    if len(set(values)) < len(values):
        raise ConfigError(f"{field} = {text!r} has a value twice; allowed: each value once")
    return tuple(int(v) for v in values) if integer else values
