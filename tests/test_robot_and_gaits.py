"""Robot loading and gait generation."""

import numpy as np
import pytest

from robust_centroidal.contact import GaitParams, make_contact_plan
from robust_centroidal.errors import ConfigError, RobotError
from robust_centroidal.robot.model import load_robot


def test_solo12_model(solo12):
    import pinocchio as pin

    assert solo12.feet == ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    # mass from the model, not a constant
    assert solo12.mass == pytest.approx(pin.computeTotalMass(solo12.model))
    assert solo12.mass == pytest.approx(2.5, abs=0.01)
    np.testing.assert_allclose(solo12.feet0[:, 2], solo12.foot_radius, atol=1e-12)
    assert 0.25 < solo12.leg_length < 0.4
    assert solo12.com0[2] > 0.15
    # front feet ahead, left feet to the left
    assert solo12.feet0[0, 0] > 0 > solo12.feet0[2, 0]
    assert solo12.feet0[0, 1] > 0 > solo12.feet0[1, 1]


def test_other_quadruped_loads_through_same_code():
    robot = load_robot("solo8")
    assert robot.n_feet == 4 and robot.mass > 1.0


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(RobotError, match="not_a_robot.*known quadrupeds"):
        load_robot("not_a_robot")


@pytest.mark.parametrize("gait", ["trot", "pace", "bound", "stand"])
def test_paper_horizon_and_schedule(solo12, gait):
    plan = make_contact_plan(GaitParams(type=gait), solo12.feet0, solo12.feet)
    assert plan.n_knots == 165  # 5 + 4 cycles * 2 swings * (15 + 5)
    assert plan.active.shape == (165, 4)
    if gait == "stand":
        assert plan.active.all()
        return
    pairs = {"trot": [{0, 3}, {1, 2}], "pace": [{0, 2}, {1, 3}], "bound": [{0, 1}, {2, 3}]}[gait]
    swinging = {frozenset(np.nonzero(~row)[0]) for row in plan.active if (~row).any()}
    assert swinging == {frozenset(p) for p in pairs}
    # every swing lasts step_knots and moves the foot by step_length
    for foot, k0, k1 in plan.swing_intervals():
        assert k1 - k0 == 15
        step = plan.foot_positions[k1, foot] - plan.foot_positions[k0, foot]
        np.testing.assert_allclose(step, [0.12, 0, 0], atol=1e-12)


def test_swing_curves_are_smooth(solo12):
    params = GaitParams(type="trot")
    plan = make_contact_plan(params, solo12.feet0, solo12.feet)
    for foot, k0, k1 in plan.swing_intervals():
        seg = plan.foot_positions[k0 : k1 + 1, foot]
        vel = plan.foot_velocities[k0 : k1 + 1, foot]
        apex = seg[:, 2].max() - solo12.feet0[foot, 2]
        # the bump peaks at mid-swing, which is not a knot for an odd number of swing knots
        assert 0.95 * params.step_height <= apex <= params.step_height
        np.testing.assert_allclose(vel[[0, -1]], 0.0, atol=1e-12)  # zero lift-off/touch-down
        # velocities are the derivative of positions (central differences, mid-swing)
        fd = (seg[2:] - seg[:-2]) / (2 * params.dt)
        np.testing.assert_allclose(fd, vel[1:-1], atol=0.05 * np.abs(vel).max())
    # stance feet do not move while in contact
    for k in range(plan.n_knots):
        for i in np.nonzero(plan.active[k])[0]:
            np.testing.assert_allclose(plan.foot_positions[k, i], plan.positions[k, i])


def test_a_vertical_landing_ends_the_horizontal_motion_before_the_touchdown(solo12):
    """With ``vertical_landing`` 0.2 each swing's foot is over its landing point from 80 % of
    the swing on (horizontal velocity 0) and only descends; the curve keeps its apex, its
    velocities are its derivative, and 0 gives the paper's curve to the bit."""
    params = GaitParams(type="bound", step_length=0.2, vertical_landing=0.2)
    plan = make_contact_plan(params, solo12.feet0, solo12.feet)
    paper = make_contact_plan(GaitParams(type="bound", step_length=0.2), solo12.feet0, solo12.feet)
    for foot, k0, k1 in plan.swing_intervals():
        seg = plan.foot_positions[k0 : k1 + 1, foot]
        vel = plan.foot_velocities[k0 : k1 + 1, foot]
        S = k1 - k0
        late = np.arange(S + 1) >= 0.8 * S
        np.testing.assert_allclose(seg[late, :2] - seg[-1, :2], 0.0, atol=1e-12)
        np.testing.assert_allclose(vel[late, :2], 0.0, atol=1e-12)
        assert np.all(np.diff(seg[late, 2]) < 0)  # descending to the touch-down
        assert np.all(vel[~late][1:, 0] > 0)  # moving forward until then
        np.testing.assert_allclose(seg[:, 2], paper.foot_positions[k0 : k1 + 1, foot, 2])
        fd = (seg[2:] - seg[:-2]) / (2 * params.dt)
        np.testing.assert_allclose(fd, vel[1:-1], atol=0.08 * np.abs(vel).max())
    np.testing.assert_array_equal(plan.positions, paper.positions)
    again = make_contact_plan(GaitParams(type="bound", step_length=0.2, vertical_landing=0.0),
                              solo12.feet0, solo12.feet)  # fmt: skip
    np.testing.assert_array_equal(again.foot_positions, paper.foot_positions)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("type", "gallop", "gait.type must be one of"),
        ("step_knots", 0, "gait.step_knots must be >= 1, got 0"),
        ("dt", -0.01, r"gait.dt must be in \[0.0001, 0.1\] s, got -0.01"),
        ("step_height", 2.0, "gait.step_height"),
    ],
)
def test_bad_gait_params(field, value, match):
    with pytest.raises(ConfigError, match=match):
        GaitParams(**{field: value})
