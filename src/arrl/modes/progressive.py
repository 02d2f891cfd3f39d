"""Progressive deployment (paper section III-E, eqs. 8-9) and the graceful stop.

A :class:`DeploymentSchedule` gives, once per control step, three weights in [0, 1]:

- ``amplitude``: the gait amplitude A as a fraction of its set value A_set (eq. 8);
- ``residual``: the weight of the RL residual in a' (eq. 9);
- ``pd``: the weight of the front legs' PD balance gains (Kpp, Kdp, Kpy, Kdy).

Direct deployment keeps all three at 1. Progressive deployment starts with A = 0 and no residual,
the PD balancing; after ``start_delay_s`` (2 s; the original robot's 0.4 s) it ramps A at the
robot's per-tick rates, and once A passes ``residual_after`` of A_set it ramps the residual weight
to 1. Both ramps advance only while the gate holds: the running means over ``gate_window_s`` of
|e_pitch| and |d e_pitch / dt| below their thresholds (0.15 rad and 0.35 rad/s, paper section
IV-D); while it fails, eqs. 8-9 hold both (k_2 t', the last value). By default (``back_off_rate``
0.002; ours, not the paper's; 0 gives the hold) a failing gate lowers A instead, at any time after
the start delay, full weight included, and A ramps back up once the gate holds again: the paper
asks that the errors "should always be below a threshold", and a gate that closes at full weight
foretells most falls (docs/deployment.md has the figures). The ramp rates are the original
robot's, per 2 ms tick: +0.001, above 20 % of A_set +0.004, above 40 % +0.008; the residual +0.01.
We read them as fractions of the target (A in the gait's own units differs by gait: metres, radians).

A graceful stop (:meth:`DeploymentSchedule.stop`) takes all three weights linearly from where they
are to zero over ``stop_seconds``, the gait's swing and the residual over its first half, the PD
terms over its second (the robot balances while its legs come to rest), the
hind-leg paths blend into the stance with the amplitude weight (their step length too, so the feet
come to rest), and the robot ends on the stance targets.

:class:`RampedGait` is the gait generator that draws the hind-leg path with amplitude
``fraction * A`` on the unchanged gait clock, and in a graceful stop blends the whole path
(step length included) toward the stance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arrl import limits
from arrl.controllers.gaits import GaitGenerator, leg_joint_targets


ORIGINAL_START_DELAY_S = 0.4  # s, the original robot's 200 ticks of PD balance before A ramps


@dataclass(frozen=True)
class ProgressiveConfig:
    """Ramps and gate of progressive deployment (paper eqs. 8-9; the original robot's rates)."""

    # s on the PD balance alone before A ramps: the gate's 2 s window full before the gate first opens
    # (the original's 200 ticks, ORIGINAL_START_DELAY_S, fell more often on held-out episodes: docs/deployment.md)
    start_delay_s: float = 2.0
    gate_window_s: float = 2.0  # s, length of the running means of the gate
    pitch_error_threshold: float = 0.15  # rad, running mean of |e_pitch| must stay below (paper section IV-D)
    pitch_rate_threshold: float = 0.35  # rad/s, running mean of |d e_pitch / dt| must stay below
    # (A / A_set from which the rate applies, increment of A / A_set per 2 ms tick)
    amplitude_rates: tuple[tuple[float, float], ...] = ((0.0, 0.001), (0.2, 0.004), (0.4, 0.008))
    residual_after: float = 0.8  # A / A_set past which the residual ramps
    residual_rate: float = 0.01  # residual weight per 2 ms tick
    # A / A_set lowered per 2 ms tick while the gate fails (0: eqs. 8-9's hold; the residual's weight holds either way);
    # 0.002 fell less often than the hold on two sets of 50 held-out episodes per row (docs/deployment.md)
    back_off_rate: float = 0.002
    tick_s: float = 0.002  # s, the tick the rates are given per
    # True: the step length dx ramps with A (the path blends out of the stance: at A = 0 the feet
    # would drag dx along the floor); False: A alone, as eq. 8 writes it
    ramp_step_length: bool = False

    def __post_init__(self):
        for name in ("gate_window_s", "pitch_error_threshold", "pitch_rate_threshold", "residual_rate", "tick_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        limits.START_DELAY.check("start_delay_s", self.start_delay_s)  # the CLI's bounds, one table
        limits.BACK_OFF.check("back_off_rate", self.back_off_rate)
        if not 0 <= self.residual_after <= 1:
            raise ValueError(f"residual_after must be in [0, 1], got {self.residual_after}")
        starts = [s for s, _ in self.amplitude_rates]
        if not self.amplitude_rates or starts[0] != 0 or starts != sorted(starts) or any(r <= 0 for _, r in self.amplitude_rates):
            raise ValueError("amplitude_rates must start at 0, rise, and have positive rates")


@dataclass
class Weights:
    """What the schedule lets through this step, each in [0, 1]."""

    amplitude: float = 1.0
    residual: float = 1.0
    pd: float = 1.0

    def as_tuple(self) -> tuple[float, float, float]:
        return self.amplitude, self.residual, self.pd


class _Window:
    """The last ``size`` values, oldest first, in one array: a running mean over a ring without
    building an array from a deque every step (the same values in the same order: the same mean)."""

    def __init__(self, size: int):
        self._values = np.zeros(size)
        self._n = 0

    def clear(self) -> None:
        self._n = 0

    def append(self, value: float) -> None:
        values = self._values
        if self._n < len(values):
            values[self._n] = value
            self._n += 1
        else:
            values[:-1] = values[1:]
            values[-1] = value

    def mean(self) -> float:
        return float(self._values[: self._n].mean()) if self._n else float("nan")


class DeploymentSchedule:
    """Weights of one deployment, one :meth:`update` per control step.

    Args:
        progressive: None for direct deployment (all weights 1 until a stop), else its ramps.
        step_s: s per control step.
        stop_seconds: s of a graceful stop.
    """

    def __init__(self, progressive: ProgressiveConfig | None, step_s: float, stop_seconds: float = 1.0):
        if not step_s > 0 or not stop_seconds > 0:
            raise ValueError("step_s and stop_seconds must be positive")
        self.config = progressive
        self.step_s = step_s
        self._default_stop_steps = max(1, int(round(stop_seconds / step_s)))
        window = 1 if progressive is None else max(1, int(round(progressive.gate_window_s / step_s)))
        self._errors = _Window(window)
        self._rates = _Window(window)
        self.reset()

    def reset(self) -> None:
        self.steps = 0
        self._errors.clear()
        self._rates.clear()
        self.weights = Weights() if self.config is None else Weights(0.0, 0.0, 1.0)
        self.gate_open = True
        self.stopping_since: int | None = None
        self.stop_steps = self._default_stop_steps  # steps of this episode's stop (stop(seconds) may set it)
        self._stop_from = (1.0, 1.0, 1.0)
        self.gate_closed_steps = 0
        # first step whose weights were all 1 (direct deployment: 0; None: the ramps never ended)
        self.full_weight_step: int | None = 0 if self.config is None else None

    @property
    def stopping(self) -> bool:
        return self.stopping_since is not None

    @property
    def stopped(self) -> bool:
        """The graceful stop has run its course: every weight is zero."""
        return self.stopping and self.steps - self.stopping_since >= self.stop_steps

    def stop(self, seconds: float | None = None) -> None:
        """Start the graceful stop, over ``seconds`` (None: ``stop_seconds``); a second call changes nothing."""
        if seconds is not None and not seconds > 0:
            raise ValueError(f"a graceful stop takes a positive time, got {seconds}")
        if not self.stopping:
            self.stopping_since = self.steps
            if seconds is not None:
                self.stop_steps = max(1, int(round(seconds / self.step_s)))
            self._stop_from = self.weights.as_tuple()

    def update(self, pitch_error: float, pitch_error_rate: float) -> Weights:
        """This step's weights from the measured e_pitch (rad) and d e_pitch / dt (rad/s)."""
        if self.config is not None:  # the gate's running means (direct deployment has no gate)
            self._errors.append(abs(pitch_error))
            self._rates.append(abs(pitch_error_rate))
        if self.stopping:
            # the gait and the residual fade over the first half, then the PD balance over the second:
            # the robot keeps balancing while its legs come to rest
            k, half = self.steps - self.stopping_since + 1, self.stop_steps / 2
            walking = max(0.0, 1.0 - k / half)
            balance = min(1.0, max(0.0, 2.0 - k / half))
            a, r, p = self._stop_from
            self.weights = Weights(a * walking, r * walking, p * balance)
        elif self.config is not None:
            self._ramp(self.config)
            if self.full_weight_step is None and self.weights.amplitude >= 1.0 and self.weights.residual >= 1.0:
                self.full_weight_step = self.steps
        self.steps += 1
        return self.weights

    def _ramp(self, c: ProgressiveConfig) -> None:
        ticks = self.step_s / c.tick_s
        self.gate_open = self._errors.mean() < c.pitch_error_threshold and self._rates.mean() < c.pitch_rate_threshold
        if self.steps * self.step_s < c.start_delay_s - 1e-9:
            return
        w = self.weights
        if not self.gate_open:  # eqs. 8-9: A and the residual's weight hold; a back-off lowers A
            self.gate_closed_steps += 1
            w.amplitude = max(0.0, w.amplitude - c.back_off_rate * ticks)
            return
        if w.amplitude < 1.0:
            rate = [r for start, r in c.amplitude_rates if w.amplitude >= start - 1e-12][-1]
            w.amplitude = min(1.0, w.amplitude + rate * ticks)
        if w.amplitude >= c.residual_after and w.residual < 1.0:
            w.residual = min(1.0, w.residual + c.residual_rate * ticks)


class RampedGait(GaitGenerator):
    """A :class:`~arrl.controllers.gaits.GaitGenerator` whose foot paths are drawn with amplitude
    ``fraction * A``; the clock, omega and dx are the gait's own. ``fraction`` 1 gives the gait's
    table rows themselves (direct deployment is bit-identical to training)."""

    def __init__(self, gait: str, geometry, dt: float, omega_min: float = 0.5, stance=None):
        super().__init__(gait, geometry, dt, omega_min)
        self.fraction = 1.0
        self.stance_blend = 1.0  # < 1 in a graceful stop: rows = stance + blend (rows - stance), dx dies away too
        self.stance = None if stance is None else np.asarray(stance, float)  # (4,) hind stance, gait columns

    def targets(self, n: int) -> np.ndarray:
        if self.fraction >= 1.0 and self.stance_blend >= 1.0:  # full weight: the gait's own rows
            return super().targets(n)
        rows = self._amplitude_rows(n)
        if self.stance_blend >= 1.0 or self.stance is None:
            return rows
        return self.stance + self.stance_blend * (rows - self.stance)

    def _amplitude_rows(self, n: int) -> np.ndarray:
        start, length, shape, cycles = self._cursor, len(self._table), self.shape, self.cycles_started
        rows = super().targets(n)
        if self.fraction >= 1.0:
            return rows
        if self.cycles_started == cycles:
            segments = [(shape, np.arange(start, start + n))]
        else:  # the step crossed one cycle boundary (a cycle is far longer than a step)
            segments = [(shape, np.arange(start, length)), (self.shape, np.arange(0, self._cursor))]
        parts = []
        for cycle_shape, ticks in segments:
            if not len(ticks):
                continue
            scaled = replace(cycle_shape, amplitude=self.fraction * cycle_shape.amplitude)
            tau, half = ticks * self.dt, cycle_shape.half_period
            right = leg_joint_targets(self.gait, tau, scaled, self.geometry)
            left = leg_joint_targets(self.gait, np.mod(tau + half, 2 * half), scaled, self.geometry)
            parts.append(np.column_stack([right[0], right[1], left[0], left[1]]))
        scaled_rows = np.concatenate(parts)
        if scaled_rows.shape != rows.shape:
            raise RuntimeError(f"ramped gait rows {scaled_rows.shape} do not match the gait's {rows.shape}")
        return scaled_rows
