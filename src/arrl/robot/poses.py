"""The two stances as whole-robot configurations (joint angles, torso pose), from kinematics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrl.robot.kinematics import StandingGeometry, leg_fk, standing_hip, standing_pitch
from arrl.robot.params import LEG_NAMES, MINI_CHEETAH, RobotParams
from arrl.robot.attitude import matrix_from_rpy, quat_from_matrix

QUADRUPED_STANCE_LEG = (0.0, -0.8, 1.6)  # abad, hip, knee (holds 10 s at 0.29 m, tests/test_stance.py)
BIPED_KNEE = -1.0  # the bipedal stance from the standing equation with knee -1 rad
BIPED_FRONT_LEG = (0.0, -np.pi / 2, 0.998)  # the original: front legs at the end of the stand-up
DEFAULT_K = 0.51  # CoM fraction along the torso that centres it over the equivalent foot (docs/model.md)


@dataclass(frozen=True)
class Pose:
    """Joint angles (12,) and the torso pose that puts the robot's support on the floor."""

    q: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    pitch: float  # nose-up positive


def _on_floor(q: np.ndarray, pitch: float, support_legs, params: RobotParams) -> Pose:
    rot = matrix_from_rpy(0.0, pitch, 0.0)
    feet = np.array([rot @ leg_fk(leg, q[3 * i: 3 * i + 3], params) for i, leg in enumerate(LEG_NAMES)])
    support = [LEG_NAMES.index(leg) for leg in support_legs]
    base = np.array([0.0, 0.0, params.foot_radius - feet[support, 2].min()])
    return Pose(q=q, base_pos=base, base_quat=quat_from_matrix(rot), pitch=float(pitch))


def quadruped_stance(params: RobotParams = MINI_CHEETAH, leg=QUADRUPED_STANCE_LEG) -> Pose:
    """All four feet on the floor, torso level."""
    return _on_floor(np.tile(np.asarray(leg, float), 4), 0.0, LEG_NAMES, params)


def biped_hind_leg(k: float = DEFAULT_K, knee: float = BIPED_KNEE, params: RobotParams = MINI_CHEETAH):
    """(hip, knee, torso pitch) of the bipedal stance by the standing equation (eq. 1)."""
    geometry = StandingGeometry.from_params(params)
    hip = float(standing_hip(knee, k, geometry))
    return hip, knee, float(standing_pitch(hip, knee, geometry))


def biped_stance(k: float = DEFAULT_K, knee: float = BIPED_KNEE, params: RobotParams = MINI_CHEETAH) -> Pose:
    """Standing on the hind toes and sticks, torso pitched up, front legs raised."""
    hip, knee, pitch = biped_hind_leg(k, knee, params)
    q = np.concatenate([BIPED_FRONT_LEG, BIPED_FRONT_LEG, (0.0, hip, knee), (0.0, hip, knee)])
    return _on_floor(q.astype(float), pitch, ("RR", "RL"), params)


STANCES = {"quadruped": quadruped_stance, "biped": biped_stance}  # the stances by name
STANCE_ALIASES = {"quad": "quadruped"}  # older spellings, still accepted


def stance(name: str, params: RobotParams = MINI_CHEETAH) -> Pose:
    """The stance called ``name`` (a key of :data:`STANCES`, or an alias) for the robot ``params``."""
    key = STANCE_ALIASES.get(name, name)
    if key not in STANCES:
        raise ValueError(f"unknown stance {name!r}; choose from {', '.join(STANCES)}")
    return STANCES[key](params=params)
