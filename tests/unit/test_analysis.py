"""Measurements on synthetic spike trains of known burst frequency."""

import numpy as np
import pytest

from scpg.analysis import (
    alternation_index,
    burst_frequency_hz,
    detect_bursts,
    instantaneous_frequency,
    mean_rate_hz,
    population_rate,
    spectral_peak_hz,
    windowed_frequency,
)

N = 100


def bursting_population(freq_hz, duration_ms, phase_ms=0.0, width_ms=8.0, frac=0.6, noise_hz=0.0, seed=0):
    """Spike times of N cells: every 1000/freq ms, frac*N spikes spread over width_ms; plus Poisson noise."""
    rng = np.random.default_rng(seed)
    times = []
    for t0 in np.arange(phase_ms, duration_ms - width_ms, 1000.0 / freq_hz):
        times.append(t0 + rng.uniform(0, width_ms, int(frac * N)))
    if noise_hz:
        times.append(rng.uniform(0, duration_ms, rng.poisson(noise_hz * N * duration_ms / 1000)))
    return np.sort(np.concatenate(times))


@pytest.mark.parametrize("freq", [2.0, 5.8, 12.0, 25.0])
def test_burst_frequency_of_known_train(freq):
    t = bursting_population(freq, 10_000)
    b = detect_bursts(t, N, 10_000)
    # Exactly floor-count of bursts in the window; bursts/s within one burst per 10 s.
    assert burst_frequency_hz(b, 0, 10_000) == pytest.approx(freq, abs=0.1 + 1e-9)


def test_background_noise_does_not_create_bursts():
    t = bursting_population(5.0, 10_000, noise_hz=3.0, seed=2)  # 3 Hz per cell background
    b = detect_bursts(t, N, 10_000)
    assert len(b) == 50


def test_silence_and_tonic_firing_have_no_rhythm():
    assert len(detect_bursts(np.zeros(0), N, 1000)) == 0
    tonic = np.sort(np.random.default_rng(1).uniform(0, 5000, 40 * N * 5))  # 40 Hz per cell, no rhythm
    assert len(detect_bursts(tonic, N, 5000)) <= 1  # at most one long "burst"


def test_alternation_index_separates_antiphase_from_inphase():
    a = detect_bursts(bursting_population(6, 5000), N, 5000)
    b_anti = detect_bursts(bursting_population(6, 5000, phase_ms=1000 / 12), N, 5000)
    b_in = detect_bursts(bursting_population(6, 5000, seed=5), N, 5000)
    assert alternation_index(a, b_anti) == 1.0
    assert alternation_index(a, b_in) == 0.0
    assert np.isnan(alternation_index(detect_bursts(np.zeros(0), N, 10), detect_bursts(np.zeros(0), N, 10)))


def test_spectral_peak_and_population_rate():
    t = bursting_population(8.0, 8000, phase_ms=50)  # no burst within 3 sigma of either edge
    _, rate = population_rate(t, N, 8192, 1.0, 5.0)
    assert spectral_peak_hz(rate) == pytest.approx(8.0, abs=0.3)  # Welch resolution 0.24 Hz
    assert np.isnan(spectral_peak_hz(np.zeros(1000)))
    # The rate integrates back to the spike count (Gaussian smoothing conserves mass away from the edges).
    assert rate.sum() * 1e-3 * N == pytest.approx(len(t), rel=1e-3)
    assert mean_rate_hz(t, N, 8192) == pytest.approx(len(t) / N / 8.192)


def test_time_resolved_frequency_follows_a_change():
    t = np.concatenate([bursting_population(5, 3000), 3000 + bursting_population(15, 3000)])
    b = detect_bursts(t, N, 6000)
    tc, f = windowed_frequency(b.onsets_ms, 6000, 1000, 100)
    assert np.all(np.abs(f[tc < 2400] - 5) <= 1) and np.all(np.abs(f[tc > 3600] - 15) <= 1)
    ti, fi = instantaneous_frequency(b.onsets_ms)
    # Onsets are the first spike of each burst: jitter below one ms of 200 ms (66 ms) intervals.
    assert fi[ti < 2900] == pytest.approx(5.0, rel=0.01) and fi[ti > 3100] == pytest.approx(15.0, rel=0.03)


def test_interval_frequency_of_coincident_onsets_is_nan_not_a_crash():
    import math

    from scpg.analysis.bursts import interval_frequency_hz

    assert math.isnan(interval_frequency_hz(np.array([120.0, 120.0]), 0.0, 500.0))
    assert interval_frequency_hz(np.array([100.0, 200.0, 300.0]), 0.0, 500.0) == pytest.approx(10.0)


