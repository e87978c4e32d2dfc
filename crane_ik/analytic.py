"""Closed-form kinematics of a planar 2-link leg: the oracle for the numerical IK.

Convention (CRANE's, and Bolt's sagittal leg): both joints rotate about +y, the leg hangs along −z at
zero, a positive hip angle ``h`` swings the thigh backwards, the knee angle ``k`` is 0 for a straight
leg. With thigh length ``l1`` and shank length ``l2`` [m] the foot relative to the hip is

    x = −l1 sin h − l2 sin(h + k),    z = −l1 cos h − l2 cos(h + k)                       [m]

Writing a foot point as ``−r (sin φ, cos φ)`` (distance ``r``, direction ``φ`` from straight down):

    cos k = (r² − l1² − l2²) / (2 l1 l2),    h = φ − atan2(l2 sin k, l1 + l2 cos k)

with the knee branch chosen by the sign of ``k``. :meth:`TwoLinkLeg.closest_feasible` gives the exact
minimiser of ‖p(h, k) − p_target‖ over a joint box, also for targets the box or the leg cannot reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import InvalidOptionError
from crane_ik.kernels.two_link import two_link_forward, two_link_inverse, two_link_jacobian

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class TwoLinkSolution:
    """Result of a closed-form 2-link solve.

    Attributes:
        q_rad: (hip, knee) [rad].
        foot_xz_m: foot position reached [m].
        distance_m: distance from the foot to the target [m] (0 when the target is reached).
        reachable: True when the target is reached exactly (distance 0 up to rounding).
    """

    q_rad: np.ndarray
    foot_xz_m: np.ndarray
    distance_m: float
    reachable: bool


@dataclass(frozen=True)
class TwoLinkLeg:
    """A planar 2-link leg with thigh and shank lengths [m].

    Attributes:
        thigh_m: hip-to-knee length [m].
        shank_m: knee-to-foot length [m].
    """

    thigh_m: float
    shank_m: float

    def __post_init__(self) -> None:
        if not (self.thigh_m > 0.0 and self.shank_m > 0.0):
            raise InvalidOptionError(f"link lengths must be > 0 m, got {self.thigh_m}, {self.shank_m}")

    def forward(self, q_rad: np.ndarray) -> np.ndarray:
        """Foot position (x, z) [m] relative to the hip for ``q = (hip, knee)`` [rad]."""
        out = [0.0, 0.0]
        two_link_forward(float(q_rad[0]), float(q_rad[1]), self.thigh_m, self.shank_m, out)
        return np.array(out)

    def jacobian(self, q_rad: np.ndarray) -> np.ndarray:
        """Analytic Jacobian ∂(x, z)/∂(h, k) (2×2) [m/rad]; ``det J = −l1 l2 sin k`` (singular at k = 0)."""
        j = [0.0, 0.0, 0.0, 0.0]
        two_link_jacobian(float(q_rad[0]), float(q_rad[1]), self.thigh_m, self.shank_m, j)
        return np.array(((j[0], j[1]), (j[2], j[3])))

    def inverse(self, target_xz_m: np.ndarray, knee_sign: float = 1.0) -> TwoLinkSolution:
        """Closed-form IK without joint limits on the branch ``sign(k) = knee_sign``.

        A target out of reach (``r > l1 + l2`` or ``r < |l1 − l2|``) gives the closest point: the leg
        straight or folded, pointing at the target.
        """
        x, z = float(target_xz_m[0]), float(target_xz_m[1])
        out = [0.0, 0.0]
        reachable = two_link_inverse(x, z, self.thigh_m, self.shank_m, knee_sign, out)
        q = np.array(out)
        foot = self.forward(q)
        distance = math.hypot(foot[0] - x, foot[1] - z)
        return TwoLinkSolution(q, foot, distance, reachable=bool(reachable))

    def closest_feasible(self, target_xz_m: np.ndarray, limits: JointLimits) -> TwoLinkSolution:
        """Exact minimiser of ``‖p(q) − p_target‖`` over the box ``limits`` (hip, knee) [rad].

        The minimum is either an exact solution inside the box (either knee branch), an interior
        stationary point (leg straight or folded, pointing at the target), or lies on an edge of the box.
        On the edge ``k = k_b`` the foot runs on a circle about the hip; on the edge ``h = h_b`` on a
        circle of radius ``l2`` about the knee: both are closest-point-on-an-arc problems.

        Args:
            target_xz_m: target (x, z) relative to the hip [m].
            limits: box on (hip, knee) [rad]; each range must be shorter than 2π.
        """
        target = np.asarray(target_xz_m, dtype=float)
        lo, hi = limits.lower_rad, limits.upper_rad
        candidates: list[np.ndarray] = []
        for sign in (1.0, -1.0):
            q = self.inverse(target, knee_sign=sign).q_rad
            candidates.append(_unwrap_into(q, lo, hi))
        for k_edge in (lo[1], hi[1]):
            # Foot on a circle about the hip: radius r(k), direction φ = h + β(k).
            r = float(np.hypot(self.thigh_m + self.shank_m * np.cos(k_edge), self.shank_m * np.sin(k_edge)))
            beta = float(
                np.arctan2(self.shank_m * np.sin(k_edge), self.thigh_m + self.shank_m * np.cos(k_edge))
            )
            for phi in _arc_candidates(np.zeros(2), r, lo[0] + beta, hi[0] + beta, target):
                candidates.append(np.array((phi - beta, k_edge)))
        for h_edge in (lo[0], hi[0]):
            # Foot on a circle of radius l2 about the knee: direction φ = h + k.
            knee = self.thigh_m * np.array((-np.sin(h_edge), -np.cos(h_edge)))
            for phi in _arc_candidates(knee, self.shank_m, h_edge + lo[1], h_edge + hi[1], target):
                candidates.append(np.array((h_edge, phi - h_edge)))
        best, best_d = None, np.inf
        for q in candidates:
            if limits.violation_rad(q) > 1e-12:
                continue
            d = float(np.hypot(*(self.forward(q) - target)))
            if d < best_d:
                best, best_d = q, d
        assert best is not None  # the box corners are always candidates
        best = np.clip(best, lo, hi)
        foot = self.forward(best)
        distance = float(np.hypot(*(foot - target)))
        return TwoLinkSolution(
            best, foot, distance, reachable=bool(distance <= 1e-12 * (1.0 + np.hypot(*target)))
        )


def _unwrap_into(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Shift each angle by a multiple of 2π into [lo, hi] when one such shift lands there."""
    out = q.copy()
    for i in range(q.size):
        shifted = lo[i] + np.mod(q[i] - lo[i], _TWO_PI)
        if shifted <= hi[i] + 1e-12:
            out[i] = min(shifted, hi[i])
    return out


def _arc_candidates(centre: np.ndarray, radius: float, phi_lo: float, phi_hi: float, target: np.ndarray):
    """Directions φ on the arc ``centre − radius (sin φ, cos φ)``, φ ∈ [phi_lo, phi_hi], that can be closest.

    The two arc ends, plus the projection of the target direction when it falls inside the arc.
    """
    yield phi_lo
    yield phi_hi
    rel = target - centre
    if np.hypot(*rel) > 0.0:
        phi_t = float(np.arctan2(-rel[0], -rel[1]))
        shifted = phi_lo + np.mod(phi_t - phi_lo, _TWO_PI)
        if shifted <= phi_hi:
            yield shifted
