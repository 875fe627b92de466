"""Concrete synapses drawn from a seed: the exportable connection lists.

Every backend is given the same :class:`Connections`, so the built-in engine,
Brian 2 and PyNN simulate exactly the same network. Each projection draws from
its own child of the seed, so changing a weight or a delay never changes which
pairs are connected (calibration relies on this).
"""

from __future__ import annotations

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


def build_connections(network: Network, seed: int | np.random.SeedSequence) -> Connections:
    """Draw every projection's synapses (independent Bernoulli trials per ordered pair).

    Parameters
    ----------
    network : the description.
    seed : an integer or a ``SeedSequence``; projection k uses child k of it.
    """
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    children = seq.spawn(len(network.projections))
    lists = []
    for proj, child in zip(network.projections, children):
        rng = np.random.default_rng(child)
        n_pre = network.population(proj.pre).size
        n_post = network.population(proj.post).size
        mask = rng.random((n_pre, n_post)) < proj.probability
        if proj.pre == proj.post and not proj.allow_self_connections:
            np.fill_diagonal(mask, False)
        pre, post = np.nonzero(mask)
        n = len(pre)
        lists.append(ConnectionList(
            proj, pre.astype(np.int32), post.astype(np.int32),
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
