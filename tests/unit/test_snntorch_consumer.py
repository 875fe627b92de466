"""The sCPG through NIR into snnTorch (an independent consumer), and the approximation behind the difference."""

import pytest

pytest.importorskip("nir", reason="nir is not installed (pip install 'scpg[nir]')")

from scpg.analysis.summary import summarize  # noqa: E402
from scpg.backends.registry import get_backend  # noqa: E402
from scpg.instantiation import build_connections  # noqa: E402
from scpg.model.presets import cpg_ab_network, paper_network  # noqa: E402
from scpg.neuromorphic.snntorch_consumer import canonical_graph, merged_receptors  # noqa: E402


def test_the_canonical_graph_is_the_form_snntorchs_importer_asserts():
    import numpy as np

    net = paper_network()
    graph, lif = canonical_graph(net, build_connections(net, 1))
    assert lif == ["A", "B", "P1", "P2"]
    for name in lif:
        node = graph.nodes[name]
        assert np.allclose(node.v_leak, 0.0) and np.allclose(node.r, node.tau_mem / 1e-4)   # its asserts
        assert np.allclose(node.w_in * 1e-4 / node.tau_syn, 1.0)                           # no threshold rescale
        assert np.allclose(1 - 1e-4 / node.tau_mem, np.exp(-1.0 / 6.0))   # its Euler decay = our exact one
    assert not any(type(n).__name__ in ("Delay", "LI") for n in graph.nodes.values())


def test_one_synaptic_time_constant_stops_the_rhythm_in_the_built_in_engine():
    """The measured cause of the consumers' difference: with the excitatory current on the inhibitory
    time constant (equal charge), CPG_AB alone falls silent (12.6 Hz with both; docs/neuromorphic.md)."""
    net = cpg_ab_network()
    both = summarize(get_backend("native").run(net, None, 3000.0, [1])[0], 300.0)
    one = summarize(get_backend("native").run(merged_receptors(net), None, 3000.0, [1])[0], 300.0)
    assert both.rhythm.healthy and both.frequency_hz > 10.0
    assert not one.rhythm.healthy and one.frequency_hz < 2.0


def test_snntorch_runs_the_exported_network_on_the_shared_ref_spikes():
    pytest.importorskip("snntorch", reason="snnTorch is not installed (pip install 'scpg[snntorch]')")
    from scpg.neuromorphic.snntorch_consumer import run_snntorch
    from scpg.sensors.schedule import constant

    r = run_snntorch(paper_network(), constant(90.0, "Hz"), 1500.0, 1)
    native = get_backend("native").run(paper_network(), constant(90.0, "Hz"), 1500.0, [1])[0]
    assert (r.spikes.population("Ref")[0] == native.spikes.population("Ref")[0]).all()   # the same input
    s = summarize(r, 300.0)
    assert s.rate_hz["A"] > 1.0 and s.rate_hz["B"] > 1.0 and s.alternation > 0.5   # it runs, A/B alternate
