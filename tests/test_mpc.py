"""Convex MPC parts: leg kinematics, the rigid-body model, the QP, gaits, swing curves, the controller."""


import mujoco
import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from arrl.controllers.mpc.gait import STAND, TROT, Gait
from arrl.controllers.mpc.legs import LegKinematics
from arrl.controllers.mpc.locomotion import ConvexMPCLocomotion, LocomotionConfig
from arrl.controllers.mpc.qp import ConvexMPC, MPCConfig
from arrl.controllers.mpc.srb import GRAVITY, SingleRigidBody, euler_zyx, skew
from arrl.controllers.mpc.swing import raibert_footholds, swing_point
from arrl.model.kinematics import leg_fk
from arrl.model.params import LEG_NAMES
from arrl.model.poses import quadruped_stance

HORIZON = 10
DT = 0.026


@pytest.fixture(scope="module")
def stance():
    return quadruped_stance()


@pytest.fixture(scope="module")
def body(stance):
    from arrl.sim.simulator import Simulator

    return SingleRigidBody.from_model(Simulator().model, stance.q)


def _random_q(rng, stance):
    return (stance.q + rng.uniform(-0.4, 0.4, 12)).reshape(4, 3)


# --- legs ----------------------------------------------------------------------------------
def test_leg_kinematics_match_the_model(sim, stance):
    rng = np.random.default_rng(1)
    legs = LegKinematics()
    q = _random_q(rng, stance)
    sim.reset(q.ravel(), stance.base_pos, stance.base_quat)
    feet, jac = legs.foot_positions(q), legs.jacobians(q)
    for i, leg in enumerate(LEG_NAMES):
        assert np.allclose(feet[i], leg_fk(leg, q[i]), atol=1e-12)
        site = sim.model.site(f"{leg}_foot").id
        assert np.allclose(feet[i] + stance.base_pos, sim.data.site_xpos[site], atol=1e-12)
        jac_site = np.zeros((3, sim.model.nv))
        mujoco.mj_jacSite(sim.model, sim.data, jac_site, None, site)
        assert np.allclose(jac[i], jac_site[:, 6 + 3 * i: 9 + 3 * i], atol=1e-12)


def test_leg_inverse_kinematics_round_trips(stance):
    rng = np.random.default_rng(2)
    legs = LegKinematics()
    for _ in range(20):
        q = _random_q(rng, stance)
        assert np.allclose(legs.inverse(legs.foot_positions(q)), q, atol=1e-9)


# --- single rigid body ----------------------------------------------------------------------
def test_euler_zyx_matches_scipy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-1.2, 1.2, 3)
        rot = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        assert np.allclose(euler_zyx(rot), [roll, pitch, yaw], atol=1e-12)


def test_body_mass_and_inertias_come_from_the_model(sim, stance, body):
    composite = SingleRigidBody.from_model(sim.model, stance.q, inertia="composite")
    assert body.mass == pytest.approx(float(sim.model.body_subtreemass[sim.model.body("trunk").id]))
    for inertia in (body.inertia, composite.inertia):
        assert np.allclose(inertia, inertia.T) and np.all(np.linalg.eigvalsh(inertia) > 0)
    # legs that do not roll with the torso: the pinned-feet roll inertia is far below the locked one
    assert body.inertia[0, 0] < 0.5 * composite.inertia[0, 0]
    assert body.inertia[1, 1] == pytest.approx(composite.inertia[1, 1], rel=0.1)
    with pytest.raises(ValueError):
        SingleRigidBody.from_model(sim.model, stance.q, inertia="guess")


