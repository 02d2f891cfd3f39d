"""The Mini Cheetah's controllers on the Mini Cheetah with PTFE stick tips.

All but the transitions from motion: the Mini Cheetah's fast schedule was searched on sticks that
grip, and with the quick preset's policy (runs of `arrl train --robot mini_cheetah_ptfe`) the walk
after its fast stand-up falls within 2 s (`arrl demo --transition fast`, seed 0), where after the
paper's stand-up it walks its 20 s. `arrl transition-search --robot mini_cheetah_ptfe --start
motion` would find this robot's own."""

import dataclasses

from arrl.robots.mini_cheetah.robot import ROBOT as MINI_CHEETAH
from arrl.robots.mini_cheetah_ptfe.params import PARAMS

ROBOT = dataclasses.replace(MINI_CHEETAH, params=PARAMS, fast_transition=None)
