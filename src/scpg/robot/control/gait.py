"""From the spikes of A and B to leg commands.

:class:`MotorFilter` reads the half-centre's spikes. It keeps the continuous network phase
``phi`` (rad), which every gait of :mod:`scpg.robot.control.pattern` is built from (``mapping =
"phase"``, the default): a phase-locked tracker that advances at the measured burst rate
and is pulled, never snapped, toward 0 at each A burst onset and pi at each B onset, so it
has no jumps and stops when the network stops switching.

The older ``mapping = "drive"`` drives two leg groups in anti-phase (group ``A``
and group ``B``, the two-group gaits of :data:`GAITS`). Each group's command is what a
pool of motor neurons would make of its population's spikes:

1. ``m`` : the population rate (Hz per cell) low-passed with ``tau_motor_ms``, the
   motor neurons' membrane/synaptic filter;
2. ``u = (m_A - m_B) / (m_A + m_B + rate_floor_hz)`` for group A (and ``-u`` for B):
   a normalised, signed drive in (-1, 1); positive means "this group swings";
3. ``v`` : ``u`` low-passed again with ``tau_hip_ms`` (about a quarter of a burst
   cycle): it ramps up while the group swings and down while it stands, so it leads
   the hip forward in swing and back in stance.

Joint targets: ``hip = hip_zero + hip_direction * hip_amplitude_rad * v`` and
``lift = lift_zero + lift_direction * lift_amplitude_rad * max(u, 0)``. Time constants
are in network time (ms).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from scpg.errors import ConfigError, check_choice, check_number
from scpg.jit import HAVE_NUMBA, compiled
from scpg.model.network import HALF_CENTRE
from scpg.robot.control.pattern import DRIVE_MAX, GAIT_PATTERNS, LIFT_PROFILES, leg_ends, leg_trajectory

_A, _B = HALF_CENTRE

#: The two-group gaits (offsets 0 and 1/2 only) as groups: group A follows population A, group B population B.
GAITS: dict[str, dict[str, tuple[str, ...]]] = {
    p.name: {_A: tuple(l for l, o in p.offsets.items() if o == 0.0),
             _B: tuple(l for l, o in p.offsets.items() if o == 0.5)}
    for p in GAIT_PATTERNS.values() if set(p.offsets.values()) == {0.0, 0.5}}
#: ``GaitParameters.mapping`` values.
MAPPINGS = ("phase", "drive")
#: ``GaitParameters.phase_sync`` values: ``cycle`` (the phase is 0 at A's burst onset and runs uniformly over
#: the mean cycle, A's burst plus B's) or ``half-centre`` (0 at A's onset and pi at B's: each half of the cycle
#: lasts its population's burst, so legs offset by half a cycle follow B's onset even when B's burst is shorter).
PHASE_SYNCS = ("cycle", "half-centre")
#: The phase reference runs on to this many half-turns past an onset while the next onset is awaited,
#: so that a burst that comes on time (and is detected late) needs no catching up.
PHASE_RUN_ON = 1.25
#: Burst onsets kept for the online frequency (bounded, for runs of hours).
ONSETS_KEPT = 64


def group_of(gait: str, leg: str) -> str:
    """``"A"`` or ``"B"``: the group a leg belongs to in a gait."""
    check_choice("gait", gait, list(GAITS))
    for group, legs in GAITS[gait].items():
        if leg in legs:
            return group
    allowed = ", ".join(l for legs in GAITS[gait].values() for l in legs)
    raise ConfigError(f"leg = {leg!r} is not in gait {gait!r}; allowed: {allowed}")


@dataclass(frozen=True)
class LegIK:
    """A sagittal leg (hip pitch + knee) driven in foot coordinates, for robots whose hip sweep moves the foot up.

    With a hip that pitches, sweeping a straight leg lifts the foot at the ends of the stroke,
    so a joint-space sweep walks on a circular arc and the trailing foot leaves the ground early.
    Instead the foot follows a flat stance line ``depth_m`` below the hip, from ``+stride_m``
    (front) to ``-stride_m`` (back), and rises by up to ``clearance_m`` in swing; the hip and knee
    angles come from the two-link inverse kinematics (knee folding the shank backwards).

    Parameters
    ----------
    thigh_m, shank_m : link lengths, hip to knee and knee to the foot's centre, m.
    depth_m : foot centre below the hip in stance, m (less than ``thigh_m + shank_m``).
    stride_m : half stroke of the foot along the body, m (scaled by the drive).
    clearance_m : foot lift at mid-swing, m (scaled by the lift scale).
    turn_stride_m : half stroke of the foot across the body at full turn, m, for legs with an abduction
        joint: in stance the front feet sweep to the outside of the turn and the hind feet to its inside
        (the feet of a turning body), so the body yaws without its feet slipping.
    """

    thigh_m: float
    shank_m: float
    depth_m: float
    stride_m: float
    clearance_m: float
    turn_stride_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("thigh_m", "shank_m", "depth_m"):
            check_number(f"leg_ik.{name}", getattr(self, name), low=1e-3, high=10.0, unit="m")
        check_number("leg_ik.stride_m", self.stride_m, low=0.0, high=10.0, unit="m")
        check_number("leg_ik.clearance_m", self.clearance_m, low=0.0, high=self.depth_m, unit="m")
        check_number("leg_ik.turn_stride_m", self.turn_stride_m, low=0.0, high=self.depth_m, unit="m")
        reach = self.thigh_m + self.shank_m
        if math.hypot(self.stride_m * DRIVE_MAX, self.depth_m) >= reach:
            raise ConfigError(f"leg_ik: a foot {self.depth_m:g} m down and {self.stride_m * DRIVE_MAX:g} m along "
                              f"(stride_m at the largest drive) is out of reach of the {reach:g} m leg; "
                              "allowed: hypot(stride, depth) < thigh_m + shank_m")

    def angles(self, x_m: np.ndarray, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip angle (rad, positive: thigh forward) and knee flexion (rad, >= 0) that put the foot
        ``x_m`` ahead of the hip and ``depth_m`` below it."""
        a, b = self.thigh_m, self.shank_m
        d = np.hypot(x_m, depth_m)
        knee = np.arccos(np.minimum(np.maximum((d * d - a * a - b * b) / (2.0 * a * b), -1.0), 1.0))
        hip = np.arctan2(x_m, depth_m) + np.arccos(np.minimum(np.maximum((a * a + d * d - b * b) / (2.0 * a * d),
                                                                         -1.0), 1.0))
        return hip, knee


