"""What an env steps with: an action of the action space's shape, every entry finite.

A misshapen action (``np.zeros(3)`` for an 8-dim space) would be broadcast or cut somewhere inside
the residual; a NaN one would reach the joint targets and come back as a NaN reward and a "fall".
Both are bugs of the caller, so both raise (ValueError, naming what came) rather than being
counted: a learning run must stop at the first, not log garbage. Values outside [-1, 1] are the
action box's business (the residual clips them, as SB3's agents expect).
"""

from __future__ import annotations

import math

import numpy as np


def checked_action(action, space) -> np.ndarray:
    """``action`` as a float array of ``space.shape``; ValueError if misshapen or not finite."""
    try:
        array = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"action must be {space.shape[0]} numbers, got {action!r}") from None
    if array.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {array.shape}")
    # a finite sum means every entry is finite (one pass on the hot path, on Python floats: a NumPy
    # reduction costs more than the whole sum of eight numbers); only a non-finite one is looked into
    if not math.isfinite(sum(array.ravel().tolist())) and not np.all(np.isfinite(array)):
        bad = np.flatnonzero(~np.isfinite(array)).tolist()
        raise ValueError(f"action must be finite, got non-finite entries at {bad}: {array.tolist()}")
    return array
