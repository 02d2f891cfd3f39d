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

from arrl.sim.profiles.axes import (ABSOLUTE, ANGLE, BODIES, COMMANDS, GAINS, MAGNITUDE, MODEL, N_JOINTS, NOISE_STD,
                                    NOMINAL, OFFSET, PUSH, PUSH_SECONDS, RELATIVE, SENSORS, STEPS, Applies, Axis, Kind,
                                    Range, axis)
from arrl.sim.profiles.catalogue import DEFAULT_FILE, evaluation_profiles, get_profile, profile_names
from arrl.sim.profiles.perturber import ModelPerturber
from arrl.sim.profiles.profile import AXES, DRAW_FIELDS, Profile, ProfileDraw

__all__ = ["ABSOLUTE", "ANGLE", "AXES", "Applies", "Axis", "BODIES", "COMMANDS", "DEFAULT_FILE", "DRAW_FIELDS", "GAINS",
           "Kind", "MAGNITUDE", "MODEL", "ModelPerturber", "NOISE_STD", "NOMINAL", "N_JOINTS", "OFFSET", "PUSH",
           "PUSH_SECONDS", "Profile", "ProfileDraw", "RELATIVE", "Range", "SENSORS", "STEPS", "axis",
           "evaluation_profiles", "get_profile", "profile_names"]
