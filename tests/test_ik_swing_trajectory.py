"""crane_ik.swing_trajectory: endpoints, zero end velocities, the apex, clearance, and velocity = d/dt."""

import numpy as np
import pytest

from crane_ik.exceptions import InvalidOptionError
from crane_ik.swing_trajectory import SwingTrajectory, flat_ground_foothold_offset_m


def test_paper_foothold_is_half_step_time_times_speed():
    assert flat_ground_foothold_offset_m(0.4, 0.8) == pytest.approx(0.16, abs=1e-15)
    with pytest.raises(InvalidOptionError, match="step time > 0"):
        flat_ground_foothold_offset_m(0.0, 1.0)


def test_ends_apex_and_zero_velocities():
    traj = SwingTrajectory((-0.2, 0.0), (0.2, 0.03), duration_s=0.4, clearance_m=0.05)
    assert np.allclose(traj.position(0.0), (-0.2, 0.0), atol=1e-15)
    assert np.allclose(traj.position(0.4), (0.2, 0.03), atol=1e-15)
    assert np.allclose(traj.velocity(np.array([0.0, 0.4])), 0.0)
    assert traj.apex_height_m == pytest.approx(0.08)
    assert traj.position(0.2)[1] == pytest.approx(0.08, abs=1e-15)
    assert traj.velocity(0.2)[1] == pytest.approx(0.0, abs=1e-12)
    # Held outside [0, T].
    assert np.allclose(traj.position(-1.0), (-0.2, 0.0)) and np.allclose(traj.position(9.0), (0.2, 0.03))


def test_velocity_is_the_time_derivative_of_position():
    traj = SwingTrajectory((0.0, 0.1), (0.3, 0.0), duration_s=0.35, clearance_m=0.04, apex_phase=0.4)
    t = np.linspace(0.01, 0.34, 50)
    h = 1e-7
    fd = (traj.position(t + h) - traj.position(t - h)) / (2 * h)
    # Central difference error ~h² x''' ≈ 1e-12 plus rounding 1e-16 / h ≈ 1e-9 (and the apex kink in z'').
    assert np.max(np.abs(fd - traj.velocity(t))) < 1e-6
    assert np.allclose(traj.velocity_at_phase(0.5), traj.velocity(0.175) * 0.35)


def test_positions_are_continuous_and_x_monotonic():
    traj = SwingTrajectory((0.0, 0.0), (0.25, 0.02), duration_s=0.4, clearance_m=0.05)
    s = np.linspace(0.0, 1.0, 2001)
    p = traj.position_at_phase(s)
    assert np.all(np.diff(p[:, 0]) >= 0.0)
    assert np.max(np.abs(np.diff(p, axis=0))) < 1e-3  # no jump larger than a smooth 0.5 ms step


@pytest.mark.parametrize("stair_m", [0.01, 0.02, 0.03])
def test_clears_a_stair_edge_between_lift_off_and_foothold(stair_m):
    # Stairs up: the riser at x = 0.15, the foothold 5 cm past it on the higher tread.
    traj = SwingTrajectory(
        (0.0, 0.0), (0.2, stair_m), duration_s=0.4, clearance_m=0.04, obstacle_height_m=stair_m
    )
    xs = np.linspace(0.0, 0.2, 401)
    terrain = np.where(xs >= 0.15, stair_m, 0.0)
    heights = [traj.height_above(x, h) for x, h in zip(xs, terrain, strict=True)]
    assert min(heights[1:-1]) > 0.0
    assert traj.height_above(0.15, stair_m) > 0.01  # well above the edge
    assert traj.height_above(0.5, 0.0) == np.inf  # never passes there


def test_clears_a_stone_top():
    traj = SwingTrajectory((0.0, 0.1), (0.3, 0.1), duration_s=0.4, clearance_m=0.03, obstacle_height_m=0.1)
    assert traj.apex_height_m == pytest.approx(0.13)
    assert traj.height_above(0.15, 0.1) == pytest.approx(0.03, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration_s": 0.0}, "duration_s"),
        ({"clearance_m": -0.1}, "clearance_m"),
        ({"start_xz": (np.nan, 0.0)}, "finite"),
        ({"apex_phase": 1.0}, "apex_phase"),
        ({"obstacle_height_m": np.nan}, "obstacle_height_m"),
    ],
)
def test_bad_parameters_are_named(kwargs, match):
    base = {"start_xz": (0.0, 0.0), "foothold_xz": (0.2, 0.0), "duration_s": 0.4}
    with pytest.raises(InvalidOptionError, match=match):
        SwingTrajectory(**{**base, **kwargs})


def test_the_paper_trajectory_is_the_walkers_swing_point_with_a_cubic_rise() -> None:
    """SwingTrajectory = swing_point(xfrac 1, cubic rise): the paper's blend written out here again."""
    from crane_ik.swing_trajectory import SwingPlan, SwingShape, swing_point

    traj = SwingTrajectory((0.05, 0.01), (0.33, 0.04), duration_s=0.4, clearance_m=0.05, apex_phase=0.35)
    (x0, z0), (xf, zf), za, sa = traj.start_xz, traj.foothold_xz, traj.apex_height_m, traj.apex_phase
    for s in np.linspace(0.0, 1.0, 41):
        b = lambda u: u * u * (3.0 - 2.0 * u)  # noqa: E731
        z = z0 + (za - z0) * b(s / sa) if s <= sa else za + (zf - za) * b((s - sa) / (1.0 - sa))
        np.testing.assert_allclose(traj.position_at_phase(s), (x0 + (xf - x0) * b(s), z), rtol=0, atol=1e-15)
    plan = SwingPlan(np.array([x0, z0]), np.array([xf, zf]), za, 0.0, 1.0)
    sine = swing_point(plan, SwingShape(apex_phase=sa), 0.2, 0.2)
    cubic = swing_point(plan, SwingShape(apex_phase=sa, rise="cubic"), 0.2, 0.2)
    assert sine[1] > cubic[1]  # the walker's sine rise leaves the ground faster
    with pytest.raises(InvalidOptionError, match="rise"):
        SwingShape(rise="linear")
