"""Reality-gap profiles as data: how the simulated robot may differ from the nominal model.

The profiles live in ``profiles.toml`` next to this module (its header comment states the
axes, their units and the value syntax). Three kinds of name resolve to a :class:`Profile`:

- ``"nominal"``: no perturbation at all;
- ``"randomised:R"``, R in (0, 1]: the domain randomisation of paper section III-E, a fresh
  draw per episode, every range of the ``[randomised]`` template scaled linearly with R;
- the fixed evaluation profiles (``evaluation`` in the file, e.g. ``"real_robot"``, the
  stand-in for the real robot of the sim-to-real evaluations of paper section IV-D).

A :class:`Profile` draws one episode's :class:`ProfileDraw` from a generator; a
:class:`ModelPerturber` writes the draw's physical axes into a compiled ``MjModel`` (and
restores the nominal model exactly). The gain mismatch and the sensor axes (IMU, encoders,
latency) are only carried by the draw: the simulator robot applies them.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from arrl.model.params import JOINT_NAMES

DEFAULT_FILE = Path(__file__).with_name("profiles.toml")
N_JOINTS = len(JOINT_NAMES)
NOMINAL = "nominal"


@dataclass(frozen=True)
class _Axis:
    size: int | None  # components; None: one per robot body
    kind: str  # relative | offset | std | value | steps
    unit: str


# Axis name -> components, kind, unit. The order is the draw order (it fixes the random stream).
AXES: dict[str, _Axis] = {
    "link_mass": _Axis(None, "relative", "fraction"),
    "com_offset": _Axis(3, "offset", "m"),
    "joint_damping": _Axis(N_JOINTS, "offset", "N m s/rad"),
    "joint_frictionloss": _Axis(N_JOINTS, "offset", "N m"),
    "torque_limit": _Axis(N_JOINTS, "relative", "fraction"),
    "ground_friction": _Axis(1, "value", "coefficient"),
    "contact_timeconst": _Axis(1, "relative", "fraction"),
    "kp": _Axis(1, "relative", "fraction"),
    "kd": _Axis(1, "relative", "fraction"),
    "imu_angle_noise": _Axis(3, "std", "rad"),
    "imu_rate_noise": _Axis(3, "std", "rad/s"),
    "imu_angle_bias": _Axis(3, "offset", "rad"),
    "imu_rate_bias": _Axis(3, "offset", "rad/s"),
    "encoder_offset": _Axis(N_JOINTS, "offset", "rad"),
    "encoder_noise": _Axis(1, "std", "rad"),
    "latency": _Axis(1, "steps", "policy steps"),
}
# A push on the torso, once per episode: drawn after the axes above and only by a profile that pushes
# (push_impulse not 0), so every other profile's random stream stays as it is.
PUSH_AXES: dict[str, _Axis] = {
    "push_impulse": _Axis(1, "magnitude", "N s"),
    "push_direction": _Axis(1, "angle", "rad"),
    "push_time": _Axis(1, "magnitude", "s"),
}
ALL_AXES = {**AXES, **PUSH_AXES}
PUSH_SECONDS = 0.1  # s over which a push's impulse is spread (as the convex-MPC trot's push)


@dataclass(frozen=True)
class Range:
    """Uniform range of one axis: one ``(low, high)`` for every component, or one per component.

    Values are in the axis's unit; relative axes hold the fractional change (factor 1 + value).
    ``low == high`` is an exact value.
    """

    low: tuple[float, ...]
    high: tuple[float, ...]

    @classmethod
    def exact(cls, value: float) -> "Range":
        return cls((float(value),), (float(value),))

    def bounds(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` as arrays of ``n`` components."""
        if len(self.low) not in (1, n):
            raise ValueError(f"range has {len(self.low)} components, the axis has {n}")
        return (np.broadcast_to(np.asarray(self.low, float), (n,)),
                np.broadcast_to(np.asarray(self.high, float), (n,)))


_ZERO = Range.exact(0.0)