def test_rhythm_health_passes_an_antiphase_rhythm():
    from scpg.analysis.bursts import rhythm_health

    a = detect_bursts(bursting_population(6, 5000), N, 5000)
    b = detect_bursts(bursting_population(6, 5000, phase_ms=1000 / 12), N, 5000)
    h = rhythm_health(a, b, 300.0, 5000.0)
    assert h.healthy and h.alternation == 1.0 and not h.tonic and not h.silent
    # A switch every 1000/12 ms, and the edges of the window are at most one period away.
    assert h.longest_gap_ms <= 1000 / 6 + 10


def test_rhythm_health_catches_a_lock_up_that_alternation_misses():
    """The lock-up of a fragile preset: A and B alternate for 2 s, then B fires tonically and A is
    silent. The bursts before the lock alternate, so the alternation index stays above 0.9."""
    from scpg.analysis.bursts import rhythm_health

    rng = np.random.default_rng(3)
    a_t = bursting_population(6, 2000)
    b_t = np.concatenate([bursting_population(6, 2000, phase_ms=1000 / 12),
                          np.sort(rng.uniform(2000, 6000, 40 * N * 4))])  # 40 Hz per cell from 2 s on
    a, b = detect_bursts(a_t, N, 6000), detect_bursts(np.sort(b_t), N, 6000)
    assert alternation_index(a, b) >= 0.9
    h = rhythm_health(a, b, 300.0, 6000.0)
    assert not h.healthy
    assert h.tonic == ("B",) and h.longest_burst_ms["B"] > 3000
    assert h.longest_gap_ms > 3000


def test_rhythm_health_catches_a_rhythm_that_stops_and_a_silent_half_centre():
    from scpg.analysis.bursts import rhythm_health

    a = detect_bursts(bursting_population(6, 2000), N, 6000)
    b = detect_bursts(bursting_population(6, 2000, phase_ms=1000 / 12), N, 6000)
    stopped = rhythm_health(a, b, 300.0, 6000.0)
    assert not stopped.healthy and stopped.longest_gap_ms >= 3900 and not stopped.tonic
    none = detect_bursts(np.zeros(0), N, 6000)
    alone = rhythm_health(detect_bursts(bursting_population(6, 6000), N, 6000), none, 300.0, 6000.0)
    assert not alone.healthy and alone.silent == ("B",)


def test_the_start_up_ends_where_a_and_b_begin_to_alternate():
    from scpg.analysis.bursts import Bursts
    from scpg.analysis.summary import startup_ms

    def bursts(onsets):
        on = np.asarray(onsets, float)
        return Bursts(on, on + 10.0, np.full(len(on), 20))

    # A bursts three times in a row first (random initial V), then A, B, A, B ... from 60 ms on
    a = bursts([5.0, 20.0, 60.0, 140.0, 220.0, 300.0])
    b = bursts([100.0, 180.0, 260.0])
    assert startup_ms(a, b) == 60.0
    assert startup_ms(bursts([0.0, 80.0, 160.0]), bursts([])) != startup_ms(a, b)   # never alternates: NaN
    assert np.isnan(startup_ms(bursts([0.0, 80.0, 160.0]), bursts([])))


def test_switch_frequency_counts_clean_alternations_only():
    from scpg.analysis.bursts import Bursts, switch_frequency_hz

    def bursts(onsets, length=10.0):
        on = np.asarray(onsets, float)
        return Bursts(on, on + length, np.full(len(on), 20))

    a, b = bursts(np.arange(0, 1000, 100)), bursts(np.arange(50, 1000, 100))     # A, B, A, B: 20 bursts in 1 s
    assert switch_frequency_hz(a, b, 0.0, 1000.0) == pytest.approx(19.0)
    same = bursts(np.arange(2, 1000, 100))                                        # B 2 ms after A: in phase
    assert switch_frequency_hz(a, same, 0.0, 1000.0) == 0.0
    assert switch_frequency_hz(a, bursts([]), 0.0, 1000.0) == 0.0


@pytest.mark.parametrize("sigma", [0.5, 1.0, 2.0, 5.0, 7.5])
def test_gaussian_smoothing_equals_scipy_bit_for_bit(sigma):
    """The numpy smoothing that replaced SciPy's on the run path must give the same bits (burst edges are
    threshold crossings of it): random spike-count signals of many lengths, scaled as rates."""
    from scipy.ndimage import gaussian_filter1d

    from scpg.analysis.rates import gaussian_smooth

    rng = np.random.default_rng(7)
    for _ in range(40):
        x = rng.poisson(rng.uniform(0.01, 3.0), int(rng.integers(1, 6000))) * rng.uniform(1.0, 1000.0)
        assert np.array_equal(gaussian_smooth(x, sigma), gaussian_filter1d(x, sigma, mode="constant"))


