"""Joint-space PD control with torque saturation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crane_dynamics.controllers.base import JointController
from crane_dynamics.kernels.control import pd_torque


def _as4(value: float | np.ndarray, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0 for each of the 4 joints, got {arr}")
    return arr


@dataclass
class PDController(JointController):
    """``tau = clip(Kp e + Kd de, -tau_max, tau_max)`` per joint.

    Attributes:
        kp: proportional gains [N m/rad], scalar or (4,).
        kd: derivative gains [N m s/rad], scalar or (4,).
        torque_limits_nm: saturation [N m], scalar or (4,).
    """

    kp: float | np.ndarray = 150.0
    kd: float | np.ndarray = 8.0
    torque_limits_nm: np.ndarray = field(default_factory=lambda: np.full(4, 50.0))

    def __post_init__(self) -> None:
        self.kp = _as4(self.kp, "kp")
        self.kd = _as4(self.kd, "kd")
        self.torque_limits_nm = _as4(self.torque_limits_nm, "torque_limits_nm")

    def torque(self, q_rad, v_radps, q_ref_rad, v_ref_radps):  # type: ignore[override]
        """Joint torques [N m], shape (4,) (:func:`crane_dynamics.kernels.control.pd_torque`, the law the
        fast backend compiles); arrays of several states (..., 4) get the same law broadcast."""
        rows = [
            _row(x) for x in (self.kp, self.kd, self.torque_limits_nm, q_rad, v_radps, q_ref_rad, v_ref_radps)
        ]
        if None not in rows:
            tau = [0.0] * 4
            pd_torque(*rows, tau)
            return np.array(tau)
        q, v, q_ref, v_ref = (np.asarray(x, dtype=float) for x in (q_rad, v_radps, q_ref_rad, v_ref_radps))
        kp, kd, limits = (np.asarray(x, dtype=float) for x in (self.kp, self.kd, self.torque_limits_nm))
        return np.clip(kp * (q_ref - q) + kd * (v_ref - v), -limits, limits)


def _row(x) -> list[float] | None:
    """A float (4,) array as a list (plain Python indexes lists faster than arrays; the values are the same
    doubles); None for anything else."""
    if isinstance(x, np.ndarray) and x.shape == (4,) and x.dtype == np.float64:
        return x.tolist()
    return None
