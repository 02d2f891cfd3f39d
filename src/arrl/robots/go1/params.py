"""The Unitree Go1 as one typed parameter set, in the model's (MIT Cheetah-Software) conventions.

Sources, read for their facts only:
  [M] MuJoCo Menagerie ``unitree_go1/go1.xml`` (BSD-3), commit 28ffb48b5c1d409a37fbfbb01c023c12e61cdefd.
  [U] Unitree's ``unitree_ros`` ``robots/go1_description/urdf/go1.urdf``, commit 4590b76ec8fb2412cdbe21c82044a07131e181e3.
  [L] mjlab ``asset_zoo/robots/unitree_go1/go1_constants.py``: the gear ratio (no figure in [M] or [U]).
Menagerie gives each inertia as quat + diaginertia; here it is R diag R^T in the link frame
(:func:`menagerie_inertia`). Menagerie's links are lumped: its hip (abad) link is [U]'s hip (0.591 kg)
plus the hip rotor (0.089 kg), its thigh [U]'s thigh plus the knee rotor, its calf [U]'s calf plus
the foot (0.06 kg); so ``rotors_in_links`` is set and the foot has no mass of its own. Total
12.74 kg, 12.80 kg with the sticks. Joint damping and friction stay 0 as for the Mini Cheetah
(Menagerie's 1-2 N m s/rad and 0.2 N m are its own tuning); the floor friction is the project's. Unitree's thigh and calf turn about +y, the model's hip and knee about -y, both zero
with the leg straight down: a Unitree angle is minus the model's, which ``hardware`` says.
"""

from __future__ import annotations

import mujoco
import numpy as np

from arrl.model.params import HardwareMap, MotorParams, RigidPart, RobotParams, StanceParams, StickParams


