"""Brian 2 runs our description: identical spikes to the built-in engine given identical draws."""

import numpy as np
import pytest

pytest.importorskip("brian2", reason="brian2 is not installed (pip install 'scpg[brian2]')")

from scpg.backends.registry import get_backend  # noqa: E402
from scpg.experiments.compare import spike_agreement  # noqa: E402
from scpg.model import paper_network  # noqa: E402
from scpg.model.presets import cpg_ab_network  # noqa: E402
from scpg.sensors import paper_protocol  # noqa: E402
from scpg.sensors.schedule import constant  # noqa: E402

NET = paper_network()


def test_full_network_identical_spikes_for_two_seconds():
    # Ref silent, then 90 Hz, then the 5 V step of the paper's protocol: every population is active.
    stim = paper_protocol("paper-steps")
    native = get_backend("native").run(NET, stim, 2000, [5])[0]
    brian = get_backend("brian2").run(NET, stim, 2000, [5])[0]
    agree = spike_agreement(native.spikes, brian.spikes)
    assert agree["identical"], agree
    assert native.spikes.count("Ref") > 1000 and native.spikes.count("P2") > 0  # input really arrived


def test_cpg_ab_identical_with_refractoriness_and_bias():
    # CPG_AB alone at 10 nA (paper-v3's A<->B, which keeps bursting there): driven cells fire back to back at
    # the refractory limit inside their bursts (15 Hz per cell on average over this 1 s, 3070 spikes), so every
    # held refractory step matters.
    net = cpg_ab_network(i_st=10.0, calibration="paper-v3")
    a = get_backend("native").run(net, None, 1000, [9])[0]
    b = get_backend("brian2").run(net, None, 1000, [9])[0]
    assert spike_agreement(a.spikes, b.spikes)["identical"]
    assert len(a.spikes.times_ms) > 2500
    t, cell = a.spikes.population("A")
    shortest = min(np.diff(np.sort(t[cell == k])).min() for k in np.unique(cell) if np.sum(cell == k) > 1)
    assert shortest == pytest.approx(6.0)   # tau_refrac 5 ms + the step that fires: the limit is reached


def test_poisson_mode_fires_at_the_stimulus_rate():
    # Brian's own PoissonGroup: 50 cells x 2 s x 120 Hz = 12000 expected spikes, sd ~110; 5 sd is 4.6 %.
    r = get_backend("brian2", input_mode="poisson").run(NET, constant(120.0, "Hz"), 2000, [1])[0]
    assert abs(r.spikes.count("Ref") - 12000) < 550
    assert r.info.get("input_mode") == "poisson"


def test_an_earlier_run_s_objects_are_gone_before_the_next_build(monkeypatch):
    """Brian suffixes a code object's name while an object of that name lives, and to Cython a suffixed name is new
    code: a process's second ``brian2-cython`` run compiled 5 extensions again (15-30 s). An earlier run's objects,
    held in reference cycles, must be collected before the next run builds its own."""
    import weakref

    from scpg.backends import brian

    real, runs, alive = brian.network_objects, [], []

    def spy(*args, **kwargs):
        objs = real(*args, **kwargs)
        alive.append(sum(ref() is not None for ref in runs))     # earlier runs' cells still alive after this build
        runs.append(weakref.ref(objs.cells))
        return objs

    monkeypatch.setattr(brian, "network_objects", spy)
    results = [get_backend("brian2").run(NET, None, 50.0, [seed])[0] for seed in (4, 5, 6)]
    assert len(runs) == 3 and alive == [0, 0, 0]
    assert all(r.spikes.count("A") + r.spikes.count("B") > 0 for r in results)


def test_a_session_chunk_s_collection_skips_the_earlier_objects_and_leaves_the_caller_s_freeze(monkeypatch):
    """``Network.run`` starts with a full ``gc.collect()``, which traversed every object of the process (about half
    of a short chunk's time). Each session chunk runs with the objects alive before it frozen, and unfrozen after;
    a caller's own frozen objects stay frozen, and the chunks' spikes are the native session's."""
    import gc

    import brian2

    seen = []
    real_run = brian2.Network.run

    def spy(self, *args, **kwargs):
        seen.append(gc.get_freeze_count())
        return real_run(self, *args, **kwargs)

    monkeypatch.setattr(brian2.Network, "run", spy)
    b2 = get_backend("brian2").open(NET, [7])
    native = get_backend("native").open(NET, [7])
    before = gc.get_freeze_count()
    for rate in (0.0, 90.0):
        assert np.array_equal(b2.advance(20, rate), native.advance(20, rate))
    assert before == 0 and len(seen) == 2 and min(seen) > 10_000 and gc.get_freeze_count() == 0
    gc.freeze()                     # a caller that froze its objects: the chunk neither adds to nor undoes its freeze
    try:
        frozen = gc.get_freeze_count()
        assert np.array_equal(b2.advance(20, 180.0), native.advance(20, 180.0))
        # (the count can only fall: a frozen object freed by its reference count leaves the permanent generation)
        assert 0 < seen[-1] <= frozen and 0 < gc.get_freeze_count() <= frozen
    finally:
        gc.unfreeze()


