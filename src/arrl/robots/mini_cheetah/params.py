"""The MIT Mini Cheetah with the paper's supporting sticks: its parameter set.

Values are MIT Cheetah-Software's ``MiniCheetah.h`` (and its actuator model) unless the comment
says otherwise; link values are the left side's (:mod:`arrl.model.params` has the conventions).
"""

from __future__ import annotations

import numpy as np

from arrl.model.params import HIND_LEGS, HardwareMap, MotorParams, RigidPart, RobotParams, StanceParams, StickParams, e6

# MiniCheetah.h rotors; the Cheetah-Software actuator model's kt and winding resistance, a 24 V battery
_ROTOR = dict(rotor_mass=0.055, rotor_inertia_spin=63e-6, rotor_inertia_transverse=33e-6,
              kt=0.05, resistance=0.173, battery_voltage=24.0)

PARAMS = RobotParams(
    name="mini_cheetah",
    body=RigidPart(3.3, (0.0, 0.0, 0.0), ((0.011253, 0, 0), (0, 0.036203, 0), (0, 0, 0.042673))),
    body_size=(0.38, 0.098, 0.10),
    abad_location=(0.19, 0.049, 0.0),
    abad_link=RigidPart(0.54, (0.0, 0.036, 0.0), e6(((381, 58, 0.45), (58, 560, 0.95), (0.45, 0.95, 444)))),
    hip_offset=0.062,
    thigh=RigidPart(0.634, (0.0, 0.016, -0.02), e6(((1983, 245, 13), (245, 2103, 1.5), (13, 1.5, 408)))),
    thigh_length=0.209,
    shank=RigidPart(0.064, (0.0, 0.0, -0.061), e6(((245, 0, 0), (0, 248, 0), (0, 0, 6)))),
    shank_length=0.195,
    foot_y_offset=0.004,
    foot_radius=0.0175,  # MIT Cheetah-Software: 0.015-0.0175
    foot_mass=0.01,  # "small mass"; our estimate of the rubber foot
    knee_radius=0.02,  # ours: a sphere the size of the knee joint
    abad_motor=MotorParams(gear_ratio=6.0, torque_limit=18.0, **_ROTOR),
    hip_motor=MotorParams(gear_ratio=6.0, torque_limit=18.0, **_ROTOR),
    knee_motor=MotorParams(gear_ratio=9.33, torque_limit=26.0, **_ROTOR),
    abad_range=(-1.6, 1.6),
    hip_range=(-2.6, 2.6),
    knee_range=(-2.6, 2.6),
    # the paper's stick (section II-A): 0.152 m long; its offset gives the original's gamma = 0.9721 rad;
    # its mass is not published: a 3D-printed bar of this size, our estimate
    stick=StickParams(length=0.152, width=0.02, thickness=0.01, offset_below_knee=0.1075, mass=0.03),
    stance=StanceParams(
        quadruped_leg=(0.0, -0.8, 1.6),  # holds 10 s at 0.29 m (tests/test_stance.py)
        biped_knee=-1.0,  # the bipedal stance from the standing equation with knee -1 rad
        biped_front_leg=(0.0, -np.pi / 2, 0.998),  # the original: front legs at the end of the stand-up
        k=0.51,  # centres the CoM over the equivalent foot (docs/model.md)
    ),
    position_kp=80.0,  # the original code's position-mode gains
    position_kd=1.0,
    sticks_on=HIND_LEGS,
    ground_friction=1.0,  # measured: the tuned gaits fall at 0.5-0.6, fine at 0.8-1.0
    hardware=HardwareMap(),  # the model is built in Cheetah-Software's conventions: the identity
)

# where each figure of `arrl model` comes from (the comments above give every value's)
SOURCES = {
    "total_mass": "MiniCheetah.h link and rotor masses + our foot (0.01 kg) and stick (0.03 kg) estimates",
    "joint_ranges": "MIT Cheetah-Software",
    "torque_limits": "MIT Cheetah-Software: 18 N m abad and hip, 26 N m knee",
    "stall_torques": "the Cheetah-Software actuator model (kt 0.05 N m/A, 0.173 ohm) at 24 V",
    "armature": "MiniCheetah.h rotor inertia times the gear ratio squared",
    "stick": "the paper (section II-A): 0.152 m, offset for the original's gamma 0.9721 rad",
    "stance": "ours: held 10 s (tests/test_stance.py); k centres the CoM (docs/model.md)",
    "position_gains": "the original code's 80 N m/rad, 1 N m s/rad",
}
