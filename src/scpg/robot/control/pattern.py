"""Pattern formation: from the half-centre's one rhythm to any gait, steered by a descending drive.

The sCPG is the *rhythm generator*; this module is the *pattern-formation* layer of the
two-level CPG of locomotion physiology (rhythm generator, then pattern formation, then
motor neurons). It needs only the network phase ``phi`` that :class:`~scpg.robot.control.gait.MotorFilter`
tracks continuously from the A/B burst onsets (A onset: ``phi = 0``, B onset: ``phi = pi``).

* A :class:`GaitPattern` gives every leg a phase *offset* (the fraction of a cycle by which its
  swing onset lags A's burst onset) and the gait's *duty factor* (the fraction of a cycle in
  stance). :data:`GAIT_PATTERNS` holds the quadruped's walk, trot, pace and bound, the
  hexapod's tripod, tetrapod and wave, and the biped's walk (``biped``).
* :func:`leg_trajectory` turns a leg's phase into a normalised hip sweep ``x`` in [-1, 1]
  (back to front in swing on a half cosine, front to back at constant speed in stance, so a
  planted foot does not slide) and a lift ``z`` in [0, 1] (a half sine in swing, 0 in stance).
* :class:`GaitBlend` switches gait online: the offsets move along the shortest way round the
  circle and the duty factor linearly, over a transition time, so no leg's phase jumps.
* :class:`Command` and :class:`DriveFilter`: the descending drive. Like FlyGym's 2-D
  descending drive, each side of the body gets one drive that scales its stride: ``speed``
  scales both, ``turn`` > 0 lengthens the right strides and shortens the left ones, so the
  robot turns left (counter-clockwise seen from above, +yaw); a negative drive steps that side
  backwards. Drive 0 is *stand*: the lift fades out below :data:`STEP_DRIVE` and the legs come
  to their neutral stance. The drive is low-passed in robot time (``tau_s``), so commands never
  jerk the legs.

Nothing here imports MuJoCo: ``scpg live`` on a robot's own computer uses the same mapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from scpg.errors import ConfigError, check_choice, check_number

#: Largest drive magnitude per side (1 = the robot's nominal stride).
DRIVE_MAX = 1.5
#: Below this drive magnitude the foot lift fades out linearly (at 0 the robot stands).
STEP_DRIVE = 0.25


@dataclass(frozen=True)
class GaitPattern:
    """A gait: per-leg phase offsets (fractions of a cycle after A's burst onset) and a duty factor.

    Legs that share an offset swing together; ``offsets`` holds every leg of ``robot``.
    """

    name: str
    robot: str
    offsets: dict[str, float]
    duty_factor: float
    description: str = ""

    def __post_init__(self) -> None:
        check_number(f"gait {self.name!r} duty_factor", self.duty_factor, low=0.05, high=0.95)
        for leg, off in self.offsets.items():
            check_number(f"gait {self.name!r} offset of {leg}", off, low=0.0, high=1.0)

    def offsets_of(self, leg_names) -> np.ndarray:
        """The offsets (cycle fractions) of ``leg_names``, in that order; a leg the gait lacks is refused."""
        missing = [n for n in leg_names if n not in self.offsets]
        if missing:
            raise ConfigError(f"leg = {missing[0]!r} is not in gait {self.name!r}; allowed: "
                              f"{', '.join(self.offsets)}")
        return np.array([self.offsets[n] % 1.0 for n in leg_names])


def _pattern(name, robot, duty, description, **offsets) -> GaitPattern:
    return GaitPattern(name, robot, dict(offsets), duty, description)


#: The gaits, by name. The first gait of each robot in :data:`ROBOT_GAITS` is its default.
GAIT_PATTERNS: dict[str, GaitPattern] = {p.name: p for p in (
    _pattern("trot", "quadruped", 0.65, "diagonal pairs in anti-phase", LF=0.0, RH=0.0, RF=0.5, LH=0.5),
    _pattern("walk", "quadruped", 0.75, "lateral-sequence walk: LF, RH, RF, LH a quarter cycle apart",
             LF=0.0, RH=0.25, RF=0.5, LH=0.75),
    _pattern("pace", "quadruped", 0.6, "lateral pairs in anti-phase", LF=0.0, LH=0.0, RF=0.5, RH=0.5),
    _pattern("bound", "quadruped", 0.6, "front pair, then hind pair", LF=0.0, RF=0.0, LH=0.5, RH=0.5),
    _pattern("tripod", "hexapod", 0.65, "alternating tripods L1-R2-L3 and R1-L2-R3",
             L1=0.0, R2=0.0, L3=0.0, R1=0.5, L2=0.5, R3=0.5),
    _pattern("tetrapod", "hexapod", 2.0 / 3.0, "three contralateral pairs a third of a cycle apart",
             L3=0.0, R1=0.0, L2=1.0 / 3.0, R3=1.0 / 3.0, L1=2.0 / 3.0, R2=2.0 / 3.0),
    _pattern("wave", "hexapod", 5.0 / 6.0, "metachronal wave, back to front, left side then right",
             L3=0.0, L2=1.0 / 6.0, L1=2.0 / 6.0, R3=3.0 / 6.0, R2=4.0 / 6.0, R1=5.0 / 6.0),
    _pattern("biped", "biped", 0.65, "walk: left and right legs in anti-phase", L=0.0, R=0.5),
)}

#: Each robot's gaits; the first is its default.
ROBOT_GAITS: dict[str, tuple[str, ...]] = {}
for _p in GAIT_PATTERNS.values():
    ROBOT_GAITS.setdefault(_p.robot, ())
    ROBOT_GAITS[_p.robot] += (_p.name,)
ROBOT_GAITS["ant"] = ROBOT_GAITS["quadruped"]     # the same four legs (LF, RF, LH, RH)
ROBOT_GAITS["phantomx"] = ROBOT_GAITS["hexapod"]  # the same six legs (L1..R3), NeuroPod's three gaits


def gait_pattern(name: str) -> GaitPattern:
    """The gait called ``name`` (:data:`GAIT_PATTERNS`); an unknown name is refused with the allowed ones."""
    return GAIT_PATTERNS[check_choice("gait", name, list(GAIT_PATTERNS))]


#: Swing lift profiles of :func:`leg_trajectory`: ``smooth`` (sin^2: the foot leaves and meets the ground
#: at zero vertical speed) or ``sine`` (a half sine: full speed at touch-down, the first mapping).
LIFT_PROFILES = ("smooth", "sine")


def leg_trajectory(phase: np.ndarray, duty_factor: float | np.ndarray,
                   profile: str = "smooth") -> tuple[np.ndarray, np.ndarray]:
    """Normalised hip sweep ``x`` (-1 back, +1 front) and lift ``z`` (0..1) at leg phases (cycle fractions).

    A leg swings for the first ``1 - duty_factor`` of its cycle (``x`` from -1 to +1 on a half
    cosine, ``z`` = sin^2 of the swing's progress for ``profile="smooth"``, a half sine for
    ``"sine"``) and stands for the rest (``x`` from +1 to -1 at constant speed, ``z = 0``).
    Both are continuous over the whole cycle; the smooth lift also has a continuous velocity,
    so a tracking servo sets the foot down instead of striking the ground.
    """
    p = np.mod(phase, 1.0)
    swing_len = 1.0 - np.asarray(duty_factor, dtype=float)
    in_swing = p < swing_len
    # np.minimum/np.maximum: the same values as np.clip, at a third of its cost on a robot's few legs
    s_swing = np.minimum(np.maximum(p / swing_len, 0.0), 1.0)
    s_stance = np.minimum(np.maximum((p - swing_len) / (1.0 - swing_len), 0.0), 1.0)
    x = np.where(in_swing, -np.cos(np.pi * s_swing), 1.0 - 2.0 * s_stance)
    lift = np.sin(np.pi * s_swing)
    z = np.where(in_swing, lift * lift if profile == "smooth" else lift, 0.0)
    return x, z


def _circular_delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The shortest signed step (cycle fractions, in [-0.5, 0.5)) from ``a`` to ``b``."""
    return np.mod(b - a + 0.5, 1.0) - 0.5


class GaitBlend:
    """The gait in use, and its online switch: offsets and duty factor moved over ``transition_ms``."""

    def __init__(self, pattern: GaitPattern, leg_names: tuple[str, ...]):
        self.leg_names = tuple(leg_names)
        self.pattern = pattern
        self._from = self._to = pattern.offsets_of(self.leg_names)
        self._duty_from = self._duty_to = pattern.duty_factor
        self._t0 = self._t1 = 0.0

    def switch(self, pattern: GaitPattern, now_ms: float, transition_ms: float) -> None:
        """Move to ``pattern`` from its state at ``now_ms`` (network ms) over ``transition_ms``."""
        check_number("transition_ms", transition_ms, low=0.0, high=1e6, unit="ms")
        offsets, duty = self.at(now_ms)
        self._from, self._duty_from = offsets, duty
        self._to = offsets + _circular_delta(offsets, pattern.offsets_of(self.leg_names))
        self._duty_to = pattern.duty_factor
        self._t0, self._t1 = now_ms, now_ms + transition_ms
        self.pattern = pattern

    def at(self, now_ms: float) -> tuple[np.ndarray, float]:
        """Offsets (cycle fractions) and duty factor at ``now_ms``."""
        if now_ms >= self._t1:
            return self._to, self._duty_to
        if now_ms <= self._t0:
            return self._from, self._duty_from
        w = (now_ms - self._t0) / (self._t1 - self._t0)
        return (self._from + w * (self._to - self._from),
                self._duty_from + w * (self._duty_to - self._duty_from))


@dataclass(frozen=True)
class Command:
    """A descending command: ``speed`` (stride scale, 1 nominal, 0 stand) and ``turn`` (-1..1, > 0 turns left)."""

    speed: float = 1.0
    turn: float = 0.0

    def __post_init__(self) -> None:
        check_number("speed", self.speed, low=-DRIVE_MAX, high=DRIVE_MAX)
        check_number("turn", self.turn, low=-1.0, high=1.0)

    def drives(self) -> tuple[float, float]:
        """``(left, right)`` drives: ``speed * (1 -+ turn)``, clipped to +-:data:`DRIVE_MAX`."""
        left = float(np.clip(self.speed * (1.0 - self.turn), -DRIVE_MAX, DRIVE_MAX))
        right = float(np.clip(self.speed * (1.0 + self.turn), -DRIVE_MAX, DRIVE_MAX))
        return left, right


@dataclass
class DriveFilter:
    """The per-side drives, low-passed towards their targets with ``tau_s`` (robot time); start at 0 (standing)."""

    tau_s: float = 0.3
    left: float = 0.0
    right: float = 0.0
    target: tuple[float, float] = (1.0, 1.0)

    def set(self, left: float, right: float) -> None:
        check_number("left drive", left, low=-DRIVE_MAX, high=DRIVE_MAX)
        check_number("right drive", right, low=-DRIVE_MAX, high=DRIVE_MAX)
        self.target = (float(left), float(right))

    def update(self, dt_s: float) -> None:
        k = 1.0 - math.exp(-dt_s / self.tau_s)
        self.left += k * (self.target[0] - self.left)
        self.right += k * (self.target[1] - self.right)

    @property
    def lift_scale(self) -> float:
        """Fraction of the full foot lift: 1 from :data:`STEP_DRIVE` up, fading to 0 at drive 0 (stand)."""
        return min(1.0, max(abs(self.left), abs(self.right)) / STEP_DRIVE)

    def per_leg(self, sides: np.ndarray) -> np.ndarray:
        """The drive of each leg (``sides``: -1 left, +1 right, 0 centre: the mean)."""
        left, right = self.left, self.right   # a few legs, every control step: a list beats two np.where
        mid = 0.5 * (left + right)
        return np.array([left if s < 0 else (right if s > 0 else mid) for s in sides.tolist()])


def leg_side(name: str) -> int:
    """-1 for a left leg (name starts with ``L``), +1 for a right one (``R``), 0 otherwise."""
    return -1 if name.startswith("L") else (1 if name.startswith("R") else 0)


def leg_ends(names) -> list[float]:
    """+1 for a front leg, -1 for a hind one, 0 otherwise: ``F``/``H`` after the side, or the first and last
    of the legs' numbers (``L1`` front, ``L3`` hind)."""
    numbers = [int(n[1:]) for n in names if n[1:].isdigit()]
    out = []
    for n in names:
        rest = n[1:]
        if rest == "F" or (rest.isdigit() and int(rest) == min(numbers) < max(numbers)):
            out.append(1.0)
        elif rest == "H" or (rest.isdigit() and int(rest) == max(numbers) > min(numbers)):
            out.append(-1.0)
        else:
            out.append(0.0)
    return out


def parse_commands(text: str) -> tuple[tuple[float, dict], ...]:
    """A command schedule: ``"T:key=value,...;T:..."`` with robot times T (s) in increasing order.

    Keys: ``speed`` (-1.5..1.5), ``turn`` (-1..1), ``heading`` (deg, held by steering; ``none``
    to stop holding), ``gait`` (a gait name) and ``stop`` (= ``speed=0``). Example:
    ``"0:speed=1;4:turn=0.5;8:turn=-0.5;12:stop;14:speed=1,gait=walk"``.
    """
    out: list[tuple[float, dict]] = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        when, sep, rest = part.partition(":")
        if not sep:
            raise ConfigError(f"commands entry = {part!r} has no 'T:'; allowed: e.g. 4:turn=0.5")
        try:
            t = float(when)
        except ValueError:
            raise ConfigError(f"commands time = {when!r} is not a number (s)") from None
        check_number("commands time", t, low=0.0, high=1e7, unit="s")
        if out and t < out[-1][0]:
            raise ConfigError(f"commands time = {t:g} comes before {out[-1][0]:g}; allowed: increasing times")
        out.append((t, parse_command_fields(rest)))
    return tuple(out)


def parse_command_fields(text: str) -> dict:
    """``"speed=1,turn=0.5"`` (or ``stop``) as a dict, each value checked (see :func:`parse_commands`)."""
    fields_: dict = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if key == "stop":
            if sep:                                       # "stop=1" was a stop that did not stop
                raise ConfigError(f"command stop = {value.strip()!r} takes no value; allowed: stop (= speed=0)")
            fields_["speed"] = 0.0
            continue
        check_choice("command", key, ["speed", "turn", "heading", "gait", "stop"])
        value = value.strip()
        if key == "gait":
            fields_["gait"] = gait_pattern(value).name
        elif key == "heading" and value.lower() == "none":
            fields_["heading"] = None
        else:
            try:
                x = float(value)
            except ValueError:
                raise ConfigError(f"command {key} = {value!r} is not a number; allowed: "
                                  f"{'deg, or none' if key == 'heading' else 'a number'}") from None
            if key == "speed":
                Command(speed=x)
            elif key == "turn":
                Command(turn=x)
            else:
                check_number("heading", x, low=-3600.0, high=3600.0, unit="deg")
            fields_[key] = x
    if not fields_:
        raise ConfigError(f"command = {text!r} is empty; allowed: speed=, turn=, heading=, gait=, stop")
    if fields_.get("turn") and fields_.get("heading") is not None:
        raise ConfigError(f"command = {text!r}: turn and heading are exclusive (a held heading makes its own turn); "
                          "allowed: one of them")
    return fields_


@dataclass
class Steering:
    """Speed, turn, an optional held heading (deg) and the drive they make; what the commands set."""

    speed: float = 1.0
    turn: float = 0.0
    heading_deg: float | None = None
    gain_per_rad: float = 2.0
    log: list = field(default_factory=list)

    def apply(self, fields_: dict) -> None:
        self.speed = float(fields_.get("speed", self.speed))
        self.turn = float(fields_.get("turn", self.turn))
        if "heading" in fields_:
            self.heading_deg = fields_["heading"]

    def drives(self, yaw_rad: float | None = None) -> tuple[float, float]:
        """Left/right drives now; with a held heading, ``turn`` steers toward it from ``yaw_rad``."""
        turn = self.turn
        if self.heading_deg is not None and yaw_rad is not None:
            err = (math.radians(self.heading_deg) - yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
            turn = float(np.clip(self.gain_per_rad * err, -1.0, 1.0))
        return Command(self.speed, turn).drives()
