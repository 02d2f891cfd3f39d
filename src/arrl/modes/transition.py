"""Quadruped <-> bipedal transitions: named, timed phases of joint targets at the physics rate.

Paper section II (Fig. 2) and the original code. Quadruped -> bipedal:

1. ``fold``: ramp to the original's folded legs, front (0, -1, 2), hind (0, -1.4, 2); hold.
2. ``kneel``: the hind legs straighten under the hips, their knees passing through a straight
   leg from the quadruped branch (knee > 0) to the bipedal one (knee < 0), while the torso tips
   nose-down onto the front legs, until the toes and sticks touch the floor.
3. ``hands_back``: the hind legs fold under the torso with toes and sticks flat, the torso pitches
   up about them, and the front feet, held on the floor by IK, come toward the hind legs in the
   torso frame, until the CoM is over the equivalent feet (the squat).
4. ``stand_up``: the hind knee ramps to -1 at 0.0005 rad per tick while k ramps to ``k_final``,
   the hip from the standing equation (eq. 1) so that the CoM stays over the equivalent foot;
   the front legs ramp to (0, -pi/2, 0.998) over 2 s, leaving the floor.
5. ``settle``: hold; pitch_ref = the measured pitch.

Bipedal -> quadruped: ``stop`` (graceful stop: ramp from the last commanded targets to the stance)
then ``crouch``, ``hands_forward``, ``unkneel`` and ``unfold``, each the time reverse of a forward
phase, ``unfold`` ending in the quadruped stance with a level torso.

What changed from the original's numbers, which were made for its model (a 0.395, b = c 0.215,
l 0.184, k_final 0.72, hip offsets in the joint zero): the fold, the ramp times, the knee and k
rates and k_start are the original's. The kneel pose (knee -0.4, pitch -0.4), the squat knee
(-2.0) and the front feet kept where the fold put them are ours, chosen from our geometry so that
the sticks land flat, the front legs reach the floor, and the CoM sits over our equivalent foot
(l 0.172) when the stand-up starts; k_final is our centring k (0.51, the robot's ``stance.k``).

A backward stick (the knee on its positive branch, the Go1) squats with the torso near level, where
eq. 1's hip is steep in k; its stand-up moves the pitch linearly with the knee instead, eq. 1
fixing the squat's and the stance's ends. ``toe_press`` keeps the hind toes down (positive: the
Go1) or the sticks (negative: the Mini Cheetah's fast schedule) while the front feet share the load.

Why one module: the ten phases of both transitions share their poses, ramps and the standing
equation; each direction is the time reverse of the other.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from arrl.modes.keyframes import feet_distance, front_leg_on_floor, hind_hip_for_pitch
from arrl.sim.support import SupportPolygon
from arrl.model.kinematics import StandingGeometry, standing_hip, standing_pitch
from arrl.model.params import JOINT_NAMES
from arrl.model.poses import biped_hind_leg
from arrl.model.interface import LegCommand, Robot
from arrl.model.builder import ModelOptions
from arrl.sim.render import FrameClock
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance
from arrl.robots import DEFAULT_PARAMS, definition_of

N_JOINTS = len(JOINT_NAMES)
Leg = tuple[float, float, float]  # (abad, hip, knee), rad


def _columns(*names: str) -> list[int]:
    return [JOINT_NAMES.index(name) for name in names]


FRONT_LEGS = (_columns("FR_abad", "FR_hip", "FR_knee"), _columns("FL_abad", "FL_hip", "FL_knee"))
FRONT_HIPS, FRONT_KNEES = _columns("FR_hip", "FL_hip"), _columns("FR_knee", "FL_knee")
HIND_HIPS, HIND_KNEES = _columns("RR_hip", "RL_hip"), _columns("RR_knee", "RL_knee")


@dataclass(frozen=True)
class TransitionConfig:
    """Key poses, timing and success tolerances of both transitions. Angles in rad, times in s."""

    fold_front_leg: Leg = (0.0, -1.0, 2.0)  # front legs folded (original)
    fold_hind_leg: Leg = (0.0, -1.4, 2.0)  # hind legs folded, sticks clear of the floor (original)
    fold_ramp_s: float = 2.0  # original: 1000 ticks
    fold_hold_s: float = 0.2  # original: 100 ticks
    kneel_knee: float = -0.4  # hind knee past straight when the sticks land (ours)
    kneel_pitch: float = -0.4  # torso pitch then, nose-down on the front legs (ours)
    kneel_ramp_s: float = 2.0  # original: about 2 s
    kneel_hold_s: float = 0.2
    squat_knee: float = -2.0  # hind knee where the stand-up starts: CoM over the equivalent feet (ours)
    hands_back_ramp_s: float = 2.4  # original: about 2.4 s
    hands_back_hold_s: float = 0.2
    k_start: float = 0.516  # CoM fraction along the torso when the stand-up starts (original)
    k_final: float = DEFAULT_PARAMS.stance.k  # ... and when it ends: ours centres the CoM (the original's 0.72 does not)
    k_rate: float = 0.0003  # k change per tick during the stand-up (original)
    knee_rate: float = 0.0005  # rad per tick, hind knee during the stand-up (original)
    stand_knee: float = DEFAULT_PARAMS.stance.biped_knee  # hind knee of the bipedal stance
    arm_leg: Leg = DEFAULT_PARAMS.stance.biped_front_leg  # front legs in the bipedal stance (original)
    arm_ramp_s: float = 2.0  # front legs from the floor to arm_leg (original)
    hand_lift: float = 0.04  # m, before the arm ramp the front feet rise this far straight up (ours)
    hand_lift_s: float = 0.4  # ... in this long, the hind legs holding the squat (ours)
    toe_press: float = 0.0  # rad, while the front feet are down the hind shanks aim this much short of the
    # equivalent foot's lean, toward the toe, so a joint's sag or offset lifts no toe; negative: past
    # it, toward the stick, so an encoder offset leaves no stick a hair above the floor (0: the original's)
    settle_s: float = 0.5  # hold after the stand-up, then pitch_ref is read (original: 250 ticks)
    # s of the walking controller's graceful stop (gait, residual, then PD balance fade; paper
    # section III-E) before the way down; the paper's 2 s
    walk_stop_s: float = 2.0
    stop_s: float = 1.0  # graceful stop: last targets to the bipedal stance
    quad_leg: Leg = DEFAULT_PARAMS.stance.quadruped_leg  # every leg at the end of bipedal -> quadruped
    unfold_settle_s: float = 0.5  # hold in the quadruped stance at the end
    pitch_tolerance: float = 0.15  # success: |pitch - stance pitch| on two legs
    level_tolerance: float = 0.1  # success: |roll|, |pitch| on four legs
    kp: float | None = None  # N m/rad, joint PD throughout; None: the simulator's position-mode default
    kd: float | None = None  # N m s/rad, likewise
    sample_ticks: int = 25  # CoM margin and falls are checked every this many ticks (50 ms: quasi-static)
    frame_period: float = 1.0 / 30.0  # s between on_frame calls (video)
    stop_on_failure: bool = True  # skip the remaining phases once one misses its exit condition
    # s a phase may hold its last targets past their end until its exit condition holds (0: it must
    # hold at their end): a foot that lands a little late does not fail the phase
    exit_wait_s: float = 0.0
    # sticks on the floor that hands_back's exit asks for beside the CoM over the hind support: 2
    # (ours, with the paper's schedule), or 1, where a robot's asymmetry leaves one stick a hair
    # above the floor until the stand-up loads the hind legs
    squat_sticks: int = 2
    # the way down's stop ends on both toes or both sticks with the front feet up and the pitch in
    # tolerance: a robot stopped from walking while leaning forward rests on its sticks, one
    # leaning back on its toes, and the crouch that follows brings both down (False: on toes and
    # sticks, as after the stand-up; the paper's)
    stop_on_toes_or_sticks: bool = False

    def __post_init__(self):
        times = ("fold_ramp_s", "kneel_ramp_s", "hands_back_ramp_s", "arm_ramp_s", "stop_s", "walk_stop_s")
        for name in times:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("fold_hold_s", "kneel_hold_s", "hands_back_hold_s", "settle_s", "unfold_settle_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.hand_lift_s > 0 or self.hand_lift < 0:
            raise ValueError("need hand_lift_s > 0 and hand_lift >= 0")
        if not 0 <= self.exit_wait_s <= 2.0:
            raise ValueError(f"exit_wait_s must be in [0, 2] s, got {self.exit_wait_s}")
        if not -0.2 < self.toe_press < 0.2:
            raise ValueError(f"toe_press must be in (-0.2, 0.2) rad, got {self.toe_press}")
        for name in ("k_rate", "knee_rate", "pitch_tolerance", "level_tolerance", "frame_period"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if (self.kp is not None and self.kp <= 0) or (self.kd is not None and self.kd < 0):
            raise ValueError("kp must be positive and kd non-negative")
        if self.squat_sticks not in (1, 2):
            raise ValueError(f"squat_sticks must be 1 or 2, got {self.squat_sticks}")
        if self.sample_ticks < 1:
            raise ValueError(f"sample_ticks must be >= 1, got {self.sample_ticks}")
        if self.stand_knee < 0:  # a forward stick: the knee changes branch on the way
            if not self.squat_knee < self.stand_knee < 0 < self.fold_hind_leg[2]:
                raise ValueError("expected squat_knee < stand_knee < 0 < fold hind knee (the knee changes branch)")
        elif not 0 < self.squat_knee < self.stand_knee:  # a backward stick: the knee stays positive
            raise ValueError("expected 0 < squat_knee < stand_knee (a backward stick, the knee on its positive branch)")
        if not min(self.squat_knee, self.fold_hind_leg[2]) < self.kneel_knee < max(self.squat_knee, self.fold_hind_leg[2]):
            raise ValueError("kneel_knee must lie between squat_knee and the fold's hind knee")


@dataclass
class PhaseReport:
    """One phase as it ran: times are simulator times, s."""

    name: str
    start: float
    end: float
    condition: str  # the exit condition, in words
    met: bool  # whether the state at the phase's end met it
    min_com_margin: float  # m, over the phase (support polygon of all feet and sticks in contact)
    static: bool  # quasi-static phase: its margin counts in TransitionResult.min_com_margin


@dataclass
class TransitionResult:
    """What a transition did and how it ended."""

    target: str  # "biped" or "quad"
    success: bool  # every phase met its exit condition
    duration: float  # s of simulated time
    phases: list[PhaseReport]
    final_pitch: float  # rad, nose-up positive, as the nose's elevation (heading-invariant, :func:`nose_up`)
    final_roll: float  # rad, left side up, as the body y axis' elevation (:func:`side_up`)
    target_pitch: float  # the bipedal stance pitch, or 0 (level) on four legs
    pitch_error: float  # final_pitch - target_pitch
    pitch_ref: float | None  # bipedal: state.pitch at the end, what the base controller balances around
    final_height: float  # m, torso centre
    min_com_margin: float  # m, the smallest CoM margin over the phases named in margin_phases
    margin_phases: tuple[str, ...]
    fell: bool
    final_targets: np.ndarray = field(repr=False)  # (12,) last joint targets commanded

    def as_dict(self) -> dict:
        out = asdict(self)
        out["final_targets"] = self.final_targets.tolist()
        return out


@dataclass
class _Phase:
    name: str
    targets: np.ndarray  # (n, 12) per-tick joint targets
    condition: str
    check: Callable[[object, SupportPolygon], bool]
    static: bool = True  # quasi-static: the CoM margin applies (not while walking comes to a stop)


# --- exit conditions ------------------------------------------------------------------
def _four_feet(state, _support) -> bool:
    return bool(state.foot_contact.all() and not state.stick_contact.any())


def _sticks_and_front_feet(state, _support) -> bool:
    return bool(state.stick_contact.all() and state.foot_contact[:2].all())


def _front_feet_down(state, support) -> bool:
    return bool(state.foot_contact.all() and support.margin() > 0.0)


def _com_over_equivalent_feet(sticks: int):
    def check(state, support) -> bool:
        return bool(state.stick_contact.sum() >= sticks and support.margin(hind_only=True) > 0.0)

    return check


def nose_up(state) -> float:
    """Torso pitch as the nose's elevation above the floor, rad: heading-invariant, unlike
    ``state.pitch`` (Y-Z-X), which reads pi for a level torso facing backward."""
    return math.asin(max(-1.0, min(1.0, state.base_rot[2, 0])))


def side_up(state) -> float:
    """Torso roll as the left side's elevation (the body y axis), rad: heading-invariant."""
    return math.asin(max(-1.0, min(1.0, state.base_rot[2, 1])))


