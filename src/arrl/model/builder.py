"""Build the MuJoCo model of the robot in code (``mujoco.MjSpec``) from :class:`RobotParams`.

Each link's inertial is the exact composite of its parts (link, the rotor it carries,
foot, stick), so total mass, CoM and inertia come from the parameter set alone.

Actuation implements the robot's leg-controller law every physics tick, inside MuJoCo:
per joint, actuator ``<joint>`` gives ``clip(ctrl - kp q - (kd - B) qd, +-tau_stall)`` and
actuator ``<joint>_bemf`` gives ``-B qd``; the joint's ``actfrcrange`` clamps their sum to the
torque limit. With ``ctrl = kp q_des + kd qd_des + tau_ff`` and B = gear^2 kt^2 / R this is
``tau = kp (q_des - q) + kd (qd_des - qd) + tau_ff`` clipped to the torque limit and to the
24 V torque-speed curve ``|tau + B qd| <= tau_stall`` (see :meth:`MotorParams.torque_bounds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from arrl.model.kinematics import StandingGeometry, max_leg_length
from arrl.model.params import (
    JOINT_KINDS,
    JOINT_NAMES,
    LEG_NAMES,
    RigidPart,
    RobotParams,
    leg_front,
    leg_side,
)
from arrl.robots import DEFAULT_PARAMS

# Collision groups: robot geoms collide with the floor but not with each other.
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 2, 1
_FLOOR_CONTYPE, _FLOOR_CONAFFINITY = 1, 2
SHANK_RADIUS = 0.01
THIGH_RADIUS = 0.016


@dataclass(frozen=True)
class ModelOptions:
    """Simulation options baked into the compiled model."""

    timestep: float = 0.002  # s; the original's 2 ms tick, or finer
    integrator: str = "implicitfast"  # implicit in the PD damping: stable at kd of a few N m s/rad
    default_kp: float | None = None  # N m/rad, position-mode default; None: the robot's (params.position_kp)
    default_kd: float | None = None  # N m s/rad; None: the robot's (params.position_kd)

    def gains(self, params: RobotParams) -> tuple[float, float]:
        """(kp, kd) of position mode on the robot ``params``: these options', else the robot's."""
        kp = params.position_kp if self.default_kp is None else self.default_kp
        kd = params.position_kd if self.default_kd is None else self.default_kd
        return float(kp), float(kd)


def _box_inertia(mass: float, size) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def _sphere_inertia(mass: float, radius: float) -> np.ndarray:
    return 0.4 * mass * radius * radius * np.eye(3)


def composite(parts: list[RigidPart]) -> RigidPart:
    """One rigid part equal to several (parallel-axis theorem), all in the same frame."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * np.asarray(p.com) for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        r = np.asarray(p.com) - com
        inertia += np.asarray(p.inertia) + p.mass * (r @ r * np.eye(3) - np.outer(r, r))
    return RigidPart(float(mass), tuple(com), tuple(map(tuple, inertia)))


def _rotor(motor, location, spin_axis: int) -> RigidPart:
    inertia = np.full(3, motor.rotor_inertia_transverse)
    inertia[spin_axis] = motor.rotor_inertia_spin
    return RigidPart(motor.rotor_mass, tuple(location), tuple(map(tuple, np.diag(inertia))))


def _set_inertial(body, part: RigidPart) -> None:
    i = np.asarray(part.inertia)
    body.explicitinertial = True
    body.mass = part.mass
    body.ipos = list(part.com)
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]


def _side(part: RigidPart, side: float) -> RigidPart:
    return part if side > 0 else part.mirror_y()


def _sliding(mu: float) -> list[float]:
    """A geom's friction: sliding ``mu``, with the floor's and feet's torsional and rolling terms."""
    return [mu, 0.005, 0.0001]


def _collision_geom(body, **kwargs):
    return body.add_geom(contype=_ROBOT_CONTYPE, conaffinity=_ROBOT_CONAFFINITY, condim=3, **kwargs)


def _add_textures(spec: mujoco.MjSpec) -> None:
    spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.82, 0.84, 0.86], rgb2=[0.62, 0.66, 0.70], width=512, height=512,
    )
    spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.1).textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=256, height=256,
    )


