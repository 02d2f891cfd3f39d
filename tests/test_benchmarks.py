"""The benchmarks run (tiny budgets); their figures are printed, never asserted on wall time."""

import importlib.util
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load(name):
    if str(BENCHMARKS) not in sys.path:  # the benchmarks import their shared timing module
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_simulator_benchmark_reports_ratios():
    result = load("bench_sim").run(ticks=200, repeats=1)
    assert set(result["ticks_per_s"]) == {"bare_mj_step", "layer_readout_every_tick", "layer_readout_50Hz"}
    assert all(rate > 0 for rate in result["ticks_per_s"].values())
    assert result["ratio_50Hz"] > 0 and result["contacts"] >= 4


def test_training_benchmark_reports_ratios_against_the_single_env_loop():
    result = load("bench_train").run(seconds_scale=0.004, episode_steps=30)
    loops = result["loops"]
    assert set(loops) == {"single_td3", "ppo_2envs", "td3_2envs"}
    assert loops["single_td3"]["steps_per_s_ratio"] == 1.0
    for r in loops.values():
        assert r["env_steps_per_s"] > 0 and r["steps"] >= 60 and r["return_gain_per_minute"] == r["return_gain_per_minute"]


def test_env_benchmark_reports_a_ratio():
    result = load("bench_env").run(steps=100, repeats=1)
    assert result["env_steps_per_s"] > 0 and result["raw_ticks_per_s"] > 0
    assert result["ratio"] > 0 and result["ticks_per_step"] == 10


def test_mpc_benchmark_reports_ratios():
    result = load("bench_mpc").run(seconds=0.3, repeats=1)
    assert result["bare_sim"]["real_time_factor"] > 0
    for name in ("controller", "controller_legs_250Hz"):
        assert result[name]["ratio_to_bare_sim"] > 1 and result[name]["mpc_solve_ms_median"] > 0