def on_toes_and_sticks(state) -> bool:
    """Both hind toes and both sticks on the floor, the front feet off it: standing on two legs."""
    return bool(state.foot_contact[2:].all() and state.stick_contact.all() and not state.foot_contact[:2].any())


def on_toes_or_sticks(state) -> bool:
    """Both hind toes or both sticks on the floor, the front feet off it: resting on two legs."""
    return bool((state.foot_contact[2:].all() or state.stick_contact.all()) and not state.foot_contact[:2].any())


class TransitionPlan:
    """The key poses (12 joint targets each) and per-tick target paths of both transitions.

    Args:
        config: poses and timing.
        params: the robot.
        dt: physics tick, s.
    """

    def __init__(self, config: TransitionConfig, params, dt: float):
        self.config, self.params, self.dt = config, params, dt
        geometry = StandingGeometry.from_params(params)
        self.geometry = geometry
        c = config
        # the front feet stay where the fold put them, this far ahead of the hind toes
        self.feet_distance = feet_distance(c.fold_front_leg, c.fold_hind_leg, params)
        self.fold = _legs(c.fold_front_leg, c.fold_hind_leg)
        kneel_hip = float(self._hind_hip(c.kneel_knee, c.kneel_pitch))
        self.kneel = self._on_floor(c.kneel_knee, c.kneel_pitch, kneel_hip)
        squat_hip = float(standing_hip(c.squat_knee, c.k_start, geometry))
        self.squat_pitch = float(standing_pitch(squat_hip, c.squat_knee, geometry))
        self.squat = self._on_floor(c.squat_knee, self.squat_pitch, float(self._pressed(squat_hip)))
        stance_hip, stance_knee, self.stance_pitch = biped_hind_leg(c.k_final, c.stand_knee, params)
        self.stance = _legs(c.arm_leg, (0.0, stance_hip, stance_knee))
        self.quad = np.tile(np.asarray(c.quad_leg, float), 4)

    def _hind_hip(self, knee, pitch, press=1.0):
        """Hind hip that lays the equivalent foot flat at a torso pitch, pressed toward the toe."""
        return self._pressed(hind_hip_for_pitch(knee, pitch, self.params), press)

    def _pressed(self, hind_hip, press=1.0):
        """``hind_hip`` turned by ``press`` times the toe press toward the toe (the shank's lean off
        its flat value has the stick's sign; a negative press turns it toward the stick); untouched
        without a toe press."""
        if not self.config.toe_press:
            return hind_hip
        return hind_hip + self.geometry.direction * self.config.toe_press * press

    def _on_floor(self, knee, pitch, hind_hip) -> np.ndarray:
        front_hip, front_knee = front_leg_on_floor(knee, pitch, self.feet_distance, self.params)
        return _legs((0.0, float(front_hip), float(front_knee)), (0.0, hind_hip, knee))

    def ticks(self, seconds: float) -> int:
        return int(round(seconds / self.dt))

    def ramp(self, start, end, seconds: float) -> np.ndarray:
        """Linear ramp start -> end, one row per tick, ending exactly on ``end``."""
        n = max(1, self.ticks(seconds))
        s = np.arange(1, n + 1)[:, None] / n
        return np.asarray(start, float) + (np.asarray(end, float) - np.asarray(start, float)) * s

    def hold(self, q, seconds: float) -> np.ndarray:
        return np.repeat(np.asarray(q, float)[None], self.ticks(seconds), axis=0)

    def hands_back(self) -> np.ndarray:
        """Kneel -> squat: knee and pitch move together, sticks flat, front feet held on the floor."""
        c = self.config
        s = np.arange(1, max(1, self.ticks(c.hands_back_ramp_s)) + 1) / max(1, self.ticks(c.hands_back_ramp_s))
        knee = c.kneel_knee + (c.squat_knee - c.kneel_knee) * s
        pitch = c.kneel_pitch + (self.squat_pitch - c.kneel_pitch) * s
        hind_hip = self._hind_hip(knee, pitch)
        front_hip, front_knee = front_leg_on_floor(knee, pitch, self.feet_distance, self.params)
        rows = np.zeros((len(s), N_JOINTS))
        rows[:, FRONT_HIPS] = front_hip[:, None]
        rows[:, FRONT_KNEES] = front_knee[:, None]
        rows[:, HIND_HIPS] = hind_hip[:, None]
        rows[:, HIND_KNEES] = knee[:, None]
        return rows

    def lift_hands(self) -> np.ndarray:
        """In the squat, the front feet rise straight up off the floor (IK); the hind legs hold.

        Lifting straight up keeps the feet from scraping the floor as the arms swing, and in the
        time-reversed crouch lets them land softly, once the hind legs have settled.
        """
        c = self.config
        n = max(1, self.ticks(c.hand_lift_s))
        lift = c.hand_lift * _smoothstep(np.arange(1, n + 1) / n)
        hip, knee = front_leg_on_floor(c.squat_knee, self.squat_pitch, self.feet_distance, self.params, lift)
        rows = np.tile(self.squat, (n, 1))
        rows[:, FRONT_HIPS] = hip[:, None]
        rows[:, FRONT_KNEES] = knee[:, None]
        return rows

    def stand_up(self, hands_lifted: np.ndarray) -> np.ndarray:
        """Squat -> bipedal stance: knee and k at their per-tick rates, hip by eq. 1 (the CoM stays
        over the equivalent foot); the arms ramp in joint space from ``hands_lifted`` to the arm pose."""
        c = self.config
        n_knee = math.ceil(round(abs(c.stand_knee - c.squat_knee) / c.knee_rate, 9))
        n_k = math.ceil(round(abs(c.k_final - c.k_start) / c.k_rate, 9))
        n_arm = self.ticks(c.arm_ramp_s)
        i = np.arange(1, max(n_knee, n_k, n_arm, 1) + 1)
        knee = _at_rate(c.squat_knee, c.stand_knee, c.knee_rate, i)
        k = _at_rate(c.k_start, c.k_final, c.k_rate, i)
        arm_from, arm_to = hands_lifted[FRONT_LEGS[0]], self.stance[FRONT_LEGS[0]]
        front = arm_from + (arm_to - arm_from) * np.minimum(i / n_arm, 1.0)[:, None]
        rows = np.zeros((len(i), N_JOINTS))
        rows[:, FRONT_LEGS[0]] = rows[:, FRONT_LEGS[1]] = front
        s = (knee - c.squat_knee) / (c.stand_knee - c.squat_knee)  # the knee's progress, 0 -> 1
        if self.geometry.direction > 0:
            hip = self._pressed(standing_hip(knee, k, self.geometry), 1.0 - s)  # the press fades out
        else:
            # a backward stick squats with the torso near level, where eq. 1's hip is steep in k (a
            # jerk that tips the robot): the pitch goes linearly from squat to stance with the knee,
            # the hip keeping the feet flat; eq. 1 fixes both ends
            pitch = self.squat_pitch + (self.stance_pitch - self.squat_pitch) * s
            hip = self._hind_hip(knee, pitch, 1.0 - s)
        rows[:, HIND_HIPS] = hip[:, None]
        rows[:, HIND_KNEES] = knee[:, None]
        return rows

    def ramp_hold(self, start, end, ramp_s: float, hold_s: float) -> np.ndarray:
        return np.vstack([self.ramp(start, end, ramp_s), self.hold(end, hold_s)])

    # --- the two sequences ---------------------------------------------------------------
    def to_biped(self, start_targets: np.ndarray) -> list[_Phase]:
        c = self.config
        standing = self._standing_check()
        lift = self.lift_hands()
        return [
            _Phase("fold", self.ramp_hold(start_targets, self.fold, c.fold_ramp_s, c.fold_hold_s),
                   "four feet on the floor, sticks clear", _four_feet),
            _Phase("kneel", self.ramp_hold(self.fold, self.kneel, c.kneel_ramp_s, c.kneel_hold_s),
                   "sticks and front feet on the floor", _sticks_and_front_feet),
            _Phase("hands_back", np.vstack([self.hands_back(), self.hold(self.squat, c.hands_back_hold_s)]),
                   "CoM over the hind toes and sticks" + (", one stick down" if c.squat_sticks == 1 else ""),
                   _com_over_equivalent_feet(c.squat_sticks)),
            _Phase("stand_up", np.vstack([lift, self.stand_up(lift[-1])]), *standing),
            _Phase("settle", self.hold(self.stance, c.settle_s), *standing),
        ]

    def to_quad(self, start_targets: np.ndarray) -> list[_Phase]:
        c = self.config
        standing = self._standing_check()
        level = c.level_tolerance
        lift = self.lift_hands()
        lifted = lift[-1]

        def four_feet_level(state, support) -> bool:
            return _four_feet(state, support) and abs(side_up(state)) < level and abs(nose_up(state)) < level

        # the crouch waits with the hands just above the floor, then sets them down
        crouch = [_backwards(self.stand_up(lifted), lifted), self.hold(lifted, c.hands_back_hold_s),
                  _backwards(lift, self.squat), self.hold(self.squat, c.hands_back_hold_s)]
        return [
            _Phase("stop", self.ramp(start_targets, self.stance, c.stop_s),
                   *(self._standing_check(on_toes_or_sticks, "on both toes or both sticks, front feet up")
                     if c.stop_on_toes_or_sticks else standing), static=False),
            _Phase("crouch", np.vstack(crouch), "front feet on the floor, CoM inside the support", _front_feet_down),
            _Phase("hands_forward", np.vstack([_backwards(self.hands_back(), self.kneel),
                                               self.hold(self.kneel, c.kneel_hold_s)]),
                   "sticks and front feet on the floor", _sticks_and_front_feet),
            _Phase("unkneel", self.ramp_hold(self.kneel, self.fold, c.kneel_ramp_s, c.fold_hold_s),
                   "four feet on the floor, sticks clear", _four_feet),
            _Phase("unfold", self.ramp_hold(self.fold, self.quad, c.fold_ramp_s, c.unfold_settle_s),
                   f"four feet on the floor, |roll|, |pitch| < {level:g}", four_feet_level),
        ]

    def _standing_check(self, support=on_toes_and_sticks, where: str = "on toes and sticks"):
        """The bipedal stance's exit check: ``support`` and the pitch in tolerance."""
        tol, target = self.config.pitch_tolerance, self.stance_pitch

        def check(state, _support) -> bool:
            return support(state) and abs(nose_up(state) - target) < tol

        return f"{where}, |pitch - {target:.3f}| < {tol:g}", check


