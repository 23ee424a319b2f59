"""The gait chain: ellipse centres -> toe positions (eqs. 1-3) -> motor angles (IK)."""
import numpy as np
import pytest

from envs.gait import TROT, trot_targets
from planner import toe_position, trot_phase_shifts
from robot.kinematics import leg_fk

X_C = np.array([0.0, 0.05, -0.05, 0.1])
Y_C = np.array([-0.52, -0.53, -0.54, -0.55])


def test_one_row_of_eight_motor_angles_per_tick():
    assert trot_targets(0.0, 400, 0.0025, X_C, Y_C).shape == (400, 8)


def test_targets_put_each_toe_where_the_planner_says():
    dt = 0.0025
    targets = trot_targets(1.0, 400, dt, X_C, Y_C)
    k = 123
    expected = toe_position(1.0 + k * dt + trot_phase_shifts(TROT), X_C, Y_C, TROT)
    np.testing.assert_allclose(leg_fk(targets[k, 0::2], targets[k, 1::2]), expected, atol=1e-12)


def test_diagonal_legs_get_the_same_motor_angles_at_equal_centres():
    targets = trot_targets(0.0, 100, 0.0025, np.zeros(4), np.full(4, -0.53))
    np.testing.assert_allclose(targets[:, 0:2], targets[:, 6:8])     # LF and RH
    np.testing.assert_allclose(targets[:, 2:4], targets[:, 4:6])     # RF and LH


def test_a_centre_out_of_reach_raises():
    with pytest.raises(ValueError, match="out of reach"):
        trot_targets(0.0, 10, 0.0025, np.zeros(4), np.full(4, -0.7))
