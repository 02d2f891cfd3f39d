"""The perturbed-stance reset every simulated run starts from (stand, trot, transitions, demo)."""

from __future__ import annotations

import mujoco
import numpy as np

from arrl.model.attitude import quat_from_matrix
from arrl.model.poses import Pose, stance
from arrl.sim.simulator import Simulator


def settle_in_stance(sim: Simulator, pose: str | Pose, rng: np.random.Generator | None = None,
                     perturbation: float = 0.05, settle_s: float = 0.5, drop: float = 0.005,
                     heading: float = 0.0, random_heading: bool = False) -> np.ndarray:
    """Reset into a stance with every joint perturbed by U(+-perturbation) rad, ``drop`` m above the
    floor, turned by ``heading`` rad about the vertical, and settle for ``settle_s`` under the joint
    PD on the stance targets. Returns the stance targets (12,), held.

    Args:
        pose: a stance name (:data:`arrl.model.poses.STANCES`, "quad" too) or a :class:`Pose`.
        random_heading: draw the heading from ``rng`` instead, uniform in [-pi, pi), after the joints.
    """
    pose = stance(pose, sim.params) if isinstance(pose, str) else pose
    rng = rng if rng is not None else np.random.default_rng()
    q0 = pose.q + rng.uniform(-perturbation, perturbation, pose.q.shape)
    if random_heading:
        heading = rng.uniform(-np.pi, np.pi)
    quat = pose.base_quat
    if heading:
        c, s = np.cos(heading), np.sin(heading)
        turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, pose.base_quat)
        quat = quat_from_matrix(turn @ rot.reshape(3, 3))
    sim.reset(q0, pose.base_pos + [0.0, 0.0, drop], quat)
    sim.command(pose.q)
    sim.step(sim.ticks(settle_s))  # none for settle_s = 0
    return pose.q.copy()
