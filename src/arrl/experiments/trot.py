"""Trot under convex MPC for a while and report how well the command was tracked (``arrl trot``).

The robot starts in the quadruped stance with its joints perturbed, stands for ``settle`` s
under the MPC, then trots at the commanded (ramped) velocity. Velocities are averaged over the
window after ``transient`` s of trotting; attitude extremes cover the whole trot. Roll and pitch
are the Z-Y-X angles of the torso (regular at any heading; the seed turns the robot anywhere), so
|pitch| is the same as the project's nose-up pitch for a level torso. An optional
lateral push (an impulse, N s, spread over ``push_duration``) hits the torso in the middle.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from arrl import limits
from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion, LocomotionConfig
from arrl.controllers.mpc.srb import euler_zyx
from arrl.sim.render import FrameClock, Renderer, VideoWriter
from arrl.robots import DEFAULT_ROBOT, get_robot, robot_params
from arrl.sim.profiles import get_profile
from arrl.sim.sim_robot import SimRobot
from arrl.sim.simulator import Simulator
from arrl.sim.stance import settle_in_stance
from arrl.controllers.mpc.gait import GAITS, gait_named

SAMPLE_SECONDS = 0.02  # the run is driven and sampled in chunks of this length


@dataclass(frozen=True)
class TrotConfig:
    """Options of ``arrl trot``. The seed draws the initial joint perturbation and heading."""

    gait: str = "trot"  # the moving gait (arrl.controllers.mpc.gait.GAITS)
    robot: str = DEFAULT_ROBOT  # a name of arrl/robots/, or a robot folder's path
    # (s after the command starts, gait): changes of gait in motion, each at its first safe phase
    gait_changes: tuple[tuple[float, str], ...] = ()
    vx: float = 0.5  # m/s, forward command (body frame)
    vy: float = 0.0  # m/s, lateral command, left positive
    yaw_rate: float = 0.0  # rad/s, turning command, counter-clockwise positive
    seconds: float = 10.0  # s of trotting after the settle
    seed: int = 0
    perturbation: float = 0.05  # rad, uniform +- on every initial joint angle
    random_heading: bool = True  # start facing a seeded random direction in [-pi, pi)
    settle: float = 0.5  # s standing under the MPC before the command starts
    transient: float = 2.0  # s of trotting left out of the velocity averages (ramp and settling)
    push: float = 0.0  # N s, lateral impulse on the torso (toward its left) in the middle of the trot
    push_duration: float = 0.1  # s over which the push is spread
    recovery_window: float = 2.0  # s at the end in which a pushed run must be back on track
    controller: LocomotionConfig | None = None  # None: the robot's
    # reality-gap profile the robot trots on (nominal, randomised:R, a fixed one of
    # arrl/sim/profiles.toml): the MPC reads its sensors and commands through its gains and latency;
    # the figures are the true state's
    profile: str = "nominal"
    video: str | None = None  # MP4 path; None: no video
    video_fps: int = 30

    def __post_init__(self):
        robot_params(self.robot)
        gait_named(self.gait)
        changes = tuple((float(t), str(g)) for t, g in self.gait_changes)
        object.__setattr__(self, "gait_changes", changes)
        for t, g in changes:
            gait_named(g)
            if not 0 <= t < self.seconds:
                raise ValueError(f"a gait change at {t} s lies outside the trot's [0, {self.seconds}) s")
        if not self.seconds > 0 or self.settle < 0 or self.transient < 0:
            raise ValueError("seconds must be positive, settle and transient non-negative")
        if self.transient >= self.seconds:
            raise ValueError(f"transient ({self.transient} s) must be shorter than seconds ({self.seconds} s)")
        if self.perturbation < 0 or self.push < 0 or not self.push_duration > 0:
            raise ValueError("perturbation and push must be >= 0, push_duration > 0")
        get_profile(self.profile)  # an unknown name fails here, with the valid ones listed
        robot = get_robot(self.robot)
        try:
            robot.gait_limit(self.gait).check(f"vx of the {self.gait} on the {robot.name}", self.vx)
        except ValueError as error:  # name the gaits that do take this speed
            others = [g for g in GAITS if g != self.gait and self.vx in robot.gait_limit(g)]
            raise ValueError(f"{error}{' (gaits that take it: ' + ', '.join(others) + ')' if others else ''}") from None
        for name, limit in (("vy", limits.TROT_VY), ("yaw_rate", limits.TROT_YAW_RATE), ("push", limits.PUSH),
                            ("seconds", limits.SIM_SECONDS)):
            limit.check(name, getattr(self, name))
        if self.recovery_window > self.seconds / 2:
            raise ValueError("recovery_window must be at most half the run")


def _start(sim: Simulator, config: TrotConfig) -> None:
    """On four legs, perturbed and (with ``random_heading``) turned by the seed; the MPC does the settling."""
    settle_in_stance(sim, "quadruped", np.random.default_rng(config.seed), config.perturbation, settle_s=0.0,
                     random_heading=config.random_heading)


def run_trot(config: TrotConfig = TrotConfig(), sim: Simulator | None = None) -> dict:
    """Stand, trot at the command for ``seconds``, and measure it (on ``config.profile``'s robot,
    drawn from the seed, unless a simulator is given)."""
    if sim is not None and config.profile != "nominal":
        raise ValueError("a given simulator runs as it is: leave the profile nominal, or give none")
    if config.profile == "nominal":
        sim = robot = sim or Simulator(robot_params(config.robot))
    else:
        robot = SimRobot(robot_params(config.robot), profile=config.profile)
        robot.new_episode(np.random.default_rng([config.seed, 1]))  # this run's robot, a stream of its own
        sim = robot.sim
    _start(sim, config)
    controller = ConvexMPCLocomotion(robot, config.controller, config.gait)
    chunk = sim.ticks(SAMPLE_SECONDS)
    wall = 0.0

    renderer = writer = None
    if config.video:
        renderer, writer = Renderer(sim.model), VideoWriter(Path(config.video), config.video_fps)
    frames = FrameClock(1.0 / config.video_fps)

    def advance(n_chunks: int, on_sample=None) -> bool:
        nonlocal wall
        for _ in range(n_chunks):
            start = time.perf_counter()
            controller.step(chunk)
            wall += time.perf_counter() - start
            sim.check_stable()
            state = sim.state()
            if on_sample:
                on_sample(state)
            if writer is not None and frames.due(sim.time):
                writer.append(renderer.frame(sim.data))
            if state.fallen or not state.finite:
                return False
        return True

    trunk = sim.model.body("trunk").id
    samples: list[tuple] = []
    push_chunks = int(round(config.push_duration / SAMPLE_SECONDS))
    push_at = int(round(config.seconds / 2 / SAMPLE_SECONDS))

    def record(state):
        roll, pitch, yaw = euler_zyx(state.base_rot)  # regular at every heading, unlike the Y-Z-X rpy
        c, s = np.cos(yaw), np.sin(yaw)
        v_heading = np.array([c * state.base_vel[0] + s * state.base_vel[1], -s * state.base_vel[0] + c * state.base_vel[1]])
        samples.append((state.time, *state.base_pos, *v_heading, state.omega_world[2], roll, pitch,
                        float(state.stick_contact.any())))

    try:
        upright = advance(int(round(config.settle / SAMPLE_SECONDS)))
        record(sim.state())
        controller.set_command(config.vx, config.vy, config.yaw_rate)
        n_chunks = int(round(config.seconds / SAMPLE_SECONDS))
        changes = {int(round(t / SAMPLE_SECONDS)): g for t, g in config.gait_changes}
        gaits = [(config.settle, config.gait)]  # (time, gait) as the controller switched
        for i in range(n_chunks):
            if not upright:
                break
            if i in changes:
                controller.set_gait(changes[i])
            if config.push > 0 and push_at <= i < push_at + push_chunks:
                left = sim.state().base_rot[:, 1]
                sim.data.xfrc_applied[trunk, :3] = config.push / config.push_duration * np.array([left[0], left[1], 0.0])
            else:
                sim.data.xfrc_applied[trunk, :3] = 0.0
            upright = advance(1, record)
            if controller.gait.name not in ("stand", gaits[-1][1]):
                gaits.append((sim.time, controller.gait.name))
    finally:
        sim.data.xfrc_applied[trunk, :3] = 0.0
        if writer is not None:
            writer.close()
            renderer.close()
    result = _summary(config, controller, np.array(samples), fell=not upright, wall=wall, sim_seconds=sim.time)
    result["gaits"] = [{"time": t, "gait": g} for t, g in gaits]
    return result


def _summary(config: TrotConfig, controller: ConvexMPCLocomotion, samples: np.ndarray, fell: bool, wall: float,
             sim_seconds: float) -> dict:
    t, pos, v_heading, yaw_rate = samples[:, 0], samples[:, 1:4], samples[:, 4:6], samples[:, 6]
    roll, pitch = samples[:, 7], samples[:, 8]
    command = np.array([config.vx, config.vy, config.yaw_rate])
    window = t >= config.settle + config.transient
    if not window.any():
        window = np.ones(len(t), bool)
    span = t[window][-1] - t[window][0] if window.sum() > 1 else np.nan
    errors = np.column_stack([v_heading, yaw_rate])[window] - command
    solve_ms = 1e3 * np.asarray(controller.solve_times)
    result = {
        "config": asdict(config),
        "fell": bool(fell),
        "trot_seconds": float(t[-1] - config.settle),
        "mean_velocity_body": v_heading[window].mean(axis=0).tolist(),  # heading frame: (forward, left)
        "mean_yaw_rate": float(yaw_rate[window].mean()),
        "mean_velocity_world": ((pos[window][-1, :2] - pos[window][0, :2]) / span).tolist(),
        "tracking_error_rms": {
            "vx": float(np.sqrt(np.mean(errors[:, 0] ** 2))),
            "vy": float(np.sqrt(np.mean(errors[:, 1] ** 2))),
            "yaw_rate": float(np.sqrt(np.mean(errors[:, 2] ** 2))),
        },
        "mean_height": float(pos[window, 2].mean()),
        "max_abs_roll": float(np.abs(roll).max()),
        "max_abs_pitch": float(np.abs(pitch).max()),
        "distance": float(np.linalg.norm(pos[-1, :2] - pos[0, :2])),
        "stick_contact_fraction": float(samples[:, 9].mean()),  # sticks must stay off the floor on four legs
        "mpc_solve_ms": {"median": float(np.median(solve_ms)), "p99": float(np.percentile(solve_ms, 99)),
                         "max": float(solve_ms.max())},
        "osqp_ms_median": float(1e3 * np.median(controller.osqp_times)),
        "osqp_iterations_mean": float(np.mean(controller.iterations)),
        "osqp_status": dict(controller.status_counts),
        "mpc_solves": len(solve_ms),
        "real_time_factor": float(sim_seconds / wall) if wall > 0 else float("nan"),
    }
    if config.push > 0:
        tail = t >= t[-1] - config.recovery_window
        tail_speed = v_heading[tail].mean(axis=0)
        result["push"] = {
            "impulse": config.push,
            "time": config.settle + config.seconds / 2,
            "max_abs_roll_after": float(np.abs(roll[t >= config.settle + config.seconds / 2]).max()),
            "tail_velocity_body": tail_speed.tolist(),
            "tail_max_abs_roll": float(np.abs(roll[tail]).max()),
            "tail_max_abs_pitch": float(np.abs(pitch[tail]).max()),
            "recovered": bool(not fell and abs(tail_speed[0] - config.vx) < 0.1 and abs(tail_speed[1] - config.vy) < 0.1
                              and np.abs(roll[tail]).max() < 0.15 and np.abs(pitch[tail]).max() < 0.15),
        }
    return result


def speed_envelope(gait: str, speeds, seconds: float = 6.0, seed: int = 0, tolerance: float = 0.1,
                   log=None, robot: str = DEFAULT_ROBOT) -> dict:
    """``gait`` commanded at each forward speed of ``speeds`` (m/s) for ``seconds`` on the nominal
    robot: whether it stayed up and tracked within ``tolerance`` (a fraction of the command, after
    the transient), with the MPC's solve times and the real-time factor. The envelope is the
    contiguous run of tracked speeds from the slowest outward, forward and backward."""
    rows = []
    for vx in speeds:
        result = run_trot(TrotConfig(gait=gait, robot=robot, vx=float(vx), seconds=seconds, seed=seed,
                                     transient=min(2.0, seconds / 2), recovery_window=min(2.0, seconds / 2)))
        measured = result["mean_velocity_body"][0]
        tracked = not result["fell"] and abs(measured - vx) <= tolerance * abs(vx)
        row = {"vx": float(vx), "measured_vx": measured, "fell": result["fell"], "tracked": bool(tracked),
               "mean_height": result["mean_height"], "max_abs_roll": result["max_abs_roll"],
               "max_abs_pitch": result["max_abs_pitch"], "solve_ms_median": result["mpc_solve_ms"]["median"],
               "solve_ms_p99": result["mpc_solve_ms"]["p99"], "real_time_factor": result["real_time_factor"]}
        rows.append(row)
        if log is not None:
            log(f"{gait} vx {vx:.2f}: {'fell' if row['fell'] else f'{measured:.3f} m/s'}"
                f"{'' if tracked else ' (not tracked)'}")
    forward = sorted((r for r in rows if r["vx"] > 0), key=lambda r: r["vx"])
    backward = sorted((r for r in rows if r["vx"] < 0), key=lambda r: -r["vx"])
    return {"gait": gait, "robot": robot_params(robot).name, "seconds": seconds, "seed": seed, "tolerance": tolerance, "rows": rows,
            "top_forward": _reach(forward), "top_backward": _reach(backward)}


def _reach(rows) -> float | None:
    """The last command of ``rows`` (ordered outward from 0) before the first one not tracked."""
    top = None
    for row in rows:
        if not row["tracked"]:
            break
        top = row["vx"]
    return top
