"""TrainConfig says everything: a docstring per field (the command line's help made from them), the
env options typed from BipedalWalkConfig, every value resolved in config.json, each family's
defaults, family values refused when contradicted, presets that fit every family, old run folders."""

import ast
import dataclasses
import hashlib
import inspect
import json
import textwrap

import pytest

from arrl.cli.main import main
from arrl.envs.bipedal import BipedalWalkConfig
from arrl.learning.rl_config import ARSConfig, OffPolicyConfig, PPOConfig, RLConfig
from arrl.learning.config import ENV_OPTIONS, FAMILY_DEFAULTS, TrainConfig, applicable, default_config
from arrl.learning.presets import PRESETS, resolve_config
from arrl.envs.run import make_env
from arrl.learning.trainer import Trainer

FAMILIES = {"arrl": ("td3", "cmaes"), "rl": ("sac", "none"), "bb": ("none", "cmaes")}
# null in config.json only for what a family lacks, or an option that is off
OFF = "rl.off_policy.updates_per_env_step"
MAY_BE_NULL = {"arrl": {OFF}, "rl": {OFF, "optimiser_budget"}, "bb": {OFF, "rl.learning_rate"}}


def nulls(data: dict, prefix: str = "") -> set[str]:
    found = set()
    for key, value in data.items():
        if isinstance(value, dict):
            found |= nulls(value, f"{prefix}{key}.")
        elif value is None:
            found.add(prefix + key)
    return found


def test_env_options_are_bipedal_walk_config_fields_with_its_defaults():
    env = {f.name: f for f in dataclasses.fields(BipedalWalkConfig)}
    assert set(ENV_OPTIONS) == set(env) - {"robot", "gait", "base_controller", "residual_scale", "residual_form",
                                            "profile", "theta", "controller", "params", "model_options"}
    resolved = TrainConfig().env_kwargs
    assert list(resolved) == list(ENV_OPTIONS)
    for name in ENV_OPTIONS:
        assert resolved[name] == env[name].default, name
    assert TrainConfig().episode_steps == BipedalWalkConfig().max_steps
    given = {"max_steps": 60, "settle_ticks": [2, 5]}
    config = TrainConfig(env_kwargs=given)
    assert given == {"max_steps": 60, "settle_ticks": [2, 5]} and config.env_kwargs is not given  # the caller's, untouched


@pytest.mark.parametrize("family", FAMILIES)
def test_config_json_round_trips_with_every_value_resolved(family):
    agent, optimiser = FAMILIES[family]
    config = default_config(agent, optimiser, env_kwargs={"max_steps": 60, "settle_ticks": [2, 5]})
    text = json.dumps(config.to_dict())
    again = TrainConfig(**json.loads(text))
    assert again == config and json.dumps(again.to_dict()) == text
    assert isinstance(again.rl.ppo, PPOConfig) and again.env_kwargs["settle_ticks"] == (2, 5)
    assert nulls(json.loads(text)) <= MAY_BE_NULL[family]
    assert json.loads(text)["env_kwargs"]["max_steps"] == 60 == again.episode_steps
    quick = resolve_config("quick", agent=agent, optimiser=optimiser).to_dict()
    assert nulls(quick) <= MAY_BE_NULL[family]


def test_the_trainer_builds_its_envs_from_the_env_options():
    config = default_config("sac", "none", env_kwargs={"max_steps": 40, "alive_bonus": 0.3})
    env = make_env(config)
    assert (env.config.max_steps, env.config.alive_bonus, env.config.base_controller) == (40, 0.3, False)
    assert env.config.effective_residual_scale == config.residual_scale == 1.0


def test_only_the_rl_phases_training_envs_start_progressively():
    config = TrainConfig(env_kwargs={"progressive_starts": 0.5})
    assert make_env(config, training=True).config.progressive_starts == 0.5
    assert make_env(config).config.progressive_starts == 0.0  # evaluation, black-box episodes, direct rows


