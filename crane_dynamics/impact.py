"""Rigid, plastic, instantaneous impact at touchdown (Westervelt/Grizzle), through Pinocchio.

``pin.impulseDynamics`` on the floating model with the x and z rows of the new stance foot's Jacobian
solves ``M (v+ - v-) = J^T impulse`` with ``J v+ = 0``; the impulse [N s] lands in ``data.impulse_c``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from crane_dynamics.model import FOOT_FRAMES

#: Row indices of x and z in a 6-row LOCAL_WORLD_ALIGNED frame Jacobian.
XZ_ROWS = [0, 2]


@dataclass
class ImpactResult:
    """Outcome of one impact.

    Attributes:
        v_plus: floating velocity after impact (7,).
        impulse_ns: contact impulse on the new stance foot (x, z) [N s].
        kinetic_energy_loss_j: T(v-) - T(v+) [J] (>= 0 for a plastic impact).
        trailing_foot_velocity_mps: old stance foot velocity after impact (x, z) [m/s].
        valid: all validity checks hold.
        problems: names of the failed checks: ``"pulling_impulse"``, ``"slip"``, ``"no_liftoff"``.
    """

    v_plus: np.ndarray
    impulse_ns: np.ndarray
    kinetic_energy_loss_j: float
    trailing_foot_velocity_mps: np.ndarray
    valid: bool
    problems: list[str] = field(default_factory=list)


def foot_jacobian_xz(model: pin.Model, data: pin.Data, q: np.ndarray, foot: str) -> np.ndarray:
    """(2, 7) Jacobian of a foot's (x, z) position in the world frame."""
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, model.getFrameId(foot), pin.LOCAL_WORLD_ALIGNED)
    return J[XZ_ROWS, :]


def rigid_impact(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v_minus: np.ndarray,
    new_stance: int,
    friction_mu: float,
) -> ImpactResult:
    """Plastic impact of the foot ``FOOT_FRAMES[new_stance]`` with the ground.

    Args:
        model, data: floating model and a Data used only for this computation.
        q: configuration at impact (7,), continuous through the impact.
        v_minus: velocity before impact (7,) [m/s, rad/s].
        new_stance: 0 left, 1 right: the foot that lands.
        friction_mu: Coulomb friction coefficient for the slip check.
    """
    J = foot_jacobian_xz(model, data, q, FOOT_FRAMES[new_stance])
    v_plus = np.array(pin.impulseDynamics(model, data, q, v_minus, J, 0.0, 0.0))
    impulse = np.array(data.impulse_c, dtype=float).reshape(2)
    M = np.triu(data.M) + np.triu(data.M, 1).T  # crba fills the upper triangle only
    ke_minus = 0.5 * float(v_minus @ M @ v_minus)
    ke_plus = 0.5 * float(v_plus @ M @ v_plus)
    J_trailing = foot_jacobian_xz(model, data, q, FOOT_FRAMES[1 - new_stance])
    trailing = J_trailing @ v_plus
    problems = []
    if impulse[1] <= 0.0:
        problems.append("pulling_impulse")
    elif abs(impulse[0]) > friction_mu * impulse[1]:
        problems.append("slip")
    if trailing[1] <= 0.0:
        problems.append("no_liftoff")
    return ImpactResult(
        v_plus=v_plus,
        impulse_ns=impulse,
        kinetic_energy_loss_j=ke_minus - ke_plus,
        trailing_foot_velocity_mps=trailing,
        valid=not problems,
        problems=problems,
    )
