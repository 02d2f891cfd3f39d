"""What a reality-gap axis is: its range, its kind, who applies it, and its declaration
(:func:`axis`, one :class:`~arrl.sim.profiles.profile.Profile` field per axis)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arrl.model.params import JOINT_NAMES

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


ZERO = Range.exact(0.0)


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
    return field(default=None if kind.replaces else ZERO, metadata={"axis": spec})