def twist_stroke(feet_xy: np.ndarray, x: np.ndarray, forward_m: float, yaw_rad: float) -> np.ndarray:
    """Feet ``(n, 2)`` (body frame) at stroke places ``x`` (-1 back .. +1 front, per foot) of a planar twist whose
    half stroke is ``forward_m`` along the body and ``yaw_rad`` of turn: each foot on its arc about the twist's
    centre, ``feet_xy`` at ``x = 0`` (a planted foot then stays put while the body moves by the twist)."""
    phi = np.asarray(x, dtype=float) * yaw_rad
    c, s = np.cos(phi), np.sin(phi)
    px, py = feet_xy[:, 0], feet_xy[:, 1]
    along = forward_m * np.asarray(x, dtype=float)
    # rotation about (0, forward / yaw), written so that yaw -> 0 is the straight stroke (sinc: no division)
    return np.stack([c * px - s * py + along * np.sinc(phi / math.pi),
                     s * px + c * py + along * 0.5 * phi * np.sinc(phi / (2.0 * math.pi)) ** 2], axis=1)


def ground_speed_stroke(phase: np.ndarray, duty_factor: float | np.ndarray, x: np.ndarray) -> np.ndarray:
    """:func:`~scpg.robot.control.pattern.leg_trajectory`'s stroke ``x`` with its swing (the first ``1 - duty_factor``
    of the cycle) replaced by the cubic from -1 to +1 whose ends have the stance's slope, ``-2 / duty`` per cycle:
    the foot leaves and meets the ground moving back at the stance's speed."""
    p = np.mod(phase, 1.0)
    duty = np.asarray(duty_factor, dtype=float)
    swing = 1.0 - duty
    u = np.minimum(np.maximum(p / swing, 0.0), 1.0)
    m = -2.0 * swing / duty                          # dx/du at both ends of the swing
    u2, u3 = u * u, u * u * u
    cubic = -(2.0 * u3 - 3.0 * u2 + 1.0) + (-2.0 * u3 + 3.0 * u2) + m * (u3 - 2.0 * u2 + u) + m * (u3 - u2)
    return np.where(p < swing, cubic, x)


