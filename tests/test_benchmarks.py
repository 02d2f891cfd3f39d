"""The benchmarks run (tiny budgets); their figures are printed, never asserted on wall time."""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load(name):
    if str(BENCHMARKS) not in sys.path:  # the benchmarks import their shared timing module
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_simulator_benchmark_reports_ratios(monkeypatch):
    bench = load("bench_sim")
    sims, ticks = [], []
    settled, timed = bench._settled_sim, bench.best_rate
    monkeypatch.setattr(bench, "_settled_sim", lambda: sims.append(settled()) or sims[-1])

    def counted(fn, count, repeats):  # the physics ticks each path really steps
        start = sims[0].data.time
        rate = timed(fn, count, repeats)
        ticks.append(round((sims[0].data.time - start) / sims[0].dt))
        return rate

    monkeypatch.setattr(bench, "best_rate", counted)
    result = bench.run(ticks=200, repeats=2)
    rates = result["ticks_per_s"]
    assert ticks == [400, 400, 400]  # 200 ticks, twice, on every path: the rates compare like with like
    assert list(rates) == ["bare_mj_step", "layer_readout_every_tick", "layer_readout_50Hz"]
    assert result["ratio_every_tick"] == pytest.approx(rates["layer_readout_every_tick"] / rates["bare_mj_step"])
    assert result["ratio_50Hz"] == pytest.approx(rates["layer_readout_50Hz"] / rates["bare_mj_step"])
    assert result["contacts"] >= 4  # measured in the quadruped stance, four feet down


ALL_LOOPS = ["single_td3", "ppo_2envs", "td3_2envs", "td3_fast", "td3_overlap", "td3_overlap32", "td3_overlap32_b512",
             "td3_overlap64", "sac_overlap", "sac_fast", "ars_2envs", "ars_2envs_lockstep"]
SOME_LOOPS = ["single_td3", "td3_2envs", "td3_fast", "td3_overlap", "ars_2envs"]


@pytest.mark.parametrize("names", [SOME_LOOPS, pytest.param(ALL_LOOPS, marks=pytest.mark.integration)],
                         ids=["some", "all"])
def test_training_benchmark_reports_ratios_against_the_single_env_loop(names):
    bench = load("bench_train")
    assert list(bench.LOOPS) == ALL_LOOPS
    result = bench.run(seconds_scale=0.004, episode_steps=30, loops=names)
    loops = result["loops"]
    assert list(loops) == names
    base = loops["single_td3"]["env_steps_per_s"]
    for r in loops.values():
        assert r["steps_per_s_ratio"] == pytest.approx(r["env_steps_per_s"] / base)
        assert r["env_steps_per_s"] == pytest.approx(r["steps"] / r["train_seconds"])
        assert r["return_gain_per_minute"] == pytest.approx(
            (r["final_eval_return"] - r["theta_alone_return"]) / (r["train_seconds"] / 60))
    # 60 steps, under TD3's learning_starts: the zero-initialised residual is still zero, so the
    # evaluation is theta' alone on the same episodes, and the gain exactly 0
    for name in ("single_td3", "td3_2envs"):
        assert loops[name]["steps"] == 60  # max(budget x 0.004, 2 episodes)
        assert loops[name]["final_eval_return"] == loops[name]["theta_alone_return"]
        assert loops[name]["return_gain_per_minute"] == 0.0
    if "ppo_2envs" in loops:
        assert loops["ppo_2envs"]["steps"] >= 60
    for name in {"td3_fast", "td3_overlap", "sac_fast", "sac_overlap"} & set(loops):  # 160 steps, 10 of 16 envs;
        assert loops[name]["steps"] == 160  # still under learning_starts
        assert loops[name]["return_gain_per_minute"] == 0.0
    for name in {"ars_2envs", "ars_2envs_lockstep"} & set(loops):  # one whole iteration: 2 x 8 candidates of 30 steps
        assert loops[name]["steps"] >= 2 * 8 * 30


def test_env_benchmark_reports_a_ratio(monkeypatch):
    from arrl.envs.bipedal import BipedalWalkEnv

    bench = load("bench_env")
    steps = []
    step = BipedalWalkEnv.step
    monkeypatch.setattr(BipedalWalkEnv, "step", lambda self, action: steps.append(1) or step(self, action))
    result = bench.run(steps=100, repeats=1)
    assert len(steps) == 300  # 100 env steps direct, 100 through gym.make, 100 timing the physics' share
    assert result["ticks_per_step"] == 10
    assert 0.0 < result["physics_share"] < 1.0
    assert result["ratio"] == pytest.approx(result["env_steps_per_s"] * 10 / result["raw_ticks_per_s"])
    assert result["ratio_gym_make"] == pytest.approx(result["gym_make_steps_per_s"] * 10 / result["raw_ticks_per_s"])


def test_env_benchmark_digests_change_with_the_physics(monkeypatch):
    bench = load("bench_env")
    monkeypatch.setattr(bench, "DIGEST_CASES", {"sine": {"gait": "sine", "theta": bench.SINE}})
    first = bench.digest(steps=60)
    assert bench.digest(steps=60) == first  # the same code: the same digest
    monkeypatch.setattr(bench, "DIGEST_CASES", {"sine": {"gait": "sine", "theta": bench.SINE, "alive_bonus": 0.6}})
    assert bench.digest(steps=60) != first  # any figure moved: another digest


def test_mpc_benchmark_reports_ratios():
    result = load("bench_mpc").run(seconds=0.3, repeats=1)
    bare = result["bare_sim"]
    assert result["ticks"] == 150  # 0.3 s of 2 ms ticks
    assert bare["real_time_factor"] == pytest.approx(0.3 / bare["wall_s"])
    for name in ("controller", "controller_legs_250Hz"):
        r = result[name]
        assert r["real_time_factor"] == pytest.approx(0.3 / r["wall_s"])
        assert r["ratio_to_bare_sim"] == pytest.approx(r["wall_s"] / bare["wall_s"])
        assert 0 < r["mpc_solve_ms_median"] <= r["mpc_solve_ms_max"] and 0 < r["mpc_share_of_wall"] < 1
