"""Per-leg sensory feedback on the sCPG rhythm: a load rule, a touch-down phase rule and a stumble rule.

The sCPG sets one rhythm for the whole body (:mod:`scpg.robot.control.pattern` gives each leg its
phase offset). These rules let each leg depart from it by what its own foot feels, the way the
leg controllers of insects and cats do, and return to it when the foot is quiet:

* **load rule** (Cruse's Walknet rule 1, Ekeberg and Pearson's stance-to-swing condition): a stance
  leg near lift-off does not lift while it carries more than ``load_share`` times an equal share of
  the load the feet measure now, or while a neighbour (the legs beside it on its side, and its
  opposite) is in swing and unloaded. Its phase is held at lift-off, at most ``hold_max`` of a cycle
  behind the rhythm.
* **touch-down phase rule** (Owaki's Tegotae): each leg's phase moves by
  ``-tegotae_per_s * load * sin(2 pi (phase - mid-stance))`` (cycle fractions per s of robot time;
  ``load`` the foot force over its nominal stance load): a loaded leg at the end of its stance waits,
  a foot that lands early (late swing) is taken into stance at once, and one loaded early in swing
  goes back to stance.
* **stumble rule** (FlyGym's stumbling rule): a swing foot that meets something (its force above
  ``stumble_load`` of its nominal stance load between ``stumble_window`` of its swing) raises a
  per-leg response that rises within ``stumble_rise_s`` and fades over ``stumble_decay_s``. While it
  lasts, that foot swings ``stumble_lift`` clearances higher and ``stumble_retract`` of its stride
  further back.

Each leg's correction relaxes back to the rhythm with ``return_tau_s`` while the leg stands (a leg
catches up by a shorter stance, never by a hurried swing) and stays within ``+-hold_max`` cycles, so the
legs stay entrained to the sCPG.

Two posture rules act on legs driven in foot coordinates (:class:`~scpg.robot.control.gait.LegIK`):

* **load compensation**: the weight the feet carry (their summed force, low-passed over
  ``weight_tau_s``) above the unloaded robot's lengthens every leg by up to ``load_extension`` of its
  stance depth (at twice the weight), so a payload is carried on straighter knees, whose torque then
  stays within the actuator's limit;
* **attitude reflex** (Tekken's vestibulospinal reflex): a body rolled or pitched by ``angle`` (rad)
  away from its own mean attitude over ``attitude_tau_s`` (so that a steady slope is accepted, and a tip
  is answered) lengthens the stance legs on its low side and shortens those on its high side by
  ``attitude_gain * angle`` of their stance depth (at most ``attitude_max``).

``--reflexes`` (:data:`REFLEX_MODES`): ``none`` (the sCPG rhythm alone), ``load`` (load rule, phase
rule, load extension) or ``full`` (``load`` plus the stumble rule). Nothing here imports MuJoCo.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from scpg.errors import ConfigError, check_number
from scpg.robot.control.config import REFLEX_MODES, ReflexParameters, reflex_parameters
from scpg.robot.control.pattern import leg_ends, leg_side

__all__ = ["REFLEX_MODES", "ReflexCorrection", "ReflexParameters", "Reflexes", "leg_neighbours", "reflex_parameters"]

def leg_neighbours(names: tuple[str, ...]) -> tuple[tuple[int, ...], ...]:
    """Each leg's neighbours: the legs next to it on its side and its opposite (same place, other side).

    A name is a side (``L``/``R``) and a place along the body: ``F``/``H`` (front, hind) or a number
    from the front (``L1``..``L3``), or nothing (a biped's ``L``/``R``). Names of another form have none.
    """
    places = {"F": 0, "H": 1, "": 0}
    parsed = []
    for n in names:
        m = re.fullmatch(r"([LR])([FH]|\d*)", n)
        parsed.append(None if m is None else (m.group(1), int(m.group(2)) if m.group(2).isdigit()
                                              else places[m.group(2)]))
    out = []
    for i, p in enumerate(parsed):
        if p is None:
            out.append(())
            continue
        side, place = p
        out.append(tuple(j for j, q in enumerate(parsed) if j != i and q is not None
                         and ((q[0] == side and abs(q[1] - place) == 1) or (q[0] != side and q[1] == place))))
    return tuple(out)


@dataclass
class ReflexCounts:
    """What the rules did during a walk: control steps with a leg held at lift-off, stumbles detected."""

    holds: int = 0
    stumbles: int = 0

    def to_json(self) -> dict:
        return {"hold_steps": self.holds, "stumbles": self.stumbles}


@dataclass(frozen=True)
class ReflexCorrection:
    """What the rules ask of the legs at one control step, per leg: ``shift`` of its phase (cycle fractions),
    ``extra_lift`` of a swing foot (clearances), ``retract`` of a swing foot (strides), and ``extension`` of
    the leg (fraction of its stance depth; legs driven by :class:`~scpg.robot.control.gait.LegIK`)."""

    shift: np.ndarray
    extra_lift: np.ndarray
    retract: np.ndarray
    extension: np.ndarray


class Reflexes:
    """The rules' per-leg state: phase corrections (cycle fractions) and stumble responses (0..1).

    ``nominal_force_n``: each foot's stance load of the unloaded robot (N), what ``load`` is measured in.
    """

    def __init__(self, params: ReflexParameters, leg_names: tuple[str, ...], nominal_force_n: float,
                 contact_n: float = 0.5):
        #: each leg's place: side (-1 left, +1 right, 0 centre) and end (+1 front, -1 hind, 0 middle)
        self.side = np.array([float(leg_side(n)) for n in leg_names])
        self.end = np.array(leg_ends(leg_names))
        check_number("nominal_force_n", nominal_force_n, low=1e-6, high=1e6, unit="N")
        self.params, self.nominal_force_n, self.contact_n = params, float(nominal_force_n), contact_n
        n = len(leg_names)
        self.neighbours = leg_neighbours(tuple(leg_names))
        self.shift = np.zeros(n)          # phase correction of each leg, cycle fractions (<= 0: behind the rhythm)
        self.stumble = np.zeros(n)        # stumble response, 0..1
        self.counts = ReflexCounts()
        self._was_stumbling = np.zeros(n, dtype=bool)
        self._weight_n = self._unloaded_n = nominal_force_n * n / 2.0   # the feet's summed force, low-passed
        self._attitude = (0.0, 0.0)          # roll and pitch away from their mean, rad
        self._mean_attitude = np.zeros(2)

    def reset(self, keep_weight: bool = False) -> None:
        """Start the rules again; ``keep_weight``: keep the weight the feet carry (a robot put back after a fall
        carries what it carried)."""
        if not keep_weight:
            self._weight_n = self._unloaded_n
        self._attitude = (0.0, 0.0)
        self._mean_attitude[:] = 0.0
        self.shift[:] = 0.0
        self.stumble[:] = 0.0
        self._was_stumbling[:] = False

    def update(self, dt_s: float, rhythm_step: float, phase: np.ndarray, duty: float,
               forces_n: np.ndarray, attitude_rad: tuple[float, float] = (0.0, 0.0),
               stumble_hits: np.ndarray | None = None) -> None:
        """Advance the corrections by ``dt_s`` (robot s). ``rhythm_step``: how far the rhythm moved this step
        (cycle fractions); ``phase``: each leg's phase with the corrections so far (cycle fractions, 0 = lift-off);
        ``duty``: the gait's duty factor; ``forces_n``: each foot's force now (N); ``attitude_rad``: the
        body's roll (+: left side up) and pitch (+: nose down), rad; ``stumble_hits``: each leg's stumble as the
        spiking legs' detectors saw it (bool per leg), instead of the stumble rule's load test."""
        p, f = self.params, np.asarray(forces_n, dtype=float)
        self._weight_n += (1.0 - math.exp(-dt_s / p.weight_tau_s)) * (float(np.add.reduce(f)) - self._weight_n)
        roll, pitch = attitude_rad
        mean = self._mean_attitude
        mean += (1.0 - math.exp(-dt_s / p.attitude_tau_s)) * (np.array((roll, pitch)) - mean)
        self._attitude = (roll - float(mean[0]), pitch - float(mean[1]))
        swing_len = 1.0 - duty
        load = f / self.nominal_force_n
        # touch-down phase rule (Tegotae): the load pulls the phase toward mid-stance
        mid_stance = swing_len + 0.5 * duty
        d = -p.tegotae_per_s * np.minimum(load, 3.0) * np.sin(2.0 * math.pi * (phase - mid_stance)) * dt_s
        # relax toward the rhythm, in stance only: a leg catches up by a shorter stance, never a hurried swing
        d -= np.where(phase >= swing_len, self.shift, 0.0) * (1.0 - math.exp(-dt_s / p.return_tau_s))
        # load rule: near lift-off, hold while loaded above the share or while a neighbour swings unloaded
        total = float(np.add.reduce(f))
        near_lift_off = (phase > 1.0 - p.hold_window) | (phase < 0.5 * p.hold_window)
        if total > 0.0 and near_lift_off.any():
            heavy = f > p.load_share * total / f.size
            in_swing = (phase < swing_len) & (f < self.contact_n)
            waits = np.array([any(in_swing[j] and not near_lift_off[j] for j in nb) for nb in self.neighbours])
            hold = near_lift_off & (f >= self.contact_n) & (heavy | waits)
            if hold.any():
                # stand still while the rhythm goes on (a jump of the phase tracker's start is not the rhythm's)
                d = np.where(hold, -min(max(rhythm_step, 0.0), 0.05), d)
                self.counts.holds += 1
        self.shift = np.minimum(np.maximum(self.shift + d, -p.hold_max), p.hold_max)
        if p.stumble:
            lo, hi = p.stumble_window
            s = phase / swing_len
            if stumble_hits is None:
                hit = (phase < swing_len) & (s >= lo) & (s <= hi) & (load > p.stumble_load)
            else:
                hit = np.asarray(stumble_hits, dtype=bool) & (phase < swing_len)
            self.counts.stumbles += int(np.count_nonzero(hit & ~self._was_stumbling))
            self._was_stumbling = hit
            rise, decay = 1.0 - math.exp(-dt_s / p.stumble_rise_s), math.exp(-dt_s / p.stumble_decay_s)
            self.stumble = np.where(hit, self.stumble + rise * (1.0 - self.stumble), self.stumble * decay)

    def correct(self, dt_s: float, rhythm_step: float, leg_phase: np.ndarray, duty: float, forces_n: np.ndarray,
                attitude_rad: tuple[float, float] = (0.0, 0.0),
                stumble_hits: np.ndarray | None = None) -> ReflexCorrection:
        """Advance the rules by ``dt_s`` (robot s; :meth:`update`) from the legs' phases on the rhythm alone
        (``leg_phase``, cycle fractions, 0 = lift-off) and return what they ask of the legs now."""
        self.update(dt_s, rhythm_step, np.mod(leg_phase + self.shift, 1.0), duty, forces_n, attitude_rad,
                    stumble_hits)
        shifted = np.mod(leg_phase + self.shift, 1.0)
        extra_lift, retract = self.swing_changes(shifted, duty)
        return ReflexCorrection(self.shift.copy(), extra_lift, retract, self.extension(shifted, duty))

    def swing_changes(self, phase: np.ndarray, duty: float) -> tuple[np.ndarray, np.ndarray]:
        """``(extra_lift, retract)``: each swing foot's added lift (clearances) and pull-back (strides), from its
        stumble response; 0 in stance."""
        if not self.params.stumble:
            z = np.zeros_like(phase)
            return z, z
        in_swing = phase < 1.0 - duty
        c = np.where(in_swing, self.stumble, 0.0)
        return self.params.stumble_lift * c, self.params.stumble_retract * c

    def extension(self, phase: np.ndarray, duty: float) -> np.ndarray:
        """Each leg's added depth, fraction of its stance depth: the load compensation (every leg) plus the
        attitude reflex (stance legs)."""
        p = self.params
        over = min(max(self._weight_n / self._unloaded_n - 1.0, 0.0), 2.0)
        roll, pitch = self._attitude
        tilt = p.attitude_gain * (roll * self.side + pitch * self.end)
        tilt = np.where(phase >= 1.0 - duty, np.minimum(np.maximum(tilt, -p.attitude_max), p.attitude_max), 0.0)
        return p.load_extension * over + tilt


def with_parameters(params: ReflexParameters | None, **changes) -> ReflexParameters:
    """``params`` (or the defaults) with ``changes``; an unknown name is refused with the allowed ones."""
    base = params or ReflexParameters()
    unknown = set(changes) - set(base.__dataclass_fields__)
    if unknown:
        raise ConfigError(f"reflex parameter = {sorted(unknown)[0]!r} is not allowed; allowed: "
                          f"{', '.join(base.__dataclass_fields__)}")
    return replace(base, **changes)
