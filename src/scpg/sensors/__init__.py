"""Sensor signals: voltage-to-rate mapping and stimulus schedules."""

from scpg.sensors.mapping import MappingKind, SensorMapping, check_voltage
from scpg.sensors.schedule import (
                                   PAPER_RANDOM_RATES_HZ,
                                   Stimulus,
                                   Unit,
                                   constant,
                                   paper_protocol,
                                   parse_stimulus,
                                   ramp,
                                   random_values,
                                   read_stimulus_csv,
                                   steps,
)

__all__ = ["MappingKind", "SensorMapping", "check_voltage", "PAPER_RANDOM_RATES_HZ", "Stimulus", "Unit",
           "constant", "paper_protocol", "parse_stimulus", "ramp", "random_values", "read_stimulus_csv", "steps"]
