"""Headless rendering of a simulator: stills and MP4 videos.

``import arrl`` picks EGL when no GL backend is chosen (works on these machines); OSMesa is the
fallback (``MUJOCO_GL=osmesa``, Debian ``libosmesa6``).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import mujoco
import numpy as np

import arrl
from arrl import GL_BACKENDS
from arrl.limits import IMAGE_SIZE

DEFAULT_SIZE = (640, 480)


class RenderError(RuntimeError):
    """No image can be made here as asked (GL backend unknown or unavailable, size too large)."""


def working_backends() -> list[str]:
    """The GL backends that render on this machine, each tried in a fresh process (mujoco binds one per process)."""
    import subprocess
    import sys

    probe = ("import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8); "
             "r.render(); r.close()")
    working = []
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}  # mujoco sets it for its backend
    for backend in GL_BACKENDS:
        try:
            done = subprocess.run([sys.executable, "-c", probe], env={**env, "MUJOCO_GL": backend},
                                  capture_output=True, timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if done.returncode == 0:
            working.append(backend)
    return working


def _unavailable(error: Exception) -> RenderError:
    backend = os.environ.get("MUJOCO_GL", "")
    others = [b for b in working_backends() if b != backend]
    advice = (f"MUJOCO_GL={others[0]} works here" if others else
              "no GL backend works here: install EGL (libegl1) or OSMesa (libosmesa6)")
    return RenderError(f"cannot render with MUJOCO_GL={backend} ({type(error).__name__}: {error}); {advice}")


class Renderer:
    """Renders the model of a :class:`~arrl.sim.simulator.Simulator` from a tracking camera.

    The offscreen framebuffer is grown to the image size; sizes are bounded by
    :data:`arrl.limits.IMAGE_SIZE`.
    """

    def __init__(self, model: mujoco.MjModel, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]):
        if arrl.UNKNOWN_GL is not None:
            raise RenderError(f"MUJOCO_GL={arrl.UNKNOWN_GL!r} is not a GL backend; use one of {', '.join(GL_BACKENDS)}")
        if os.environ.get("MUJOCO_GL", "").lower() in arrl._GL_OFF:
            raise RenderError(f"rendering is off (MUJOCO_GL={os.environ['MUJOCO_GL']}); use one of {', '.join(GL_BACKENDS)}")
        try:
            IMAGE_SIZE.check("width", width)
            IMAGE_SIZE.check("height", height)
        except ValueError as error:
            raise RenderError(f"image {error}") from None
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        try:
            with warnings.catch_warnings():  # GLFW warns on stderr before it fails: the error says it all
                warnings.simplefilter("ignore")
                self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as error:  # the backend's library is missing, or its framebuffer is too small
            raise _unavailable(error) from None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.trackbodyid = model.body("trunk").id
        self._camera.distance = 1.25
        self._camera.azimuth = 120.0
        self._camera.elevation = -15.0
        self._camera.lookat[:] = (0.0, 0.0, 0.3)

    def frame(self, data: mujoco.MjData) -> np.ndarray:
        """An RGB image (height, width, 3) of the current state."""
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def save_png(image: np.ndarray, path: str | Path) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    iio.imwrite(path, image)
    return path


class FrameClock:
    """Says when a video frame is due: at ``start``, then every ``period`` after it, in whatever unit
    the caller counts (simulated seconds, physics ticks, env steps)."""

    def __init__(self, period: float, start: float = 0.0, tolerance: float = 0.0):
        self.period = period
        self.next = start  # when the next frame is due
        self.tolerance = tolerance  # a frame this close before its time counts as due (float ticks)

    def due(self, now: float) -> bool:
        """Whether a frame is due at ``now``; saying so moves the clock on by one period."""
        if now < self.next - self.tolerance:
            return False
        self.next += self.period
        return True

    def until(self, now: float) -> float:
        """How long from ``now`` until the next frame is due."""
        return self.next - now


class VideoWriter:
    """MP4 writer (imageio-ffmpeg) that takes frames at a fixed rate; a no-op without a path."""

    def __init__(self, path: str | Path | None, fps: int = 30):
        self.path = Path(path) if path else None
        self.fps = fps
        self._writer = None
        if self.path is not None:
            import imageio.v2 as iio

            self._writer = iio.get_writer(self.path, fps=fps, codec="libx264", quality=7, macro_block_size=8)

    def append(self, image: np.ndarray) -> None:
        if self._writer is not None:
            self._writer.append_data(image)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
