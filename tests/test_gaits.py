"""The four gaits draw their closed-form foot paths; the legs alternate; shapes change only between cycles."""

import math

import numpy as np
import pytest

from arrl.cli.main import main
from arrl.controllers.gaits import (
    GAITS,
    GaitGenerator,
    GaitGeometry,
    GaitShape,
    foot_path,
    leg_joint_targets,
    triangle_corners,
)
from arrl.model.attitude import matrix_from_rpy
from arrl.model.kinematics import leg_fk
from arrl.model.poses import biped_stance

GEOMETRY = GaitGeometry.bipedal()
SHAPE = GaitShape(amplitude=0.02, omega=10.0, dx=0.04)
T = math.pi / SHAPE.omega
SWING = np.linspace(0.0, T, 50, endpoint=False)
STANCE = np.linspace(T, 2 * T, 50, endpoint=False)


def x0y0():
    return GEOMETRY.origin


def test_sine_swing_is_half_a_sine_and_stance_slides_back():
    x0, y0 = x0y0()
    path = foot_path("sine", SWING, SHAPE, GEOMETRY)
    np.testing.assert_allclose(path[:, 0], x0 + SHAPE.omega * SWING * SHAPE.dx / math.pi, atol=1e-12)
    np.testing.assert_allclose(path[:, 1], y0 + SHAPE.amplitude * np.sin(SHAPE.omega * SWING), atol=1e-12)
    path = foot_path("sine", STANCE, SHAPE, GEOMETRY)
    np.testing.assert_allclose(path[:, 0], x0 + SHAPE.dx - (STANCE - T) * SHAPE.omega * SHAPE.dx / math.pi, atol=1e-12)
    np.testing.assert_allclose(path[:, 1], y0, atol=1e-12)


def test_rose_swing_is_a_petal_with_4A():
    x0, y0 = x0y0()
    alpha = SHAPE.omega / 4 * (math.pi / SHAPE.omega - SWING)
    path = foot_path("rose", SWING, SHAPE, GEOMETRY)
    np.testing.assert_allclose(path[:, 0], x0 + SHAPE.dx * np.cos(2 * alpha) * np.cos(alpha), atol=1e-12)
    np.testing.assert_allclose(path[:, 1], y0 + 4 * SHAPE.amplitude * np.cos(2 * alpha) * np.sin(alpha), atol=1e-12)
    # starts and ends on the floor, peaks about 1.09 A up
    assert path[0] == pytest.approx([x0, y0], abs=1e-12)
    assert path[:, 1].max() - y0 == pytest.approx(4 * SHAPE.amplitude * 2 / 3 / math.sqrt(6), rel=1e-3)


def test_triangle_goes_up_forward_then_down_to_the_step_and_returns_to_its_start():
    shape = GaitShape(amplitude=0.15, omega=10.0, dx=0.04)
    p0, p1, p2 = triangle_corners(shape, GEOMETRY)
    np.testing.assert_allclose(p1, GEOMETRY.fk(GEOMETRY.hip + 0.15, GEOMETRY.knee - 0.15), atol=1e-12)
    assert p1[0] > p0[0] and p1[1] > p0[1]  # up and forward
    np.testing.assert_allclose(p2, p0 + [0.04, 0.0], atol=1e-12)
    ease = lambda t: (np.sin(2 * shape.omega * t - np.pi / 2) + 1) / 2  # noqa: E731
    first = np.linspace(0, T / 2, 20, endpoint=False)
    second = np.linspace(T / 2, T, 20, endpoint=False)
    np.testing.assert_allclose(foot_path("triangle", first, shape, GEOMETRY), p0 + ease(first)[:, None] * (p1 - p0), atol=1e-12)
    np.testing.assert_allclose(foot_path("triangle", second, shape, GEOMETRY), p2 + ease(second)[:, None] * (p1 - p2), atol=1e-12)
    # a closed, continuous loop: p0 -> p1 -> p2 -> back to p0
    tau = np.linspace(0, 2 * T, 4001)
    path = foot_path("triangle", tau[:-1], shape, GEOMETRY)
    assert np.abs(np.diff(path, axis=0)).max() < 1e-3
    np.testing.assert_allclose(path[-1], p0, atol=1e-4)
    np.testing.assert_allclose(foot_path("triangle", T / 2, shape, GEOMETRY), p1, atol=1e-12)
    np.testing.assert_allclose(foot_path("triangle", T, shape, GEOMETRY), p2, atol=1e-12)


def test_line_moves_hip_and_knee_oppositely_by_the_same_amount_then_holds():
    shape = GaitShape(amplitude=0.1, omega=10.0, dx=0.04)
    hip, knee = leg_joint_targets("line", SWING, shape, GEOMETRY)
    lift = 0.1 * np.sin(np.pi * SWING / T)
    np.testing.assert_allclose(hip, GEOMETRY.hip + lift, atol=1e-12)
    np.testing.assert_allclose(knee, GEOMETRY.knee - lift, atol=1e-12)
    hip, knee = leg_joint_targets("line", STANCE, shape, GEOMETRY)
    np.testing.assert_allclose([hip, knee], [[GEOMETRY.hip] * 50, [GEOMETRY.knee] * 50])


