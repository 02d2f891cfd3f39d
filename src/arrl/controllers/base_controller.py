"""The bipedal base controller pi_theta' (paper section III-B): PD balance on the front
legs plus an open-loop gait on the hind legs, parameterised by

    theta' = {A/omega, omega, Kpp, Kdp, Kpy, Kdy, dx}.

Front legs (paper eqs. 4-5), once per policy step, with omega the torso's attitude rates:
    u_hip = -(Kpp e_pitch + Kdp de_pitch/dt)    on both front hips,
    u_abd = -(Kpy yaw + Kdy dyaw/dt)            on the front abductions, mirrored (FR +u, FL -u),
with e_pitch = pitch_ref - pitch, positive when the torso leans forward. That is the original's
sign (its pitch is nose-down positive); with our nose-up pitch it makes the arms swing *backward*
(front hip angle down) when the torso tips forward, moving the CoM back over the feet.
The increments are added to a front reference angle. The original adds them to the measured
angle, which lets the arms droop under gravity, and summing them winds up against the joint
limit; the default here sums them into an offset from the stance that leaks back by
``front_leak`` per step and is bounded by ``front_offset_limit`` (``front_reference="measured"``
keeps the original). Front knees follow the front hip (the original's piecewise-linear law);
hind abductions hold 0. Without a gait ("none") the hind legs hold the stance: the PD-only
controller that holds the robot after the stand-up.

Why one module: pi_theta' is one law (eqs. 4-5 and the gait) with its theta' ranges and config;
splitting the front PD from the hind gait would split one policy step across files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from arrl.controllers.gaits import GAITS, GaitGenerator, GaitGeometry, GaitShape, check_gait
from arrl.model.attitude import rpy_rates_scalar
from arrl.model.params import JOINT_KINDS, JOINT_NAMES, LEG_NAMES, RobotParams
from arrl.robots import DEFAULT_PARAMS

__all__ = [
    "GAITS", "THETA_NAMES", "THETA_RANGES", "STATE_JOINTS", "BaseController", "BaseControllerConfig",
    "ThetaRanges", "theta_ranges", "theta_bounds", "gait_shape", "as_theta", "theta_dict", "mid_theta", "random_theta", "front_knee_from_hip",
]

# theta' and its units: A_over_omega, A per omega in the original's units (A = A_over_omega * omega / 500);
# omega, rad/s (half period pi / omega); Kpp, Kdp, rad of front-hip increment per policy step per rad
# of pitch error, per rad/s of pitch rate; Kpy, Kdy, the same of front abduction for yaw; dx, m of step length
THETA_NAMES = ("A_over_omega", "omega", "Kpp", "Kdp", "Kpy", "Kdy", "dx")
# The eight joints of the state and the action, in the paper's order.
STATE_JOINTS = ("FR_abad", "FL_abad", "FR_hip", "FL_hip", "RR_hip", "RL_hip", "RR_knee", "RL_knee")
STATE_JOINT_INDEX = np.array([JOINT_NAMES.index(name) for name in STATE_JOINTS])
FRONT_INDEX = STATE_JOINT_INDEX[:4]  # FR_abad, FL_abad, FR_hip, FL_hip
FRONT_KNEE_INDEX = np.array([JOINT_NAMES.index("FR_knee"), JOINT_NAMES.index("FL_knee")])
HIND_INDEX = np.array([JOINT_NAMES.index(n) for n in ("RR_hip", "RR_knee", "RL_hip", "RL_knee")])  # gait columns
_HIND_STATE_TO_GAIT = np.array([0, 2, 1, 3])  # (RR_hip, RL_hip, RR_knee, RL_knee) -> gait columns
_NO_FRONT_TARGET = (None,) * len(FRONT_INDEX)  # no additive residual on the front joints

ORIGINAL_TICKS_PER_SECOND = 500.0  # the original's omega was in rad per 2 ms tick: [0, 0.03] = [0, 15] rad/s


@dataclass(frozen=True)
class ThetaRanges:
    """The ranges theta' lives in: what the optimisers search, the random first theta' draws from,
    and every given theta' is checked against. (low, high) each; A_over_omega and the amplitude A
    per gait key ("triangle", or None for the others)."""

    omega: tuple[float, float]  # rad/s
    gains: tuple[float, float]  # Kpp, Kdp, Kpy, Kdy
    dx: tuple[float, float]  # m, step length
    a_over_omega: Mapping  # A per omega in the original's units (A = A_over_omega * omega / 500)
    amplitude: Mapping  # the clip of A: rad for Triangle (and Line), m for Sine and Rose


THETA_RANGES = {
    # paper section III-B and the original code (its omega in rad per 2 ms tick: [0, 0.03])
    "paper": ThetaRanges(omega=(0.0, 15.0), gains=(0.0, 0.1), dx=(0.0, 0.05),
                         a_over_omega={"triangle": (8.0, 11.0), None: (0.0, 3.0)},
                         amplitude={"triangle": (0.09, 2.0), None: (0.01, 0.2)}),
    # longer and quicker steps than the paper allows, for gaits a residual stabilises: dx to 0.12 m
    # (an open-loop Sine walked 1.70 m in 20 s at dx 0.069 m) and omega to 25 rad/s; the rest as the paper
    "wide": ThetaRanges(omega=(0.0, 25.0), gains=(0.0, 0.1), dx=(0.0, 0.12),
                        a_over_omega={"triangle": (8.0, 11.0), None: (0.0, 3.0)},
                        amplitude={"triangle": (0.09, 2.0), None: (0.01, 0.2)}),
}
DEFAULT_THETA_RANGES = "paper"
_PAPER = THETA_RANGES[DEFAULT_THETA_RANGES]
OMEGA_RANGE, GAIN_RANGE, DX_RANGE = _PAPER.omega, _PAPER.gains, _PAPER.dx  # the paper's, by name
A_OVER_OMEGA_RANGE, AMPLITUDE_RANGE = _PAPER.a_over_omega, _PAPER.amplitude


def theta_ranges(name: str) -> ThetaRanges:
    """The named ranges of theta' (:data:`THETA_RANGES`); ValueError naming the valid ones."""
    try:
        return THETA_RANGES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown theta' ranges {name!r}; choose from {', '.join(THETA_RANGES)}") from None

