"""The robots, one folder each: ``arrl/robots/<name>/`` holds everything that is one robot's.

A robot's folder (docs/robots.md) has

- ``params.py``: ``PARAMS``, its :class:`~arrl.model.params.RobotParams` (dimensions, masses,
  motors, joint limits, sticks, stances, hardware map), every value beside its source;
- ``robot.py``: ``ROBOT``, a :class:`RobotDefinition`: the parameter set with the settings of the
  controllers that drive it (the convex-MPC trot, the transitions, the bipedal base controller);
- ``theta/``: its shipped theta' files, each made by ``arrl gait-search --robot NAME``;
- ``transition.json`` (optional): a schedule found by ``arrl transition-search --robot NAME``.

``get_robot(name)`` loads one by its folder's name, or from any folder given by its path (a robot
outside the package). The shared machinery takes a parameter set and holds no robot's numbers;
where a caller gives none, it drives :data:`DEFAULT_ROBOT`. This module imports only the robots'
``params.py`` when it is imported, so every layer may read a parameter set from here.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from arrl.model.params import RobotParams
from arrl import limits

DEFAULT_ROBOT = "mini_cheetah"
# the transitions' schedules a robot may hold: "paper", the paper's hand-crafted kind (its
# `transition`), from a robot standing still; "fast", from motion (its `fast_transition`)
TRANSITIONS = ("paper", "fast")
HERE = Path(__file__).resolve().parent


def robot_names() -> tuple[str, ...]:
    """The robots that ship with the package (the folders beside this module)."""
    return tuple(sorted(p.name for p in HERE.iterdir() if (p / "params.py").is_file()))


@dataclass(frozen=True)
class RobotDefinition:
    """One robot: its parameter set and its controllers' settings (``robot.py`` of its folder).

    The settings are the configs of the layers above the model (a
    :class:`~arrl.controllers.mpc.locomotion.LocomotionConfig`, a
    :class:`~arrl.modes.transition.TransitionConfig`, a
    :class:`~arrl.controllers.base_controller.BaseControllerConfig`); a robot gives each one with
    the values that make that layer work on it, found by the project's own tools.
    """

    params: RobotParams
    locomotion: Any  # LocomotionConfig of the convex-MPC quadruped mode
    transition: Any  # TransitionConfig of both transitions
    controller: Any  # BaseControllerConfig of pi_theta' (stance, front legs, PD gains)
    # forward command per four-legged gait it was measured to track (`arrl quad-envelope`); None:
    # arrl.limits.QUAD_GAIT_VX, the Mini Cheetah's
    gait_vx: dict | None = None
    # the transitions' schedule from motion (TRANSITIONS' "fast": up straight from the trot, down
    # straight from walking), found by `arrl transition-search --start motion`; None: it has none
    fast_transition: Any = None
    folder: Path | None = None  # set by get_robot

    @property
    def name(self) -> str:
        return self.params.name

    def transition_named(self, name: str):
        """Its TransitionConfig of a name of TRANSITIONS (ValueError where it has none)."""
        if name == "paper":
            return self.transition
        if name == "fast":
            if self.fast_transition is None:
                raise ValueError(f"the {self.name} has no fast transition schedule (robot.py's fast_transition; "
                                 "arrl transition-search --start motion makes one)")
            return self.fast_transition
        raise ValueError(f"transition must be one of {', '.join(TRANSITIONS)}, got {name!r}")

    def gait_limit(self, gait: str):
        """The forward command a four-legged gait takes on this robot (an arrl.limits.Limit)."""
        return (self.gait_vx or limits.QUAD_GAIT_VX)[gait]

    @property
    def theta_dir(self) -> Path:
        """Its shipped theta' files (``arrl gait-search --robot NAME`` made each one)."""
        return self.folder / "theta"


def _folder(robot: str) -> tuple[str, Path]:
    """(package name, folder) of a robot given by name or by a folder's path."""
    if not isinstance(robot, str) or not robot:
        raise ValueError(f"a robot is a name ({', '.join(robot_names())}) or a folder's path, got {robot!r}")
    if robot in robot_names():
        return f"arrl.robots.{robot}", HERE / robot
    path = Path(robot).expanduser()
    if (path / "params.py").is_file():
        path = path.resolve()
        return f"arrl_robot_{hashlib.sha1(str(path).encode()).hexdigest()[:12]}", path  # one name per folder
    raise ValueError(f"unknown robot {robot!r}: choose from {', '.join(robot_names())}, "
                     f"or give the path of a robot's folder (docs/robots.md)")


def _module(robot: str, module: str):
    package, folder = _folder(robot)
    if package not in sys.modules and not package.startswith("arrl."):
        spec = importlib.util.spec_from_file_location(package, folder / "__init__.py",
                                                      submodule_search_locations=[str(folder)])
        pkg = importlib.util.module_from_spec(spec)
        sys.modules[package] = pkg
        if (folder / "__init__.py").is_file():
            spec.loader.exec_module(pkg)
    return importlib.import_module(f"{package}.{module}")


_LOADED: dict[str, str] = {}  # a loaded robot's name -> how it was given (a name or a folder's path)


@lru_cache(maxsize=None)
def robot_params(robot: str = DEFAULT_ROBOT) -> RobotParams:
    """The parameter set of a robot (a name of :func:`robot_names`, or a folder's path)."""
    params = _module(robot, "params").PARAMS
    if not isinstance(params, RobotParams):
        raise ValueError(f"robot {robot!r}: params.py must define PARAMS, a RobotParams")
    if _LOADED.setdefault(params.name, robot) != robot and robot_params(_LOADED[params.name]) != params:
        raise ValueError(f"robot {robot!r} is named {params.name!r}, as {_LOADED[params.name]!r} is: give it a name of its own")
    return params


def robot_sources(robot: str = DEFAULT_ROBOT) -> dict[str, str]:
    """Where the figures of a robot's model summary come from (``SOURCES`` of its ``params.py``)."""
    return dict(getattr(_module(robot, "params"), "SOURCES", {}))


def robot_id(params: RobotParams) -> str:
    """How the robot whose (possibly perturbed) parameter set ``params`` is was given: its name, or
    its folder's path."""
    return _LOADED.get(params.name, params.name)


def definition_of(params: RobotParams) -> "RobotDefinition":
    """The definition of the robot whose (possibly perturbed) parameter set ``params`` is."""
    return get_robot(robot_id(params))


def same_robot(a: str, b: str) -> bool:
    """Whether two robot references (names or folders' paths) are one robot."""
    return a == b or robot_params(a).name == robot_params(b).name


def check_robot(given: str | None, recorded: str, what: str) -> None:
    """ValueError (one line) unless the robot ``given`` (None: whichever) is ``recorded``, the one
    that ``what`` (a run, an export, a theta' file) was made on."""
    if given is not None and not same_robot(given, recorded):
        raise ValueError(f"{what} was made on the {robot_params(recorded).name}, not the "
                         f"{robot_params(given).name}: it runs only on the robot it was made on")


@lru_cache(maxsize=None)
def get_robot(robot: str = DEFAULT_ROBOT) -> RobotDefinition:
    """A robot's definition (a name of :func:`robot_names`, or a folder's path)."""
    robot_params(robot)  # registers its name
    definition = _module(robot, "robot").ROBOT
    if not isinstance(definition, RobotDefinition):
        raise ValueError(f"robot {robot!r}: robot.py must define ROBOT, a RobotDefinition")
    return dataclasses.replace(definition, folder=_folder(robot)[1])


DEFAULT_PARAMS = robot_params(DEFAULT_ROBOT)  # the machinery's robot where a caller names none
