"""IK steps and iterated solves over a :class:`FootKinematics`, and the method registry.

One step (eq. 15): ``e = p_d − p(q)``, ``Δq = method(q, J(q), e)``, ``q_new = q + Δq``.
An iterated solve repeats steps until ``‖e‖ ≤ tolerance_m`` (converged), until the iteration stalls at a
point where no feasible first-order move reduces the error (the target is unreachable within the limits:
the best feasible point is returned and flagged), or until ``max_iterations``.

A stall can also happen at a *saddle*, e.g. a straight knee (the singularity, and the knee's lower limit)
with the target closer to the hip: there ``Jᵀe = 0`` although bending the knee helps. Before declaring a
target unreachable the solve probes each joint by ``±probe_rad`` inside the limits and continues from the
best probe if it lowers the error.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import (
    InvalidConfigurationError,
    InvalidOptionError,
    InvalidTargetError,
    SolverFailedError,
    StartOutsideLimitsError,
    UnknownMethodError,
)
from crane_ik.kinematics import FootKinematics
from crane_ik.methods.barrier import BarrierDampedLeastSquares
from crane_ik.methods.base import IKMethod, StepStatus
from crane_ik.methods.dls import ClippedDampedLeastSquares, DampedLeastSquares
from crane_ik.methods.phi import PaperPhiDampedLeastSquares
from crane_ik.methods.qp import DaqpBoxQP, OsqpBoxQP, ProxsuiteBoxQP, QpsolversBoxQP

#: Methods with a class of their own; any ``qp-<name>`` with ``<name>`` a qpsolvers backend also works.
METHODS: dict[str, type[IKMethod]] = {
    "dls": DampedLeastSquares,
    "dls-phi": PaperPhiDampedLeastSquares,
    "dls-barrier": BarrierDampedLeastSquares,
    "dls-clip": ClippedDampedLeastSquares,
    "qp-daqp": DaqpBoxQP,
    "qp-proxsuite": ProxsuiteBoxQP,
    "qp-osqp": OsqpBoxQP,
}

#: Steps at most this large [rad] are checked for first-order stationarity (a stall within the backend's
#: accuracy).
SMALL_STEP_RAD = 1e-6
#: Stationary when ``‖proj(Jᵀe)‖∞ ≤ tol · ‖J‖_F ‖e‖`` (dimensionless).
STATIONARY_RELATIVE_TOLERANCE = 1e-9

#: Past this adaptive damping factor ν the iteration counts as stalled.
MAX_DAMPING_FACTOR = 1e12

#: An unconverged solve ending this close to its target [m] has reached it (``SolveStatus.REACHED``): at the
#: straight knee or at a limit the error shrinks sublinearly and 100 iterations end 1e-9 to 3e-7 m away.
DEFAULT_REACH_TOLERANCE_M = 1e-6
#: A step below this [rad] is a stall; the saddle probe's size [rad] (see :func:`solve_ik`).
DEFAULT_STALL_RAD = 1e-12
DEFAULT_PROBE_RAD = 1e-3

#: A start may lie this far outside its limits (rounding) before it is rejected [rad].
START_LIMIT_TOLERANCE_RAD = 1e-12


#: The methods compared in the paper's experiments and the benchmark, in table order.
COMPARED_METHODS = (
    "dls",
    "dls-phi",
    "dls-barrier",
    "dls-clip",
    "qp-daqp",
    "qp-proxsuite",
    "qp-osqp",
    "qp-quadprog",
    "qp-proxqp",
)


def available_compared_methods() -> list[str]:
    """:data:`COMPARED_METHODS` whose solver is installed here (``qp-quadprog`` needs the GPL quadprog,
    a test-only dependency)."""
    names = set(method_names())
    return [m for m in COMPARED_METHODS if m in names]


def method_names() -> list[str]:
    """Every name :func:`make_method` accepts on this machine (natives, then installed qpsolvers backends)."""
    import qpsolvers

    natives = list(METHODS)
    return (
        natives
        + [f"qp-{s}" for s in qpsolvers.available_solvers if f"qp-{s}" not in METHODS]
        + [f"qpsolvers-{s}" for s in qpsolvers.available_solvers]
    )


def make_method(name: str, limits: JointLimits | None = None, **options) -> IKMethod:
    """Create an IK method by name.

    Args:
        name: ``dls``, ``dls-phi``, ``dls-barrier``, ``dls-clip``, ``qp-daqp``, ``qp-proxsuite``,
            ``qp-osqp``, ``qp-<backend>`` for another qpsolvers backend (e.g. ``qp-quadprog``), or
            ``qpsolvers-<backend>`` to route any backend through qpsolvers.
        limits: joint box [rad] (required by every method except ``dls``).
        **options: method options (``damping`` [m/rad], ``lm_damping`` [1/rad²], ``phi_gain``, ...).

    Raises:
        UnknownMethodError: the name is not registered; the message lists the valid names.
    """
    if name in METHODS:
        return METHODS[name](limits=limits, **options)
    import qpsolvers

    for prefix in ("qpsolvers-", "qp-"):
        if name.startswith(prefix) and name[len(prefix) :] in qpsolvers.available_solvers:
            method = QpsolversBoxQP(name[len(prefix) :], limits=limits, **options)
            method.name = name
            return method
    raise UnknownMethodError(f"unknown IK method {name!r}; valid names: {', '.join(method_names())}")


@dataclass(frozen=True)
class StepResult:
    """One IK step.

    Attributes:
        increment_rad: Δq [rad].
        status: what shaped the step.
        error_m: ‖p_d − p(q)‖ before the step [m].
    """

    increment_rad: np.ndarray
    status: StepStatus
    error_m: float


class SolveStatus(str, enum.Enum):
    """How an iterated solve ended."""

    CONVERGED = "converged"
    UNREACHABLE = "unreachable"
    MAX_ITERATIONS = "max-iterations"
    #: No step lowers the error although the point is not first-order stationary (backend accuracy).
    STALLED = "stalled"
    DIVERGED = "diverged"
    #: Not within ``tolerance_m`` but within ``reach_tolerance_m``: a reachable target at the straight knee
    #: or at a limit, where the error shrinks sublinearly (``reachable`` is True, ``converged`` False).
    REACHED = "reached"
    #: The QP backend failed twice on the step (once more after a reset of its workspace).
    SOLVER_FAILED = "solver-failed"


@dataclass(frozen=True)
class IKResult:
    """An iterated IK solve.

    Attributes:
        q_rad: final joints [rad] (the best feasible point when the target is unreachable).
        converged: ``‖p_d − p(q)‖ ≤ tolerance``.
        error_m: final residual ``‖p_d − p(q)‖`` [m].
        iterations: steps taken.
        status: how the solve ended.
        foot_xz_m: final foot position [m].
    """

    q_rad: np.ndarray
    converged: bool
    error_m: float
    iterations: int
    status: SolveStatus
    foot_xz_m: np.ndarray

    @property
    def reachable(self) -> bool | None:
        """True when reached, False when the solve stopped at a best feasible point, None if undecided."""
        if self.status in (SolveStatus.CONVERGED, SolveStatus.REACHED):
            return True
        if self.status is SolveStatus.UNREACHABLE:
            return False
        return None


def check_target(target_xz_m: np.ndarray) -> np.ndarray:
    """The target as a float (2,) array [m]; :class:`InvalidTargetError` if it is not 2 finite numbers."""
    target = np.asarray(target_xz_m, dtype=float)
    if target.shape != (2,):
        raise InvalidTargetError(f"a foot target is (x, z) [m]: 2 finite numbers, got shape {target.shape}")
    if not np.all(np.isfinite(target)):
        raise InvalidTargetError(f"foot target (x, z) must be finite [m], got {target.tolist()}")
    return target


def check_start(q_rad: np.ndarray, n_joints: int, limits: JointLimits | None, names=None) -> np.ndarray:
    """The start as a float (n,) array [rad]; raises if it has the wrong shape, is not finite, or lies
    outside ``limits`` by more than :data:`START_LIMIT_TOLERANCE_RAD`."""
    q = np.array(q_rad, dtype=float)
    if q.shape != (n_joints,):
        raise InvalidConfigurationError(
            f"start configuration must have {n_joints} joint values, got shape {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise InvalidConfigurationError(f"start configuration must be finite [rad], got {q.tolist()}")
    if limits is not None:
        outside = (q < limits.lower_rad - START_LIMIT_TOLERANCE_RAD) | (
            q > limits.upper_rad + START_LIMIT_TOLERANCE_RAD
        )
        if np.any(outside):
            names = names or [f"joint {i}" for i in range(n_joints)]
            bad = [
                f"{names[i]} = {q[i]:.6g} rad not in [{limits.lower_rad[i]:.6g}, {limits.upper_rad[i]:.6g}]"
                for i in np.flatnonzero(outside)
            ]
            raise StartOutsideLimitsError("start outside the joint limits: " + "; ".join(bad))
        q = np.minimum(np.maximum(q, limits.lower_rad), limits.upper_rad)
    return q


def ik_step(
    kinematics: FootKinematics, method: IKMethod, q_rad: np.ndarray, target_xz_m: np.ndarray
) -> StepResult:
    """One IK step from ``q`` towards ``target`` (validated).

    Args:
        kinematics: foot kinematics.
        method: IK method (see :func:`make_method`).
        q_rad: current joints [rad].
        target_xz_m: foot target (x, z) [m] in the kinematics' frame.
    """
    target = check_target(target_xz_m)
    q = check_start(q_rad, kinematics.n_joints, method.limits, kinematics.joint_names)
    foot, jac = kinematics.position_and_jacobian(q)
    error = target - foot
    step, status = method.increment(q, jac, error)
    return StepResult(step, status, float(np.sqrt(error @ error)))


def solve_ik(
    kinematics: FootKinematics,
    method: IKMethod,
    q_start_rad: np.ndarray,
    target_xz_m: np.ndarray,
    tolerance_m: float = 1e-9,
    max_iterations: int = 100,
    stall_rad: float = DEFAULT_STALL_RAD,
    probe_rad: float = DEFAULT_PROBE_RAD,
    paper_iteration: bool | None = None,
    reach_tolerance_m: float = DEFAULT_REACH_TOLERANCE_M,
) -> IKResult:
    """Iterate IK steps from ``q_start`` until the foot reaches ``target`` or no feasible move helps.

    Unless the method iterates as the paper writes it (``dls-phi``: full steps, eq. 15), each step is
    checked against the linear model, as in Levenberg–Marquardt trust-region practice: with the
    predicted reduction ``‖e‖² − ‖e − J Δq‖²`` and the actual one ``‖e‖² − ‖e_new‖²``, a step that does
    not lower the error is rejected and the damping factor ν (which multiplies ``λ_eff²``) is raised ×4;
    a poor ratio (< 1/4) raises ν, a good one (> 3/4) lowers it back towards 1. Near a reachable target
    ν stays 1 and every step is the method's plain step.

    Args:
        kinematics: foot kinematics.
        method: IK method; it keeps its warm-start state across calls.
        q_start_rad: start joints [rad]; inside ``method.limits`` when the method has limits.
        target_xz_m: foot target (x, z) [m].
        tolerance_m: convergence threshold on ``‖p_d − p(q)‖`` [m].
        max_iterations: most steps (rejected ones included).
        stall_rad: a step with ``‖Δq‖₂`` below this [rad] counts as a stall.
        probe_rad: joint probe size used to escape saddles before declaring a target unreachable [rad].
        paper_iteration: full steps with constant damping; ``method.paper_iteration`` when None.
        reach_tolerance_m: a solve that ends unconverged this close to the target [m] is ``REACHED``
            (reachable), not unreachable or undecided.

    A backend failure (e.g. an iteration limit after a warm start from a far-away answer) resets the
    method's workspace and retries the step once; a second failure ends the solve with ``SOLVER_FAILED``.

    Raises:
        InvalidTargetError: the target is not 2 finite numbers.
        StartOutsideLimitsError: the start lies outside the method's limits.
    """
    target = check_target(target_xz_m)
    if not (tolerance_m > 0.0 and max_iterations >= 0):
        raise InvalidOptionError(
            f"need tolerance_m > 0 and max_iterations >= 0, got {tolerance_m}, {max_iterations}"
        )
    full_steps = method.paper_iteration if paper_iteration is None else paper_iteration
    q = check_start(q_start_rad, kinematics.n_joints, method.limits, kinematics.joint_names)
    return _iterate(
        kinematics,
        method,
        q,
        target,
        tolerance_m,
        max_iterations,
        stall_rad,
        probe_rad,
        full_steps,
        reach_tolerance_m,
    )


def _iterate(
    kinematics: FootKinematics,
    method: IKMethod,
    q: np.ndarray,
    target: np.ndarray,
    tolerance_m: float,
    max_iterations: int,
    stall_rad: float,
    probe_rad: float,
    full_steps: bool,
    reach_tolerance_m: float,
) -> IKResult:
    """The iteration of :func:`solve_ik` from a validated start ``q`` (float (n,), inside the limits)."""
    foot, jac = kinematics.position_and_jacobian(q)
    error = target - foot
    err2 = float(error @ error)
    status = SolveStatus.MAX_ITERATIONS
    iterations = 0
    nu = 1.0
    tol2 = tolerance_m * tolerance_m
    while True:
        if err2 <= tol2:
            status = SolveStatus.CONVERGED
            break
        if iterations >= max_iterations:
            break
        try:
            step, _ = method.increment(q, jac, error, nu)
        except SolverFailedError:
            method.reset()
            try:
                step, _ = method.increment(q, jac, error, nu)
            except SolverFailedError:
                method.reset()
                status = SolveStatus.SOLVER_FAILED
                break
        iterations += 1
        step2 = float(step @ step)
        if not math.isfinite(step2):
            status = SolveStatus.DIVERGED
            break
        largest = math.sqrt(step2)  # ‖Δq‖₂ [rad]
        if (
            nu > MAX_DAMPING_FACTOR
            or largest <= stall_rad
            or (largest <= SMALL_STEP_RAD and _is_stationary(jac, error, q, method.limits, np.sqrt(err2)))
        ):
            probe = _best_probe(kinematics, method.limits, q, jac, target, np.sqrt(err2), probe_rad)
            if probe is None:
                stationary = _is_stationary(jac, error, q, method.limits, np.sqrt(err2))
                status = (
                    SolveStatus.UNREACHABLE if stationary or largest <= stall_rad else SolveStatus.STALLED
                )
                break
            step = probe - q
            nu = 1.0
        q_new = q + step
        foot_new, jac_new = kinematics.position_and_jacobian(q_new)
        error_new = target - foot_new
        err2_new = float(error_new @ error_new)
        if not math.isfinite(err2_new):
            q, foot, err2 = q_new, foot_new, err2_new
            status = SolveStatus.DIVERGED
            break
        if not full_steps:
            actual = err2 - err2_new
            if actual <= 0.0:
                nu *= 4.0
                continue
            if actual >= 0.75 * err2:
                # The predicted reduction is at most ‖e‖², so the ratio is above 3/4 already.
                nu = max(0.25 * nu, 1.0)
                q, foot, jac, error, err2 = q_new, foot_new, jac_new, error_new, err2_new
                continue
            model_residual = error - jac @ step
            predicted = err2 - float(model_residual @ model_residual)
            if predicted > 0.0:
                ratio = actual / predicted
                if ratio < 0.25:
                    nu *= 4.0
                elif ratio > 0.75:
                    nu = max(0.25 * nu, 1.0)
        q, foot, jac, error, err2 = q_new, foot_new, jac_new, error_new, err2_new
    err = math.sqrt(err2)
    if (
        status is not SolveStatus.CONVERGED
        and status is not SolveStatus.DIVERGED
        and err <= reach_tolerance_m
    ):
        status = SolveStatus.REACHED
    return IKResult(q, status is SolveStatus.CONVERGED, err, iterations, status, foot)


def _is_stationary(
    jacobian: np.ndarray, error: np.ndarray, q: np.ndarray, limits: JointLimits | None, err: float
) -> bool:
    """First-order (KKT) stationarity of ``½‖e‖²`` over the box: the descent direction ``Jᵀe`` has no
    component that the limits allow, relative to ``‖J‖ ‖e‖``."""
    descent = jacobian.T @ error
    if limits is not None:
        at_lower = q - limits.lower_rad <= START_LIMIT_TOLERANCE_RAD
        at_upper = limits.upper_rad - q <= START_LIMIT_TOLERANCE_RAD
        descent = np.where((at_lower & (descent < 0.0)) | (at_upper & (descent > 0.0)), 0.0, descent)
    scale = float(np.linalg.norm(jacobian)) * err
    return float(np.max(np.abs(descent))) <= STATIONARY_RELATIVE_TOLERANCE * scale


def _best_probe(
    kinematics: FootKinematics,
    limits: JointLimits | None,
    q: np.ndarray,
    jacobian: np.ndarray,
    target: np.ndarray,
    err: float,
    probe_rad: float,
) -> np.ndarray | None:
    """The best probe ``q ± probe d`` (clipped to the limits) if it lowers the error below ``err``.

    Directions ``d``: the right singular vectors of ``J`` (the last ones span its null space, where a
    saddle has its negative curvature: at a straight knee, bending the knee while the hip compensates)
    and the joint axes.
    """
    best, best_err = None, err
    directions = np.vstack((np.linalg.svd(jacobian)[2], np.eye(q.size)))
    for direction in directions:
        for sign in (1.0, -1.0):
            trial = q + sign * probe_rad * direction
            if limits is not None:
                trial = np.minimum(np.maximum(trial, limits.lower_rad), limits.upper_rad)
            if np.array_equal(trial, q):
                continue
            residual = target - kinematics.position(trial)
            trial_err = float(np.sqrt(residual @ residual))
            if trial_err < best_err * (1.0 - 1e-9):
                best, best_err = trial, trial_err
    return best


class IKSolver:
    """A persistent IK solver for a control loop: kinematics + method + the last solution as warm start.

    Each :meth:`solve` starts from the previous solution (or ``q_start_rad`` when given) and reuses the
    method's solver workspace, so consecutive, nearby targets cost one or two QP steps.

    Args:
        kinematics: foot kinematics (e.g. :func:`crane_ik.kinematics.crane_swing_foot_from_hip`).
        method: IK method (e.g. ``make_method("qp-daqp", limits=PAPER_SWING_LEG_LIMITS)``).
        q_start_rad: initial joints [rad].
        tolerance_m: convergence threshold [m].
        max_iterations: most steps per call.
        compiled: use the compiled iteration (:mod:`crane_ik.compiled`: CRANE's swing leg relative to the
            hip with ``qp-daqp``; the same answers to 1e-9, ≈ 20× faster): None (default) when available,
            False never, True or raise :class:`InvalidOptionError`.
    """

    def __init__(
        self,
        kinematics: FootKinematics,
        method: IKMethod,
        q_start_rad: np.ndarray,
        tolerance_m: float = 1e-9,
        max_iterations: int = 20,
        compiled: bool | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.method = method
        self.q_rad = check_start(q_start_rad, kinematics.n_joints, method.limits, kinematics.joint_names)
        self.tolerance_m = tolerance_m
        self.max_iterations = max_iterations
        self._compiled = None
        if compiled is not False:
            from crane_ik.compiled import compile_leg_ik

            self._compiled = compile_leg_ik(self)
            if compiled and self._compiled is None:
                raise InvalidOptionError(
                    "no compiled IK for this solver: it needs CRANE's two-joint swing leg relative to the "
                    "hip (crane_swing_foot_from_hip), the qp-daqp method and numba"
                )

    @property
    def is_compiled(self) -> bool:
        """Whether :meth:`solve` runs the compiled iteration (falling back to Python where it must)."""
        return self._compiled is not None

    def solve(self, target_xz_m: np.ndarray, q_start_rad: np.ndarray | None = None) -> IKResult:
        """Solve for ``target`` [m] from the last solution (or ``q_start_rad`` [rad]); keeps the result."""
        result = None
        if self._compiled is not None:
            start = (
                self.q_rad
                if q_start_rad is None
                else check_start(
                    q_start_rad, self.kinematics.n_joints, self.method.limits, self.kinematics.joint_names
                )
            )
            # None: the solve needs the saddle probe, and the Python iteration below decides.
            result = self._compiled.solve(check_target(target_xz_m), start)
        if result is not None:
            pass
        elif q_start_rad is None:
            # The warm start is the solver's own last answer, validated and kept inside the box: the
            # per-call validation is the target's only (validation once per solver, not per call).
            method = self.method
            result = _iterate(
                self.kinematics,
                method,
                self.q_rad,
                check_target(target_xz_m),
                self.tolerance_m,
                self.max_iterations,
                DEFAULT_STALL_RAD,
                DEFAULT_PROBE_RAD,
                method.paper_iteration,
                DEFAULT_REACH_TOLERANCE_M,
            )
        else:
            result = solve_ik(
                self.kinematics, self.method, q_start_rad, target_xz_m, self.tolerance_m, self.max_iterations
            )
        if result.status is not SolveStatus.DIVERGED:
            # The next warm start inside the box: a method that leaves it (the paper's Φ(q) DLS) would
            # otherwise make every later call fail with "start outside the limits".
            limits = self.method.limits
            q = result.q_rad
            self.q_rad = (
                q if limits is None else np.minimum(np.maximum(q, limits.lower_rad), limits.upper_rad)
            )
        return result
