"""What a command may ask of the robot: the one table of bounds that the CLI states in ``--help``
and refuses beyond (exit code 2), and that the experiment configs and the export schema
(:mod:`arrl.deploy.spec`) check for library callers. Every command that takes seconds, episodes,
seeds or counts takes them in these bounds (docs/limits.md lists them).

Speeds, rates and pushes are what the convex-MPC trot was measured to follow or survive
(docs/limits.md); durations bound a run's wall time; image sizes stay inside the GL framebuffer.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limit:
    """A closed interval [low, high] in ``unit``; ``integer``: whole numbers only."""

    low: float
    high: float
    unit: str = ""
    integer: bool = False

    def check(self, name: str, value) -> None:
        """Raise ``ValueError`` naming ``name`` unless ``value`` lies in the interval."""
        import math

        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not self.low <= value <= self.high or (self.integer and value != int(value)):
            raise ValueError(f"{name} must be in {self}, got {value!r}")

    def __contains__(self, value: float) -> bool:
        return self.low <= value <= self.high

    def clip(self, value: float) -> float:
        """``value`` moved into the interval (an interactive command stepped past an end)."""
        return min(max(float(value), self.low), self.high)

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        low, high = (f"{int(self.low)}", f"{int(self.high)}") if self.integer else (f"{self.low:g}", f"{self.high:g}")
        return f"[{low}, {high}]{unit}"


TROT_VX = Limit(-1.0, 2.0, "m/s")  # forward command of the convex-MPC trot
# forward command per four-legged gait: the speeds tracked within 10 % for 6 s on the nominal robot
# (`arrl quad-envelope`, docs/results/gaits.md); the bound's backward commands are not tracked
QUAD_GAIT_VX = {
    **{gait: TROT_VX for gait in ("trot", "flying_trot", "pronk", "pace", "gallop", "walk")},
    "fast_trot": Limit(0.0, 3.7, "m/s"),  # the Mini Cheetah's hardware top speed: 10 of 10 seeds hold it 10 s
    "bound": Limit(0.0, 2.0, "m/s"),
}
# what a forward command of any four-legged gait may be (the option's bound); its gait's own range
# in QUAD_GAIT_VX, or the robot's, is checked next
QUAD_VX = Limit(min(v.low for v in QUAD_GAIT_VX.values()), max(v.high for v in QUAD_GAIT_VX.values()), "m/s")
TROT_VY = Limit(-0.8, 0.8, "m/s")  # lateral command
TROT_YAW_RATE = Limit(-2.5, 2.5, "rad/s")  # turning command
PUSH = Limit(0.0, 10.0, "N s")  # lateral impulse on the torso (20 N s topples the trot)
SIM_SECONDS = Limit(0.01, 600.0, "s")  # simulated time of one command (stand, trot, hold, walk)
PERTURBATION = Limit(0.0, 0.3, "rad")  # uniform +- on every initial joint angle
IMAGE_SIZE = Limit(16, 4096, "px", integer=True)  # width or height of a rendered image
SEED = Limit(0, 2**32 - 1, integer=True)  # numpy's seed range
# the first fresh episode of every evaluation (evaluate, deploy, deployment-table, sim2real): no
# training or evaluation seed of a run reaches it
FRESH_EPISODE_SEED = 12345
WALL_SECONDS = Limit(1.0, 86_400.0, "s")  # wall time of an interactive session
REALTIME_FACTOR = Limit(0.0, 100.0)  # simulated s per wall s of a live view (0: as fast as it runs)
EPISODES = Limit(1, 10_000, integer=True)  # episodes of an evaluation or rollout
ACTION_NOISE = Limit(0.0, 1.0)  # std of a Gaussian RL action (actions lie in [-1, 1])
SEARCH_BUDGET = Limit(1, 1_000_000, integer=True)  # candidates of a black-box search
SEARCH_SIGMA = Limit(1e-4, 1.0)  # first step in the unit cube of theta'
FALL_PENALTY = Limit(0.0, 1e6)  # fitness penalty of a fall
TRAIN_STEPS = Limit(1, 1_000_000_000, integer=True)  # env steps of a training run
TRAIN_ENVS = Limit(1, 64, integer=True)  # training envs (one subprocess each, unless env workers group them)
ENV_WORKERS = Limit(0, 64, integer=True)  # subprocesses the training envs are spread over (0: the trainer's own)
START_DELAY = Limit(0.0, 20.0, "s")  # progressive deployment: PD balance alone before A ramps (an episode is 20 s)
BACK_OFF = Limit(0.0, 0.01, "per tick")  # A / A_set lowered per 2 ms tick while the gate fails (0.01: 1 to 0 in 0.2 s)
RESIDUAL_SCALE = Limit(0.0, 1.0)  # weight of the policy in a' = scale * pi + pi_theta' (paper section III-C; 1: pure RL)
ACTION_GAIN = Limit(0.0, 3.2, "rad per unit action")  # a unit action moves a joint target at most about half a turn
POLICY_DT = Limit(0.002, 0.1, "s")  # control period (0.02: the paper's 50 Hz)
PHYSICS_DT = Limit(0.0001, 0.002, "s")  # leg-controller tick: the simulator's at most the original's 2 ms
DEPLOY_SECONDS = Limit(0.02, 600.0, "s")  # time limit of one deployment, then the graceful stop
STAND_SECONDS = Limit(0.0, 60.0, "s")  # the robot-side controller's interpolation to the hand-over stance
SWEEP_SEEDS = Limit(1, 1000, integer=True)  # trials per method of a sweep (seeds 0..K-1)
WORKERS = Limit(1, 1024, integer=True)  # trials run or evaluated at once
VIDEO_SECONDS = Limit(0.0, 600.0, "s")  # a run's closing video (0: none)
