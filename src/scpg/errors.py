"""Errors raised for invalid input, and the small validators that raise them.

Every message names the field, the offending value and the allowed range, so a
user can fix a config file or a command line without reading a traceback.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Literal, overload


class Terminated(BaseException):
    """SIGTERM, raised where the process is (as KeyboardInterrupt is for Ctrl-C); the command line installs it."""


class ConfigError(ValueError):
    """An invalid model description, stimulus, sensor value or option."""


@overload
def check_number(field: str, value: Any, *, low: float | None = ..., high: float | None = ..., low_open: bool = ...,
                 high_open: bool = ..., integer: Literal[True], unit: str = ...) -> int: ...
@overload
def check_number(field: str, value: Any, *, low: float | None = ..., high: float | None = ..., low_open: bool = ...,
                 high_open: bool = ..., integer: Literal[False] = ..., unit: str = ...) -> float: ...
@overload
def check_number(field: str, value: Any, *, low: float | None = ..., high: float | None = ..., low_open: bool = ...,
                 high_open: bool = ..., integer: bool = ..., unit: str = ...) -> float: ...
def check_number(
    field: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
    unit: str = "",
) -> float:
    """Return ``value`` as a finite number (an ``int`` where ``integer``), or raise :class:`ConfigError`.

    ``low``/``high`` bound the allowed interval; ``*_open`` excludes the bound.
    """
    interval = _interval(low, high, low_open, high_open, integer) + (f" {unit}" if unit else "")
    if isinstance(value, bool):             # a TOML or JSON true is not the number 1
        raise ConfigError(f"{field} = {value!r} is not a number; allowed: {interval}")
    if not isinstance(value, (int, float)):
        try:
            value = float(value)  # numpy scalars, numeric strings from TOML/CLI
        except (TypeError, ValueError):
            raise ConfigError(f"{field} = {value!r} is not a number; allowed: {interval}") from None
    if isinstance(value, float) and math.isnan(value):
        raise ConfigError(f"{field} = nan is not a number; allowed: {interval}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{field} = {value!r} is not finite; allowed: {interval}")
    if integer and value != int(value):
        raise ConfigError(f"{field} = {value!r} is not an integer; allowed: integers in {interval}")
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        raise ConfigError(f"{field} = {value!r} is out of range; allowed: {interval}")
    return int(value) if integer else float(value)


def check_bool(field: str, value: Any) -> bool:
    """Return ``value`` if it is a boolean (``true``/``false`` in TOML or JSON), else raise :class:`ConfigError`."""
    if not isinstance(value, bool):
        raise ConfigError(f"{field} = {value!r} is not a boolean; allowed: true, false")
    return value


def check_input_file(field: str, path) -> None:
    """Refuse ``path`` (a ``pathlib.Path``) unless it is a file: a folder is named as one, anything else as missing."""
    if path.is_dir():
        raise ConfigError(f"{field} = {str(path)!r} is a folder; allowed: a file")
    if not path.is_file():
        raise ConfigError(f"{field} = {str(path)!r} does not exist")


def check_table(field: str, value: Any, allowed: str | None = None) -> dict:
    """Return ``value`` if it is a table (a dict), else raise :class:`ConfigError` naming the field and what is allowed
    (default: a ``[field]`` table)."""
    if not isinstance(value, dict):
        raise ConfigError(f"{field} = {value!r} is not a table; allowed: {allowed or f'a [{field}] table'}")
    return value


def check_choice(field: str, value: Any, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise :class:`ConfigError`."""
    choices = list(choices)
    if value not in choices:
        raise ConfigError(f"{field} = {value!r} is not allowed; allowed: {', '.join(map(repr, choices))}")
    return value


def _interval(low, high, low_open, high_open, integer: bool = False) -> str:
    left = "(" if (low_open or low is None) else "["
    right = ")" if (high_open or high is None) else "]"

    def show(x):  # integer bounds in full (a seed limit reads 9223372036854775807, not 9.22337e+18)
        return str(int(x)) if integer and float(x).is_integer() else f"{x:g}"

    lo = "-inf" if low is None else show(low)
    hi = "inf" if high is None else show(high)
    return f"{left}{lo}, {hi}{right}"


def check_output_folder(field: str, path) -> None:
    """Create folder ``path`` (and parents) and check that files can be written there, before any work.

    A path that is a file, lies under a file, or cannot be written raises :class:`ConfigError`.
    """
    import os
    import tempfile
    from pathlib import Path

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{field} = '{path}' is a file; allowed: a folder (new or existing)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".scpg-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ConfigError(f"{field} = '{path}' cannot be written ({err.strerror or err}); "
                          "allowed: a folder this user can create and write") from None


def check_output_file(field: str, path) -> None:
    """Check that file ``path`` can be written (its folder is created), before any work."""
    from pathlib import Path

    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{field} = '{path}' is a folder; allowed: a file path")
    check_output_folder(f"{field} (its folder)", path.parent if str(path.parent) else Path("."))
