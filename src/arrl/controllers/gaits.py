"""The four open-loop hind-leg gaits of the bipedal base controller (paper section III-B, Fig. 4).

A gait is a foot path of each hind leg in the **gait frame**: the leg's sagittal plane with its
origin at the hip joint, x forward and y up *along the floor* when the torso has the stance
pitch. The leg plane of :mod:`arrl.model.kinematics` turns with the torso, and at the bipedal
stance its x axis points almost straight up (pitch 1.27 rad), so a path drawn there would
lift the foot backward; :class:`GaitGeometry` rotates the path into the leg plane by a fixed
``frame_pitch`` (the stance pitch; 0 draws it in the leg plane itself) before the planar IK on
the stance's knee branch (knee negative in the bipedal stance).

Timing (paper section III-C and the original code): one gait cycle lasts 2T with T = pi / omega. A leg swings for tau in [0, T) and
is in stance for tau in [T, 2T); the right leg's tau is the cycle time, the left leg's lags by T.
(x0, y0) is the foot at the stance. In stance every gait but Line slides the foot back from
x0 + dx to x0 at floor height: x = x0 + dx - (tau - T) dx / T, y = y0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arrl.model.kinematics import planar_fk, planar_ik
from arrl.model.params import RobotParams
from arrl.model.poses import biped_hind_leg
from arrl.robots import DEFAULT_PARAMS

GAITS = ("line", "sine", "rose", "triangle")
# Columns of GaitGenerator.targets: the hind joints in JOINT_NAMES order
HIND_TARGET_COLUMNS = ("RR_hip", "RR_knee", "RL_hip", "RL_knee")


def check_gait(gait: str | None) -> str | None:
    """The gait name, or None for no gait ("none" accepted); ValueError for anything else."""
    if gait is None or gait == "none":
        return None
    if gait not in GAITS:
        raise ValueError(f"unknown gait {gait!r}; choose from {', '.join(GAITS)} or none")
    return gait


@dataclass(frozen=True)
class GaitShape:
    """The shape of one gait cycle: what the base controller's theta' sets (paper section III-C)."""

    amplitude: float  # A: foot lift in m (Sine, Rose); joint swing in rad (Line, Triangle)
    omega: float  # rad/s; the half period is T = pi / omega
    dx: float  # m, step length along the floor

    @property
    def half_period(self) -> float:
        return math.pi / self.omega


@dataclass(frozen=True)
class GaitGeometry:
    """A hind leg's stance and the gait frame: where paths start and how they become joints."""

    hip: float  # stance hip angle, rad
    knee: float  # stance knee angle, rad; its sign picks the IK branch
    frame_pitch: float  # rad, the gait frame's tilt from the leg plane (nose-up positive)
    b: float  # thigh length, m
    c: float  # shank length (knee to foot centre), m

    @classmethod
    def bipedal(cls, k: float | None = None, knee: float | None = None, frame_pitch: float | None = None,
                params: RobotParams = DEFAULT_PARAMS) -> "GaitGeometry":
        """The bipedal stance of the standing equation (``k``, ``knee`` None: the robot's); the gait
        frame level with the floor."""
        hip, knee, pitch = biped_hind_leg(k, knee, params)
        return cls(hip, knee, pitch if frame_pitch is None else frame_pitch, params.thigh_length, params.shank_length)

    @property
    def knee_sign(self) -> float:
        return 1.0 if self.knee >= 0 else -1.0

    def fk(self, hip, knee) -> np.ndarray:
        """Foot centre (..., 2) in the gait frame for hip/knee angles."""
        leg = planar_fk(hip, knee, self.b, self.c)
        cp, sp = math.cos(self.frame_pitch), math.sin(self.frame_pitch)
        # the torso pitched nose-up by frame_pitch turns leg-plane vectors by +frame_pitch
        return np.stack([leg[..., 0] * cp - leg[..., 1] * sp, leg[..., 0] * sp + leg[..., 1] * cp], axis=-1)

    def ik(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Hip and knee angles that put the foot at gait-frame (x, y), on the stance's branch."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        cp, sp = math.cos(self.frame_pitch), math.sin(self.frame_pitch)
        return planar_ik(x * cp + y * sp, -x * sp + y * cp, self.b, self.c, self.knee_sign)

    @property
    def origin(self) -> np.ndarray:
        """(x0, y0): the foot at the stance."""
        return self.fk(self.hip, self.knee)


def _stance(tau, shape: GaitShape, origin) -> tuple[np.ndarray, np.ndarray]:
    t = shape.half_period
    return origin[0] + shape.dx - (tau - t) * shape.dx / t, np.full_like(tau, origin[1])


def sine_swing(tau, shape: GaitShape, origin) -> tuple[np.ndarray, np.ndarray]:
    """Sine swing: x = x0 + dx tau / T, y = y0 + A sin(pi tau / T), tau in [0, T)."""
    t = shape.half_period
    return origin[0] + shape.dx * tau / t, origin[1] + shape.amplitude * np.sin(np.pi * tau / t)


def rose_swing(tau, shape: GaitShape, origin) -> tuple[np.ndarray, np.ndarray]:
    """Rose swing: alpha = (pi/4)(T - tau)/T, x = x0 + dx cos 2alpha cos alpha, y = y0 + 4A cos 2alpha sin alpha.

    The lift uses 4A as the original code does; the paper prints 4A/dx. The petal rises to
    about 1.09 A at its top, so A keeps the meaning of a lift height as in the Sine gait.
    """
    alpha = (np.pi / 4) * (shape.half_period - tau) / shape.half_period
    petal = np.cos(2 * alpha)
    return origin[0] + shape.dx * petal * np.cos(alpha), origin[1] + 4 * shape.amplitude * petal * np.sin(alpha)


def triangle_corners(shape: GaitShape, geometry: GaitGeometry) -> np.ndarray:
    """p0 (stance foot), p1 = FK(hip + A, knee - A) (up and forward), p2 = (x0 + dx, y0): shape (3, 2)."""
    p0 = geometry.origin
    p1 = geometry.fk(geometry.hip + shape.amplitude, geometry.knee - shape.amplitude)
    return np.stack([p0, p1, p0 + (shape.dx, 0.0)])


def triangle_swing(tau, shape: GaitShape, geometry: GaitGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Triangle swing: p0 -> p1 over [0, T/2), p1 -> p2 over [T/2, T), each eased by e = (sin(2 omega tau - pi/2) + 1)/2.

    e runs 0 -> 1 over the first move and 1 -> 0 over the second, so the second move is
    p = p2 + e (p1 - p2). The paper's second line (x1 - e (x2 - x1), and y dropping to y0 at T/2)
    jumps at T/2; we follow the text: both moves are eased and continuous.
    """
    p0, p1, p2 = triangle_corners(shape, geometry)
    ease = (np.sin(2 * shape.omega * tau - np.pi / 2) + 1) / 2
    first = tau < shape.half_period / 2
    start = np.where(first[..., None], p0, p2)
    point = start + ease[..., None] * (p1 - start)
    return point[..., 0], point[..., 1]


def line_joints(tau, shape: GaitShape, geometry: GaitGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Line: no step; during swing the hip rises and the knee falls by the same A sin(pi tau / T) (rad).

    Hip up and knee down by the same angle keeps the shank's orientation and swings the foot
    forward and up with the thigh; in stance the leg holds the stance angles.
    """
    t = shape.half_period
    lift = np.where(tau < t, shape.amplitude * np.sin(np.pi * np.minimum(tau, t) / t), 0.0)
    return geometry.hip + lift, geometry.knee - lift


_SWINGS = {"sine": sine_swing, "rose": rose_swing}


def foot_path(gait: str, tau, shape: GaitShape, geometry: GaitGeometry) -> np.ndarray:
    """Foot target (..., 2) in the gait frame at cycle times ``tau`` in [0, 2T) of one leg."""
    tau = np.asarray(tau, float)
    if gait == "line":
        return geometry.fk(*line_joints(tau, shape, geometry))
    origin = geometry.origin
    if gait == "triangle":
        swing = triangle_swing(tau, shape, geometry)
    else:
        swing = _SWINGS[check_gait(gait)](tau, shape, origin)
    stance = _stance(tau, shape, origin)
    in_swing = tau < shape.half_period
    return np.stack([np.where(in_swing, swing[0], stance[0]), np.where(in_swing, swing[1], stance[1])], axis=-1)


def leg_joint_targets(gait: str, tau, shape: GaitShape, geometry: GaitGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Hip and knee targets of one leg at cycle times ``tau``."""
    if gait == "line":
        return line_joints(np.asarray(tau, float), shape, geometry)
    path = foot_path(gait, tau, shape, geometry)
    return geometry.ik(path[..., 0], path[..., 1])


class GaitGenerator:
    """Per-tick hind-leg joint targets, one gait cycle at a time.

    When a cycle starts, all its ticks are computed in one vectorised pass (measured: an IK per
    tick in Python caps the env at ~730 steps/s), so a policy step is a slice of a table. A new
    shape waits for the next cycle boundary: A and omega change only there (the original code). A cycle
    holds whole ticks, tau = 0, dt, 2 dt, ... < 2T; the next starts again at tau = 0.

    Args:
        gait: one of :data:`GAITS`.
        geometry: stance and gait frame of the hind legs (both legs alike).
        dt: physics tick, s.
        omega_min: rad/s; slower frequencies are raised to it (omega = 0 would never end its cycle).
    """

    def __init__(self, gait: str, geometry: GaitGeometry, dt: float, omega_min: float = 0.5):
        if check_gait(gait) is None:
            raise ValueError("a gait generator needs a gait")
        if not omega_min > 0:
            raise ValueError(f"omega_min must be positive, got {omega_min}")
        self.gait = gait
        self.geometry = geometry
        self.dt = dt
        self.omega_min = omega_min
        self.shape: GaitShape | None = None
        self._pending: GaitShape | None = None
        self._table = np.empty((0, 4))
        self._cursor = 0
        self.cycles_started = 0

    def reset(self, shape: GaitShape) -> None:
        """Start a new cycle now with ``shape``."""
        self._pending = None
        self._start_cycle(shape)
        self.cycles_started = 1

    def set_shape(self, shape: GaitShape) -> None:
        """Use ``shape`` from the next cycle boundary on."""
        self._pending = shape

    @property
    def cycle_ticks(self) -> int:
        return len(self._table)

    @property
    def tick_in_cycle(self) -> int:
        return self._cursor

    def _start_cycle(self, shape: GaitShape) -> None:
        shape = GaitShape(shape.amplitude, max(shape.omega, self.omega_min), shape.dx)
        if shape != self.shape:  # a cycle of the same shape replays the same table (read-only)
            half = shape.half_period
            ticks = max(1, math.ceil(2 * half / self.dt - 1e-9))
            tau = np.arange(ticks) * self.dt
            right = leg_joint_targets(self.gait, tau, shape, self.geometry)
            left = leg_joint_targets(self.gait, np.mod(tau + half, 2 * half), shape, self.geometry)
            self._table = np.column_stack([right[0], right[1], left[0], left[1]])
            self._table.flags.writeable = False
        self._cursor = 0
        self.shape = shape

    def targets(self, n: int) -> np.ndarray:
        """Targets (n, 4) for the next ``n`` ticks (columns :data:`HIND_TARGET_COLUMNS`); advances the clock."""
        if self.shape is None:
            raise RuntimeError("reset the gait generator with a shape first")
        end = self._cursor + n
        if end <= len(self._table):  # the common case: inside one cycle
            rows = self._table[self._cursor:end]
            self._cursor = end
            return rows
        parts = []
        while n > 0:
            if self._cursor == len(self._table):
                self._start_cycle(self._pending or self.shape)
                self._pending = None
                self.cycles_started += 1
            take = min(n, len(self._table) - self._cursor)
            parts.append(self._table[self._cursor:self._cursor + take])
            self._cursor += take
            n -= take
        return np.concatenate(parts)
