"""The single-rigid-body model of convex MPC (Di Carlo et al. 2018, section III).

The robot is one rigid body of the whole robot's mass and inertia, pushed by the four ground
reaction forces ``f_i`` at the feet ``r_i`` (relative to the CoM). Its state is

    x = (Theta, p, omega, p_dot)  in R^12:  Z-Y-X Euler angles (roll, pitch, yaw), CoM position,
                                            world angular velocity, CoM velocity.

Linearised about the yaw (paper eq. 16-17): ``Theta_dot = Rz(psi)^T omega`` and
``I_world = Rz(psi) I_body Rz(psi)^T``, exact for a level body. The project's own rpy (Y-Z-X,
pitch nose-up, :mod:`arrl.model.attitude`) serves the bipedal torso; this model keeps the usual
Z-Y-X angles internally and converts from the body-to-world rotation here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from arrl.model.params import LEG_NAMES, leg_front, leg_side

GRAVITY = 9.81
N_STATE = 12  # roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz
N_FORCE = 12  # (fx, fy, fz) per foot, LEG_NAMES order


def euler_zyx(rot: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) with ``rot = Rz(yaw) Ry(pitch) Rx(roll)``; pitch nose-DOWN positive."""
    return np.array([
        np.arctan2(rot[2, 1], rot[2, 2]),
        -np.arcsin(np.clip(rot[2, 0], -1.0, 1.0)),
        np.arctan2(rot[1, 0], rot[0, 0]),
    ])


def yaw_rotations(yaw: np.ndarray) -> np.ndarray:
    """Rz(yaw) for each entry of ``yaw`` (n,), shape (n, 3, 3)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((len(yaw), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = cy, -sy, sy, cy, 1.0
    return rot


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v]x for v (..., 3), shape (..., 3, 3)."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


@dataclass(frozen=True)
class DiscreteDynamics:
    """``x[k+1] = A_k x[k] + B_k u[k] + c`` over a horizon, as the blocks that vary.

    Exact zero-order hold: the continuous A is nilpotent (A^2 = 0), so exp(A dt) = I + A dt and
    B_d = (I dt + A dt^2 / 2) B. Only the yaw- and foot-dependent blocks are stored.
    """

    theta_omega: np.ndarray  # (N, 3, 3): dt Rz^T, Theta rows / omega columns of A_k
    omega_force: np.ndarray  # (N, 4, 3, 3): dt I_w^-1 [r_i]x, omega rows of B_k per foot
    theta_force: np.ndarray  # (N, 4, 3, 3): dt^2/2 Rz^T I_w^-1 [r_i]x, Theta rows of B_k per foot
    vel_force: float  # dt / m (times identity), velocity rows of B_k
    pos_force: float  # dt^2 / (2 m), position rows of B_k
    pos_vel: float  # dt (times identity), position rows / velocity columns of A_k
    gravity: np.ndarray  # (12,) the affine term c


@dataclass(frozen=True)
class SingleRigidBody:
    """Mass, body-frame inertia about the CoM and the CoM's offset from the torso centre."""

    mass: float
    inertia: np.ndarray  # (3, 3) body frame, about the CoM
    com_offset: np.ndarray  # (3,) CoM in the torso frame, from the torso centre

    @classmethod
    def from_model(cls, model: mujoco.MjModel, q: np.ndarray, inertia: str = "pinned_feet") -> "SingleRigidBody":
        """The whole robot as one body, from the MuJoCo model itself, joints at ``q``, torso level.

        ``inertia`` picks the rotational inertia:

        - ``"composite"``: every link locked to the torso (parallel-axis sum about the CoM);
        - ``"pinned_feet"``: what the torso actually presents under this controller, with the four
          feet pinned to the floor and the legs torque-controlled: the constrained dynamics'
          response of the torso's angular acceleration to foot forces mapped through ``-J^T f``.
          About roll the legs do not turn with the torso, so this is about a third of the
          composite value; pitch and yaw nearly agree. Feeding the MPC the composite roll inertia
          makes it push about 2.5 times too hard in roll and oscillate.
        """
        if inertia not in ("composite", "pinned_feet"):
            raise ValueError(f"inertia must be 'composite' or 'pinned_feet', got {inertia!r}")
        if not np.allclose(model.opt.gravity, (0.0, 0.0, -GRAVITY)):
            raise ValueError(f"the MPC model assumes gravity (0, 0, -{GRAVITY}), the model has {model.opt.gravity}")
        data = mujoco.MjData(model)
        data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        data.qpos[7:] = q
        mujoco.mj_forward(model, data)
        trunk = model.body("trunk").id
        com = data.subtree_com[trunk].copy()
        composite = np.zeros((3, 3))
        for body in range(1, model.nbody):
            rot = data.ximat[body].reshape(3, 3)
            r = data.xipos[body] - com
            composite += rot @ np.diag(model.body_inertia[body]) @ rot.T
            composite += model.body_mass[body] * (r @ r * np.eye(3) - np.outer(r, r))
        chosen = composite if inertia == "composite" else _pinned_feet_inertia(model, data, com)
        return cls(mass=float(model.body_subtreemass[trunk]), inertia=chosen, com_offset=com - data.xpos[trunk])

    @cached_property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia)

    def discretise(self, yaw: np.ndarray, feet_rel: np.ndarray, dt: float) -> DiscreteDynamics:
        """The horizon's dynamics for reference yaws (N,) and feet relative to the CoM (N, 4, 3)."""
        rz = yaw_rotations(yaw)
        rz_t = np.transpose(rz, (0, 2, 1))
        inertia_world_inv = rz @ self.inertia_inv @ rz_t  # (N, 3, 3)
        torque_per_force = inertia_world_inv[:, None] @ skew(feet_rel)  # (N, 4, 3, 3)
        gravity = np.zeros(N_STATE)
        gravity[5] = -0.5 * GRAVITY * dt * dt
        gravity[11] = -GRAVITY * dt
        return DiscreteDynamics(
            theta_omega=dt * rz_t,
            omega_force=dt * torque_per_force,
            theta_force=0.5 * dt * dt * (rz_t[:, None] @ torque_per_force),
            vel_force=dt / self.mass,
            pos_force=0.5 * dt * dt / self.mass,
            pos_vel=dt,
            gravity=gravity,
        )