@pytest.mark.slow
def test_cpp_standalone_identical_times_its_phases_and_removes_its_build(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))   # where the run's own build folder goes
    monkeypatch.delenv("SCPG_BRIAN2_OPT", raising=False)      # Brian's own flags (-O3 -ffast-math), as users build
    stim = paper_protocol("paper-steps")
    native = get_backend("native").run(NET, stim, 1500, [2])[0]
    sa = get_backend("brian2-standalone").run(NET, stim, 1500, [2])[0]
    assert spike_agreement(native.spikes, sa.spikes)["identical"]
    assert not list(tmp_path.glob("scpg_brian_*"))            # read, then removed (Brian's own logs stay)
    t = sa.timings
    assert t.compile_s > 0 and 0 < t.run_s < t.total_s
    # The program's CPU time is its child process's: positive, and (one thread) no more than its wall time
    # (2 ms of getrusage's and perf_counter's granularity).
    assert 0 < t.run_cpu_s <= t.run_s + 2e-3
    # The runtime device is restored: a later runtime run still works and agrees.
    again = get_backend("brian2").run(NET, stim, 300, [2])[0]
    assert np.array_equal(again.spikes.times_ms, native.spikes.times_ms[native.spikes.times_ms <= 300])


@pytest.mark.slow
def test_streaming_session_matches_the_native_session_chunk_for_chunk():
    # Closed-loop use: uneven chunks at changing rates, as a robot controller advances the network.
    native, brian = get_backend("native").open(NET, [7]), get_backend("brian2").open(NET, [7])
    rng = np.random.default_rng(0)
    total = 0
    for _ in range(25):
        n, rate = int(rng.integers(1, 12)), float(rng.uniform(0.0, 171.0))
        a, b = native.advance(n, rate_hz=rate), brian.advance(n, rate_hz=rate)
        assert np.array_equal(a, b)
        total += int(a.sum())
    assert total > 300 and brian.t_ms == native.t_ms


@pytest.mark.robot
@pytest.mark.slow
def test_closed_loop_walk_on_brian2_is_the_native_walk():
    from scpg.robot.simulation.run import WalkConfig, walk

    a = walk(WalkConfig("biped", 0.3, seed=3))
    b = walk(WalkConfig("biped", 0.3, seed=3, backend="brian2"))
    assert np.array_equal(a.network_result.spikes.times_ms, b.network_result.spikes.times_ms)
    assert np.array_equal(a.traces["x_m"], b.traces["x_m"]) and a.traces["x_m"][-1] != 0.0


def test_the_optimisation_level_replaces_brians_and_is_restored(monkeypatch):
    """``SCPG_BRIAN2_OPT`` swaps the -O flag of Brian's C++ arguments for the block of a run, keeps the others, and is
    checked: a level it does not know names the variable, the value and the levels allowed."""
    from brian2 import prefs

    from scpg.backends.brian import brian_settings, compile_args
    from scpg.errors import ConfigError

    brians = ["-w", "-O3", "-ffast-math", "-march=native"]
    assert compile_args(brians, {"SCPG_BRIAN2_OPT": "1"}) == ["-w", "-ffast-math", "-march=native", "-O1"]
    assert compile_args(brians, {"SCPG_BRIAN2_OPT": " "}) == compile_args(brians, {}) == brians
    with pytest.raises(ConfigError, match=r"SCPG_BRIAN2_OPT = '9' is not allowed; allowed: '0', '1', '2', '3'"):
        compile_args(brians, {"SCPG_BRIAN2_OPT": "9"})
    before = list(prefs.codegen.cpp.extra_compile_args_gcc), prefs.codegen.runtime.cython.cache_dir
    monkeypatch.setenv("SCPG_BRIAN2_OPT", "2")
    with brian_settings("cython"):
        inside = list(prefs.codegen.cpp.extra_compile_args_gcc)
        cache = prefs.codegen.runtime.cython.cache_dir      # Brian's cache does not key on the flags: one of its own
    assert "-O2" in inside and not [a for a in inside if a.startswith("-O") and a != "-O2"]
    assert cache.endswith("brian_extensions-O2")
    assert (list(prefs.codegen.cpp.extra_compile_args_gcc), prefs.codegen.runtime.cython.cache_dir) == before