def build_spec(params: RobotParams = DEFAULT_PARAMS, options: ModelOptions = ModelOptions()) -> mujoco.MjSpec:
    """The robot on a flat floor as an editable ``MjSpec``."""
    spec = mujoco.MjSpec()
    spec.modelname = params.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    # The published thigh inertia violates the triangle inequality: let the
    # compiler nudge it to the nearest physical inertia rather than refuse it.
    spec.compiler.balanceinertia = True
    spec.option.timestep = options.timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{options.integrator.upper()}")
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    _add_textures(spec)

    world = spec.worldbody
    world.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0.3, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.7] * 3)
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="grid",
        contype=_FLOOR_CONTYPE, conaffinity=_FLOOR_CONAFFINITY, condim=3,
        friction=_sliding(params.ground_friction),
    )

    trunk = world.add_body(name="trunk", pos=[0, 0, 0.3])
    trunk.add_freejoint(name="root")
    ax, ay, az = params.abad_location
    abad_joints = [(leg_front(leg) * ax, leg_side(leg) * ay, az) for leg in LEG_NAMES]
    # abad rotors sit on the body at the abad joints, spinning about x
    rotors = [] if params.rotors_in_links else [_rotor(params.abad_motor, p, 0) for p in abad_joints]
    _set_inertial(trunk, composite([params.body] + rotors))
    _collision_geom(trunk, name="body", type=mujoco.mjtGeom.mjGEOM_BOX,
                    size=[s / 2 for s in params.body_size], rgba=[0.25, 0.27, 0.3, 1])
    trunk.add_site(name="imu", pos=[0, 0, 0], size=[0.01] * 3)
    trunk.add_camera(name="track", pos=[0.3, -1.4, 0.35], xyaxes=[1, 0, 0, 0, 0.25, 1],
                     mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)

    for leg, abad_pos in zip(LEG_NAMES, abad_joints):
        _add_leg(trunk, leg, abad_pos, params)
    _add_actuators(spec, params, options)
    return spec


def _add_actuators(spec: mujoco.MjSpec, params: RobotParams, options: ModelOptions) -> None:
    """The PD actuators first (ctrl index = joint index), then the back-EMF ones."""
    kp, kd = options.gains(params)
    for name, motor in zip(JOINT_NAMES, params.motors):
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[1.0] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, -kp, -(kd - motor.back_emf_damping)] + [0.0] * 7,
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE, forcerange=[-motor.stall_torque, motor.stall_torque],
        )
    for name, motor in zip(JOINT_NAMES, params.motors):
        spec.add_actuator(
            name=f"{name}_bemf", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[0.0] * 10,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0.0, 0.0, -motor.back_emf_damping] + [0.0] * 7,
        )