def _at_rate(start: float, end: float, rate: float, ticks: np.ndarray) -> np.ndarray:
    """start -> end by ``rate`` per tick, then held at ``end``."""
    return start + np.sign(end - start) * np.minimum(ticks * rate, abs(end - start))


def _backwards(rows: np.ndarray, start) -> np.ndarray:
    """A forward path run backwards, ending on the pose it started from."""
    return np.vstack([rows[::-1][1:], np.asarray(start, float)[None]])


def _smoothstep(s):
    """0 -> 1 with zero slope at both ends."""
    return s * s * (3.0 - 2.0 * s)


def _legs(front: Leg, hind: Leg) -> np.ndarray:
    """12 joint targets (JOINT_NAMES order) from one front and one hind leg, mirrored left-right."""
    front, hind = np.asarray(front, float), np.asarray(hind, float)
    return np.concatenate([front, front, hind, hind])


# --- running ----------------------------------------------------------------------------
def stand_up(sim: Simulator, rng: np.random.Generator | None = None, config: TransitionConfig | None = None,
             perturbation: float = 0.05, on_frame: Callable[[Simulator], None] | None = None) -> TransitionResult:
    """A bipedal episode's start the long way: settle on four legs from a perturbed start, stand up."""
    targets = settle_in_stance(sim, "quadruped", rng, perturbation)
    return quad_to_biped(sim, config, targets, on_frame)