# Front knee from front hip (the original): keeps the forearm tucked as the arm swings.
_KNEE_BREAK_HIP, _KNEE_SLOPE_UPPER = -2.3022, -0.6354
_KNEE_SLOPE_LOWER, _KNEE_OFFSET_LOWER = 1.7430, 5.4759

# Per-joint target range (JOINT_NAMES order), inside the hard limits; reaching it costs cost_l.
DEFAULT_TARGET_RANGE = (
    (-0.8, 0.8), (-2.5, -0.4), (-2.5, 2.5),  # FR: abad, hip (arm), knee (follows the hip)
    (-0.8, 0.8), (-2.5, -0.4), (-2.5, 2.5),  # FL
    (-0.8, 0.8), (-2.5, 1.0), (-2.5, -0.05),  # RR: the knee stays on the bipedal (negative) branch
    (-0.8, 0.8), (-2.5, 1.0), (-2.5, -0.05),  # RL
)


def front_knee_from_hip(hip):
    """Front knee target from the front hip (original): -0.6354 hip above -2.3022, else 1.7430 hip + 5.4759."""
    hip = np.asarray(hip, float)
    return np.where(hip > _KNEE_BREAK_HIP, _KNEE_SLOPE_UPPER * hip, _KNEE_SLOPE_LOWER * hip + _KNEE_OFFSET_LOWER)


def _gait_key(gait: str | None):
    return "triangle" if gait == "triangle" else None


def theta_bounds(gait: str | None, ranges: str = DEFAULT_THETA_RANGES) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of theta' in :data:`THETA_NAMES` order for a gait (paper section III-B), in the named ranges."""
    r = theta_ranges(ranges)
    rho = r.a_over_omega[_gait_key(check_gait(gait))]
    bounds = (rho, r.omega, r.gains, r.gains, r.gains, r.gains, r.dx)
    return np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])


