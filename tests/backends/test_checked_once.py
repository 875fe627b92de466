"""A run is checked once: ``check_run`` gives a ``CheckedRun`` and the layers below it do not check again."""

import pytest

from scpg.backends.registry import get_backend
from scpg.errors import ConfigError
from scpg.model.presets import cpg_ab_network


def counting(monkeypatch, module, name):
    calls = []
    real = getattr(module, name)

    def wrapper(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapper)
    return calls


def test_a_native_batch_checks_its_memory_and_seeds_once(monkeypatch):
    import scpg.backends.base as base
    import scpg.backends.native.engine as engine

    memory = counting(monkeypatch, engine, "check_memory")
    recording = counting(monkeypatch, base, "check_recording")
    results = get_backend("native").run(cpg_ab_network(), None, 200.0, [1, 2, 3, 4, 5, 6, 7, 8])
    assert len(results) == 8
    assert len(memory) == 1 and memory[0][1] == 8        # the whole batch's synapses, once, not once per group
    assert len(recording) == 1


def test_a_replayed_run_draws_its_inputs_without_checking_again(monkeypatch):
    pytest.importorskip("brian2")
    import scpg.backends.base as base
    import scpg.instantiation as instantiation

    recording = counting(monkeypatch, base, "check_recording")
    drawn = counting(monkeypatch, instantiation, "check_recording")
    get_backend("brian2").run(cpg_ab_network(), None, 50.0, [1, 2])
    assert len(recording) == 1 and drawn == []           # check_run's check; prepare_inputs takes its steps


def test_the_one_check_still_refuses():
    with pytest.raises(ConfigError, match="seeds = \\[\\] is not allowed"):
        get_backend("native").run(cpg_ab_network(), None, 100.0, [])
    from scpg.backends.native.engine import NativeSession

    with pytest.raises(ConfigError, match="seeds = \\[\\] is not allowed"):      # a session opened directly
        NativeSession(cpg_ab_network(), [])