def quad_to_biped(robot: Robot, config: TransitionConfig | None = None, start_targets=None,
                  on_frame: Callable[[Robot], None] | None = None) -> TransitionResult:
    """Stand the robot up from four legs onto its hind toes and sticks.

    Args:
        robot: a robot on four legs (its readings must carry an estimate, and it must sense its
            floor contacts: ``robot.support``); its gains are set to ``config.kp``, ``kd``.
        config: poses, timing and tolerances; None: the robot's (``arrl/robots/<name>/robot.py``).
        start_targets: (12,) the joint targets the robot holds now; None: its measured angles.
        on_frame: called with ``robot`` every ``config.frame_period`` of its time (video).
    """
    plan = TransitionPlan(config or robot_transition(robot.params), robot.params, robot.dt)
    start = robot.read().q if start_targets is None else np.asarray(start_targets, float)
    return _run(robot, plan, "biped", plan.to_biped(start), on_frame)


def biped_to_quad(robot: Robot, config: TransitionConfig | None = None, start_targets=None,
                  on_frame: Callable[[Robot], None] | None = None) -> TransitionResult:
    """From the bipedal stance (after walking's graceful stop) back down onto four legs, torso level.

    Args:
        robot: a robot on two legs, as bipedal walking left it (see :func:`quad_to_biped`).
        config: poses, timing and tolerances; None: the robot's.
        start_targets: (12,) the last targets the bipedal controller commanded; None: measured angles.
        on_frame: called with ``robot`` every ``config.frame_period`` of its time (video).
    """
    plan = TransitionPlan(config or robot_transition(robot.params), robot.params, robot.dt)
    start = robot.read().q if start_targets is None else np.asarray(start_targets, float)
    return _run(robot, plan, "quad", plan.to_quad(start), on_frame)


