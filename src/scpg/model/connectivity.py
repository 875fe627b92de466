"""Concrete synapses drawn from a seed: the exportable connection lists.

Every backend is given the same :class:`Connections`, so the built-in engine,
Brian 2 and PyNN simulate exactly the same network. Each projection draws from
its own child of the seed, so changing a weight or a delay never changes which
pairs are connected (calibration relies on this).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scpg.errors import ConfigError
from scpg.model.network import Network, Projection, Receptor


@dataclass(frozen=True)
class ConnectionList:
    """The synapses of one projection; indices are local to the pre/post populations.

    Attributes
    ----------
    projection : the description it was drawn from.
    pre, post : int32 arrays of presynaptic and postsynaptic cell indices.
    weight : float64 array in nA (positive; sign from the receptor).
    delay : float64 array in ms.
    """

    projection: Projection
    pre: np.ndarray
    post: np.ndarray
    weight: np.ndarray
    delay: np.ndarray

    def __len__(self) -> int:
        return len(self.pre)

    def as_list(self) -> list[tuple[int, int, float, float]]:
        """``(i, j, weight_nA, delay_ms)`` tuples, as PyNN's ``FromListConnector`` takes them."""
        return list(zip(self.pre.tolist(), self.post.tolist(), self.weight.tolist(), self.delay.tolist()))


@dataclass(frozen=True)
class Connections:
    """All connection lists of a network, in the order of ``network.projections``."""

    network: Network
    seed: int
    lists: tuple[ConnectionList, ...]

    def __iter__(self):
        return iter(self.lists)

    @property
    def n_synapses(self) -> int:
        return sum(len(c) for c in self.lists)

    def save(self, path: str | Path) -> None:
        """Write the lists to ``.npz`` (arrays ``<k>_pre``, ``<k>_post``, ... per projection k)."""
        arrays = {"seed": np.array(self.seed)}
        for k, c in enumerate(self.lists):
            arrays[f"{k}_label"] = np.array(f"{c.projection.label}:{c.projection.receptor.value}")
            for name in ("pre", "post", "weight", "delay"):
                arrays[f"{k}_{name}"] = getattr(c, name)
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path, network: Network) -> "Connections":
        """Read lists written by :meth:`save` for the same ``network`` description."""
        data = np.load(path)
        lists = []
        for k, proj in enumerate(network.projections):
            label = f"{proj.label}:{proj.receptor.value}"
            if f"{k}_label" not in data or str(data[f"{k}_label"]) != label:
                raise ConfigError(f"connections file {path}: projection {k} is not {label!r}")
            lists.append(ConnectionList(proj, *(data[f"{k}_{n}"] for n in ("pre", "post", "weight", "delay"))))
        return cls(network, int(data["seed"]), tuple(lists))


#: Bytes held per synapse while it is drawn and compiled: the connection list (pre, post int32;
#: weight, delay float64), the draw's int64 positions, the engine's CSR (int32 target,
#: float64 magnitude) and the compiled kernel's dense-run masks (at most 4 bytes per synapse,
#: about 1.5 in the presets). Measured peak per synapse is below this.
BYTES_PER_SYNAPSE = 52


def expected_synapses(network: Network) -> float:
    """Expected number of synapses: sum over projections of p * n_pre * n_post."""
    return float(sum(p.probability * network.population(p.pre).size * network.population(p.post).size
                     for p in network.projections))


def memory_limit_bytes() -> int:
    """What one run may allocate: ``SCPG_MEMORY_LIMIT_GB`` if set, else 80 % of the available memory."""
    env = os.environ.get("SCPG_MEMORY_LIMIT_GB")
    if env:
        try:
            return int(float(env) * 2**30)
        except ValueError:
            raise ConfigError(f"SCPG_MEMORY_LIMIT_GB = {env!r} is not a number; allowed: a size in GiB") from None
    try:
        import psutil

        return int(0.8 * psutil.virtual_memory().available)
    except ImportError:  # pragma: no cover - psutil comes with the [distributed] extra
        return int(0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))


