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

from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion
from arrl.envs.episodes import run_episode
from arrl.modes.transition import biped_to_quad, quad_to_biped, settle_in_stance

# the shipped default: a theta' found by `arrl gait-search` (command and figures in assets/theta/README.md)
DEFAULT_PARAMS = Path(__file__).resolve().parents[1] / "assets" / "theta" / "sine.json"  # package data
MODES = ("trot", "stop", "to_biped", "walk", "to_quad", "trot_on")


@dataclass(frozen=True)
class DemoConfig:
    """Options of ``arrl demo``."""

    seed: int = 0  # initial joint perturbation and the walking episode's settle
    trot_distance: float = 1.0  # m of trotting before the stop
    trot_speed: float = 0.4  # m/s
    trot_timeout: float = 8.0  # s; the trot phase fails if the distance is not reached by then
    stop_timeout: float = 4.0  # s to settle after the stop command
    walk_seconds: float = 20.0  # s of bipedal walking at most (the episode length)
    stop_seconds: float = 2.0  # s of graceful stop: gait, residual and PD terms fade out (paper section III-E)
    trot_on_seconds: float = 3.0  # s of trotting after standing back on four legs
    perturbation: float = 0.03  # rad, initial joint perturbation
    sample_seconds: float = 0.02  # timeline resolution

    def __post_init__(self):
        for name in ("trot_distance", "trot_speed", "trot_timeout", "stop_timeout", "walk_seconds",
                     "stop_seconds", "trot_on_seconds", "sample_seconds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


def load_walker(policy_run: str | Path | None = None, params_file: str | Path | None = None):
    """(bipedal env, policy or None, description) from a run folder or a theta' JSON file."""
    if policy_run is not None:
        from arrl.experiments.policy import load_best

        config, env, policy = load_best(policy_run, profile="nominal")  # the demo's robot is the nominal one
        return env, policy, {"source": str(policy_run), "family": config.family, "gait": config.gait}
    path = Path(params_file) if params_file is not None else DEFAULT_PARAMS
    from arrl.envs.bipedal import BipedalWalkEnv
    from arrl.experiments.rollout import read_params_file

    gait, theta = read_params_file(path)
    env = BipedalWalkEnv(gait=gait)
    env.set_theta(theta)
    return env, None, {"source": str(path), "family": "base controller", "gait": gait}


class _Recorder:
    """Timeline samples and (optionally) video frames of the one simulator."""

    def __init__(self, sim, video: str | Path | None, fps: int = 30):
        from arrl.sim.render import FrameClock, VideoWriter

        self.sim = sim
        self.rows: list[tuple] = []
        self.video = VideoWriter(video, fps=fps)
        self._renderer = None
        if video:
            from arrl.sim.render import Renderer

            self._renderer = Renderer(sim.model)
        self._frames = FrameClock(1.0 / fps)
        self.mode = MODES[0]

    def sample(self, _sim=None) -> None:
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


def run_demo(config: DemoConfig = DemoConfig(), policy_run=None, params_file=None, video=None,
             figure=None, log=None) -> dict:
    """Run every phase on one simulator; ``log(line)`` hears each phase as it ends."""
    env, policy, source = load_walker(policy_run, params_file)
    sim = env.sim
    rng = np.random.default_rng(config.seed)
    rec = _Recorder(sim, video)
    phases = _PhaseLog(log)
    chunk = sim.ticks(config.sample_seconds)
    try:
        # 1. trot ~1 m, 2. stop
        settle_in_stance(sim, "quadruped", rng, config.perturbation)
        x0 = float(sim.state().base_pos[0])
        mpc = ConvexMPCLocomotion(sim)
        mpc.set_command(config.trot_speed)
        start = sim.time
        while sim.time - start < config.trot_timeout and sim.state().base_pos[0] - x0 < config.trot_distance:
            mpc.step(chunk)
            rec.sample()
        state = sim.state()
        phases["trot"] = {"success": bool(state.base_pos[0] - x0 >= config.trot_distance and not state.fallen),
                          "distance": float(state.base_pos[0] - x0), "seconds": sim.time - start}
        rec.mode = "stop"
        mpc.stop()
        start = sim.time
        while sim.time - start < config.stop_timeout and not mpc.settled:
            mpc.step(chunk)
            rec.sample()
        phases["stop"] = {"success": bool(mpc.settled and not sim.state().fallen), "seconds": sim.time - start}

        # 3. quadruped -> bipedal
        rec.mode = "to_biped"
        up = quad_to_biped(sim, on_frame=rec.sample)
        phases["to_biped"] = {"success": bool(up.success), **_brief(up)}

        # 4. bipedal walking, from the state the transition left
        rec.mode = "walk"
        max_steps = int(round(config.walk_seconds / (env.ticks_per_step * sim.dt)))
        walk = run_episode(env, policy, seed=config.seed, options={"from_current_state": True},
                           on_step=lambda _env, _info: rec.sample(), max_steps=max_steps)
        terminated = walk["fell"]
        phases["walk"] = {"success": not terminated, "seconds": walk["steps"] * env.ticks_per_step * sim.dt,
                          "distance": walk["distance"], "return": walk["return"]}

        # 5. graceful stop and bipedal -> quadruped
        rec.mode = "to_quad"
        targets = env.graceful_stop(config.stop_seconds, on_step=rec.sample) if not terminated else sim.held_targets()
        down = biped_to_quad(sim, start_targets=targets, on_frame=rec.sample)
        phases["to_quad"] = {"success": bool(down.success), **_brief(down)}

        # 6. trot on
        rec.mode = "trot_on"
        mpc = ConvexMPCLocomotion(sim)
        mpc.set_command(config.trot_speed)
        start, x1, fell = sim.time, float(sim.state().base_pos[0]), False
        while sim.time - start < config.trot_on_seconds:
            mpc.step(chunk)
            rec.sample()
            fell |= sim.state().fallen
        phases["trot_on"] = {"success": bool(not fell and down.success),
                             "distance": float(sim.state().base_pos[0]) - x1}
    finally:
        rec.close()
    phases = dict(phases)
    timeline = np.array(rec.rows)
    result = {
        "config": asdict(config),
        "walker": source,
        "phases": phases,
        "success": all(p["success"] for p in phases.values()) and len(phases) == len(MODES),
        "sim_seconds": float(sim.time),
    }
    if figure:
        result["figure"] = str(plot_timeline(timeline, phases, figure))
    if video:
        result["video"] = str(video)
    return result


class _PhaseLog(dict):
    """The phase results, announced as they come in (long runs show progress)."""

    def __init__(self, log):
        super().__init__()
        self._log = log

    def __setitem__(self, name, result):
        super().__setitem__(name, result)
        if self._log is not None:
            figures = ", ".join(f"{k} {v:.3g}" for k, v in result.items() if isinstance(v, float))
            self._log(f"{name}: {'ok' if result['success'] else 'FAILED'} ({figures})")


def _brief(transition) -> dict:
    d = transition.as_dict()
    return {k: d[k] for k in ("duration", "final_height", "pitch_error", "min_com_margin") if k in d}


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
            axes[0].fill_between(t, 0, 1, where=mask, color=colors[i], step="mid",
                                 label=f"{name} {'ok' if ok else 'FAILED'}")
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
