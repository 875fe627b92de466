"""Flags from records: one flag per leaf, nested records put back together, exclusive groups, no field left out.

The records here are declared without ``from __future__ import annotations`` (as a plug-in's may be): the
flags still parse their fields' types."""

import argparse
from dataclasses import dataclass, field

import pytest

from scpg.flags import add_options, nested, option, options_of


@dataclass(frozen=True)
class Inner:
    rate_hz: float = field(default=2.0, metadata=option("a rate in Hz"))
    kind: str = field(default="a", metadata=option("the kind", flag="--inner-kind"))


@dataclass(frozen=True)
class Outer:
    name: str = field(default="x", metadata=option("a name"))
    inner: Inner = field(default=Inner(), metadata=nested(Inner))
    left: float | None = field(default=None, metadata=option("one side", exclusive="side"))
    right: float | None = field(default=None, metadata=option("the other", exclusive="side"))


def parse(argv):
    p = argparse.ArgumentParser(exit_on_error=False)
    add_options(p, Outer)
    return Outer(**options_of(p.parse_args(argv), Outer))


def test_a_nested_record_is_flags_and_comes_back_whole():
    assert parse([]) == Outer()
    got = parse(["--name", "y", "--rate-hz", "5", "--inner-kind", "b", "--left", "1"])
    assert got == Outer(name="y", inner=Inner(rate_hz=5.0, kind="b"), left=1.0)


def test_exclusive_flags_refuse_each_other():
    with pytest.raises(argparse.ArgumentError, match="not allowed with argument --left"):
        parse(["--left", "1", "--right", "2"])


def test_a_field_without_a_flag_is_refused():
    @dataclass(frozen=True)
    class Bare:
        x: int = 1

    with pytest.raises(TypeError, match="Bare.x has no flag"):
        add_options(argparse.ArgumentParser(), Bare)


def test_a_positional_field_is_an_argument():
    @dataclass(frozen=True)
    class Job:
        name: str = field(default="", metadata=option("the job", positional=True))
        quick: bool = field(default=False, metadata=option("small"))

    p = argparse.ArgumentParser(exit_on_error=False)
    add_options(p, Job)
    assert Job(**options_of(p.parse_args(["sweep", "--quick"]), Job)) == Job(name="sweep", quick=True)