@dataclass(frozen=True)
class SprawledLegIK:
    """A sprawled three-joint leg (coxa yaw, femur pitch, tibia pitch: a PhantomX-class hexapod's) driven in foot
    coordinates.

    The coxa turns the leg about a vertical axis and makes the stride; the femur and the tibia lift and place the
    foot. In stance the foot follows a straight line ``depth_m`` below the femur axes, through its neutral point
    ``reach_m`` out from the coxa axis along the leg's mount direction, from ``+stride_m`` (front) to
    ``-stride_m`` (back) along the body (scaled by the drive); in swing it returns and rises by up to
    ``clearance_m`` (scaled by the lift scale). The joint angles are the inverse kinematics of coxa, femur and
    tibia with the knee above the line from femur axis to foot (femur out and up, tibia down).

    Parameters
    ----------
    coxa_m, femur_m, tibia_m : coxa axis to femur axis (horizontal), femur axis to tibia axis, and tibia axis to
        the foot's centre, m.
    reach_m : the neutral foot's horizontal distance from the coxa axis, m (more than ``coxa_m``).
    depth_m : the stance foot's centre below the femur axes, m.
    stride_m : half stroke of the foot along the body at drive 1, m.
    clearance_m : foot lift at mid-swing, m (scaled by the lift scale).
    mounts : per leg, ``(name, x_m, y_m, yaw_rad)``: its coxa axis in the body frame (x forward, y left, m) and
        its neutral direction (rad, counter-clockwise from +x).
    turn_stride_rad : half the body's yaw per stance at full turn (rad): the stance feet sweep on circles about
        the body's centre, so the body turns without its feet skidding. With it, a turn is this rigid twist at
        the side drives' mean speed (instead of the side drives' different strides, which skid the front and
        hind feet sideways); 0: the side drives' strides.
    ground_speed : the swing's stroke leaves and meets the ground at the stance's speed (a cubic from back to front
        whose ends have the stance's slope), so that neither a lifting nor a landing foot skids; ``False``: the
        half cosine of :func:`~scpg.robot.control.pattern.leg_trajectory` (at rest in the body at both ends: the
        foot meets the ground at the body's speed and is dragged until its servo catches the stance's).
    swing_out : in swing the foot also moves out from the coxa axis, by this many clearances times the lift's
        square (0: straight up; the square: it leaves and meets the ground moving up, not sideways).
        Lifting straight up at a constant reach turns the femur by about the lift over the femur's horizontal
        lever and bends the tibia against it; out and up, the femur and the tibia share the lift (about 1.1 on
        a PhantomX leg halves the femur's turn), so a servo of a given speed lifts the foot higher in a short swing.

    Joint targets (rad): coxa ``hip_zero + hip_direction * a`` (``a`` the coxa's turn that moves the foot forward:
    clockwise on the left, counter-clockwise on the right), femur ``lift_zero + lift_direction * e`` (``e``: the
    femur's elevation above the horizontal) and tibia ``knee_zero + knee_direction * b`` (``b``: the tibia's bend
    down from the femur's line).
    """

    coxa_m: float
    femur_m: float
    tibia_m: float
    reach_m: float
    depth_m: float
    stride_m: float
    clearance_m: float
    mounts: tuple[tuple[str, float, float, float], ...]
    turn_stride_rad: float = 0.0
    swing_out: float = 0.0
    ground_speed: bool = True

    def __post_init__(self) -> None:
        for name in ("coxa_m", "femur_m", "tibia_m", "reach_m", "depth_m"):
            check_number(f"sprawled_ik.{name}", getattr(self, name), low=1e-3, high=10.0, unit="m")
        check_number("sprawled_ik.stride_m", self.stride_m, low=0.0, high=10.0, unit="m")
        check_number("sprawled_ik.clearance_m", self.clearance_m, low=0.0, high=self.depth_m, unit="m")
        check_number("sprawled_ik.turn_stride_rad", self.turn_stride_rad, low=0.0, high=1.0, unit="rad")
        check_number("sprawled_ik.swing_out", self.swing_out, low=0.0, high=5.0)
        if self.reach_m <= self.coxa_m:
            raise ConfigError(f"sprawled_ik.reach_m = {self.reach_m:g} is not beyond the coxa; allowed: reach_m > "
                              f"coxa_m ({self.coxa_m:g} m)")
        if not self.mounts or len({m[0] for m in self.mounts}) != len(self.mounts):
            raise ConfigError("sprawled_ik.mounts: allowed: one (name, x_m, y_m, yaw_rad) per leg, each name once")
        names = [m[0] for m in self.mounts]
        centres, _ = self.mount_arrays(names)
        feet = self.neutral_feet(names)
        swing = np.linspace(0.0, 0.5, 21)              # a swing of duty 0.5: the stroke's ends down, its middle up
        x, lift = leg_trajectory(swing, 0.5)
        if self.ground_speed:                          # (its cubic overshoots the stroke's ends a little)
            x = ground_speed_stroke(swing, 0.5, x)
        reach, fold = self.femur_m + self.tibia_m, abs(self.femur_m - self.tibia_m)
        # the drives' extremes: the side drives' mean and half their difference (the turn) within |mean| + |turn|
        # <= DRIVE_MAX, |turn| <= 1
        extremes = [(DRIVE_MAX, 0.0), (-DRIVE_MAX, 0.0)]
        if self.turn_stride_rad > 0.0:
            extremes += [(m * (DRIVE_MAX - 1.0), t) for m in (1.0, -1.0) for t in (1.0, -1.0)]
        for drive, turn in extremes:
            for xk, zk in zip(x.tolist(), lift.tolist()):
                if self.turn_stride_rad > 0.0:
                    xy = twist_stroke(feet[:, :2], np.full(len(names), xk), self.stride_m * drive,
                                      self.turn_stride_rad * turn)
                else:
                    xy = feet[:, :2] + xk * np.array([self.stride_m * drive, 0.0])
                r = np.hypot(*(xy - centres).T) - self.coxa_m + self.swing_out * self.clearance_m * zk * zk
                z = -self.depth_m + self.clearance_m * zk
                d = np.hypot(r, z)
                bad = np.flatnonzero((d >= reach) | (d <= fold) | (r <= 0.0))
                if bad.size:
                    raise ConfigError(
                        f"sprawled_ik: leg {names[bad[0]]}'s foot {z:+.3g} m from the femur axis and "
                        f"{r[bad[0]]:.3g} m out (a step at the largest drive, {DRIVE_MAX:g}, and turn {turn:g}) is "
                        f"out of reach of its {self.femur_m:g} + {self.tibia_m:g} m femur and tibia; allowed: "
                        "|femur - tibia| < distance < femur + tibia")

    def mount_arrays(self, names) -> tuple[np.ndarray, np.ndarray]:
        """The coxa axes ``(n, 2)`` (m, body frame) and the mount directions ``(n,)`` (rad) of the legs ``names``."""
        by_name = {m[0]: m for m in self.mounts}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ConfigError(f"sprawled_ik.mounts has no leg {missing[0]!r}; allowed: {', '.join(by_name)}")
        rows = [by_name[n] for n in names]
        return (np.array([[float(r[1]), float(r[2])] for r in rows]).reshape(-1, 2),
                np.array([float(r[3]) for r in rows]))

    def neutral_feet(self, names) -> np.ndarray:
        """The neutral stance feet ``(n, 3)`` (m, body frame, z from the femur axes' height) of the legs ``names``."""
        centres, yaw = self.mount_arrays(names)
        xy = centres + self.reach_m * np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        return np.concatenate([xy, np.full((len(yaw), 1), -self.depth_m)], axis=1)

    def angles(self, feet: np.ndarray, centres: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                         np.ndarray]:
        """Coxa turn (rad, counter-clockwise from the mount direction), femur elevation (rad, up) and tibia bend
        (rad, down from the femur's line) that put each foot at ``feet`` (``(n, 3)``, body frame), for legs whose
        coxa axes are ``centres`` (``(n, 2)``) and mount directions ``yaw``."""
        dx, dy = feet[:, 0] - centres[:, 0], feet[:, 1] - centres[:, 1]
        coxa = np.mod(np.arctan2(dy, dx) - yaw + math.pi, 2.0 * math.pi) - math.pi
        r = np.hypot(dx, dy) - self.coxa_m
        h = feet[:, 2]
        a, b = self.femur_m, self.tibia_m
        d = np.hypot(r, h)
        femur = np.arctan2(h, r) + np.arccos(np.minimum(np.maximum((a * a + d * d - b * b) / (2.0 * a * d), -1.0),
                                                        1.0))
        knee = np.arccos(np.minimum(np.maximum((a * a + b * b - d * d) / (2.0 * a * b), -1.0), 1.0))
        return coxa, femur, math.pi - knee

    def forward(self, coxa: np.ndarray, femur: np.ndarray, bend: np.ndarray, centres: np.ndarray,
                yaw: np.ndarray) -> np.ndarray:
        """The feet ``(n, 3)`` (body frame) at these angles (:meth:`angles`' inverse; for the tests)."""
        out_ = self.coxa_m + self.femur_m * np.cos(femur) + self.tibia_m * np.cos(femur - bend)
        up = self.femur_m * np.sin(femur) + self.tibia_m * np.sin(femur - bend)
        heading = yaw + coxa
        return np.stack([centres[:, 0] + out_ * np.cos(heading), centres[:, 1] + out_ * np.sin(heading), up], axis=1)


