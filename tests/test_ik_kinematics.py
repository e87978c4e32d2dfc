"""crane_ik.kinematics: FK against the closed form; a central finite-difference check of every Jacobian."""

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.model import default_crane
from crane_ik.analytic import TwoLinkLeg
from crane_ik.benchmark import bolt_robot
from crane_ik.exceptions import InvalidConfigurationError, KinematicsError
from crane_ik.kinematics import FootKinematics, crane_swing_foot_from_hip, crane_swing_foot_from_stance_foot

FD_STEP_RAD = 1e-6
#: Central differences have truncation error ~h² |p'''| ≈ 1e-12 and rounding ~1e-16 / h ≈ 1e-10.
FD_TOLERANCE = 1e-8


def finite_difference_jacobian(kin: FootKinematics, q: np.ndarray) -> np.ndarray:
    columns = []
    for i in range(q.size):
        dq = np.zeros_like(q)
        dq[i] = FD_STEP_RAD
        columns.append((kin.position(q + dq) - kin.position(q - dq)) / (2 * FD_STEP_RAD))
    return np.array(columns).T


def crane_leg() -> TwoLinkLeg:
    p = default_crane().params
    return TwoLinkLeg(p.thigh.length_m, p.shank.length_m)


@pytest.mark.parametrize("leg", ["left", "right"])
def test_hip_relative_foot_matches_the_closed_form(leg):
    kin = crane_swing_foot_from_hip(leg)
    rng = np.random.default_rng(1)
    for q in rng.uniform([-1.7, 0.0], [0.5, 1.7], size=(20, 2)):
        p, jac = kin.position_and_jacobian(q)
        assert np.allclose(p, crane_leg().forward(q), atol=1e-14, rtol=0)
        assert np.allclose(jac, crane_leg().jacobian(q), atol=1e-14, rtol=0)
        assert np.allclose(p, kin.position(q), atol=1e-15, rtol=0)


@pytest.mark.parametrize(
    "make",
    [
        lambda: crane_swing_foot_from_hip("right"),
        lambda: crane_swing_foot_from_hip("left", torso_pitch_rad=0.3),
        lambda: crane_swing_foot_from_stance_foot("right"),
        lambda: crane_swing_foot_from_stance_foot("left", torso_pitch_rad=-0.2),
        lambda: bolt_robot().kinematics,
    ],
    ids=["hip-right", "hip-left-pitched", "stance-right", "stance-left-pitched", "bolt"],
)
def test_jacobian_matches_central_finite_differences(make):
    kin = make()
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, size=kin.n_joints)
        _, jac = kin.position_and_jacobian(q)
        assert jac.shape == (2, kin.n_joints)
        assert np.max(np.abs(jac - finite_difference_jacobian(kin, q))) < FD_TOLERANCE
    straight = np.zeros(kin.n_joints)  # the singular configuration is included
    assert (
        np.max(np.abs(kin.position_and_jacobian(straight)[1] - finite_difference_jacobian(kin, straight)))
        < FD_TOLERANCE
    )


def test_straight_knee_jacobian_is_singular():
    _, jac = crane_swing_foot_from_hip().position_and_jacobian(np.array([-0.4, 0.0]))
    assert abs(np.linalg.det(jac)) < 1e-15


def test_stance_relative_foot_is_the_difference_of_world_foot_positions():
    model = default_crane().floating
    kin = crane_swing_foot_from_stance_foot("right", torso_pitch_rad=0.1)
    q = np.array([-0.3, 0.4, 0.2, 0.7])
    q_full = kin.full_configuration(q)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_full)
    expected = (
        data.oMf[model.getFrameId("right_foot")].translation
        - data.oMf[model.getFrameId("left_foot")].translation
    )
    assert np.allclose(kin.position(q), expected[[0, 2]], atol=1e-15, rtol=0)
    assert q_full[2] == pytest.approx(0.1)


def test_torso_pitch_rotates_the_hip_relative_foot():
    q = np.array([-0.3, 0.5])
    level = crane_swing_foot_from_hip().position(q)
    pitched = crane_swing_foot_from_hip(torso_pitch_rad=0.2).position(q)
    # A pitch about +y adds to the hip angle: same foot as hip + 0.2.
    assert np.allclose(pitched, crane_leg().forward(q + [0.2, 0.0]), atol=1e-14, rtol=0)
    assert not np.allclose(level, pitched)


def test_limits_come_from_the_model():
    limits = crane_swing_foot_from_hip().joint_limits()
    assert np.allclose(np.rad2deg(limits.lower_rad), [-100.0, 0.0])
    assert np.allclose(np.rad2deg(limits.upper_rad), [30.0, 100.0])


def test_bad_frames_joints_and_configurations_are_named():
    model = default_crane().floating
    with pytest.raises(KinematicsError, match="no frame 'toe'.*right_foot"):
        FootKinematics(model, "toe", ["right_hip"])
    with pytest.raises(KinematicsError, match="no joint 'ankle'"):
        FootKinematics(model, "right_foot", ["ankle"])
    with pytest.raises(KinematicsError, match="only 1-DoF"):
        FootKinematics(model, "right_foot", ["root_joint"])
    with pytest.raises(KinematicsError, match="empty"):
        FootKinematics(model, "right_foot", [])
    with pytest.raises(KinematicsError, match="'left' or 'right'"):
        crane_swing_foot_from_hip("middle")
    with pytest.raises(InvalidConfigurationError, match="7 finite"):
        crane_swing_foot_from_hip().set_reference_configuration(np.full(7, np.nan))