def menagerie_inertia(quat, diaginertia) -> tuple[tuple[float, float, float], ...]:
    """Full inertia in the link frame from MJCF's principal frame (quat, w first) and moments."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat, float))
    rot = rot.reshape(3, 3)
    return tuple(map(tuple, rot @ np.diag(diaginertia) @ rot.T))


# Drive: no-load speed V / (gear kt) and stall torque gear kt V / R set to the published joint
# speed limit [U] and peak torque [M, U] at the project's 24 V (only the curve's two ends matter:
# V cancels), so kt = V / (gear w_max), R = V^2 / (w_max tau_max): derived, a linear motor curve.
_V = 24.0
_ROTOR = dict(rotor_mass=0.089, rotor_inertia_spin=0.000111842, rotor_inertia_transverse=5.9647e-05)  # [U] *_rotor links
_HIP_GEAR = 6.0  # [L]
_KNEE_GEAR = _HIP_GEAR * 1.5  # [L]; 1.5 = [U]'s torque ratio 35.55 / 23.7 and speed ratio 30.1 / 20.06
_HIP_TAU, _HIP_SPEED = 23.7, 30.1  # N m [M, U], rad/s [U]
_KNEE_TAU, _KNEE_SPEED = 35.55, 20.06  # N m [M, U], rad/s [U]


def _motor(gear: float, torque: float, speed: float) -> MotorParams:
    return MotorParams(gear_ratio=gear, torque_limit=torque, kt=_V / (gear * speed),  # derived
                       resistance=_V * _V / (speed * torque), battery_voltage=_V, **_ROTOR)  # derived


# The supporting sticks, sized by the Mini Cheetah's rule (the paper's two aims, section II-A):
# the equivalent foot the same fraction of the leg, l / (b + c) = 0.172 / 0.404 -> l = 0.181 m, and
# gamma chosen for the Go1's branch. Its knee never passes a straight leg (model 0.888..2.818 rad),
# so the stick projects backward and the robot stands on the positive branch. There the hind hip
# lies c cos gamma + b cos(gamma + knee) behind the toe: the stand-up's squat, CoM over the hind
# feet with the front feet still on the floor, wants it far behind, hence a small gamma = 0.35
# (0.5 first; README.md). A backward stick meets the floor once the shank leans toe-forward past
# pi/2 - gamma = 1.22 rad: 0.52 rad and 0.093 m under the tip in the quadruped stance (0.7 rad).
# Length and offset follow from gamma and l by StandingGeometry.from_params run backward (mm).
GO1_STICK = StickParams(length=0.084, width=0.02, thickness=0.01, offset_below_knee=0.046, mass=0.03,
                        direction=-1.0)

_ABAD_LINK = RigidPart(0.68, (-0.0049166, -0.00762615, -8.865e-05),  # [M] FL_hip (left)
                       menagerie_inertia((0.482891, 0.495027, 0.514169, 0.507341), (0.000734064, 0.000468438, 0.000398719)))

PARAMS = RobotParams(
    name="go1",
    body=RigidPart(5.204, (0.0223, 0.002, -0.0005),  # [M] trunk
                   menagerie_inertia((-0.00342088, 0.705204, 0.000106698, 0.708996), (0.0716565, 0.0630105, 0.0168101))),
    body_size=(0.3762, 0.0935, 0.114),  # [U] trunk collision box
    abad_location=(0.1881, 0.04675, 0.0),  # [M] FL_hip body
    abad_link=_ABAD_LINK,
    hind_abad_link=_ABAD_LINK.mirror_x(),  # [M] RL_hip: the front one mirrored front to back
    hip_offset=0.08,  # [M] FL_thigh at (0, 0.08, 0)
    thigh=RigidPart(1.009, (-0.00304722, -0.019315, -0.0305004),  # [M] FL_thigh
                    menagerie_inertia((0.753383, 0.0775126, -0.0272313, 0.65243), (0.00478717, 0.00460903, 0.000709268))),
    thigh_length=0.213,  # [M] calf body at (0, 0, -0.213)
    # [M] calf, with the foot's mass; [M] uses it unmirrored on both sides (y 0.001 m), we mirror it
    shank=RigidPart(0.195862, (0.00429862, 0.000976676, -0.146197),
                    menagerie_inertia((0.691246, 0.00357467, 0.00511118, 0.722592), (0.00149767, 0.00148468, 3.58427e-05))),
    shank_length=0.213,  # [M] foot at (0, 0, -0.213)
    foot_y_offset=0.0,  # [M]
    foot_radius=0.023,  # [M] foot sphere
    foot_mass=0.0,  # in [M]'s calf ([U]: 0.06 kg foot link)
    knee_radius=0.02,  # [M] has no knee geom; the Mini Cheetah's, about [M]'s thigh capsule (0.015) and housing
    abad_motor=_motor(_HIP_GEAR, _HIP_TAU, _HIP_SPEED),
    hip_motor=_motor(_HIP_GEAR, _HIP_TAU, _HIP_SPEED),
    knee_motor=_motor(_KNEE_GEAR, _KNEE_TAU, _KNEE_SPEED),
    abad_range=(-0.863, 0.863),  # [M, U]
    hip_range=(-4.501, 0.686),  # [M, U] thigh -0.686..4.501 about +y, negated
    knee_range=(0.888, 2.818),  # [M, U] calf -2.818..-0.888 about +y, negated
    stick=GO1_STICK,
    hardware=HardwareMap(sign=(1.0, -1.0, -1.0) * 4),  # Unitree's thigh and calf turn about +y
    stance=StanceParams(
        quadruped_leg=(0.0, -0.6, 1.3),  # scanned: the lowest stance whose trot keeps the sticks off (README.md)
        biped_knee=1.45,  # its stance pitch 1.258 rad is about the Mini Cheetah's 1.266 (README.md)
        k=0.524,  # centres the whole-body CoM over the equivalent foot (README.md)
        biped_front_leg=(0.0, -np.pi / 2, 0.998),  # the Mini Cheetah's arms: inside the Go1's ranges
    ),
    position_kp=200.0,  # scanned (README.md): the bipedal stance sags onto the front feet at 80-120
    position_kd=2.0,
    rotors_in_links=True,
)

# where each figure of `arrl model --robot go1` comes from (the comments above give every value's)
SOURCES = {
    "total_mass": "[M] trunk, hip, thigh and calf bodies (rotors and feet lumped in) + the two sticks (ours, 0.03 kg each)",
    "joint_ranges": "[M, U] joint ranges; hip and knee negated (Unitree's thigh and calf turn about +y)",
    "torque_limits": "[M, U] 23.7 N m hip and thigh, 35.55 N m calf",
    "stall_torques": "derived: the torque limits at zero speed (a linear curve through [U]'s speed limits)",
    "armature": "[U] rotor inertias times the gear ratio squared ([L]: gear 6, knee x 1.5)",
    "stick": "ours: sized by the paper's rule (section II-A, eq. 1), projecting backward (README.md)",
    "stance": "ours: scanned and centred by eq. 1 (README.md)",
    "position_gains": "ours: scanned so that the bipedal stance holds (README.md)",
}
