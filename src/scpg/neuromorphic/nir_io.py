"""The sCPG as an NIR graph (Neuromorphic Intermediate Representation, the ``nir`` package), and back.

The exported graph is exactly the simulated network: the connection lists drawn from the
seed become the weight matrices. Two forms (``receptors``):

``split`` (default, exact in continuous time)
    Each LIF population ``X`` is an ``nir.LIF`` membrane, ``tau_m dV/dt = (v_leak - V) + R I``
    with ``R = tau_m / cm`` and ``v_leak = v_rest + R i_offset`` (the bias current folded into
    the leak), fed by one ``nir.LI`` node per receptor it receives, ``X.exc`` and ``X.inh``:
    ``tau_syn dI/dt = -I + tau_syn S``, a leaky integrator whose state is that receptor's
    synaptic current (nA; a spike through weight ``w`` makes it jump by ``w``). NIR's
    ``CubaLIF`` has one synaptic time constant, and our cells have two (5 and 8.75 ms).
``merged`` (one ``nir.CubaLIF`` per population, what most NIR consumers read)
    ``tau_syn`` is that of the receptor carrying most of the population's input charge
    (``sum |w|`` over its synapses); the other receptor's weights are scaled by
    ``tau_other / tau_syn`` so each PSC keeps its charge. An approximation, stated in the
    node's metadata.

Every projection is ``pre -> w<k>.<pre>-<post>`` (``nir.Linear``, weights in nA, negative for
inhibition) ``-> d<k>.<pre>-<post>`` (``nir.Delay``) ``->`` the receptor's node (one
Linear/Delay pair per distinct delay). The sensor population is the graph's ``nir.Input``
``Ref``; every LIF population has an ``nir.Output`` ``out.<X>``.

Units: time in s (``nir`` convention), voltage mV, current nA, resistance MOhm (mV/nA).
What NIR cannot express is kept in metadata, never dropped (:data:`UNEXPRESSED`): the
refractory period, the Poisson source and the sensor mapping, the initial-voltage rule,
the time step and delay rounding, and the whole description (``network``, TOML-ready JSON)
so that :func:`from_nir` gives back the same network and connections.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from scpg import __version__
from scpg.errors import ConfigError, check_choice, check_input_file
from scpg.model.connectivity import ConnectionList, Connections
from scpg.model.io import network_from_dict, network_to_dict
from scpg.model.network import CellType, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters
from scpg.neuromorphic.exporters import ExporterSpec
from scpg.records import to_json

RECEPTOR_FORMS = ("split", "merged")
#: The format as ``scpg export --format nir`` knows it (registered by the ``scpg.exporters`` entry point).
EXPORTER = ExporterSpec("nir", __name__, "write_nir", "read_nir", ".nir", extra="nir",
                        options={"receptors": RECEPTOR_FORMS},
                        says="Neuromorphic Intermediate Representation graph (HDF5; nir >= 1.0)")
S_PER_MS = 1e-3
#: What an ``IF_curr_exp`` network holds that NIR's node types cannot, and where it goes instead.
UNEXPRESSED = {
    "tau_refrac": "the refractory period (NIR's LIF/CubaLIF have none): node metadata 'tau_refrac_ms'",
    "poisson_source": "the Poisson sensor population (NIR has no random source): the Input node 'Ref' and its "
                      "metadata; drive it with spike trains",
    "sensor_mapping": "the FSR voltage-to-rate map: graph metadata 'sensor' (the stimulus is not part of the graph)",
    "initial_voltage": "the initial-voltage rule (uniform in [v_reset, v_thresh) from the seed): graph metadata",
    "dt_and_rounding": "the time step and the rounding of delays to whole steps: graph metadata 'dt_ms'",
    "two_receptors": "two synaptic time constants per cell: one LI node per receptor (split) or one CubaLIF whose "
                     "tau_syn is the dominant receptor's (merged, an approximation)",
}


def _nir():
    try:
        import nir
    except ImportError:
        raise ConfigError("the NIR export needs the nir package; install it with: pip install 'scpg[nir]'") from None
    return nir


def _full(n: int, value: float) -> np.ndarray:
    return np.full(n, float(value))


def dominant_receptor(network: Network, connections: Connections, post: str) -> Receptor | None:
    """The receptor that carries most input charge (sum of |w| over synapses) into population ``post``."""
    charge = {r: 0.0 for r in Receptor}
    for c in connections:
        if c.projection.post == post and len(c):
            charge[c.projection.receptor] += float(np.sum(np.abs(c.weight)))
    best = max(charge, key=charge.get)
    return best if charge[best] > 0 else None


def to_nir(network: Network, connections: Connections, receptors: str = "split"):
    """The NIR graph of ``network`` with the synapses ``connections`` (see the module docstring)."""
    nir = _nir()
    check_choice("receptors", receptors, list(RECEPTOR_FORMS))
    shape = lambda n: ([(p.name, p.size) for p in n.populations],  # noqa: E731
                       [(p.pre, p.post, p.receptor) for p in n.projections])
    if shape(connections.network) != shape(network) or len(connections.lists) != len(network.projections):
        raise ConfigError("connections were drawn for a different network (populations or projections differ)")
    nodes, edges = {}, []
    lif = [p for p in network.populations if not p.is_source]
    used = {p.name: {c.projection.receptor for c in connections if c.projection.post == p.name and len(c)}
            for p in lif}
    tau_of = {}
    for pop in lif:
        q, n = pop.lif, pop.size
        r_m = q.tau_m / q.cm
        meta = {"scpg_population": pop.name, "cell_type": CellType.IF_CURR_EXP.value,
                "parameters": json.dumps(to_json(q)), "tau_refrac_ms": q.tau_refrac,
                "v_rest_mv": q.v_rest, "i_offset_na": q.i_offset}
        common = dict(r=_full(n, r_m), v_leak=_full(n, q.v_rest + r_m * q.i_offset),
                      v_threshold=_full(n, q.v_thresh), v_reset=_full(n, q.v_reset))
        if receptors == "split":
            nodes[pop.name] = nir.LIF(tau=_full(n, q.tau_m * S_PER_MS), **common, metadata=meta)
            for rec in sorted(used[pop.name], key=lambda r: r.value):
                tau = (q.tau_syn_E if rec is Receptor.EXCITATORY else q.tau_syn_I) * S_PER_MS
                key = f"{pop.name}.{'exc' if rec is Receptor.EXCITATORY else 'inh'}"
                nodes[key] = nir.LI(tau=_full(n, tau), r=_full(n, tau), v_leak=_full(n, 0.0),
                                    metadata={"scpg_synapse_of": pop.name, "receptor": rec.value})
                edges.append((key, pop.name))
        else:
            dom = dominant_receptor(network, connections, pop.name) or Receptor.INHIBITORY
            tau = q.tau_syn_E if dom is Receptor.EXCITATORY else q.tau_syn_I
            tau_of[pop.name] = {Receptor.EXCITATORY: q.tau_syn_E, Receptor.INHIBITORY: q.tau_syn_I}, tau
            meta.update(receptor_tau_syn=dom.value,
                        approximation=f"one synaptic time constant ({tau:g} ms, the {dom.value} receptor's); the "
                                      "other receptor's weights scaled by tau_other / tau_syn (equal charge)")
            nodes[pop.name] = nir.CubaLIF(tau_syn=_full(n, tau * S_PER_MS), tau_mem=_full(n, q.tau_m * S_PER_MS),
                                          w_in=_full(n, tau * S_PER_MS), **common, metadata=meta)
        nodes[f"out.{pop.name}"] = nir.Output(output_type={"output": np.array([n])})
        edges.append((pop.name, f"out.{pop.name}"))
    for pop in network.populations:
        if pop.is_source:
            nodes[pop.name] = nir.Input(input_type={"input": np.array([pop.size])},
                                        metadata={"scpg_population": pop.name,
                                                  "cell_type": CellType.SPIKE_SOURCE_POISSON.value,
                                                  "note": UNEXPRESSED["poisson_source"]})
    for k, c in enumerate(connections):
        proj = c.projection
        if not len(c):
            continue
        n_pre, n_post = network.population(proj.pre).size, network.population(proj.post).size
        sign = 1.0 if proj.receptor is Receptor.EXCITATORY else -1.0
        scale = 1.0
        if receptors == "merged":
            taus, tau = tau_of[proj.post]
            scale = taus[proj.receptor] / tau
        for delay in np.unique(c.delay):
            sel = c.delay == delay
            w = np.zeros((n_post, n_pre))
            np.add.at(w, (c.post[sel], c.pre[sel]), sign * scale * c.weight[sel])
            tag = f"{k}.{proj.pre}-{proj.post}" + ("" if len(np.unique(c.delay)) == 1 else f".{delay:g}ms")
            meta = {"projection": k, "label": proj.label, "receptor": proj.receptor.value, "delay_ms": float(delay),
                    "weight_scale": scale}
            nodes[f"w{tag}"] = nir.Linear(weight=w, metadata=meta)
            nodes[f"d{tag}"] = nir.Delay(delay=_full(n_post, delay * S_PER_MS), metadata=meta)
            target = proj.post if receptors == "merged" else \
                f"{proj.post}.{'exc' if proj.receptor is Receptor.EXCITATORY else 'inh'}"
            edges += [(proj.pre, f"w{tag}"), (f"w{tag}", f"d{tag}"), (f"d{tag}", target)]
    meta = {"generator": f"scpg {__version__}", "network": json.dumps(network_to_dict(network)),
            "seed": int(connections.seed), "dt_ms": network.dt, "receptors": receptors,
            "time_unit": "s", "voltage_unit": "mV", "current_unit": "nA", "resistance_unit": "MOhm",
            "initial_voltage": network.initial_voltage.value,
            "sensor_population": network.sensor_population or "",
            "unexpressed": json.dumps(UNEXPRESSED)}
    # NIR's type inference starts from Input nodes: a network without a source (CPG_AB alone) has none.
    has_input = any(p.is_source for p in network.populations)
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata=meta, type_check=has_input)


def from_nir(graph) -> tuple[Network, Connections]:
    """The network and connections of an NIR graph written by :func:`to_nir` (exact), or of another
    graph of LIF/CubaLIF populations and Linear edges (parameters derived where NIR has them)."""
    meta = dict(graph.metadata or {})
    if "network" in meta:
        return _from_nir(graph, meta, network_from_dict(json.loads(_text(meta["network"]))))
    try:
        return _from_nir(graph, meta, _network_from_nodes(graph, _nir()))
    except ConfigError as err:             # read from the nodes alone: say why, not only what did not fit
        raise ConfigError(f"{err} (the graph has no 'network' metadata, which scpg export writes: read from its "
                          "nodes alone; another tool may have dropped the metadata)") from None


def _from_nir(graph, meta: dict, network: Network) -> tuple[Network, Connections]:
    nir = _nir()
    seed = int(meta.get("seed", 0))
    lists = {k: ([], [], [], []) for k in range(len(network.projections))}
    for name, node in graph.nodes.items():
        if not isinstance(node, nir.Linear):
            continue
        m = dict(node.metadata or {})
        k = int(m["projection"]) if "projection" in m else _projection_index(graph, name, network)
        scale = float(m.get("weight_scale", 1.0))
        delay = float(m.get("delay_ms", network.projections[k].delay))
        post, pre = np.nonzero(node.weight)
        order = np.lexsort((post, pre))
        lists[k][0].append(pre[order])
        lists[k][1].append(post[order])
        lists[k][2].append(np.abs(node.weight[post[order], pre[order]]) / scale)
        lists[k][3].append(np.full(len(order), delay))
    out = []
    for k, proj in enumerate(network.projections):
        pre, post, w, d = (np.concatenate(x) if x else np.zeros(0) for x in lists[k])
        order = np.lexsort((post, pre))
        out.append(ConnectionList(proj, pre[order].astype(np.int32), post[order].astype(np.int32),
                                  w[order].astype(np.float64), d[order].astype(np.float64)))
    return network, Connections(network, seed, tuple(out)).checked("NIR graph")


def _text(x) -> str:
    return x.decode() if isinstance(x, bytes) else str(x)


def _projection_index(graph, linear: str, network: Network) -> int:
    pre = next(a for a, b in graph.edges if b == linear)
    target = next(b for a, b in graph.edges if a == linear)
    while target not in network.population_names:
        target = next(b for a, b in graph.edges if a == target)
    for k, p in enumerate(network.projections):
        if p.pre == pre and p.post == target:
            return k
    raise ConfigError(f"NIR node {linear!r}: no projection {pre!r} -> {target!r}")


def _network_from_nodes(graph, nir) -> Network:
    """A description from the nodes alone: LIF/CubaLIF populations, Input sources, Linear projections."""
    pops, projs = [], []
    for name, node in graph.nodes.items():
        if isinstance(node, (nir.LIF, nir.CubaLIF)):
            tau = node.tau if isinstance(node, nir.LIF) else node.tau_mem
            tau_m, r_m = float(np.mean(tau)) / S_PER_MS, float(np.mean(node.r))
            if not (math.isfinite(r_m) and r_m > 0.0):
                raise ConfigError(f"NIR node {name!r}: r = {r_m!r}; allowed: a finite membrane resistance > 0 "
                                  "(cm = tau / r)")
            syn = float(np.mean(node.tau_syn)) / S_PER_MS if isinstance(node, nir.CubaLIF) else 5.0
            q = LIFParameters(v_rest=float(np.mean(node.v_leak)), v_reset=float(np.mean(node.v_reset)),
                              v_thresh=float(np.mean(node.v_threshold)), tau_m=tau_m, cm=tau_m / r_m,
                              tau_syn_E=syn, tau_syn_I=syn, tau_refrac=0.0, i_offset=0.0)
            pops.append(Population(name, int(node.v_threshold.size), CellType.IF_CURR_EXP, q))
        elif isinstance(node, nir.Input):
            size = int(np.prod(list(node.input_type.values())[0]))
            pops.append(Population(name, size, CellType.SPIKE_SOURCE_POISSON))
    names = {p.name for p in pops}
    for name, node in graph.nodes.items():
        if isinstance(node, nir.Linear):
            pre = next(a for a, b in graph.edges if b == name)
            target = next(b for a, b in graph.edges if a == name)
            while target not in names:
                target = next(b for a, b in graph.edges if a == target)
            w = node.weight[node.weight != 0]
            receptor = Receptor.EXCITATORY if (w >= 0).all() else Receptor.INHIBITORY
            projs.append(Projection(pre, target, float(np.count_nonzero(node.weight)) / node.weight.size,
                                    float(np.mean(np.abs(w))) if len(w) else 0.0, receptor))
    sources = [p.name for p in pops if p.is_source]
    return Network(tuple(pops), tuple(projs), sensor_population=sources[0] if sources else None, name="nir")


def write_nir(path: str | Path, network: Network, connections: Connections, receptors: str = "split") -> Path:
    """Write the graph as an NIR (HDF5) file.

    HDF5 builds the file in memory and Python writes it out: a full disk or a file-size limit is then
    an ``OSError`` (HDF5 writing to a file itself crashes the process on ``EFBIG``).
    """
    import io

    nir = _nir()
    path = Path(path)
    buffer = io.BytesIO()
    nir.write(buffer, to_nir(network, connections, receptors))
    path.write_bytes(buffer.getvalue())
    return path


#: NIR node types an sCPG graph is made of (what :func:`to_nir` writes; others are refused by name).
NODE_TYPES = ("Input", "Output", "LIF", "CubaLIF", "LI", "Linear", "Delay")
#: Most values one NIR file may declare, over all its arrays (checked before any is read).
MAX_DECLARED_VALUES = 50_000_000


def check_file(path: Path) -> None:
    """Refuse, before reading any array, an NIR file whose node types scpg does not map or whose declared
    arrays would not fit (:data:`MAX_DECLARED_VALUES`, and the memory limit)."""
    import h5py

    from scpg.model.connectivity import memory_limit_bytes

    try:
        with h5py.File(path, "r") as f:
            nodes = f["node"]["nodes"]
            declared = 0

            def visit(name, obj):
                nonlocal declared
                if isinstance(obj, h5py.Dataset):
                    declared += int(np.prod(obj.shape, dtype=np.float64)) if obj.shape else 1

            f["node"].visititems(visit)
            for name in nodes:
                kind = nodes[name]["type"][()] if "type" in nodes[name] else None
                kind = _text(kind) if kind is not None else None
                if kind not in NODE_TYPES:
                    raise ConfigError(f"{path}: NIR node {name!r} is a {kind or 'node without a type'}; allowed: "
                                      f"{', '.join(NODE_TYPES)} (the sCPG's populations, synapses and delays)")
    except (OSError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise ConfigError(f"{path}: not an NIR file ({type(err).__name__}: {err})") from None
    limit = min(MAX_DECLARED_VALUES, memory_limit_bytes() // 8)
    if declared > limit:
        raise ConfigError(f"{path}: its arrays declare {declared:.3g} values; allowed: at most {limit:.3g} "
                          "(MAX_DECLARED_VALUES, and the memory limit)")


def check_graph(graph, path: Path) -> None:
    """Refuse non-finite parameters, and edges that lead from a Linear node nowhere or round in a circle."""
    for name, node in graph.nodes.items():
        for field, value in vars(node).items():
            if field in ("metadata", "input_type", "output_type"):
                continue
            arr = np.asarray(value)
            if arr.dtype.kind in "fiu" and not np.all(np.isfinite(arr)):
                raise ConfigError(f"{path}: NIR node {name!r} has a non-finite {field}; allowed: finite values")
    out_of = {}
    for a, b in graph.edges:
        if a not in graph.nodes or b not in graph.nodes:
            raise ConfigError(f"{path}: NIR edge {a!r} -> {b!r} names a node the graph lacks")
        out_of.setdefault(a, []).append(b)
    neurons = {n for n, node in graph.nodes.items() if type(node).__name__ in ("LIF", "CubaLIF", "Input", "Output")}
    for name, node in graph.nodes.items():
        if type(node).__name__ != "Linear":
            continue
        if not any(b == name for _, b in graph.edges) or name not in out_of:
            raise ConfigError(f"{path}: NIR node {name!r} (Linear) is not between two populations")
        seen, target = {name}, out_of[name][0]
        while target not in neurons:          # through Delay and LI nodes to a population, never round a circle
            if target in seen or target not in out_of:
                raise ConfigError(f"{path}: NIR node {name!r} leads to {'a circle' if target in seen else target!r} "
                                  "without reaching a population; allowed: Linear -> [Delay] -> [LI] -> LIF/CubaLIF")
            seen.add(target)
            target = out_of[target][0]


def read_nir(path: str | Path) -> tuple[Network, Connections]:
    """Read an NIR file back into a network and its connections, after checking it (:func:`check_file`,
    :func:`check_graph`): a hostile file is one ConfigError, never a hang or an allocation it cannot hold."""
    nir = _nir()
    path = Path(path)
    check_input_file("nir file", path)
    check_file(path)
    try:
        graph = nir.read(str(path), type_check=False)
    except (OSError, KeyError, ValueError, TypeError, AttributeError) as err:
        raise ConfigError(f"{path}: not an NIR file ({type(err).__name__}: {err})") from None
    check_graph(graph, path)
    try:
        return from_nir(graph)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    except (KeyError, ValueError, TypeError, IndexError, AttributeError, StopIteration, json.JSONDecodeError) as err:
        raise ConfigError(f"{path}: not an sCPG NIR graph ({type(err).__name__}: {err})") from None
