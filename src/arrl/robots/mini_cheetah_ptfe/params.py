"""The Mini Cheetah whose supporting sticks end in low-friction (PTFE) tips: the Mini Cheetah's
parameter set with the sticks' sliding friction on the floor set to 0.2.

The paper does not give its 3D-printed sticks' friction; the original code's PyBullet model gives
the shank (stick) 0.351 against the toe's 0.512. On the Mini Cheetah's model a stick slides with
the floor's friction (1), and one that drags while its leg swings holds the bipedal walk to a
third of the stride its gait commands (docs/results/paper-budget.md). A PTFE cap slides at 0.16
(dynamic) to 0.18 (static) on steel, 0.04-0.1 on smoother floors: 0.2 is the upper end, the cap
worn or the floor rougher. Everything else is the Mini Cheetah's (``arrl.robots.mini_cheetah``).
"""

from __future__ import annotations

import dataclasses

from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH
from arrl.robots.mini_cheetah.params import SOURCES as MINI_CHEETAH_SOURCES

STICK_FRICTION = 0.2  # PTFE on steel: 0.16 dynamic, 0.18 static

PARAMS = dataclasses.replace(MINI_CHEETAH, name="mini_cheetah_ptfe",
                             stick=dataclasses.replace(MINI_CHEETAH.stick, friction=STICK_FRICTION))

SOURCES = {**MINI_CHEETAH_SOURCES,
           "stick": MINI_CHEETAH_SOURCES["stick"] + "; friction 0.2: a PTFE tip (0.16-0.18 on steel)"}
