"""Headless rendering of a simulator: stills and MP4 videos.

``import arrl`` picks EGL when no GL backend is chosen (works on these machines); OSMesa is the
fallback (``MUJOCO_GL=osmesa``, Debian ``libosmesa6``).
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

DEFAULT_SIZE = (640, 480)


class Renderer:
    """Renders the model of a :class:`~arrl.sim.simulator.Simulator` from a tracking camera."""

    def __init__(self, model: mujoco.MjModel, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]):
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as error:  # EGL missing: try the software renderer once
            if os.environ.get("MUJOCO_GL") == "osmesa":
                raise
            raise RuntimeError(
                f"headless rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')} ({error}); "
                "retry with MUJOCO_GL=osmesa (Debian package libosmesa6)"
            ) from error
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