def check_memory(network: Network, n_networks: int = 1, extra_bytes: float = 0.0) -> None:
    """Refuse, before allocating, a batch whose synapses (and ``extra_bytes``) would not fit in memory."""
    need = n_networks * expected_synapses(network) * BYTES_PER_SYNAPSE + extra_bytes
    limit = memory_limit_bytes()
    if need > limit:
        sizes = ", ".join(f"{p.name} {p.size}" for p in network.populations)
        raise ConfigError(f"network ({sizes}; {n_networks} x {expected_synapses(network):.3g} synapses expected) "
                          f"needs about {need / 2**30:.3g} GiB; allowed: at most {limit / 2**30:.3g} GiB "
                          "(80 % of the available memory, or SCPG_MEMORY_LIMIT_GB)")


def bernoulli_pairs(rng: np.random.Generator, n_pre: int, n_post: int, p: float) -> tuple[np.ndarray, np.ndarray]:
    """``(pre, post)`` of independent Bernoulli(p) trials over every ordered pair, in row-major order.

    Sparse: the gaps between successes are geometric, so memory and time grow with the number
    of synapses, not with n_pre * n_post.
    """
    total = n_pre * n_post
    if p <= 0.0 or total == 0:
        return np.zeros(0, np.int32), np.zeros(0, np.int32)
    if p >= 1.0:
        flat = np.arange(total, dtype=np.int64)
    else:
        mean = total * p
        blocks, last = [], -1
        while last < total - 1:
            m = int(mean + 6.0 * math.sqrt(mean * (1.0 - p)) + 64) if not blocks else int(0.1 * mean + 1024)
            pos = last + np.cumsum(rng.geometric(p, size=m), dtype=np.int64)
            blocks.append(pos)
            last = int(pos[-1])
        flat = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
        flat = flat[: np.searchsorted(flat, total)]
    from scpg.lowering import split_pairs   # here, not at import: describing a network loads no numba

    return split_pairs(flat, n_post)


def build_connections(network: Network, seed: int | np.random.SeedSequence) -> Connections:
    """Draw every projection's synapses (independent Bernoulli trials per ordered pair).

    Parameters
    ----------
    network : the description.
    seed : an integer or a ``SeedSequence``; projection k uses child k of it.

    A network whose expected synapses do not fit in memory is refused first (:func:`check_memory`).
    """
    check_memory(network)
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    children = seq.spawn(len(network.projections))
    lists = []
    for proj, child in zip(network.projections, children):
        rng = np.random.default_rng(child)
        n_pre = network.population(proj.pre).size
        n_post = network.population(proj.post).size
        pre, post = bernoulli_pairs(rng, n_pre, n_post, proj.probability)
        if proj.pre == proj.post and not proj.allow_self_connections:
            keep = pre != post
            pre, post = pre[keep], post[keep]
        n = len(pre)
        lists.append(ConnectionList(
            proj, pre, post,
            np.full(n, proj.weight), np.full(n, network.delay_steps(proj) * network.dt),
        ))
    entropy = seq.entropy if isinstance(seq.entropy, int) else int(np.asarray(seq.entropy).ravel()[0])
    return Connections(network, entropy, tuple(lists))


def with_weights(connections: Connections, network: Network) -> Connections:
    """The same pairs with weights and delays taken from ``network`` (same topology, new values)."""
    if [p.label for p in network.projections] != [c.projection.label for c in connections]:
        raise ConfigError("network projections differ from those the connections were drawn for")
    lists = tuple(
        ConnectionList(p, c.pre, c.post, np.full(len(c), p.weight), np.full(len(c), network.delay_steps(p) * network.dt))
        for p, c in zip(network.projections, connections)
    )
    return Connections(network, connections.seed, lists)


def receptor_sign(receptor: Receptor) -> int:
    return 1 if receptor is Receptor.EXCITATORY else -1
