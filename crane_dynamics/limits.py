"""Joint limits, and the one place where the paper's angle convention is mapped into the code's.

Code convention (``docs/simulator.md``, "Conventions"): every joint rotates about +y; a positive hip angle
swings the thigh backwards relative to the torso; the knee angle is 0 for a straight leg and
positive in flexion.

The paper states ranges as *interior* angles: "90°–180°", where 180° is a straight (aligned) joint.
The mapping is ``flexion = 180° - interior``; for the hip, flexion moves the thigh forward, i.e. the code
hip angle is ``-(180° - interior)``. Hence:

* paper interior 90°–180° at the knee  -> code knee in [0°, 90°];
* paper interior 90°–180° at the hip   -> code hip in [-90°, 0°];
* paper q4 safety range 0°–100°         -> code knee in [0°, 100°] (already a flexion range).

The URDF's own (mechanical) limits are hip [-100°, 30°], knee [0°, 100°].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def knee_from_paper_interior_deg(interior_deg: float | np.ndarray) -> np.ndarray:
    """Code knee angle [rad] from the paper's interior knee angle [deg] (180° = straight)."""
    return np.deg2rad(180.0 - np.asarray(interior_deg, dtype=float))


def hip_from_paper_interior_deg(interior_deg: float | np.ndarray) -> np.ndarray:
    """Code hip angle [rad] from the paper's interior hip angle [deg] (180° = thigh along the torso)."""
    return -np.deg2rad(180.0 - np.asarray(interior_deg, dtype=float))


@dataclass(frozen=True)
class JointLimits:
    """Box limits on joint angles.

    Attributes:
        lower_rad: lower bounds [rad], shape (n,).
        upper_rad: upper bounds [rad], shape (n,).
    """

    lower_rad: np.ndarray
    upper_rad: np.ndarray

    def __post_init__(self) -> None:
        lower = np.asarray(self.lower_rad, dtype=float)
        upper = np.asarray(self.upper_rad, dtype=float)
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError(
                f"lower and upper limits must be 1-D of equal shape, got {lower.shape}, {upper.shape}"
            )
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
            raise ValueError(f"limits must satisfy lower <= upper with no NaN, got {lower} and {upper}")
        object.__setattr__(self, "lower_rad", lower)
        object.__setattr__(self, "upper_rad", upper)

    def violation_rad(self, q_rad: np.ndarray) -> float:
        """Largest distance [rad] by which ``q`` lies outside the box (0 inside)."""
        q = np.asarray(q_rad, dtype=float)
        return float(
            max(np.max(self.lower_rad - q, initial=0.0), np.max(q - self.upper_rad, initial=0.0), 0.0)
        )


#: The paper's §4.1 safety range for the swing leg (hip, knee) in code convention: the hip's
#: "90°–180°" and the knee's "0°–100°" (q4).
PAPER_SWING_LEG_LIMITS = JointLimits(
    lower_rad=np.array([float(hip_from_paper_interior_deg(90.0)), 0.0]),
    upper_rad=np.array([float(hip_from_paper_interior_deg(180.0)), np.deg2rad(100.0)]),
)
