"""A profile (:class:`Profile`, whose fields declare the axes) and one episode's draw of it
(:class:`ProfileDraw`), with the check that the two agree."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import get_type_hints

import numpy as np

from arrl.sim.profiles.axes import (ABSOLUTE, ANGLE, BODIES, COMMANDS, GAINS, MAGNITUDE, MODEL, N_JOINTS, NOISE_STD,
                                    NOMINAL, OFFSET, PUSH, PUSH_SECONDS, RELATIVE, SENSORS, STEPS, ZERO, Applies,
                                    Axis, Kind, Range, axis)


@dataclass(frozen=True)
class Profile:
    """A named reality-gap profile: one :class:`Range` per axis (see ``profiles.toml``).

    Fields:
        name: ``"nominal"``, a fixed profile's name, or ``"randomised:R"``.
        R: the randomisation level of a template profile; None for fixed ones.
        the axes: each declared below by :func:`axis` with its unit, components, kind, who
            applies it and what it changes. An omitted axis is its identity (factor 1, offset
            0, no noise, no delay, no push; the model's own ground friction).
    """

    name: str
    R: float | None = None
    # The axes, in draw order (it fixes the random stream).
    link_mass: Range = axis("fraction", BODIES, RELATIVE, MODEL, "each robot body's mass and inertia (trunk first)",
                            draw="mass_scale")
    com_offset: Range = axis("m", 3, OFFSET, MODEL, "the trunk's CoM, x, y, z")
    joint_damping: Range = axis("N m s/rad", N_JOINTS, OFFSET, MODEL, "each joint's viscous damping")
    joint_frictionloss: Range = axis("N m", N_JOINTS, OFFSET, MODEL, "each joint's dry friction")
    torque_limit: Range = axis("fraction", N_JOINTS, RELATIVE, MODEL, "each joint's torque limit and stall torque",
                               draw="torque_scale")
    ground_friction: Range | None = axis("coefficient", 1, ABSOLUTE, MODEL,
                                         "the sliding friction of the floor and the robot's geoms")
    contact_timeconst: Range = axis("fraction", 1, RELATIVE, MODEL, "the contact time constant (solref[0])",
                                    draw="contact_timeconst_scale")
    kp: Range = axis("fraction", 1, RELATIVE, GAINS, "the P gain, one factor for all joints", draw="kp_scale")
    kd: Range = axis("fraction", 1, RELATIVE, GAINS, "the D gain, one factor for all joints", draw="kd_scale")
    imu_angle_noise: Range = axis("rad", 3, NOISE_STD, SENSORS, "noise on roll, pitch, yaw", draw="imu_noise")
    imu_rate_noise: Range = axis("rad/s", 3, NOISE_STD, SENSORS, "noise on the angular rate x, y, z", draw="imu_noise")
    imu_angle_bias: Range = axis("rad", 3, OFFSET, SENSORS, "per-episode bias on roll, pitch, yaw", draw="imu_bias")
    imu_rate_bias: Range = axis("rad/s", 3, OFFSET, SENSORS, "per-episode bias on the angular rate", draw="imu_bias")
    encoder_offset: Range = axis("rad", N_JOINTS, OFFSET, SENSORS, "per-episode offset of each joint encoder")
    encoder_noise: Range = axis("rad", 1, NOISE_STD, SENSORS, "noise on the joint angles, all joints")
    latency: Range = axis("policy steps", 1, STEPS, COMMANDS, "delay of every command", draw="latency_steps")
    push_impulse: Range = axis("N s", 1, MAGNITUDE, PUSH, f"one push on the torso (0: none), over {PUSH_SECONDS} s")
    push_direction: Range = axis("rad", 1, ANGLE, PUSH, "its heading in the floor plane from the world x axis "
                                 "(the walking direction): 0 forward, pi/2 to the robot's left, pi backward")
    push_time: Range = axis("s", 1, MAGNITUDE, PUSH, "after the episode's first command, when it starts")

    @property
    def is_nominal(self) -> bool:
        """True when every axis is its identity (the draw is the nominal robot)."""
        return all(getattr(self, a.name) == (None if a.kind.replaces else ZERO) for a in AXES.values())

    @property
    def pushes(self) -> bool:
        return self.push_impulse != ZERO

    def draw(self, rng: np.random.Generator, n_bodies: int) -> "ProfileDraw":
        """One episode's realisation for a model with ``n_bodies`` robot bodies (``nbody - 1``).

        Every profile consumes the same ``rng.random`` variates (their count depends on
        ``n_bodies`` only), so the generator's later stream never depends on the profile;
        a nominal profile draws the identity exactly. A profile that pushes then draws the
        push axes (``Applies.PUSH``).
        """
        if int(n_bodies) != n_bodies or n_bodies < 1:
            raise ValueError(f"n_bodies must be a positive integer, got {n_bodies}")
        values = self._realise([a for a in AXES.values() if a.applies is not PUSH], rng, int(n_bodies))
        if self.pushes:  # after the other axes: their variates are the same with or without a push
            values |= self._realise([a for a in AXES.values() if a.applies is PUSH], rng, int(n_bodies))
        return ProfileDraw(**{f.name: f.of(values) for f in DRAW_FIELDS.values()})

    def _realise(self, axes: list[Axis], rng: np.random.Generator, n_bodies: int) -> dict[str, np.ndarray | None]:
        """Each axis's values, uniform in its range (integers for an integer axis), from one block of variates."""
        sizes = [n_bodies if a.components is None else a.components for a in axes]
        u = rng.random(sum(sizes))
        values, start = {}, 0
        for a, n in zip(axes, sizes):
            ui = u[start: start + n]
            start += n
            r = getattr(self, a.name)
            if r is None:
                values[a.name] = None
                continue
            try:
                lo, hi = r.bounds(n)
            except ValueError as err:
                raise ValueError(f"profile {self.name!r}, axis {a.name}: {err}") from None
            if a.kind.integer:
                values[a.name] = np.minimum(lo + np.floor((hi - lo + 1.0) * ui), hi)
            else:
                values[a.name] = lo + (hi - lo) * ui
        return values


def _axes_of(profile_cls: type) -> dict[str, Axis]:
    """The axes a profile class declares (its fields made by :func:`axis`), in declaration order."""
    specs = {f.name: f.metadata["axis"] for f in fields(profile_cls) if "axis" in f.metadata}
    return {name: Axis(name, **{**spec, "draw": spec["draw"] or name}) for name, spec in specs.items()}


AXES: dict[str, Axis] = _axes_of(Profile)  # axis name -> its declaration, in draw order


@dataclass(frozen=True)
class _DrawField:
    """One :class:`ProfileDraw` field and the axes that land in it, in declaration order (one kind
    and one applier: :func:`_check_declarations`)."""

    name: str
    axes: tuple[Axis, ...]
    kind: Kind = field(init=False)
    applies: Applies = field(init=False)
    scalar: bool = field(init=False)  # one axis of one component: a number, else an array
    size: int | None = field(init=False)  # components; None: one per robot body

    def __post_init__(self):
        sizes = [a.components for a in self.axes]
        for name, value in (("kind", self.axes[0].kind), ("applies", self.axes[0].applies),
                            ("scalar", sizes == [1]), ("size", None if None in sizes else sum(sizes))):
            object.__setattr__(self, name, value)

    @property
    def annotation(self) -> str:
        """The :class:`ProfileDraw` field's type, as written there."""
        if not self.scalar:
            return "np.ndarray"
        return "float | None" if self.kind.replaces else "int" if self.kind.integer else "float"

    def changed(self, value) -> bool:
        """True when a draw's ``value`` of this field is not its identity."""
        identity = self.kind.identity
        return value is not None if identity is None else bool(np.any(value != identity))

    def of(self, values: dict[str, np.ndarray | None]):
        """This field of a draw from its axes' values (axes not drawn: the identity)."""
        if any(a.name not in values for a in self.axes):
            return self.kind.identity
        parts = [values[a.name] for a in self.axes]
        if any(p is None for p in parts):  # an absolute axis the profile leaves to the model
            return None
        v = parts[0] if len(parts) == 1 else np.concatenate(parts)
        v = 1.0 + v if self.kind.factor else v
        if self.scalar:
            return int(v[0]) if self.kind.integer else float(v[0])
        return v


def _draw_fields(axes: dict[str, Axis]) -> dict[str, _DrawField]:
    grouped: dict[str, list[Axis]] = {}
    for a in axes.values():
        grouped.setdefault(a.draw, []).append(a)
    return {name: _DrawField(name, tuple(group)) for name, group in grouped.items()}


DRAW_FIELDS: dict[str, _DrawField] = _draw_fields(AXES)
_ARRAY_FIELDS = tuple(f for f in DRAW_FIELDS.values() if not f.scalar)


@dataclass(frozen=True, eq=False)
class ProfileDraw:
    """One episode's realisation of a :class:`Profile` (arrays are read-only).

    A field holds the :class:`Profile` axes that name it as their ``draw`` (see their declarations
    there for units and meaning): a relative axis as its factor 1 + value (the ``*_scale`` fields),
    an absolute one as the value itself (None: the model's). An axis of one component is a number
    (an int for ``latency_steps``); other fields are arrays of their axes' components, concatenated
    in declaration order: ``mass_scale`` (n_bodies,) for model bodies 1..nbody-1, trunk first;
    ``imu_bias`` and ``imu_noise`` (6,): roll, pitch, yaw (rad), then omega x, y, z (rad/s). A number
    given for an array of fixed size is every component's value. ``push_impulse`` 0 N s is no push.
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
        for f in _ARRAY_FIELDS:
            a = np.array(getattr(self, f.name), float)
            if a.ndim == 0 and f.size is not None:
                a = np.full(f.size, float(a))
            if a.ndim != 1 or (f.size is not None and a.shape[0] != f.size):
                raise ValueError(f"ProfileDraw.{f.name}: expected shape ({f.size or 'n_bodies'},), got {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, f.name, a)

    @classmethod
    def identity(cls, n_bodies: int) -> "ProfileDraw":
        """The nominal robot's draw."""
        return Profile(NOMINAL).draw(np.random.default_rng(0), n_bodies)

    def _changes(self, applies: Applies) -> bool:
        """True when a field applied by ``applies`` is not its identity."""
        return any(f.changed(getattr(self, f.name)) for f in DRAW_FIELDS.values() if f.applies is applies)

    @property
    def has_physical_change(self) -> bool:
        """True when the model differs from nominal (masses, CoM, joints, torque, contact)."""
        return self._changes(MODEL)

    @property
    def has_sensor_error(self) -> bool:
        """True when the IMU or encoders read anything but the truth (latency excluded)."""
        return self._changes(SENSORS)

    @property
    def pushes(self) -> bool:
        """True when the episode has a push (its direction and time matter only then)."""
        return self.push_impulse != 0.0

    @property
    def is_identity(self) -> bool:
        """The nominal robot: no physical change, exact gains and sensors, no latency, no push."""
        return not (any(self._changes(a) for a in Applies if a is not PUSH) or self.pushes)

    def as_dict(self) -> dict:
        """Plain values (lists, floats, ints), e.g. for a run's log."""
        return {f.name: (v.tolist() if isinstance(v := getattr(self, f.name), np.ndarray) else v) for f in fields(self)}

    def __eq__(self, other) -> bool:
        if not isinstance(other, ProfileDraw):
            return NotImplemented
        return all(getattr(self, f) == getattr(other, f) if DRAW_FIELDS[f].scalar
                   else np.array_equal(getattr(self, f), getattr(other, f)) for f in DRAW_FIELDS)

    __hash__ = None


_DRAW_TYPES = {"np.ndarray": np.ndarray, "float | None": float | None, "int": int, "float": float}


def _check_declarations(profile_cls: type = Profile, draw_cls: type = ProfileDraw) -> None:
    """Refuse (TypeError) axes that the two dataclasses do not match: an axis field of ``profile_cls``
    typed other than ``Range`` (``Range | None`` for an absolute axis), axes sharing a draw field
    with different kinds or appliers, or ``draw_cls`` fields other than the draw fields the axes
    name, each typed as its axes make it. Run at import, so that a new axis fails there, saying
    what to add."""
    axes, types = _axes_of(profile_cls), get_type_hints(profile_cls)
    for a in axes.values():
        want = Range | None if a.kind.replaces else Range
        if types[a.name] != want:
            raise TypeError(f"axis {a.name}: the Profile field must be typed {want}, got {types[a.name]}")
    draws, have = _draw_fields(axes), get_type_hints(draw_cls)
    for f in draws.values():
        if len({(a.kind, a.applies) for a in f.axes}) != 1:
            raise TypeError(f"ProfileDraw.{f.name}: its axes {[a.name for a in f.axes]} differ in kind or applier")
        if f.name not in have:
            raise TypeError(f"axis {f.axes[0].name} lands in ProfileDraw.{f.name}, which is not a field: "
                            f"add `{f.name}: {f.annotation}` to ProfileDraw")
        if have[f.name] != _DRAW_TYPES[f.annotation]:
            raise TypeError(f"ProfileDraw.{f.name} must be typed {f.annotation}, got {have[f.name]}")
    if extra := sorted(have.keys() - draws.keys()):
        raise TypeError(f"ProfileDraw.{extra[0]} is no axis's draw field")


_check_declarations()


