"""``arrl export``: a run's best policy as a folder the torch-free runtime (:mod:`arrl.deploy`) runs.

Writes ``policy.onnx`` (the deterministic actor, exported with torch's TorchScript-based
``torch.onnx.export(dynamo=False)``: no onnxscript needed), ``deploy.json`` (a
:class:`~arrl.deploy.spec.DeploySpec`) and ``manifest.json`` (hashes, versions, command).
Before it returns, the export is read back with :func:`arrl.deploy.bundle.load_export` and the
ONNX actor is compared with SB3's ``predict`` on a batch of observations.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import warnings
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from arrl.deploy.spec import (DEPLOY_FILE, EXPORT_TOLERANCE, FORMAT_VERSION, MANIFEST_FILE, POLICY_FILE, DeploySpec,
                              observation_names)
from arrl.controllers.base_controller import theta_dict
from arrl.deploy.bundle import load_export, sha256_file
from arrl.experiments.policy import load_best

ONNX_OPSET = 17


def _actor_module(model, n_obs: int, n_action: int):
    """A torch module obs -> the action SB3's ``predict(obs, deterministic=True)`` returns.

    PPO: the policy branch's mean, clipped to the action box; TD3: the tanh actor; SAC: tanh of
    the mean; any other SB3 policy: its ``_predict``. The box is [-1, 1] here, so SB3's unscaling
    of squashed actions is the identity and only the clip remains. ``model`` None (a pure black-box
    run): a zero actor.
    """
    import torch

    class Actor(torch.nn.Module):
        def __init__(self):
            super().__init__()
            if model is None:
                self.zero = torch.nn.Linear(n_obs, n_action)
                torch.nn.init.zeros_(self.zero.weight)
                torch.nn.init.zeros_(self.zero.bias)
            else:
                self.policy = model.policy

        def forward(self, obs):
            if model is None:
                return self.zero(obs)
            policy = self.policy
            actor = getattr(policy, "actor", None)
            if hasattr(policy, "mlp_extractor"):  # PPO / A2C: the Gaussian's mean
                features = policy.extract_features(obs, policy.pi_features_extractor)
                action = policy.action_net(policy.mlp_extractor.forward_actor(features))
            elif actor is not None and hasattr(actor, "get_action_dist_params"):  # SAC: tanh of the mean
                mean, _, _ = actor.get_action_dist_params(obs)
                action = torch.tanh(mean)
            elif actor is not None:  # TD3 / DDPG: the tanh actor
                action = actor(obs)
            else:
                action = policy._predict(obs, deterministic=True)
            return torch.clamp(action, -1.0, 1.0)

    return Actor().eval()


def deploy_spec(config, env, run: Path | str) -> DeploySpec:
    """The spec of the env a run (``config``) trained in, with the env's theta' (``env.theta``)."""
    c = env.config
    names = observation_names(c.observe_gait_state)
    space = env.observation_space
    params = c.robot_params
    return DeploySpec(
        format_version=FORMAT_VERSION, gait=env.gait if c.base_controller else c.gait, theta=theta_dict(env.theta),
        base_controller=c.base_controller, residual_scale=env.residual_scale, residual_form=c.residual_form,
        front_action_gain=c.front_action_gain, hind_action_gain=c.hind_action_gain,
        hind_offset_gain=c.hind_offset_gain, hind_offset_limit=c.hind_offset_limit,
        hind_hips_only=c.hind_hips_only, observe_gait_state=c.observe_gait_state,
        observation_names=tuple(names), observation_low=tuple(map(float, space.low)),
        observation_high=tuple(map(float, space.high)), action_dim=int(env.action_space.shape[0]),
        policy_dt=env.ticks_per_step * env.sim.dt, physics_dt=env.sim.dt,
        kp=c.model_options.gains(params)[0], kd=c.model_options.gains(params)[1],
        joint_limits=tuple(map(tuple, params.joint_ranges.tolist())), torque_limits=tuple(params.torque_limits.tolist()),
        robot=c.robot, controller=asdict(c.controller_config), pitch_limit=c.pitch_limit,
        trained_profile=config.profile, eval_profile=config.eval_profile,
        env=dict(config.env_kwargs),
        source={"run": str(run), "agent": config.agent, "optimiser": config.optimiser, "family": config.family,
                "seed": config.seed},
    )


def _versions() -> dict:
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for name in ("arrl", "torch", "stable_baselines3", "onnx", "onnxruntime", "numpy", "mujoco"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


def export_run(run: str | Path, out: str | Path, command: str | None = None, check_seed: int = 0) -> dict:
    """Export the best policy of ``run`` into ``out`` (created; must be empty if it exists).

    Returns the manifest. The ONNX actor must match SB3's ``predict`` to within
    :data:`EXPORT_TOLERANCE` on 256 observations drawn in the observation box (and on the box's
    corners and middle), or nothing is left in ``out``.
    """
    import torch


    run, out = Path(run), Path(out)
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {str(out)!r} is not empty; give a new folder")
    config, env, policy = load_best(run)
    model = None if policy is None else policy.model
    spec = deploy_spec(config, env, run)
    env.close()
    n_obs, n_action = spec.n_observation, spec.action_dim
    actor = _actor_module(model, n_obs, n_action)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        onnx_path = Path(tmp) / POLICY_FILE
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # the TorchScript exporter: kept, it needs no onnxscript
            torch.onnx.export(actor, (torch.zeros(1, n_obs),), str(onnx_path), input_names=["observation"],
                              output_names=["action"], dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
                              opset_version=ONNX_OPSET, dynamo=False)
        os.replace(onnx_path, out / POLICY_FILE)
    _write_json(out / DEPLOY_FILE, spec.to_dict())
    low, high = np.asarray(spec.observation_low, np.float32), np.asarray(spec.observation_high, np.float32)
    rng = np.random.default_rng(check_seed)
    # the box is wide (joint bounds + 0.5 rad, 100 rad/s): draw most samples near the middle, as states are
    batch = np.concatenate([rng.uniform(low, high, (64, n_obs)),
                            rng.uniform(low / 10, high / 10, (192, n_obs)), [low, high, (low + high) / 2]]).astype(np.float32)
    if model is None:
        expected = np.zeros((len(batch), n_action), np.float32)
    else:
        expected = np.stack([model.predict(obs, deterministic=True)[0] for obs in batch]).astype(np.float32)
    manifest = {
        "format_version": FORMAT_VERSION,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": command if command is not None else " ".join(["arrl", *sys.argv[1:]]),
        "files": {name: {"sha256": sha256_file(out / name), "bytes": (out / name).stat().st_size}
                  for name in (POLICY_FILE, DEPLOY_FILE)},
        "versions": _versions(),
        "run": {"folder": str(run), "best_theta_sha256": sha256_file(run / "best" / "theta.json"),
                "best_agent_sha256": sha256_file(run / "best" / "agent.zip") if model is not None else None},
        "onnx": {"opset": ONNX_OPSET, "exporter": "torch.onnx.export(dynamo=False)"},
    }
    _write_json(out / MANIFEST_FILE, manifest)
    try:
        exported = load_export(out)
        diff = float(np.max(np.abs(exported.policy.batch(batch) - expected)))
        if not diff < EXPORT_TOLERANCE:
            raise ValueError(f"the ONNX actor differs from SB3's predict by {diff:.3g} (tolerance {EXPORT_TOLERANCE:g})")
    except Exception:
        for name in (POLICY_FILE, DEPLOY_FILE, MANIFEST_FILE):
            (out / name).unlink(missing_ok=True)
        raise
    manifest["check"] = {"observations": len(batch), "max_abs_diff": diff}
    _write_json(out / MANIFEST_FILE, manifest)  # the manifest hashes the other two files, not itself
    return manifest
