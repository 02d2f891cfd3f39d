"""The training envs' layouts: grouped workers (many envs on few processes) step, reset, seed and
route every VecEnv call exactly as one subprocess per env, and a run's figures do not depend on them."""

import csv

import numpy as np
import pytest

from arrl.envs.bipedal import BipedalWalkEnv
from arrl.learning.config import TrainConfig
from arrl.learning.trainer import Trainer
from arrl.learning.vec_env import GroupedVecEnv, make_vec_env

from runs import tiny


def _env():
    return BipedalWalkEnv(gait="rose", profile="randomised:0.1", max_steps=30)


def _play(vec, steps=70):
    vec.seed(11)
    obs = [vec.reset()]
    rng = np.random.default_rng(0)
    out = []
    for _ in range(steps):
        o, r, d, infos = vec.step(rng.uniform(-1, 1, (vec.num_envs, 8)).astype(np.float32))
        ends = [i.get("episode_end", {}).get("return") for i in infos]
        terminal = [i["terminal_observation"].tolist() if "terminal_observation" in i else None for i in infos]
        # rewards as the replay buffer stores them: SB3's DummyVecEnv buffers them in float32
        out.append((o.tolist(), r.astype(np.float32).tolist(), d.tolist(), ends, terminal))
    return obs[0].tolist(), out


@pytest.mark.parametrize("workers", [0, 2])
def test_grouped_workers_play_the_same_episodes_as_one_process_per_env(workers):
    reference = make_vec_env(_env, 5)
    grouped = make_vec_env(_env, 5, workers)
    try:
        assert isinstance(grouped, GroupedVecEnv) == (workers == 2)
        assert _play(grouped) == _play(reference)  # seeds, resets within steps, terminal observations, infos
    finally:
        reference.close()
        grouped.close()


def test_grouped_workers_route_every_call_to_its_env():
    vec = make_vec_env(_env, 5, 2)  # shares of 3 and 2 envs
    try:
        vec.set_attr("worker_index", 4, indices=[4])
        vec.set_attr("worker_index", 1, indices=[1])
        assert vec.get_attr("worker_index") == [0, 1, 0, 0, 4]
        assert vec.get_attr("worker_index", indices=[4, 1]) == [4, 1]  # in the order asked for
        vec.env_method("set_theta", (0.5, 10.0, 0.01, 0.0, 0.0, 0.0, 0.03), indices=[3])
        vec.reset()
        thetas = vec.env_method("get_wrapper_attr", "theta")
        assert thetas[3][1] == 10.0 and thetas[2][1] != 10.0
        with pytest.raises(AttributeError):
            vec.get_attr("no_such_attribute", indices=[4])  # a worker's error reaches the caller ...
        assert vec.get_attr("worker_index", indices=[4]) == [4]  # ... and the worker stays up
    finally:
        vec.close()


def test_a_runs_figures_do_not_depend_on_how_its_envs_are_spread(tmp_path):
    def csvs(workers):
        run = tmp_path / f"w{workers}"
        config = tiny(agent="td3", optimiser="cmaes", n_envs=4, env_workers=workers, steps=480, seed=3)
        Trainer(config, run, show_progress=False).run()
        rows = {}
        for name in ("episodes.csv", "evals.csv", "optimiser.csv"):
            with open(run / name, newline="") as f:
                rows[name] = [{k: v for k, v in r.items() if k != "steps_per_s"} for r in csv.DictReader(f)]
        return rows

    assert csvs(2) == csvs(None) == csvs(0)


@pytest.mark.parametrize("workers", [-1, 5, True, 1.5])
def test_env_workers_outside_zero_to_n_envs_are_refused(workers):
    with pytest.raises(ValueError, match="env_workers"):
        TrainConfig(n_envs=4, env_workers=workers)


def test_env_workers_left_unset_resolve_to_one_process_per_env():
    assert TrainConfig(n_envs=4).env_workers == 4 and TrainConfig(n_envs=1).env_workers == 0