@pytest.mark.parametrize("options, named", [
    ({"max_steps": "60"}, "max_steps must be an integer"), ({"hind_hips_only": 1}, "hind_hips_only must be true or false"),
    ({"pitch_limit": float("nan")}, "pitch_limit must be a finite number"),
    ({"settle_ticks": [5, 2]}, "settle_ticks"), ({"progressive_starts": 1.5}, "progressive_starts must be in [0, 1]"), ({"reset_mode": "teleport"}, "reset_mode"),
    ({"theta": [0.1]}, "must not set theta"), ({"params": {}}, "must not set params"),
    ({"gait": "sine"}, "must not set gait"), ({"max_stepz": 1}, "unknown BipedalWalkConfig fields max_stepz"),
])
def test_bad_env_options_name_themselves(options, named):
    with pytest.raises(ValueError, match="env_kwargs") as error:
        TrainConfig(env_kwargs=options)
    assert named in str(error.value)


def test_a_budget_counts_episodes_of_the_run():
    config = TrainConfig(steps=6000, episodes_per_update=2, env_kwargs={"max_steps": 100})
    assert config.optimiser_budget == 6000 // 100 // 2


@pytest.mark.parametrize("family", FAMILIES)
def test_unset_family_fields_take_the_familys_value(family):
    agent, optimiser = FAMILIES[family]
    config = default_config(agent, optimiser)
    arrl = TrainConfig()  # the paper's ARRL: H = 10, the optimiser after 1000 episodes, residual 0.2, no warm start
    assert (arrl.episodes_per_update, arrl.optimiser_warmup_episodes, arrl.residual_scale,
            arrl.bb_warmstart_episodes) == (10, 1000, 0.2, 0)
    for f in dataclasses.fields(TrainConfig):
        expected = FAMILY_DEFAULTS[family].get(f.name, getattr(arrl, f.name))
        if f.name not in ("agent", "optimiser", "optimiser_budget", "rl"):
            assert getattr(config, f.name) == expected, f.name
    if family == "bb":  # its H is free: one episode per theta' unless set
        assert config.episodes_per_update == 1
        assert default_config(agent, optimiser, episodes_per_update=3).episodes_per_update == 3
    for name, value in FAMILY_DEFAULTS[family].items():  # the family's own value, given, is fine
        assert getattr(default_config(agent, optimiser, **{name: value}), name) == value


@pytest.mark.parametrize("agent, optimiser, name, value, family", [
    ("none", "bo", "optimiser_warmup_episodes", 20, "pure black-box"),
    ("none", "cmaes", "bb_warmstart_episodes", 10, "pure black-box"),
    ("td3", "none", "bb_warmstart_episodes", 10, "pure RL"),
    ("td3", "none", "residual_scale", 0.2, "pure RL"),
])
def test_a_value_the_family_contradicts_is_refused(agent, optimiser, name, value, family):
    with pytest.raises(ValueError, match=f"^{name} {value} contradicts {family}") as error:
        default_config(agent, optimiser, **{name: value})
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match=f"^{name} {value} contradicts"):
        resolve_config("quick", agent=agent, optimiser=optimiser, **{name: value})


@pytest.mark.parametrize("family", FAMILIES)
def test_presets_fit_every_family(family):
    agent, optimiser = FAMILIES[family]
    for preset in PRESETS:
        config = resolve_config(preset, agent=agent, optimiser=optimiser)
        assert config.family == family
        kept = applicable(PRESETS[preset], agent, optimiser)
        for name, value in kept.items():
            if name not in ("rl", "agent", "optimiser", "env_kwargs"):
                assert getattr(config, name) == value, (preset, name)
        for name, value in kept.get("env_kwargs", {}).items():
            assert config.env_kwargs[name] == value, (preset, name)
    quick = resolve_config("quick", agent=agent, optimiser=optimiser)
    assert (quick.bb_warmstart_episodes > 0) == (family == "arrl")
    # progressive starts ramp a gait, then a residual: only ARRL has both
    assert quick.env_kwargs["progressive_starts"] == (0.5 if family == "arrl" else 0.0)
    if family == "arrl":
        assert quick.episodes_per_update == PRESETS["quick"]["episodes_per_update"]


