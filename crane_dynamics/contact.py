r"""Force of the ground on the stance foot during single support, and the unilateral-contact checks.

The pinned chain treats the stance foot as a pivot that can pull on the ground with any force. A point
foot can only push, inside its friction cone. The force the pivot transmits is the rate of change of the
robot's linear momentum minus gravity (Newton's second law for the whole robot):

.. math::

    f = m\,(\ddot c - g) \quad [\mathrm{N}], \qquad g = (0, -9.81)\ \mathrm{m/s^2},

with :math:`\ddot c` the centre-of-mass acceleration of the pinned chain under the joint torques, from
``pin.aba`` and ``pin.centerOfMass(model, data, q, v, a)``. It is affine in the joint torques,

.. math::

    f(\tau) = f_0 + B\,\tau, \qquad B = m\, J_c\, M^{-1} T_s^{-T} \quad (2 \times 4),

(:func:`stance_affine`), which is what a contact-aware controller needs. The tests check both
against the floating model's contact KKT system ``M a + h = S^T tau + J^T f``, ``J a = -J̇ v``.

A contact is valid when :math:`f_z \ge f_{z,\min}` (no pull: else the foot **lifts off**) and
:math:`|f_x| \le \mu f_z` (inside the cone: else it **slips**).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from crane_dynamics.events import EventKind

#: Row indices of x and z in pinocchio's 3-vectors.
_XZ = [0, 2]


def stance_force_from_acceleration(
    model: pin.Model, data: pin.Data, qp: np.ndarray, vp: np.ndarray, ap: np.ndarray, mass_kg: float
) -> np.ndarray:
    """Ground force on the stance foot ``(f_x, f_z)`` [N] given the pinned accelerations ``ap``.

    Args:
        model, data: the pinned model (its gravity is the world's) and a Data for it.
        qp, vp, ap: pinned coordinates [rad], velocities [rad/s] and accelerations [rad/s²] (5,).
        mass_kg: total mass [kg].
    """
    pin.centerOfMass(model, data, qp, vp, ap)
    return mass_kg * (data.acom[0][_XZ] - model.gravity.linear[_XZ])


def stance_force(
    model: pin.Model, data: pin.Data, qp: np.ndarray, vp: np.ndarray, tau_p: np.ndarray, mass_kg: float
) -> np.ndarray:
    """Ground force on the stance foot ``(f_x, f_z)`` [N] under the pinned torques ``tau_p`` [N m]."""
    ap = pin.aba(model, data, qp, vp, tau_p)
    return stance_force_from_acceleration(model, data, qp, vp, ap, mass_kg)


class StanceAffine(NamedTuple):
    """Single-support quantities affine in the joint torques ``tau`` (q1..q4) [N m], at one state.

    Attributes:
        f0: stance-foot force with zero torque (2,) [N]; ``f(tau) = f0 + force_per_torque @ tau``.
        force_per_torque: (2, 4) [N / (N m)].
        ap0: pinned accelerations with zero torque (5,) [rad/s²]; ``ap(tau) = ap0 + ap_per_torque @ tau``.
        ap_per_torque: (5, 4) [rad/s² / (N m)].
    """

    f0: np.ndarray
    force_per_torque: np.ndarray
    ap0: np.ndarray
    ap_per_torque: np.ndarray


def stance_affine(
    model: pin.Model,
    data: pin.Data,
    qp: np.ndarray,
    vp: np.ndarray,
    torque_map: np.ndarray,
    mass_kg: float,
) -> StanceAffine:
    """The stance-foot force and the pinned accelerations as affine functions of the joint torques.

    Args:
        model, data: the pinned model and a Data for it.
        qp, vp: pinned state (5,).
        torque_map: (5, 4) map from joint torques q1..q4 to pinned torques (``TORQUE_MAP[stance]``).
        mass_kg: total mass [kg].
    """
    ap0 = pin.aba(model, data, qp, vp, np.zeros(model.nv))
    f0 = stance_force_from_acceleration(model, data, qp, vp, ap0, mass_kg)
    minv = pin.computeMinverse(model, data, qp)
    ap_per_torque = (np.triu(minv) + np.triu(minv, 1).T) @ torque_map
    jcom = pin.jacobianCenterOfMass(model, data, qp)[_XZ]
    return StanceAffine(f0, mass_kg * (jcom @ ap_per_torque), ap0, ap_per_torque)


def standing_foot_forces(
    model: pin.Model, q: np.ndarray, friction_mu: float = 0.8, force_weight: float = 1e-4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Static double support at rest: joint torques and both feet's ground forces that hold pose ``q``.

    The floating model's static balance ``G(q) = S^T tau + J_L^T f_L + J_R^T f_R`` has 7 equations and 8
    unknowns: one free parameter, how the weight is shared. Among the solutions with both feet pushing
    inside their friction cones (``f_z >= 0``, ``|f_x| <= mu f_z``) it returns the one with the smallest
    ``|tau|² + force_weight (|f_L|² + |f_R|²)`` (a 1-D problem, solved exactly).

    Args:
        model: the floating model (PX, PZ, RY root).
        q: floating coordinates (7,) of a pose with both feet on the ground.
        friction_mu: friction coefficient [-].
        force_weight: weight of the forces against the torques in the objective [(N m)²/N²].

    Returns:
        ``tau`` (4,) [N m], ``f_left`` (2,) and ``f_right`` (2,) ``(f_x, f_z)`` [N].

    Raises:
        StateError: no sharing of the weight keeps both feet pushing inside their cones.
    """
    from crane_dynamics.exceptions import StateError
    from crane_dynamics.model import FOOT_FRAMES

    data = model.createData()
    gravity = pin.computeGeneralizedGravity(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jac = [
        pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[_XZ, :]
        for f in FOOT_FRAMES
    ]
    selection = np.zeros((model.nv, 4))
    selection[3:, :] = np.eye(4)
    a = np.hstack([selection, jac[0].T, jac[1].T])  # (7, 8)
    particular = np.linalg.lstsq(a, gravity, rcond=None)[0]
    null = np.linalg.svd(a)[2][-1]  # A null = 0 (rank 7)
    # Cone rows on (f_L, f_R) as g . x >= 0, each linear in the free parameter z of x = p + z n.
    lo, hi = -np.inf, np.inf
    for k in (4, 6):  # f_x, f_z of each foot
        for row in ((0.0, 1.0), (-1.0, friction_mu), (1.0, friction_mu)):
            g = np.zeros(8)
            g[k], g[k + 1] = row
            c0, c1 = g @ particular, g @ null
            if abs(c1) < 1e-14:
                if c0 < -1e-9:
                    lo, hi = np.inf, -np.inf
            elif c1 > 0:
                lo = max(lo, -c0 / c1)
            else:
                hi = min(hi, -c0 / c1)
    if lo > hi:
        pin.centerOfMass(model, data, q)
        feet = sorted(float(data.oMf[model.getFrameId(f)].translation[0]) for f in FOOT_FRAMES)
        raise StateError(
            "no sharing of the weight keeps both feet pushing inside their friction cones: the centre of "
            f"mass is at x = {float(data.com[0][0]):.4f} m, the feet at x = {feet[0]:.4f} and "
            f"{feet[1]:.4f} m (a pose can stand at rest only with the centre of mass between its feet)"
        )
    w = np.array([1.0] * 4 + [force_weight] * 4)
    z = -float((w * particular) @ null) / float((w * null) @ null)
    x = particular + min(max(z, lo), hi) * null
    return x[:4], x[4:6], x[6:8]


def friction_ratio(force_xz: np.ndarray) -> float:
    """``|f_x| / f_z`` [-]; inf when ``f_z <= 0`` (no cone can hold a pull or a zero normal force with a
    tangential one), 0 for a zero force."""
    fx, fz = float(force_xz[0]), float(force_xz[1])
    if fz > 0.0:
        return abs(fx) / fz
    return 0.0 if fx == 0.0 and fz == 0.0 else float("inf")


def contact_violation(
    force_xz: np.ndarray, friction_mu: float, min_normal_force_n: float = 0.0
) -> str | None:
    """``"lift_off"`` if the foot would pull (``f_z < min``), ``"slip"`` if outside the cone, else None."""
    fx, fz = float(force_xz[0]), float(force_xz[1])
    if not fz >= min_normal_force_n:  # also catches NaN
        return EventKind.LIFT_OFF
    if abs(fx) > friction_mu * fz:
        return EventKind.SLIP
    return None


__all__ = [
    "contact_violation",
    "friction_ratio",
    "standing_foot_forces",
    "StanceAffine",
    "stance_affine",
    "stance_force",
    "stance_force_from_acceleration",
]
