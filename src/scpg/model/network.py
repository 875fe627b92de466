"""Backend-free description of a network: populations, projections, time step.

A :class:`Network` is a frozen, validated value. It imports no simulator; the
backends in :mod:`scpg.backends` execute it. Concrete synapses are drawn from a
seed by :func:`scpg.instantiation.build_connections`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum

from scpg.errors import ConfigError, check_bool, check_choice, check_number
from scpg.model.parameters import LIFParameters

#: The half-centre oscillator CPG_AB (the paper's section 2.3): the two populations whose alternating
#: bursts are the rhythm. Every measurement, figure and leg mapping names them through this.
HALF_CENTRE = ("A", "B")
#: The second pair (the paper's 1 and 2): driven by A/B and Ref, feeding back onto A/B.
FEEDBACK_PAIR = ("P1", "P2")


class CellType(str, Enum):
    """PyNN standard cell types used by the model."""

    IF_CURR_EXP = "IF_curr_exp"
    SPIKE_SOURCE_POISSON = "SpikeSourcePoisson"


class Receptor(str, Enum):
    """Synaptic receptor (PyNN ``receptor_type``)."""

    EXCITATORY = "excitatory"
    INHIBITORY = "inhibitory"


class InitialVoltage(str, Enum):
    """How membrane potentials start: at ``v_rest`` or uniform in [v_reset, v_thresh) (seeded)."""

    REST = "rest"
    UNIFORM = "uniform"


@dataclass(frozen=True)
class Population:
    """A group of identical cells.

    Parameters
    ----------
    name : label used by projections and results.
    size : number of cells.
    cell_type : ``IF_curr_exp`` (LIF) or ``SpikeSourcePoisson`` (rate from the stimulus).
    parameters : LIF parameters; ``None`` for a Poisson source.
    """

    name: str
    size: int
    cell_type: CellType = CellType.IF_CURR_EXP
    parameters: LIFParameters | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ConfigError(f"population name = {self.name!r} is not allowed; allowed: a Python identifier")
        check_number(f"populations.{self.name}.size", self.size, low=1, high=1_000_000, integer=True)
        object.__setattr__(self, "size", int(self.size))
        known = [c.value for c in CellType]
        if _value(self.cell_type) not in known:
            raise ConfigError(f"populations.{self.name}.cell_type = {_value(self.cell_type)!r} is an unknown cell type; "
                              f"allowed: {', '.join(map(repr, known))} (PyNN standard types this model uses)")
        object.__setattr__(self, "cell_type", CellType(_value(self.cell_type)))
        if self.cell_type is CellType.IF_CURR_EXP and self.parameters is None:
            object.__setattr__(self, "parameters", LIFParameters())
        if self.cell_type is CellType.SPIKE_SOURCE_POISSON and self.parameters is not None:
            raise ConfigError(f"populations.{self.name}.parameters must be empty for a SpikeSourcePoisson")

    @property
    def is_source(self) -> bool:
        return self.cell_type is CellType.SPIKE_SOURCE_POISSON

    @property
    def lif(self) -> LIFParameters:
        """The LIF parameters of an ``IF_curr_exp`` population (a Poisson source has none: ConfigError)."""
        if self.parameters is None:
            raise ConfigError(f"populations.{self.name} is a {self.cell_type.value}: it has no LIF parameters")
        return self.parameters


@dataclass(frozen=True)
class Projection:
    """Random connections from ``pre`` to ``post`` (PyNN ``FixedProbabilityConnector``).

    Parameters
    ----------
    pre, post : population names.
    probability : connection probability per ordered pair, in [0, 1].
    weight : synaptic weight in nA (a positive current amplitude; the receptor gives the sign).
    receptor : excitatory or inhibitory.
    delay : synaptic delay in ms; rounded to whole time steps, at least one.
    allow_self_connections : whether neuron i may connect to itself when pre == post.
    """

    pre: str
    post: str
    probability: float
    weight: float
    receptor: Receptor
    delay: float = 1.0
    allow_self_connections: bool = True

    def __post_init__(self) -> None:
        where = f"projections.{self.label}"
        check_number(f"{where}.probability", self.probability, low=0.0, high=1.0)
        check_number(f"{where}.weight", self.weight, low=0.0, high=1e4)
        check_number(f"{where}.delay", self.delay, low=0.0, low_open=True, high=1e4)
        check_bool(f"{where}.allow_self_connections", self.allow_self_connections)
        object.__setattr__(
            self, "receptor",
            Receptor(check_choice(f"{where}.receptor", _value(self.receptor), [r.value for r in Receptor])),
        )
        for name in ("probability", "weight", "delay"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def label(self) -> str:
        return f"{self.pre}->{self.post}"


@dataclass(frozen=True)
class Network:
    """The whole model: populations, projections and the integration time step.

    Parameters
    ----------
    populations : the cells; exactly one may be a Poisson source driven by the sensor.
    projections : the synapses, by population name.
    dt : integration time step in ms (the paper's Table 1: 1.0 ms).
    initial_voltage : how membrane potentials start (seeded).
    sensor_population : name of the Poisson population whose rate follows the sensor.
    """

    populations: tuple[Population, ...]
    projections: tuple[Projection, ...] = ()
    dt: float = 1.0
    initial_voltage: InitialVoltage = InitialVoltage.UNIFORM
    sensor_population: str | None = "Ref"
    name: str = "scpg"

    def __post_init__(self) -> None:
        object.__setattr__(self, "populations", tuple(self.populations))
        object.__setattr__(self, "projections", tuple(self.projections))
        check_number("dt", self.dt, low=0.001, high=10.0)
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(
            self, "initial_voltage",
            InitialVoltage(check_choice("initial_voltage", _value(self.initial_voltage),
                                        [v.value for v in InitialVoltage])),
        )
        names = [p.name for p in self.populations]
        if not names:
            raise ConfigError("populations = [] is not allowed; allowed: at least one population")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"population name = {dup[0]!r} is used twice; allowed: unique names")
        for proj in self.projections:
            for end in ("pre", "post"):
                if getattr(proj, end) not in names:
                    raise ConfigError(
                        f"projections.{proj.label}.{end} = {getattr(proj, end)!r} is an unknown population; "
                        f"allowed: {', '.join(map(repr, names))}"
                    )
            if proj.delay < self.dt - 1e-9:
                raise ConfigError(f"projections.{proj.label}.delay = {proj.delay:g} ms is shorter than dt = "
                                  f"{self.dt:g} ms; allowed: delays >= dt (a spike cannot arrive within the step "
                                  "it is fired in; delays are whole steps)")
            if self.population(proj.post).is_source:
                raise ConfigError(f"projections.{proj.label}.post = {proj.post!r} is a spike source; "
                                  "allowed: IF_curr_exp populations")
        sources = [p.name for p in self.populations if p.is_source]
        if self.sensor_population is not None:
            if self.sensor_population not in sources:
                raise ConfigError(
                    f"sensor_population = {self.sensor_population!r} is not a SpikeSourcePoisson population; "
                    f"allowed: {', '.join(map(repr, sources)) or 'none (set it to null)'}"
                )
        elif sources:
            raise ConfigError(f"sensor_population is unset but {sources[0]!r} is a Poisson source; "
                              f"allowed: {', '.join(map(repr, sources))}")

    # --- queries -----------------------------------------------------------
    def population(self, name: str) -> Population:
        for pop in self.populations:
            if pop.name == name:
                return pop
        raise ConfigError(f"population = {name!r} is unknown; allowed: "
                          f"{', '.join(repr(p.name) for p in self.populations)}")

    @property
    def population_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.populations)

    @property
    def has_half_centre(self) -> bool:
        """Whether both populations of :data:`HALF_CENTRE` are in the network."""
        return all(n in self.population_names for n in HALF_CENTRE)

    def delay_steps(self, projection: Projection) -> int:
        """Delay of ``projection`` in whole time steps (rounded, at least one)."""
        return max(1, int(round(projection.delay / self.dt)))

    # --- derived descriptions ----------------------------------------------
    def with_population_size(self, size: int, names: tuple[str, ...] | None = None) -> "Network":
        """A copy where the LIF populations in ``names`` (default: all) have ``size`` cells."""
        pops = tuple(
            replace(p, size=size) if (not p.is_source and (names is None or p.name in names)) else p
            for p in self.populations
        )
        return replace(self, populations=pops)

    def with_parameters(self, names: tuple[str, ...] | None = None, **changes: float) -> "Network":
        """A copy with LIF parameters changed in the populations ``names`` (default: all LIF)."""
        pops = tuple(
            replace(p, parameters=replace(p.parameters, **changes))
            if (p.parameters is not None and (names is None or p.name in names)) else p
            for p in self.populations
        )
        return replace(self, populations=pops)

    def with_projection(self, pre: str, post: str, receptor: Receptor | str | None = None,
                        **changes) -> "Network":
        """A copy with the fields in ``changes`` set on the projection(s) ``pre -> post``."""
        hit = False
        projs = []
        for p in self.projections:
            if p.pre == pre and p.post == post and (receptor is None or p.receptor == Receptor(receptor)):
                projs.append(replace(p, **changes))
                hit = True
            else:
                projs.append(p)
        if not hit:
            raise ConfigError(f"projection = {pre!r}->{post!r} is not in the network; allowed: "
                              f"{', '.join(p.label for p in self.projections)}")
        return replace(self, projections=tuple(projs))

    def isolated(self, names: tuple[str, ...]) -> "Network":
        """The sub-network of populations ``names`` with only the projections among them."""
        keep = set(names)
        pops = tuple(p for p in self.populations if p.name in keep)
        projs = tuple(p for p in self.projections if p.pre in keep and p.post in keep)
        sensor = self.sensor_population if self.sensor_population in keep else None
        return replace(self, populations=pops, projections=projs, sensor_population=sensor)


def _value(x):
    return x.value if isinstance(x, Enum) else x
