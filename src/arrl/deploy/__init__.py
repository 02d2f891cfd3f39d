"""Deployment runtime: an exported policy on a robot, with numpy and onnxruntime only.

- :mod:`arrl.deploy.spec`, :mod:`arrl.deploy.bundle`: the export folder (``arrl export``) and its checks;
- :mod:`arrl.deploy.controller`: the walking mode (:mod:`arrl.modes.walk`: pi_theta' + residual,
  direct or progressive, :mod:`arrl.modes.progressive`) inside the safety stops and the command
  limits, one step at a time, on the :class:`~arrl.model.interface.Robot` interface;
- :mod:`arrl.deploy.loop`: the 50 Hz loop on the simulator or in real time;
- :mod:`arrl.deploy.sim` (MuJoCo) and :mod:`arrl.deploy.lcm_bridge` (MIT Cheetah-Software's LCM
  messages): the two robots, imported on demand.

Importing this package imports neither torch nor stable-baselines3 (tested).
"""

from arrl.deploy.bundle import Export, ExportError, OnnxPolicy, load_export
from arrl.deploy.controller import DeployController, SafetyConfig, StepInfo
from arrl.modes.progressive import DeploymentSchedule, ProgressiveConfig
from arrl.model.interface import CommandLimits, LegCommand, Robot, RobotReading
from arrl.deploy.spec import DeploySpec

__all__ = [
    "CommandLimits", "DeployController", "DeploySpec", "DeploymentSchedule", "Export", "ExportError", "LegCommand",
    "OnnxPolicy", "ProgressiveConfig", "Robot", "RobotReading", "SafetyConfig", "StepInfo", "load_export",
]