@pytest.mark.parametrize("axis", [0, 1])
def test_body_inertia_predicts_the_torso_response_in_mujoco(sim, stance, body, axis):
    """Foot forces through the stance law turn the simulated torso as the MPC's model says."""
    sim.reset(stance.q, stance.base_pos, stance.base_quat)
    legs = LegKinematics()
    forces = np.tile([0.0, 0.0, body.mass * GRAVITY / 4], (4, 1))
    probe = np.array([-1.0, 1.0, -1.0, 1.0]) if axis == 0 else np.array([-1.0, -1.0, 1.0, 1.0])
    forces[:, 2] += 3.0 * probe
    ticks = 10
    state = sim.state()
    omega0 = state.omega_world.copy()
    for _ in range(ticks):
        state = sim.state()
        q = state.q.reshape(4, 3)
        tau = np.einsum("lij,li->lj", legs.jacobians(q), -forces @ state.base_rot) + sim.data.qfrc_bias[6:].reshape(4, 3)
        sim.command(state.q, 0.0, tau.ravel(), kp=0.0, kd=0.0)
        sim.step(1)
    com = state.base_pos + state.base_rot @ body.com_offset
    contact = state.foot_pos - com - [0.0, 0.0, sim.params.foot_radius]
    torque = np.cross(contact, forces).sum(axis=0)
    predicted = np.linalg.solve(body.inertia, torque) * ticks * sim.dt
    measured = sim.state().omega_world - omega0
    assert measured[axis] == pytest.approx(predicted[axis], rel=0.2)


def test_discretisation_is_the_exact_zero_order_hold(body):
    yaw = np.array([0.3])
    feet = np.array([[[0.2, -0.1, -0.28], [0.2, 0.1, -0.28], [-0.2, -0.1, -0.28], [-0.2, 0.1, -0.28]]])
    dyn = body.discretise(yaw, feet, DT)
    rz = Rotation.from_euler("z", 0.3).as_matrix()
    a = np.zeros((12, 12))
    a[0:3, 6:9], a[3:6, 9:12] = rz.T, np.eye(3)
    b = np.zeros((12, 12))
    inertia_world_inv = rz @ np.linalg.inv(body.inertia) @ rz.T
    for leg in range(4):
        b[6:9, 3 * leg: 3 * leg + 3] = inertia_world_inv @ skew(feet[0, leg])
        b[9:12, 3 * leg: 3 * leg + 3] = np.eye(3) / body.mass
    augmented = np.zeros((24, 24))
    augmented[:12, :12], augmented[:12, 12:] = a, b
    exact = scipy.linalg.expm(augmented * DT)
    b_d = exact[:12, 12:]
    assert np.allclose(exact[0:3, 6:9], dyn.theta_omega[0])
    for leg in range(4):
        cols = slice(3 * leg, 3 * leg + 3)
        assert np.allclose(b_d[6:9, cols], dyn.omega_force[0, leg])
        assert np.allclose(b_d[0:3, cols], dyn.theta_force[0, leg])
        assert np.allclose(b_d[9:12, cols], dyn.vel_force * np.eye(3))
        assert np.allclose(b_d[3:6, cols], dyn.pos_force * np.eye(3))


# --- the QP -------------------------------------------------------------------------------------
def _standing_problem(body, stance):
    feet = LegKinematics().foot_positions(stance.q.reshape(4, 3)) - body.com_offset
    x0 = np.zeros(12)
    x0[5] = 0.28
    return x0, np.tile(x0, (HORIZON, 1)), np.zeros(HORIZON), np.tile(feet, (HORIZON, 1, 1))


def test_mpc_holds_a_standing_robot_with_its_weight(body, stance):
    x0, x_ref, yaw, feet = _standing_problem(body, stance)
    solution = ConvexMPC(body, DT, MPCConfig(eps_abs=1e-6, eps_rel=1e-6)).solve(
        x0, x_ref, yaw, feet, np.ones((HORIZON, 4), bool))
    assert solution.status == "solved"
    assert solution.forces[:, 2].sum() == pytest.approx(body.mass * GRAVITY, rel=1e-3)
    assert np.allclose(np.cross(feet[0], solution.forces).sum(axis=0), 0.0, atol=1e-2)
    assert np.allclose(solution.states, x_ref, atol=2e-3)  # the equal-share force prior costs a hair of drift


