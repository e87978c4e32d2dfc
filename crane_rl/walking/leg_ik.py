"""The walker's swing-leg IK back-ends: the closed form (:class:`crane_ik.analytic.TwoLinkLeg`) or any
crane_ik method through a persistent :class:`crane_ik.solve.IKSolver` per leg."""

from __future__ import annotations

import numpy as np

from crane_ik.analytic import TwoLinkLeg
from crane_rl.walking.walker_config import IK_METHODS


class ClosedFormLegIK:
    """The swing leg's closed-form IK, :meth:`crane_ik.analytic.TwoLinkLeg.inverse` on the knee ≥ 0
    branch, as a walker IK back-end.

    Args:
        thigh_m: thigh length [m].
        shank_m: shank length [m].
    """

    name = "closed-form"

    def __init__(self, thigh_m: float, shank_m: float) -> None:
        self.leg = TwoLinkLeg(float(thigh_m), float(shank_m))

    def reset(self, leg: int, q_rad: np.ndarray) -> None:
        """Start of a swing of ``leg`` (no state)."""

    def solve(self, leg: int, foot_rel_xz: tuple[float, float], pitch_rad: float) -> tuple[float, float]:
        """Swing hip (relative to the torso) and knee [rad] putting the foot at ``foot_rel_xz`` [m] from
        the hip (world axes); out-of-reach targets give the straight leg pointing at them."""
        thigh, knee = self.leg.inverse(foot_rel_xz).q_rad.tolist()
        return thigh - pitch_rad, knee


class CraneIKLegIK:
    """Swing-leg IK through :class:`crane_ik.solve.IKSolver` (persistent solver per leg, warm-started).

    The kinematics is CRANE's swing foot relative to the hip with the torso pitch set each call, so the
    solved joints are the hip angle relative to the torso and the knee, inside the URDF limits.

    Args:
        method: crane_ik method name (``qp-daqp``: exact box QP).
        damping: λ [m/rad].
        tolerance_m: IK convergence tolerance [m].
    """

    def __init__(
        self,
        method: str = "qp-daqp",
        damping: float = 1e-4,
        tolerance_m: float = 1e-9,
        compiled: bool | None = None,
    ) -> None:
        from crane_ik.kinematics import crane_swing_foot_from_hip
        from crane_ik.solve import IKSolver, make_method

        self.name = method
        self._kin = []
        self._solvers = []
        for leg in ("left", "right"):
            kin = crane_swing_foot_from_hip(leg)
            limits = kin.joint_limits()
            solver = IKSolver(
                kin,
                make_method(method, limits=limits, damping=damping),
                np.array([0.0, 0.3]),
                tolerance_m=tolerance_m,
                max_iterations=30,
                compiled=compiled,
            )
            self._kin.append(kin)
            self._solvers.append(solver)
        self._q_ref = np.zeros(7)
        self.last_result = None
        #: How the solves ended, by ``SolveStatus`` value (``unreachable`` or ``max-iterations``: the swing
        #: target was not met and the reference is the best feasible point).
        self.outcomes: dict[str, int] = {}

    def _clip(self, leg: int, q_rad: np.ndarray) -> np.ndarray:
        limits = self._solvers[leg].method.limits
        return np.minimum(np.maximum(np.asarray(q_rad, dtype=float), limits.lower_rad), limits.upper_rad)

    def reset(self, leg: int, q_rad: np.ndarray) -> None:
        """Warm start the ``leg`` solver (0 left, 1 right) from joints ``q_rad`` (hip, knee) [rad]."""
        self._solvers[leg].q_rad = self._clip(leg, q_rad)

    def solve(self, leg: int, foot_rel_xz: tuple[float, float], pitch_rad: float) -> tuple[float, float]:
        """Swing hip (relative to the torso) and knee [rad] for the foot at ``foot_rel_xz`` [m] from the
        hip (world axes)."""
        self._q_ref[2] = pitch_rad
        self._kin[leg].set_reference_configuration(self._q_ref)
        result = self._solvers[leg].solve(np.array(foot_rel_xz, dtype=float))
        self.last_result = result
        self.outcomes[result.status.value] = self.outcomes.get(result.status.value, 0) + 1
        return float(result.q_rad[0]), float(result.q_rad[1])


def make_leg_ik(
    method: str, thigh_m: float, shank_m: float, damping: float = 1e-4, compiled: bool | None = None
):
    """The IK back-end named ``method`` (:data:`IK_METHODS`); ``compiled``: see :class:`IKSolver
    <crane_ik.solve.IKSolver>` (the walker passes False on the simulator's reference backend)."""
    if method == "closed-form":
        return ClosedFormLegIK(thigh_m, shank_m)
    if method not in IK_METHODS:
        raise ValueError(f"unknown ik method {method!r}; valid: {', '.join(IK_METHODS)}")
    return CraneIKLegIK(method, damping=damping, compiled=compiled)


__all__ = ["ClosedFormLegIK", "CraneIKLegIK", "make_leg_ik"]
