"""Paper Fig. 4: the foot paths of the four gaits in the gait frame, for a reference theta'."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arrl.controllers.base_controller import gait_shape, mid_theta, theta_dict
from arrl.controllers.gaits import GAITS, GaitGeometry, foot_path


def plot_gaits(out: str | Path, params=None, thetas: dict[str, np.ndarray] | None = None, samples: int = 400) -> dict:
    """Draw the four foot paths (swing and stance) relative to the stance foot of the robot ``params``
    (None: the default robot); returns what was drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    geometry = GaitGeometry.bipedal() if params is None else GaitGeometry.bipedal(params=params)
    figure, axes = plt.subplots(2, 2, figsize=(9, 6.5), constrained_layout=True)
    drawn = {}
    for ax, gait in zip(axes.flat, GAITS):
        theta = (thetas or {}).get(gait, mid_theta(gait))  # the figure's reference: mid-range
        shape = gait_shape(gait, theta)
        tau = np.linspace(0.0, 2 * shape.half_period, samples, endpoint=False)
        path = (foot_path(gait, tau, shape, geometry) - geometry.origin) * 100  # cm from the stance foot
        swing = tau < shape.half_period
        ax.plot(path[swing, 0], path[swing, 1], color="tab:red", lw=2, label="swing")
        ax.plot(path[~swing, 0], path[~swing, 1], color="tab:blue", lw=2, ls="--", label="stance")
        mid = np.flatnonzero(swing)[len(np.flatnonzero(swing)) // 2]
        ax.annotate("", xy=path[mid + 1], xytext=path[mid - 1],
                    arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5})
        ax.plot(0, 0, "ko", ms=4)
        unit = "rad" if gait in ("line", "triangle") else "m"
        ax.set_title(f"{gait.capitalize()}: A = {shape.amplitude:.3g} {unit}, dx = {shape.dx * 100:.3g} cm, "
                     f"omega = {shape.omega:.3g} rad/s", fontsize=9)
        ax.set_xlabel("x forward (cm)")
        ax.set_ylabel("y up (cm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        drawn[gait] = {"theta": theta_dict(theta), "amplitude": shape.amplitude, "dx": shape.dx,
                       "max_lift_cm": float(path[:, 1].max()), "max_forward_cm": float(path[:, 0].max())}
    figure.suptitle("Hind-foot paths of the four gaits, gait frame (origin: stance foot)")
    figure.savefig(out, dpi=120)
    plt.close(figure)
    return drawn