def test_mpc_obeys_friction_force_bounds_and_swing(body, stance):
    config = MPCConfig()
    x0, x_ref, yaw, feet = _standing_problem(body, stance)
    x_ref[:, 5] += 0.2  # far above: wants more than the legs may push
    x_ref[:, 9] = 2.0  # and a fast sideways-forward run
    x_ref[:, 10] = -1.0
    contact = np.tile(TROT.contact(0.1), (HORIZON, 1))
    solution = ConvexMPC(body, DT, config).solve(x0, x_ref, yaw, feet, contact)
    f = solution.forces
    tol = 1e-2 * config.f_max
    assert np.all(f[:, 2] <= config.f_max + tol) and np.all(f[:, 2] >= -tol)
    assert np.all(np.abs(f[:, :2]) <= config.mu * f[:, 2:3] + tol)
    assert np.allclose(f[~contact[0]], 0.0, atol=tol)
    assert f[contact[0], 2].max() > 0.9 * config.f_max  # the bound is what limits it


def test_mpc_plan_follows_its_own_dynamics(body, stance):
    x0, x_ref, yaw, feet = _standing_problem(body, stance)
    x_ref[:, 9] = 0.5
    x_ref[:, 8] = 0.5
    yaw = 0.5 * DT * np.arange(1, HORIZON + 1)
    mpc = ConvexMPC(body, DT, MPCConfig(eps_abs=1e-7, eps_rel=1e-7, max_iter=20000))
    solution = mpc.solve(x0, x_ref, yaw, feet, np.ones((HORIZON, 4), bool))
    u0 = solution.forces
    dyn = body.discretise(yaw, feet, DT)
    x1 = x0.copy()
    x1[0:3] += dyn.theta_omega[0] @ x0[6:9] + sum(dyn.theta_force[0, i] @ u0[i] for i in range(4))
    x1[3:6] += DT * x0[9:12] + dyn.pos_force * u0.sum(axis=0)
    x1[6:9] += sum(dyn.omega_force[0, i] @ u0[i] for i in range(4))
    x1[9:12] += dyn.vel_force * u0.sum(axis=0)
    x1 += dyn.gravity
    assert np.allclose(solution.states[0], x1, atol=1e-6)


def test_warm_start_saves_iterations(body, stance):
    x0, x_ref, yaw, feet = _standing_problem(body, stance)
    x_ref[:, 9] = 0.3
    contact = np.ones((HORIZON, 4), bool)
    mpc = ConvexMPC(body, DT)
    cold = mpc.solve(x0, x_ref, yaw, feet, contact).iterations
    warm = mpc.solve(x0, x_ref, yaw, feet, contact).iterations
    assert warm < cold


@pytest.mark.parametrize("bad", [dict(horizon=0), dict(mu=0.0), dict(state_weights=(1.0,) * 11), dict(force_weight=0.0)])
def test_mpc_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        MPCConfig(**bad)


# --- gaits and swing ----------------------------------------------------------------------------
def test_trot_moves_diagonal_pairs_half_a_period_apart():
    phases = np.linspace(0.01, 0.99, 50)
    contact = TROT.contact(phases)
    assert np.all(contact.sum(axis=1) == 2)
    assert np.array_equal(contact[:, 0], contact[:, 3]) and np.array_equal(contact[:, 1], contact[:, 2])
    assert np.all(contact[:, 0] != contact[:, 1])
    assert np.all(STAND.contact(phases)) and np.all(STAND.swing_progress(phases) == 0)
    progress = TROT.swing_progress(phases)
    assert np.all((progress >= 0) & (progress < 1)) and np.all(progress[contact] == 0)
    assert np.allclose(TROT.boundaries(), [0.0, 0.5])
    with pytest.raises(ValueError):
        Gait("bad", (0, 0, 0, 0), duty=0.0)


