"""Tiny training runs the tests share (plain helpers, no tests here): a budget small enough for CI,
the tiny PPO run whose export most deployment tests read, a tiny ARS run, and the shipped Rose theta'."""

import functools
import json
from pathlib import Path

from arrl.learning.config import TrainConfig, applicable, default_config

ROSE = json.loads((Path(__file__).parents[1] / "robots" / "mini_cheetah" / "theta" / "rose.json").read_text())["theta"]

EPISODE = 60  # steps per tiny episode (20 s in the real setting)
TINY = {
    "steps": 360,
    "eval_every": 180,
    "checkpoint_every": 180,
    "eval_episodes": 1,
    "episodes_per_update": 2,
    "optimiser_warmup_episodes": 0,
    "optimiser_budget": 30,
    "video_seconds": 0,
    "rl": {"learning_starts": 60, "batch_size": 16, "net_arch": (8, 8), "buffer_size": 2000},
    "env_kwargs": {"max_steps": EPISODE},
}


def tiny(**changes) -> TrainConfig:
    family = changes.get("agent", TrainConfig.agent), changes.get("optimiser", TrainConfig.optimiser)
    merged = {**applicable(TINY, *family), **changes}  # TINY's ARRL-only values left out, as a preset's
    merged["rl"] = {**TINY["rl"], **changes.get("rl", {})}
    return default_config(**merged)


@functools.lru_cache(maxsize=None)
def tiny_run(root: str, zero_init: bool = True) -> Path:
    """A PPO + CMA run (Rose, additive; the quick preset before ARS) at a tiny budget, whose best theta' is
    the shipped Rose theta' (it walks 20 s), exported once per session into root/export."""
    from arrl.learning.config import TrainConfig
    from arrl.learning.trainer import Trainer

    run = Path(root) / "run"
    rl = {"net_arch": (16, 16), "n_steps": 64, "batch_size": 32, "n_epochs": 2, "zero_init_residual": zero_init}
    config = TrainConfig(agent="ppo", optimiser="cmaes", gait="rose", steps=128, eval_every=128, checkpoint_every=128,
                         eval_episodes=1, episodes_per_update=2, optimiser_warmup_episodes=0, optimiser_budget=4,
                         video_seconds=0, rl=rl, env_kwargs={"max_steps": 60})
    Trainer(config, run, show_progress=False).run()
    best = json.loads((run / "best" / "theta.json").read_text())
    best["theta"] = ROSE
    (run / "best" / "theta.json").write_text(json.dumps(best))
    from arrl.experiments.export import export_run

    export_run(run, Path(root) / "export", command="pytest")
    return run


def tiny_ars_run(run: Path, **env_kwargs) -> Path:
    """An ARS + CMA run (Rose, additive) at a tiny budget, wide enough a search to move the residual off zero."""
    from arrl.learning.config import TrainConfig
    from arrl.learning.trainer import Trainer

    config = TrainConfig(agent="ars", optimiser="cmaes", gait="rose", steps=240, eval_every=240, checkpoint_every=240,
                         eval_episodes=1, episodes_per_update=2, optimiser_warmup_episodes=0, optimiser_budget=4,
                         video_seconds=0, rl={"n_delta": 2, "delta_std": 0.5}, env_kwargs={"max_steps": 60, **env_kwargs})
    Trainer(config, run, show_progress=False).run()
    return run


def rehash(folder: Path) -> None:
    """Re-hash an export's manifest after its files were edited (a malformed export that passes the hash check)."""
    from arrl.deploy.bundle import sha256_file

    manifest = json.loads((folder / "manifest.json").read_text())
    for name in manifest["files"]:
        manifest["files"][name] = {"sha256": sha256_file(folder / name), "bytes": (folder / name).stat().st_size}
    (folder / "manifest.json").write_text(json.dumps(manifest))
