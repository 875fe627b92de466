"""Stimulus schedules: the sensor value over time, piecewise constant.

A :class:`Stimulus` holds breakpoints ``times_ms`` and ``values`` (value k holds
from ``times_ms[k]`` until the next breakpoint), in volts (sensor output, mapped
to a rate by a :class:`~scpg.sensors.mapping.SensorMapping`) or directly in Hz.

Spec strings (the CLI's ``--stimulus``)::

    constant:5V | constant:120Hz
    steps:0V@0,5V@1000,0V@2000          value with unit @ start time in ms
    random:n=10,period_ms=500,low=0,high=171,unit=Hz,seed=1
    ramp:start=0,step=20,period_ms=500,n=11,unit=Hz
    paper-steps | paper-random | paper-ramp     the paper's protocols (section 3.1.2)
    PATH.csv                                  header time_ms,voltage_v or time_ms,rate_hz
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from scpg.errors import ConfigError, check_input_file, check_number
from scpg.records import to_json
from scpg.sensors.mapping import SensorMapping

#: The paper's ten Ref rates, each held 500 ms (section 3.1.2, Fig. "random voltage readings").
PAPER_RANDOM_RATES_HZ = (171.0, 40.0, 80.0, 30.0, 5.0, 130.0, 50.0, 76.0, 20.0, 150.0)
MAX_RATE_HZ = 1000.0


class Unit(str, Enum):
    VOLT = "V"
    HERTZ = "Hz"


@dataclass(frozen=True)
class Stimulus:
    """Piecewise-constant sensor schedule.

    Parameters
    ----------
    times_ms : increasing start times in ms, the first 0.
    values : value from each start time on, in ``unit``.
    unit : ``V`` (sensor voltage, 0-5 V) or ``Hz`` (Ref rate directly).
    mapping : voltage-to-rate map used when ``unit`` is ``V``.
    spec : the spec string it came from, kept for provenance.
    """

    times_ms: tuple[float, ...]
    values: tuple[float, ...]
    unit: Unit = Unit.VOLT
    mapping: SensorMapping = field(default_factory=SensorMapping)
    spec: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "unit", Unit(self.unit.value if isinstance(self.unit, Enum) else self.unit))
        high = 5.0 if self.unit is Unit.VOLT else MAX_RATE_HZ
        t_fast, v_fast = _finite_array(self.times_ms, 0.0, np.inf), _finite_array(self.values, 0.0, high)
        if t_fast is None:   # something to report: the element-wise checks name the first bad entry
            times = tuple(float(check_number(f"stimulus.times_ms[{k}]", t, low=0.0))
                          for k, t in enumerate(self.times_ms))
        else:
            times = tuple(t_fast.tolist())
        if v_fast is None:
            if self.unit is Unit.VOLT:
                for k, v in enumerate(self.values):
                    check_number(f"stimulus.values[{k}]", v, low=0.0, high=5.0, unit="V")
            values = tuple(float(check_number(f"stimulus.values[{k}]", v, low=0.0, high=MAX_RATE_HZ, unit="Hz"))
                           for k, v in enumerate(self.values))
        else:
            values = tuple(v_fast.tolist())
        if not times or len(times) != len(values):
            raise ConfigError(f"stimulus has {len(times)} times and {len(values)} values; allowed: equal, at least one")
        if times[0] != 0.0:
            raise ConfigError(f"stimulus.times_ms[0] = {times[0]!r} is not allowed; allowed: 0")
        steps = np.diff(np.asarray(times))
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise ConfigError(f"stimulus.times_ms[{k}] = {times[k]!r} is not after {times[k - 1]!r}; "
                              "allowed: increasing times")
        object.__setattr__(self, "times_ms", times)
        object.__setattr__(self, "values", values)

    # --- evaluation ----------------------------------------------------------
    def value_at(self, t_ms) -> np.ndarray:
        """Schedule value (in ``unit``) at times ``t_ms``."""
        idx = np.searchsorted(np.asarray(self.times_ms), np.asarray(t_ms, dtype=float), side="right") - 1
        return np.asarray(self.values)[idx]

    def rate_hz_at(self, t_ms) -> np.ndarray:
        """Ref rate in Hz at times ``t_ms``."""
        v = self.value_at(t_ms)
        return np.asarray(self.mapping.rate_hz(v) if self.unit is Unit.VOLT else v, dtype=float)

    def segments(self, duration_ms: float) -> list[tuple[float, float, float]]:
        """``(start_ms, stop_ms, rate_hz)`` of each constant piece inside ``[0, duration_ms)``."""
        out = []
        bounds = list(self.times_ms) + [float("inf")]
        for k, start in enumerate(self.times_ms):
            if start >= duration_ms:
                break
            stop = min(bounds[k + 1], duration_ms)
            out.append((start, stop, float(self.rate_hz_at(start))))
        return out

    def check_resolution(self, dt_ms: float) -> None:
        """Refuse breakpoints closer than one time step: the engines hold a value for whole steps,
        so a finer schedule would silently run as another one (and cost one segment each)."""
        gaps = np.diff(np.asarray(self.times_ms))
        fine = np.flatnonzero(gaps < dt_ms - 1e-9)
        if len(fine):
            k = int(fine[0]) + 1
            raise ConfigError(f"stimulus.times_ms[{k}] = {self.times_ms[k]!r} is {gaps[k - 1]:g} ms after the one "
                              f"before; allowed: breakpoints at least dt = {dt_ms:g} ms apart (resample the "
                              "schedule to the time step)")

    @property
    def end_ms(self) -> float:
        """Time of the last breakpoint (the schedule's natural length is one period past it)."""
        return self.times_ms[-1]

    def to_dict(self) -> dict:
        return {"times_ms": list(self.times_ms), "values": list(self.values), "unit": self.unit.value,
                "mapping": to_json(self.mapping), "spec": self.spec}

    @classmethod
    def from_dict(cls, data: dict) -> "Stimulus":
        if not isinstance(data, dict):
            raise ConfigError(f"stimulus = {data!r} is not a table; allowed: a [stimulus] table")
        data = dict(data)
        mapping_data = data.pop("mapping", {})
        if not isinstance(mapping_data, dict):
            raise ConfigError(f"stimulus.mapping = {mapping_data!r} is not a table; allowed: "
                              "a [stimulus.mapping] table (kind, rate_at_0v_hz, rate_at_5v_hz)")
        try:
            mapping = SensorMapping(**mapping_data)
        except TypeError as err:
            raise ConfigError(f"stimulus.mapping: {err}") from None
        for key in ("times_ms", "values"):
            if key in data and not isinstance(data[key], (list, tuple)):
                raise ConfigError(f"stimulus.{key} = {data[key]!r} is not a list; allowed: a list of numbers")
        if "spec" in data and not isinstance(data["spec"], str):
            raise ConfigError(f"stimulus.spec = {data['spec']!r} is not a string; allowed: e.g. 'paper-steps'")
        if "spec" in data and "times_ms" not in data:
            return parse_stimulus(data["spec"], mapping=mapping)
        unknown = set(data) - {"times_ms", "values", "unit", "spec"}
        if unknown:
            raise ConfigError(f"stimulus.{sorted(unknown)[0]} is unknown; allowed: times_ms, values, unit, spec, mapping")
        return cls(tuple(data.get("times_ms", ())), tuple(data.get("values", ())),
                   check_unit(data.get("unit", "V")), mapping, data.get("spec", ""))


def _finite_array(xs, low: float, high: float) -> np.ndarray | None:
    """``xs`` as a float array when every entry is a plain number in [low, high]; else ``None``."""
    if not all(type(x) in (int, float) for x in xs):
        return None
    a = np.asarray(xs, dtype=float)
    return a if np.all(np.isfinite(a) & (a >= low) & (a <= high)) else None


# --- constructors -------------------------------------------------------------
def constant(value: float, unit: Unit | str = Unit.VOLT, mapping: SensorMapping | None = None) -> Stimulus:
    unit = Unit(unit)
    return Stimulus((0.0,), (value,), unit, mapping or SensorMapping(), f"constant:{value:g}{unit.value}")


def steps(times_ms, values, unit: Unit | str = Unit.VOLT, mapping: SensorMapping | None = None,
          spec: str = "") -> Stimulus:
    unit = Unit(unit)
    spec = spec or "steps:" + ",".join(f"{v:g}{unit.value}@{t:g}" for t, v in zip(times_ms, values))
    return Stimulus(tuple(times_ms), tuple(values), unit, mapping or SensorMapping(), spec)


def random_values(n: int, period_ms: float, low: float, high: float, seed: int,
                  unit: Unit | str = Unit.HERTZ, mapping: SensorMapping | None = None) -> Stimulus:
    """``n`` values uniform in [low, high], each held ``period_ms``, drawn from ``seed``."""
    n = check_number("stimulus.n", n, low=1, high=100_000, integer=True)
    period_ms = check_number("stimulus.period_ms", period_ms, low=0.0, low_open=True, high=1e9)
    unit = Unit(unit)
    top = 5.0 if unit is Unit.VOLT else MAX_RATE_HZ        # checked before drawing: no overflow in the rounding
    low = check_number("stimulus.low", low, low=0.0, high=top, unit=unit.value)
    high = check_number("stimulus.high", high, low=0.0, high=top, unit=unit.value)
    if high < low:
        raise ConfigError(f"stimulus.high = {high!r} is below low = {low!r}; allowed: high >= low")
    seed = check_number("stimulus.seed", seed, low=0, high=2**63 - 1, integer=True)
    values = np.random.default_rng(seed).uniform(low, high, n)
    spec = f"random:n={n},period_ms={period_ms:g},low={low:g},high={high:g},unit={unit.value},seed={seed}"
    return Stimulus(tuple(np.arange(n) * period_ms), tuple(np.round(values, 6)), unit,
                    mapping or SensorMapping(), spec)


def ramp(start: float, step: float, period_ms: float, n: int, unit: Unit | str = Unit.HERTZ,
         mapping: SensorMapping | None = None) -> Stimulus:
    """``start, start + step, ...`` (``n`` values), each held ``period_ms``."""
    n = check_number("stimulus.n", n, low=1, high=100_000, integer=True)
    period_ms = check_number("stimulus.period_ms", period_ms, low=0.0, low_open=True, high=1e9)
    unit = Unit(unit)
    top = 5.0 if unit is Unit.VOLT else MAX_RATE_HZ        # every value of the ramp in range, checked before it is built
    start = check_number("stimulus.start", start, low=0.0, high=top, unit=unit.value)
    step = check_number("stimulus.step", step, low=-top, high=top, unit=unit.value)
    end = start + step * (n - 1)
    if not 0.0 <= end <= top:
        raise ConfigError(f"stimulus.step = {step:g} ends the ramp at {end:g} {unit.value}; allowed: a ramp within "
                          f"[0, {top:g}] {unit.value}")
    spec = f"ramp:start={start:g},step={step:g},period_ms={period_ms:g},n={n},unit={unit.value}"
    return Stimulus(tuple(np.arange(n) * period_ms), tuple(start + step * np.arange(n)), unit,
                    mapping or SensorMapping(), spec)


def paper_protocol(name: str, mapping: SensorMapping | None = None) -> Stimulus:
    """The paper's stimulus protocols (section 3.1.2).

    ``paper-steps``: 5 V during 1-2 s and 3-4 s, 0 V otherwise (5 s).
    ``paper-random``: the ten listed Ref rates, 500 ms each.
    ``paper-ramp``: 0 Hz then +20 Hz every 500 ms up to 200 Hz (17 % past 171 Hz).
    """
    if name == "paper-steps":
        return steps((0, 1000, 2000, 3000, 4000), (0.0, 5.0, 0.0, 5.0, 0.0), Unit.VOLT, mapping, spec=name)
    if name == "paper-random":
        return steps(tuple(500.0 * np.arange(10)), PAPER_RANDOM_RATES_HZ, Unit.HERTZ, mapping, spec=name)
    if name == "paper-ramp":
        s = ramp(0.0, 20.0, 500.0, 11, Unit.HERTZ, mapping)
        return Stimulus(s.times_ms, s.values, s.unit, s.mapping, name)
    raise ConfigError(f"stimulus = {name!r} is unknown; allowed: paper-steps, paper-random, paper-ramp")


def check_unit(unit: str) -> Unit:
    try:
        return Unit(unit)
    except ValueError:
        raise ConfigError(f"unit = {unit!r} is not allowed; allowed: 'V', 'Hz'") from None


_VALUE = re.compile(r"^\s*([-+0-9.eE]+)\s*(V|Hz)\s*$")


def _value_unit(text: str, where: str) -> tuple[float, Unit]:
    m = _VALUE.match(text)
    if not m:
        raise ConfigError(f"{where} = {text!r} is not a value with unit; allowed: e.g. '5V' or '120Hz'")
    return check_number(where, m.group(1)), Unit(m.group(2))


#: Fields a spec's constructor checks against their own range (a count, a seed, a period): read here as numbers only.
_CHECKED_LATER = ("n", "seed", "period_ms")


def _items(body: str, where: str) -> list[str]:
    """The comma-separated items of a spec's body; an empty one (``a,,b``, a trailing comma) is refused."""
    items = [s.strip() for s in body.split(",")]
    if body.strip() and any(not s for s in items):
        raise ConfigError(f"{where} = {body!r} has an empty item; allowed: comma-separated items")
    return [s for s in items if s]


def _kwargs(body: str, kind: str, allowed: dict) -> dict:
    out: dict = {}
    for item in _items(body, f"stimulus {kind}"):
        key, _, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if key not in allowed:
            raise ConfigError(f"stimulus {kind}.{key} is unknown; allowed: {', '.join(allowed)}")
        if key in out:
            raise ConfigError(f"stimulus {kind}.{key} is given twice; allowed: each field once")
        if key == "unit":
            out[key] = check_unit(raw)
        elif key in _CHECKED_LATER:
            try:
                out[key] = float(raw)
            except ValueError:
                raise ConfigError(f"stimulus {kind}.{key} = {raw!r} is not a number") from None
        else:
            out[key] = check_number(f"stimulus {kind}.{key}", raw)
    missing = [k for k, default in allowed.items() if default is None and k not in out]
    if missing:
        raise ConfigError(f"stimulus {kind}.{missing[0]} is missing; required: "
                          f"{', '.join(k for k, d in allowed.items() if d is None)}")
    return {**{k: d for k, d in allowed.items() if d is not None}, **out}


def parse_stimulus(spec: str, mapping: SensorMapping | None = None) -> Stimulus:
    """Build a :class:`Stimulus` from a spec string or a CSV file path (see module docstring)."""
    spec = spec.strip()
    if spec.startswith("paper-"):
        return paper_protocol(spec, mapping)
    kind, sep, body = spec.partition(":")
    if sep and kind == "constant":
        value, unit = _value_unit(body, "stimulus constant")
        return constant(value, unit, mapping)
    if sep and kind == "steps":
        times, values, units = [], [], set()
        for k, item in enumerate(_items(body, "stimulus steps")):
            val, _, at = item.partition("@")
            if not at:
                raise ConfigError(f"stimulus steps[{k}] = {item!r} has no '@time_ms'; allowed: e.g. '5V@1000'")
            v, u = _value_unit(val, f"stimulus steps[{k}]")
            times.append(check_number(f"stimulus steps[{k}] time_ms", at, low=0.0))
            values.append(v)
            units.add(u)
        if len(units) > 1:
            raise ConfigError(f"stimulus steps mixes units {sorted(u.value for u in units)}; allowed: one unit")
        return steps(times, values, units.pop() if units else Unit.VOLT, mapping, spec=spec)
    if sep and kind == "random":
        kw = _kwargs(body, kind, {"n": 10, "period_ms": 500.0, "low": 0.0, "high": 171.0,
                                  "unit": Unit.HERTZ, "seed": 0})
        return random_values(kw["n"], kw["period_ms"], kw["low"], kw["high"], kw["seed"], kw["unit"], mapping)
    if sep and kind == "ramp":
        kw = _kwargs(body, kind, {"start": 0.0, "step": 20.0, "period_ms": 500.0, "n": 11, "unit": Unit.HERTZ})
        return ramp(kw["start"], kw["step"], kw["period_ms"], kw["n"], kw["unit"], mapping)
    path = Path(spec)
    if path.suffix.lower() == ".csv":
        return read_stimulus_csv(path, mapping)
    raise ConfigError(f"stimulus = {spec!r} is not understood; allowed: constant:, steps:, random:, ramp:, "
                      "paper-steps, paper-random, paper-ramp, or a .csv file")


#: The largest stimulus CSV read (bytes): a million rows of ``time_ms,value`` and more.
MAX_CSV_BYTES = 24 * 2**20


def read_stimulus_csv(path: str | Path, mapping: SensorMapping | None = None) -> Stimulus:
    """Read ``time_ms,voltage_v`` or ``time_ms,rate_hz`` rows (header required; ``#`` comments)."""
    path = Path(path)
    check_input_file("stimulus file", path)
    size = path.stat().st_size
    if size > MAX_CSV_BYTES:   # refused before it is read: a schedule has far fewer changes than a run has steps
        raise ConfigError(f"stimulus file = {str(path)!r} is {size / 2**20:.3g} MiB; allowed: at most "
                          f"{MAX_CSV_BYTES / 2**20:g} MiB (about {MAX_CSV_BYTES // 20:,} rows)")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f"stimulus file = {str(path)!r} is not text; allowed: a CSV file "
                          "(header time_ms,voltage_v or time_ms,rate_hz)") from None
    unit, rows = None, []
    reader = csv.reader(text.splitlines())
    lineno = 0
    while True:
        lineno += 1
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as err:           # a field past csv's limit (128 KiB), a NUL byte, an open quote
            raise ConfigError(f"{path}:{lineno}: not a CSV row ({err}); allowed: 'time_ms,value' rows of "
                              "numbers") from None
        if not row or row[0].lstrip().startswith("#"):
            continue
        if unit is None:
            cells = [c.strip() for c in row]
            header: dict[tuple[str, ...], Unit] = {("time_ms", "voltage_v"): Unit.VOLT,
                                                   ("time_ms", "rate_hz"): Unit.HERTZ}
            unit = header.get(tuple(cells))
            if unit is None:
                raise ConfigError(f"{path}:{lineno}: header = {','.join(cells)!r}; allowed: "
                                  "'time_ms,voltage_v' or 'time_ms,rate_hz'")
            continue
        if len(row) != 2:
            raise ConfigError(f"{path}:{lineno}: {len(row)} columns; allowed: 2 (time_ms, value)")
        rows.append((lineno, row[0], row[1]))
    high = 5.0 if unit is Unit.VOLT else MAX_RATE_HZ
    try:   # fast path: every cell a plain number in range, times increasing
        t_all = np.array([r[1] for r in rows], dtype=float)
        v_all = np.array([r[2] for r in rows], dtype=float)
        ok = bool(np.all(np.isfinite(t_all) & (t_all >= 0))
                  and np.all(np.isfinite(v_all) & (v_all >= 0) & (v_all <= high)) and np.all(np.diff(t_all) > 0))
    except ValueError:
        ok = False
    if ok:
        times, values = t_all.tolist(), v_all.tolist()
    else:  # find and name the first bad line
        times, values = [], []
        for lineno, t_text, v_text in rows:
            try:
                t = check_number("time_ms", t_text.strip(), low=0.0)
                v = (check_number("voltage_v", v_text.strip(), low=0.0, high=5.0) if unit is Unit.VOLT
                     else check_number("rate_hz", v_text.strip(), low=0.0, high=MAX_RATE_HZ))
            except ConfigError as err:
                raise ConfigError(f"{path}:{lineno}: {err}") from None
            if times and t <= times[-1]:
                raise ConfigError(f"{path}:{lineno}: time_ms = {t!r} is not after {times[-1]!r}; "
                                  "allowed: increasing")
            times.append(t)
            values.append(v)
    if unit is None or not times:
        raise ConfigError(f"{path}: no data rows; allowed: a header and at least one row")
    if times[0] != 0.0:
        raise ConfigError(f"{path}: first time_ms = {times[0]!r}; allowed: 0")
    return Stimulus(tuple(times), tuple(values), unit, mapping or SensorMapping(), str(path))
