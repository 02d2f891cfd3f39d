"""ARRL: multi-modal legged locomotion with Automated Residual RL (Mini Cheetah with supporting sticks)."""

import os

# The GL backend must be chosen before mujoco first loads: EGL (headless) where there is no
# display, mujoco's own default (GLFW, window-capable) on a desktop.
GL_BACKENDS = ("egl", "osmesa", "glfw", "glx")
_GL_OFF = ("disable", "disabled", "off", "false", "0")
UNKNOWN_GL: str | None = None  # a MUJOCO_GL value mujoco would refuse; rendering reports it on one line
if "MUJOCO_GL" not in os.environ:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ["MUJOCO_GL"] = "egl"
elif os.environ["MUJOCO_GL"].lower().strip() not in GL_BACKENDS + _GL_OFF:
    UNKNOWN_GL = os.environ["MUJOCO_GL"]
    os.environ["MUJOCO_GL"] = "disable"  # mujoco would not even import; everything but rendering works

from arrl import envs as _envs  # noqa: E402  registers arrl/BipedalWalk-v0 with gymnasium
