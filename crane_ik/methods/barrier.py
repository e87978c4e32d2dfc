"""DLS with a joint-limit barrier that keeps every joint strictly inside its limits.

Two parts, both standard:

1. Chan & Dubey's weighted damping (IEEE T-RA 11(2), 1995). The performance criterion

       H(q) = Σ_i (q_max,i − q_min,i)² / (4 (q_max,i − q_i)(q_i − q_min,i))

   is 1 at mid-range and grows without bound at a limit. Joint ``i`` gets extra damping
   ``b_i = k |∂H/∂q_i|`` [m²/rad²] only while the tentative (plain DLS) step moves it *towards* the
   nearer limit, so a joint is never held back when it moves away:

       Δq = (JᵀJ + λ_eff² I + diag(b))⁻¹ Jᵀ e

2. A fraction-to-boundary rule (interior-point methods): the whole step is scaled by the largest
   ``α ∈ (0, 1]`` with ``q + α Δq`` no closer to any limit than ``(1 − τ)`` of the current distance.
   A start strictly inside therefore stays strictly inside; a joint sitting on a limit can only leave it.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import InvalidOptionError
from crane_ik.methods.base import IKMethod, StepStatus, add_to_diagonal
from crane_ik.methods.dls import damped_least_squares_step


def chan_dubey_gradient(q_rad: np.ndarray, limits: JointLimits) -> np.ndarray:
    """``∂H/∂q_i = r_i² (2 q_i − q_max,i − q_min,i) / (4 (q_max,i − q_i)² (q_i − q_min,i)²)`` [1/rad].

    Infinite at a limit; positive towards the upper limit, negative towards the lower one.
    """
    lo, hi = limits.lower_rad, limits.upper_rad
    with np.errstate(divide="ignore", invalid="ignore"):
        grad = (hi - lo) ** 2 * (2.0 * q_rad - hi - lo) / (4.0 * (hi - q_rad) ** 2 * (q_rad - lo) ** 2)
    return np.nan_to_num(grad, nan=0.0, posinf=np.inf, neginf=-np.inf)


class BarrierDampedLeastSquares(IKMethod):
    """``dls-barrier``: Chan–Dubey barrier damping plus a fraction-to-boundary step rule.

    Args:
        limits: joint box [rad].
        damping: λ [m/rad].
        lm_damping: μ [1/rad²].
        barrier_gain: k scaling ``|∂H/∂q|`` into damping [m²/rad]. Larger values brake earlier: with
            1e-4 a tenth of the reachable benchmark targets whose knee lies within ≈ 0.1 rad of its lower
            limit were not reached in 100 iterations; 1e-6 (default) brakes only within a few mrad, and
            the fraction-to-boundary rule keeps the guarantee either way.
        boundary_fraction: τ ∈ (0, 1): the most of the remaining distance to a limit one step may use.
    """

    name = "dls-barrier"
    enforces_limits = True

    def __init__(
        self,
        limits: JointLimits | None = None,
        damping: float = 1e-4,
        lm_damping: float = 0.1,
        barrier_gain: float = 1e-6,
        boundary_fraction: float = 0.9,
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        if not (np.isfinite(barrier_gain) and barrier_gain >= 0.0):
            raise InvalidOptionError(f"barrier_gain must be a finite number >= 0, got {barrier_gain}")
        if not 0.0 < boundary_fraction < 1.0:
            raise InvalidOptionError(f"boundary_fraction must lie in (0, 1), got {boundary_fraction}")
        self.barrier_gain = float(barrier_gain)
        self.boundary_fraction = float(boundary_fraction)

    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        lam2 = self.damping_squared(error_m, damping_scale)
        tentative, status = damped_least_squares_step(jacobian, error_m, lam2)
        grad = chan_dubey_gradient(q_rad, self.limits)
        towards_limit = tentative * grad > 0.0
        limited = bool(np.any(towards_limit))
        if limited:
            extra = np.where(towards_limit, self.barrier_gain * np.abs(grad), 0.0)
            frozen = ~np.isfinite(extra)  # on a limit and pushing into it: the joint does not move
            hessian = jacobian.T @ jacobian
            add_to_diagonal(hessian, lam2 + np.where(frozen, 0.0, extra))
            step = np.zeros_like(q_rad)
            free = ~frozen
            if np.any(free):
                sub = hessian[np.ix_(free, free)]
                try:
                    step[free] = np.linalg.solve(sub, (jacobian.T @ error_m)[free])
                except np.linalg.LinAlgError:
                    step[free] = np.linalg.lstsq(jacobian[:, free], error_m, rcond=None)[0]
                    status = StepStatus.SINGULAR
        else:
            step = tentative
        # Fraction to the boundary: never use more than τ of the distance left to a limit.
        room = np.where(step > 0.0, self._upper - q_rad, np.where(step < 0.0, q_rad - self._lower, np.inf))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(
                step != 0.0, self.boundary_fraction * np.maximum(room, 0.0) / np.abs(step), np.inf
            )
        alpha = float(min(1.0, np.min(ratio)))
        if alpha < 1.0:
            return alpha * step, StepStatus.LIMITED
        return step, StepStatus.LIMITED if limited else status

    def __repr__(self) -> str:
        return (
            f"BarrierDampedLeastSquares(damping={self.damping}, lm_damping={self.lm_damping}, "
            f"barrier_gain={self.barrier_gain}, boundary_fraction={self.boundary_fraction})"
        )
