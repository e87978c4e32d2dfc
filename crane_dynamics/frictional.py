"""Frictional point contacts of the feet: impacts, time steps and double support on Pinocchio's solvers.

Every foot is a point contact with the ground: it pushes (``f_n >= 0``), its force stays in the Coulomb
cone ``|f_t| <= mu f_n`` and it either sticks (zero velocity), slides (tangential force on the cone's
boundary, opposing the motion) or leaves the ground (zero force). Three computations share one model:

* :meth:`PointFeet.impulse`: a plastic, frictional impact over the feet on or near the ground, at the
  impulse level: ``M (v+ - v-) = J^T p`` with ``(J v+, p)`` complementary in the cone; when the trailing
  foot separates this is :func:`pin.impulseDynamics` of the landing foot.
* :meth:`PointFeet.step`: one velocity-level time step (semi-implicit Euler with the contact impulse over
  the step): ``v+ = v + dt M^-1 (S^T tau - h) + M^-1 J^T p``, ``q+ = q + dt v+``, with each foot within
  ``activation_m`` of the ground in the problem and its gap kept (``g_n + dt v_n+ >= 0``). First order;
  what a sliding, lifting or re-landing foot needs.
* :func:`double_support_acceleration` / :meth:`PointFeet.double_support_rk4`: both feet sticking, as
  the exact constrained dynamics (KKT: ``M a + h = S^T tau + J^T f``, ``J a = -Jdot v`` plus a drift
  correction), integrated by RK4.

The impulse-level and time-step problems are the nonlinear complementarity problem of Coulomb friction
(De Saxce's correction, ``solve_ncp``) solved by :class:`pin.ADMMConstraintSolver` on the Delassus
operator of :class:`pin.ConstraintCholeskyDecomposition`: the contact solver of the Simple simulator
(Le Lidec, Montaut, Carpentier, RSS 2024). Forces and impulses are ``(f_x, f_z)`` in the world frame
(the ground's normal is +z; the planar model has no y motion, its y rows are structurally zero, so the
decomposition is regularised by ``damping``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from crane_dynamics.exceptions import StateError

#: x and z rows of a 3-row point contact (its anchor frame is the world's: normal +z).
_XZ = [0, 2]
#: Share of a foot's penetration below the ground a time step removes [-].
PENETRATION_RECOVERY = 0.1


@dataclass(frozen=True)
class ContactSolverSettings:
    """Settings of the frictional contact solves.

    Attributes:
        tolerance: absolute and relative feasibility and complementarity tolerance of ADMM [-].
        max_iterations: ADMM iteration cap (a solve that reaches it is reported as not converged).
        damping: regularisation of the Delassus decomposition [-] (the planar model's y rows are zero).
        anderson_capacity: Anderson acceleration depth of ADMM.
        activation_m: a foot within this height of the ground takes part in a time step [m].
        drift_kp, drift_kd: drift correction of the double-support dynamics, ``J a = -Jdot v - kd J v -
            kp (p - p_anchor)`` [1/s², 1/s].
    """

    tolerance: float = 1e-12
    max_iterations: int = 500
    damping: float = 1e-10
    anderson_capacity: int = 5
    activation_m: float = 2e-3
    drift_kp: float = 400.0
    drift_kd: float = 40.0

    def __post_init__(self) -> None:
        for name in ("tolerance", "damping", "activation_m", "drift_kp", "drift_kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"ContactSolverSettings.{name} must be a finite number >= 0, got {value}")
        if self.max_iterations < 1 or self.anderson_capacity < 0:
            raise ValueError("ContactSolverSettings: max_iterations >= 1 and anderson_capacity >= 0 required")


@dataclass
class ContactSolution:
    """The outcome of one impact or time step.

    Attributes:
        q: configuration after it (nq,) (the input's for an impact).
        v: velocity after it (nv,).
        impulses_ns: per foot, the contact impulse ``(p_x, p_z)`` [N s] (zero for a foot not in the
            problem); over a time step ``dt`` the mean force is ``impulses_ns / dt``.
        foot_velocities_mps: per foot, its velocity ``(v_x, v_z)`` after it [m/s], at the configuration the
            solve constrains (the step's start ``q``: what the contact law holds to zero when it sticks).
        active: per foot, whether it took part in the solve.
        iterations: ADMM iterations (0 when no foot took part).
        converged: ADMM reached its tolerance.
    """

    q: np.ndarray
    v: np.ndarray
    impulses_ns: np.ndarray
    foot_velocities_mps: np.ndarray
    active: tuple[bool, ...]
    iterations: int
    converged: bool


class PointFeet:
    """The feet of a floating planar model as frictional point contacts with the ground.

    Args:
        model: a floating model (for CRANE, the PX-PZ-RY root model of :mod:`crane_dynamics.model`).
        foot_frames: names of the foot frames, in the order of every per-foot array.
        friction_mu: Coulomb friction coefficient [-].
        settings: solver settings.
    """

    def __init__(
        self,
        model: pin.Model,
        foot_frames: Sequence[str],
        friction_mu: float,
        settings: ContactSolverSettings | None = None,
    ) -> None:
        if not (math.isfinite(friction_mu) and friction_mu >= 0):
            raise ValueError(f"friction_mu must be a finite number >= 0, got {friction_mu}")
        missing = [f for f in foot_frames if not model.existFrame(f)]
        if missing:
            raise StateError(f"the model has no frame {', '.join(missing)}")
        self.model, self.data = model, model.createData()
        self.friction_mu = float(friction_mu)
        self.settings = settings or ContactSolverSettings()
        self.frame_ids = [model.getFrameId(f) for f in foot_frames]
        self._problems: dict[tuple[int, ...], tuple] = {}
        s = self.settings
        self._admm = pin.ADMMSolverSettings()
        self._admm.solve_ncp = True  # Coulomb's law itself (the convex relaxation makes a sliding foot hop)
        self._admm.anderson_capacity = s.anderson_capacity
        self._admm.admm_update_rule = pin.ADMMUpdateRule.SPECTRAL
        self._admm.max_iterations = s.max_iterations
        for name in (
            "absolute_feasibility_tol",
            "relative_feasibility_tol",
            "absolute_complementarity_tol",
            "relative_complementarity_tol",
        ):
            setattr(self._admm, name, s.tolerance)

    @property
    def n_feet(self) -> int:
        return len(self.frame_ids)

    # -- kinematics ----------------------------------------------------------------------------------------
    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        """Per foot ``(x, z)`` [m]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[f].translation[_XZ] for f in self.frame_ids])

    def foot_jacobians(self, q: np.ndarray) -> np.ndarray:
        """Per foot the (2, nv) Jacobian of ``(x, z)`` in the world frame."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return np.array(
            [
                pin.getFrameJacobian(self.model, self.data, f, pin.LOCAL_WORLD_ALIGNED)[_XZ, :]
                for f in self.frame_ids
            ]
        )

    def foot_velocities(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Per foot ``(v_x, v_z)`` [m/s]."""
        return self.foot_jacobians(q) @ v

    # -- the conic problem ---------------------------------------------------------------------------------
    def _problem(self, feet: tuple[int, ...]):
        """Constraint models, datas, ADMM solver and result for this set of feet (built once)."""
        if feet not in self._problems:
            models = pin.StdVec_ConstraintModel()
            for k in feet:
                frame = self.model.frames[self.frame_ids[k]]
                contact = pin.PointContactConstraintModel(
                    self.model, 0, pin.SE3.Identity(), frame.parentJoint, frame.placement
                )
                contact.setFriction(self.friction_mu)
                models.append(pin.ConstraintModel(contact))
            datas = pin.StdVec_ConstraintData()
            for cm in models:
                datas.append(cm.createData())
            size = 3 * len(feet)
            self._problems[feet] = (models, datas, pin.ADMMConstraintSolver(size), pin.ADMMSolverResult())
        return self._problems[feet]

    def _solve(self, q: np.ndarray, feet: tuple[int, ...], drift_mps: np.ndarray, shift: np.ndarray):
        """Impulses ``p`` (3 per foot: x, y, z) with ``J v+ = drift + G p + shift`` in the NCP sense;
        returns (p, J, iterations, converged). ``drift``: the feet's velocities without contact."""
        models, datas, solver, result = self._problem(feet)
        model, data = self.model, self.data
        pin.crba(model, data, q, pin.Convention.WORLD)  # the decomposition needs the mass matrix first
        for k, cm in zip(feet, models, strict=True):  # the anchors under the feet (extract(): a reference)
            cm.extract().joint1_placement = pin.SE3(np.eye(3), data.oMf[self.frame_ids[k]].translation.copy())
        for cm, cd in zip(models, datas, strict=True):
            cm.calc(model, data, cd)
        chol = pin.ConstraintCholeskyDecomposition(model, data, models, datas)
        chol.compute(model, data, models, datas, self.settings.damping)
        jac = pin.getConstraintsJacobian(model, data, models, datas)
        g = jac @ drift_mps + shift
        converged = solver.solve(
            chol.getDelassusOperatorCholeskyExpression(), g, models, datas, self._admm, result
        )
        return result.retrieveConstraintImpulses().copy(), jac, int(result.iterations), bool(converged)

    def _solution(self, q, v_before, feet, p, jac, iterations, converged, q_after=None) -> ContactSolution:
        impulses = np.zeros((self.n_feet, 2))
        for i, k in enumerate(feet):
            impulses[k] = p[3 * i : 3 * i + 3][_XZ]
        v_after = v_before + (pin.computeMinverse(self.model, self.data, q) @ (jac.T @ p) if feet else 0.0)
        q_out = q if q_after is None else q_after(v_after)
        active = tuple(k in feet for k in range(self.n_feet))
        return ContactSolution(
            q_out, v_after, impulses, self.foot_velocities(q, v_after), active, iterations, converged
        )

    def impulse(self, q: np.ndarray, v_minus: np.ndarray, feet: Sequence[int]) -> ContactSolution:
        """A plastic, frictional impact of ``feet`` (indices into ``foot_frames``) at configuration ``q``.

        Each foot's post-impact velocity and impulse are complementary in the Coulomb cone: it sticks
        (``v = 0``), slides (impulse on the cone's boundary) or separates (``v_z >= 0``, no impulse).
        """
        feet = tuple(sorted(set(int(k) for k in feet)))
        if not feet:
            return self._solution(q, v_minus.copy(), feet, np.zeros(0), np.zeros((0, self.model.nv)), 0, True)
        self.foot_positions(q)
        p, jac, iterations, converged = self._solve(q, feet, v_minus, np.zeros(3 * len(feet)))
        return self._solution(q, v_minus, feet, p, jac, iterations, converged)

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float, ground_heights_m: np.ndarray
    ) -> ContactSolution:
        """One time step of ``dt_s`` [s] under the generalized force ``tau`` (nv,) [N, N m].

        Args:
            q, v: floating configuration and velocity.
            tau: generalized force (zeros on the root's rows for joint torques).
            dt_s: the step [s].
            ground_heights_m: per foot, the ground's height under it [m] (``-inf``: no ground, a gap).
        """
        heights = self.foot_positions(q)[:, 1] - np.asarray(ground_heights_m, dtype=float)
        feet = tuple(k for k in range(self.n_feet) if heights[k] <= self.settings.activation_m)
        v_free = v + dt_s * pin.aba(self.model, self.data, q, v, tau, pin.Convention.WORLD)
        if not feet:
            return self._solution(
                q,
                v_free,
                feet,
                np.zeros(0),
                np.zeros((0, self.model.nv)),
                0,
                True,
                lambda v_next: q + dt_s * v_next,
            )
        # A gap above the ground closes within the step at most: g_n + dt v_n+ >= 0. A foot below it (by
        # the step's linear position update, nanometres; or a start state in the ground) is moved out by
        # PENETRATION_RECOVERY of its depth per step, not at once: a full correction would leave the
        # push-out speed in the state (energy the contact does not have).
        shift = np.zeros(3 * len(feet))
        for i, k in enumerate(feet):
            gap = heights[k]
            shift[3 * i + 2] = (gap if gap >= 0.0 else PENETRATION_RECOVERY * gap) / dt_s
        p, jac, iterations, converged = self._solve(q, feet, v_free, shift)
        return self._solution(
            q, v_free, feet, p, jac, iterations, converged, lambda v_next: q + dt_s * v_next
        )