def as_theta(theta, gait: str | None = None, ranges: str = DEFAULT_THETA_RANGES) -> np.ndarray:
    """theta' as an array in :data:`THETA_NAMES` order, from an array or a {name: value} mapping; range-checked."""
    if isinstance(theta, Mapping):
        unknown = sorted(set(theta) - set(THETA_NAMES))
        missing = [name for name in THETA_NAMES if name not in theta]
        if unknown or missing:
            raise ValueError(f"theta: unknown {unknown}, missing {missing}; expected {list(THETA_NAMES)}")
        values = [theta[name] for name in THETA_NAMES]
    else:
        values = theta
    try:
        array = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"theta must be {len(THETA_NAMES)} numbers, got {theta!r}") from None
    if array.shape != (len(THETA_NAMES),) or not np.all(np.isfinite(array)):
        raise ValueError(f"theta must be {len(THETA_NAMES)} finite numbers ({', '.join(THETA_NAMES)}), got {theta!r}")
    low, high = theta_bounds(gait, ranges)
    tol = 1e-9 * (1 + np.abs(high))
    bad = [f"{n}={v:g} not in [{lo:g}, {hi:g}]" for n, v, lo, hi, t in zip(THETA_NAMES, array, low, high, tol)
           if not lo - t <= v <= hi + t]
    if bad:
        raise ValueError(f"theta out of range for gait {gait or 'none'} ({ranges} ranges): {'; '.join(bad)}")
    return np.clip(array, low, high)


def theta_dict(theta) -> dict[str, float]:
    return {name: float(v) for name, v in zip(THETA_NAMES, np.asarray(theta, float))}


def mid_theta(gait: str | None, ranges: str = DEFAULT_THETA_RANGES) -> np.ndarray:
    """theta' in the middle of its range: the default where none is given."""
    low, high = theta_bounds(gait, ranges)
    return (low + high) / 2


def random_theta(gait: str | None, rng: np.random.Generator, ranges: str = DEFAULT_THETA_RANGES) -> np.ndarray:
    """theta' drawn uniformly in its range (the paper's random initialisation)."""
    low, high = theta_bounds(gait, ranges)
    return rng.uniform(low, high)


def gait_shape(gait: str | None, theta, ranges: str = DEFAULT_THETA_RANGES) -> GaitShape:
    """The gait cycle's shape: A = clip(A_over_omega * omega / 500, A_min, A_max), omega, dx (paper section III-B; the original code)."""
    rho, omega, *_, dx = np.asarray(theta, float)
    a_min, a_max = theta_ranges(ranges).amplitude[_gait_key(gait)]
    amplitude = float(np.clip(rho * omega / ORIGINAL_TICKS_PER_SECOND, a_min, a_max))
    return GaitShape(amplitude=amplitude, omega=float(omega), dx=float(dx))