@dataclass(frozen=True)
class GaitParameters:
    """Motor filter and joint amplitudes.

    Parameters
    ----------
    tau_motor_ms : low-pass of the population rates, ms (network time).
    tau_hip_ms : second low-pass that turns the swing drive into the hip ramp, ms (network time).
    rate_floor_hz : added to the normaliser so that silence gives u = 0, Hz.
    hip_amplitude_rad : hip excursion for v = +-1 (drive) or x = +-1 (phase), rad.
    lift_amplitude_rad : lift joint excursion at full swing drive (drive) or at mid-swing (phase), rad.
    mapping : ``phase`` (any gait from the network phase, :mod:`scpg.robot.control.pattern`) or ``drive``
        (two anti-phase groups from the normalised drive, the first mapping).
    tau_phase_ms : how fast the phase tracker absorbs a burst onset's phase error, ms (network time).
    duty_factor : overrides the gait's duty factor (fraction of a cycle in stance); ``None`` keeps it.
    lift_profile : the swing lift of the ``phase`` mapping, ``smooth`` (sin^2) or ``sine``
        (:func:`~scpg.robot.control.pattern.leg_trajectory`).
    leg_ik : a :class:`LegIK` to drive sagittal legs in foot coordinates (``phase`` mapping; the
        amplitudes and ``lift_zero`` are then unused); ``None``: joint space.
    phase_sync : how the network phase follows the bursts, :data:`PHASE_SYNCS` (the paper's network bursts
        longer in A than in B, 107 against 70 ms: ``half-centre`` then puts the legs offset by half a cycle
        0.1 cycle early; ``cycle`` keeps every gait's offsets).
    sprawled_ik : a :class:`SprawledLegIK` to drive three-joint legs (coxa, femur, tibia; every leg needs a
        ``knee_joint``) in foot coordinates (``phase`` mapping; the amplitudes, ``lift_zero`` and ``leg_ik`` are
        then unused); ``None``: none.
    """

    tau_motor_ms: float = 15.0
    tau_hip_ms: float = 40.0
    rate_floor_hz: float = 5.0
    hip_amplitude_rad: float = 0.4
    lift_amplitude_rad: float = 0.4
    mapping: str = "phase"
    tau_phase_ms: float = 30.0
    duty_factor: float | None = None
    lift_profile: str = "smooth"
    leg_ik: LegIK | None = None
    phase_sync: str = "cycle"
    sprawled_ik: SprawledLegIK | None = None

    def __post_init__(self) -> None:
        check_choice("gait.mapping", self.mapping, list(MAPPINGS))
        check_choice("gait.phase_sync", self.phase_sync, list(PHASE_SYNCS))
        check_choice("gait.lift_profile", self.lift_profile, list(LIFT_PROFILES))
        check_number("gait.tau_phase_ms", self.tau_phase_ms, low=1.0, high=10_000.0)
        if self.duty_factor is not None:
            check_number("gait.duty_factor", self.duty_factor, low=0.05, high=0.95)
        check_number("gait.tau_motor_ms", self.tau_motor_ms, low=0.1, high=10_000.0)
        check_number("gait.tau_hip_ms", self.tau_hip_ms, low=0.1, high=10_000.0)
        check_number("gait.rate_floor_hz", self.rate_floor_hz, low=0.0, high=1000.0)
        check_number("gait.hip_amplitude_rad", self.hip_amplitude_rad, low=0.0, high=math.pi)
        check_number("gait.lift_amplitude_rad", self.lift_amplitude_rad, low=0.0, high=math.pi)
        if self.sprawled_ik is not None and (self.leg_ik is not None or self.mapping != "phase"):
            raise ConfigError("gait.sprawled_ik needs mapping = 'phase' and no leg_ik; allowed: one of leg_ik "
                              "(sagittal legs) and sprawled_ik (coxa, femur, tibia), with the phase mapping")


