"""pi_theta': theta' ranges, the front-arm PD sign, bounded accumulation, PD-only hold, cycle-boundary updates."""

import numpy as np
import pytest

from arrl.controllers.base_controller import (
    FRONT_INDEX,
    GAITS,
    HIND_INDEX,
    THETA_NAMES,
    BaseController,
    BaseControllerConfig,
    as_theta,
    front_knee_from_hip,
    gait_shape,
    theta_bounds,
)
from arrl.model.attitude import matrix_from_rpy, rpy_rates, rpy_rates_scalar
from arrl.model.kinematics import leg_fk
from arrl.model.params import JOINT_NAMES
from arrl.model.poses import biped_stance
from arrl.model.interface import RobotState

FR_HIP, FL_HIP = JOINT_NAMES.index("FR_hip"), JOINT_NAMES.index("FL_hip")
FR_ABAD, FL_ABAD = JOINT_NAMES.index("FR_abad"), JOINT_NAMES.index("FL_abad")


def fake_state(pitch, yaw=0.0, omega=(0.0, 0.0, 0.0), q=None):
    """A RobotState at an attitude; only what the controller reads is meaningful."""
    pose = biped_stance()
    return RobotState(
        time=0.0, base_pos=np.zeros(3), base_quat=np.array([1.0, 0, 0, 0]), base_rot=np.eye(3),
        rpy=np.array([0.0, pitch, yaw]), base_vel=np.zeros(3), omega_world=np.array(omega, float),
        omega_body=np.zeros(3), q=pose.q.copy() if q is None else np.asarray(q, float), qd=np.zeros(12),
        tau=np.zeros(12), foot_pos=np.zeros((4, 3)), foot_contact=np.zeros(4, bool),
        stick_contact=np.zeros(2, bool), fallen=False, finite=True,
    )


def theta(kpp=0.0, kdp=0.0, kpy=0.0, kdy=0.0, rho=1.0, omega=10.0, dx=0.02):
    return np.array([rho, omega, kpp, kdp, kpy, kdy, dx])


