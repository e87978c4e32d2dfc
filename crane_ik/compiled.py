"""A compiled path for :class:`~crane_ik.solve.IKSolver` on CRANE's swing leg with an exact box QP.

For a planar two-link leg — the swing foot relative to the hip of a CRANE-structured model
(:func:`~crane_ik.kinematics.crane_swing_foot_from_hip`) — and the ``qp-daqp`` method, the iteration of
:func:`crane_ik.solve.solve_ik` (Levenberg–Marquardt ratio control, stall and stationarity checks, the
``reached`` verdict) runs compiled by numba (:func:`crane_ik.kernels.leg_ik.leg_ik_solve`, the kernel the
simulator's fast backend runs inside its tick too), with the 2-variable box QP solved exactly (tested
against DAQP). A solve
that needs the saddle probe goes back to the Python iteration, which decides. The leg's lengths are
measured from the kinematics and the closed form is checked against Pinocchio's position and Jacobian at
construction (to 1e-12), so a model that is not such a leg gets no compiled path.
"""

from __future__ import annotations

import math

import numpy as np

from crane_ik.kinematics import CRANE_PITCH_INDEX, FootKinematics

#: The compiled status codes and the statuses (``SolveStatus`` values) they stand for.
IK_STATUSES = ("converged", "max-iterations", "reached")


def measured_leg_lengths(kinematics: FootKinematics) -> tuple[float, float]:
    """Thigh and shank lengths [m] from the kinematics (straight leg and a 90° knee)."""
    straight = float(np.hypot(*kinematics.position(np.zeros(2))))
    bent = float(np.hypot(*kinematics.position(np.array((0.0, math.pi / 2)))))
    product = 0.5 * (straight**2 - bent**2)  # r(0) = l1 + l2, r(90°)² = l1² + l2²
    disc = math.sqrt(max(straight**2 - 4.0 * product, 0.0))
    thigh = 0.5 * (straight + disc)
    return thigh, straight - thigh


def leg_ik_record(solver, thigh_m: float, shank_m: float) -> np.ndarray | None:
    """The settings of an :class:`~crane_ik.solve.IKSolver` with a ``qp-daqp`` method as a one-element
    :data:`~crane_ik.kernels.leg_ik.LEG_IK` record array; None when the method has no compiled form
    (another method, the paper's full steps, no joint limits)."""
    from crane_ik.kernels.leg_ik import LEG_IK
    from crane_ik.methods.qp import DaqpBoxQP
    from crane_ik.solve import DEFAULT_REACH_TOLERANCE_M, DEFAULT_STALL_RAD

    method = solver.method
    if type(method) is not DaqpBoxQP or method.paper_iteration or method.limits is None:
        return None
    out = np.zeros(1, LEG_IK)
    k = out[0]
    k["thigh_m"], k["shank_m"] = thigh_m, shank_m
    k["max_iterations"] = solver.max_iterations
    k["damping"], k["lm_damping"] = method.damping, method.lm_damping
    k["tolerance_m"] = solver.tolerance_m
    k["stall_rad"] = DEFAULT_STALL_RAD
    k["reach_tolerance_m"] = DEFAULT_REACH_TOLERANCE_M
    k["lower"] = method.limits.lower_rad
    k["upper"] = method.limits.upper_rad
    return out


class CompiledLegIK:
    """The compiled solve of one :class:`~crane_ik.solve.IKSolver` (built by :func:`compile_leg_ik`)."""

    def __init__(self, solver, kernels, record: np.ndarray) -> None:
        self.solver = solver
        self.record = record
        self._solve = kernels.leg_ik_solve
        self._outcome = np.zeros(5)
        self._scratch = np.zeros(12)
        self._q = np.zeros(2)
        self._target = np.zeros(2)

    def solve(self, target: np.ndarray, q_start: np.ndarray):
        """The :class:`~crane_ik.solve.IKResult` from ``q_start`` (validated), or None when the Python
        iteration must decide."""
        from crane_ik.solve import IKResult, SolveStatus

        q_full = self.solver.kinematics._q_full
        origin_x, origin_z = float(q_full[0]), float(q_full[1])
        self._target[0] = target[0] - origin_x
        self._target[1] = target[1] - origin_z
        self._q[:] = q_start
        pitch = float(q_full[CRANE_PITCH_INDEX])
        if self._solve(self.record, pitch, self._target, self._q, self._outcome, self._scratch):
            return None
        status_code, iterations, error_m, fx, fz = self._outcome.tolist()
        status = SolveStatus(IK_STATUSES[int(status_code)])
        foot = np.array((fx + origin_x, fz + origin_z))
        return IKResult(self._q.copy(), status_code == 0, error_m, int(iterations), status, foot)


def compile_leg_ik(solver) -> CompiledLegIK | None:
    """The compiled path of ``solver`` (an :class:`~crane_ik.solve.IKSolver`), or None when it has none:
    not CRANE's two-joint swing leg relative to the hip, not ``qp-daqp``, or no numba."""
    from crane_dynamics.fast.build import FastBackendError

    kin = solver.kinematics
    model = kin.model
    leg = kin.foot_frame.split("_")[0]
    if (
        kin.n_joints != 2
        or kin.base_frame is not None
        or kin.joint_names != (f"{leg}_hip", f"{leg}_knee")
        or kin.foot_frame not in ("left_foot", "right_foot")
        or model.nq != 7
    ):
        return None
    thigh, shank = measured_leg_lengths(kin)
    record = leg_ik_record(solver, thigh, shank)
    if record is None:
        return None
    try:
        from crane_ik.kernels import kernels

        k = kernels()
    except FastBackendError:
        return None
    if not _closed_form_matches(kin, k, record):
        return None
    compiled = CompiledLegIK(solver, k, record)
    compiled.solve(np.zeros(2), np.clip(np.zeros(2), record[0]["lower"], record[0]["upper"]))  # load it now
    return compiled


def _closed_form_matches(kin: FootKinematics, k, record: np.ndarray) -> bool:
    """The compiled leg's position and Jacobian equal Pinocchio's at a few poses and pitches."""
    saved = kin._q_full.copy()
    rng = np.random.default_rng(0)
    lengths = float(record[0]["thigh_m"]), float(record[0]["shank_m"])
    try:
        for _ in range(4):
            reference = np.zeros(kin.model.nq)
            reference[CRANE_PITCH_INDEX] = rng.uniform(-0.6, 0.6)
            kin.set_reference_configuration(reference)
            q = rng.uniform(-1.5, 1.5, 2)
            foot, jac = kin.position_and_jacobian(q)
            p, j = np.empty(2), np.empty(4)
            k.leg_fk(*lengths, float(reference[CRANE_PITCH_INDEX]), float(q[0]), float(q[1]), p, j)
            if np.max(np.abs(p - foot)) > 1e-12 or np.max(np.abs(j.reshape(2, 2) - jac)) > 1e-12:
                return False
    finally:
        kin._q_full = saved
    return True


__all__ = ["IK_STATUSES", "CompiledLegIK", "compile_leg_ik", "leg_ik_record", "measured_leg_lengths"]
