"""crane_ik.analytic: the closed-form oracle, checked against forward kinematics and a brute-force search."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS, JointLimits
from crane_ik.analytic import TwoLinkLeg
from crane_ik.exceptions import InvalidOptionError

LEG = TwoLinkLeg(0.401, 0.300)
LIMITS = PAPER_SWING_LEG_LIMITS


@settings(max_examples=60, deadline=None)
@given(
    hip=st.floats(-np.pi, np.pi),
    knee=st.floats(0.0, np.pi),
)
def test_inverse_recovers_the_forward_foot_on_both_branches(hip, knee):
    foot = LEG.forward(np.array([hip, knee]))
    for sign in (1.0, -1.0):
        sol = LEG.inverse(foot, knee_sign=sign)
        assert sol.distance_m < 1e-9
        assert np.sign(sol.q_rad[1]) in (0.0, sign) or abs(sol.q_rad[1]) < 1e-7
    flexed = LEG.inverse(foot)
    # The flexion branch returns the same joints (up to 2π on the hip) away from the straight/folded leg.
    if 1e-3 < knee < np.pi - 1e-3:
        assert abs(flexed.q_rad[1] - knee) < 1e-6
        assert abs(np.angle(np.exp(1j * (flexed.q_rad[0] - hip)))) < 1e-6


def test_out_of_reach_targets_give_the_straight_or_folded_leg_pointing_at_them():
    far = LEG.inverse(np.array([0.0, -2.0]))
    assert not far.reachable and far.q_rad[1] == pytest.approx(0.0, abs=1e-12)
    assert far.distance_m == pytest.approx(2.0 - 0.701, abs=1e-12)
    near = LEG.inverse(np.array([0.0, -0.05]))
    assert not near.reachable and near.q_rad[1] == pytest.approx(np.pi, abs=1e-12)
    assert near.distance_m == pytest.approx(0.101 - 0.05, abs=1e-12)


def test_analytic_jacobian_matches_finite_differences_and_det_is_minus_l1_l2_sin_k():
    h = 1e-6
    for q in np.random.default_rng(0).uniform(-2, 2, size=(20, 2)):
        fd = np.array([(LEG.forward(q + h * e) - LEG.forward(q - h * e)) / (2 * h) for e in np.eye(2)]).T
        assert np.max(np.abs(LEG.jacobian(q) - fd)) < 1e-9
        assert np.linalg.det(LEG.jacobian(q)) == pytest.approx(-0.401 * 0.3 * np.sin(q[1]), abs=1e-14)


def brute_force_closest(target, limits, n=1201):
    hips = np.linspace(limits.lower_rad[0], limits.upper_rad[0], n)
    knees = np.linspace(limits.lower_rad[1], limits.upper_rad[1], n)
    h, k = np.meshgrid(hips, knees)
    x = -LEG.thigh_m * np.sin(h) - LEG.shank_m * np.sin(h + k)
    z = -LEG.thigh_m * np.cos(h) - LEG.shank_m * np.cos(h + k)
    return float(np.min(np.hypot(x - target[0], z - target[1])))


@pytest.mark.parametrize(
    "limits",
    [
        LIMITS,
        JointLimits(np.array([-1.745, 0.0]), np.array([0.524, 1.745])),
        JointLimits(np.array([-0.3, 0.2]), np.array([0.4, 0.9])),
    ],
    ids=["paper", "urdf", "narrow"],
)
def test_closest_feasible_is_never_beaten_by_a_dense_grid(limits):
    # A 1201² grid over the box: grid spacing ≈ 2e-3 rad, i.e. at most ≈ 1.4e-3 m of foot motion; the
    # exact minimum must be no worse than the grid's and at most that much better.
    rng = np.random.default_rng(3)
    for target in rng.uniform([-0.9, -0.9], [0.9, 0.3], size=(25, 2)):
        sol = LEG.closest_feasible(target, limits)
        assert limits.violation_rad(sol.q_rad) == 0.0
        assert np.hypot(*(LEG.forward(sol.q_rad) - target)) == pytest.approx(sol.distance_m, abs=1e-15)
        grid = brute_force_closest(target, limits)
        assert sol.distance_m <= grid + 1e-12
        assert sol.distance_m >= grid - 1.5e-3


def test_closest_feasible_reaches_targets_inside_the_box_and_flags_the_others():
    inside = LEG.forward(np.array([-0.5, 0.7]))
    sol = LEG.closest_feasible(inside, LIMITS)
    assert sol.reachable and sol.distance_m < 1e-12 and np.allclose(sol.q_rad, [-0.5, 0.7], atol=1e-9)
    beyond_knee = LEG.forward(np.array([-0.6, np.deg2rad(115.0)]))
    sol = LEG.closest_feasible(beyond_knee, LIMITS)
    assert not sol.reachable and sol.q_rad[1] == pytest.approx(LIMITS.upper_rad[1], abs=1e-15)


def test_link_lengths_must_be_positive():
    with pytest.raises(InvalidOptionError, match="> 0 m"):
        TwoLinkLeg(0.0, 0.3)
