"""Reality-gap profiles: the data file, the draws, and the physical axes on the compiled model."""

import hashlib
import re
from dataclasses import dataclass, field, fields, replace

import mujoco
import numpy as np
import pytest

from arrl.model.builder import build_model
from arrl.model.params import JOINT_NAMES, LEG_NAMES
from arrl.model.poses import biped_stance, quadruped_stance
from arrl.robots import robot_params
from arrl.sim.profiles import (
    AXES,
    DEFAULT_FILE,
    DRAW_FIELDS,
    MODEL,
    N_JOINTS,
    OFFSET,
    PUSH,
    SENSORS,
    ModelPerturber,
    Profile,
    ProfileDraw,
    Range,
    axis,
    evaluation_profiles,
    get_profile,
    profile_names,
)
from arrl.sim.profiles.catalogue import _check_range
from arrl.sim.profiles.profile import _check_declarations
from arrl.sim.sim_robot import SimRobot
from arrl.sim.simulator import Simulator

N_BODIES = 13  # trunk + 12 leg links


def _concrete(name: str) -> str:
    return name.replace(":R", ":0.5")


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture
def perturber(model):
    p = ModelPerturber(model)
    yield p
    p.restore()


def _model_arrays(model) -> dict:
    return {a: getattr(model, a).copy() for a in dir(model)
            if not a.startswith("_") and isinstance(getattr(model, a, None), np.ndarray)}


# --- the file ------------------------------------------------------------------------------------
def test_every_name_in_the_file_loads_and_draws():
    names = profile_names()
    assert names[0] == "nominal" and "randomised:R" in names
    assert {"low_friction", "heavy_soft", "sensor_lag", "real_robot"} <= set(names)
    for name in names:
        profile = get_profile(_concrete(name))
        draw = profile.draw(np.random.default_rng(0), N_BODIES)
        assert draw.mass_scale.shape == (N_BODIES,) and np.all(draw.mass_scale > 0)
    evaluation = evaluation_profiles()
    assert len(evaluation) >= 3 and "real_robot" in evaluation
    assert all(e in names for e in evaluation) and "nominal" not in evaluation
    assert not any(e.startswith("randomised") for e in evaluation)
    assert DEFAULT_FILE.is_file()


def test_randomised_ranges_scale_with_R_and_friction_reaches_half():
    p1, p01 = get_profile("randomised:1"), get_profile("randomised:0.1")
    assert p01.R == 0.1 and p01.name == "randomised:0.1"
    for name in AXES:
        if name in ("ground_friction", "latency"):
            continue
        r1, r01 = getattr(p1, name), getattr(p01, name)
        assert np.allclose(r01.low, 0.1 * np.asarray(r1.low)) and np.allclose(r01.high, 0.1 * np.asarray(r1.high)), name
    assert p1.link_mass.low == (-1.0,) and p1.link_mass.high == (1.0,)  # factor 1 + U(-R, R)
    assert p1.joint_damping.high == (0.5,) and p1.joint_frictionloss.high == (1.0,)
    assert p1.ground_friction.low == p01.ground_friction.low == (0.5,)
    assert p1.ground_friction.high == (2.0,) and p01.ground_friction.high == pytest.approx((1.1,))
    assert p1.latency == p01.latency and (p1.latency.low, p1.latency.high) == ((0.0,), (2.0,))
    lat = [get_profile("randomised:0.1").draw(np.random.default_rng(s), N_BODIES).latency_steps for s in range(60)]
    assert set(lat) == {0, 1, 2}
    gf = [get_profile("randomised:0.1").draw(np.random.default_rng(s), N_BODIES).ground_friction for s in range(60)]
    assert 0.5 <= min(gf) < 0.6 and max(gf) <= 1.1


def test_the_floor_template_draws_the_randomised_floor_alone():
    floor = get_profile("floor:0.1")
    assert floor.ground_friction == get_profile("randomised:0.1").ground_friction
    draws = [floor.draw(np.random.default_rng(s), N_BODIES) for s in range(40)]
    assert all(0.5 <= d.ground_friction <= 1.1 for d in draws) and len({d.ground_friction for d in draws}) == 40
    assert not any(d.has_sensor_error or d.latency_steps or d.kp_scale != 1.0 for d in draws)
    assert all(np.all(d.mass_scale == 1.0) and d.contact_timeconst_scale == 1.0 for d in draws)


