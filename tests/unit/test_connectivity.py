"""Connection draws: independent Bernoulli trials per pair, sparse, and refused before memory runs out."""

from pathlib import Path

import numpy as np
import pytest

from scpg.cli import main
from scpg.errors import ConfigError
from scpg.instantiation import bernoulli_pairs, build_connections
from scpg.model import paper_network
from scpg.model.connectivity import expected_synapses


@pytest.mark.parametrize("p", [0.05, 0.25, 0.75])
def test_every_pair_is_an_independent_trial_of_probability_p(p):
    """Over 3000 draws of a 20 x 30 projection each pair's frequency is Binomial(3000, p)/3000:
    its sd is sqrt(p(1-p)/3000) <= 0.0092, so every pair lies within 5 sd of p, and the mean over
    600 pairs within 5 sd / sqrt(600)."""
    counts = np.zeros((20, 30))
    for s in range(3000):
        pre, post = bernoulli_pairs(np.random.default_rng(s), 20, 30, p)
        assert np.all(np.diff(pre.astype(np.int64) * 30 + post) > 0)  # distinct pairs, row-major
        counts[pre, post] += 1
    f = counts / 3000
    sd = np.sqrt(p * (1 - p) / 3000)
    assert np.all(np.abs(f - p) < 5 * sd)
    assert abs(f.mean() - p) < 5 * sd / np.sqrt(600)
    # Rows are independent of each other: no correlation between the counts of two rows.
    assert abs(np.corrcoef(counts[0], counts[1])[0, 1]) < 0.5


def test_the_pairs_are_the_cumulated_geometric_gaps_of_the_seed():
    """The pairs are the positions ``cumsum(gaps) - 1`` below n_pre * n_post, gaps geometric(p) drawn from
    the generator in order: what any faster drawing must keep."""
    for n_pre, n_post, p, seed in [(20, 30, 0.25, 1), (100, 100, 0.75, 2), (3, 1000, 0.01, 3), (400, 50, 0.5, 4)]:
        gaps = np.random.default_rng(seed).geometric(p, size=2 * n_pre * n_post)
        flat = np.cumsum(gaps) - 1
        flat = flat[flat < n_pre * n_post]
        pre, post = bernoulli_pairs(np.random.default_rng(seed), n_pre, n_post, p)
        assert pre.dtype == np.int32 and post.dtype == np.int32
        assert np.array_equal(pre, flat // n_post) and np.array_equal(post, flat % n_post)


def test_edge_probabilities_and_self_connections():
    rng = np.random.default_rng(0)
    assert len(bernoulli_pairs(rng, 10, 10, 0.0)[0]) == 0
    pre, post = bernoulli_pairs(rng, 7, 9, 1.0)
    assert len(pre) == 63 and pre[-1] == 6 and post[-1] == 8
    net = paper_network(n=30)
    from dataclasses import replace

    net = replace(net, projections=tuple(replace(p, allow_self_connections=False) for p in net.projections))
    for c in build_connections(net, 3):
        if c.projection.pre == c.projection.post:
            assert not np.any(c.pre == c.post)


def test_a_draw_grows_with_the_synapses_not_with_the_pairs():
    """N = 1600 per population draws 25.7 M synapses; the old dense draw needed n_pre x n_post doubles."""
    c = build_connections(paper_network(n=1600), 1)
    assert abs(c.n_synapses - expected_synapses(paper_network(n=1600))) < 6 * np.sqrt(c.n_synapses)


def test_a_network_that_cannot_fit_is_refused_before_allocating(capsys, tmp_path):
    with pytest.raises(ConfigError, match=r"needs about .* GiB; allowed: at most"):
        build_connections(paper_network(n=1_000_000), 1)
    assert main(["run", "--population-size", "1000000", "--duration-ms", "10", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "GiB" in err[0] and "1000000" in err[0]


def test_the_memory_limit_can_be_set(monkeypatch):
    monkeypatch.setenv("SCPG_MEMORY_LIMIT_GB", "0.001")
    with pytest.raises(ConfigError, match="SCPG_MEMORY_LIMIT_GB"):
        build_connections(paper_network(n=200), 1)
    monkeypatch.setenv("SCPG_MEMORY_LIMIT_GB", "lots")
    with pytest.raises(ConfigError, match="'lots' is not a number"):
        build_connections(paper_network(n=20), 1)


@pytest.mark.skipif(not Path("/proc/meminfo").exists(), reason="Linux's /proc/meminfo")
def test_the_default_memory_limit_is_four_fifths_of_what_psutil_calls_available(monkeypatch):
    import psutil

    from scpg.model.connectivity import memory_limit_bytes

    monkeypatch.delenv("SCPG_MEMORY_LIMIT_GB", raising=False)
    before = psutil.virtual_memory().available
    limit = memory_limit_bytes()
    after = psutil.virtual_memory().available
    # other processes allocate between the reads: 64 MiB of slack around psutil's two answers
    assert 0.8 * min(before, after) - 2**26 <= limit <= 0.8 * max(before, after) + 2**26
