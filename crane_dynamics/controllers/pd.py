"""Joint-space PD control with torque saturation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crane_dynamics.controllers.base import JointController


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
        tau = self.kp * (q_ref_rad - q_rad) + self.kd * (v_ref_radps - v_radps)
        return np.clip(tau, -self.torque_limits_nm, self.torque_limits_nm)
