"""Damped least squares (the paper's eq. 6) and DLS followed by clipping to the joint limits.

    Δq = (JᵀJ + λ_eff² I)⁻¹ Jᵀ e                                                           (eq. 6)

With ``λ = μ = 0`` this is the direct (undamped) inverse ``Δq = J⁻¹ e`` of a square Jacobian, the
baseline of the paper's Fig. 3.
"""

from __future__ import annotations

import numpy as np

from crane_ik.methods.base import IKMethod, StepStatus, add_to_diagonal


def damped_least_squares_step(
    jacobian: np.ndarray, error_m: np.ndarray, damping_squared: float
) -> tuple[np.ndarray, StepStatus]:
    """Solve ``(JᵀJ + λ² I) Δq = Jᵀ e`` [rad]; the minimum-norm least-squares step when it is singular."""
    hessian = jacobian.T @ jacobian
    if damping_squared > 0.0:
        add_to_diagonal(hessian, damping_squared)
    gradient = jacobian.T @ error_m
    try:
        return np.linalg.solve(hessian, gradient), StepStatus.OK
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(jacobian, error_m, rcond=None)[0], StepStatus.SINGULAR


class DampedLeastSquares(IKMethod):
    """``dls``: eq. 6, no limits (``limits`` are optional and only used to check the start).

    With ``lm_damping=0`` the step is eq. 6 verbatim (constant λ). The default μ = 0.1 adds the fading
    Levenberg–Marquardt term of every method (``λ_eff² = λ² + μ‖e‖²``): far from the target it keeps the
    first steps from a straight knee bounded; at the target it vanishes, so the fixed point is unchanged.
    """

    name = "dls"
    enforces_limits = False
    requires_limits = False

    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        return damped_least_squares_step(jacobian, error_m, self.damping_squared(error_m, damping_scale))


class ClippedDampedLeastSquares(IKMethod):
    """``dls-clip``: eq. 6, then ``q + Δq`` clipped joint-wise to ``[q_min, q_max]``.

    The result always lies in the box, but it is not the constrained optimum of eq. 7: clipping one joint
    does not let the others compensate within the same step (they do over the following iterations).
    """

    name = "dls-clip"
    enforces_limits = True

    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        step, status = damped_least_squares_step(
            jacobian, error_m, self.damping_squared(error_m, damping_scale)
        )
        q_new = q_rad + step
        clipped = np.minimum(np.maximum(q_new, self._lower), self._upper)
        if np.any(clipped != q_new):
            return clipped - q_rad, StepStatus.LIMITED
        return step, status
