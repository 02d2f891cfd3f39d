"""``arrl train`` end to end: train, then the learning-curve figure and a video of the best policy."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import numpy as np

from arrl.learning.config import TrainConfig
from arrl.envs.episodes import run_episodes
from arrl.learning.trainer import Trainer
from arrl.experiments.policy import load_best
from arrl.sim.render import FrameClock, Renderer, VideoWriter


def _read(path: Path) -> list[dict]:
    if not path.exists():
        return []
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{path} is not a readable CSV ({error})") from None


def plot_learning_curve(run: str | Path, out: str | Path | None = None) -> Path:
    """Training return per episode; evaluation return of the policy and of its theta' alone (zero
    residual, same episodes); best-so-far; the optimiser's fitness, against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    out = Path(out) if out else run / "learning_curve.png"
    episodes, evals, told = _read(run / "episodes.csv"), _read(run / "evals.csv"), _read(run / "optimiser.csv")
    fig, (ax, ax_fit) = plt.subplots(2, 1, figsize=(8, 7), sharex=True, height_ratios=[3, 1.3])
    if episodes:
        steps = np.array([float(r["step"]) for r in episodes])
        returns = np.array([float(r["return"]) for r in episodes])
        warm = np.array([r["phase"] == "warmstart" for r in episodes])
        ax.scatter(steps[~warm], returns[~warm], s=6, alpha=0.35, label="training episode")
        if warm.any():
            ax.scatter(steps[warm], returns[warm], s=6, alpha=0.35, color="0.5", label="black-box warm start")
    if evals:
        steps = [float(r["step"]) for r in evals]
        config = json.loads((run / "config.json").read_text()) if (run / "config.json").exists() else {}
        where = f"{config.get('eval_episodes', '?')} episodes, {config.get('eval_profile', 'nominal')}"
        ax.plot(steps, [float(r["mean_return"]) for r in evals], "o-", label=f"evaluation: policy ({where})")
        if "theta_alone_return" in evals[0]:
            ax.plot(steps, [float(r["theta_alone_return"]) for r in evals], "s:", ms=4, color="tab:green",
                    label="evaluation: its theta' alone (zero residual)")
        ax.plot(steps, [float(r["best_return"]) for r in evals], "k--", label="best so far")
    ax.set_ylabel("return")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=7, frameon=False)  # above the data
    ax.grid(alpha=0.3)
    fig.suptitle(run.name)
    if told:
        ax_fit.plot([float(r["step"]) for r in told], [-float(r["fitness"]) for r in told], ".-", ms=3)
    ax_fit.set_ylabel("optimiser:\n-fitness")
    ax_fit.set_xlabel("env steps")
    ax_fit.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def record_video(env, policy, path: str | Path, seconds: float, seed: int = 0, fps: int = 30) -> dict:
    """One episode of ``policy`` (None: base controller alone), its first ``seconds`` rendered to MP4."""
    sim = env.unwrapped.sim
    control_dt = env.unwrapped.ticks_per_step * sim.dt
    every = max(int(round(1.0 / (fps * control_dt))), 1)  # a frame every N env steps, from the first one
    frames = FrameClock(every)
    step = itertools.count()
    # played back at the rate the frames were taken (25 fps when 30 asks for every 2nd 50 Hz step): real time
    with Renderer(sim.model) as renderer, VideoWriter(path, fps=1.0 / (every * control_dt)) as video:
        def on_step(_env, _info):
            if frames.due(next(step)):
                video.append(renderer.frame(sim.data))

        result = run_episodes(env, policy, 1, seed=seed, on_step=on_step,
                              max_steps=max(int(round(seconds / control_dt)), 1))
    return result


def train_and_report(config: TrainConfig, out: str | Path, resume: bool = False, show_progress: bool = True) -> dict:
    summary = Trainer(config, out, resume=resume, show_progress=show_progress).run()
    summary["learning_curve"] = str(plot_learning_curve(out))
    if config.video_seconds > 0:
        _, env, policy = load_best(out, profile="nominal")
        video = Path(out) / "best.mp4"
        try:
            record_video(env, policy, video, config.video_seconds, seed=config.seed)
            summary["video"] = str(video)
        except RuntimeError as error:  # no GL here: the trained run is complete without its video
            summary["video_error"] = str(error)
    return summary