def test_swing_curve_lifts_off_and_lands_at_rest():
    start = np.array([[0.0, 0.0, 0.02]] * 4)
    end = start + [0.1, -0.05, 0.0]
    height, duration = 0.07, 0.13
    pos0, vel0 = swing_point(start, end, np.zeros(4), height, duration)
    pos1, vel1 = swing_point(start, end, np.ones(4), height, duration)
    mid, _ = swing_point(start, end, np.full(4, 0.5), height, duration)
    assert np.allclose(pos0, start) and np.allclose(pos1, end)
    assert np.allclose(vel0, 0.0) and np.allclose(vel1, 0.0)
    assert np.allclose(mid[:, 2], start[:, 2] + height)
    s, ds = np.full(4, 0.3), 1e-6  # the velocity is the time derivative of the curve
    a, _ = swing_point(start, end, s - ds, height, duration)
    b, vel = swing_point(start, end, s + ds, height, duration)
    assert np.allclose((b - a) / (2 * ds) / duration, vel, atol=1e-5)


def test_raibert_footholds():
    nominal = LegKinematics().nominal_feet_xy
    base = np.array([1.0, 2.0, 0.3])
    common = dict(nominal_xy=nominal, time_to_touchdown=np.full(4, 0.1), stance_time=0.13, height=0.3,
                  capture_gain=1.0, ground_z=0.0175)
    still = raibert_footholds(base, 0.0, np.zeros(2), np.zeros(2), 0.0, **common)
    assert np.allclose(still[:, :2], base[:2] + nominal) and np.allclose(still[:, 2], 0.0175)
    v = np.array([0.5, 0.0])
    on_track = raibert_footholds(base, 0.0, v, v, 0.0, **common)
    assert np.allclose(on_track[:, :2] - still[:, :2], v * (0.1 + 0.13 / 2))
    too_fast = raibert_footholds(base, 0.0, v + [0.2, 0.0], v, 0.0, **common)
    assert np.all(too_fast[:, 0] > on_track[:, 0] + 0.2 * np.sqrt(0.3 / GRAVITY) * 0.99)
    turned = raibert_footholds(base, np.pi / 2, np.zeros(2), np.zeros(2), 0.0, **common)
    assert np.allclose(turned[:, :2] - base[:2], nominal @ np.array([[0.0, 1.0], [-1.0, 0.0]]))


# --- the controller -------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [dict(ticks_per_mpc=0), dict(gait_period_steps=5), dict(leg_update_ticks=0),
                                 dict(body_height=0.6), dict(swing_kp=(1.0, 2.0)), dict(max_acceleration=0.0)])
def test_locomotion_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        LocomotionConfig(**bad)


def _trot_states(seconds: float) -> np.ndarray:
    from arrl.sim.simulator import Simulator

    sim = Simulator()
    pose = quadruped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    controller = ConvexMPCLocomotion(sim)
    controller.set_command(0.4, 0.1, 0.2)
    controller.step(sim.ticks(seconds))
    return np.concatenate([sim.data.qpos, sim.data.qvel])


def test_controller_is_deterministic():
    assert np.array_equal(_trot_states(0.6), _trot_states(0.6))


def test_command_is_ramped_and_validated(sim, stance):
    sim.reset(stance.q, stance.base_pos, stance.base_quat)
    controller = ConvexMPCLocomotion(sim)
    assert controller.gait_name == "stand"
    controller.set_command(1.0, 0.0, 1.0)
    controller.step(sim.ticks(0.26))
    cfg = controller.config
    assert controller.gait_name == "trot"
    assert controller.ramped_command[0] == pytest.approx(cfg.max_acceleration * 0.26, abs=0.03)
    assert controller.ramped_command[2] == pytest.approx(cfg.max_yaw_acceleration * 0.26, abs=0.06)
    with pytest.raises(ValueError):
        controller.set_command(np.nan)
