"""Measurements on spikes: rates, bursts, CPG frequency, alternation, spectra."""

from scpg.analysis.bursts import (
                                  BurstParameters,
                                  Bursts,
                                  alternation_index,
                                  burst_frequency_hz,
                                  detect_bursts,
                                  instantaneous_frequency,
                                  interval_frequency_hz,
                                  merged_onsets,
                                  windowed_frequency,
)
from scpg.analysis.rates import mean_rate_hz, population_rate, spectral_peak_hz
from scpg.analysis.summary import cpg_frequency_hz, segment_frequencies, summarize, time_resolved_frequency

__all__ = ["BurstParameters", "Bursts", "alternation_index", "burst_frequency_hz", "detect_bursts",
           "instantaneous_frequency", "interval_frequency_hz", "merged_onsets", "windowed_frequency",
           "mean_rate_hz", "population_rate", "spectral_peak_hz", "cpg_frequency_hz", "segment_frequencies",
           "summarize", "time_resolved_frequency"]
