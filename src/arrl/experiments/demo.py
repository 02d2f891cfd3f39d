"""The full multi-modal run (``arrl demo``): four legs, two legs, and back, on one simulator.

Phases: trot ~1 m under convex MPC, stop, quadruped -> bipedal transition, bipedal walking
with a trained ARRL policy (or a tuned theta' alone) for up to 20 s, graceful stop and
bipedal -> quadruped transition, trot on. Each phase reports whether it met its goal; the
run writes a video and a timeline figure (mode, torso height, pitch, x).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from arrl.controllers.mpc.gait import gait_named
from arrl.modes.machine import Kneel, ModeMachine, StandUp, StopTrot, Trot, Walk
from arrl.robots import DEFAULT_ROBOT, TRANSITIONS, check_robot, get_robot
from arrl.sim.stance import settle_in_stance
from arrl.envs.bipedal import BipedalWalkConfig, reward_terms, walk_controller
from arrl.experiments.policy import load_best
from arrl.experiments.rollout import params_robot, read_params
from arrl.sim.render import FrameClock, Renderer, VideoWriter
from arrl.sim.simulator import Simulator

# the shipped default: a theta' found by `arrl gait-search` (command and figures in robots/mini_cheetah/theta/README.md)
DEFAULT_THETA_FILE = get_robot(DEFAULT_ROBOT).theta_dir / "sine.json"  # package data
MODES = ("trot", "stop", "to_biped", "walk", "to_quad", "trot_on")


@dataclass(frozen=True)
class DemoConfig:
    """Options of ``arrl demo``."""

    seed: int = 0  # initial joint perturbation and the walking episode's settle
    robot: str | None = None  # a name of arrl/robots/ or a robot folder's path; None: the walker's (default robot)
    trot_distance: float = 1.0  # m of trotting before the stop
    trot_speed: float = 0.4  # m/s
    trot_timeout: float = 8.0  # s; the trot phase fails if the distance is not reached by then
    stop_timeout: float = 4.0  # s to settle after the stop command
    walk_seconds: float = 20.0  # s of bipedal walking at most (the episode length)
    trot_on_seconds: float = 3.0  # s of trotting after standing back on four legs
    gait: str = "trot"  # the first trot's gait (arrl.controllers.mpc.gait.GAITS)
    # (s after the first trot starts, gait): its changes of gait in motion, each at its first safe phase
    gait_changes: tuple[tuple[float, str], ...] = ()
    trot_on_gait: str = "trot"  # the gait it moves off in on four legs again
    perturbation: float = 0.03  # rad, initial joint perturbation
    sample_seconds: float = 0.02  # timeline resolution
    # the transitions' schedule (arrl.robots.TRANSITIONS): "paper", the paper's hand-crafted one,
    # from a robot standing still (the trot stops first); "fast", the robot's searched one, from
    # motion (up straight from the trot, down straight from walking)
    transition: str = "paper"

    def __post_init__(self):
        for name in ("trot_distance", "trot_speed", "trot_timeout", "stop_timeout", "walk_seconds",
                     "trot_on_seconds", "sample_seconds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        object.__setattr__(self, "gait_changes", tuple((float(t), str(g)) for t, g in self.gait_changes))
        for gait in (self.gait, self.trot_on_gait, *(g for _, g in self.gait_changes)):
            gait_named(gait)
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {', '.join(TRANSITIONS)}, got {self.transition!r}")
        for t, _ in self.gait_changes:
            if not 0 <= t < self.trot_timeout:
                raise ValueError(f"a gait change at {t} s lies outside the first trot's [0, {self.trot_timeout}) s")


def load_walker(policy_run: str | Path | None = None, params_file: str | Path | None = None, robot: str | None = None):
    """(env config, theta', policy or None, description) from a run folder or a theta' JSON file
    (neither: the robot's shipped Sine theta'). ``robot``, if given, must be theirs (ValueError)."""
    if policy_run is not None:
        config, env, policy = load_best(policy_run, profile="nominal")  # the demo's robot is the nominal one
        check_robot(robot, config.robot, f"run {str(policy_run)!r}")
        return env.config, env.theta, policy, {"source": str(policy_run), "family": config.family, "gait": config.gait}

    path = Path(params_file) if params_file is not None else get_robot(robot or DEFAULT_ROBOT).theta_dir / "sine.json"
    gait, theta, ranges = read_params(path)
    found_on = params_robot(path)
    check_robot(robot, found_on, f"params file {str(path)!r}")
    return (BipedalWalkConfig(robot=robot or found_on, gait=gait, gait_ranges=ranges), theta, None,
            {"source": str(path), "family": "base controller", "gait": gait})


class _Recorder:
    """Timeline samples and (optionally) video frames of the one simulator."""

    def __init__(self, sim, video: str | Path | None, fps: int = 30):
        self.sim = sim
        self.rows: list[tuple] = []
        self.video = VideoWriter(video, fps=fps)
        self._renderer = None
        if video:
            self._renderer = Renderer(sim.model)
        self._frames = FrameClock(1.0 / fps)
        self.mode = MODES[0]

    def switch(self, mode: str) -> None:
        self.mode = mode

    def sample(self) -> None:
        self.sim.check_stable()
        state = self.sim.state()
        nose = state.base_rot[:, 0]
        tilt = float(np.arctan2(nose[2], np.hypot(nose[0], nose[1])))  # nose-up pitch, any heading
        self.rows.append((state.time, MODES.index(self.mode), state.height, tilt, float(state.base_pos[0])))
        if self._renderer is not None and self._frames.due(state.time):
            self.video.append(self._renderer.frame(self.sim.data))

    def close(self) -> None:
        self.video.close()
        if self._renderer is not None:
            self._renderer.close()


def demo_modes(config: DemoConfig, walker, policy=None, env_config=None) -> list:
    """The demo's mode sequence (see :mod:`arrl.modes.machine`); ``env_config`` gives the walk its
    fall criterion and its reward (paper eq. 3), as in training, and its robot the transitions'
    schedule (``config.transition``)."""
    walk = {}
    if env_config is not None:
        def reward(state, x_start, action, limit_hit):
            return sum(reward_terms(env_config, state, x_start, action, limit_hit).values())

        walk = {"pitch_limit": env_config.pitch_limit, "min_height": env_config.min_height, "reward": reward}
    robot = config.robot or (env_config.robot if env_config is not None else DEFAULT_ROBOT)
    schedule = get_robot(robot).transition_named(config.transition)
    from_motion = config.transition == "fast"
    return [
        Trot("trot", config.trot_speed, config.trot_distance, config.trot_timeout, config.sample_seconds,
             gait=config.gait, gait_changes=config.gait_changes),
        *([] if from_motion else [StopTrot("stop", config.stop_timeout, config.sample_seconds)]),
        StandUp("to_biped", schedule),
        Walk(walker, policy, "walk", config.walk_seconds, **walk),
        Kneel("to_quad", policy, schedule),
        Trot("trot_on", config.trot_speed, None, config.trot_on_seconds, config.sample_seconds, after="to_quad",
             gait=config.trot_on_gait),
    ]


def run_demo(config: DemoConfig = DemoConfig(), policy_run=None, params_file=None, video=None,
             figure=None, log=None) -> dict:
    """Run every mode on one simulator; ``log(line)`` hears each mode as it ends."""

    env_config, theta, policy, source = load_walker(policy_run, params_file, config.robot)
    sim = Simulator(env_config.robot_params, env_config.model_options)
    walker = walk_controller(env_config, theta)
    rec = _Recorder(sim, video)
    modes = demo_modes(config, walker, policy, env_config)
    machine = ModeMachine(sim, modes, on_mode=rec.switch,
                          sample=rec.sample, log=log)
    try:
        settle_in_stance(sim, "quadruped", np.random.default_rng(config.seed), config.perturbation)
        phases = machine.run()
    finally:
        rec.close()
    timeline = np.array(rec.rows)
    result = {
        "config": asdict(config),
        "walker": source,
        "phases": phases,
        "success": all(p["success"] for p in phases.values()) and len(phases) == len(modes),
        "sim_seconds": float(sim.time),
    }
    if figure:
        result["figure"] = str(plot_timeline(timeline, phases, figure))
    if video:
        result["video"] = str(video)
    return result


def plot_timeline(timeline: np.ndarray, phases: dict, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, mode, height, pitch, x = timeline.T
    fig, axes = plt.subplots(4, 1, figsize=(9, 7), sharex=True, height_ratios=[0.6, 1, 1, 1])
    colors = plt.cm.tab10(np.arange(len(MODES)))
    for i, name in enumerate(MODES):
        mask = mode == i
        if mask.any():
            ok = phases.get(name, {}).get("success")
            gaits = phases.get(name, {}).get("gaits")  # a mode on four legs: the gaits it moved in
            moved_in = f" ({' > '.join(gaits)})" if gaits else ""
            axes[0].fill_between(t, 0, 1, where=mask, color=colors[i], step="mid",
                                 label=f"{name}{moved_in} {'ok' if ok else 'FAILED'}")
    axes[0].set_yticks([])
    axes[0].legend(ncol=3, fontsize=7, loc="upper left", bbox_to_anchor=(0, 1.9))
    for ax, series, label in zip(axes[1:], (height, pitch, x), ("torso height (m)", "pitch, nose-up (rad)", "x (m)")):
        ax.plot(t, series, lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
