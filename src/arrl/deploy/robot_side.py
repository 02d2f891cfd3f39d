"""The robot-side controller's parameters: an export's limits and stance as a Cheetah-Software
user-parameter file (``arrl robot-params``).

``ArrlBridge_Controller`` (``robot_side/cheetah_software/``) runs inside Cheetah-Software's robot
program, carries out the bridge's commands (:mod:`arrl.deploy.lcm_bridge`) and keeps its own safety,
whatever the off-robot side does: it hands over only in the stance the export expects, and damps
(kp 0, tau_ff 0, kd ``damping_kd``) for good on a command older than ``command_timeout``, a pitch
``pitch_limit`` past the pitch at hand-over, or a command outside the limits. :class:`RobotSideParams`
holds these numbers, taken from the export's ``deploy.json`` (:class:`~arrl.deploy.spec.DeploySpec`)
through the same :class:`~arrl.model.interface.CommandLimits` the runtime clips into, so both sides
hold a command to the same limits; :meth:`RobotSideParams.to_yaml` writes them in the layout of
Cheetah-Software's ``ControlParameters`` (collection ``user-parameters``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from arrl.deploy.controller import DeployController, SafetyConfig
from arrl.deploy.spec import DeploySpec
from arrl.model.params import LEG_NAMES
from arrl.model.poses import biped_hind_leg
from arrl.robots import robot_params

HANDOVER_STANCES = ("export", "quadruped")  # the export's bipedal stance, or the quadruped one (MIT's simulator)
LEG_FIELDS = ("q_min", "q_max", "tau_max", "stance_q")  # per joint, written as one (abad, hip, knee) vector per leg


@dataclass(frozen=True)
class RobotSideParams:
    """What ``ArrlBridge_Controller`` is held to; joint arrays (12) in the robot's joint order and
    conventions (``HardwareMap``), angles in rad, gains in N m/rad and N m s/rad, torques in N m."""

    command_timeout: float  # s without a command after hand-over: damping (the runtime's silence timeout)
    pitch_limit: float  # rad of |pitch - pitch at hand-over|: damping (the export's fall criterion)
    max_kp: float  # bound of a command's joint gain
    max_kd: float  # bound of a command's joint damping
    damping_kd: float  # kd of the damping command
    stance_tolerance: float  # rad per joint from stance_q that counts as standing in it
    stance_pitch: float  # rad, nose-up positive, torso pitch of the stance
    stance_pitch_tolerance: float  # rad
    stand_kp: float  # the robot-side PD that brings the joints to the stance and holds them there
    stand_kd: float
    stand_seconds: float  # s of the robot-side interpolation to stance_q (0: none, hand-over only once put there)
    q_min: tuple[float, ...]  # the export's joint ranges, within the robot's
    q_max: tuple[float, ...]
    tau_max: tuple[float, ...]  # the export's torque limits, within the robot's
    stance_q: tuple[float, ...]  # the joints of the hand-over stance

    @classmethod
    def from_export(cls, spec: DeploySpec, stance: str = "export", safety: SafetyConfig = SafetyConfig(),
                    stand_seconds: float = 3.0) -> "RobotSideParams":
        """The parameters of an export. ``stance``: "export" hands over in the bipedal stance its
        controller balances around; "quadruped" in the quadruped stance (a check in a simulator
        without the supporting sticks, where the bipedal stance cannot be reached)."""
        if stance not in HANDOVER_STANCES:
            raise ValueError(f"stance must be one of {', '.join(HANDOVER_STANCES)}, got {stance!r}")
        controller = DeployController(spec, lambda obs: np.zeros(spec.action_dim), None, safety)
        limits = controller.limits
        params = robot_params(spec.robot)
        hardware = params.hardware
        if stance == "export":
            q = controller.walker.stance_targets()
            config = spec.controller
            pitch = biped_hind_leg(config["k"], config["knee"], params)[2]
        else:
            q, pitch = np.tile(params.stance.quadruped_leg, 4), 0.0
        # angles on the robot's side of the map; a sign flip swaps a range's ends
        low, high = hardware.to_robot(limits.joint_limits[:, 0]), hardware.to_robot(limits.joint_limits[:, 1])
        return cls(
            command_timeout=safety.silence_timeout_s, pitch_limit=min(spec.pitch_limit, safety.pitch_error_limit),
            max_kp=limits.max_kp, max_kd=limits.max_kd, damping_kd=limits.damping_kd,
            stance_tolerance=0.15, stance_pitch=float(pitch), stance_pitch_tolerance=0.2,
            stand_kp=spec.kp, stand_kd=spec.kd, stand_seconds=stand_seconds,
            q_min=_floats(np.minimum(low, high)), q_max=_floats(np.maximum(low, high)),
            tau_max=_floats(limits.torque_limits), stance_q=_floats(hardware.to_robot(q)))

    def scalars(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in LEG_FIELDS}

    def to_yaml(self, source: str = "") -> str:
        """Cheetah-Software's user-parameter file: one ``name : value`` line per scalar, one
        ``name_LEG : [abad, hip, knee]`` line per leg of each joint array."""
        lines = [f"# ArrlBridge_Controller parameters, written by arrl robot-params{' from ' + source if source else ''}",
                 "__collection-name__: user-parameters", ""]
        # repr: the shortest text that reads back as the same double, so a command the runtime clipped
        # exactly onto a limit is not past it on the robot side
        lines += [f"{name:<24}: {value!r}" for name, value in self.scalars().items()]
        for name in LEG_FIELDS:
            values = getattr(self, name)
            for i, leg in enumerate(LEG_NAMES):
                lines.append(f"{name + '_' + leg:<24}: [{', '.join(repr(v) for v in values[3 * i:3 * i + 3])}]")
        return "\n".join(lines) + "\n"


def _floats(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)
