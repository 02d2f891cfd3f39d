"""ARRL: multi-modal legged locomotion with Automated Residual RL (Mini Cheetah with supporting sticks)."""

import os

# Rendering is headless here: the GL backend must be chosen before mujoco first loads.
os.environ.setdefault("MUJOCO_GL", "egl")
