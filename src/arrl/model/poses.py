"""The two stances as whole-robot configurations (joint angles, torso pose), from kinematics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arrl.model.kinematics import StandingGeometry, leg_fk, standing_hip, standing_pitch
from arrl.model.params import LEG_NAMES, RobotParams
from arrl.model.attitude import matrix_from_rpy, quat_from_matrix
from arrl.robots import DEFAULT_PARAMS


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


def quadruped_stance(params: RobotParams = DEFAULT_PARAMS, leg=None) -> Pose:
    """All four feet on the floor, torso level; ``leg`` None: the robot's stance leg."""
    leg = params.stance.quadruped_leg if leg is None else leg
    return _on_floor(np.tile(np.asarray(leg, float), 4), 0.0, LEG_NAMES, params)


def biped_hind_leg(k: float | None = None, knee: float | None = None, params: RobotParams = DEFAULT_PARAMS):
    """(hip, knee, torso pitch) of the bipedal stance by the standing equation (eq. 1); ``k`` and
    ``knee`` None: the robot's stance's."""
    k = params.stance.k if k is None else k
    knee = params.stance.biped_knee if knee is None else knee
    geometry = StandingGeometry.from_params(params)
    hip = float(standing_hip(knee, k, geometry))
    return hip, knee, float(standing_pitch(hip, knee, geometry))


def biped_stance(k: float | None = None, knee: float | None = None, params: RobotParams = DEFAULT_PARAMS) -> Pose:
    """Standing on the hind toes and sticks, torso pitched up, front legs raised."""
    hip, knee, pitch = biped_hind_leg(k, knee, params)
    front = params.stance.biped_front_leg
    q = np.concatenate([front, front, (0.0, hip, knee), (0.0, hip, knee)])
    return _on_floor(q.astype(float), pitch, ("RR", "RL"), params)


STANCES = {"quadruped": quadruped_stance, "biped": biped_stance}  # the stances by name
STANCE_ALIASES = {"quad": "quadruped"}  # older spellings, still accepted


def stance(name: str, params: RobotParams = DEFAULT_PARAMS) -> Pose:
    """The stance called ``name`` (a key of :data:`STANCES`, or an alias) for the robot ``params``."""
    key = STANCE_ALIASES.get(name, name)
    if key not in STANCES:
        raise ValueError(f"unknown stance {name!r}; choose from {', '.join(STANCES)}")
    return STANCES[key](params=params)