def test_theta_names_bounds_and_amplitude():
    assert THETA_NAMES == ("A_over_omega", "omega", "Kpp", "Kdp", "Kpy", "Kdy", "dx")
    low, high = theta_bounds("sine")
    np.testing.assert_allclose(low, [0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(high, [3, 15, 0.1, 0.1, 0.1, 0.1, 0.05])
    low, high = theta_bounds("triangle")
    assert (low[0], high[0]) == (8, 11)
    assert set(GAITS) == {"line", "sine", "rose", "triangle"}
    # A = clip(rho * omega / 500, A_min, A_max)
    assert gait_shape("sine", theta(rho=1.0, omega=10.0)).amplitude == pytest.approx(0.02)
    assert gait_shape("sine", theta(rho=0.1, omega=1.0)).amplitude == pytest.approx(0.01)
    assert gait_shape("triangle", [10.0, 15.0, 0, 0, 0, 0, 0.01]).amplitude == pytest.approx(0.3)
    assert gait_shape("triangle", [8.0, 1.0, 0, 0, 0, 0, 0.01]).amplitude == pytest.approx(0.09)


def test_theta_is_validated():
    as_theta(dict(zip(THETA_NAMES, theta())), "sine")
    with pytest.raises(ValueError, match="missing"):
        as_theta({"omega": 1.0}, "sine")
    with pytest.raises(ValueError, match="unknown"):
        as_theta({**dict(zip(THETA_NAMES, theta())), "gain": 1.0}, "sine")
    with pytest.raises(ValueError, match="out of range"):
        as_theta(theta(kpp=0.5), "sine")
    with pytest.raises(ValueError, match="out of range"):
        as_theta(theta(rho=1.0), "triangle")  # Triangle's A/omega is in [8, 11]
    with pytest.raises(ValueError, match="7 finite numbers"):
        as_theta([1.0, 2.0], "sine")
    with pytest.raises(ValueError, match="unknown gait"):
        BaseController("hop")


def test_closed_form_attitude_rates_match_the_linear_solve():
    rng = np.random.default_rng(1)
    for _ in range(20):
        rpy, omega = rng.uniform(-1.4, 1.4, 3), rng.normal(size=3)
        np.testing.assert_allclose(rpy_rates_scalar(omega, rpy), rpy_rates(omega, rpy), atol=1e-12)


def test_increasing_a_front_hip_swings_the_arm_forward_in_the_world():
    """The joint-axis fact the PD sign rests on, at the bipedal posture."""
    pose = biped_stance()
    rot = matrix_from_rpy(0.0, pose.pitch, 0.0)
    q = np.array(pose.q[0:3])
    foot = rot @ leg_fk("FR", q)
    q[1] += 0.1
    assert (rot @ leg_fk("FR", q))[0] > foot[0] + 0.01


def test_arms_swing_backward_when_the_torso_leans_forward():
    controller = BaseController(None, theta(kpp=0.05))
    pitch_ref = biped_stance().pitch
    controller.reset(pitch_ref)
    rest = controller.stance_targets()
    leaning_forward = controller.step(fake_state(pitch_ref - 0.1), 10)  # nose down: pitch below the reference
    assert leaning_forward[0, FR_HIP] < rest[FR_HIP] and leaning_forward[0, FL_HIP] < rest[FL_HIP]
    assert leaning_forward[0, FR_HIP] == pytest.approx(rest[FR_HIP] - 0.05 * 0.1)
    controller.reset(pitch_ref)
    leaning_back = controller.step(fake_state(pitch_ref + 0.1), 10)
    assert leaning_back[0, FR_HIP] > rest[FR_HIP]


def test_pitch_rate_term_swings_the_arms_back_while_tipping_forward():
    controller = BaseController(None, theta(kdp=0.05))
    pitch_ref = biped_stance().pitch
    controller.reset(pitch_ref)
    # tipping forward: pitch decreasing, i.e. rotating about +y in the world (pitch is nose-up positive)
    omega = (0.0, 1.0, 0.0)
    assert rpy_rates(omega, [0.0, pitch_ref, 0.0])[1] < 0
    targets = controller.step(fake_state(pitch_ref, omega=omega), 10)
    assert targets[0, FR_HIP] == pytest.approx(controller.stance_targets()[FR_HIP] - 0.05)


def test_yaw_pd_drives_the_front_abductions_mirrored():
    controller = BaseController(None, theta(kpy=0.05))
    pitch_ref = biped_stance().pitch
    controller.reset(pitch_ref)
    targets = controller.step(fake_state(pitch_ref, yaw=0.2), 10)
    assert targets[0, FR_ABAD] == pytest.approx(-0.01)
    assert targets[0, FL_ABAD] == pytest.approx(+0.01)
    same_sign = BaseController(None, theta(kpy=0.05), BaseControllerConfig(abduction_mirrored=False))
    same_sign.reset(pitch_ref)
    targets = same_sign.step(fake_state(pitch_ref, yaw=0.2), 10)
    assert targets[0, FR_ABAD] == pytest.approx(targets[0, FL_ABAD]) == pytest.approx(-0.01)


def test_front_offset_leaks_and_stays_bounded_under_a_steady_error():
    pitch_ref = biped_stance().pitch
    leaky = BaseController(None, theta(kpp=0.01), BaseControllerConfig(front_leak=0.9, front_offset_limit=0.5))
    leaky.reset(pitch_ref)
    rest = leaky.stance_targets()[FR_HIP]
    for _ in range(300):
        targets = leaky.step(fake_state(pitch_ref - 0.2), 10)
    # a leaky sum of u = -0.002 per step settles at u / (1 - leak) = -0.02 instead of winding up
    assert targets[0, FR_HIP] - rest == pytest.approx(-0.002 / (1 - 0.9), rel=1e-6)
    plain = BaseController(None, theta(kpp=0.01), BaseControllerConfig(front_leak=1.0, front_offset_limit=0.5))
    plain.reset(pitch_ref)
    for _ in range(300):
        targets = plain.step(fake_state(pitch_ref - 0.2), 10)
    assert targets[0, FR_HIP] - rest == pytest.approx(-0.5)  # the bound holds the original's plain sum


def test_measured_reference_is_the_original_target_rule():
    pitch_ref = biped_stance().pitch
    controller = BaseController(None, theta(kpp=0.05), BaseControllerConfig(front_reference="measured"))
    controller.reset(pitch_ref)
    q = biped_stance().q.copy()
    q[FR_HIP] = q[FL_HIP] = -1.7  # drooped arms
    targets = controller.step(fake_state(pitch_ref - 0.1, q=q), 10)
    assert targets[0, FR_HIP] == pytest.approx(-1.7 - 0.005)


def test_front_knees_follow_the_front_hip_and_hind_abductions_hold_zero():
    assert front_knee_from_hip(-np.pi / 2) == pytest.approx(0.998, abs=1e-3)
    assert front_knee_from_hip(-2.4) == pytest.approx(1.7430 * -2.4 + 5.4759)
    # continuous at the break
    assert front_knee_from_hip(-2.3022 + 1e-9) == pytest.approx(front_knee_from_hip(-2.3022 - 1e-9), abs=1e-3)
    controller = BaseController("sine", theta(kpp=0.05))
    controller.reset(1.2)
    targets = controller.step(fake_state(1.0), 10)
    knees = [JOINT_NAMES.index("FR_knee"), JOINT_NAMES.index("FL_knee")]
    np.testing.assert_allclose(targets[:, knees], front_knee_from_hip(targets[:, [FR_HIP, FL_HIP]]))
    np.testing.assert_array_equal(targets[:, [JOINT_NAMES.index("RR_abad"), JOINT_NAMES.index("RL_abad")]], 0.0)


def test_targets_reaching_their_range_are_clipped_and_flagged():
    controller = BaseController(None, theta())
    controller.reset(1.2)
    targets = controller.step(fake_state(1.2), 10)
    assert not controller.limit_hit
    targets = controller.step(fake_state(1.2), 10, hind_offset=[0.0, 0.0, 2.0, 0.0])  # RR knee past its range
    assert controller.limit_hit
    assert targets[0, JOINT_NAMES.index("RR_knee")] == pytest.approx(BaseControllerConfig().target_range[8][1])
    with pytest.raises(ValueError, match="hard limits"):
        BaseController(None, None, BaseControllerConfig(target_range=((-3.0, 3.0),) * 12))


def test_pd_only_controller_holds_the_bipedal_stance(sim):
    pose = biped_stance()
    sim.reset(pose.q, pose.base_pos, pose.base_quat)
    sim.step(5)
    controller = BaseController(None, theta(kpp=0.02, kdp=0.002))
    state = sim.state()
    controller.reset(state.pitch)
    for _ in range(250):  # 5 s
        rows = controller.step(state, 10)
        sim.step_ctrl_sequence(sim.position_targets_to_ctrl(rows))
        state = sim.state()
    assert abs(state.pitch - controller.pitch_ref) < 0.05 and state.height > 0.5
    assert state.stick_contact.all() and not state.fallen
    np.testing.assert_allclose(rows[:, HIND_INDEX], np.tile(controller.stance_targets()[HIND_INDEX], (10, 1)))


def test_new_gains_act_at_once_and_the_gait_shape_at_the_next_cycle():
    controller = BaseController("sine", theta(kpp=0.0, omega=10.0))
    controller.reset(1.2)
    controller.step(fake_state(1.2), 10)
    controller.set_theta(theta(kpp=0.1, rho=2.0, omega=5.0, dx=0.03))
    targets = controller.step(fake_state(1.1), 10)
    assert targets[0, FR_HIP] == pytest.approx(controller.stance_targets()[FR_HIP] - 0.01)  # new Kpp already
    assert controller.shape.omega == 10.0  # the running cycle keeps its shape
    ticks_left = controller.gait_generator.cycle_ticks - controller.gait_generator.tick_in_cycle
    controller.step(fake_state(1.2), ticks_left)
    assert controller.shape.omega == 10.0
    controller.step(fake_state(1.2), 1)
    assert controller.shape == gait_shape("sine", theta(rho=2.0, omega=5.0, dx=0.03))
    controller.reset(1.2)
    assert controller.shape.omega == 5.0


def test_front_rows_are_constant_and_hind_rows_follow_the_gait():
    controller = BaseController("rose", theta(kpp=0.05, rho=2.0, omega=12.0, dx=0.04))
    controller.reset(1.2)
    targets = controller.step(fake_state(1.0), 10)
    assert np.ptp(targets[:, FRONT_INDEX], axis=0).max() == 0.0
    assert np.ptp(targets[:, HIND_INDEX], axis=0).max() > 0.0
