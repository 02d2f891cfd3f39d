"""Episodes of the base controller pi_theta' alone (zero residual), and the theta' parameter file.

Parameter file (JSON), as ``arrl gait-search`` writes it and ``arrl rollout --params`` reads it::

    {"gait": "sine",
     "theta": {"A_over_omega": 0.48, "omega": 13.5, "Kpp": 0.02, "Kdp": 0.002,
               "Kpy": 0.0, "Kdy": 0.0, "dx": 0.046},
     ...}

``gait`` is one of line, sine, rose, triangle (or none); ``theta`` names every entry of
:data:`~arrl.controllers.base_controller.THETA_NAMES` once, within the gait's ranges. Other
top-level keys (how the file was made, its rollout figures) are kept for people and ignored.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from arrl.controllers.base_controller import DEFAULT_THETA_RANGES, as_theta, mid_theta, random_theta, theta_dict
from arrl.controllers.gaits import check_gait
from arrl.robots import DEFAULT_ROBOT, robot_params
from arrl.envs.bipedal import BipedalWalkEnv
from arrl.envs.episodes import run_episode, summarise
from arrl.sim.render import FrameClock, Renderer, VideoWriter


def read_params(path: str | Path) -> tuple[str | None, np.ndarray]:
    """(gait, theta', the name of its ranges) from a parameter file; ValueError naming the file and the problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"params file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read params file {str(path)!r}: {error}") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"params file {str(path)!r} is not JSON: {error}") from None
    if not isinstance(data, dict) or "gait" not in data or not isinstance(data.get("theta"), dict):
        raise ValueError(f"params file {str(path)!r} must be an object with 'gait' and a 'theta' object")
    try:
        gait = check_gait(data["gait"])
        ranges = data.get("gait_ranges", DEFAULT_THETA_RANGES)
        return gait, as_theta(data["theta"], gait, ranges), ranges
    except (TypeError, ValueError) as error:
        raise ValueError(f"params file {str(path)!r}: {error}") from None


def params_robot(path: str | Path) -> str:
    """The robot a parameter file's theta' was found on (files from before robots were named: the
    default robot)."""
    robot = json.loads(Path(path).read_text()).get("robot", DEFAULT_ROBOT)
    if not isinstance(robot, str):
        raise ValueError(f"params file {str(path)!r}: robot must be a string, got {robot!r}")
    return robot


def read_params_file(path: str | Path):
    """(gait, theta') of :func:`read_params`."""
    gait, theta, _ = read_params(path)
    return gait, theta


def write_params_file(path: str | Path, gait: str | None, theta, gait_ranges: str = DEFAULT_THETA_RANGES,
                      robot: str = DEFAULT_ROBOT, **extra) -> Path:
    """Write a parameter file; ``extra`` keys (e.g. the command, the figures) go beside gait and theta.
    ``gait_ranges`` (the ranges theta' was searched in) is written where it is not the paper's;
    ``robot`` (the robot it was found on) always."""
    path = Path(path)
    named = {} if gait_ranges == DEFAULT_THETA_RANGES else {"gait_ranges": gait_ranges}
    body = {"gait": gait or "none", "theta": theta_dict(as_theta(theta, gait, gait_ranges)),
            "robot": robot_params(robot).name, **named, **extra}
    path.write_text(json.dumps(body, indent=2) + "\n")
    return path


@dataclass(frozen=True)
class RolloutConfig:
    """Options of ``arrl rollout``."""

    gait: str | None = "sine"  # gait of the base controller
    theta: tuple[float, ...] | None = None  # theta' (THETA_NAMES order); None: the middle of its ranges
    random_theta: bool = False  # draw theta' uniformly in its ranges from the seed instead
    episodes: int = 5  # episodes, reset seeds seed, seed + 1, ...
    seed: int = 0
    settle_sweep: bool = False  # instead: one episode per settle tick count of the env's reset range
    # std of a Gaussian RL action added to pi_theta' (action units, clipped to [-1, 1]): how much
    # exploration noise the gait survives; 0: the base controller alone
    action_noise: float = 0.0
    # its kind, each with that std: "gaussian" (white, TD3's), "ou" (Ornstein-Uhlenbeck, SB3's, correlated
    # over ou_seconds: one slow push of the residual rather than a jitter), "uniform" (in [-std sqrt 3,
    # std sqrt 3]; std 0.577 is SB3's warm-up, uniform in the action box); each episode starts it afresh
    action_noise_kind: str = "gaussian"
    ou_seconds: float = 0.2  # s, correlation time of the "ou" noise
    video: str | None = None  # MP4 of the first episode, or None
    env_kwargs: dict = field(default_factory=dict)  # further BipedalWalkEnv arguments

    def __post_init__(self):
        object.__setattr__(self, "gait", check_gait(self.gait))
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if not self.action_noise >= 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")
        if self.action_noise_kind not in NOISE_KINDS:
            raise ValueError(f"action_noise_kind must be one of {', '.join(NOISE_KINDS)}, got {self.action_noise_kind!r}")
        if not self.ou_seconds > 0:
            raise ValueError(f"ou_seconds must be > 0, got {self.ou_seconds}")
        if self.theta is not None:
            if self.random_theta:
                raise ValueError("give theta or random_theta, not both")
            as_theta(self.theta, self.gait, self.gait_ranges)

    @property
    def gait_ranges(self) -> str:
        return self.env_kwargs.get("gait_ranges", DEFAULT_THETA_RANGES)

    def resolved_theta(self) -> np.ndarray:
        if self.random_theta:
            return random_theta(self.gait, np.random.default_rng(self.seed), self.gait_ranges)
        if self.theta is not None:
            return as_theta(self.theta, self.gait, self.gait_ranges)
        return mid_theta(self.gait, self.gait_ranges)


NOISE_KINDS = ("gaussian", "ou", "uniform")


def _action_noise(config: RolloutConfig, env) -> "_ActionNoise":
    return _ActionNoise(config.action_noise_kind, config.action_noise, env.action_space.shape[0],
                        env.ticks_per_step * env.sim.dt, config.ou_seconds, np.random.default_rng(config.seed))


class _ActionNoise:
    """One draw per step of the kind's noise with stationary std ``std``, from a seeded generator
    (SB3's action noises draw from NumPy's global one). ``reset`` starts an episode: the OU state
    back at 0."""

    def __init__(self, kind: str, std: float, n: int, dt: float, ou_seconds: float, rng: np.random.Generator):
        self.kind, self.std, self.n, self.rng = kind, std, n, rng
        # OU, x' = x - theta x dt + sigma sqrt(dt) N: stationary std sigma / sqrt(2 theta - theta^2 dt)
        self.theta, self.dt = 1.0 / ou_seconds, dt
        self.sigma = std * np.sqrt(2 * self.theta - self.theta**2 * dt)
        self.x = np.zeros(n)

    def reset(self) -> None:
        self.x = np.zeros(self.n)

    def __call__(self) -> np.ndarray:
        if self.kind == "uniform":
            half = self.std * np.sqrt(3.0)
            return self.rng.uniform(-half, half, self.n)
        if self.kind == "ou":
            self.x = self.x - self.theta * self.x * self.dt + self.sigma * np.sqrt(self.dt) * self.rng.standard_normal(self.n)
            return self.x
        return self.std * self.rng.standard_normal(self.n)


class _FirstEpisodeFilm:
    """Films the first episode at about 25 frames per simulated second."""

    def __init__(self, path: str, env):
        self.every = max(1, round(env.metadata["render_fps"] / 25))
        self._frames = FrameClock(self.every, start=self.every)  # in env steps, counted from 1
        self._renderer = Renderer(env.sim.model)
        self._writer = VideoWriter(path, fps=round(env.metadata["render_fps"] / self.every))

    def __call__(self, env, info) -> None:
        if self._frames.due(info["steps"]):
            self._writer.append(self._renderer.frame(env.sim.data))

    def close(self) -> None:
        self._writer.close()
        self._renderer.close()


class StrideMeter:
    """How much of the commanded stride a walk delivers, and what drags (an ``on_step`` hook).

    The gait's stance foot slides back dx in each half period T = pi / omega (the gaits' module
    docstring), so a walk without slip or drag covers dx omega / pi per second: ``delivered`` is the
    distance walked over that. A hind foot or stick on the floor while its leg swings drags:
    ``swing`` and ``stance`` give the fraction of steps each touches in each half of its leg's cycle
    (right leg: swing in the cycle's first half; the left lags by T), both hind legs pooled. Read
    at the end of each step, from what the sensors report."""

    def __init__(self):
        self.commanded = 0.0  # m
        self._touch = {"swing": np.zeros(2), "stance": np.zeros(2)}  # (foot, stick) steps touching
        self._steps = {"swing": 0, "stance": 0}

    def __call__(self, env, info) -> None:
        gait = env.walker.base.gait_generator
        if gait is None or gait.shape is None:
            return
        self.commanded += gait.shape.dx / gait.shape.half_period * env.ticks_per_step * env.sim.dt
        state = env.sensor_state
        right_swings = gait.tick_in_cycle < gait.cycle_ticks / 2
        for i, leg_swings in enumerate((right_swings, not right_swings)):  # RR, RL
            half = "swing" if leg_swings else "stance"
            self._steps[half] += 1
            self._touch[half] += (state.foot_contact[2 + i], state.stick_contact[i])

    def summary(self, distance: float) -> dict:
        """``distance``: m walked over the episodes measured."""
        def fractions(half):
            n = max(self._steps[half], 1)
            foot, stick = self._touch[half] / n
            return {"foot": float(foot), "stick": float(stick)}

        return {"commanded_distance": self.commanded, "distance": distance,
                "delivered": distance / self.commanded if self.commanded else None,  # None: no gait
                "swing": fractions("swing"), "stance": fractions("stance")}


def run_rollout(config: RolloutConfig = RolloutConfig()) -> dict:
    """Evaluate pi_theta' alone (zero residual) and summarise returns, distances, steps and reward terms."""
    theta = config.resolved_theta()
    env = BipedalWalkEnv(gait=config.gait, theta=tuple(theta), **config.env_kwargs)
    if config.settle_sweep:
        resets = [(config.seed, n) for n in env.settle_range]
    else:
        resets = [(config.seed + i, None) for i in range(config.episodes)]
    film = _FirstEpisodeFilm(config.video, env) if config.video else None
    stride = StrideMeter()
    try:
        noise = _action_noise(config, env) if config.action_noise else None
        episodes = []
        for i, (seed, settle) in enumerate(resets):
            policy = None
            if noise is not None:
                noise.reset()

                def policy(_obs):
                    return np.clip(noise(), -1.0, 1.0).astype(np.float32)

            filmed = film if (film and i == 0) else None

            def on_step(env, info, filmed=filmed):
                stride(env, info)
                if filmed:
                    filmed(env, info)

            episodes.append(run_episode(env, policy, seed, settle, on_step))
    finally:
        if film:
            film.close()
        env.close()
    return {
        "gait": config.gait or "none",
        "theta": theta_dict(theta),
        "seed": config.seed,
        "resets": "one per settle tick count" if config.settle_sweep else "seeds seed, seed + 1, ...",
        "profile": env.config.profile,
        "seconds_per_step": env.ticks_per_step * env.sim.dt,
        **summarise(episodes),
        "stride": stride.summary(sum(e["distance"] for e in episodes)),
        "video": config.video,
        "config": {k: v for k, v in asdict(config).items() if k != "theta"},
    }


__all__ = ["RolloutConfig", "run_rollout", "read_params", "read_params_file", "write_params_file"]
