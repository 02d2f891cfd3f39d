"""The transitions between quadruped and bipedal mode (paper section II) and the static balance they keep."""

from arrl.modes.support import SupportPolygon, polygon_margin
from arrl.modes.transition import (
    PhaseReport,
    TransitionConfig,
    TransitionPlan,
    TransitionResult,
    biped_to_quad,
    quad_to_biped,
    settle_in_stance,
    stand_up,
)

__all__ = [
    "PhaseReport", "SupportPolygon", "TransitionConfig", "TransitionPlan", "TransitionResult",
    "biped_to_quad", "polygon_margin", "quad_to_biped", "settle_in_stance", "stand_up",
]