@pytest.mark.parametrize("agent, optimiser, family", [("td3", "none", "pure RL"), ("none", "cmaes", "pure black-box")])
def test_progressive_starts_outside_arrl_are_refused(agent, optimiser, family):
    with pytest.raises(ValueError, match=f"^env_kwargs.progressive_starts 0.5 contradicts {family}"):
        resolve_config("quick", agent=agent, optimiser=optimiser, env_kwargs={"progressive_starts": 0.5})
    assert resolve_config("quick", agent=agent, optimiser=optimiser,
                          env_kwargs={"progressive_starts": 0.0}).env_kwargs["progressive_starts"] == 0.0


def test_a_config_file_value_the_family_contradicts_is_refused(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"optimiser_warmup_episodes": 30}))
    assert resolve_config("quick", path).optimiser_warmup_episodes == 30  # ARRL
    with pytest.raises(ValueError, match="optimiser_warmup_episodes 30 contradicts pure black-box"):
        resolve_config("quick", path, agent="none")


def test_the_cli_picks_a_family_on_a_preset(monkeypatch, tmp_path, capsys):
    import arrl.experiments.training as training

    seen = []
    monkeypatch.setattr(training, "train_and_report", lambda config, out, **_: seen.append(config) or {})
    for family, flags in (("bb", ["--agent", "none"]), ("rl", ["--optimiser", "none"])):
        assert main(["train", "--preset", "quick", *flags, "--out", str(tmp_path / family), "--no-progress"]) == 0
        assert seen[-1].family == family and seen[-1].bb_warmstart_episodes == 0
    capsys.readouterr()
    path = tmp_path / "h3.json"
    path.write_text(json.dumps({"optimiser_warmup_episodes": 30}))
    assert main(["train", "--config", str(path), "--agent", "none", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"arrl: error: {path}: optimiser_warmup_episodes 30 contradicts pure black-box (agent none): the "
                   "optimiser is told from the first episode; leave it unset or set it to 0"]  # the file's key, named


def test_a_run_folder_of_the_old_form_still_loads_and_resumes(tmp_path):
    out = tmp_path / "run"
    config = default_config("none", "cmaes", steps=120, eval_every=60, checkpoint_every=60,
                            eval_episodes=1, video_seconds=0, optimiser_budget=30, env_kwargs={"max_steps": 60})
    Trainer(config, out, show_progress=False, log=lambda _: None).run()
    saved = json.loads((out / "config.json").read_text())
    assert saved["env_kwargs"] == {f.name: f.default for f in dataclasses.fields(BipedalWalkConfig)
                                   if f.name in ENV_OPTIONS} | {"max_steps": 60, "settle_ticks": [1, 10]}
    # before env_kwargs was typed: only the options set, and the warm-start profile as null
    saved.update(env_kwargs={"max_steps": 60}, bb_warmstart_profile=None)
    (out / "config.json").write_text(json.dumps(saved))
    longer = dataclasses.replace(TrainConfig(**saved), steps=180)
    summary = Trainer(longer, out, resume=True, show_progress=False, log=lambda _: None).run()
    assert summary["main_steps"] >= 180
    assert json.loads((out / "config.json").read_text())["history"][-1]["steps"] == [120, 180]


CONFIGS = (TrainConfig, RLConfig, OffPolicyConfig, PPOConfig, ARSConfig)


def attribute_docstrings(cls) -> dict:
    """{field: the string literal right after it} of a dataclass, read from its source."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    return {node.target.id: " ".join(after.value.value.split()) for node, after in zip(body, body[1:])
            if isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)}


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda cls: cls.__name__)
def test_every_config_field_has_a_docstring(cls):
    docs = attribute_docstrings(cls)
    assert set(docs) == {f.name for f in dataclasses.fields(cls)}
    assert all(docs.values())


def test_the_train_help_is_made_from_the_field_docstrings(capsys, monkeypatch):
    from arrl.cli.train import FIELD_OPTIONS

    monkeypatch.setenv("COLUMNS", "100000")  # one line per option: argparse wraps at hyphens too
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    docs = attribute_docstrings(TrainConfig)
    assert set(FIELD_OPTIONS) <= set(docs) and len(FIELD_OPTIONS) >= 10
    for name in FIELD_OPTIONS:
        assert f"--{name.replace('_', '-')}" in help_text, name
        assert docs[name] in help_text, name
    for cls in (RLConfig, OffPolicyConfig, PPOConfig, ARSConfig):  # --config names every rl table
        assert cls.__name__ in help_text


def test_an_rl_table_of_the_old_flat_form_is_the_nested_one(tmp_path):
    flat = {"learning_rate": 5e-4, "net_arch": [16, 16], "n_steps": 64, "learning_starts": 60, "n_delta": 2}
    nested = {"learning_rate": 5e-4, "net_arch": [16, 16], "ppo": {"n_steps": 64},
              "off_policy": {"learning_starts": 60}, "ars": {"n_delta": 2}}
    for name, rl in (("flat", flat), ("nested", nested)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"rl": rl}))
    a, b = (resolve_config("quick", tmp_path / f"{name}.json", agent="ppo") for name in ("flat", "nested"))
    assert a == b and a.rl.ppo.n_steps == 64 and a.rl.off_policy.learning_starts == 60 and a.rl.ars.n_top == 1
    assert a.rl.ppo.n_epochs == PRESETS["quick"]["rl"]["ppo"]["n_epochs"]  # the preset's other values kept
    with pytest.raises(ValueError, match="rl.n_stepz is not a RLConfig field"):
        TrainConfig(rl={"n_stepz": 3})
    with pytest.raises(ValueError, match="rl.ppo.n_steps must be an integer"):
        TrainConfig(rl={"n_steps": "many"})


def flat_layout(data: dict) -> dict:
    """A config (or its identity) as versions before the per-algorithm rl tables wrote it."""
    rl = {k: v for k, v in data["rl"].items() if k not in ("off_policy", "ppo", "ars")}
    for section in ("off_policy", "ppo", "ars"):
        rl.update(data["rl"][section])
    return {**data, "rl": rl}


def test_a_run_folder_of_the_flat_rl_layout_loads_and_resumes(tmp_path):
    """A run written before the rl tables: its config.json and its checkpoint's identity (and hash)
    hold a flat rl; it loads to the same values and resumes (the checkpoint's identity is read again)."""
    from arrl.learning.rundir import sha256

    out = tmp_path / "run"
    config = default_config("td3", "cmaes", gait="sine", steps=120, eval_every=60, checkpoint_every=60,
                            eval_episodes=1, video_seconds=0, optimiser_budget=4, episodes_per_update=1,
                            optimiser_warmup_episodes=0, env_kwargs={"max_steps": 60},
                            rl={"learning_starts": 60, "batch_size": 16, "net_arch": [8, 8], "buffer_size": 2000})
    Trainer(config, out, show_progress=False, log=lambda _: None).run()
    old = flat_layout(json.loads((out / "config.json").read_text()))
    (out / "config.json").write_text(json.dumps(old))
    for path in (out / "checkpoints").glob("ckpt-*/config.json"):
        identity = flat_layout(json.loads(path.read_text())["config"])
        path.write_text(json.dumps({"sha256": hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest(),
                                    "config": identity}))
        manifest = json.loads((path.parent / "manifest.json").read_text())
        manifest["files"]["config.json"] = {"size": path.stat().st_size, "sha256": sha256(path)}
        (path.parent / "manifest.json").write_text(json.dumps(manifest))
    loaded = TrainConfig(**old)
    assert loaded == config and loaded.rl.off_policy.buffer_size == 2000
    assert main(["train", "--resume", "--out", str(out), "--steps", "180", "--no-progress"]) == 0
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["history"][-1]["steps"] == [120, 180] and resumed["rl"]["off_policy"]["buffer_size"] == 2000