@dataclass(frozen=True)
class Profile:
    """A named reality-gap profile: one :class:`Range` per axis (see ``profiles.toml``).

    Fields (an omitted axis is its identity):
        name: ``"nominal"``, a fixed profile's name, or ``"randomised:R"``.
        R: the randomisation level of a template profile; None for fixed ones.
        link_mass: fractional change of each robot body's mass and inertia (trunk first).
        com_offset: trunk CoM offset x, y, z, m.
        joint_damping, joint_frictionloss: added to each joint's viscous damping (N m s/rad)
            and dry friction (N m).
        torque_limit: fractional change of each joint's torque limit and stall torque.
        ground_friction: the sliding friction coefficient itself; None keeps the model's.
        contact_timeconst: fractional change of the contact time constant (solref[0]).
        kp, kd: fractional change of the PD gains, one factor for all joints.
        imu_angle_noise, imu_rate_noise: noise std on roll/pitch/yaw (rad), angular rate (rad/s).
        imu_angle_bias, imu_rate_bias: per-episode bias, rad and rad/s.
        encoder_offset: per-episode offset of each joint encoder, rad.
        encoder_noise: noise std on the joint angles, rad.
        latency: command delay in policy steps (integer).
        push_impulse: N s of one push on the torso (0: none), spread over ``PUSH_SECONDS``.
        push_direction: rad in the floor plane from the world x axis (the walking direction):
            0 pushes forward, pi/2 to the robot's left, pi backward.
        push_time: s after the episode's first command at which the push starts.
    """

    name: str
    R: float | None = None
    link_mass: Range = _ZERO
    com_offset: Range = _ZERO
    joint_damping: Range = _ZERO
    joint_frictionloss: Range = _ZERO
    torque_limit: Range = _ZERO
    ground_friction: Range | None = None
    contact_timeconst: Range = _ZERO
    kp: Range = _ZERO
    kd: Range = _ZERO
    imu_angle_noise: Range = _ZERO
    imu_rate_noise: Range = _ZERO
    imu_angle_bias: Range = _ZERO
    imu_rate_bias: Range = _ZERO
    encoder_offset: Range = _ZERO
    encoder_noise: Range = _ZERO
    latency: Range = _ZERO
    push_impulse: Range = _ZERO
    push_direction: Range = _ZERO
    push_time: Range = _ZERO

    @property
    def is_nominal(self) -> bool:
        """True when every axis is its identity (the draw is the nominal robot)."""
        return self.ground_friction is None and all(getattr(self, a) == _ZERO for a in ALL_AXES if a != "ground_friction")

    @property
    def pushes(self) -> bool:
        return self.push_impulse != _ZERO

    def draw(self, rng: np.random.Generator, n_bodies: int) -> "ProfileDraw":
        """One episode's realisation for a model with ``n_bodies`` robot bodies (``nbody - 1``).

        Every profile consumes the same ``rng.random`` variates (their count depends on
        ``n_bodies`` only), so the generator's later stream never depends on the profile;
        a nominal profile draws the identity exactly.
        """
        if int(n_bodies) != n_bodies or n_bodies < 1:
            raise ValueError(f"n_bodies must be a positive integer, got {n_bodies}")
        sizes = {a: int(n_bodies) if spec.size is None else spec.size for a, spec in AXES.items()}
        u = rng.random(sum(sizes.values()))
        values, start = {}, 0
        for axis, spec in AXES.items():
            n = sizes[axis]
            ui = u[start: start + n]
            start += n
            rng_axis = getattr(self, axis)
            if rng_axis is None:
                values[axis] = None
                continue
            try:
                lo, hi = rng_axis.bounds(n)
            except ValueError as err:
                raise ValueError(f"profile {self.name!r}, axis {axis}: {err}") from None
            if spec.kind == "steps":
                values[axis] = np.minimum(lo + np.floor((hi - lo + 1.0) * ui), hi)
            else:
                values[axis] = lo + (hi - lo) * ui
        if self.pushes:  # after the other axes: their variates are the same with or without a push
            for axis, ui in zip(PUSH_AXES, rng.random(len(PUSH_AXES))):
                lo, hi = getattr(self, axis).bounds(1)
                values[axis] = lo + (hi - lo) * ui
        gf = values["ground_friction"]
        push = {axis: float(values[axis][0]) for axis in PUSH_AXES} if self.pushes else {}
        return ProfileDraw(
            mass_scale=1.0 + values["link_mass"],
            com_offset=values["com_offset"],
            joint_damping=values["joint_damping"],
            joint_frictionloss=values["joint_frictionloss"],
            torque_scale=1.0 + values["torque_limit"],
            ground_friction=None if gf is None else float(gf[0]),
            contact_timeconst_scale=float(1.0 + values["contact_timeconst"][0]),
            kp_scale=float(1.0 + values["kp"][0]),
            kd_scale=float(1.0 + values["kd"][0]),
            imu_bias=np.concatenate([values["imu_angle_bias"], values["imu_rate_bias"]]),
            imu_noise=np.concatenate([values["imu_angle_noise"], values["imu_rate_noise"]]),
            encoder_offset=values["encoder_offset"],
            encoder_noise=float(values["encoder_noise"][0]),
            latency_steps=int(values["latency"][0]),
            **push,
        )


