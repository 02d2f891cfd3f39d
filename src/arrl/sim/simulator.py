"""The simulator layer: MuJoCo stepping under the robot's leg-controller law, and state read-out.

A :class:`Simulator` is a :class:`~arrl.model.interface.Robot`: every controller of the project
reads it with :meth:`Simulator.read` and commands it with :meth:`Simulator.send`, the real
robot's leg-controller interface ``(q_des, qd_des, kp, kd, tau_ff)`` per joint, one row of
``q_des`` per physics tick. The law ``tau = kp (q_des - q) + kd (qd_des - qd) + tau_ff`` with the
torque clamp and the 24 V torque-speed curve is evaluated by MuJoCo's actuators at every tick
(see :mod:`arrl.model.builder`), so stepping many ticks is one C call. Resets (spawning the robot
in a pose) are the simulator's alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from arrl.model.interface import LegCommand, RobotReading, RobotState
from arrl.model.builder import ModelOptions, build_model
from arrl.model.params import HIND_LEGS, JOINT_NAMES, LEG_NAMES, RobotParams
from arrl.model.attitude import rpy_scalar
from arrl.robots import DEFAULT_PARAMS

N_JOINTS = len(JOINT_NAMES)
FALL_GEOM_KINDS = ("abad", "thigh", "knee")  # with the body: their floor contact is a fall
# MuJoCo checks qpos/qvel/qacc after every step and, on NaN or blow-up, warns and resets
# the state: these three counters are how a divergence stays visible.
_BAD_WARNINGS = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1)
assert _BAD_WARNINGS.stop - _BAD_WARNINGS.start == 3
_FALL_ROLE = len(LEG_NAMES) + len(HIND_LEGS)  # geom role code of the fall geoms (Simulator._geom_role)


class SimulationUnstable(RuntimeError):
    """The physics went non-finite: a failure to report, never figures of a reset simulation."""


@dataclass
class _Gains:
    kp: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    kd: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))


class Simulator:
    """One robot on a flat floor. Owns its ``MjModel`` (gains live in it) and ``MjData``.

    Args:
        params: the robot's parameter set (a perturbed copy gives a perturbed robot).
        options: timestep, integrator and the default position-mode gains.
    """

    def __init__(self, params: RobotParams = DEFAULT_PARAMS, options: ModelOptions = ModelOptions()):
        if options.timestep <= 0 or options.timestep > 0.002:
            raise ValueError(f"timestep must be in (0, 0.002] s, got {options.timestep}")
        self.params = params
        self.options = options
        self.model = build_model(params, options)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._trunk = m.body("trunk").id
        self._floor = m.geom("floor").id
        self._foot_geoms = np.array([m.geom(f"{leg}_foot").id for leg in LEG_NAMES])
        self._stick_geoms = np.array([m.geom(f"{leg}_stick").id for leg in HIND_LEGS])
        self._foot_sites = np.array([m.site(f"{leg}_foot").id for leg in LEG_NAMES])
        fall = [m.geom("body").id] + [m.geom(f"{leg}_{k}").id for leg in LEG_NAMES for k in FALL_GEOM_KINDS]
        self._fall_geoms = np.array(fall)
        # per geom: its index among the feet (0-3), the sticks (4-5), a fall geom (6), or -1; the
        # read-out walks the few floor contacts with it instead of masking every geom
        role = np.full(m.ngeom, -1)
        role[self._foot_geoms] = np.arange(len(LEG_NAMES))
        role[self._stick_geoms] = len(LEG_NAMES) + np.arange(len(HIND_LEGS))
        role[self._fall_geoms] = _FALL_ROLE
        self._geom_role = role.tolist()
        self._bind_views()
        self._emf = np.array([motor.back_emf_damping for motor in params.motors])
        self.torque_limits = params.torque_limits
        self._gains = _Gains()
        self.set_gains(*options.gains(params))
        self._warnings_seen = 0
        self.max_abs_tau = np.zeros(N_JOINTS)
        self._support = None

    _VIEWS = ("_qpos", "_qvel", "_ctrl", "_ctrl_joints", "_trunk_rot", "_site_xpos", "_joint_tau", "_joint_bias", "_bad_warnings")

    def _bind_views(self) -> None:
        """Views into MjData (valid for its lifetime: resets never reallocate it), so the per-step
        read-out does not rebuild them from the bindings each time."""
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._ctrl_joints = memoryview(d.ctrl)[:N_JOINTS]  # the PD actuators' ctrl (step_ctrl_sequence)
        self._trunk_rot = d.xmat[self._trunk].reshape(3, 3)
        self._site_xpos = d.site_xpos
        self._joint_tau, self._joint_bias = d.qfrc_actuator[6:], d.qfrc_bias[6:]  # past the free joint's 6 dofs
        self._bad_warnings = d.warning.number[_BAD_WARNINGS]

    def __getstate__(self):
        state = self.__dict__.copy()
        for name in self._VIEWS:  # a pickled view would come back as a copy, detached from the data
            del state[name]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_views()

    @property
    def trunk_id(self) -> int:
        """Body id of the torso (where pushes are applied)."""
        return self._trunk

    # --- timing -------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def ticks(self, seconds: float) -> int:
        """Number of physics ticks in ``seconds``."""
        return int(round(seconds / self.dt))

    # --- state setting ------------------------------------------------------------
    def reset(self, q, base_pos=(0.0, 0.0, 0.3), base_quat=(1.0, 0.0, 0.0, 0.0), qd=None, base_vel=None):
        """Put the robot in a configuration, at rest unless velocities are given; hold ``q``."""
        mujoco.mj_resetData(self.model, self.data)
        d = self.data
        d.qpos[:3] = base_pos
        d.qpos[3:7] = np.asarray(base_quat, float) / np.linalg.norm(base_quat)
        d.qpos[7:] = q
        if qd is not None:
            d.qvel[6:] = qd
        if base_vel is not None:
            d.qvel[:6] = base_vel
        self._warnings_seen = self._warning_count()
        self.max_abs_tau[:] = 0.0
        self.command(q)
        mujoco.mj_forward(self.model, d)

    # --- the leg-controller interface ----------------------------------------------
    def set_gains(self, kp, kd) -> None:
        """Per-joint (or scalar) PD gains, N m/rad and N m s/rad; held until changed."""
        kp = np.broadcast_to(np.asarray(kp, float), (N_JOINTS,))
        kd = np.broadcast_to(np.asarray(kd, float), (N_JOINTS,))
        if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kd))) or np.any(kp < 0) or np.any(kd < 0):
            raise ValueError("PD gains must be finite and non-negative")
        self._gains.kp[:] = kp
        self._gains.kd[:] = kd
        self.model.actuator_biasprm[:N_JOINTS, 1] = -kp
        self.model.actuator_biasprm[:N_JOINTS, 2] = self._emf - kd

    @property
    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) the joints apply now, copies."""
        return self._gains.kp.copy(), self._gains.kd.copy()

    def command(self, q_des, qd_des=0.0, tau_ff=0.0, kp=None, kd=None) -> None:
        """Leg-controller command, held over the following ticks until the next one."""
        if kp is not None or kd is not None:
            self.set_gains(self._gains.kp if kp is None else kp, self._gains.kd if kd is None else kd)
        self.data.ctrl[:N_JOINTS] = self._gains.kp * q_des + self._gains.kd * qd_des + tau_ff

    def held_targets(self) -> np.ndarray:
        """The joint targets q_des held now, read back from ctrl (exact for position-mode
        commands, qd_des = tau_ff = 0; joints with kp = 0 read 0)."""
        kp = self._gains.kp
        return np.divide(self.data.ctrl[:N_JOINTS], kp, out=np.zeros(N_JOINTS), where=kp > 0)

    def position_targets_to_ctrl(self, q_des, qd_des=0.0, tau_ff=0.0) -> np.ndarray:
        """The ctrl rows for a sequence of targets (..., 12) under the current gains."""
        return self._gains.kp * np.asarray(q_des) + self._gains.kd * np.asarray(qd_des) + tau_ff

    # --- the Robot interface --------------------------------------------------------------
    @property
    def support(self):
        """The support polygon of the feet and sticks on the floor, and the CoM margin over it."""
        if self._support is None:
            from arrl.sim.support import SupportPolygon  # scipy only once a transition needs it

            self._support = SupportPolygon(self)
        return self._support

    def read(self) -> RobotReading:
        """The state now as a :class:`~arrl.model.interface.RobotReading`, the full state as its estimate."""
        state = self.state()
        return RobotReading(state.time, state.rpy, state.omega_world, state.q, state.qd, 0.0, state)

    def send(self, command: LegCommand) -> None:
        """Play ``command``: its gains (held from then on), then one tick per row of ``q_des``."""
        if not (np.array_equal(command.kp, self._gains.kp) and np.array_equal(command.kd, self._gains.kd)):
            self.set_gains(command.kp, command.kd)
        self.step_ctrl_sequence(self.position_targets_to_ctrl(command.q_des, command.qd_des, command.tau_ff))

    # --- stepping ---------------------------------------------------------------------
    def step(self, n: int = 1, track_torque: bool = False) -> None:
        """Advance ``n`` physics ticks under the held command.

        ``track_torque`` records the largest |tau| per joint tick by tick (slower).
        """
        if not track_torque:
            mujoco.mj_step(self.model, self.data, nstep=n)
            return
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)
            np.maximum(self.max_abs_tau, np.abs(self.data.qfrc_actuator[6:]), out=self.max_abs_tau)

    def step_ctrl_sequence(self, ctrl_rows: np.ndarray) -> None:
        """One tick per row of precomputed ctrl (n, 12) (from :meth:`position_targets_to_ctrl`)."""
        rows = np.ascontiguousarray(ctrl_rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != N_JOINTS:
            raise ValueError(f"ctrl rows must have shape (n, {N_JOINTS}), got {rows.shape}")
        # rows copied into ctrl as memoryviews: the same bytes as NumPy's row assignment, at a
        # fraction of its cost per tick
        m, d, ctrl, step = self.model, self.data, self._ctrl_joints, mujoco.mj_step
        flat = memoryview(rows.reshape(-1))
        for start in range(0, len(flat), N_JOINTS):
            ctrl[:] = flat[start:start + N_JOINTS]
            step(m, d)

    # --- read-out ---------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[7:].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[6:].copy()

    def _warning_count(self) -> int:
        return sum(self._bad_warnings.tolist())

    def diverged(self) -> bool:
        """True once physics went non-finite since the last reset (MuJoCo resets silently)."""
        return self._warning_count() > self._warnings_seen

    def check_stable(self) -> None:
        """Raise :class:`SimulationUnstable` once the physics diverged (MuJoCo resets it silently)."""
        if self.diverged():
            raise SimulationUnstable("the simulation went unstable (MuJoCo found a non-finite state and reset it)")

    def floor_contacts(self) -> np.ndarray:
        """Bool per geom: touching the floor now."""
        touching = np.zeros(self.model.ngeom, bool)
        touching[list(self._floor_partners())] = True
        return touching

    def _floor_partners(self):
        """The geoms touching the floor now, one by one (a generator: the read-out walks them once)."""
        d = self.data
        if not d.ncon:
            return
        floor = self._floor
        for a, b in d.contact.geom.tolist():
            if a == floor:
                yield b
            elif b == floor:
                yield a

    def _contact_flags(self) -> tuple[list[bool], bool]:
        """Floor contact of the four feet then the two sticks, and whether a fall geom touches."""
        flags = [False] * _FALL_ROLE
        fallen = False
        role = self._geom_role
        for geom in self._floor_partners():
            r = role[geom]
            if r == _FALL_ROLE:
                fallen = True
            elif r >= 0:
                flags[r] = True
        return flags, fallen

    def state(self) -> RobotState:
        """The state now. Its arrays are fresh copies, several of them views of one copy of qpos and
        one of qvel (one copy each instead of one per field)."""
        qpos, qvel = self._qpos.copy(), self._qvel.copy()
        rot = self._trunk_rot.copy()
        omega_body = qvel[3:6]  # free joint: angular velocity in the body frame
        flags, fallen = self._contact_flags()
        contact = np.array(flags)  # feet then sticks: one array, two views
        n_feet = len(LEG_NAMES)
        return RobotState(
            time=self.data.time,
            base_pos=qpos[:3],
            base_quat=qpos[3:7],
            base_rot=rot,
            rpy=np.array(rpy_scalar(rot.tolist())),
            base_vel=qvel[:3],
            omega_world=rot.dot(omega_body),  # the BLAS gemv of rot @ omega_body, without matmul's dispatch
            omega_body=omega_body,
            q=qpos[7:],
            qd=qvel[6:],
            tau=self._joint_tau.copy(),
            foot_pos=self._site_xpos.take(self._foot_sites, axis=0),
            foot_contact=contact[:n_feet],
            stick_contact=contact[n_feet:],
            fallen=fallen,
            finite=not self.diverged(),
            bias_torque=self._joint_bias.copy(),
        )
