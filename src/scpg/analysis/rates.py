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
        rate = gaussian_smooth(rate, sigma_ms / bin_ms)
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
    f, pxx = welch_psd(x - x.mean(), 1e3 / bin_ms, min(len(x), 4096))
    sel = (f >= fmin_hz) & (f <= fmax_hz)
    if not np.any(sel) or not np.any(pxx[sel] > 0):
        return float("nan")
    return float(f[sel][np.argmax(pxx[sel])])


def gaussian_smooth(x: np.ndarray, sigma: float, truncate: float = 4.0) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter1d(x, sigma, mode="constant")``, bit for bit, in numpy.

    The same normalised kernel of radius ``int(truncate * sigma + 0.5)`` samples, zeros beyond the
    ends, and ndimage's order of operations for a symmetric kernel (``x[i] w0``, then
    ``(x[i-k] + x[i+k]) wk`` from the outermost ``k`` in); tested equal on random signals. SciPy's
    import (0.4-0.9 s) was most of a short run's wall time.
    """
    w = gaussian_weights(sigma, truncate)
    radius = len(w) - 1
    x = np.asarray(x, float)
    n = len(x)
    padded = np.zeros(n + 2 * radius)
    padded[radius:radius + n] = x
    out = padded[radius:radius + n] * w[0]
    for j in range(radius, 0, -1):
        out += (padded[radius - j:radius - j + n] + padded[radius + j:radius + j + n]) * w[j]
    return out


def gaussian_weights(sigma: float, truncate: float = 4.0) -> np.ndarray:
    """Half of ndimage's normalised Gaussian kernel (``sigma`` in samples), centre first: ``radius + 1`` weights."""
    radius = int(truncate * float(sigma) + 0.5)
    k = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (sigma * sigma) * k ** 2)
    return (phi / phi.sum())[radius:]


def welch_psd(x: np.ndarray, fs_hz: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Welch's power spectral density (``scipy.signal.welch`` defaults: periodic Hann window, 50 %
    overlap, each segment's mean removed, one-sided density): frequencies (Hz) and power (unit²/Hz).

    numpy's FFT in place of SciPy's: equal to SciPy's to 1e-12 of the peak (tested), the same peak.
    """
    x = np.asarray(x, float)
    step = nperseg - nperseg // 2
    n_seg = (len(x) - nperseg) // step + 1
    segments = x[np.arange(nperseg)[None, :] + step * np.arange(n_seg)[:, None]]
    segments = segments - segments.mean(axis=1, keepdims=True)
    window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nperseg) / nperseg)
    spectrum = np.fft.rfft(segments * window, axis=1)
    power = (spectrum.real ** 2 + spectrum.imag ** 2).mean(axis=0) / (fs_hz * (window * window).sum())
    power[1:-1 if nperseg % 2 == 0 else None] *= 2
    return np.fft.rfftfreq(nperseg, 1 / fs_hz), power
