"""Everything random in a run, drawn once so that every backend can be given the same draws.

From one run seed (:class:`~scpg.backends.base.RunSeeds`) come the connection
lists, the initial membrane potentials and the Poisson spikes of the sensor
population. The built-in engine draws the same values itself (it streams them);
the other backends receive a :class:`RunInputs` and replay it (``SpikeGeneratorGroup``
in Brian 2, ``SpikeSourceArray`` in PyNN), so that differences between backends
come from their numerics only.

Time convention: a source spike drawn for step ``s`` (the interval
[s dt, (s+1) dt)) is stamped ``(s+1) dt``, as a LIF spike of the same step is,
and reaches its targets ``delay`` later (NEST's convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scpg.backends.base import RunSeeds, check_duration, check_recording
from scpg.errors import ConfigError, check_number
from scpg.model.connectivity import Connections, build_connections
from scpg.model.network import InitialVoltage, Network
from scpg.sensors.schedule import Stimulus, constant

#: Steps of Poisson draws per call (the native engine streams in the same blocks; the stream is the same).
DRAW_BLOCK = 1000


def initial_voltages(network: Network, seq: np.random.SeedSequence) -> np.ndarray:
    """Initial V (mV) of the LIF cells, LIF populations in network order: v_rest, or uniform in [v_reset, v_thresh)."""
    lif = [p for p in network.populations if not p.is_source]
    rng = np.random.default_rng(seq)
    parts = []
    for pop in lif:
        q = pop.parameters
        if network.initial_voltage is InitialVoltage.UNIFORM:
            parts.append(rng.uniform(q.v_reset, q.v_thresh, pop.size))
        else:
            parts.append(np.full(pop.size, q.v_rest))
    return np.concatenate(parts) if parts else np.zeros(0)


def step_rates_hz(stimulus: Stimulus, network: Network, n_steps: int) -> np.ndarray:
    """Sensor population rate (Hz) for each step, sampled at the step's start."""
    return stimulus.rate_hz_at(np.arange(n_steps) * network.dt)


def bernoulli_probability(rates_hz: np.ndarray, dt: float) -> np.ndarray:
    """Per-step spike probability of a Poisson source at ``rates_hz``; refuses rates above 1/dt."""
    p = np.asarray(rates_hz, dtype=float) * dt * 1e-3
    ok = np.isfinite(p) & (p >= 0) & (p <= 1)
    if not np.all(ok):
        bad = np.asarray(rates_hz, dtype=float)[~ok].ravel()[0]
        raise ConfigError(f"rate_hz = {float(bad)!r} is out of range; allowed: [0, {1e3 / dt:g}] Hz at dt = {dt:g} ms")
    return p


def chunk_rates_hz(n_networks: int, n_steps: int, rate_hz=None) -> np.ndarray:
    """The sensor rate (Hz) of every network and step of a streaming chunk, (n_networks, n_steps).

    ``rate_hz`` is a scalar, one value per network (n_networks,), or per network and step;
    ``None`` means silent sources. (A voltage is mapped to a rate before it reaches an engine.)
    """
    n_steps = int(check_number("n_steps", n_steps, low=1, high=10**8, integer=True))
    r = np.asarray(0.0 if rate_hz is None else rate_hz, dtype=float)
    if r.ndim == 0:
        return np.full((n_networks, n_steps), float(r))
    if r.ndim == 1 and r.shape[0] == n_networks:
        return np.repeat(r[:, None], n_steps, axis=1)
    if r.shape == (n_networks, n_steps):
        return r
    raise ConfigError(f"rate_hz has shape {r.shape}; allowed: scalar, ({n_networks},) or ({n_networks}, {n_steps})")


def draw_source_block(rng: np.random.Generator, p: np.ndarray, n_sources: int, out: np.ndarray | None = None):
    """Bool (steps, n_sources): one Bernoulli trial per step and source with probability ``p[step]``
    (written into ``out``, e.g. a uint8 chunk, and returned, if given)."""
    if out is None:
        return rng.random((len(p), n_sources)) < p[:, None]
    return np.less(rng.random((len(p), n_sources)), p[:, None], out=out, casting="unsafe")


@dataclass(frozen=True)
class RunInputs:
    """The random draws of one run, for replay on any backend.

    Attributes
    ----------
    seed : the run seed they come from.
    connections : synapses of every projection.
    v_init_mv : initial V of the LIF cells (LIF populations in network order).
    source_steps, source_cells : the Poisson spikes: step index and cell index within the sensor population.
    n_steps : simulated steps.
    """

    seed: int
    connections: Connections
    v_init_mv: np.ndarray
    source_steps: np.ndarray
    source_cells: np.ndarray
    n_steps: int

    def source_times_ms(self, dt: float) -> np.ndarray:
        """Spike stamps (ms) of the source spikes: ``(step + 1) dt``."""
        return (self.source_steps + 1) * dt

    def source_trains_ms(self, n_sources: int, dt: float) -> list[np.ndarray]:
        """One sorted spike-time array (ms) per source cell (what ``SpikeSourceArray`` takes)."""
        times = self.source_times_ms(dt)
        order = np.lexsort((times, self.source_cells))
        cells, times = self.source_cells[order], times[order]
        bounds = np.searchsorted(cells, np.arange(n_sources + 1))
        return [times[bounds[k]:bounds[k + 1]] for k in range(n_sources)]


def prepare_inputs(network: Network, stimulus: Stimulus | None, duration_ms: float, seed: int,
                   connections: Connections | None = None) -> RunInputs:
    """Draw (or take) the connections, initial voltages and source spikes of one seeded run."""
    stimulus = stimulus or constant(0.0)
    n_steps = check_duration(duration_ms, network.dt)
    check_recording(network, 1, n_steps * network.dt)
    seeds = RunSeeds.from_seed(seed)
    if connections is None:
        connections = build_connections(network, seeds.connectivity)
    v0 = initial_voltages(network, seeds.initial_voltage)
    n_src = sum(p.size for p in network.populations if p.is_source)
    rng = np.random.default_rng(seeds.input_spikes)
    p_all = bernoulli_probability(step_rates_hz(stimulus, network, n_steps), network.dt)
    steps, cells = [], []
    for first in range(0, n_steps, DRAW_BLOCK):
        block = draw_source_block(rng, p_all[first:first + DRAW_BLOCK], n_src)
        s, c = np.nonzero(block)
        steps.append(s + first)
        cells.append(c)
    return RunInputs(seeds.seed, connections, v0, np.concatenate(steps).astype(np.int64),
                     np.concatenate(cells).astype(np.int64), n_steps)