_ARRAY_FIELDS = ("mass_scale", "com_offset", "joint_damping", "joint_frictionloss", "torque_scale",
                 "imu_bias", "imu_noise", "encoder_offset")


@dataclass(frozen=True, eq=False)
class ProfileDraw:
    """One episode's realisation of a :class:`Profile` (arrays are read-only).

    Fields:
        mass_scale: (n_bodies,) factor on mass and inertia of model bodies 1..nbody-1 (trunk first).
        com_offset: (3,) added to the trunk's CoM, m.
        joint_damping, joint_frictionloss: (12,) added to the joints' nominal values.
        torque_scale: (12,) factor on each joint's torque limit and stall torque.
        ground_friction: sliding friction of floor and robot geoms; None keeps the model's.
        contact_timeconst_scale: factor on the contact time constant solref[0].
        kp_scale, kd_scale: factors on the PD gains the joints really apply.
        imu_bias, imu_noise: (6,) bias and noise std on roll, pitch, yaw (rad) and
            omega x, y, z (rad/s).
        encoder_offset: (12,) rad. encoder_noise: std, rad. latency_steps: policy steps.
        push_impulse (N s), push_direction (rad), push_time (s): the episode's push (0 N s: none).
    """

    mass_scale: np.ndarray
    com_offset: np.ndarray
    joint_damping: np.ndarray
    joint_frictionloss: np.ndarray
    torque_scale: np.ndarray
    ground_friction: float | None
    contact_timeconst_scale: float
    kp_scale: float
    kd_scale: float
    imu_bias: np.ndarray
    imu_noise: np.ndarray
    encoder_offset: np.ndarray
    encoder_noise: float
    latency_steps: int
    push_impulse: float = 0.0
    push_direction: float = 0.0
    push_time: float = 0.0

    def __post_init__(self):
        shapes = {"com_offset": 3, "joint_damping": N_JOINTS, "joint_frictionloss": N_JOINTS,
                  "torque_scale": N_JOINTS, "imu_bias": 6, "imu_noise": 6, "encoder_offset": N_JOINTS}
        for name in _ARRAY_FIELDS:
            a = np.array(getattr(self, name), float)
            if name == "torque_scale" and a.ndim == 0:
                a = np.full(N_JOINTS, float(a))
            if a.ndim != 1 or (name in shapes and a.shape[0] != shapes[name]):
                raise ValueError(f"ProfileDraw.{name}: expected shape ({shapes.get(name, 'n_bodies')},), got {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def identity(cls, n_bodies: int) -> "ProfileDraw":
        """The nominal robot's draw."""
        return Profile(NOMINAL).draw(np.random.default_rng(0), n_bodies)

    @property
    def has_physical_change(self) -> bool:
        """True when the model differs from nominal (masses, CoM, joints, torque, contact)."""
        return not (np.all(self.mass_scale == 1.0) and not self.com_offset.any()
                    and not self.joint_damping.any() and not self.joint_frictionloss.any()
                    and np.all(self.torque_scale == 1.0) and self.ground_friction is None
                    and self.contact_timeconst_scale == 1.0)

    @property
    def has_sensor_error(self) -> bool:
        """True when the IMU or encoders read anything but the truth (latency excluded)."""
        return bool(self.imu_bias.any() or self.imu_noise.any() or self.encoder_offset.any() or self.encoder_noise)

    @property
    def is_identity(self) -> bool:
        """The nominal robot: no physical change, exact gains and sensors, no latency."""
        return (not self.has_physical_change and not self.has_sensor_error
                and self.kp_scale == 1.0 and self.kd_scale == 1.0 and self.latency_steps == 0
                and self.push_impulse == 0.0)

    def as_dict(self) -> dict:
        """Plain values (lists, floats, ints), e.g. for a run's log."""
        return {f.name: (v.tolist() if isinstance(v := getattr(self, f.name), np.ndarray) else v) for f in fields(self)}

    def __eq__(self, other) -> bool:
        if not isinstance(other, ProfileDraw):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) if f.name in _ARRAY_FIELDS
                   else getattr(self, f.name) == getattr(other, f.name) for f in fields(self))

    __hash__ = None


