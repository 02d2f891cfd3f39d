"""Gaits as offset/duration schedules (MIT Cheetah-Software's ``OffsetDurationGait``).

A gait is a period, one phase offset per leg and a duty factor: leg i is in stance while
``(phase - offset_i) mod 1 < duty``. Trot moves the diagonal pairs (FR, RL) and (FL, RR) half a
period apart; stand keeps all four feet down.

:data:`GAITS` is Cheetah-Software's set (``ConvexMPCLocomotion``'s constructor, user/MIT_Controller/
Controllers/convexMPC/ConvexMPCLocomotion.cpp: offsets and durations in tenths of the cycle, legs
FR, FL, HR, HL as ours), the cycle being the controller's ``gait_period_steps`` MPC periods.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Gait:
    """A periodic contact schedule; phases in [0, 1), legs in LEG_NAMES order."""

    name: str
    offsets: tuple[float, float, float, float]  # stance start of each leg, fraction of the period
    duty: float  # stance fraction of the period; 1 = never lifts a foot
    period_steps: int | None = None  # cycle in MPC periods; None: the controller's gait_period_steps
    stop_via: str | None = None  # the gait a stop passes through, where this one never stands still itself

    def __post_init__(self):
        if not 0 < self.duty <= 1:
            raise ValueError(f"duty must be in (0, 1], got {self.duty}")
        if self.period_steps is not None and self.period_steps < 2:
            raise ValueError(f"period_steps must be >= 2, got {self.period_steps}")

    def _local(self, phase) -> np.ndarray:
        """Each leg's own phase since its stance began, (..., 4)."""
        return (np.asarray(phase, float)[..., None] - np.asarray(self.offsets)) % 1.0

    def contact(self, phase) -> np.ndarray:
        """Stance flags (..., 4) at gait phase(s)."""
        return self._local(phase) < self.duty

    def swing_progress(self, phase) -> np.ndarray:
        """How far each leg is through its swing, in [0, 1) (0 for stance legs), (..., 4)."""
        if self.duty >= 1:
            return np.zeros(np.shape(phase) + (4,))
        local = self._local(phase)
        return np.where(local < self.duty, 0.0, (local - self.duty) / (1.0 - self.duty))

    def boundaries(self) -> np.ndarray:
        """Phases where some foot lifts or lands: where the gait may be left without a foot in the air."""
        events = np.concatenate([np.asarray(self.offsets), (np.asarray(self.offsets) + self.duty)]) % 1.0
        return np.unique(np.round(events, 12))


TROT = Gait("trot", offsets=(0.0, 0.5, 0.5, 0.0), duty=0.5)
STAND = Gait("stand", offsets=(0.0, 0.0, 0.0, 0.0), duty=1.0)

GAITS: dict[str, Gait] = {g.name: g for g in (
    TROT,
    Gait("flying_trot", offsets=(0.0, 0.5, 0.5, 0.0), duty=0.4),  # "Trot Running": a flight phase between pairs
    # front pair, then hind pair; at the 10-period cycle (0.26 s) this model falls within 0.5 s at
    # every speed, at 6 (0.16 s) it tracks 0.25-2 m/s (docs/results/gaits.md)
    # stopping, it bounds on in place (never still); through the gallop it stands in about 1.3 s
    Gait("bound", offsets=(0.5, 0.5, 0.0, 0.0), duty=0.4, period_steps=6, stop_via="gallop"),
    Gait("pronk", offsets=(0.0, 0.0, 0.0, 0.0), duty=0.4),  # all four together
    # the right pair, then the left; in place it sways sideways at up to 0.7 m/s: stops through the trot
    Gait("pace", offsets=(0.5, 0.0, 0.5, 0.0), duty=0.5, stop_via="trot"),
    Gait("gallop", offsets=(0.0, 0.2, 0.7, 0.9), duty=0.4),  # rotary: FR, FL, then HR, HL
    Gait("walk", offsets=(0.0, 0.3, 0.5, 0.8), duty=0.5),  # one foot after another
    # the trot at an 8-period cycle (0.21 s at 26 ms): shorter strides at top speed; a robot tunes
    # its MPC weights and swing for it in LocomotionConfig.gait_settings (the Mini Cheetah: 3.7 m/s)
    Gait("fast_trot", offsets=(0.0, 0.5, 0.5, 0.0), duty=0.5, period_steps=8),
)}


def gait_named(gait: "Gait | str") -> Gait:
    """A gait of :data:`GAITS` by name (a :class:`Gait` passes through); ValueError naming the known ones."""
    if isinstance(gait, Gait):
        return gait
    if gait not in GAITS:
        raise ValueError(f"unknown gait {gait!r}; known: {', '.join(GAITS)}")
    return GAITS[gait]
