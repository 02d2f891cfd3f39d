"""Reality-gap profiles as data: how the simulated robot may differ from the nominal model.

The profiles live in ``profiles.toml`` next to this module (its header comment states the
axes, their units and the value syntax). Three kinds of name resolve to a :class:`Profile`:

- ``"nominal"``: no perturbation at all;
- ``"randomised:R"``, R in (0, 1]: the domain randomisation of paper section III-E, a fresh
  draw per episode, every range of the ``[randomised]`` template scaled linearly with R;
- the fixed evaluation profiles (``evaluation`` in the file, e.g. ``"real_robot"``, the
  stand-in for the real robot of the sim-to-real evaluations of paper section IV-D).

Every axis is declared once, as a field of :class:`Profile` made by :func:`axis` (its unit,
components, kind, who applies it and the :class:`ProfileDraw` field it lands in); ``AXES`` is
read from those fields, and the parsing, the checks, the draw and :class:`ProfileDraw`'s checks
follow from it. Adding an axis is one such field plus the code that applies it (and, when it
lands in a new draw field, that field of :class:`ProfileDraw`: the import refuses a mismatch).

A :class:`Profile` draws one episode's :class:`ProfileDraw` from a generator; a
:class:`ModelPerturber` writes the draw's physical axes into a compiled ``MjModel`` (and
restores the nominal model exactly). The gain mismatch and the sensor axes (IMU, encoders,
latency) are only carried by the draw: the simulator robot applies them.
"""

from __future__ import annotations

import enum
import functools
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, get_type_hints

import mujoco
import numpy as np

from arrl.model.params import JOINT_NAMES

DEFAULT_FILE = Path(__file__).with_name("profiles.toml")
N_JOINTS = len(JOINT_NAMES)
NOMINAL = "nominal"
BODIES = None  # an axis's components: one per robot body (the model's nbody - 1)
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


# --- what an axis is ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Kind:
    """How an axis's numbers read: what its draw holds (and its identity), and which ranges are allowed.

    Fields:
        name: for reprs.
        factor: a fractional change: the draw holds the factor 1 + value (identity 1).
        replaces: the model's value itself: a profile that omits the axis (None) keeps the model's.
        integer: whole numbers, drawn as integers and never scaled with R.
        lowest, strict: the smallest allowed low bound (``strict``: the low bound must exceed it).
        refusal: the message for a low bound out of bounds (or a bound not an integer), ``{lo}``, ``{hi}``.
    """

    name: str
    factor: bool = False
    replaces: bool = False
    integer: bool = False
    lowest: float = -math.inf
    strict: bool = False
    refusal: str = ""

    @property
    def identity(self) -> float | int | None:
        """The draw's value of an axis left out: nothing changed."""
        return 1.0 if self.factor else None if self.replaces else 0 if self.integer else 0.0

    def refuses(self, lo: float, hi: float) -> str | None:
        """The problem with one component's finite ``(low, high)``, or None when allowed."""
        bad = lo < self.lowest or (self.strict and lo == self.lowest) or (
            self.integer and (lo != int(lo) or hi != int(hi)))
        return self.refusal.format(lo=lo, hi=hi) if bad else None


RELATIVE = Kind("relative", factor=True, lowest=-1.0,  # a fractional change: the factor 1 + value
                refusal="a fractional change below -1 ({lo}) makes a negative factor")
OFFSET = Kind("offset")  # added to the nominal value (or to the truth, for a sensor)
ABSOLUTE = Kind("absolute", replaces=True, lowest=0.0, strict=True, refusal="must be positive ({lo})")
NOISE_STD = Kind("std", lowest=0.0, refusal="a noise std cannot be negative ({lo})")
STEPS = Kind("steps", integer=True, lowest=0.0, refusal="must be non-negative integers ({lo}, {hi})")
MAGNITUDE = Kind("magnitude", lowest=0.0, refusal="cannot be negative ({lo})")  # N s, s
ANGLE = Kind("angle")  # rad, any value


class Applies(enum.Enum):
    """Who applies an axis's draw; it decides which of :class:`ProfileDraw`'s checks count the axis."""

    MODEL = "written into the compiled MjModel by ModelPerturber.apply (has_physical_change)"
    GAINS = "scales the PD gains the joints really apply (SimRobot.set_gains)"
    SENSORS = "corrupts what the IMU and encoders read (SimRobot.read_state, has_sensor_error)"
    COMMANDS = "delays every command (SimRobot.send)"
    # Drawn after every other axis and only by a profile that pushes (push_impulse not 0), so every
    # other profile's random stream is as it was before pushes existed.
    PUSH = "a push on the torso (SimRobot.send)"


MODEL, GAINS, SENSORS, COMMANDS, PUSH = Applies


@dataclass(frozen=True)
class Axis:
    """One reality-gap axis, as its :class:`Profile` field declares it (see :func:`axis`).

    Fields:
        name: the profile file's key and the :class:`Profile` field.
        unit: of the file's numbers (``"fraction"`` for a relative axis).
        components: how many; None (``BODIES``): one per robot body.
        kind: how the numbers read (:class:`Kind`).
        applies: who applies the draw (:class:`Applies`).
        draw: the :class:`ProfileDraw` field it lands in; axes that share one are concatenated
            in declaration order (``imu_bias``: the angle bias, then the rate bias).
        doc: what it changes.
    """

    name: str
    unit: str
    components: int | None
    kind: Kind
    applies: Applies
    draw: str
    doc: str


def axis(unit: str, components: int | None, kind: Kind, applies: Applies, doc: str, draw: str | None = None) -> Any:
    """A :class:`Profile` field for one axis: a :class:`Range` defaulting to the identity (None for
    an :data:`ABSOLUTE` axis, the model's value kept). ``draw``: the :class:`ProfileDraw` field, when
    it is not the axis's name."""
    spec = dict(unit=unit, components=components, kind=kind, applies=applies, draw=draw, doc=doc)
    return field(default=None if kind.replaces else _ZERO, metadata={"axis": spec})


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
        return all(getattr(self, a.name) == (None if a.kind.replaces else _ZERO) for a in AXES.values())

    @property
    def pushes(self) -> bool:
        return self.push_impulse != _ZERO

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
        size = AXES[axis].components
        if size is not None and len(lows) != size:
            raise ValueError(f"axis {axis}: {len(lows)} components given, the axis has {size}")
        return Range(tuple(lows), tuple(highs))
    raise ValueError(f"axis {axis}: bad value {value!r} (a number, [low, high], or one per component)")


def _check_range(r: Range, axis: str) -> None:
    refuses = AXES[axis].kind.refuses
    for lo, hi in zip(r.low, r.high):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"axis {axis}: non-finite bound")
        if lo > hi:
            raise ValueError(f"axis {axis}: low {lo} > high {hi}")
        if (problem := refuses(lo, hi)) is not None:
            raise ValueError(f"axis {axis}: {problem}")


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
    if AXES[axis].kind.integer and any(scaled):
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
        unknown = sorted(set(table) - set(AXES))
        if unknown:
            fail(f"profile [{name}]: unknown axis {', '.join(map(repr, unknown))}; axes are {', '.join(AXES)}")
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
