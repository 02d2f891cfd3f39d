"""arrl export: the actor as ONNX, deploy.json and a manifest; malformed exports refused with one line."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.deploy import ExportError, load_export
from runs import ROSE, rehash, tiny_ars_run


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
    spoil, rehashed, message = MALFORMED[fault]
    folder = _copy(exported[1], tmp_path)
    spoil(folder)
    if rehashed:  # the manifest agrees: the check behind the hash must catch it
        rehash(folder)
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