class MotorFilter:
    """Streams A/B spike counts into the group drives ``u``, hip ramps ``v`` and the network phase.

    ``update`` takes the spikes of A and B per network step and returns the state after
    the last one; ``onsets_ms`` keeps the last :data:`ONSETS_KEPT` upward and downward
    crossings of ``u`` (burst onsets of A and of B, with hysteresis ``switch``), from which
    ``frequency_hz`` gives the online CPG frequency (A plus B bursts per second, the
    paper's measure) in network time.

    The phase tracker: ``phase`` (rad, unwrapped) follows a reference that is set to the
    nearest ``2 pi k`` at an A onset (``2 pi k + pi`` at a B onset) and then advances at
    ``pi / h`` (``h``: that population's burst length, a running mean of the measured ones)
    until it has gained :data:`PHASE_RUN_ON` pi, where it waits for the next onset. The phase moves at the
    reference's rate plus its lag divided by ``tau_phase_ms``, clipped to [0, 3 pi / h]:
    continuous, never backwards, and still when the network stops switching. Until the
    first burst length is known it is set to the reference. An onset is dated back by the
    filter's detection latency, ``tau_motor_ms ln(2 / (1 - switch))`` (14 ms by default).
    With ``phase_sync = "cycle"`` (the default), once both burst lengths are known the reference is
    set at A's onsets only and advances at ``2 pi / (h_A + h_B)`` until it has gained
    ``(PHASE_RUN_ON + 1) pi``: the phase runs uniformly over the cycle, whatever its two halves last.
    """

    def __init__(self, params: GaitParameters, n_a: int, n_b: int, dt_ms: float, switch: float = 0.2):
        self.params = params
        self.n_a, self.n_b, self.dt_ms = n_a, n_b, dt_ms
        self.k_motor = 1.0 - math.exp(-dt_ms / params.tau_motor_ms)
        self.k_hip = 1.0 - math.exp(-dt_ms / params.tau_hip_ms)
        self.switch = switch
        self.m_a = self.m_b = self.u = self.v = 0.0
        self._side = 0           # +1 after A took over, -1 after B took over
        self.t_ms = 0.0
        self.onsets_ms: deque[float] = deque(maxlen=ONSETS_KEPT)
        self.phase = 0.0                                   # network phase, rad, unwrapped
        self._ref, self._ref_t = 0.0, 0.0                  # reference phase at the last onset, and when
        self._burst_ms: dict[int, float | None] = {1: None, -1: None}   # mean burst length of A (+1), B (-1)
        self._k_phase = 1.0 / params.tau_phase_ms
        self._cycle = params.phase_sync == "cycle"
        self._cycle_ref, self._cycle_ref_t = 0.0, 0.0      # cycle mode: the reference at the last A onset, and when
        # Detection latency: after a clean switch u crosses +-switch tau_motor ln(2 / (1 - switch)) late.
        self.onset_delay_ms = params.tau_motor_ms * math.log(2.0 / (1.0 - switch))
        # the compiled loop's constants, in motor_jit's order
        self._constants = np.array([params.rate_floor_hz, self.k_motor, self.k_hip, switch, n_a * dt_ms * 1e-3,
                                    n_b * dt_ms * 1e-3, dt_ms, self._k_phase, PHASE_RUN_ON * math.pi,
                                    float(self._cycle), self.onset_delay_ms])

    def update(self, count_a: np.ndarray, count_b: np.ndarray) -> None:
        """Advance by one network step per entry of the spike counts of A and of B (compiled where numba is:
        :mod:`scpg.robot.control.motor_jit`, the numbers of :meth:`update_reference`)."""
        if not HAVE_NUMBA:   # pragma: no cover - exercised only where numba is absent
            return self.update_reference(count_a, count_b)
        count_a = np.ascontiguousarray(count_a, dtype=float)
        count_b = np.ascontiguousarray(count_b, dtype=float)
        b = self._burst_ms
        state = np.array([self.t_ms, self.m_a, self.m_b, self.u, self.v, float(self._side), self.phase, self._ref,
                          self._ref_t, math.nan if b[1] is None else b[1], math.nan if b[-1] is None else b[-1],
                          self._cycle_ref, self._cycle_ref_t])
        onsets = np.empty(count_a.shape[0])
        n = compiled("scpg.robot.control.motor_jit", "motor_update")(count_a, count_b, state, self._constants, onsets)
        (self.t_ms, self.m_a, self.m_b, self.u, self.v, side, self.phase, self._ref, self._ref_t, burst_a, burst_b,
         self._cycle_ref, self._cycle_ref_t) = state.tolist()
        self._side = int(side)
        self._burst_ms = {1: None if math.isnan(burst_a) else burst_a, -1: None if math.isnan(burst_b) else burst_b}
        if n:
            self.onsets_ms.extend(onsets[:n].tolist())

    def update_reference(self, count_a: np.ndarray, count_b: np.ndarray) -> None:
        """:meth:`update` in Python, a network step at a time (the reference the compiled loop is tested against)."""
        # the same arithmetic as one attribute update per line, on locals (a control step runs it per network step)
        floor, k_motor, k_hip, switch = self.params.rate_floor_hz, self.k_motor, self.k_hip, self.switch
        den_a, den_b = self.n_a * self.dt_ms * 1e-3, self.n_b * self.dt_ms * 1e-3
        m_a, m_b, v, dt = self.m_a, self.m_b, self.v, self.dt_ms
        burst, k_phase, run_on = self._burst_ms, self._k_phase, PHASE_RUN_ON * math.pi
        for ca, cb in zip(np.asarray(count_a, dtype=float).tolist(), np.asarray(count_b, dtype=float).tolist()):
            t = self.t_ms = self.t_ms + dt
            m_a += k_motor * (ca / den_a - m_a)
            m_b += k_motor * (cb / den_b - m_b)
            u = (m_a - m_b) / (m_a + m_b + floor)
            v += k_hip * (u - v)
            self.m_a, self.m_b, self.u, self.v = m_a, m_b, u, v
            if u > switch and self._side != 1:
                self._onset(1)
            elif u < -switch and self._side != -1:
                self._onset(-1)
            side = self._side     # the phase follows its reference (inlined: a call per network step costs)
            if side == 0:
                continue
            if self._cycle and burst[1] is not None and burst[-1] is not None:
                rate = 2.0 * math.pi / (burst[1] + burst[-1])              # rad per ms, uniform over the cycle
                gained = rate * (t - self._cycle_ref_t)
                ref_rate = rate if gained < run_on + math.pi else 0.0
                lag = self._cycle_ref + min(gained, run_on + math.pi) - self.phase
                self.phase += dt * min(3.0 * rate, max(0.0, ref_rate + k_phase * lag))
                continue
            h = burst[side] or burst[-side]
            if h is None:
                continue
            rate = math.pi / h                            # rad per ms
            gained = rate * (t - self._ref_t)
            ref_rate = rate if gained < run_on else 0.0
            lag = self._ref + min(gained, run_on) - self.phase
            self.phase += dt * min(3.0 * rate, max(0.0, ref_rate + k_phase * lag))

    def _onset(self, side: int) -> None:
        """A burst onset of A (``side`` +1) or B (-1): burst length of the other, new phase reference."""
        began = self.t_ms - self.onset_delay_ms          # when this burst began
        if self._side == -side:                      # the other population's burst just ended
            length = began - self._ref_t
            mean = self._burst_ms[-side]
            self._burst_ms[-side] = length if mean is None else mean + 0.3 * (length - mean)
        self._side = side
        self.onsets_ms.append(self.t_ms)
        target = 0.0 if side == 1 else math.pi
        self._ref = self.phase + (target - self.phase + math.pi) % (2.0 * math.pi) - math.pi
        self._ref_t = began
        if side == 1:
            self._cycle_ref, self._cycle_ref_t = self._ref, began
        if self._burst_ms[1] is None and self._burst_ms[-1] is None:
            self.phase = self._ref

    def network_phase_rad(self) -> float:
        """The network phase in [0, 2 pi): 0 at A's burst onset, pi at B's."""
        return self.phase % (2.0 * math.pi)

    def drive(self, group: str) -> tuple[float, float]:
        """``(u, v)`` of group ``"A"`` or ``"B"``."""
        sign = 1.0 if group == _A else -1.0
        return sign * self.u, sign * self.v

    def phase_rad(self, group: str) -> float:
        """Continuous phase of a group in [0, 2 pi): 0 at its population's burst onset (A: the network phase)."""
        return (self.phase + (0.0 if group == _A else math.pi)) % (2.0 * math.pi)

    def frequency_hz(self, n_intervals: int = 4) -> float:
        """Online CPG frequency (bursts of A plus B per s of network time) over the last intervals; NaN if unknown.

        An interval still open now counts once it is longer than the mean of the closed ones: a rhythm
        that stops switching reads a frequency falling towards 0, not the last one it had.
        """
        on = list(self.onsets_ms)[-(n_intervals + 1):]
        if len(on) < 2:
            return float("nan")
        span = on[-1] - on[0]
        overdue = (self.t_ms - on[-1]) - span / (len(on) - 1)
        return 1000.0 * (len(on) - 1) / (span + max(0.0, overdue))