# --- the file ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _TemplateAxis:
    range: Range
    scaled: tuple[bool, bool]
    about: float

    def at(self, R: float) -> Range:
        def scale(bounds, on):
            return tuple(self.about + R * (b - self.about) if on else b for b in bounds)
        return Range(scale(self.range.low, self.scaled[0]), scale(self.range.high, self.scaled[1]))


@dataclass(frozen=True)
class _Catalogue:
    path: Path
    fixed: dict[str, Profile]
    templates: dict[str, dict[str, _TemplateAxis]]
    names: tuple[str, ...]
    evaluation: tuple[str, ...]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_range(value, axis: str) -> Range:
    """A number, ``[low, high]``, or one number / pair per component."""
    if _is_number(value):
        return Range.exact(value)
    if isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value):
        return Range((float(value[0]),), (float(value[1]),))
    if isinstance(value, list) and value:
        lows, highs = [], []
        for v in value:
            if _is_number(v):
                lows.append(float(v))
                highs.append(float(v))
            elif isinstance(v, list) and len(v) == 2 and all(_is_number(x) for x in v):
                lows.append(float(v[0]))
                highs.append(float(v[1]))
            else:
                raise ValueError(f"axis {axis}: bad component {v!r} (a number or [low, high])")
        size = ALL_AXES[axis].size
        if size is not None and len(lows) != size:
            raise ValueError(f"axis {axis}: {len(lows)} components given, the axis has {size}")
        return Range(tuple(lows), tuple(highs))
    raise ValueError(f"axis {axis}: bad value {value!r} (a number, [low, high], or one per component)")


def _check_range(r: Range, axis: str) -> None:
    kind = ALL_AXES[axis].kind
    for lo, hi in zip(r.low, r.high):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"axis {axis}: non-finite bound")
        if lo > hi:
            raise ValueError(f"axis {axis}: low {lo} > high {hi}")
        if kind == "relative" and lo < -1.0:
            raise ValueError(f"axis {axis}: a fractional change below -1 ({lo}) makes a negative factor")
        if kind == "std" and lo < 0.0:
            raise ValueError(f"axis {axis}: a noise std cannot be negative ({lo})")
        if kind == "value" and lo <= 0.0:
            raise ValueError(f"axis {axis}: must be positive ({lo})")
        if kind == "magnitude" and lo < 0.0:
            raise ValueError(f"axis {axis}: cannot be negative ({lo})")
        if kind == "steps" and (lo < 0 or lo != int(lo) or hi != int(hi)):
            raise ValueError(f"axis {axis}: must be non-negative integers ({lo}, {hi})")


def _parse_template_axis(value, axis: str) -> _TemplateAxis:
    scaled, about = True, 0.0
    if isinstance(value, dict):
        unknown = set(value) - {"range", "scaled", "about"}
        if unknown or "range" not in value:
            raise ValueError(f"axis {axis}: a table takes range (required), scaled, about; got {sorted(value)}")
        scaled = value.get("scaled", True)
        about = value.get("about", 0.0)
        if not _is_number(about):
            raise ValueError(f"axis {axis}: about must be a number, got {about!r}")
        value = value["range"]
    if isinstance(scaled, bool):
        scaled = (scaled, scaled)
    elif not (isinstance(scaled, list) and len(scaled) == 2 and all(isinstance(s, bool) for s in scaled)):
        raise ValueError(f"axis {axis}: scaled must be true, false or [low, high] booleans, got {scaled!r}")
    if ALL_AXES[axis].kind == "steps" and any(scaled):
        raise ValueError(f"axis {axis}: an integer axis cannot scale with R (write scaled = false)")
    r = _parse_range(value, axis)
    _check_range(r, axis)
    return _TemplateAxis(r, tuple(scaled), float(about))


