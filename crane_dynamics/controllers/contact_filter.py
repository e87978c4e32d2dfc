r"""A contact-consistent torque filter: the joint torque closest to the controller's that a point foot can
carry.

The stance foot's ground force is affine in the joint torques, :math:`f(\tau) = f_0 + B\tau`
(:func:`crane_dynamics.contact.stance_affine`). The filter solves, at every control period,

.. math::

    \min_\tau\ \tfrac12 \|\tau - \tau_c\|^2 \quad \text{s.t.}\quad
    f_z(\tau) \ge f_{z,\min},\quad |f_x(\tau)| \le \mu_c f_z(\tau),\quad
    |\dot q + \Delta t\, \ddot q(\tau)| \le \dot q_{\max},\quad |\tau| \le \tau_{\max},

a 4-variable QP (DAQP, exact; optionally weighted by the joint accelerations, see
:class:`ContactFilterConfig`), with :math:`\tau_c` the commanded torque [N m], a normal-force floor and a
friction coefficient below the simulator's (the margins cover the change of state over one period), and
the joint-speed bound on the velocity the period would reach. When the command already satisfies every
row the QP returns it unchanged (the filter is then inactive: it only acts where the contact would be
lost). This is the contact constraint of whole-body controllers (e.g. the friction-cone rows of a
task-space QP) applied after a joint-level controller; it leaves the walker's structure as it is:
foothold → swing trajectory → IK → joint reference → joint controller → **contact filter** → torque.

If no torque satisfies every row (the passive dynamics alone would pull), the rows are relaxed in turn
(speed, then friction) and the closest torque to the command is returned; the simulator then reports the
event the state leads to, never hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_dynamics.contact import stance_affine
from crane_dynamics.coordinates import RELABEL_INV, TORQUE_MAP


@dataclass(frozen=True)
class ContactFilterConfig:
    """Margins of :class:`ContactTorqueFilter`.

    Attributes:
        min_normal_force_n: normal-force floor f_z,min [N] (> the simulator's 0 N: the force drifts
            within a period).
        friction_mu: friction coefficient μ_c [-] used by the filter, below the simulator's 0.8.
        speed_fraction: fraction of the URDF velocity limit the joints may reach at the end of a period
            [-], in (0, 1].
        acceleration_weighted: minimise the change of the joint accelerations,
            ``‖A (τ − τ_c)‖²`` with ``A = ∂q̈/∂τ``, instead of the change of the torques: the filter then
            takes torque where it moves the joints least (the heavy stance leg) and keeps the light swing
            leg on its path.
    """

    min_normal_force_n: float = 8.0
    friction_mu: float = 0.6
    speed_fraction: float = 0.9
    acceleration_weighted: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_normal_force_n) and self.min_normal_force_n >= 0):
            raise ValueError(f"min_normal_force_n must be >= 0 [N], got {self.min_normal_force_n!r}")
        if not (math.isfinite(self.friction_mu) and self.friction_mu > 0):
            raise ValueError(f"friction_mu must be > 0, got {self.friction_mu!r}")
        if not 0.0 < self.speed_fraction <= 1.0:
            raise ValueError(f"speed_fraction must be in (0, 1], got {self.speed_fraction!r}")


class ContactTorqueFilter:
    """Projects commanded joint torques onto those the stance foot's contact can carry.

    Args:
        config: margins (:class:`ContactFilterConfig`).

    Attributes:
        calls: filter calls since the last :meth:`reset`.
        active: calls that changed the command (by more than 1e-9 N m).
        infeasible: calls where no torque satisfied every row.
    """

    def __init__(self, config: ContactFilterConfig | None = None) -> None:
        import daqp

        self._daqp = daqp
        self.config = config or ContactFilterConfig()
        self._data = None
        self.reset()

    def reset(self) -> None:
        self.calls = 0
        self.active = 0
        self.infeasible = 0

    def __call__(self, state, sim, tau_command: np.ndarray) -> np.ndarray:
        """The filtered torque q1..q4 [N m] for ``state`` (a :class:`~crane_dynamics.simulator.HybridState`)
        in ``sim`` (a :class:`~crane_dynamics.simulator.HybridSimulator`)."""
        cfg = self.config
        self.calls += 1
        if self._data is None:
            self._data = sim.pinned.createData()
        model, data = sim.pinned, self._data
        stance = state.stance
        tau_max = np.asarray(sim.torque_limits_nm, dtype=float)
        tau_c = np.clip(np.asarray(tau_command, dtype=float), -tau_max, tau_max)
        affine = stance_affine(model, data, state.qp, state.vp, TORQUE_MAP[stance], sim.params.total_mass_kg)
        f0, b = affine.f0, affine.force_per_torque
        # Joint accelerations q1..q4: the joint rows of RELABEL_INV applied to the pinned ones.
        rows = RELABEL_INV[stance][1:]
        acc0 = rows @ affine.ap0
        acc_b = rows @ affine.ap_per_torque
        rate = rows @ state.vp
        v_max = cfg.speed_fraction * np.asarray(sim.params.velocity_limits_radps, dtype=float)
        dt = sim.config.control_dt_s
        mu = cfg.friction_mu
        contact_a = np.vstack([b[1], b[0] - mu * b[1], -b[0] - mu * b[1]])
        contact_lo = np.array([cfg.min_normal_force_n - f0[1], -1e30, -1e30])
        contact_hi = np.array([1e30, mu * f0[1] - f0[0], mu * f0[1] + f0[0]])
        speed_a = dt * acc_b
        speed_lo = -v_max - rate - dt * acc0
        speed_hi = v_max - rate - dt * acc0
        # A command that satisfies every row is returned as it is.
        c = contact_a @ tau_c
        s = speed_a @ tau_c
        if (
            np.all(c >= contact_lo - 1e-9)
            and np.all(c <= contact_hi + 1e-9)
            and np.all(s >= speed_lo - 1e-12)
            and np.all(s <= speed_hi + 1e-12)
        ):
            return tau_c
        for with_speed, with_friction in ((True, True), (False, True), (False, False)):
            a_rows, lo_rows, hi_rows = [contact_a[:1]], [contact_lo[:1]], [contact_hi[:1]]
            if with_friction:
                a_rows.append(contact_a[1:])
                lo_rows.append(contact_lo[1:])
                hi_rows.append(contact_hi[1:])
            if with_speed:
                a_rows.append(speed_a)
                lo_rows.append(speed_lo)
                hi_rows.append(speed_hi)
            a = np.ascontiguousarray(np.vstack(a_rows))
            upper = np.concatenate([tau_max, *hi_rows])
            lower = np.concatenate([-tau_max, *lo_rows])
            sense = np.zeros(upper.size, dtype=np.int32)
            if self.config.acceleration_weighted:
                hessian = acc_b.T @ acc_b + 1e-6 * np.eye(4)
            else:
                hessian = np.eye(4)
            x, _, flag, _ = self._daqp.solve(hessian, -hessian @ tau_c, a, upper, lower, sense)
            if flag > 0:
                if not (with_speed and with_friction):
                    self.infeasible += 1
                if np.max(np.abs(x - tau_c)) > 1e-9:
                    self.active += 1
                return np.asarray(x, dtype=float)
        self.infeasible += 1
        # Not even the normal-force floor can be met: the torque in the box with the largest f_z.
        self.active += 1
        return np.where(b[1] >= 0, tau_max, -tau_max)

    def stats(self) -> dict[str, int]:
        """``calls``, ``active`` and ``infeasible`` counts since the last reset."""
        return {"calls": self.calls, "active": self.active, "infeasible": self.infeasible}


__all__ = ["ContactFilterConfig", "ContactTorqueFilter"]