@pytest.mark.parametrize("gait", GAITS)
def test_joint_targets_put_the_foot_on_the_path_on_the_negative_knee_branch(gait):
    shape = GaitShape(amplitude=0.15 if gait in ("line", "triangle") else 0.03, omega=8.0, dx=0.05)
    tau = np.linspace(0, 2 * math.pi / 8.0, 200, endpoint=False)
    hip, knee = leg_joint_targets(gait, tau, shape, GEOMETRY)
    assert np.all(knee < 0)
    np.testing.assert_allclose(GEOMETRY.fk(hip, knee), foot_path(gait, tau, shape, GEOMETRY), atol=1e-9)
    hip0, knee0 = leg_joint_targets(gait, 0.0, shape, GEOMETRY)  # every cycle starts in the stance
    assert (hip0, knee0) == pytest.approx((GEOMETRY.hip, GEOMETRY.knee), abs=1e-9)


def test_gait_frame_is_level_with_the_floor_at_the_stance():
    """A sine swing lifts the foot straight up in the world and steps it forward, with the torso at the stance pitch."""
    pose = biped_stance()
    rot = matrix_from_rpy(0.0, pose.pitch, 0.0)
    peak = np.array(leg_joint_targets("sine", T / 2, SHAPE, GEOMETRY))
    end = np.array(leg_joint_targets("sine", T - 1e-9, SHAPE, GEOMETRY))
    stance_foot = rot @ leg_fk("RR", pose.q[6:9])
    peak_foot = rot @ leg_fk("RR", [0.0, *peak])
    end_foot = rot @ leg_fk("RR", [0.0, *end])
    np.testing.assert_allclose(peak_foot - stance_foot, [SHAPE.dx / 2, 0.0, SHAPE.amplitude], atol=1e-9)
    np.testing.assert_allclose(end_foot - stance_foot, [SHAPE.dx, 0.0, 0.0], atol=1e-7)


def test_right_leg_swings_first_and_left_leg_lags_half_a_period():
    generator = GaitGenerator("sine", GEOMETRY, dt=0.002)
    generator.reset(SHAPE)
    cycle = generator.targets(generator.cycle_ticks)
    half = round(T / 0.002)
    right_hip, right_knee = leg_joint_targets("sine", np.arange(len(cycle)) * 0.002, SHAPE, GEOMETRY)
    np.testing.assert_allclose(cycle[:, 0], right_hip)
    np.testing.assert_allclose(cycle[:, 1], right_knee)
    # the left leg is in stance while the right swings, and vice versa
    right_y = GEOMETRY.fk(cycle[:, 0], cycle[:, 1])[:, 1] - GEOMETRY.origin[1]
    left_y = GEOMETRY.fk(cycle[:, 2], cycle[:, 3])[:, 1] - GEOMETRY.origin[1]
    assert right_y[1:half - 1].min() > 0 and np.abs(left_y[1:half - 1]).max() < 1e-9
    assert left_y[half + 2:-2].min() > 0 and np.abs(right_y[half + 2:-2]).max() < 1e-9


def test_targets_do_not_depend_on_how_ticks_are_grouped():
    one, many = GaitGenerator("rose", GEOMETRY, 0.002), GaitGenerator("rose", GEOMETRY, 0.002)
    one.reset(SHAPE)
    many.reset(SHAPE)
    whole = one.targets(1000)
    parts = np.concatenate([many.targets(n) for n in [10] * 73 + [270]])
    np.testing.assert_array_equal(whole, parts)


def test_a_new_shape_waits_for_the_cycle_boundary():
    generator = GaitGenerator("sine", GEOMETRY, dt=0.002)
    generator.reset(SHAPE)
    ticks = generator.cycle_ticks
    reference = GaitGenerator("sine", GEOMETRY, dt=0.002)
    reference.reset(SHAPE)
    first = generator.targets(10)
    generator.set_shape(GaitShape(amplitude=0.05, omega=5.0, dx=0.01))
    rest = generator.targets(ticks - 10)
    assert generator.shape == SHAPE
    np.testing.assert_array_equal(np.concatenate([first, rest]), reference.targets(ticks))
    generator.targets(1)  # the first tick of the next cycle
    assert generator.shape == GaitShape(amplitude=0.05, omega=5.0, dx=0.01)
    assert generator.cycle_ticks == math.ceil(2 * math.pi / 5.0 / 0.002)


def test_gaits_figure_shows_all_four(tmp_path, capsys):
    out = tmp_path / "gaits.png"
    assert main(["gaits", "--out", str(out), "--json"]) == 0
    assert out.stat().st_size > 10_000
    import json

    drawn = json.loads(capsys.readouterr().out)["gaits"]
    assert set(drawn) == set(GAITS)
    assert all(d["max_lift_cm"] > 0 and d["max_forward_cm"] > 0 for d in drawn.values())


def test_gaits_figure_rejects_a_bad_output(capsys):
    assert main(["gaits", "--out", "/nonexistent/folder/g.png"]) == 2
    assert "does not exist" in capsys.readouterr().err