def searched_transition(base: TransitionConfig, *paths: str | Path) -> TransitionConfig:
    """``base`` with the fields a schedule search chose (``arrl transition-search --out``, its
    ``transition`` entry), where that file exists: how a robot's folder ships a searched schedule.
    Several files apply in their order, each search having started from the schedule the files
    before it made."""
    for path in map(Path, paths):
        if path.is_file():
            base = replace(base, **json.loads(path.read_text())["transition"])
    return base


def robot_transition(params) -> TransitionConfig:
    """The transitions' config of the robot whose parameter set ``params`` is."""
    return definition_of(params).transition


def _estimate(robot: Robot):
    state = robot.read().estimate
    if state is None:
        raise ValueError("the transitions need the robot's full state estimate (contacts, base pose); "
                         "this robot reports attitude and joints only")
    return state


def _run(robot: Robot, plan: TransitionPlan, target: str, phases: list[_Phase], on_frame) -> TransitionResult:
    config = plan.config
    support = getattr(robot, "support", None)
    if support is None:
        raise ValueError("the transitions' exit conditions need the robot's floor contacts (robot.support)")
    # position mode, whatever the previous controller used (the MPC commands torques); default
    # gains: the robot's position-mode ones
    options = getattr(robot, "options", None) or ModelOptions()
    default_kp, default_kd = options.gains(robot.params)
    kp = np.full(N_JOINTS, float(default_kp if config.kp is None else config.kp))
    kd = np.full(N_JOINTS, float(default_kd if config.kd is None else config.kd))
    t0 = _estimate(robot).time
    frames = FrameClock(config.frame_period / robot.dt, tolerance=1e-9)  # in ticks since t0
    tick = 0
    reports: list[PhaseReport] = []
    fell = False
    last = phases[0].targets[0]
    if on_frame is not None and frames.due(tick):
        on_frame(robot)
    for phase in phases:
        start = _estimate(robot).time
        lowest = math.inf
        i, n = 0, len(phase.targets)
        while i < n:
            # step to the next sample tick or frame time, whichever comes first
            j = min(n, i + config.sample_ticks - tick % config.sample_ticks)
            if on_frame is not None:
                j = min(j, i + max(1, math.ceil(frames.until(tick) - 1e-9)))
            robot.send(LegCommand(phase.targets[i:j], kp, kd))
            tick += j - i
            i = j
            if tick % config.sample_ticks == 0 or i == n:
                lowest = min(lowest, support.margin())
                state = _estimate(robot)
                if state.fallen or not state.finite:
                    fell = True
                    break
            if on_frame is not None and frames.due(tick):
                on_frame(robot)
        last = phase.targets[max(i, 1) - 1]
        state = _estimate(robot)
        met = (not fell) and phase.check(state, support)
        waited = 0
        while not met and not fell and waited < config.exit_wait_s / robot.dt:
            robot.send(LegCommand(np.tile(last, (config.sample_ticks, 1)), kp, kd))
            tick += config.sample_ticks
            waited += config.sample_ticks
            state = _estimate(robot)
            lowest = min(lowest, support.margin())
            fell = state.fallen or not state.finite
            met = (not fell) and phase.check(state, support)
            if on_frame is not None and frames.due(tick):
                on_frame(robot)
        reports.append(PhaseReport(phase.name, start, state.time, phase.condition, bool(met), float(lowest),
                                   phase.static))
        if fell or (not met and config.stop_on_failure):
            break
    state = _estimate(robot)
    success = len(reports) == len(phases) and all(r.met for r in reports) and not fell
    target_pitch = plan.stance_pitch if target == "biped" else 0.0
    pitch = nose_up(state)
    return TransitionResult(
        target=target,
        success=bool(success),
        duration=state.time - t0,
        phases=reports,
        final_pitch=pitch,
        final_roll=side_up(state),
        target_pitch=float(target_pitch),
        pitch_error=pitch - target_pitch,
        pitch_ref=state.pitch if target == "biped" else None,
        final_height=state.height,
        min_com_margin=min((r.min_com_margin for r in reports if r.static), default=-math.inf),
        margin_phases=tuple(r.name for r in reports if r.static),
        fell=fell,
        final_targets=np.array(last, float),
    )
