"""A Unitree Go1-class quadruped (12.7 kg; thigh and calf 0.213 m) with backward supporting sticks:
``params.py`` its parameter set with sources, ``robot.py`` its controllers' settings, ``README.md``
how each number was found (docs/robots.md)."""
