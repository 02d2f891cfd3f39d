"""Train an SB3 agent on arrl/BipedalWalk-v0 directly, without the project's trainer.

The env is the paper's bipedal task (section III): the base controller pi_theta' walks the gait
given by ``gait`` and ``theta`` (here the shipped Sine theta'), and the agent's action is the
residual added to it (section III-C). Every ``BipedalWalkConfig`` field is a keyword of
``gym.make``; ``info`` carries every reward term of eq. 3.

    python examples/train_sb3.py --steps 100000 --out runs/sb3-ppo     # a real run
    python examples/train_sb3.py --steps 128 --episode-steps 50        # a smoke run (seconds)
"""

import argparse
import json
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import arrl  # noqa: F401  registers arrl/BipedalWalk-v0
from arrl.experiments.demo import DEFAULT_THETA_FILE  # the shipped Sine theta' (robots/mini_cheetah/theta/sine.json)
from arrl.experiments.rollout import read_params_file


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100_000, help="env steps of training")
    p.add_argument("--episode-steps", type=int, default=1000, help="policy steps per episode (1000: 20 s at 50 Hz)")
    p.add_argument("--profile", default="randomised:0.1", help="the robot trained on (a reality-gap profile)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="folder for model.zip and result.json")
    args = p.parse_args(argv)

    gait, theta = read_params_file(DEFAULT_THETA_FILE)
    env = gym.make("arrl/BipedalWalk-v0", gait=gait, theta=tuple(theta), profile=args.profile,
                   max_steps=args.episode_steps)
    n_steps = min(1024, max(64, args.steps // 2))  # one rollout is at least two updates' worth of a smoke run
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=min(64, n_steps), seed=args.seed, device="cpu",
                verbose=0)
    model.learn(args.steps)

    # one episode of the policy's mean action on a fresh robot of the same profile
    obs, _ = env.reset(seed=args.seed + 10_000)
    total, terms, done = 0.0, {}, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        total += float(reward)
        for name, value in info["reward_terms"].items():
            terms[name] = terms.get(name, 0.0) + float(value)
        done = terminated or truncated
    result = {"steps": args.steps, "return": total, "fell": bool(terminated), "reward_terms": terms,
              "distance": float(info["distance"])}
    env.close()
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        model.save(out / "model.zip")
        (out / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
