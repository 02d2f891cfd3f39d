"""The bad-input battery's export cases: a malformed deploy.json or manifest.json, re-hashed so the
hash check passes, is refused by ``arrl deploy`` with exit code 2 and one line naming the field, before
any robot is built or sent a command; a run whose agent file is gone is refused by export and evaluate.
"""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.deploy import DeploySpec, load_export
from arrl.deploy.lcm_bridge import LcmRobot
from arrl.deploy.sim import SimulatedRobot

from runs import rehash


def _set(key, value):
    def edit(spec):
        target = spec
        *path, last = key.split("/")
        for name in path:
            target = target[name]
        target[last] = value
    return edit


# (edit of deploy.json, what the one line must name)
SPEC_CASES = {
    "torque_limits inf": (_set("torque_limits", [math.inf] * 12), "torque_limits[0]"),
    "torque_limits past the robot's": (_set("torque_limits", [100.0] * 12), "torque_limits[0]"),
    "torque_limits 11 entries": (_set("torque_limits", [18.0] * 11), "torque_limits"),
    "front_action_gain NaN": (_set("front_action_gain", math.nan), "front_action_gain"),
    "hind_action_gain negative": (_set("hind_action_gain", -0.5), "hind_action_gain"),
    "kp true": (_set("kp", True), "kp"),
    "kp past the command limits": (_set("kp", 5000.0), "kp"),
    "kd string": (_set("kd", "1"), "kd"),
    "physics_dt 1e-7": (_set("physics_dt", 1e-7), "physics_dt"),
    "physics_dt 0.5": (_set("physics_dt", 0.5), "physics_dt"),
    "physics_dt 0": (_set("physics_dt", 0), "physics_dt"),
    "policy_dt 0": (_set("policy_dt", 0), "policy_dt"),
    "policy_dt not whole ticks": (_set("policy_dt", 0.0203), "policy_dt"),
    "controller a list": (_set("controller", [1, 2]), "controller"),
    "controller extra key": (_set("controller/zzz", 1), "controller.zzz"),
    "controller NaN leak": (_set("controller/front_leak", math.nan), "controller.front_leak"),
    "controller target_range past the robot": (_set("controller/target_range", [[-9.0, 9.0]] * 12),
                                               "controller.target_range"),
    "env extra key": (_set("env/zzz", 1), "env.zzz"),
    "env contradicts the spec": (_set("env/policy_dt", 0.04), "env.policy_dt"),
    "env max_steps a string": (_set("env/max_steps", "long"), "env.max_steps"),
    "joint_limits past the robot's": (_set("joint_limits", [[-9.0, 9.0]] * 12), "joint_limits[0]"),
    "joint_limits low above high": (_set("joint_limits", [[1.0, -1.0]] * 12), "joint_limits[0]"),
    "observation_low NaN": (lambda s: s["observation_low"].__setitem__(0, math.nan), "observation_low[0]"),
    "observation_names renamed": (lambda s: s["observation_names"].__setitem__(0, "rol"), "observation_names"),
    "action_dim a string": (_set("action_dim", "8"), "action_dim"),
    "gait unknown": (_set("gait", "moon"), "gait"),
    "theta a string": (_set("theta", "fast"), "theta"),
    "theta NaN": (_set("theta/omega", math.nan), "theta"),
    "residual_scale 5": (_set("residual_scale", 5.0), "residual_scale"),
    "residual_form unknown": (_set("residual_form", "sideways"), "residual_form"),
    "base_controller 1": (_set("base_controller", 1), "base_controller"),
    "pitch_limit 0": (_set("pitch_limit", 0.0), "pitch_limit"),
    "source a list": (_set("source", [1]), "source"),
    "unknown field": (_set("turbo", True), "turbo"),
    "missing field": (lambda s: s.pop("kd"), "kd"),
    "format_version 2": (_set("format_version", 2), "format_version"),
}

# (edit of manifest.json after the re-hash, what the one line must name)
MANIFEST_CASES = {
    "entry a string": (_set("files/policy.onnx", "abc"), "files.policy.onnx"),
    "files a list": (_set("files", ["policy.onnx"]), "files"),
    "sha256 not hex": (_set("files/deploy.json/sha256", "z" * 64), "files.deploy.json.sha256"),
    "bytes a string": (_set("files/deploy.json/bytes", "12"), "files.deploy.json.bytes"),
    "a file left out": (lambda m: m["files"].pop("deploy.json"), "files"),
    "unknown field": (_set("signature", "me"), "signature"),
    "format_version a string": (_set("format_version", "1"), "format_version"),
    "check past the tolerance": (_set("check/max_abs_diff", 0.5), "check.max_abs_diff"),
}


@pytest.fixture
def robots(monkeypatch) -> list:
    """Every robot built and every command sent, by either robot the deploy command drives (a spy:
    the real classes run)."""
    calls = []
    for cls in (SimulatedRobot, LcmRobot):
        for method in ("__init__", "send"):
            original = getattr(cls, method)

            def spy(self, *args, _original=original, _name=f"{cls.__name__}.{method}", **kwargs):
                calls.append(_name)
                return _original(self, *args, **kwargs)

            monkeypatch.setattr(cls, method, spy)
    return calls