def test_fixed_profiles_hold_their_values():
    rng = np.random.default_rng(3)
    low = get_profile("low_friction").draw(rng, N_BODIES)
    assert low.ground_friction == 0.55 and np.all(low.mass_scale == 1.0) and low.latency_steps == 0
    heavy = get_profile("heavy_soft").draw(rng, N_BODIES)
    assert np.allclose(heavy.mass_scale, 1.15) and heavy.kp_scale == pytest.approx(0.9) and heavy.kd_scale == pytest.approx(0.9)
    assert np.all(heavy.joint_damping == 0.05) and np.all(heavy.joint_frictionloss == 0.1)
    lag = get_profile("sensor_lag").draw(rng, N_BODIES)
    assert lag.latency_steps == 1 and np.array_equal(lag.imu_bias, [0, 0.03, 0, 0, 0, 0])
    assert np.all(np.abs(lag.encoder_offset) <= 0.02) and lag.has_sensor_error and not lag.has_physical_change
    real = get_profile("real_robot").draw(rng, N_BODIES)
    assert real.latency_steps == 1 and real.ground_friction == 0.6 and np.allclose(real.mass_scale, 1.1)


@pytest.mark.parametrize("name", ["nope", "randomised", "randomised:0", "randomised:1.5", "randomised:-0.1",
                                  "randomised:abc", "randomised:nan", "low_friction:0.5", "nominal:1"])
def test_bad_names_are_refused(name):
    with pytest.raises(ValueError, match=name.split(":")[0]):
        get_profile(name)


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(ValueError, match="real_robot"):
        get_profile("realrobot")


@pytest.mark.parametrize("text, problem", [
    ("evaluation = []\n[nominal]\n[x]\nlink_mas = 0.1\n", "unknown axis 'link_mas'"),
    ("[nominal\n", "bad TOML"),
    ("[x]\nkp = 0.1\n", "no \\[nominal\\]"),
    ("[nominal]\nkp = 0.1\n", "perturb nothing"),
    ("evaluation = ['y']\n[nominal]\n", "'y'"),
    ("[nominal]\n[x]\nkp = [0.2, 0.1]\n", "low 0.2 > high 0.1"),
    ("[nominal]\n[x]\ncom_offset = [0.1, 0.2, 0.3, 0.4]\n", "4 components"),
    ("[nominal]\n[t]\ntemplate = true\nlatency = [0, 2]\n", "scaled = false"),
])
def test_bad_files_are_refused(tmp_path, text, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=problem) as err:
        profile_names(path)
    assert str(path) in str(err.value)
    with pytest.raises(ValueError, match="no such file"):
        get_profile("nominal", tmp_path / "missing.toml")


