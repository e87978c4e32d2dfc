"""The interface every IK method implements: one linearised step ``Δq`` from ``(q, J, e)``.

A method sees only the current joints ``q`` [rad], the foot Jacobian ``J`` (2×n) [m/rad] and the
position error ``e = p_d − p(q)`` [m]; kinematics and iteration live in :mod:`crane_ik.solve`. Methods
may keep state between calls (persistent QP workspaces, warm starts); :meth:`IKMethod.reset` drops it.

All methods share the damping of the paper's eq. 5–6, ``λ`` [m/rad], optionally with a
Levenberg–Marquardt term ``μ ‖e‖²`` [m²/rad² per m²] that fades as the error vanishes:

    λ_eff² = λ² + μ ‖e‖²
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import InvalidOptionError


def add_to_diagonal(matrix: np.ndarray, value: float | np.ndarray) -> np.ndarray:
    """``matrix + diag(value)`` in place (scalar or per-joint values); returns ``matrix``.

    A Python loop over the n ≤ 4 diagonal entries costs less than any numpy indexing call here.
    """
    if np.ndim(value) == 0:
        for i in range(matrix.shape[0]):
            matrix[i, i] += value
    else:
        for i, v in enumerate(value.tolist()):
            matrix[i, i] += v
    return matrix


class StepStatus(str, enum.Enum):
    """What happened in one IK step."""

    #: A plain step; no limit changed it.
    OK = "ok"
    #: Limits shaped the step (active QP bound, clipped joint, barrier scaling).
    LIMITED = "limited"
    #: The step matrix was singular; the minimum-norm least-squares step was taken instead.
    SINGULAR = "singular"
    #: The step matrix was not positive definite (the paper's Φ outside the limits): the step need not
    #: reduce the error.
    INDEFINITE = "indefinite"


class IKMethod(ABC):
    """Abstract IK method: computes a joint increment ``Δq`` [rad] for one linearised step.

    Args:
        limits: joint box [rad]; required by methods that use it, optional for ``dls``.
        damping: λ of eq. 5–7 [m/rad] (≥ 0).
        lm_damping: μ of the error-scaled term ``μ ‖e‖²`` [1/rad²] (≥ 0).

    Attributes:
        name: registry name (``"dls"``, ``"qp-daqp"`` ...).
        enforces_limits: whether ``q + Δq`` is guaranteed to stay inside ``limits``.
        paper_iteration: whether :func:`crane_ik.solve.solve_ik` takes full steps with constant damping
            (the paper's eq. 15) instead of its adaptive damping with step rejection.
    """

    name: ClassVar[str] = ""
    enforces_limits: ClassVar[bool] = False
    #: Iterate as the paper writes it: full steps ``q + Δq`` (eq. 15), constant damping.
    paper_iteration: ClassVar[bool] = False
    requires_limits: ClassVar[bool] = True

    def __init__(
        self, limits: JointLimits | None = None, damping: float = 1e-4, lm_damping: float = 0.1
    ) -> None:
        if self.requires_limits and limits is None:
            raise InvalidOptionError(f"method {self.name!r} needs joint limits: pass limits=JointLimits(...)")
        for label, value in (("damping", damping), ("lm_damping", lm_damping)):
            if not (np.isfinite(value) and value >= 0.0):
                raise InvalidOptionError(f"{label} must be a finite number >= 0, got {value}")
        self.limits = limits
        self.damping = float(damping)
        self.lm_damping = float(lm_damping)
        if limits is not None:
            self._lower = limits.lower_rad
            self._upper = limits.upper_rad

    def damped_hessian(self, jacobian: np.ndarray, damping_squared: float) -> np.ndarray:
        """``JᵀJ + λ_eff² I`` [m²/rad²] (a new array)."""
        return add_to_diagonal(jacobian.T @ jacobian, damping_squared)

    def damping_squared(self, error_m: np.ndarray, scale: float = 1.0) -> float:
        """``λ_eff² = ν (λ² + μ ‖e‖²)`` [m²/rad²] with the solver's adaptive factor ``ν = scale``."""
        return scale * (self.damping * self.damping + self.lm_damping * float(error_m @ error_m))

    @abstractmethod
    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        """Joint increment ``Δq`` [rad] for joints ``q``, Jacobian ``J`` [m/rad] and error ``e`` [m].

        ``damping_scale`` is the adaptive factor ν of :func:`crane_ik.solve.solve_ik` (1 for a plain step).
        """

    def reset(self) -> None:  # noqa: B027 - optional hook, most methods are stateless
        """Forget warm-start state (a new, unrelated target sequence follows)."""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(name={self.name!r}, damping={self.damping}, lm_damping={self.lm_damping})"
        )