def _parse_file(path: Path) -> _Catalogue:
    def fail(problem: str):
        raise ValueError(f"reality-gap profiles file {path}: {problem}")

    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        fail("no such file")
    except OSError as err:
        fail(f"cannot read it ({err})")
    except tomllib.TOMLDecodeError as err:
        fail(f"bad TOML ({err})")

    evaluation = raw.pop("evaluation", [])
    if not (isinstance(evaluation, list) and all(isinstance(e, str) for e in evaluation)):
        fail("evaluation must be a list of profile names")
    fixed, templates, names = {}, {}, []
    for name, table in raw.items():
        if not isinstance(table, dict):
            fail(f"top-level key {name!r} is neither a profile table nor 'evaluation'")
        if not name or ":" in name:
            fail(f"bad profile name {name!r} (non-empty, no ':')")
        table = dict(table)
        is_template = table.pop("template", False)
        if not isinstance(is_template, bool):
            fail(f"profile [{name}]: template must be true or false")
        unknown = sorted(set(table) - set(ALL_AXES))
        if unknown:
            fail(f"profile [{name}]: unknown axis {', '.join(map(repr, unknown))}; axes are {', '.join(ALL_AXES)}")
        try:
            if is_template:
                templates[name] = {axis: _parse_template_axis(v, axis) for axis, v in table.items()}
                names.append(f"{name}:R")
                continue
            axes = {}
            for axis, v in table.items():
                if isinstance(v, dict):
                    raise ValueError(f"axis {axis}: range tables (scaled, about) belong to templates only")
                axes[axis] = _parse_range(v, axis)
                _check_range(axes[axis], axis)
        except ValueError as err:
            fail(f"profile [{name}]: {err}")
        fixed[name] = Profile(name, **axes)
        names.append(name)
    if NOMINAL not in fixed:
        fail("no [nominal] profile")
    if not fixed[NOMINAL].is_nominal:
        fail("[nominal] must perturb nothing")
    for e in evaluation:
        if e not in fixed or e == NOMINAL:
            fail(f"evaluation names {e!r}, which is not a fixed profile of the file")
    return _Catalogue(path, fixed, templates, tuple(names), tuple(evaluation))


@functools.lru_cache(maxsize=1)
def _default_catalogue() -> _Catalogue:
    return _parse_file(DEFAULT_FILE)


def _catalogue(file: str | Path | None) -> _Catalogue:
    if file is None or Path(file).resolve() == DEFAULT_FILE.resolve():
        return _default_catalogue()
    return _parse_file(Path(file))


def profile_names(file: str | Path | None = None) -> list[str]:
    """The file's profile names in file order; a template family is written ``"name:R"``."""
    return list(_catalogue(file).names)


def evaluation_profiles(file: str | Path | None = None) -> tuple[str, ...]:
    """The fixed profiles kept for evaluation (never drawn in training)."""
    return _catalogue(file).evaluation


def get_profile(name: str, file: str | Path | None = None) -> Profile:
    """The profile called ``name``: ``"nominal"``, a fixed name, or ``"<template>:R"``, 0 < R <= 1."""
    cat = _catalogue(file)
    valid = ", ".join(cat.names)
    if not isinstance(name, str):
        raise ValueError(f"profile name must be a string, got {name!r}; valid: {valid}")
    base, sep, level = name.partition(":")
    if base in cat.templates:
        if not sep:
            raise ValueError(f"profile {name!r} needs a level: '{base}:R' with 0 < R <= 1, e.g. '{base}:0.1'")
        try:
            R = float(level)
        except ValueError:
            raise ValueError(f"profile {name!r}: R must be a number in (0, 1], got {level!r}") from None
        if not (0.0 < R <= 1.0):  # also refuses nan
            raise ValueError(f"profile {name!r}: R must be in (0, 1], got {R}")
        axes = {}
        for axis, t in cat.templates[base].items():
            axes[axis] = t.at(R)
            try:
                _check_range(axes[axis], axis)
            except ValueError as err:
                raise ValueError(f"profile {name!r} ({cat.path}): {err}") from None
        return Profile(f"{base}:{level}", R=R, **axes)
    if not sep and name in cat.fixed:
        return cat.fixed[name]
    raise ValueError(f"unknown reality-gap profile {name!r}; valid names: {valid} (R in (0, 1])")


# --- the physical axes on a compiled model -----------------------------------------------------------
_MODEL_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_sameframe", "geom_sameframe", "site_sameframe",
                 "dof_damping", "dof_frictionloss", "jnt_actfrcrange", "actuator_forcerange",
                 "geom_friction", "geom_solref")


