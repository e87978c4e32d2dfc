"""The paper's constrained DLS, eq. 10 with Φ(q) of eq. 13–14, implemented exactly as written.

    Δq = (JᵀJ + λ² I + Φ(q))⁻¹ Jᵀ Δp                                                      (eq. 10)
    Φ(q) = diag(φ_1(q_1), …, φ_n(q_n)),    φ_i(q_i) = k (q_i − q_min,i)(q_max,i − q_i)     (eq. 13–14)

with ``k`` [m²/rad⁴] the weighting coefficient. What Φ really does (tested in ``tests/test_ik_methods.py``
and shown in ``notebooks/02_ik_singularity_constraints.py``): φ_i is *largest at mid-range*
(``k (q_max − q_min)² / 4``), *zero at both limits* and *negative outside them*. It is therefore extra
damping in the middle of the range, none at the limits, and negative damping beyond them, where
``JᵀJ + λ² I + Φ`` can become indefinite or singular. Since damping only rescales the step, a fixed point
still needs ``Jᵀ Δp = 0``: Φ never moves the solution and cannot hold a limit that the target requires
crossing. It is not a barrier, despite the paper's sentence that "the value of the constraint function
increases" near the boundary.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import InvalidOptionError
from crane_ik.methods.base import IKMethod, StepStatus, add_to_diagonal


def paper_phi_diagonal(q_rad: np.ndarray, limits: JointLimits, gain: float) -> np.ndarray:
    """Diagonal of Φ(q) (eq. 13–14): ``k (q − q_min)(q_max − q)`` per joint [m²/rad²]."""
    return gain * (q_rad - limits.lower_rad) * (limits.upper_rad - q_rad)


class PaperPhiDampedLeastSquares(IKMethod):
    """``dls-phi``: eq. 10 with the paper's Φ(q), constant λ (no Levenberg–Marquardt term by default).

    Args:
        limits: the box [q_min, q_max] of eq. 14 [rad].
        damping: λ [m/rad].
        phi_gain: k of eq. 14 [m²/rad⁴].
        lm_damping: μ [1/rad²]; 0 (the paper's form) by default.
    """

    name = "dls-phi"
    enforces_limits = False
    paper_iteration = True

    def __init__(
        self,
        limits: JointLimits | None = None,
        damping: float = 1e-4,
        phi_gain: float = 0.1,
        lm_damping: float = 0.0,
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        if not np.isfinite(phi_gain):
            raise InvalidOptionError(f"phi_gain must be finite, got {phi_gain}")
        self.phi_gain = float(phi_gain)

    def matrix(self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray) -> np.ndarray:
        """The matrix ``JᵀJ + λ² I + Φ(q)`` of eq. 10 [m²/rad²]."""
        hessian = jacobian.T @ jacobian
        phi = paper_phi_diagonal(q_rad, self.limits, self.phi_gain)
        return add_to_diagonal(hessian, self.damping_squared(error_m) + phi)

    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        phi = paper_phi_diagonal(q_rad, self.limits, self.phi_gain)
        hessian = jacobian.T @ jacobian
        add_to_diagonal(hessian, self.damping_squared(error_m, damping_scale) + phi)
        gradient = jacobian.T @ error_m
        try:
            step = np.linalg.solve(hessian, gradient)
        except np.linalg.LinAlgError:
            return np.linalg.lstsq(hessian, gradient, rcond=None)[0], StepStatus.SINGULAR
        # JᵀJ + λ²I is positive semi-definite, so only a negative φ_i (a joint outside its range) can
        # make the matrix indefinite.
        if np.any(phi < 0.0) and np.linalg.eigvalsh(hessian)[0] <= 0.0:
            return step, StepStatus.INDEFINITE
        return step, StepStatus.OK

    def __repr__(self) -> str:
        return f"PaperPhiDampedLeastSquares(damping={self.damping}, phi_gain={self.phi_gain})"
