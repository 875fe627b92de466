"""Flags from a config record's fields: every field of the record has one, by construction.

A field declares its flag in its metadata (:func:`option`): the help line (a string, or a
function giving one, for choices read from a registry), and where the flag differs from the
field, its name, a parser, a metavar, or a negated switch (``--no-video`` for ``video``).
:func:`add_options` adds one flag per field and refuses a record with a field that has none;
:func:`options_of` reads the parsed values back into the record's keyword arguments.
"""

from __future__ import annotations

import argparse
from dataclasses import MISSING, fields
from typing import Any, Callable


def option(help: str | Callable[[], str], *, flag: str | None = None, parse: Callable[[str], Any] | None = None,
           metavar: str | None = None, negate: str | None = None, required: bool = False,
           choices: tuple | None = None) -> dict:
    """A field's flag, as dataclass metadata: ``field(default=..., metadata=option("..."))``."""
    return {"cli": {"help": help, "flag": flag, "parse": parse, "metavar": metavar, "negate": negate,
                    "required": required, "choices": choices}}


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
    text = str(f.type)
    if text.startswith("bool"):
        return bool
    for name, kind in (("int", int), ("float", float), ("str", str)):
        if text.split(" | ")[0] == name:
            return kind
    return None


def add_options(parser: argparse.ArgumentParser, cls, skip: tuple[str, ...] = (), defaults: dict | None = None) -> None:
    """One flag per field of dataclass ``cls`` (except ``skip``); ``defaults`` replace the record's own."""
    for f in fields(cls):
        if f.name in skip:
            continue
        if "cli" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no flag (metadata=option(...))")
        spec = f.metadata["cli"]
        default = (defaults or {}).get(f.name, f.default if f.default is not MISSING else None)
        if spec["negate"] or _kind(f) is bool:
            text = LazyHelp(spec["help"]) if callable(spec["help"]) else spec["help"]
            parser.add_argument(spec["negate"] or flag_name(f), dest=f.name,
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
        parser.add_argument(flag_name(f), type=spec["parse"] or _kind(f) or str, **kwargs)


def options_of(args: argparse.Namespace, cls, skip: tuple[str, ...] = ()) -> dict:
    """The keyword arguments of ``cls`` that the parsed ``args`` hold (one per field, except ``skip``)."""
    return {f.name: getattr(args, f.name) for f in fields(cls) if f.name not in skip}