def _pinned_feet_inertia(model: mujoco.MjModel, data: mujoco.MjData, com: np.ndarray) -> np.ndarray:
    """Torque about the CoM over the torso's angular acceleration, feet pinned, legs torque-driven.

    For three probe force sets (pure roll, pitch and yaw torques), solve the constrained
    dynamics ``M qdd = S^T tau + Jc^T lambda, Jc qdd = 0`` with ``tau = -Jc_legs^T f`` (the
    controller's stance law) and read the torso's angular acceleration.
    """
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    sites = [model.site(f"{leg}_foot").id for leg in LEG_NAMES]
    jac = np.zeros((3 * len(sites), model.nv))
    for i, site in enumerate(sites):
        mujoco.mj_jacSite(model, data, jac[3 * i: 3 * i + 3], None, site)
    feet = data.site_xpos[sites] - com
    side = np.array([leg_side(leg) for leg in LEG_NAMES])
    front = np.array([leg_front(leg) for leg in LEG_NAMES])
    probes = np.zeros((3, len(sites), 3))
    probes[0, :, 2] = side  # left up, right down: roll
    probes[1, :, 2] = -front  # hind up, front down: pitch
    probes[2, :, 0] = -side  # right forward, left back: yaw
    m_inv = np.linalg.inv(mass_matrix)
    constraint = jac @ m_inv @ jac.T
    torques, accelerations = [], []
    for forces in probes:
        tau = np.zeros(model.nv)
        tau[6:] = -jac[:, 6:].T @ forces.ravel()
        lam = -np.linalg.solve(constraint, jac @ m_inv @ tau)
        qacc = m_inv @ (tau + jac.T @ lam)
        torques.append(np.cross(feet, forces).sum(axis=0))
        accelerations.append(qacc[3:6])  # torso angular acceleration (body = world axes here)
    inertia = np.array(torques).T @ np.linalg.inv(np.array(accelerations).T)
    return 0.5 * (inertia + inertia.T)