@dataclass(frozen=True)
class Leg:
    """One leg of a robot: its gait name, joints, foot geom and joint conventions.

    ``hip_zero``/``lift_zero`` are the joint angles (rad) of the neutral stance;
    ``hip_direction`` is the sign of hip motion that moves the foot forward and
    ``lift_direction`` the sign of lift-joint motion that raises the foot.
    ``abduction_joint`` (optional): a hip joint about the body's long axis that moves the foot
    sideways, positive to the robot's left (+y); the legs' IK then steers with a sideways stroke.
    ``knee_joint`` (optional): the third joint of a sprawled leg (:class:`SprawledLegIK`): with the hip as its
    coxa and the lift joint as its femur, the tibia; its target is ``knee_zero + knee_direction * bend``.
    """

    name: str
    hip_joint: str
    lift_joint: str
    foot_geom: str
    hip_zero: float = 0.0
    lift_zero: float = 0.0
    hip_direction: float = 1.0
    lift_direction: float = 1.0
    abduction_joint: str | None = None
    knee_joint: str | None = None
    knee_zero: float = 0.0
    knee_direction: float = 1.0


def joint_targets(legs: tuple[Leg, ...], groups: tuple[str, ...], params: GaitParameters,
                  motor: MotorFilter, drives: np.ndarray | None = None, lift_scale: float = 1.0) -> np.ndarray:
    """``drive`` mapping: hip and lift targets (rad) of every leg (``groups[i]`` is leg i's group), ``[hip_0, lift_0, ...]``.

    ``drives`` (one per leg, 1 = nominal) scales each hip sweep and ``lift_scale`` every lift.
    """
    out = np.empty(2 * len(legs))
    for i, leg in enumerate(legs):
        u, v = motor.drive(groups[i])
        d = 1.0 if drives is None else float(drives[i])
        out[2 * i] = leg.hip_zero + leg.hip_direction * params.hip_amplitude_rad * d * v
        out[2 * i + 1] = leg.lift_zero + leg.lift_direction * params.lift_amplitude_rad * lift_scale * max(u, 0.0)
    return out


