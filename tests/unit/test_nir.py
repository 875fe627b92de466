"""The NIR export is exactly the simulated network, and reads back to it."""

import json

import numpy as np
import pytest

nir = pytest.importorskip("nir", reason="nir is not installed (pip install 'scpg[nir]')")

from scpg.backends.registry import get_backend  # noqa: E402
from scpg.cli import main  # noqa: E402
from scpg.errors import ConfigError  # noqa: E402
from scpg.instantiation import RunSeeds, build_connections  # noqa: E402
from scpg.model import paper_network  # noqa: E402
from scpg.model.network import Receptor  # noqa: E402
from scpg.neuromorphic.nir_io import from_nir, read_nir, to_nir, write_nir  # noqa: E402
from scpg.sensors import paper_protocol  # noqa: E402

NET = paper_network()


def sorted_lists(connections):
    out = []
    for c in connections:
        o = np.lexsort((c.post, c.pre))
        out.append((c.projection, c.pre[o], c.post[o], c.weight[o], c.delay[o]))
    return out


def same_connections(a, b, rtol=0.0):
    for (pa, *xa), (pb, *xb) in zip(sorted_lists(a), sorted_lists(b)):
        assert pa == pb
        assert np.array_equal(xa[0], xb[0]) and np.array_equal(xa[1], xb[1]) and np.array_equal(xa[3], xb[3])
        assert np.allclose(xa[2], xb[2], rtol=rtol, atol=0.0)


def test_split_form_round_trip_is_exact_and_simulates_the_same_spikes(tmp_path):
    conns = build_connections(NET, RunSeeds.from_seed(7).connectivity)
    write_nir(tmp_path / "cpg.nir", NET, conns)
    net, back = read_nir(tmp_path / "cpg.nir")
    assert net == NET and back.n_synapses == conns.n_synapses
    same_connections(conns, back)
    stim = paper_protocol("paper-steps")
    a = get_backend("native").run(NET, stim, 1500.0, [7])[0]
    b = get_backend("native").run(net, stim, 1500.0, [7], connections=[back])[0]
    assert np.array_equal(a.spikes.times_ms, b.spikes.times_ms) and np.array_equal(a.spikes.senders, b.spikes.senders)


def test_split_form_holds_the_cell_equations_in_nir_units():
    conns = build_connections(NET, 3)
    g = to_nir(NET, conns)
    q = NET.population("A").parameters
    a = g.nodes["A"]
    assert isinstance(a, nir.LIF) and a.tau[0] == pytest.approx(q.tau_m * 1e-3)   # seconds
    assert a.r[0] == pytest.approx(q.tau_m / q.cm)                                # MOhm
    assert a.v_leak[0] == pytest.approx(q.v_rest + q.tau_m / q.cm * q.i_offset)   # the bias folded into the leak
    assert a.v_reset[0] == q.v_reset and a.v_threshold[0] == q.v_thresh
    assert a.metadata["tau_refrac_ms"] == q.tau_refrac                           # kept, not dropped
    inh = g.nodes["A.inh"]
    assert isinstance(inh, nir.LI) and inh.tau[0] == pytest.approx(q.tau_syn_I * 1e-3) and inh.r[0] == inh.tau[0]
    assert isinstance(g.nodes["Ref"], nir.Input) and list(g.nodes["Ref"].input_type["input"]) == [50]
    delays = [n for k, n in g.nodes.items() if isinstance(n, nir.Delay)]
    assert delays and all(np.allclose(d.delay, NET.projections[0].delay * 1e-3) for d in delays)   # the preset's delay, in s
    # B -> A is inhibitory: its weights are negative and enter A's inhibitory synapse.
    k = next(k for k, p in enumerate(NET.projections) if p.label == "B->A")
    w = g.nodes[f"w{k}.B-A"].weight
    assert (w <= 0).all() and np.count_nonzero(w) == len(conns.lists[k])
    assert (f"d{k}.B-A", "A.inh") in g.edges
    assert "tau_refrac" in json.loads(g.metadata["unexpressed"])


def test_merged_form_is_one_cubalif_per_population_with_charge_kept():
    conns = build_connections(NET, 3)
    g = to_nir(NET, conns, "merged")
    a = g.nodes["A"]
    assert isinstance(a, nir.CubaLIF) and "approximation" in a.metadata
    assert a.metadata["receptor_tau_syn"] == Receptor.INHIBITORY.value        # P1 -> A, B -> A dominate
    k = next(k for k, p in enumerate(NET.projections) if p.label == "A->A" and p.receptor is Receptor.EXCITATORY)
    w = g.nodes[f"w{k}.A-A"].weight
    q = NET.population("A").parameters
    assert w.max() == pytest.approx(4.0 * q.tau_syn_E / q.tau_syn_I)       # the excitatory PSC keeps its charge
    net, back = from_nir(g)
    assert net == NET
    same_connections(conns, back, rtol=1e-12)


def test_a_foreign_graph_without_scpg_metadata_is_read_from_its_nodes():
    conns = build_connections(NET, 3)
    g = to_nir(NET, conns, "merged")
    g.metadata = {}
    net, back = from_nir(g)
    assert {p.name: p.size for p in net.populations} == {p.name: p.size for p in NET.populations}
    assert net.population("A").parameters.v_thresh == NET.population("A").parameters.v_thresh
    assert back.n_synapses == conns.n_synapses


def test_cli_export_then_import(tmp_path, capsys):
    out = tmp_path / "cpg.nir"
    assert main(["export", "--format", "nir", "--out", str(out), "--preset", "cpg-ab", "--seed", "4", "--json"]) == 0
    written = json.loads(capsys.readouterr().out)
    assert written["populations"] == {"A": 100, "B": 100} and out.is_file()
    assert main(["import", str(out), "--out", str(tmp_path / "back"), "--json"]) == 0
    read = json.loads(capsys.readouterr().out)
    assert read["synapses"] == written["synapses"] and (tmp_path / "back" / "config.toml").is_file()
    assert main(["export", "--format", "onnx", "--out", str(tmp_path / "x")]) == 2
    assert "format = 'onnx' is not allowed; allowed: 'nir'" in capsys.readouterr().err
    (tmp_path / "bad.nir").write_text("not hdf5")
    assert main(["import", str(tmp_path / "bad.nir")]) == 2
    assert "not an NIR file" in capsys.readouterr().err


def test_connections_of_another_network_are_refused():
    with pytest.raises(ConfigError, match="different network"):
        to_nir(NET, build_connections(paper_network(n=20), 1))
