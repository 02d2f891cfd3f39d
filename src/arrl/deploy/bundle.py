"""Read an export folder and refuse a malformed one before anything reaches a robot.

:func:`load_export` checks, in order, and raises :class:`ExportError` (one line) at the first failure:

1. the three files exist (``policy.onnx``, ``deploy.json``, ``manifest.json``);
2. ``manifest.json`` is a manifest (:func:`~arrl.deploy.spec.check_manifest`) and every file's
   size and SHA-256 match it (nothing changed after ``arrl export``);
3. ``deploy.json`` is a complete :class:`~arrl.deploy.spec.DeploySpec`, every field typed, shaped,
   finite and in its physical range on the robot (:meth:`~arrl.deploy.spec.DeploySpec.check`);
4. the ONNX graph's weights are all finite, its input is (batch, n_obs) and its output (batch, n_action);
5. the actor maps a probe batch (the observation bounds and their middle) to finite actions.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arrl.deploy.spec import DEPLOY_FILE, MANIFEST_FILE, POLICY_FILE, DeploySpec, check_manifest


class ExportError(ValueError):
    """A malformed export; the message is one line naming the folder, the file and the fault."""


def one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class OnnxPolicy:
    """The exported actor under onnxruntime: one observation (n_obs,) -> one action (n_action,) float32."""

    def __init__(self, path: str | Path | bytes, n_observation: int, n_action: int):
        """``path``: the ONNX file, or its bytes."""
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1  # a (128, 128) MLP: threads only add jitter to a 50 Hz loop
        options.inter_op_num_threads = 1
        model = path if isinstance(path, bytes) else str(path)
        self.session = onnxruntime.InferenceSession(model, options, providers=["CPUExecutionProvider"])
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1 or len(outputs) != 1:
            raise ValueError(f"{POLICY_FILE} must have one input and one output, has {len(inputs)} and {len(outputs)}")
        in_shape, out_shape = inputs[0].shape, outputs[0].shape
        if len(in_shape) != 2 or in_shape[1] != n_observation:
            raise ValueError(f"{POLICY_FILE} takes input of shape {in_shape}, {DEPLOY_FILE}'s observation has "
                             f"{n_observation} entries")
        if len(out_shape) != 2 or out_shape[1] != n_action:
            raise ValueError(f"{POLICY_FILE} gives output of shape {out_shape}, {DEPLOY_FILE} says {n_action} actions")
        self._input = inputs[0].name
        self.n_observation, self.n_action = n_observation, n_action

    def batch(self, observations: np.ndarray) -> np.ndarray:
        obs = np.asarray(observations, np.float32).reshape(-1, self.n_observation)
        return self.session.run(None, {self._input: obs})[0]

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        return self.batch(observation)[0]


@dataclass
class Export:
    """A checked export: its folder, spec, actor and manifest."""

    folder: Path
    spec: DeploySpec
    policy: OnnxPolicy
    manifest: dict


def _check_weights_finite(model_bytes: bytes) -> None:
    """Every initializer (weight, bias) of the graph is finite; NaN or inf would reach the joints."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load_model_from_string(model_bytes)
    for tensor in model.graph.initializer:
        values = numpy_helper.to_array(tensor)
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            bad = int(np.size(values) - np.count_nonzero(np.isfinite(values)))
            raise ValueError(f"{POLICY_FILE}: weight {tensor.name!r} has {bad} non-finite values")


def load_export(folder: str | Path) -> Export:
    """The export in ``folder``, checked as the module docstring says; :class:`ExportError` otherwise."""
    folder = Path(folder)
    where = f"export {str(folder)!r}"
    if not folder.is_dir():
        raise ExportError(f"{where}: no such folder")
    for name in (POLICY_FILE, DEPLOY_FILE, MANIFEST_FILE):
        if not (folder / name).is_file():
            raise ExportError(f"{where}: missing {name}")
    try:
        manifest = check_manifest(json.loads((folder / MANIFEST_FILE).read_text(encoding="utf-8")), folder)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ExportError(f"{where}: {MANIFEST_FILE} is not JSON ({error})") from None
    except ValueError as error:
        raise ExportError(f"{where}: {error}") from None
    for name in (POLICY_FILE, DEPLOY_FILE):
        expected = manifest["files"][name]["sha256"]
        actual = sha256_file(folder / name)
        if actual != expected:
            raise ExportError(f"{where}: {name} does not match its manifest hash (sha256 {actual[:12]}..., "
                              f"manifest {expected[:12]}...): changed after export")
    try:
        spec = DeploySpec.from_dict(json.loads((folder / DEPLOY_FILE).read_text(encoding="utf-8")))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ExportError(f"{where}: {DEPLOY_FILE} is not JSON ({error})") from None
    except ValueError as error:
        raise ExportError(f"{where}: {one_line(error)}") from None
    try:
        # the graph as bytes read here: onnxruntime opening the path itself fails on a non-ASCII
        # folder under a non-UTF-8 locale
        model_bytes = (folder / POLICY_FILE).read_bytes()
        _check_weights_finite(model_bytes)
        policy = OnnxPolicy(model_bytes, spec.n_observation, spec.action_dim)
    except Exception as error:  # onnx/onnxruntime raise their own types for a broken graph
        raise ExportError(f"{where}: {one_line(error)[:300]}") from None
    low, high = np.asarray(spec.observation_low), np.asarray(spec.observation_high)
    probe = np.stack([low, high, (low + high) / 2]).astype(np.float32)
    actions = policy.batch(probe)
    if actions.shape != (3, spec.action_dim) or not np.all(np.isfinite(actions)):
        raise ExportError(f"{where}: the actor gives non-finite or misshapen actions {actions.shape} on probe observations")
    return Export(folder, spec, policy, manifest)