def test_welch_psd_equals_scipy_and_finds_the_same_peak():
    """Same frequencies, power within 1e-12 of the peak (numpy's FFT, not SciPy's), same argmax in band."""
    from scipy.signal import welch

    from scpg.analysis.rates import gaussian_smooth, welch_psd

    rng = np.random.default_rng(3)
    for n in (16, 100, 4095, 4096, 5000, 20000):
        t = np.arange(n)
        x = gaussian_smooth(rng.poisson(1.0 + np.sin(2 * np.pi * rng.uniform(2, 20) * t / 1e3) ** 2, n) * 20.0, 5.0)
        x = x - x.mean()
        nper = min(n, 4096)
        f_ref, p_ref = welch(x, fs=1e3, nperseg=nper, detrend="constant")
        f, p = welch_psd(x, 1e3, nper)
        assert np.array_equal(f, f_ref)
        assert np.max(np.abs(p - p_ref)) <= 1e-12 * np.max(p_ref)
        band = (f >= 0.5) & (f <= 100.0)
        assert np.argmax(p[band]) == np.argmax(p_ref[band])


def test_burst_detection_equals_the_loop_it_replaced():
    """Runs kept when they reach on_hz and merged across gaps < merge_ms, now with array operations:
    the same onsets, offsets and counts as the loop over runs (the reference below) on random trains."""
    from scpg.analysis.bursts import BurstParameters, detect_bursts
    from scpg.analysis.rates import population_rate

    def reference(times, n_cells, duration, p):
        times = np.sort(times)
        _, rate = population_rate(times, n_cells, duration, 1.0, p.sigma_ms)
        on, off = rate >= p.on_hz, rate >= p.off_hz
        if not on.any():
            return np.zeros(0), np.zeros(0)
        edges = np.diff(np.concatenate([[0], off.astype(np.int8), [0]]))
        runs = [(a, b) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)) if on[a:b].any()]
        merged = [list(runs[0])]
        for a, b in runs[1:]:
            if a - merged[-1][1] < p.merge_ms:
                merged[-1][1] = b
            else:
                merged.append([a, b])
        return np.array([m[0] for m in merged], float), np.array([m[1] for m in merged], float)

    rng = np.random.default_rng(11)
    p = BurstParameters()
    for _ in range(60):
        n, duration = int(rng.integers(5, 60)), 3000.0
        centres = np.sort(rng.uniform(0, duration, int(rng.integers(1, 40))))
        times = np.concatenate([c + rng.exponential(rng.uniform(2, 30), int(rng.integers(1, 8 * n))) for c in centres])
        times = np.clip(times, 0.0, duration)
        got = detect_bursts(times, n, duration, p)
        on_ref, off_ref = reference(times, n, duration, p)
        counts = np.searchsorted(np.sort(times), off_ref, "right") - np.searchsorted(np.sort(times), on_ref, "left")
        ok = counts >= max(1, p.min_fraction * n)
        assert np.array_equal(got.offsets_ms, off_ref[ok]) and np.array_equal(got.spike_counts, counts[ok])
        assert len(got.onsets_ms) == ok.sum()


def _same_bursts(a, b) -> bool:
    return (np.array_equal(a.onsets_ms, b.onsets_ms) and np.array_equal(a.offsets_ms, b.offsets_ms)
            and np.array_equal(a.spike_counts, b.spike_counts))


def test_compiled_burst_detection_gives_the_numpy_bursts_exactly():
    """The compiled detector (a study's measuring) must find the very bursts of the numpy one, edge for edge
    and spike for spike: on engine runs of CPG_AB and of the paper's network (every population, sensor
    on and off), and on random unsorted trains with random settings (smoothing off included)."""
    from scpg.analysis.bursts import BurstParameters, detect_bursts_numpy
    from scpg.backends.native import NativeBackend
    from scpg.model.presets import cpg_ab_network, preset
    from scpg.sensors.schedule import constant

    checked = 0
    for net, volts in ((cpg_ab_network(n=20), 0.0), (preset("paper"), 0.0), (preset("paper"), 5.0)):
        for r in NativeBackend().run(net, constant(volts), 1500.0, list(range(6))):
            for name in r.spikes.slices:
                t = r.spikes.population(name)[0]
                for p in (BurstParameters(), BurstParameters(sigma_ms=0.0, merge_ms=4.0, min_fraction=0.4)):
                    a = detect_bursts(t, r.spikes.size(name), 1500.0, p)
                    assert _same_bursts(a, detect_bursts_numpy(t, r.spikes.size(name), 1500.0, p))
                    checked += len(a)
    assert checked > 500       # bursts, not empty results, were compared
    rng = np.random.default_rng(11)
    for _ in range(300):
        t = np.round(rng.uniform(0.0, 800.0, int(rng.integers(0, 300))), 1)   # unsorted, on the 0.1 ms grid
        on = float(rng.uniform(1.0, 60.0))
        p = BurstParameters(sigma_ms=float(rng.uniform(0.0, 6.0)), on_hz=on, off_hz=float(rng.uniform(0.0, on)))
        n = int(rng.integers(1, 30))
        assert _same_bursts(detect_bursts(t, n, 800.0, p), detect_bursts_numpy(t, n, 800.0, p))
