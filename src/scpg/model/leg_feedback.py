"""Per-leg feedback inside the spiking network (``--feedback spiking-legs``): each leg's own sensor population
and a stumble detector made of spikes.

For every leg ``L`` three populations join the sCPG, in PyNN's names and units:

* ``S_L`` (``SpikeSourcePoisson``, ``sensor_size`` cells): the leg's own FSR, its voltage mapped to a rate by
  the same map as Ref (0-5 V);
* ``W_L`` (``SpikeSourcePoisson``, ``copy_size`` cells): the leg's efference copy, a motor signal the controller
  sends back: ``copy_rate_hz`` while the leg stands or is outside the middle of its swing (``window`` of it),
  silent in that window;
* ``E_L`` (``IF_curr_exp``, ``detector_size`` cells, the paper's cell with faster synapses, ``detector_cell``):
  excited by ``S_L`` and inhibited by ``W_L``. It fires only when the foot is loaded while the copy says it should be in the air: the foot has met
  something in mid-swing (a stumble).

With ``load`` (``--feedback spiking-load``) one more population joins, for the whole body:

* ``Load`` (``IF_curr_exp``, ``load_size`` cells, the paper's cell without bias current): excited by every
  ``S_L`` (each cell by ``load_inputs`` of them on average), it fires faster the more the feet carry together.
  The controller compares its rate (low-passed over ``load_tau_s`` of robot time) with the rate of the walk's
  first ``reference_s``, the unloaded body's, and lengthens every leg by ``load_extension`` of its stance depth
  per ``1 / load_gain`` of relative rise (at most two): a payload is carried on straighter knees (the load
  compensation of :class:`~scpg.robot.control.reflexes.Reflexes`, made of spikes; a payload already on at the
  start is taken as the body's own weight).

The controller reads ``E_L``'s spikes: ``hit_spikes`` or more in a control step raise that leg's stumble
response, which lifts its swing higher and pulls it back (the stumble rule's response,
:class:`~scpg.robot.control.reflexes.Reflexes`; FlyGym's rule written as equations there, made of spikes here).
Nothing here imports a simulator: the populations and projections are the model description every backend
runs (docs/model.md, "Per-leg feedback in spikes").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from scpg.errors import ConfigError, check_number
from scpg.model.network import CellType, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters

#: The populations of one leg, by role: sensor, efference copy, stumble detector (name = prefix + leg).
PREFIXES = {"sensor": "S_", "copy": "W_", "detector": "E_"}
#: The body's load population (``LegFeedback.load``).
LOAD = "Load"


@dataclass(frozen=True)
class LegFeedback:
    """The per-leg circuit's sizes, synapses and read-out (PyNN units: nA, ms, Hz).

    ``sensor_weight_nA``/``sensor_probability``: ``S_L -> E_L`` (excitatory); ``copy_weight_nA``/
    ``copy_probability``: ``W_L -> E_L`` (inhibitory); ``delay_ms`` both. ``copy_rate_hz``: the efference copy's
    rate outside the swing window; ``window``: the part of the swing (fractions of it, start and end) where the
    copy is silent, so a load there is a stumble. ``hit_spikes``: ``E_L`` spikes in one control step that count
    as a stumble. ``detector_cell``: the detectors' ``IF_curr_exp`` parameters: the paper's (Table 1) with 2 ms
    synapses and a 2 ms refractory period, no bias current. With the paper's 5 and 8.75 ms synapses the copy's
    inhibition outlasted the swing window (a hexapod's is about 18 ms of network time), and no stumble was ever
    seen (docs/model.md)."""

    sensor_size: int = 10
    copy_size: int = 10
    detector_size: int = 10
    sensor_weight_nA: float = 6.0
    sensor_probability: float = 0.5
    copy_weight_nA: float = 6.0
    copy_probability: float = 0.5
    delay_ms: float = 1.0
    copy_rate_hz: float = 400.0
    window: tuple[float, float] = (0.15, 0.75)
    hit_spikes: int = 2
    detector_cell: LIFParameters = LIFParameters(tau_syn_E=2.0, tau_syn_I=2.0, tau_refrac=2.0, i_offset=0.0)
    load: bool = False
    load_size: int = 20
    load_inputs: float = 5.0
    load_weight_nA: float = 2.0
    load_cell: LIFParameters = LIFParameters(tau_refrac=2.0, i_offset=0.0)
    load_tau_s: float = 1.0
    reference_s: float = 2.0
    load_extension: float = 0.1
    load_gain: float = 2.0

    def __post_init__(self) -> None:
        for name in ("sensor_size", "copy_size", "detector_size"):
            check_number(f"leg_feedback.{name}", getattr(self, name), low=1, high=10_000, integer=True)
        for name in ("sensor_weight_nA", "copy_weight_nA"):
            check_number(f"leg_feedback.{name}", getattr(self, name), low=0.0, high=1e3, unit="nA")
        for name in ("sensor_probability", "copy_probability"):
            check_number(f"leg_feedback.{name}", getattr(self, name), low=0.0, high=1.0)
        check_number("leg_feedback.delay_ms", self.delay_ms, low=0.0, low_open=True, high=100.0, unit="ms")
        check_number("leg_feedback.copy_rate_hz", self.copy_rate_hz, low=0.0, high=1000.0, unit="Hz")
        lo, hi = self.window
        check_number("leg_feedback.window start", lo, low=0.0, high=1.0)
        check_number("leg_feedback.window end", hi, low=lo, high=1.0)
        check_number("leg_feedback.hit_spikes", self.hit_spikes, low=1, high=10_000, integer=True)
        check_number("leg_feedback.load_size", self.load_size, low=1, high=10_000, integer=True)
        check_number("leg_feedback.load_inputs", self.load_inputs, low=0.1, high=1000.0)
        check_number("leg_feedback.load_weight_nA", self.load_weight_nA, low=0.0, high=1e3, unit="nA")
        check_number("leg_feedback.load_tau_s", self.load_tau_s, low=0.01, high=100.0, unit="s")
        check_number("leg_feedback.reference_s", self.reference_s, low=0.01, high=100.0, unit="s")
        check_number("leg_feedback.load_extension", self.load_extension, low=0.0, high=0.5)
        check_number("leg_feedback.load_gain", self.load_gain, low=0.0, high=100.0)


def leg_population(role: str, leg: str) -> str:
    """The name of leg ``leg``'s population of ``role`` (``sensor``, ``copy`` or ``detector``)."""
    return PREFIXES[role] + leg


def with_leg_feedback(network: Network, legs: tuple[str, ...], feedback: LegFeedback = LegFeedback()) -> Network:
    """``network`` with each leg's sensor, efference copy and stumble detector (see the module docstring)."""
    taken = set(network.population_names)
    pops, projs = list(network.populations), list(network.projections)
    for leg in legs:
        names = {role: leg_population(role, leg) for role in PREFIXES}
        clash = sorted(set(names.values()) & taken)
        if clash:
            raise ConfigError(f"population name = {clash[0]!r} is in the network already; allowed: a network "
                              f"without the legs' feedback populations ({', '.join(PREFIXES.values())}<leg>)")
        pops += [Population(names["sensor"], feedback.sensor_size, CellType.SPIKE_SOURCE_POISSON),
                 Population(names["copy"], feedback.copy_size, CellType.SPIKE_SOURCE_POISSON),
                 Population(names["detector"], feedback.detector_size, CellType.IF_CURR_EXP,
                            feedback.detector_cell)]
        projs += [Projection(names["sensor"], names["detector"], feedback.sensor_probability,
                             feedback.sensor_weight_nA, Receptor.EXCITATORY, feedback.delay_ms),
                  Projection(names["copy"], names["detector"], feedback.copy_probability, feedback.copy_weight_nA,
                             Receptor.INHIBITORY, feedback.delay_ms)]
    if feedback.load:
        if LOAD in taken:
            raise ConfigError(f"population name = {LOAD!r} is in the network already; allowed: a network without "
                              "the body's load population")
        pops.append(Population(LOAD, feedback.load_size, CellType.IF_CURR_EXP, feedback.load_cell))
        p = min(1.0, feedback.load_inputs / (feedback.sensor_size * len(legs)))
        projs += [Projection(leg_population("sensor", leg), LOAD, p, feedback.load_weight_nA, Receptor.EXCITATORY,
                             feedback.delay_ms) for leg in legs]
    return replace(network, populations=tuple(pops), projections=tuple(projs),
                   name=f"{network.name}+spiking-{'load' if feedback.load else 'legs'}")
