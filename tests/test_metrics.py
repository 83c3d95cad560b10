"""Trial metrics on synthetic trajectories with hand-computed answers."""

import math

import numpy as np
import pytest

from robust_centroidal import metrics as M


def _one_foot(xs):
    """Positions [T, 1, 3] moving along x."""
    p = np.zeros((len(xs), 1, 3))
    p[:, 0, 0] = xs
    return p


# x:        0     0     0.01  0.03  0.03   0.5   0.5
# contact:  1     1     1     1     0      1     1
XS = [0.0, 0.0, 0.01, 0.03, 0.03, 0.5, 0.5]
CONTACT = np.array([1, 1, 1, 1, 0, 1, 1], dtype=bool)[:, None]


def test_slip_increments_only_within_a_contact_phase():
    inc = M.slip_increments(_one_foot(XS), CONTACT)
    np.testing.assert_allclose(inc[:, 0], [0, 0, 0.01, 0.02, 0, 0, 0], atol=1e-15)
    assert M.total_slippage(_one_foot(XS), CONTACT) == pytest.approx(0.03)


def test_slip_displacements_from_touchdown_point_reset_each_phase():
    d = M.slip_displacements(_one_foot(XS), CONTACT)
    np.testing.assert_allclose(d[:, 0], [0, 0, 0.01, 0.03, 0, 0, 0], atol=1e-15)


def test_slippage_sums_over_all_feet_and_uses_3d_norm():
    p = np.zeros((3, 2, 3))
    p[:, 0] = [[0, 0, 0], [0.03, 0.04, 0], [0.03, 0.04, 0]]  # 0.05 in one step
    p[:, 1] = [[1, 1, 0], [1, 1, 0.02], [1, 1, 0]]  # 0.02 up and back down
    contact = np.ones((3, 2), dtype=bool)
    assert M.total_slippage(p, contact) == pytest.approx(0.05 + 0.04)
    d = M.slip_displacements(p, contact)
    np.testing.assert_allclose(d, [[0, 0], [0.05, 0.02], [0.05, 0]], atol=1e-15)


def test_normalized_cumulative_sum_by_hand():
    # S = [1, 2, 3, 4]; NCS_k = S_k - mean(S_0..S_{k-1}) = [1, 2-1, 3-1.5, 4-2]
    np.testing.assert_allclose(M.normalized_cumulative_sum(np.ones(4)), [1, 1, 1.5, 2])
    # dt scales the integral: S = [0.5, 1, 1.5, 2]
    np.testing.assert_allclose(
        M.normalized_cumulative_sum(np.ones(4), dt=0.5), [0.5, 0.5, 0.75, 1.0]
    )
    # all mass at the start: S = [2, 2, 2] -> [2, 0, 0]
    np.testing.assert_allclose(M.normalized_cumulative_sum([2.0, 0.0, 0.0]), [2, 0, 0])
    assert M.normalized_cumulative_sum(np.zeros(0)).shape == (0,)


def test_tracking_cost_weights_each_block():
    ref = np.arange(18.0).reshape(2, 9)
    sim = ref.copy()
    sim[:, 0] += 0.1  # CoM error 0.1 m
    sim[:, 4] += 0.2  # linear momentum error 0.2
    sim[:, 8] -= 0.3  # angular momentum error 0.3
    weights = (1.0, 2.0, 3.0)
    per_knot = 0.1**2 + 2 * 0.2**2 + 3 * 0.3**2  # 0.36
    np.testing.assert_allclose(M.tracking_errors(sim, ref, weights), [per_knot, per_knot])
    assert M.tracking_cost(sim, ref, weights) == pytest.approx(2 * per_knot)
    assert M.tracking_cost(ref, ref) == 0.0


def test_max_tangential_ratio_ignores_light_contacts():
    forces = np.array([[[3.0, 4.0, 10.0]], [[1.0, 0.0, 0.1]], [[0.0, 0.0, 0.0]]])
    assert M.max_tangential_ratio(forces, fn_min=0.5) == pytest.approx(0.5)
    assert M.max_tangential_ratio(np.zeros((2, 4, 3))) == 0.0


def test_max_tangential_ratio_in_the_contact_frame():
    # A slope tilted 45 deg about y; the force is purely normal to it.
    n = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5)])
    forces = (5.0 * n)[None, None, :]
    assert M.max_tangential_ratio(forces, n[None, None, :]) == pytest.approx(0.0, abs=1e-12)
    assert M.max_tangential_ratio(forces) == pytest.approx(1.0)  # measured against world z


def test_slip_time_counts_tangential_speed_in_contact():
    vel = np.zeros((5, 1, 3))
    vel[:, 0, 0] = [0.0, 0.05, 0.05, 0.05, 0.05]
    vel[:, 0, 2] = [1.0, 0.0, 0.0, 0.0, 0.0]  # normal speed does not count
    contact = np.array([1, 1, 1, 0, 1], dtype=bool)[:, None]
    assert M.slip_time(vel, contact, dt=0.001, speed_threshold=0.02) == pytest.approx(0.003)


def test_finite_difference_velocity():
    p = _one_foot([0.0, 0.001, 0.003])
    v = M.finite_difference_velocity(p, 0.001)
    np.testing.assert_allclose(v[:, 0, 0], [0.0, 1.0, 2.0])


def test_fall_detection_height_tilt_and_nan():
    upright = (0.0, 0.0, 0.0, 1.0)
    s45 = math.sin(math.pi / 4)
    on_side = (s45, 0.0, 0.0, s45)  # 90 deg about x
    tilt = math.radians(60)
    assert not M.is_fallen(0.2, upright, 0.08, tilt)
    assert M.is_fallen(0.05, upright, 0.08, tilt)
    assert M.is_fallen(0.2, on_side, 0.08, tilt)
    assert M.is_fallen(float("nan"), upright, 0.08, tilt)
    np.testing.assert_allclose(M.base_tilt(np.array([upright, on_side])), [0.0, math.pi / 2])
    heights = np.array([0.2, 0.2, 0.2, 0.01])
    quats = np.array([upright, upright, on_side, upright])
    assert M.first_fall_index(heights, quats, 0.08, tilt) == 2
    assert M.first_fall_index(heights[:2], quats[:2], 0.08, tilt) is None