def _add_leg(trunk, leg: str, abad_pos, params: RobotParams) -> None:
    side = leg_side(leg)
    b, c, r = params.thigh_length, params.shank_length, params.foot_radius
    hip_pos = (0.0, side * params.hip_offset, 0.0)
    foot_pos = (0.0, side * params.foot_y_offset, -c)
    leg_rgba = [0.75, 0.2, 0.15, 1] if leg_front(leg) > 0 else [0.2, 0.35, 0.75, 1]

    abad = trunk.add_body(name=f"{leg}_abad_link", pos=list(abad_pos))
    abad_link = params.hind_abad_link if leg_front(leg) < 0 and params.hind_abad_link else params.abad_link
    # the hip rotor rides on the abad link at the hip joint, spinning about y
    hip_rotor = [] if params.rotors_in_links else [_rotor(params.hip_motor, hip_pos, 1)]
    _set_inertial(abad, composite([_side(abad_link, side)] + hip_rotor))
    _collision_geom(abad, name=f"{leg}_abad", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.035, 0.02, 0],
                    pos=[0, side * 0.03, 0], quat=[0.7071068, 0.7071068, 0, 0], rgba=[0.3, 0.3, 0.3, 1])

    thigh = abad.add_body(name=f"{leg}_thigh", pos=list(hip_pos))
    # the knee rotor is coaxial with the hip and moves with the thigh
    knee_rotor = [] if params.rotors_in_links else [_rotor(params.knee_motor, (0, 0, 0), 1)]
    _set_inertial(thigh, composite([_side(params.thigh, side)] + knee_rotor))
    _collision_geom(thigh, name=f"{leg}_thigh", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[THIGH_RADIUS, 0, 0],
                    fromto=[0, 0, 0, 0, 0, -b], rgba=leg_rgba)
    _collision_geom(thigh, name=f"{leg}_knee", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[params.knee_radius, 0, 0], pos=[0, 0, -b], rgba=[0.3, 0.3, 0.3, 1])

    shank = thigh.add_body(name=f"{leg}_shank", pos=[0, 0, -b])
    parts = [params.shank, RigidPart(params.foot_mass, foot_pos, tuple(map(tuple, _sphere_inertia(params.foot_mass, r))))]
    if leg in params.sticks_on:
        stick = params.stick
        size = (stick.length, stick.width, stick.thickness)
        centre = (stick.direction * stick.length / 2, side * params.foot_y_offset, -stick.offset_below_knee)
        parts.append(RigidPart(stick.mass, centre, tuple(map(tuple, _box_inertia(stick.mass, size)))))
        # a stick of its own friction outranks the floor (MuJoCo takes a pair's friction from the
        # geom of higher priority, else the larger of the two)
        own = {} if stick.friction is None else {"friction": _sliding(stick.friction), "priority": 1}
        _collision_geom(shank, name=f"{leg}_stick", type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[s / 2 for s in size], pos=list(centre), rgba=[0.95, 0.75, 0.1, 1], **own)
        shank.add_site(name=f"{leg}_stick_tip", size=[0.005] * 3,
                       pos=[stick.direction * stick.length, centre[1], centre[2] - stick.thickness / 2])
    _set_inertial(shank, composite(parts))
    _collision_geom(shank, name=f"{leg}_shank", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[SHANK_RADIUS, 0, 0],
                    fromto=[0, foot_pos[1], 0, 0, foot_pos[1], -c + r], rgba=leg_rgba)
    _collision_geom(shank, name=f"{leg}_foot", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0],
                    pos=list(foot_pos), rgba=[0.1, 0.1, 0.1, 1], friction=_sliding(params.ground_friction))
    shank.add_site(name=f"{leg}_foot", pos=list(foot_pos), size=[0.005] * 3)

    parents = {"abad": abad, "hip": thigh, "knee": shank}
    axes = {"abad": [1, 0, 0], "hip": [0, -1, 0], "knee": [0, -1, 0]}
    for kind in JOINT_KINDS:
        motor = params.motor(kind)
        name = f"{leg}_{kind}"
        parents[kind].add_joint(
            name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axes[kind], range=list(params.joint_range(kind)),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=motor.armature,
            damping=params.joint_damping, frictionloss=params.joint_friction,
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE, actfrcrange=[-motor.torque_limit, motor.torque_limit],
        )


def build_model(params: RobotParams = DEFAULT_PARAMS, options: ModelOptions = ModelOptions()) -> mujoco.MjModel:
    """Compiled model; joints and PD actuators in :data:`JOINT_NAMES` order."""
    model = build_spec(params, options).compile()
    names = [model.joint(i).name for i in range(1, model.njnt)]
    assert tuple(names) == JOINT_NAMES, names
    return model


def model_summary(params: RobotParams = DEFAULT_PARAMS, options: ModelOptions = ModelOptions()) -> dict:
    """What ``arrl model`` prints: masses, joints, limits, stick and standing geometry."""
    model = build_model(params, options)
    geometry = StandingGeometry.from_params(params)
    stick = params.stick
    return {
        "name": params.name,
        "total_mass": float(model.body_subtreemass[model.body("trunk").id]),
        "parameter_mass_sum": params.mass_sum(),
        "n_actuated_joints": len(JOINT_NAMES),
        "joint_names": list(JOINT_NAMES),
        "joint_ranges": params.joint_ranges.tolist(),
        "torque_limits": params.torque_limits.tolist(),
        "stall_torques": [m.stall_torque for m in params.motors],
        "armature": [m.armature for m in params.motors],
        "stick": {
            "legs": list(params.sticks_on),
            "length": stick.length,
            "width": stick.width,
            "thickness": stick.thickness,
            "offset_below_knee": stick.offset_below_knee,
            "mass": stick.mass,
            "direction": stick.direction,
            "friction": stick.friction,
        },
        "gamma": geometry.gamma,
        "a": geometry.a,
        "b": geometry.b,
        "c": geometry.c,
        "l": geometry.l,
        "max_leg_length": max_leg_length(params),
        "foot_radius": params.foot_radius,
        "timestep": options.timestep,
    }
