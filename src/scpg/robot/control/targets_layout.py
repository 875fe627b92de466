"""How :func:`scpg.robot.control.targets_jit.leg_targets` reads a leg geometry (no numba here: the geometry is packed
without importing it)."""

#: Geometry kinds.
JOINT_SPACE, LEG_IK, SPRAWLED = 0, 1, 2
#: Columns of the per-leg table.
(HIP_ZERO, LIFT_ZERO, HIP_DIRECTION, LIFT_DIRECTION, HIP_GAIN, LIFT_GAIN, ABDUCTS, END, CENTRE_X, CENTRE_Y, YAW,
 FORWARD_SIGN, KNEE_ZERO, KNEE_DIRECTION, NEUTRAL_X, NEUTRAL_Y, NEUTRAL_Z) = range(17)
N_COLUMNS = 17
#: Positions in the constants array: the kind, the lift profile (1: smooth), the swing's ground-speed stroke
#: (1: on), then the IK's lengths (LegIK: thigh, shank, depth, stride, clearance, turn stride; SprawledLegIK:
#: coxa, femur, tibia, depth, stride, clearance, turn stride (rad), swing out).
KIND, SMOOTH, GROUND_SPEED, L0, L1, L2, L3, L4, L5, L6, L7 = range(11)
N_CONSTANTS = 11
