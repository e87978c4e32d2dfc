"""The paper's eq. 7 as an exact box-constrained QP, on several solvers.

    min_Δq  ½ Δqᵀ (JᵀJ + λ_eff² I) Δq − (Jᵀe)ᵀ Δq
    s.t.    q_min − q ≤ Δq ≤ q_max − q                                                     (eq. 7)

which is ``‖J Δq − e‖² + λ² ‖Δq‖²`` up to a factor ½ and a constant. Every backend keeps one persistent,
warm-started workspace per method object, with tolerances tight enough to hold the box to 1e-9 rad:

* ``qp-daqp``: DAQP (a dual active-set method: exact on box QPs), ``daqp.Model`` reused;
* ``qp-proxsuite``: ProxSuite dense ProxQP with its native box constraints, warm-started,
  eps 1e-12 and the duality-gap check (measured: at the default eps 1e-5 a warm start returned
  answers up to 0.1 rad off while reporting success);
* ``qp-osqp``: OSQP 1.x, ``update()`` on one workspace, eps 1e-10 (absolute and relative), warm start;
* ``qp-<name>`` / ``qpsolvers-<name>``: any other ``qpsolvers`` backend (``quadprog``, ``proxqp`` ...):
  a fresh problem every call (qpsolvers has no persistent workspace).

The backend's answer is finally projected onto the box (a no-op for an exact solver);
``last_raw_violation_rad`` keeps how far the unprojected answer was outside, so tests can check each
backend's own accuracy.
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from crane_dynamics.limits import JointLimits
from crane_ik.exceptions import InvalidOptionError, SolverFailedError
from crane_ik.methods.base import IKMethod, StepStatus

#: A bound counts as active when the step lies this close to it [rad].
ACTIVE_BOUND_TOLERANCE_RAD = 1e-12


class BoxQPMethod(IKMethod):
    """Eq. 7 as a box QP; subclasses provide the backend call :meth:`solve_box_qp`.

    Args:
        limits: joint box [rad].
        damping: λ [m/rad]; must be > 0 so the QP stays strictly convex at a singularity.
        lm_damping: μ [1/rad²].
    """

    enforces_limits = True
    #: The backend keeps a workspace between calls.
    persistent: bool = True

    def __init__(
        self, limits: JointLimits | None = None, damping: float = 1e-4, lm_damping: float = 0.1
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        if not self.damping > 0.0:
            raise InvalidOptionError(f"{self.name} needs damping > 0 (a strictly convex QP), got {damping}")
        self.last_raw_violation_rad = 0.0

    @abstractmethod
    def solve_box_qp(
        self, hessian: np.ndarray, linear: np.ndarray, lower: np.ndarray, upper: np.ndarray
    ) -> np.ndarray:
        """``argmin ½ xᵀ H x + fᵀ x`` s.t. ``lower ≤ x ≤ upper``.

        Raises:
            SolverFailedError: the backend reports a failure.
        """

    def increment(
        self, q_rad: np.ndarray, jacobian: np.ndarray, error_m: np.ndarray, damping_scale: float = 1.0
    ) -> tuple[np.ndarray, StepStatus]:
        hessian = self.damped_hessian(jacobian, self.damping_squared(error_m, damping_scale))
        linear = -(jacobian.T @ error_m)
        lower = self._lower - q_rad
        upper = self._upper - q_rad
        step = self.solve_box_qp(hessian, linear, lower, upper)
        # Smallest distance to a bound: negative when the backend's answer is outside the box.
        steps, lows, ups = step.tolist(), lower.tolist(), upper.tolist()
        margin = min(min(map(float.__sub__, steps, lows)), min(map(float.__sub__, ups, steps)))
        self.last_raw_violation_rad = max(-float(margin), 0.0)
        if margin < 0.0:
            step = np.minimum(np.maximum(step, lower), upper)
        return step, StepStatus.LIMITED if margin <= ACTIVE_BOUND_TOLERANCE_RAD else StepStatus.OK


class DaqpBoxQP(BoxQPMethod):
    """``qp-daqp``: one persistent ``daqp.Model``; DAQP hot-starts from the previous active set."""

    name = "qp-daqp"

    def __init__(
        self, limits: JointLimits | None = None, damping: float = 1e-4, lm_damping: float = 0.1
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        import daqp

        self._daqp = daqp
        self.reset()

    def reset(self) -> None:
        self._model = self._daqp.Model()
        self._set_up = False
        self._no_rows = np.zeros((0, self._lower.size))

    def solve_box_qp(self, hessian, linear, lower, upper):
        if self._set_up:
            self._model.update(H=hessian, f=linear, bupper=upper, blower=lower)
        else:
            flag, _ = self._model.setup(hessian, linear, self._no_rows, upper, lower)
            if flag < 0:
                raise SolverFailedError(f"DAQP setup failed with exit flag {flag}")
            # Bounds are held by the active set; the primal tolerance only decides when an inactive bound
            # counts as violated, so it is set far below the 1e-9 rad the limits must hold.
            self._model.settings = {"primal_tol": 1e-12}
            self._set_up = True
        x, _, flag, _ = self._model.solve()
        if flag < 0:
            self.reset()
            raise SolverFailedError(f"DAQP failed with exit flag {flag} on a strictly convex box QP")
        return x


class ProxsuiteBoxQP(BoxQPMethod):
    """``qp-proxsuite``: ProxSuite dense ProxQP, native box constraints, warm-started from the last result."""

    name = "qp-proxsuite"

    def __init__(
        self,
        limits: JointLimits | None = None,
        damping: float = 1e-4,
        lm_damping: float = 0.1,
        eps_abs: float = 1e-12,
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        import proxsuite

        self._proxqp = proxsuite.proxqp
        self.eps_abs = float(eps_abs)
        self.reset()

    def reset(self) -> None:
        n = self._lower.size
        qp = self._proxqp.dense.QP(n, 0, 0, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        # ProxQP's primal proximal term (default 1e-6) biases the answer along the Hessian's weak direction
        # by ~rho / lambda_min even at eps_abs 1e-12: near the straight knee (lambda_min ~ 1e-8, the IK's
        # damping) the step came out 5e-4 off and the iteration stalled at 1.6e-9 m. rho far below the
        # damping makes each step DAQP's.
        qp.settings.default_rho = 1e-11
        qp.settings.check_duality_gap = True
        qp.settings.eps_duality_gap_abs = self.eps_abs
        qp.settings.eps_duality_gap_rel = 0.0
        qp.settings.verbose = False
        self._qp = qp
        self._set_up = False

    def solve_box_qp(self, hessian, linear, lower, upper):
        qp = self._qp
        if self._set_up:
            qp.update(H=hessian, g=linear, l_box=lower, u_box=upper)
            qp.solve()
        else:
            qp.init(H=hessian, g=linear, l_box=lower, u_box=upper)
            qp.solve()
            # Only once a result exists: asking for a warm start before the first solve crashes
            # proxsuite 0.8 (segmentation fault).
            qp.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._set_up = True
        status = qp.results.info.status
        if status != self._proxqp.QPSolverOutput.PROXQP_SOLVED:
            # The workspace is dropped, so the next solve starts cold: solve_ik retries the step that way
            # (a warm start from an answer kilometres off can exhaust the iterations on an ordinary QP).
            self.reset()
            raise SolverFailedError(f"ProxQP returned {status} on a strictly convex box QP")
        return qp.results.x.copy()


class OsqpBoxQP(BoxQPMethod):
    """``qp-osqp``: one OSQP 1.x workspace updated in place; eps 1e-10, warm start."""

    name = "qp-osqp"

    def __init__(
        self,
        limits: JointLimits | None = None,
        damping: float = 1e-4,
        lm_damping: float = 0.1,
        eps: float = 1e-10,
    ) -> None:
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        import osqp
        from scipy import sparse

        self._osqp = osqp
        self._sparse = sparse
        self.eps = float(eps)
        n = self._lower.size
        # Fixed upper-triangular pattern (columns in order), so update(Px=...) always matches it even when
        # an entry of JᵀJ happens to be 0.
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))
        self._rows, self._cols = rows[order], cols[order]
        self.reset()

    def reset(self) -> None:
        self._solver = None

    def solve_box_qp(self, hessian, linear, lower, upper):
        values = hessian[self._rows, self._cols]
        if self._solver is None:
            n = self._lower.size
            sparse = self._sparse
            p_upper = sparse.csc_matrix((values, (self._rows, self._cols)), shape=(n, n))
            self._solver = self._osqp.OSQP()
            self._solver.setup(
                P=p_upper,
                q=linear,
                A=sparse.identity(n, format="csc"),
                l=lower,
                u=upper,
                eps_abs=self.eps,
                eps_rel=self.eps,
                # Polishing did not change the answers here (same 4e-7 rad worst step error against an
                # exact solver, raw bound error 3e-11 rad) and OSQP 1.1 prints a line on stdout each time it
                # finds nothing to polish, whatever `verbose` says: it stays off.
                polishing=False,
                warm_starting=True,
                verbose=False,
                max_iter=20000,
            )
        else:
            self._solver.update(Px=values, q=linear, l=lower, u=upper)
        result = self._solver.solve(raise_error=False)
        # "Solved inaccurate" (tolerance 1e-10 not met within max_iter) still returns a polished,
        # near-optimal point; it is accepted and projected onto the box like every answer.
        accepted = (self._osqp.SolverStatus.OSQP_SOLVED, self._osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        if result.info.status_val == self._osqp.SolverStatus.OSQP_SIGINT:
            # OSQP catches Ctrl-C itself and returns; hand the interrupt on, it is not a solver failure.
            self.reset()
            raise KeyboardInterrupt
        if result.info.status_val not in accepted:
            status = result.info.status
            self.reset()
            raise SolverFailedError(f"OSQP returned {status!r} on a strictly convex box QP")
        return np.array(result.x)


#: Tolerances for qpsolvers backends whose defaults are too loose for 1e-9 rad.
QPSOLVERS_OPTIONS: dict[str, dict[str, float | bool]] = {
    "proxqp": {"eps_abs": 1e-12, "eps_rel": 0.0, "check_duality_gap": True},
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False},
    "daqp": {"primal_tol": 1e-12},
}


class QpsolversBoxQP(BoxQPMethod):
    """``qp-<name>``: eq. 7 through ``qpsolvers.solve_problem`` with backend ``solver``.

    qpsolvers builds a new solver problem on each call, so this path is slow (it is the reference for
    what the persistent backends save).

    Args:
        solver: a name in ``qpsolvers.available_solvers``.
        solver_options: extra keyword options for that backend (merged over :data:`QPSOLVERS_OPTIONS`).
    """

    persistent = False

    def __init__(
        self,
        solver: str,
        limits: JointLimits | None = None,
        damping: float = 1e-4,
        lm_damping: float = 0.1,
        solver_options: dict | None = None,
    ) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise InvalidOptionError(
                f"qpsolvers backend {solver!r} is not installed; "
                f"available: {', '.join(qpsolvers.available_solvers)}"
            )
        self.name = f"qp-{solver}"
        super().__init__(limits=limits, damping=damping, lm_damping=lm_damping)
        self._qpsolvers = qpsolvers
        self.solver = solver
        self.solver_options = {**QPSOLVERS_OPTIONS.get(solver, {}), **(solver_options or {})}

    def solve_box_qp(self, hessian, linear, lower, upper):
        problem = self._qpsolvers.Problem(hessian, linear, lb=lower, ub=upper)
        solution = self._qpsolvers.solve_problem(problem, solver=self.solver, **self.solver_options)
        if not solution.found or solution.x is None:
            raise SolverFailedError(
                f"qpsolvers backend {self.solver!r} found no solution of a strictly convex box QP"
            )
        return np.asarray(solution.x, dtype=float)