def _spoilt(exported, tmp_path, edit_spec=None, edit_manifest=None) -> Path:
    folder = tmp_path / "export"
    shutil.copytree(exported[1], folder)
    if edit_spec is not None:
        spec = json.loads((folder / "deploy.json").read_text())
        edit_spec(spec)
        (folder / "deploy.json").write_text(json.dumps(spec))  # json writes NaN and Infinity as JS does
    rehash(folder)  # the manifest agrees: the schema behind the hash must catch it
    if edit_manifest is not None:
        manifest = json.loads((folder / "manifest.json").read_text())
        edit_manifest(manifest)
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def _refused(capsys, argv, names: str) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, (argv, code, err)
    assert len(lines) == 1 and lines[0].startswith("arrl: error:") and "Traceback" not in err, err
    assert names in lines[0], (names, lines[0])
    return lines[0]


@pytest.mark.parametrize("case", list(SPEC_CASES))
@pytest.mark.parametrize("robot", ["sim", "lcm"])
def test_a_malformed_deploy_json_reaches_no_robot(exported, tmp_path, capsys, robots, case, robot):
    edit, names = SPEC_CASES[case]
    folder = _spoilt(exported, tmp_path, edit_spec=edit)
    extra = ["--lcm-url", "memq://"] if robot == "lcm" else []
    line = _refused(capsys, ["deploy", str(folder), "--target", robot, "--seconds", "1", *extra], names)
    assert "deploy.json" in line
    assert robots == []  # no robot built, no command sent


@pytest.mark.parametrize("case", list(MANIFEST_CASES))
def test_a_malformed_manifest_reaches_no_robot(exported, tmp_path, capsys, robots, case):
    edit, names = MANIFEST_CASES[case]
    folder = _spoilt(exported, tmp_path, edit_manifest=edit)
    line = _refused(capsys, ["deploy", str(folder), "--target", "sim", "--seconds", "1"], names)
    assert "manifest.json" in line
    assert robots == []


@pytest.mark.parametrize("option, value", [("--seconds", "1e9"), ("--seconds", "0"), ("--seconds", "nan"),
                                           ("--seed", "-1"), ("--seed", "1e20"), ("--seed", "4294967296")])
@pytest.mark.parametrize("robot", ["sim", "lcm"])
def test_deploy_options_out_of_bounds_reach_no_robot(exported, capsys, robots, option, value, robot):
    extra = ["--lcm-url", "memq://"] if robot == "lcm" else []
    _refused(capsys, ["deploy", str(exported[1]), "--target", robot, option, value, *extra], option)
    assert robots == []


def test_the_schema_accepts_the_export_as_written(exported, robots, capsys):
    """The cases above fail for their edit alone: the untouched export deploys."""
    assert main(["deploy", str(exported[1]), "--target", "sim", "--seconds", "0.1", "--json"]) == 0
    assert "SimulatedRobot.send" in robots
    capsys.readouterr()


def test_runtime_limits_are_the_robots_whatever_the_spec_says(exported):
    """A spec built in code that skips the schema still cannot widen the robot's limits."""
    from dataclasses import replace

    from arrl.model.interface import CommandLimits
    from arrl.robots.mini_cheetah.params import PARAMS as MINI_CHEETAH

    spec = load_export(exported[1]).spec
    wide = replace(spec, torque_limits=(1e9,) * 12, joint_limits=((-9.0, 9.0),) * 12)
    limits = CommandLimits.from_spec(wide, MINI_CHEETAH)
    assert np.array_equal(limits.torque_limits, MINI_CHEETAH.torque_limits)
    assert np.array_equal(limits.joint_limits, MINI_CHEETAH.joint_ranges)
    narrow = replace(spec, torque_limits=(5.0,) * 12)
    assert np.all(CommandLimits.from_spec(narrow, MINI_CHEETAH).torque_limits == 5.0)
    from arrl.deploy import DeployController

    with pytest.raises(ValueError, match=r"torque_limits\[0\]"):  # the controller holds a spec to the schema
        DeployController(replace(spec, torque_limits=(1e9,) * 12), lambda obs: np.zeros(8))


def test_a_spec_round_trips_through_its_schema(exported):
    spec = load_export(exported[1]).spec
    assert DeploySpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


@pytest.fixture
def agentless_run(exported, tmp_path) -> Path:
    run = tmp_path / "run"
    shutil.copytree(exported[0], run)
    (run / "best" / "agent.zip").unlink()
    return run


def test_export_of_a_run_without_its_agent_is_refused(agentless_run, tmp_path, capsys):
    _refused(capsys, ["export", "--run", str(agentless_run), "--out", str(tmp_path / "x")], "best/agent.zip")
    assert not (tmp_path / "x").exists()


def test_evaluate_of_a_run_without_its_agent_is_refused(agentless_run, capsys):
    _refused(capsys, ["evaluate", "--run", str(agentless_run), "--episodes", "1"], "best/agent.zip")


def test_export_out_a_file_is_refused(exported, tmp_path, capsys):
    (tmp_path / "a-file").write_text("x")
    _refused(capsys, ["export", "--run", str(exported[0]), "--out", str(tmp_path / "a-file")], "--out")


def test_export_out_unwritable_is_refused(exported, capsys):
    # /proc takes no new folder even from root (a chmod'ed folder would not stop root)
    _refused(capsys, ["export", "--run", str(exported[0]), "--out", "/proc/arrl-export"], "--out")

