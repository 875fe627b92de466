"""Firing rates from spike times: pure array functions (times in ms, rates in Hz)."""

from __future__ import annotations

import numpy as np


def mean_rate_hz(times_ms: np.ndarray, n_cells: int, duration_ms: float) -> float:
    """Mean firing rate per cell in Hz over ``duration_ms``."""
    if n_cells <= 0 or duration_ms <= 0:
        return 0.0
    return len(times_ms) / n_cells / (duration_ms * 1e-3)


def population_rate(times_ms: np.ndarray, n_cells: int, duration_ms: float, bin_ms: float = 1.0,
                    sigma_ms: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """Population rate per cell (Hz), binned at ``bin_ms`` and smoothed by a Gaussian of ``sigma_ms``.

    Returns bin centres (ms) and rates (Hz). ``sigma_ms = 0`` disables smoothing.
    """
    n_bins = max(1, int(np.ceil(duration_ms / bin_ms)))
    # A spike stamped exactly at duration_ms belongs to the last bin.
    idx = np.clip((np.asarray(times_ms) / bin_ms).astype(np.int64) - (np.asarray(times_ms) % bin_ms == 0),
                  0, n_bins - 1) if len(times_ms) else np.zeros(0, np.int64)
    counts = np.bincount(idx, minlength=n_bins).astype(float)
    rate = counts / max(n_cells, 1) / (bin_ms * 1e-3)
    if sigma_ms > 0:
        from scipy.ndimage import gaussian_filter1d  # here: importing scpg costs no SciPy

        rate = gaussian_filter1d(rate, sigma_ms / bin_ms, mode="constant")
    centres = (np.arange(n_bins) + 0.5) * bin_ms
    return centres, rate


def spectral_peak_hz(rate_hz: np.ndarray, bin_ms: float = 1.0, fmin_hz: float = 0.5,
                     fmax_hz: float = 100.0) -> float:
    """Frequency (Hz) of the largest peak of the Welch power spectrum of a rate signal in [fmin, fmax].

    Segments of up to 4096 samples with 50 % overlap: about 0.25 Hz resolution at 1 ms bins.
    Returns NaN for a flat (e.g. silent) signal.
    """
    x = np.asarray(rate_hz, float)
    if len(x) < 16 or np.allclose(x, x[0]):
        return float("nan")
    fs = 1e3 / bin_ms
    from scipy.signal import welch

    f, pxx = welch(x - x.mean(), fs=fs, nperseg=min(len(x), 4096), detrend="constant")
    sel = (f >= fmin_hz) & (f <= fmax_hz)
    if not np.any(sel) or not np.any(pxx[sel] > 0):
        return float("nan")
    return float(f[sel][np.argmax(pxx[sel])])