def _per_leg(values, n: int) -> np.ndarray:
    """``values`` (a number, or one per leg) as a C-contiguous float64 array of ``n``: the array itself where it is one."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.shape == (n,) and values.flags.c_contiguous:
        return values
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), (n,)))


class LegGeometry:
    """The legs' joint conventions as arrays, for :meth:`targets` (``phase`` mapping)."""

    def __init__(self, legs: tuple[Leg, ...], params: GaitParameters):
        self.hip_zero = np.array([l.hip_zero for l in legs])
        self.lift_zero = np.array([l.lift_zero for l in legs])
        self.hip_direction = np.array([l.hip_direction for l in legs])
        self.lift_direction = np.array([l.lift_direction for l in legs])
        self.hip_gain = self.hip_direction * params.hip_amplitude_rad
        self.lift_gain = self.lift_direction * params.lift_amplitude_rad
        self.profile = params.lift_profile
        self.ik = params.leg_ik
        self.abducts = np.array([l.abduction_joint is not None for l in legs])
        self.end = np.array(leg_ends([l.name for l in legs]))[self.abducts]
        self.n_joints = 2 * len(legs) + int(self.abducts.sum())
        if self.abducts.any() and self.ik is None:
            raise ConfigError("legs with an abduction_joint need gait_parameters.leg_ik (the sideways stroke is "
                              "made in foot coordinates)")
        self.sprawled = params.sprawled_ik
        knees = [l.knee_joint is not None for l in legs]
        if any(knees) and (self.sprawled is None or not all(knees) or self.abducts.any()):
            raise ConfigError("legs with a knee_joint need gait_parameters.sprawled_ik, a knee_joint on every leg "
                              "and no abduction_joint (a coxa, femur and tibia per leg)")
        if self.sprawled is not None:
            if not all(knees):
                raise ConfigError("gait_parameters.sprawled_ik needs a knee_joint (the tibia) on every leg")
            names = [l.name for l in legs]
            self.centres, self.yaw = self.sprawled.mount_arrays(names)
            self.neutral = self.sprawled.neutral_feet(names)
            # the coxa's turn that moves the foot forward: clockwise on the left (a foot at +y), else counter-clockwise
            self.forward_sign = np.where(np.sin(self.yaw) > 0.0, -1.0, 1.0)
            self.knee_zero = np.array([l.knee_zero for l in legs])
            self.knee_direction = np.array([l.knee_direction for l in legs])
            self.n_joints = 3 * len(legs)

    @staticmethod
    def leg_phases(phase_rad: float, offsets: np.ndarray) -> np.ndarray:
        """Each leg's phase on the rhythm alone (cycle fraction, 0 = swing onset): the network phase (as a
        cycle fraction) minus the leg's offset."""
        return np.mod(phase_rad / (2.0 * math.pi) - offsets, 1.0)

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The geometry as :func:`scpg.robot.control.targets_jit.leg_targets` reads it: a per-leg table
        (columns of :mod:`~scpg.robot.control.targets_layout`) and a constants array."""
        from scpg.robot.control import targets_layout as tj

        n = len(self.hip_zero)
        legs = np.zeros((n, tj.N_COLUMNS))
        legs[:, tj.HIP_ZERO], legs[:, tj.LIFT_ZERO] = self.hip_zero, self.lift_zero
        legs[:, tj.HIP_DIRECTION], legs[:, tj.LIFT_DIRECTION] = self.hip_direction, self.lift_direction
        legs[:, tj.HIP_GAIN], legs[:, tj.LIFT_GAIN] = self.hip_gain, self.lift_gain
        legs[:, tj.ABDUCTS] = self.abducts
        legs[self.abducts, tj.END] = self.end
        constants = np.zeros(tj.N_CONSTANTS)
        constants[tj.SMOOTH] = float(self.profile == "smooth")
        if self.sprawled is not None:
            ik = self.sprawled
            constants[tj.KIND], constants[tj.GROUND_SPEED] = tj.SPRAWLED, float(ik.ground_speed)
            constants[tj.L0:tj.L7 + 1] = (ik.coxa_m, ik.femur_m, ik.tibia_m, ik.depth_m, ik.stride_m, ik.clearance_m,
                                          ik.turn_stride_rad, ik.swing_out)
            legs[:, tj.CENTRE_X], legs[:, tj.CENTRE_Y], legs[:, tj.YAW] = self.centres[:, 0], self.centres[:, 1], self.yaw
            legs[:, tj.FORWARD_SIGN] = self.forward_sign
            legs[:, tj.KNEE_ZERO], legs[:, tj.KNEE_DIRECTION] = self.knee_zero, self.knee_direction
            legs[:, tj.NEUTRAL_X:tj.NEUTRAL_Z + 1] = self.neutral
        elif self.ik is not None:
            ik = self.ik
            constants[tj.KIND] = tj.LEG_IK
            constants[tj.L0:tj.L5 + 1] = (ik.thigh_m, ik.shank_m, ik.depth_m, ik.stride_m, ik.clearance_m,
                                          ik.turn_stride_m)
        return np.ascontiguousarray(legs), constants

    def targets(self, phase_rad: float, offsets: np.ndarray, duty_factor: float, drives: np.ndarray,
                lift_scale: float, correction=None, turn: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`targets_numpy`'s numbers from one compiled call (:mod:`scpg.robot.control.targets_jit`) where
        numba is: a control step calls it."""
        if not HAVE_NUMBA:   # pragma: no cover - exercised only where numba is absent
            return self.targets_numpy(phase_rad, offsets, duty_factor, drives, lift_scale, correction, turn)
        packed = self.__dict__.get("_packed")
        if packed is None:
            packed = self._packed = (*self.packed(), np.zeros(len(self.hip_zero)),
                                     compiled("scpg.robot.control.targets_jit", "leg_targets"))
        legs, constants, zeros, leg_targets = packed
        n = len(zeros)
        out, leg_phase = np.empty(self.n_joints), np.empty(n)
        if correction is None:
            shift = retract = extra_lift = extension = zeros
        else:
            shift, retract, extra_lift, extension = (_per_leg(a, n) for a in (
                correction.shift, correction.retract, correction.extra_lift, correction.extension))
        leg_targets(legs, constants, float(phase_rad), _per_leg(offsets, n), float(duty_factor), _per_leg(drives, n),
                    float(lift_scale), float(turn), int(correction is not None), shift, retract, extra_lift, extension,
                    out, leg_phase)
        return out, leg_phase

    def targets_numpy(self, phase_rad: float, offsets: np.ndarray, duty_factor: float, drives: np.ndarray,
                      lift_scale: float, correction=None, turn: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets ``[hip_0, lift_0, ..., abduction of the legs that have one]`` (rad) and each leg's
        phase (cycle fraction, 0 = swing onset).

        Leg i's phase is :meth:`leg_phases`; its hip sweep (scaled by ``drives[i]``) and lift (scaled by
        ``lift_scale``) follow :func:`~scpg.robot.control.pattern.leg_trajectory` with ``duty_factor``. With a
        :class:`LegIK` they are the foot's stroke and height, and the joint angles come from its inverse
        kinematics.

        ``correction`` (a :class:`~scpg.robot.control.reflexes.ReflexCorrection`, numbers per leg) shifts each
        leg's phase, raises and pulls back a stumbling swing foot and (IK legs) lengthens or shortens the legs.
        ``turn`` (-1..1, > 0 left) sweeps the feet of legs with an abduction joint across the body
        (:class:`LegIK` ``turn_stride_m``).
        """
        leg_phase = self.leg_phases(phase_rad, offsets)
        if correction is not None:
            leg_phase = np.mod(leg_phase + correction.shift, 1.0)
        x, z = leg_trajectory(leg_phase, duty_factor, self.profile)
        if self.sprawled is not None and self.sprawled.ground_speed:
            x = ground_speed_stroke(leg_phase, duty_factor, x)
        extension = 0.0
        if correction is not None:
            x, z = x - 2.0 * correction.retract, z + correction.extra_lift
            extension = correction.extension
        out = np.empty(self.n_joints)
        if self.sprawled is not None:
            return self._sprawled_targets(out, x, z, drives, lift_scale, extension, turn), leg_phase
        if self.ik is not None:
            ik = self.ik
            depth = ik.depth_m - ik.clearance_m * lift_scale * z
            if correction is not None:
                depth = depth + ik.depth_m * extension
            n = len(offsets)
            if n < self.n_joints:             # abduction: the foot sideways, the sagittal leg as long as it needs
                side = ik.turn_stride_m * turn * self.end * x[self.abducts]
                d = depth[self.abducts] if np.ndim(depth) else np.full(side.size, depth)
                out[2 * n:] = np.arctan2(side, d)
                depth = np.array(depth, dtype=float) * np.ones(n)
                depth[self.abducts] = np.hypot(side, d)
            hip, knee = ik.angles(ik.stride_m * drives * x, depth)
            out[0:2 * n:2] = self.hip_zero + self.hip_direction * hip
            out[1:2 * n:2] = self.lift_direction * knee
            return out, leg_phase
        out[0::2] = self.hip_zero + self.hip_gain * drives * x
        out[1::2] = self.lift_zero + self.lift_gain * lift_scale * z
        return out, leg_phase

    def _sprawled_targets(self, out: np.ndarray, x: np.ndarray, z: np.ndarray, drives: np.ndarray,
                          lift_scale: float, extension, turn: float) -> np.ndarray:
        """:meth:`targets` of sprawled three-joint legs (:class:`SprawledLegIK`): each foot's place in the body frame,
        then the coxa, femur and tibia angles that put it there."""
        ik, n = self.sprawled, len(self.yaw)
        drives = np.asarray(drives, dtype=float) * np.ones(n)
        feet = self.neutral.copy()
        if ik.turn_stride_rad > 0.0:          # a rigid twist: forward at the side drives' mean, yaw by the turn
            feet[:, :2] = twist_stroke(feet[:, :2], x, ik.stride_m * float(np.mean(drives)), ik.turn_stride_rad * turn)
        else:
            feet[:, 0] += x * ik.stride_m * drives
        lift = ik.clearance_m * lift_scale * z
        if ik.swing_out > 0.0:                # out from the coxa axis as it rises (as the lift squared: the foot
            out_ = feet[:, :2] - self.centres  # leaves and meets the ground moving up, not sideways)
            feet[:, :2] += (ik.swing_out * ik.clearance_m * lift_scale * z * z
                            / np.hypot(out_[:, 0], out_[:, 1]))[:, None] * out_
        feet[:, 2] += lift + ik.depth_m * (-np.asarray(extension, dtype=float))
        coxa, femur, bend = ik.angles(feet, self.centres, self.yaw)
        out[0:2 * n:2] = self.hip_zero + self.hip_direction * self.forward_sign * coxa
        out[1:2 * n:2] = self.lift_zero + self.lift_direction * femur
        out[2 * n:] = self.knee_zero + self.knee_direction * bend
        return out
