"""The joint-level controller interface shared by PD, HF and learned correctors."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class JointController(ABC):
    """Maps joint tracking errors to joint torques for the four actuated joints (q1..q4).

    Implementations must be stateless between calls or expose :meth:`reset`; they must respect
    ``torque_limits_nm`` (saturate, never exceed).
    """

    #: Symmetric torque limits [N m], shape (4,).
    torque_limits_nm: np.ndarray

    @abstractmethod
    def torque(
        self,
        q_rad: np.ndarray,
        v_radps: np.ndarray,
        q_ref_rad: np.ndarray,
        v_ref_radps: np.ndarray,
    ) -> np.ndarray:
        """Joint torques [N m], shape (4,), for joint positions/velocities and their references.

        The tracking error is ``e = q_ref - q`` [rad] and ``de = v_ref - v`` [rad/s].
        """

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Clear internal state (called at the start of each rollout)."""
