"""Named theta' ranges: the paper's by default, wider ones by name, carried from the env config to
the controller, the optimiser's bounds, parameter files and exports."""

import json

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.controllers.base_controller import THETA_NAMES, THETA_RANGES, as_theta, theta_bounds
from arrl.envs.bipedal import BipedalWalkEnv
from arrl.experiments.rollout import read_params, write_params_file
from arrl.learning.trainer import Trainer

from runs import tiny

FAST = {"A_over_omega": 0.5, "omega": 20.0, "Kpp": 0.02, "Kdp": 0.0, "Kpy": 0.0, "Kdy": 0.0, "dx": 0.09}


def test_the_paper_ranges_are_the_default_and_the_wide_ones_reach_further():
    paper_low, paper_high = theta_bounds("rose")
    assert (paper_high[THETA_NAMES.index("omega")], paper_high[THETA_NAMES.index("dx")]) == (15.0, 0.05)
    wide_low, wide_high = theta_bounds("rose", "wide")
    assert np.all(wide_low <= paper_low) and np.all(wide_high >= paper_high)
    assert (wide_high[THETA_NAMES.index("omega")], wide_high[THETA_NAMES.index("dx")]) == (25.0, 0.12)
    with pytest.raises(ValueError, match="omega=20 not in"):
        as_theta(FAST, "rose")
    assert as_theta(FAST, "rose", "wide")[THETA_NAMES.index("dx")] == 0.09
    with pytest.raises(ValueError, match="choose from paper, wide"):
        theta_bounds("rose", "huge")
    assert set(THETA_RANGES) == {"paper", "wide"}


def test_an_env_with_wide_ranges_walks_a_fast_theta_and_a_paper_env_refuses_it():
    env = BipedalWalkEnv(gait="rose", gait_ranges="wide", theta=tuple(FAST.values()))
    env.reset(seed=0)
    assert env.controller.shape.omega == 20.0 and env.controller.shape.dx == 0.09
    x0 = env.robot.true_state().base_pos[0]
    for _ in range(25):
        env.step(np.zeros(8))
    assert env.robot.true_state().base_pos[0] != x0
    with pytest.raises(ValueError, match="omega=20"):
        BipedalWalkEnv(gait="rose", theta=tuple(FAST.values()))
    with pytest.raises(ValueError, match="unknown theta' ranges"):
        BipedalWalkEnv(gait="rose", gait_ranges="huge")


def test_a_run_searches_theta_in_its_envs_ranges_and_records_them(tmp_path):
    config = tiny(agent="none", optimiser="cmaes", env_kwargs={"max_steps": 60, "gait_ranges": "wide"})
    trainer = Trainer(config, tmp_path / "run", show_progress=False)
    trainer.run()
    assert json.loads((tmp_path / "run" / "config.json").read_text())["env_kwargs"]["gait_ranges"] == "wide"
    low, high = theta_bounds(config.gait, "wide")
    thetas = np.array([told["theta"] for told in trainer.state.bb_tells])
    assert np.all(thetas >= low - 1e-9) and np.all(thetas <= high + 1e-9)


def test_a_params_file_keeps_its_ranges(tmp_path):
    path = write_params_file(tmp_path / "fast.json", "rose", FAST, gait_ranges="wide")
    assert json.loads(path.read_text())["gait_ranges"] == "wide"
    gait, theta, ranges = read_params(path)
    assert (gait, ranges, theta[THETA_NAMES.index("omega")]) == ("rose", "wide", 20.0)
    paper = write_params_file(tmp_path / "paper.json", "rose", as_theta({**FAST, "omega": 10.0, "dx": 0.04}, "rose"))
    assert "gait_ranges" not in json.loads(paper.read_text()) and read_params(paper)[2] == "paper"
    assert main(["rollout", "--params", str(path), "--episodes", "1", "--json"]) == 0  # the file's ranges


def test_gait_search_takes_the_ranges_by_name(tmp_path, capsys):
    out = tmp_path / "wide.json"
    code = main(["gait-search", "--gait", "sine", "--budget", "3", "--episodes-per-candidate", "1", "--finalists", "1",
                 "--verify-episodes", "1", "--gait-ranges", "wide", "--out", str(out), "--json"])
    assert code == 0
    body = json.loads(out.read_text())
    assert body["gait_ranges"] == "wide" and "--gait-ranges wide" in body["search"]["command"]
    assert main(["gait-search", "--gait", "sine", "--gait-ranges", "huge", "--out", str(out)]) == 2
    assert "invalid choice: 'huge'" in capsys.readouterr().err