def double_support_acceleration(
    feet: PointFeet,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    anchors_xz_m: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations (nv,) and per-foot ground forces ``(f_x, f_z)`` [N] with every foot held in place.

    ``M a + h = tau + sum_k J_k^T f_k`` and ``J_k a = -Jdot_k v - kd J_k v - kp (p_k - anchor_k)`` (no drift
    correction without anchors), solved as one KKT system.
    """
    model, data = feet.model, feet.data
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.nonLinearEffects(model, data, q, v)
    jacobians = feet.foot_jacobians(q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    rows = []
    for k, f in enumerate(feet.frame_ids):
        drift = pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear[_XZ]
        rhs = -drift
        if anchors_xz_m is not None:
            s = feet.settings
            rhs = (
                rhs
                - s.drift_kd * (jacobians[k] @ v)
                - s.drift_kp * (data.oMf[f].translation[_XZ] - anchors_xz_m[k])
            )
        rows.append(rhs)
    jac = jacobians.reshape(-1, model.nv)
    n = jac.shape[0]
    kkt = np.block([[mass, -jac.T], [jac, np.zeros((n, n))]])
    solution = np.linalg.solve(kkt, np.concatenate([tau - bias, *rows]))
    return solution[: model.nv], solution[model.nv :].reshape(-1, 2)


def double_support_rk4(
    feet: PointFeet, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt_s: float, anchors_xz_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One RK4 step of ``dt_s`` [s] of double support with the feet held at ``anchors_xz_m``.

    Returns ``(q, v)`` after the step and the ground forces at its start (per foot ``(f_x, f_z)`` [N]).
    """
    a1, forces = double_support_acceleration(feet, q, v, tau, anchors_xz_m)
    q2, v2 = q + 0.5 * dt_s * v, v + 0.5 * dt_s * a1
    a2, _ = double_support_acceleration(feet, q2, v2, tau, anchors_xz_m)
    q3, v3 = q + 0.5 * dt_s * v2, v + 0.5 * dt_s * a2
    a3, _ = double_support_acceleration(feet, q3, v3, tau, anchors_xz_m)
    q4, v4 = q + dt_s * v3, v + dt_s * a3
    a4, _ = double_support_acceleration(feet, q4, v4, tau, anchors_xz_m)
    q_next = q + dt_s / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
    v_next = v + dt_s / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q_next, v_next, forces


__all__ = [
    "ContactSolution",
    "ContactSolverSettings",
    "PointFeet",
    "double_support_acceleration",
    "double_support_rk4",
]