@dataclass(frozen=True)
class BaseControllerConfig:
    """How pi_theta' is built around the bipedal stance; theta' itself is set separately."""

    k: float = DEFAULT_PARAMS.stance.k  # CoM fraction along the torso of the stance (standing equation, eq. 1)
    knee: float = DEFAULT_PARAMS.stance.biped_knee  # rad, hind knee of the stance
    front_abad: float = DEFAULT_PARAMS.stance.biped_front_leg[0]  # rad, front abduction the arms rest at
    front_hip: float = DEFAULT_PARAMS.stance.biped_front_leg[1]  # rad, front hip the arms rest at (hanging along the torso)
    front_reference: str = "accumulated"  # "accumulated": leaky bounded offset from the rest; "measured": the original
    front_leak: float = 0.95  # per policy step, the offset's decay toward the rest (1: the original's plain sum)
    front_offset_limit: float = 1.0  # rad, bound of the accumulated front offset
    abduction_mirrored: bool = True  # FR gets +u_abd, FL -u_abd (False: both +u_abd)
    gait_frame_pitch: float | None = None  # rad; None: the stance pitch (gait frame level with the floor)
    omega_min: float = 0.5  # rad/s, gait frequencies below are raised to it (a cycle must end)
    target_range: tuple[tuple[float, float], ...] = DEFAULT_TARGET_RANGE  # per joint, JOINT_NAMES order

    def __post_init__(self):
        if self.front_reference not in ("accumulated", "measured"):
            raise ValueError(f"front_reference must be 'accumulated' or 'measured', got {self.front_reference!r}")
        if not 0.0 <= self.front_leak <= 1.0:
            raise ValueError(f"front_leak must be in [0, 1], got {self.front_leak}")
        if not self.front_offset_limit > 0:
            raise ValueError(f"front_offset_limit must be positive, got {self.front_offset_limit}")
        ranges = np.asarray(self.target_range, float)
        if ranges.shape != (len(JOINT_NAMES), 2) or np.any(ranges[:, 0] >= ranges[:, 1]):
            raise ValueError(f"target_range must be {len(JOINT_NAMES)} (low, high) pairs with low < high")

    def check_within(self, params: RobotParams) -> None:
        hard = params.joint_ranges
        ranges = np.asarray(self.target_range, float)
        if np.any(ranges[:, 0] < hard[:, 0]) or np.any(ranges[:, 1] > hard[:, 1]):
            raise ValueError("target_range must lie inside the joints' hard limits")


