"""Relabelling between floating-base coordinates and the stance-rooted (pinned) chain.

Floating: ``q = (x, z, pitch, q1, q2, q3, q4)`` (hip position [m], torso pitch [rad], left hip, left knee,
right hip, right knee [rad]), exactly the coordinates of ``urdf/crane.urdf`` with a PX-PZ-RY root.

Pinned (stance leg ``s``, swing leg ``w``): ``qp = (pitch + h_s + k_s, -k_s, -h_s, h_w, k_w)``.
The map from ``(pitch, q1..q4)`` to ``qp`` is linear, ``qp = T_s (pitch, q1..q4)``, and the same for
velocities; joint torques map as ``tau_p = T_s^{-T} (0, tau1..tau4)``, i.e. the stance joints' signs flip
when the chain is re-rooted at the stance foot. The hip position follows from the stance foot position
and the pinned angles.

Stance labels: 0 = left leg on the ground, 1 = right leg on the ground.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.exceptions import StateError
from crane_dynamics.model import CraneParameters

LEFT, RIGHT = 0, 1


def _relabel_matrix(stance: int) -> np.ndarray:
    """``T_s``: (pitch, q1, q2, q3, q4) -> pinned coordinates."""
    if stance not in (LEFT, RIGHT):
        raise StateError(f"stance must be 0 (left) or 1 (right), got {stance!r}")
    hs, ks, hw, kw = (1, 2, 3, 4) if stance == LEFT else (3, 4, 1, 2)
    T = np.zeros((5, 5))
    T[0, [0, hs, ks]] = 1.0
    T[1, ks] = -1.0
    T[2, hs] = -1.0
    T[3, hw] = 1.0
    T[4, kw] = 1.0
    return T


RELABEL = (_relabel_matrix(LEFT), _relabel_matrix(RIGHT))
RELABEL_INV = tuple(np.linalg.inv(T) for T in RELABEL)
#: ``tau_p = TORQUE_MAP[s] @ tau (4,)``: the joint-torque columns of ``T_s^{-T}``.
TORQUE_MAP = tuple(np.linalg.inv(T).T[:, 1:] for T in RELABEL)
#: ``tau (4,) = JOINT_FROM_PINNED_TORQUE[s] @ tau_p``, valid for tau_p with a zero pivot torque.
JOINT_FROM_PINNED_TORQUE = tuple(T.T[1:, :] for T in RELABEL)


def check_stance(stance: object) -> int:
    """The stance label as an int; raises StateError unless it is 0 (left) or 1 (right)."""
    if isinstance(stance, bool) or stance not in (LEFT, RIGHT):
        raise StateError(f"stance must be 0 (left) or 1 (right), got {stance!r}")
    return int(stance)  # type: ignore[call-overload]


def joint_angles_from_pinned(qp: np.ndarray, stance: int) -> np.ndarray:
    """``(pitch, q1..q4)`` from pinned coordinates (works on (..., 5) arrays)."""
    stance = check_stance(stance)
    return np.asarray(qp) @ RELABEL_INV[stance].T


def pinned_from_floating(q: np.ndarray, v: np.ndarray, stance: int) -> tuple[np.ndarray, np.ndarray]:
    """Pinned ``(qp, vp)`` for the given stance leg from floating ``(q, v)`` (7,) each."""
    T = RELABEL[check_stance(stance)]
    return T @ np.asarray(q)[2:], T @ np.asarray(v)[2:]


def hip_from_pinned(
    qp: np.ndarray, vp: np.ndarray, stance_foot_xz: np.ndarray, params: CraneParameters
) -> tuple[np.ndarray, np.ndarray]:
    """Hip position [m] and velocity [m/s] from the pinned state; works on (N, 5) arrays too."""
    qp, vp = np.asarray(qp), np.asarray(vp)
    a, ab = qp[..., 0], qp[..., 0] + qp[..., 1]
    da, dab = vp[..., 0], vp[..., 0] + vp[..., 1]
    ls, lt = params.shank.length_m, params.thigh.length_m
    foot = np.asarray(stance_foot_xz, dtype=float)
    pos = np.stack([ls * np.sin(a) + lt * np.sin(ab), ls * np.cos(a) + lt * np.cos(ab)], axis=-1) + foot
    vel = np.stack(
        [ls * np.cos(a) * da + lt * np.cos(ab) * dab, -ls * np.sin(a) * da - lt * np.sin(ab) * dab], axis=-1
    )
    return pos, vel


def floating_from_pinned(
    qp: np.ndarray,
    vp: np.ndarray,
    stance: int | np.ndarray,
    stance_foot_xz: np.ndarray,
    params: CraneParameters,
) -> tuple[np.ndarray, np.ndarray]:
    """Floating ``(q, v)`` from the pinned state; vectorised over leading dimensions.

    Args:
        qp, vp: pinned positions/velocities, shape (5,) or (N, 5).
        stance: stance label, scalar or (N,).
        stance_foot_xz: stance foot position [m], shape (2,) or (N, 2).
        params: planar parameters.
    """
    qp, vp = np.atleast_2d(qp), np.atleast_2d(vp)
    stance_arr = np.broadcast_to(np.asarray(stance), qp.shape[:1])
    if not np.all((stance_arr == LEFT) | (stance_arr == RIGHT)):
        raise StateError(f"stance labels must be 0 (left) or 1 (right), got {np.unique(stance_arr)}")
    joints_q = np.empty_like(qp)
    joints_v = np.empty_like(vp)
    for s in (LEFT, RIGHT):
        mask = stance_arr == s
        joints_q[mask] = qp[mask] @ RELABEL_INV[s].T
        joints_v[mask] = vp[mask] @ RELABEL_INV[s].T
    pos, vel = hip_from_pinned(qp, vp, np.atleast_2d(stance_foot_xz), params)
    q = np.concatenate([pos, joints_q], axis=1)
    v = np.concatenate([vel, joints_v], axis=1)
    if np.ndim(stance) == 0 and q.shape[0] == 1:
        return q[0], v[0]
    return q, v


def swing_foot_from_pinned(qp: np.ndarray, stance_foot_xz: np.ndarray, params: CraneParameters) -> np.ndarray:
    """Swing-foot position [m] (fast planar FK, checked against Pinocchio in the tests)."""
    a = qp[0]
    ab = a + qp[1]
    abcd = ab + qp[2] + qp[3]
    abcde = abcd + qp[4]
    ls, lt = params.shank.length_m, params.thigh.length_m
    return np.array(
        [
            stance_foot_xz[0] + ls * np.sin(a) + lt * np.sin(ab) - lt * np.sin(abcd) - ls * np.sin(abcde),
            stance_foot_xz[1] + ls * np.cos(a) + lt * np.cos(ab) - lt * np.cos(abcd) - ls * np.cos(abcde),
        ]
    )