def test_a_custom_file_and_its_template(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("evaluation = ['slip']\n[nominal]\n[slip]\nground_friction = 0.3\n"
                    "[dr]\ntemplate = true\nkp = [-0.5, 0.5]\n")
    assert profile_names(path) == ["nominal", "slip", "dr:R"] and evaluation_profiles(path) == ("slip",)
    assert get_profile("dr:0.2", path).kp.high == pytest.approx((0.1,))
    with pytest.raises(ValueError, match="randomised"):
        get_profile("randomised:0.1", path)


# --- draws ----------------------------------------------------------------------------------------
def test_draws_are_reproducible_from_their_seed():
    profile = get_profile("randomised:0.3")
    a = profile.draw(np.random.default_rng(7), N_BODIES)
    b = profile.draw(np.random.default_rng(7), N_BODIES)
    c = profile.draw(np.random.default_rng(8), N_BODIES)
    assert a == b and a != c
    assert not np.array_equal(a.mass_scale, c.mass_scale) and a.kp_scale != c.kp_scale
    assert len(set(a.mass_scale)) == N_BODIES  # each body its own factor
    assert a.as_dict() == b.as_dict()


def test_nominal_draws_the_identity_and_every_profile_uses_the_same_stream():
    draw = get_profile("nominal").draw(np.random.default_rng(123), N_BODIES)
    assert draw.is_identity and draw == ProfileDraw.identity(N_BODIES)
    assert np.all(draw.mass_scale == 1.0) and np.all(draw.torque_scale == 1.0)
    assert draw.ground_friction is None and draw.latency_steps == 0 and draw.kp_scale == draw.kd_scale == 1.0
    after = []
    for name in ("nominal", "randomised:0.5", "real_robot"):
        rng = np.random.default_rng(5)
        get_profile(name).draw(rng, N_BODIES)
        after.append(rng.random())
    assert after[0] == after[1] == after[2]


# --- the model --------------------------------------------------------------------------------------
def test_heavier_links_weigh_more_in_the_compiled_model(model, perturber):
    data = mujoco.MjData(model)
    trunk = model.body("trunk").id
    nominal_mass = mujoco.mj_getTotalmass(model)
    scale = np.ones(N_BODIES)
    scale[0] = 1.5  # trunk
    scale[model.body("RR_thigh").id - 1] = 2.0
    perturber.apply(replace(ProfileDraw.identity(N_BODIES), mass_scale=scale))
    expected = nominal_mass + 0.5 * perturber.nominal("body_mass")[trunk] \
        + 1.0 * perturber.nominal("body_mass")[model.body("RR_thigh").id]
    mujoco.mj_forward(model, data)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(expected, rel=1e-12)
    assert model.body_subtreemass[trunk] == pytest.approx(expected, rel=1e-12)
    assert np.allclose(model.body_inertia[trunk], 1.5 * perturber.nominal("body_inertia")[trunk])


def test_com_offset_moves_the_trunk_com(model, perturber):
    data = mujoco.MjData(model)
    trunk = model.body("trunk").id
    mujoco.mj_forward(model, data)
    before = data.xipos[trunk].copy()
    perturber.apply(replace(ProfileDraw.identity(N_BODIES), com_offset=[0.03, -0.01, 0.02]))
    mujoco.mj_forward(model, data)
    assert np.allclose(data.xipos[trunk] - before, [0.03, -0.01, 0.02])  # trunk at rest, level


def test_joint_torque_and_contact_axes_land_on_the_model(model, perturber):
    rng = np.random.default_rng(1)
    draw = replace(ProfileDraw.identity(N_BODIES), joint_damping=rng.uniform(0, 0.5, 12),
                   joint_frictionloss=rng.uniform(0, 1, 12), torque_scale=rng.uniform(0.5, 1.5, 12),
                   ground_friction=0.3, contact_timeconst_scale=1.5)
    perturber.apply(draw)
    joints = [model.joint(n).id for n in JOINT_NAMES]
    dofs = model.jnt_dofadr[joints]
    assert list(dofs) == list(range(6, 18)) and joints == list(range(1, 13))
    assert np.allclose(model.dof_damping[dofs], perturber.nominal("dof_damping")[dofs] + draw.joint_damping)
    assert np.allclose(model.dof_frictionloss[dofs], perturber.nominal("dof_frictionloss")[dofs] + draw.joint_frictionloss)
    assert np.all(model.dof_damping[:6] == 0)  # the free joint untouched
    assert np.allclose(model.jnt_actfrcrange[joints], perturber.nominal("jnt_actfrcrange")[joints] * draw.torque_scale[:, None])
    assert np.allclose(model.actuator_forcerange[:12], perturber.nominal("actuator_forcerange")[:12] * draw.torque_scale[:, None])
    for name in ["floor"] + [f"{leg}_foot" for leg in LEG_NAMES] + ["RR_stick", "body"]:
        g = model.geom(name).id
        assert model.geom_friction[g, 0] == 0.3, name
        assert model.geom_solref[g, 0] == pytest.approx(0.03), name
    assert np.array_equal(model.geom_friction[:, 1:], perturber.nominal("geom_friction")[:, 1:])


def test_a_stick_of_its_own_friction_keeps_its_share_of_the_floors():
    model = build_model(robot_params("mini_cheetah_ptfe"))
    perturber = ModelPerturber(model)
    stick, foot, floor = model.geom("RR_stick").id, model.geom("RR_foot").id, model.geom("floor").id
    perturber.apply(replace(ProfileDraw.identity(N_BODIES), ground_friction=0.6))
    assert model.geom_friction[[floor, foot], 0].tolist() == [0.6, 0.6]
    assert model.geom_friction[stick, 0] == pytest.approx(0.12)  # 0.2 of the floor's 1, now of 0.6
    perturber.restore()
    assert model.geom_friction[stick, 0] == 0.2 and model.geom_friction[floor, 0] == 1.0


def test_nominal_draw_restores_every_array_exactly(model, perturber):
    fresh = _model_arrays(build_model())
    assert all(np.array_equal(v, fresh[k]) for k, v in _model_arrays(model).items())
    perturber.apply(get_profile("randomised:1").draw(np.random.default_rng(0), N_BODIES))
    perturbed = _model_arrays(model)
    changed = {k for k in fresh if not np.array_equal(perturbed[k], fresh[k])}
    assert {"body_mass", "body_inertia", "body_subtreemass", "dof_damping", "geom_friction", "geom_solref",
            "jnt_actfrcrange", "actuator_forcerange", "body_ipos"} <= changed
    perturber.apply(get_profile("nominal").draw(np.random.default_rng(0), N_BODIES))
    restored = _model_arrays(model)
    assert [k for k in fresh if not np.array_equal(restored[k], fresh[k])] == []
    with pytest.raises(ValueError, match="body factors"):
        perturber.apply(ProfileDraw.identity(5))


def test_a_slippery_floor_lets_a_pushed_robot_slide_further():
    sim = Simulator()
    perturber = ModelPerturber(sim.model)
    pose = quadruped_stance()
    slide = {}
    for friction in (None, 0.05):
        perturber.apply(replace(ProfileDraw.identity(perturber.n_bodies), ground_friction=friction))
        sim.reset(pose.q, pose.base_pos, pose.base_quat, base_vel=[1.0, 0, 0, 0, 0, 0])
        sim.step(sim.ticks(0.4))
        state = sim.state()
        assert not state.fallen and state.finite
        slide[friction] = state.base_pos[0]
    assert slide[0.05] > 3 * slide[None] and slide[0.05] > 0.2


def test_pushes_are_drawn_after_every_other_axis_so_other_profiles_streams_do_not_move():
    plain, pushed = get_profile("nominal"), get_profile("push_forward")
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    draw_plain, draw_pushed = plain.draw(a, N_BODIES), pushed.draw(b, N_BODIES)
    assert draw_plain.push_impulse == 0.0 and draw_plain.is_identity
    assert draw_pushed.push_impulse == 5.0 and draw_pushed.push_direction == 0.0 and 2.0 <= draw_pushed.push_time <= 18.0
    assert not draw_pushed.is_identity
    assert draw_plain == replace(draw_pushed, push_impulse=0.0, push_direction=0.0, push_time=0.0)
    b_after = b.random()  # the push took its variates after the others: the streams differ only from there
    assert a.random() != b_after
    sideways = get_profile("push_sideways").draw(np.random.default_rng(7), N_BODIES)
    assert sideways.push_direction == pytest.approx(np.pi / 2) and sideways.push_time == draw_pushed.push_time
    impulses = [get_profile("pushes:0.5").draw(np.random.default_rng(s), N_BODIES).push_impulse for s in range(50)]
    assert 0.0 <= min(impulses) < 0.5 and 2.0 < max(impulses) <= 2.5  # U(0, 5 R) N s


def test_a_negative_push_is_refused():
    with pytest.raises(ValueError, match="push_impulse"):
        _check_range(Range.exact(-1.0), "push_impulse")


# --- the axes: one declaration each --------------------------------------------------------------
def _alone(name: str) -> Profile:
    """A profile that sets one axis to 1 (a push axis with a 1 N s push, without which it is not drawn)."""
    axes = {name: Range.exact(1.0)}
    if AXES[name].applies is PUSH:
        axes.setdefault("push_impulse", Range.exact(1.0))
    return Profile(f"only_{name}", **axes)


@pytest.mark.parametrize("name", list(AXES))
def test_every_axis_is_a_profile_field_drawn_into_its_draw_field_and_counted_by_the_checks(name, tmp_path):
    a = AXES[name]
    profile_field = {f.name: f for f in fields(Profile)}[name]
    assert profile_field.default == (None if a.kind.replaces else Range.exact(0.0))
    assert a.draw in {f.name for f in fields(ProfileDraw)} and a in DRAW_FIELDS[a.draw].axes
    path = tmp_path / "one.toml"
    path.write_text(f"[nominal]\n[one]\n{name} = 1\n")  # the file takes it
    assert getattr(get_profile("one", path), name) == Range.exact(1.0)
    draw = _alone(name).draw(np.random.default_rng(0), N_BODIES)
    # the axis's components in its draw field: 1, or the factor 2 for a relative axis; the rest untouched
    field = DRAW_FIELDS[a.draw]
    value = np.atleast_1d(getattr(draw, a.draw))
    start = 0
    for b in field.axes:
        n = N_BODIES if b.components is None else b.components
        expected = (2.0 if b.kind.factor else 1.0) if b is a else field.kind.identity
        assert np.all(value[start: start + n] == expected), (b.name, value)
        start += n
    assert start == value.size
    companions = {a.draw} | ({"push_impulse"} if a.applies is PUSH else set())
    assert [f for f in DRAW_FIELDS.values() if f.changed(getattr(draw, f.name))] == [DRAW_FIELDS[d] for d in DRAW_FIELDS
                                                                                      if d in companions]
    assert draw.has_physical_change == (a.applies is MODEL) and draw.has_sensor_error == (a.applies is SENSORS)
    assert not draw.is_identity and not _alone(name).is_nominal


def _what_the_robot_does(draw: ProfileDraw) -> str:
    """A digest of a fresh robot under ``draw``: its model, three commands' ctrl and push, what it reads."""
    robot = SimRobot()
    robot.use_draw(draw)
    pose = biped_stance()
    robot.sim.reset(pose.q, pose.base_pos, pose.base_quat)
    robot.set_gains(80.0, 1.0)
    h = hashlib.sha256()
    for j in range(3):
        robot.send(np.full((10, len(JOINT_NAMES)), pose.q + 0.01 * j))
        seen = robot.read_state()
        for v in (robot.sim.data.ctrl, robot.sim.data.xfrc_applied, seen.rpy, seen.omega_world, seen.q):
            h.update(np.ascontiguousarray(v).tobytes())
    for k, v in sorted(_model_arrays(robot.sim.model).items()):
        h.update(k.encode() + v.tobytes())
    return h.hexdigest()


def test_every_draw_field_changes_what_the_simulated_robot_does():
    """An axis declared without the code that applies it fails here."""
    # a push at the first command, so that its direction and time have something to change
    base = replace(ProfileDraw.identity(N_BODIES), push_impulse=5.0)
    reference = _what_the_robot_does(base)
    assert _what_the_robot_does(base) == reference
    for name, f in DRAW_FIELDS.items():
        v = getattr(base, name)
        changed = 0.3 if v is None else v + 1 if isinstance(v, int) else v + 0.1
        assert _what_the_robot_does(replace(base, **{name: changed})) != reference, name


def test_a_new_axis_is_one_declaration_and_the_import_names_a_missing_draw_field():
    @dataclass(frozen=True)
    class WithBacklash(Profile):
        joint_backlash: Range = axis("rad", N_JOINTS, OFFSET, MODEL, "play of each joint")

    assert _check_declarations() is None  # the module's own declarations
    with pytest.raises(TypeError, match="add `joint_backlash: np.ndarray` to ProfileDraw"):
        _check_declarations(WithBacklash, ProfileDraw)

    @dataclass(frozen=True, eq=False)
    class DrawWithBacklash(ProfileDraw):
        joint_backlash: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))

    _check_declarations(WithBacklash, DrawWithBacklash)

    @dataclass(frozen=True, eq=False)
    class DrawWithScalarBacklash(ProfileDraw):
        joint_backlash: float = 0.0

    with pytest.raises(TypeError, match="must be typed np.ndarray"):
        _check_declarations(WithBacklash, DrawWithScalarBacklash)
    with pytest.raises(TypeError, match="ProfileDraw.joint_backlash is no axis's draw field"):
        _check_declarations(Profile, DrawWithBacklash)


def test_the_file_header_names_every_axis():
    header = "\n".join(line for line in DEFAULT_FILE.read_text().splitlines() if line.startswith("#"))
    assert [a for a in AXES if not re.search(rf"^#\s+(\w+, )*{a}\b", header, re.M)] == []
