"""The robot's locomotion modes on the one :class:`~arrl.model.interface.Robot` interface.

- :mod:`arrl.modes.transition`: quadruped <-> bipedal transitions (paper section II);
- :mod:`arrl.modes.walk`: bipedal walking, pi_theta' plus the residual (sections III-B, III-C);
- :mod:`arrl.modes.progressive`: progressive deployment and the graceful stop (section III-E);
- :mod:`arrl.modes.machine`: the mode machine that switches between them and convex-MPC trotting.
"""

import importlib

# names -> their module, imported on first use: the deployment runtime imports the walking mode
# without the transitions (and their scipy)
_EXPORTS = {
    **dict.fromkeys(("PhaseReport", "TransitionConfig", "TransitionPlan", "TransitionResult", "biped_to_quad",
                     "quad_to_biped", "settle_in_stance", "stand_up"), "arrl.modes.transition"),
    **dict.fromkeys(("SupportPolygon", "polygon_margin"), "arrl.sim.support"),
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