class ModelPerturber:
    """Writes a :class:`ProfileDraw`'s physical axes into a compiled model, in place.

    Records the model's nominal values at construction; :meth:`apply` restores them, then
    scales masses and inertias (robot bodies 1..nbody-1), offsets the trunk's CoM, adds to
    the 12 joints' damping and dry friction, scales their torque limit (``jnt_actfrcrange``)
    and the PD actuators' stall-torque clip (``actuator_forcerange``), and sets the sliding
    friction and scales the contact time constant of the floor and of every robot geom that
    collides with it (MuJoCo combines a pair's friction by max and its solref by mean, so all
    of them are set). Gains and sensor axes are not the model's business.

    ``body_subtreemass`` and the other constants derived from the inertias are recomputed by
    ``mj_setConst`` (``mj_forward`` does not), on a private ``MjData``.
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._data = mujoco.MjData(model)  # scratch for mj_setConst, never the simulator's
        self.n_bodies = model.nbody - 1
        self._trunk = model.body("trunk").id
        joints = np.array([model.joint(n).id for n in JOINT_NAMES])
        self._joints = joints
        self._dofs = model.jnt_dofadr[joints]
        self._actuators = np.array([model.actuator(n).id for n in JOINT_NAMES])
        floor = model.geom("floor").id
        collides = ((model.geom_contype & model.geom_conaffinity[floor]) != 0) | (
            (model.geom_conaffinity & model.geom_contype[floor]) != 0)
        robot = np.flatnonzero(collides & (model.geom_bodyid > 0))
        self.contact_geoms = np.concatenate([[floor], robot])
        self._trunk_geoms = np.flatnonzero(model.geom_bodyid == self._trunk)
        self._trunk_sites = np.flatnonzero(model.site_bodyid == self._trunk)
        self._nominal = {f: getattr(model, f).copy() for f in _MODEL_FIELDS}
        self._inertia_dirty = False
        self.draw = ProfileDraw.identity(self.n_bodies)

    def nominal(self, field: str) -> np.ndarray:
        """A copy of a recorded nominal model array (e.g. ``"body_mass"``)."""
        return self._nominal[field].copy()

    def restore(self) -> None:
        """Back to the nominal model, exactly."""
        self.apply(ProfileDraw.identity(self.n_bodies))

    def apply(self, draw: ProfileDraw) -> None:
        m, nom = self.model, self._nominal
        if draw.mass_scale.shape != (self.n_bodies,):
            raise ValueError(f"draw has {draw.mass_scale.shape[0]} body factors, the model {self.n_bodies} robot bodies")
        for f in _MODEL_FIELDS:
            getattr(m, f)[...] = nom[f]

        inertial = bool(np.any(draw.mass_scale != 1.0) or draw.com_offset.any())
        m.body_mass[1:] = nom["body_mass"][1:] * draw.mass_scale
        m.body_inertia[1:] = nom["body_inertia"][1:] * draw.mass_scale[:, None]
        if draw.com_offset.any():
            t = self._trunk
            m.body_ipos[t] = nom["body_ipos"][t] + draw.com_offset
            # MuJoCo's same-frame shortcuts would ignore a moved inertial frame
            if m.body_sameframe[t] == mujoco.mjtSameFrame.mjSAMEFRAME_BODY:
                m.body_sameframe[t] = mujoco.mjtSameFrame.mjSAMEFRAME_BODYROT
            inertia_frames = (mujoco.mjtSameFrame.mjSAMEFRAME_INERTIA, mujoco.mjtSameFrame.mjSAMEFRAME_INERTIAROT)
            for arr, ids in ((m.geom_sameframe, self._trunk_geoms), (m.site_sameframe, self._trunk_sites)):
                for i in ids:
                    if arr[i] in inertia_frames:
                        arr[i] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE

        dofs = self._dofs
        m.dof_damping[dofs] = np.maximum(nom["dof_damping"][dofs] + draw.joint_damping, 0.0)
        m.dof_frictionloss[dofs] = np.maximum(nom["dof_frictionloss"][dofs] + draw.joint_frictionloss, 0.0)
        m.jnt_actfrcrange[self._joints] = nom["jnt_actfrcrange"][self._joints] * draw.torque_scale[:, None]
        m.actuator_forcerange[self._actuators] = nom["actuator_forcerange"][self._actuators] * draw.torque_scale[:, None]

        geoms = self.contact_geoms
        if draw.ground_friction is not None:
            m.geom_friction[geoms, 0] = draw.ground_friction
        m.geom_solref[geoms, 0] = nom["geom_solref"][geoms, 0] * draw.contact_timeconst_scale

        if inertial or self._inertia_dirty:
            mujoco.mj_setConst(m, self._data)
        self._inertia_dirty = inertial
        self.draw = draw
