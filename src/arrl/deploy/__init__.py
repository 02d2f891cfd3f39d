"""Deployment runtime: an exported policy on a robot, with numpy and onnxruntime only.

- :mod:`arrl.deploy.spec`, :mod:`arrl.deploy.bundle`: the export folder (``arrl export``) and its checks;
- :mod:`arrl.deploy.robot`: the :class:`Robot` interface, readings, leg commands and their limits;
- :mod:`arrl.deploy.progressive`: progressive deployment (paper eqs. 8-9) and the graceful stop;
- :mod:`arrl.deploy.controller`: pi_theta' + residual + schedule + safety stops, one step at a time;
- :mod:`arrl.deploy.loop`: the 50 Hz loop on the simulator or in real time;
- :mod:`arrl.deploy.sim` (MuJoCo) and :mod:`arrl.deploy.lcm_bridge` (MIT Cheetah-Software's LCM
  messages): the two robots, imported on demand.

Importing this package imports neither torch nor stable-baselines3 (tested).
"""

from arrl.deploy.bundle import Export, ExportError, OnnxPolicy, load_export
from arrl.deploy.controller import DeployController, SafetyConfig, StepInfo
from arrl.deploy.progressive import DeploymentSchedule, ProgressiveConfig
from arrl.deploy.robot import CommandLimits, LegCommand, Robot, RobotReading
from arrl.deploy.spec import DeploySpec

__all__ = [
    "CommandLimits", "DeployController", "DeploySpec", "DeploymentSchedule", "Export", "ExportError", "LegCommand",
    "OnnxPolicy", "ProgressiveConfig", "Robot", "RobotReading", "SafetyConfig", "StepInfo", "load_export",
]
