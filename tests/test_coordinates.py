"""Leg relabelling between floating-base and stance-rooted (pinned) coordinates (the relabelling
round trip).

The functions of :mod:`crane_dynamics.coordinates` are checked against Pinocchio's forward kinematics
of the floating URDF model and against the hand-written map of :mod:`tests.lagrangian_reference`.
All tolerances are rounding-level: every map here is exact (linear maps and a few sines/cosines of
O(1) angles on O(1 m) lengths), so 1e-12 leaves ~3 orders of margin over double rounding and any
modelling error (a sign, a swapped joint) shows up at O(0.1).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.coordinates import (
    LEFT,
    RELABEL,
    RIGHT,
    TORQUE_MAP,
    floating_from_pinned,
    hip_from_pinned,
    joint_angles_from_pinned,
    pinned_from_floating,
    swing_foot_from_pinned,
)
from crane_dynamics.exceptions import StateError
from crane_dynamics.model import FOOT_FRAMES

try:  # rootdir-relative package import, or tests/ on sys.path (pytest's default "prepend" mode)
    from tests import lagrangian_reference as ref
except ImportError:  # pragma: no cover - depends on how pytest was started
    import lagrangian_reference as ref

#: Rounding-level tolerance for positions [m], velocities [m/s], angles [rad] (see module docstring).
ATOL = 1e-12
N_STATES = 25

#: The swap of legs in pinned coordinates, derived by hand: the old swing shank (absolute "down" angle
#: a+b+c+d+e) is the new stance shank pointing up from its foot; the new stance knee/hip are minus the old
#: swing knee/hip, the new swing hip/knee are minus the old stance hip/knee.
SWAP = np.array(
    [
        [1, 1, 1, 1, 1],
        [0, 0, 0, 0, -1],
        [0, 0, 0, -1, 0],
        [0, 0, -1, 0, 0],
        [0, -1, 0, 0, 0],
    ],
    dtype=float,
)


def _pinned_states(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Random pinned states (qp, vp) over walking-like ranges and random stance-foot positions."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        qp = rng.uniform([-0.6, -1.2, -1.0, -1.5, 0.0], [0.6, 0.0, 1.0, 1.5, 1.8])
        vp = rng.uniform(-4.0, 4.0, 5)
        foot = rng.uniform([-2.0, -0.2], [2.0, 0.2])
        out.append((qp, vp, foot))
    return out


def _foot_position(model: pin.Model, data: pin.Data, q: np.ndarray, leg: int) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    return np.array(data.oMf[model.getFrameId(FOOT_FRAMES[leg])].translation[[0, 2]])


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_floating_from_pinned_matches_hand_map(stance: int, crane) -> None:
    """``floating_from_pinned`` equals the independent hand-written map of the reference (1e-12)."""
    for qp, vp, foot in _pinned_states(N_STATES, seed=1):
        q, v = floating_from_pinned(qp, vp, stance, foot, crane.params)
        q_ref, v_ref = ref.pinned_to_floating(qp, vp, ("left", "right")[stance], tuple(foot))
        np.testing.assert_allclose(q, q_ref, rtol=0, atol=ATOL)
        np.testing.assert_allclose(v, v_ref, rtol=0, atol=ATOL)


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_round_trip_pinned_floating_swap_pinned(stance: int, crane) -> None:
    """pinned -> floating -> pinned (same stance) is the identity; with the other stance it is SWAP;
    and floating from the swapped pinned state, rooted at the old swing foot, is the same floating state.
    """
    model, data = crane.floating, crane.floating.createData()
    other = 1 - stance
    for qp, vp, foot in _pinned_states(N_STATES, seed=2):
        q, v = floating_from_pinned(qp, vp, stance, foot, crane.params)
        qp_back, vp_back = pinned_from_floating(q, v, stance)
        np.testing.assert_allclose(qp_back, qp, rtol=0, atol=ATOL)
        np.testing.assert_allclose(vp_back, vp, rtol=0, atol=ATOL)
        # Swap: root the chain at the other foot.
        qp_sw, vp_sw = pinned_from_floating(q, v, other)
        np.testing.assert_allclose(qp_sw, SWAP @ qp, rtol=0, atol=ATOL, err_msg="swap of positions")
        np.testing.assert_allclose(vp_sw, SWAP @ vp, rtol=0, atol=ATOL, err_msg="swap of velocities")
        new_foot = _foot_position(model, data, q, other)
        np.testing.assert_allclose(swing_foot_from_pinned(qp, foot, crane.params), new_foot, atol=ATOL)
        q2, v2 = floating_from_pinned(qp_sw, vp_sw, other, new_foot, crane.params)
        np.testing.assert_allclose(q2, q, rtol=0, atol=ATOL, err_msg="floating after swap")
        # Velocities: the swapped chain's stance foot is the old swing foot, which moves in general, so
        # the floating velocity differs by exactly that foot's velocity in the hip rows and nowhere else.
        pin.computeJointJacobians(model, data, q)
        j_new = pin.getFrameJacobian(
            model, data, model.getFrameId(FOOT_FRAMES[other]), pin.LOCAL_WORLD_ALIGNED
        )
        foot_vel = (j_new @ v)[[0, 2]]
        np.testing.assert_allclose(v2[2:], v[2:], rtol=0, atol=ATOL)
        np.testing.assert_allclose(v2[:2], v[:2] - foot_vel, rtol=0, atol=1e-11)  # |v| ~ 10: 1e-11
    np.testing.assert_allclose(SWAP @ SWAP, np.eye(5), atol=0)  # the swap is an involution


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_stance_foot_at_rest_in_floating_coordinates(stance: int, crane) -> None:
    """For any pinned velocity, the floating model's stance-foot frame velocity is 0 (1e-11 m/s: rounding
    on |v| up to ~10 m/s) and its position is the given stance foot (1e-12 m)."""
    model, data = crane.floating, crane.floating.createData()
    fid = model.getFrameId(FOOT_FRAMES[stance])
    for qp, vp, foot in _pinned_states(N_STATES, seed=3):
        q, v = floating_from_pinned(qp, vp, stance, foot, crane.params)
        np.testing.assert_allclose(_foot_position(model, data, q, stance), foot, rtol=0, atol=ATOL)
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[:3] @ v, 0.0, rtol=0, atol=1e-11)


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_swing_foot_and_hip_match_pinocchio(stance: int, crane) -> None:
    """``swing_foot_from_pinned`` and ``hip_from_pinned`` against FK of the floating URDF model and of the
    pinned chain (positions 1e-12 m, hip velocity against the frame velocity 1e-11 m/s)."""
    fm, fd = crane.floating, crane.floating.createData()
    pm, pd = crane.pinned, crane.pinned.createData()
    for qp, vp, foot in _pinned_states(N_STATES, seed=4):
        q, v = floating_from_pinned(qp, vp, stance, foot, crane.params)
        swing = swing_foot_from_pinned(qp, foot, crane.params)
        np.testing.assert_allclose(swing, _foot_position(fm, fd, q, 1 - stance), rtol=0, atol=ATOL)
        pin.forwardKinematics(pm, pd, qp, vp)
        pin.updateFramePlacements(pm, pd)
        off = np.asarray(foot)
        np.testing.assert_allclose(
            swing, pd.oMf[pm.getFrameId("swing_foot")].translation[[0, 2]] + off, rtol=0, atol=ATOL
        )
        hip, hip_vel = hip_from_pinned(qp, vp, foot, crane.params)
        np.testing.assert_allclose(hip, pd.oMf[pm.getFrameId("hip")].translation[[0, 2]] + off, atol=ATOL)
        frame_vel = pin.getFrameVelocity(pm, pd, pm.getFrameId("hip"), pin.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(hip_vel, frame_vel[[0, 2]], rtol=0, atol=1e-11)
        np.testing.assert_allclose(hip, q[:2], rtol=0, atol=ATOL)
        # Pitch and joints from pinned: the inverse of the relabelling matrix.
        np.testing.assert_allclose(joint_angles_from_pinned(qp, stance), q[2:], rtol=0, atol=ATOL)


def test_vectorised_floating_from_pinned_matches_scalar(crane) -> None:
    """The (N, 5) path with mixed stance labels gives the per-sample results exactly (1e-15)."""
    states = _pinned_states(10, seed=5)
    qp = np.array([s[0] for s in states])
    vp = np.array([s[1] for s in states])
    feet = np.array([s[2] for s in states])
    stance = np.arange(10) % 2
    q, v = floating_from_pinned(qp, vp, stance, feet, crane.params)
    for i in range(10):
        qi, vi = floating_from_pinned(qp[i], vp[i], int(stance[i]), feet[i], crane.params)
        np.testing.assert_allclose(q[i], qi, rtol=0, atol=1e-15)
        np.testing.assert_allclose(v[i], vi, rtol=0, atol=1e-15)


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_torque_map_preserves_power(stance: int) -> None:
    """``tau . dq_joints == tau_p . vp`` for random torques and velocities (1e-12 relative: the maps are
    exact 0/+-1 matrices), and the pinned pivot (foot) gets no torque from the joint torques."""
    rng = np.random.default_rng(6)
    T = RELABEL[stance]
    for _ in range(50):
        tau = rng.uniform(-30.0, 30.0, 4)
        v = rng.uniform(-5.0, 5.0, 7)
        vp = T @ v[2:]
        tau_p = TORQUE_MAP[stance] @ tau
        power = float(tau @ v[3:])
        assert float(tau_p @ vp) == pytest.approx(power, rel=1e-12, abs=1e-12)
    # The point foot has no ankle motor: the generalised force on the pivot coordinate (row 0) must be
    # exactly zero for any joint torque (pitch and joints depend on the pivot only through pitch).
    np.testing.assert_array_equal(TORQUE_MAP[stance][0], np.zeros(4))


@pytest.mark.parametrize("stance", [-1, 2])
def test_bad_stance_label_raises(stance: int) -> None:
    """Stance labels other than 0/1 raise StateError (not IndexError, and -1 must not mean "right")."""
    try:
        pinned_from_floating(np.zeros(7), np.zeros(7), stance)
    except StateError:
        return
    except Exception as err:  # noqa: BLE001 - the point is which exception
        pytest.fail(
            f"pinned_from_floating(stance={stance}) raised {type(err).__name__}: {err}; expected StateError"
        )
    pytest.fail(f"pinned_from_floating(stance={stance}) returned silently (indexed RELABEL[{stance}])")
