import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from arrl.sim.simulator import Simulator  # noqa: E402


@pytest.fixture
def sim() -> Simulator:
    return Simulator()