class BaseController:
    """pi_theta': per-tick joint targets (12, JOINT_NAMES order) for one policy step at a time.

    Args:
        gait: one of :data:`GAITS`, or None / "none" for PD balance only (hind legs hold the stance).
        theta: theta' in :data:`THETA_NAMES` order or as a {name: value} mapping; None: the middle
            of every range.
        config: stance and front-leg options.
        params: the robot (stance geometry, hard limits).
        dt: physics tick, s.
        ranges: the name of the ranges theta' lives in (:data:`THETA_RANGES`; the paper's by default).

    Use: :meth:`reset` with ``pitch_ref`` when the robot stands, then :meth:`step` once per policy
    step with the state read at its start; command the returned rows one per tick.
    """

    def __init__(self, gait: str | None = None, theta=None, config: BaseControllerConfig = BaseControllerConfig(),
                 params: RobotParams = DEFAULT_PARAMS, dt: float = 0.002, ranges: str = DEFAULT_THETA_RANGES):
        config.check_within(params)
        theta_ranges(ranges)
        self.ranges = ranges
        self.gait = check_gait(gait)
        self.config = config
        self.params = params
        self.dt = dt
        self.geometry = GaitGeometry.bipedal(config.k, config.knee, config.gait_frame_pitch, params)
        self._low = np.asarray(config.target_range, float)[:, 0]
        self._high = np.asarray(config.target_range, float)[:, 1]
        self._front_rest = np.array([config.front_abad, config.front_abad, config.front_hip, config.front_hip])
        self._abd_sign = (1.0, -1.0 if config.abduction_mirrored else 1.0)  # FR, FL: mirrored by default
        self._gait = GaitGenerator(self.gait, self.geometry, dt, config.omega_min) if self.gait else None
        self._theta = as_theta(mid_theta(self.gait, ranges) if theta is None else theta, self.gait, ranges)
        self._hind_low, self._hind_high = self._low[HIND_INDEX], self._high[HIND_INDEX]
        self._hind_stance = np.array([self.geometry.hip, self.geometry.knee, self.geometry.hip, self.geometry.knee])
        # the targets' constant part (hind abductions hold 0, the gait overwrites the hind
        # hips and knees), and whether it alone already reaches a range
        self._row = np.zeros(len(JOINT_NAMES))
        self._row[HIND_INDEX] = self._hind_stance
        constant = np.setdiff1d(np.arange(len(JOINT_NAMES)), np.concatenate([FRONT_INDEX, FRONT_KNEE_INDEX]))
        self._constant_hit = bool((self._row[constant] <= self._low[constant]).any()
                                  or (self._row[constant] >= self._high[constant]).any())
        np.minimum(np.maximum(self._row, self._low, out=self._row), self._high, out=self._row)
        # the front legs' per-step arithmetic runs on Python floats (same IEEE results as NumPy's
        # element-wise ops on four numbers, a tenth of the cost): rest, bounds, mirrored signs
        self._front_rest_f = self._front_rest.tolist()
        self._front_low_f, self._front_high_f = self._low[FRONT_INDEX].tolist(), self._high[FRONT_INDEX].tolist()
        self._knee_low_f, self._knee_high_f = self._low[FRONT_KNEE_INDEX].tolist(), self._high[FRONT_KNEE_INDEX].tolist()
        self._gains = tuple(float(v) for v in self._theta[2:6])  # Kpp, Kdp, Kpy, Kdy
        self.pitch_ref = 0.0
        self._front_offset = [0.0] * 4
        self.limit_hit = False

    # --- parameters ------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        return self._theta.copy()

    @property
    def shape(self) -> GaitShape | None:
        """The gait shape of the running cycle (None without a gait)."""
        return self._gait.shape if self._gait else None

    @property
    def gait_generator(self) -> GaitGenerator | None:
        return self._gait

    def set_theta(self, theta) -> None:
        """New theta': the PD gains act at once; A, omega and dx at the next gait-cycle boundary."""
        self._theta = as_theta(theta, self.gait, self.ranges)
        self._gains = tuple(float(v) for v in self._theta[2:6])
        if self._gait and self._gait.shape is not None:
            self._gait.set_shape(gait_shape(self.gait, self._theta, self.ranges))

    def stance_targets(self) -> np.ndarray:
        """The 12 joint targets of the bipedal stance this controller balances around."""
        q = np.zeros(len(JOINT_NAMES))
        q[FRONT_INDEX] = self._front_rest
        q[FRONT_KNEE_INDEX] = front_knee_from_hip(self._front_rest[2:])
        q[HIND_INDEX] = self._hind_stance
        return q

    # --- running ---------------------------------------------------------------------
    def reset(self, pitch_ref: float) -> None:
        """Start balancing around ``pitch_ref`` (pitch when the stand-up ended); a fresh gait cycle."""
        self.pitch_ref = float(pitch_ref)
        self._front_offset = [0.0] * 4
        self.limit_hit = False
        if self._gait:
            self._gait.reset(gait_shape(self.gait, self._theta, self.ranges))

    def balance_increments(self, rpy, omega_world) -> np.ndarray:
        """PD balance increments (FR_abad, FL_abad, FR_hip, FL_hip), rad, for one policy step (eqs. 4-5)."""
        return np.array(self._balance_increments(rpy, omega_world))

    def _balance_increments(self, rpy, omega_world) -> list[float]:
        # as Python floats once: indexing a NumPy array element by element costs more
        rpy, omega_world = np.asarray(rpy, float).tolist(), np.asarray(omega_world, float).tolist()
        _, pitch_rate, yaw_rate = rpy_rates_scalar(omega_world, rpy)
        kpp, kdp, kpy, kdy = self._gains
        pitch, yaw = rpy[1], rpy[2]
        lean, lean_rate = self.pitch_ref - pitch, -pitch_rate  # e_pitch: positive leaning forward
        u_hip = -(kpp * lean + kdp * lean_rate)
        u_abd = -(kpy * yaw + kdy * yaw_rate)
        sign_r, sign_l = self._abd_sign
        return [sign_r * u_abd, sign_l * u_abd, u_hip, u_hip]

    def step(self, state, n_ticks: int, front_residual=None, hind_offset=None, front_target=None) -> np.ndarray:
        """Joint targets (n_ticks, 12) for the next policy step; sets :attr:`limit_hit`.

        Args:
            state: a :class:`~arrl.sim.simulator.RobotState` read at the step's start.
            n_ticks: physics ticks in the step.
            front_residual: (4,) rad added to the front increments (FR_abad, FL_abad, FR_hip, FL_hip).
            hind_offset: (4,) rad added to the hind targets (RR_hip, RL_hip, RR_knee, RL_knee).
            front_target: (4,) rad added to this step's front targets only (the additive residual):
                unlike ``front_residual`` it does not enter the front reference the next step builds on.
        """
        increment = self._balance_increments(state.rpy, state.omega_world)
        if front_residual is not None:
            increment = [u + r for u, r in zip(increment, np.asarray(front_residual, float).tolist())]
        if self.config.front_reference == "measured":
            reference = [q + u for q, u in zip(state.q[FRONT_INDEX].tolist(), increment)]
        else:
            limit, leak = self.config.front_offset_limit, self.config.front_leak
            reference = [rest + _clip(leak * offset + u, -limit, limit)
                         for rest, offset, u in zip(self._front_rest_f, self._front_offset, increment)]
        extras = _NO_FRONT_TARGET if front_target is None else [float(t) for t in front_target]
        # front joint by joint, in one pass: this step's target (the reference plus the additive
        # residual) and what the next step builds on (the reference without this step's residual),
        # both bounded to the target range; the hips' unbounded targets lead the knees
        front, offset, hips, hit = [], [], [], self._constant_hit
        for rest, ref, extra, lo, hi in zip(self._front_rest_f, reference, extras, self._front_low_f, self._front_high_f):
            target = ref if extra is None else ref + extra
            hit = hit or target <= lo or target >= hi
            front.append(_clip(target, lo, hi))
            offset.append(_clip(ref, lo, hi) - rest)
            hips.append(target)
        self._front_offset = offset
        # front knees follow the front hips (the original's piecewise-linear law)
        knees = []
        for hip, lo, hi in zip(hips[2:], self._knee_low_f, self._knee_high_f):
            knee = _KNEE_SLOPE_UPPER * hip if hip > _KNEE_BREAK_HIP else _KNEE_SLOPE_LOWER * hip + _KNEE_OFFSET_LOWER
            hit = hit or knee <= lo or knee >= hi
            knees.append(_clip(knee, lo, hi))
        # front legs and hind abductions: one row for the whole step
        row = self._row
        row[FRONT_INDEX] = front
        row[FRONT_KNEE_INDEX] = knees
        # hind hips and knees: the gait, tick by tick
        hind = self._gait.targets(n_ticks) if self._gait else self._hind_stance
        if hind_offset is not None:
            hind = hind + np.asarray(hind_offset, float)[_HIND_STATE_TO_GAIT]
        # count_nonzero: a fraction of .any()'s cost on a small mask
        hind_hit = bool(np.count_nonzero(hind <= self._hind_low) or np.count_nonzero(hind >= self._hind_high))
        if hind_hit:  # the clip changes only targets at or past a bound
            hind = np.minimum(np.maximum(hind, self._hind_low), self._hind_high)
        targets = np.empty((n_ticks, len(JOINT_NAMES)))
        targets[:] = row
        _hind_joints(targets)[:] = hind.reshape(-1, 2, 2)
        self.limit_hit = hit or hind_hit
        return targets


def _clip(value: float, low: float, high: float) -> float:
    """min(max(value, low), high) on floats for low < high, without the builtins' call cost (NaN stays NaN)."""
    return low if value < low else high if value > high else value


def _hind_joints(targets: np.ndarray) -> np.ndarray:
    """The hind hips and knees of targets (n, 12) as a writable view (n, 2, 2), gait column order:
    the joints come three per leg, the hind legs last, hip and knee each leg's last two (a view
    instead of the fancy index HIND_INDEX, which copies)."""
    return targets.reshape(len(targets), len(LEG_NAMES), len(JOINT_KINDS))[:, 2:, 1:]


assert np.array_equal(_hind_joints(np.arange(len(JOINT_NAMES))[None]).ravel(), HIND_INDEX)
