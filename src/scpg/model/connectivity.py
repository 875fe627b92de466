"""Concrete synapses drawn from a seed: the exportable connection lists.

Every backend is given the same :class:`Connections`, so the built-in engine,
Brian 2 and PyNN simulate exactly the same network. Each projection draws from
its own child of the seed, so changing a weight or a delay never changes which
pairs are connected (calibration relies on this).
"""

from __future__ import annotations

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

    def checked(self, where: str = "connections") -> "Connections":
        """These lists, after refusing what no engine can run: one list per projection, cell indices
        outside their populations, non-finite or negative weights, delays that are not finite or shorter
        than one time step. For lists from outside (a file, an NIR graph)."""
        if len(self.lists) != len(self.network.projections):
            raise ConfigError(f"{where}: {len(self.lists)} connection lists for {len(self.network.projections)} "
                              "projections; allowed: one per projection")
        dt = self.network.dt
        for c in self.lists:
            p = c.projection
            n_pre, n_post = self.network.population(p.pre).size, self.network.population(p.post).size
            if not (len(c.pre) == len(c.post) == len(c.weight) == len(c.delay)):
                raise ConfigError(f"{where}: projection {p.label}: pre, post, weight and delay differ in length")
            for name, idx, n in (("pre", c.pre, n_pre), ("post", c.post, n_post)):
                if len(idx) and (np.min(idx) < 0 or np.max(idx) >= n):
                    raise ConfigError(f"{where}: projection {p.label}: a {name} index is outside [0, {n - 1}]")
            if len(c.weight) and not (np.all(np.isfinite(c.weight)) and np.min(c.weight) >= 0):
                raise ConfigError(f"{where}: projection {p.label}: a weight is negative or not finite; allowed: "
                                  "finite magnitudes >= 0 nA (the receptor gives the sign)")
            if len(c.delay) and not (np.all(np.isfinite(c.delay)) and np.min(c.delay) >= dt - 1e-9):
                raise ConfigError(f"{where}: projection {p.label}: a delay is shorter than dt = {dt:g} ms or not "
                                  f"finite; allowed: finite delays >= {dt:g} ms")
        return self

    def save(self, path: str | Path) -> None:
        """Write the lists to ``.npz`` (arrays ``<k>_pre``, ``<k>_post``, ... per projection k).

        The file is what ``np.savez_compressed`` writes (``np.load`` reads it), deflated at level 1: half
        the time of its default level for a file 1.6 times larger (the paper network: 21 against 43 ms,
        138 against 86 kB of 2.5 MB), a tenth of a 5 s run's wall time.
        """
        import zipfile

        arrays = {"seed": np.array(self.seed)}
        for k, c in enumerate(self.lists):
            arrays[f"{k}_label"] = np.array(f"{c.projection.label}:{c.projection.receptor.value}")
            for name in ("pre", "post", "weight", "delay"):
                arrays[f"{k}_{name}"] = getattr(c, name)
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for name, array in arrays.items():
                with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                    np.lib.format.write_array(f, np.asanyarray(array), allow_pickle=False)

    @classmethod
    def load(cls, path: str | Path, network: Network) -> "Connections":
        """Read lists written by :meth:`save` for the same ``network`` description (checked whole: a damaged or
        foreign file is one line naming it)."""
        import zipfile

        try:
            with np.load(path, allow_pickle=False) as data:
                lists = []
                for k, proj in enumerate(network.projections):
                    label = f"{proj.label}:{proj.receptor.value}"
                    if f"{k}_label" not in data or str(data[f"{k}_label"]) != label:
                        raise ConfigError(f"connections file {path}: projection {k} is not {label!r}")
                    lists.append(ConnectionList(proj, *(data[f"{k}_{n}"] for n in ("pre", "post", "weight", "delay"))))
                seed = data["seed"]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            raise ConfigError(f"connections file {path} is damaged ({type(err).__name__}: {err}); allowed: a "
                              "connections.npz written by scpg run") from None
        if seed.shape != () or seed.dtype.kind not in "iu":
            raise ConfigError(f"connections file {path}: seed = {seed!r} is not an integer")
        return cls(network, int(seed), tuple(lists)).checked(f"connections file {path}")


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
        from scpg.errors import check_number

        total_gib = _physical_bytes() / 2**30
        gib = check_number("SCPG_MEMORY_LIMIT_GB", env, low=0.0, low_open=True, high=round(total_gib, 2), unit="GiB")
        return int(gib * 2**30)
    available = _mem_available_bytes()
    if available:
        return int(0.8 * available)
    try:
        import psutil

        return int(0.8 * psutil.virtual_memory().available)
    except ImportError:  # pragma: no cover - psutil comes with the [distributed] extra
        return int(0.8 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))


def _mem_available_bytes() -> int | None:
    """Linux's ``MemAvailable`` (bytes), what psutil reports as available there, read without importing
    psutil (a tenth of a 5 s run's wall time); None where it is missing or 0 (psutil then estimates it)."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f:
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024 or None
    except (OSError, ValueError, IndexError):
        pass
    return None


def _physical_bytes() -> int:
    """The machine's physical memory (bytes): what SCPG_MEMORY_LIMIT_GB may not exceed."""
    try:
        import psutil

        return int(psutil.virtual_memory().total)
    except ImportError:  # pragma: no cover
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def check_memory(network: Network, n_networks: int = 1, extra_bytes: float = 0.0) -> None:
    """Refuse, before allocating, a batch whose synapses (and ``extra_bytes``) would not fit in memory."""
    need = n_networks * expected_synapses(network) * BYTES_PER_SYNAPSE + extra_bytes
    limit = memory_limit_bytes()
    if need > limit:
        sizes = ", ".join(f"{p.name} {p.size}" for p in network.populations)
        raise ConfigError(f"network ({sizes}; {n_networks} x {expected_synapses(network):.3g} synapses expected) "
                          f"needs about {need / 2**30:.3g} GiB; allowed: at most {limit / 2**30:.3g} GiB "
                          "(80 % of the available memory, or SCPG_MEMORY_LIMIT_GB)")


def receptor_sign(receptor: Receptor) -> int:
    return 1 if receptor is Receptor.EXCITATORY else -1
