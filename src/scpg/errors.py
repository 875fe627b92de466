"""Errors raised for invalid input, and the small validators that raise them.

Every message names the field, the offending value and the allowed range, so a
user can fix a config file or a command line without reading a traceback.
"""

from __future__ import annotations

import math
from typing import Any, Iterable


class ConfigError(ValueError):
    """An invalid model description, stimulus, sensor value or option."""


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
    """Return ``value`` as a finite number, or raise :class:`ConfigError`.

    ``low``/``high`` bound the allowed interval; ``*_open`` excludes the bound.
    """
    interval = _interval(low, high, low_open, high_open) + (f" {unit}" if unit else "")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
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


def check_choice(field: str, value: Any, choices: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise :class:`ConfigError`."""
    choices = list(choices)
    if value not in choices:
        raise ConfigError(f"{field} = {value!r} is not allowed; allowed: {', '.join(map(repr, choices))}")
    return value


def _interval(low, high, low_open, high_open) -> str:
    left = "(" if (low_open or low is None) else "["
    right = ")" if (high_open or high is None) else "]"
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{left}{lo}, {hi}{right}"
