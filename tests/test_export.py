"""arrl export: the actor as ONNX, deploy.json and a manifest; malformed exports refused with one line."""

import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.deploy import ExportError, load_export

ROSE = json.loads((Path(__file__).parents[1] / "robots" / "mini_cheetah" / "theta" / "rose.json").read_text())["theta"]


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


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> tuple[Path, Path]:
    """(run folder, export folder) of the tiny run, read only. test_deploy and test_lcm_bridge
    import this fixture, which gives each module its own copy of it; a fixed folder of the
    session (one per xdist worker) lets ``tiny_run``'s cache build and export the run once."""
    root = tmp_path_factory.getbasetemp() / "tiny"
    root.mkdir(exist_ok=True)
    run = tiny_run(str(root))
    return run, root / "export"


def test_export_writes_onnx_spec_and_manifest(exported):
    run, export = exported
    manifest = json.loads((export / "manifest.json").read_text())
    spec = json.loads((export / "deploy.json").read_text())
    assert set(manifest["files"]) == {"policy.onnx", "deploy.json"}
    assert manifest["command"] == "pytest" and manifest["versions"]["onnxruntime"] and manifest["versions"]["torch"]
    assert manifest["check"]["max_abs_diff"] < 1e-5
    assert spec["theta"] == pytest.approx(ROSE) and spec["gait"] == "rose"
    assert spec["residual_form"] == "additive" and spec["residual_scale"] == 0.2
    assert spec["trained_profile"] == "nominal" and len(spec["observation_names"]) == 14
    assert spec["observation_names"][:2] == ["roll", "pitch"] and spec["action_dim"] == 8
    assert len(spec["joint_limits"]) == 12 and spec["torque_limits"][2] == 26.0
    loaded = load_export(export)
    assert loaded.spec.ticks_per_step == 10


def test_onnx_actor_matches_sb3_predict(exported):
    from arrl.experiments.policy import load_best

    run, export = exported
    _, env, policy = load_best(run)
    onnx_policy = load_export(export).policy
    rng = np.random.default_rng(0)
    low, high = env.observation_space.low / 10, env.observation_space.high / 10
    for obs in rng.uniform(low, high, (200, 14)).astype(np.float32):
        assert np.abs(onnx_policy(obs) - policy(obs)).max() < 1e-5


def tiny_ars_run(run: Path, **env_kwargs) -> Path:
    """An ARS + CMA run (Rose, additive) at a tiny budget, wide enough a search to move the residual off zero."""
    from arrl.learning.config import TrainConfig
    from arrl.learning.trainer import Trainer

    config = TrainConfig(agent="ars", optimiser="cmaes", gait="rose", steps=240, eval_every=240, checkpoint_every=240,
                         eval_episodes=1, episodes_per_update=2, optimiser_warmup_episodes=0, optimiser_budget=4,
                         video_seconds=0, rl={"n_delta": 2, "delta_std": 0.5}, env_kwargs={"max_steps": 60, **env_kwargs})
    Trainer(config, run, show_progress=False).run()
    return run


def test_an_ars_run_exports_its_linear_residual(tmp_path):
    from arrl.experiments.export import export_run
    from arrl.experiments.policy import load_best

    tiny_ars_run(tmp_path / "run")
    manifest = export_run(tmp_path / "run", tmp_path / "export", command="pytest")
    assert manifest["check"]["max_abs_diff"] < 1e-5
    _, env, policy = load_best(tmp_path / "run")
    onnx_policy = load_export(tmp_path / "export").policy
    observations = np.random.default_rng(0).uniform(env.observation_space.low / 10, env.observation_space.high / 10,
                                                    (50, 14)).astype(np.float32)
    actions = np.array([policy(obs) for obs in observations])
    assert np.abs(actions).max() > 1e-3  # the search moved the residual off zero: the check compares something
    assert np.abs(np.array([onnx_policy(obs) for obs in observations]) - actions).max() < 1e-5


def _copy(export: Path, tmp_path: Path) -> Path:
    target = tmp_path / "export"
    shutil.copytree(export, target)
    return target


def _rehash(folder: Path) -> None:
    from arrl.deploy.bundle import sha256_file

    manifest = json.loads((folder / "manifest.json").read_text())
    for name in manifest["files"]:
        manifest["files"][name] = {"sha256": sha256_file(folder / name), "bytes": (folder / name).stat().st_size}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _nan_weight(folder: Path) -> None:
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(folder / "policy.onnx"))
    tensor = next(t for t in model.graph.initializer if numpy_helper.to_array(t).ndim == 2)
    values = numpy_helper.to_array(tensor).copy()
    values[0, 0] = np.nan
    tensor.CopyFrom(numpy_helper.from_array(values, tensor.name))
    onnx.save(model, str(folder / "policy.onnx"))


def _wrong_shape(folder: Path) -> None:  # a valid spec of a 20-entry observation, beside a 14-input actor
    from arrl.deploy.spec import GAIT_STATE_NAMES

    spec = json.loads((folder / "deploy.json").read_text())
    spec["observe_gait_state"] = spec["env"]["observe_gait_state"] = True
    spec["observation_names"] = spec["observation_names"] + list(GAIT_STATE_NAMES)
    spec["observation_low"] = spec["observation_low"] + [-1.0] * 6
    spec["observation_high"] = spec["observation_high"] + [1.0] * 6
    (folder / "deploy.json").write_text(json.dumps(spec))


MALFORMED = {
    "missing file": (lambda f: (f / "policy.onnx").unlink(), False, "missing policy.onnx"),
    "hash mismatch": (lambda f: (f / "deploy.json").write_text((f / "deploy.json").read_text().replace('"kp": 80.0', '"kp": 90.0')),
                      False, "does not match its manifest hash"),
    "wrong shapes": (_wrong_shape, True, "policy.onnx takes input of shape"),
    "bounds shape": (lambda f: (f / "deploy.json").write_text(
        json.dumps({**json.loads((f / "deploy.json").read_text()), "observation_low": [0.0]})), True,
        "observation_low/high must have 14 entries"),
    "NaN weights": (_nan_weight, True, "non-finite values"),
}


@pytest.mark.parametrize("fault", list(MALFORMED))
def test_malformed_export_refused_with_one_line(exported, tmp_path, fault, capsys):
    spoil, rehash, message = MALFORMED[fault]
    folder = _copy(exported[1], tmp_path)
    spoil(folder)
    if rehash:  # the manifest agrees: the check behind the hash must catch it
        _rehash(folder)
    with pytest.raises(ExportError, match=message):
        load_export(folder)
    assert main(["deploy", str(folder), "--target", "sim"]) == 2  # refused before any robot is built
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message.split()[0] in err


def test_export_cli_refuses_a_non_run_and_a_used_folder(exported, tmp_path, capsys):
    assert main(["export", "--run", str(tmp_path), "--out", str(tmp_path / "x")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    assert main(["export", "--run", str(exported[0]), "--out", str(exported[1])]) == 2
    assert "not empty" in capsys.readouterr().err


def test_importing_the_runtime_imports_neither_torch_nor_sb3():
    code = ("import sys, arrl.deploy, arrl.deploy.loop, arrl.deploy.lcm_bridge\n"
            "bad = [m for m in ('torch', 'stable_baselines3') if m in sys.modules]\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
