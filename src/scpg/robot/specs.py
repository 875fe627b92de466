"""How the sCPG drives each robot: legs, joints, gait, gains and clocks (no MuJoCo needed).

``scpg live`` reads these on a robot's own computer to emit the same joint targets as the
simulation; :mod:`scpg.robot.models` adds the MuJoCo environments.
"""

from __future__ import annotations

from dataclasses import dataclass

from scpg.errors import check_choice, check_number
from scpg.robot.gait import GaitParameters, Leg, LegIK


@dataclass(frozen=True)
class RobotSpec:
    """How the sCPG drives one robot.

    Parameters
    ----------
    name : ``quadruped``, ``hexapod`` or ``biped``.
    gait : key of :data:`~scpg.robot.gait.GAITS`.
    legs : hip/lift joints, foot geom and joint conventions of every leg.
    gait_parameters : motor filter and amplitudes (rad).
    kp : PD stiffness, N m / rad; kd : PD damping, N m s / rad.
    time_scale : robot seconds per network second (1 = the network runs in the robot's time).
    timestep_s : physics step, s; frame_skip : physics steps per control step.
    min_height_m : the body is fallen below this height (m) ...
    min_upright : ... or when the z component of its up axis falls below this.
    notes : where the model comes from (copied into every walk's summary).
    feedforward : ``(velocity, inertia)`` fractions (0..1): the targets' velocity times ``kd`` and their
        acceleration times the joint's inertia (the mass matrix's diagonal, armature included) are added
        to the PD torque in these proportions, so the joints track the gait instead of lagging it.
    load_acceptance : ``(gain, fraction)``: the lift joint's PD gains (kp, and kd as its square root)
        start each stance at ``gain`` times their value and reach it after ``fraction`` of the stance,
        so a landing foot takes the load over from the leaving one instead of snatching it;
        ``None``: constant gains.
    """

    name: str
    gait: str
    legs: tuple[Leg, ...]
    gait_parameters: GaitParameters
    kp: float
    kd: float
    time_scale: float
    timestep_s: float
    frame_skip: int
    min_height_m: float
    min_upright: float = 0.3
    body: str = "torso"
    notes: str = ""
    feedforward: tuple[float, float] = (0.0, 0.0)
    load_acceptance: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for what, value in zip(("velocity", "inertia"), self.feedforward):
            check_number(f"{self.name}.feedforward {what}", value, low=0.0, high=1.0)
        if self.load_acceptance is not None:
            gain, fraction = self.load_acceptance
            check_number(f"{self.name}.load_acceptance gain", gain, low=0.0, high=1.0)
            check_number(f"{self.name}.load_acceptance fraction", fraction, low=1e-3, high=1.0)

    @property
    def control_dt_s(self) -> float:
        return self.timestep_s * self.frame_skip

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j for leg in self.legs for j in (leg.hip_joint, leg.lift_joint))


# Ant-v5: forward is +x. hip_i rotate about z; ankle_i bend the lower leg down for |angle| up.
# Leg 1 (+x+y) = LF, 4 (+x-y) = RF, 2 (-x+y) = LH, 3 (-x-y) = RH (checked in docs/model.md).
_ANT_LEGS = (
    Leg("LF", "hip_1", "ankle_1", "left_ankle_geom", 0.0, 1.0, -1.0, -1.0),
    Leg("RF", "hip_4", "ankle_4", "fourth_ankle_geom", 0.0, 1.0, 1.0, -1.0),
    Leg("LH", "hip_2", "ankle_2", "right_ankle_geom", 0.0, -1.0, -1.0, 1.0),
    Leg("RH", "hip_3", "ankle_3", "third_ankle_geom", 0.0, -1.0, 1.0, 1.0),
)
_QUAD_LEGS = tuple(Leg(n, f"hip_{n}", f"knee_{n}", f"foot_{n}") for n in ("LF", "RF", "LH", "RH"))
_HEX_LEGS = tuple(Leg(n, f"hip_{n}", f"lift_{n}", f"foot_{n}", 0.0, 0.0, -1.0 if n[0] == "L" else 1.0, 1.0)
                  for n in ("L1", "L2", "L3", "R1", "R2", "R3"))
_BIPED_LEGS = tuple(Leg(n, f"hip_{n}", f"knee_{n}", f"foot_{n}", 0.0, 0.15, 1.0, 1.0) for n in ("L", "R"))

# The gains, clocks and trajectories below meet the gait targets of docs/robots.md on seeds the
# tuning never saw ("Gait quality, measured"); `benchmarks/gait_targets.py` remeasures them.
ROBOTS: dict[str, RobotSpec] = {
    "quadruped": RobotSpec("quadruped", "trot", _QUAD_LEGS,
                           GaitParameters(leg_ik=LegIK(0.16, 0.16, 0.27, 0.045, 0.06)),
                           kp=15.0, kd=0.5, time_scale=1.65, timestep_s=0.002, frame_skip=5, min_height_m=0.12,
                           feedforward=(0.3, 0.15), load_acceptance=(0.5, 0.4),
                           notes="scpg/assets/quadruped.xml"),
    "hexapod": RobotSpec("hexapod", "tripod", _HEX_LEGS,
                         GaitParameters(hip_amplitude_rad=0.35, lift_amplitude_rad=0.5),
                         kp=4.0, kd=0.08, time_scale=3.25, timestep_s=0.002, frame_skip=5, min_height_m=0.05,
                         feedforward=(0.45, 0.75), load_acceptance=(0.2, 0.4),
                         notes="scpg/assets/hexapod.xml"),
    "biped": RobotSpec("biped", "biped", _BIPED_LEGS,
                       GaitParameters(leg_ik=LegIK(0.24, 0.24, 0.42, 0.12, 0.06)),
                       kp=60.0, kd=2.0, time_scale=3.6, timestep_s=0.002, frame_skip=5, min_height_m=0.3,
                       feedforward=(0.3, 0.15), load_acceptance=(0.3, 0.3),
                       notes="scpg/assets/planar_biped.xml, torso on a planarising boom"),
    "ant": RobotSpec("ant", "trot", _ANT_LEGS, GaitParameters(hip_amplitude_rad=0.4, lift_amplitude_rad=0.4,
                                                             mapping="drive"),
                     kp=200.0, kd=20.0, time_scale=2.0, timestep_s=0.005, frame_skip=2, min_height_m=0.26,
                     notes="Gymnasium MuJoCo Ant-v5 (timestep set to 5 ms, RK4)"),
}

def robot_spec(name: str) -> RobotSpec:
    return ROBOTS[check_choice("model", name, list(ROBOTS))]


