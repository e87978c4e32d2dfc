"""A rollout in progress: the hybrid simulator's loop as named steps, advanced in pieces.

:meth:`HybridSimulator.start <crane_dynamics.simulator.HybridSimulator.start>` validates the start and
returns a :class:`Rollout`; :meth:`Rollout.advance` runs control periods until the rollout ends or the
time reaches ``until_t_s`` (a step-able simulation: a learner can act between two calls);
:meth:`Rollout.finish` turns it into a :class:`~crane_dynamics.simulator.SimResult`.
:meth:`HybridSimulator.run <crane_dynamics.simulator.HybridSimulator.run>` is ``start``, one ``advance``
and ``finish``. One control period, in order (:meth:`Rollout._period`): the controller's torque and its
limits, the ground force at the period's start, integration, the swing foot's clearance (arming, toe
scuff), then either the touchdown (:meth:`Rollout._touchdown`: located, checked, impact, relabelling) or
the end-of-period checks (force, joint speed, falls). On the fast backend the quiet periods before it run
compiled (:meth:`Rollout._compiled_periods`), and the period where anything can happen runs here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from crane_dynamics.contact import contact_violation
from crane_dynamics.contact_modes import (
    AIR,
    STICK,
    Support,
    describe_change,
    inside_cone,
    modes_from_solution,
    single_support_modes,
    support_of,
)
from crane_dynamics.coordinates import RELABEL_INV, TORQUE_MAP, pinned_from_floating
from crane_dynamics.events import EventKind
from crane_dynamics.impact import ImpactResult, rigid_impact
from crane_dynamics.simulator import Event, HybridState, ImpactRecord, SimResult


class _Samples:
    """A rollout's samples, kept in blocks: one per period run in Python, one per compiled chunk."""

    # t qp vp stance foot tau grf mode foot_force foot_v support
    _N_BLOCKS = 11

    def __init__(self) -> None:
        self._blocks: list[list[np.ndarray]] = [[] for _ in range(self._N_BLOCKS)]
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def add(
        self,
        st: HybridState,
        tau: np.ndarray,
        modes: tuple[int, ...] | None = None,
        foot_v: np.ndarray | None = None,
    ) -> None:
        """One sample; its ground forces are unknown (NaN) until :meth:`set_last_force`."""
        values = (
            np.array([st.t_s]),
            st.qp.reshape(1, -1),
            st.vp.reshape(1, -1),
            np.array([st.stance], dtype=np.int8),
            np.asarray(st.stance_foot_xz, dtype=float).reshape(1, 2),
            np.asarray(tau, dtype=float).reshape(1, 4),
            np.full((1, 2), np.nan),
            np.array([modes if modes is not None else single_support_modes(st.stance)], dtype=np.int8),
            np.full((1, 2, 2), np.nan),
            (np.zeros((1, 2)) if foot_v is None else np.asarray(foot_v, dtype=float).reshape(1, 2)),
            np.zeros(1, dtype=np.int8),  # how the period that starts here runs: single support until said
        )
        for block, value in zip(self._blocks, values, strict=True):
            block.append(value)
        self._n += 1

    def extend_compiled(self, ticks, n: int, stance: int, foot_xz: np.ndarray) -> None:
        """``n`` samples committed by compiled ticks (single support); the first tick's start force is the
        force of the sample before them."""
        self.set_last_force(ticks.force[0])
        grf = np.empty((n, 2))
        grf[:-1] = ticks.force[1:n]
        grf[-1] = np.nan
        values = (
            ticks.t[:n].copy(),
            ticks.qp[:n].copy(),
            ticks.vp[:n].copy(),
            np.full(n, stance, dtype=np.int8),
            np.tile(np.asarray(foot_xz, dtype=float), (n, 1)),
            ticks.tau[:n].copy(),
            grf,
            np.tile(np.array(single_support_modes(stance), dtype=np.int8), (n, 1)),
            np.full((n, 2, 2), np.nan),
            np.zeros((n, 2)),
            np.zeros(n, dtype=np.int8),
        )
        for block, value in zip(self._blocks, values, strict=True):
            block.append(value)
        self._n += n

    def set_last_force(self, force: np.ndarray) -> None:
        self._blocks[6][-1][-1] = force

    def set_last_foot_forces(self, forces: np.ndarray) -> None:
        """Both feet's forces (left, right) of the last sample, where known besides its stance force."""
        self._blocks[8][-1][-1] = forces

    def set_last_support(self, support: Support) -> None:
        """How the period that starts at the last sample was integrated (:data:`SUPPORT_CODES`)."""
        self._blocks[10][-1][-1] = SUPPORT_CODES[support]

    def set_last_foot_v(self, foot_v: np.ndarray) -> None:
        self._blocks[9][-1][-1] = foot_v

    def set_last_modes(self, modes: tuple[int, ...]) -> None:
        """The contact modes (left, right) of the period that starts at the last sample."""
        self._blocks[7][-1][-1] = modes

    def last_force(self) -> np.ndarray:
        return self._blocks[6][-1][-1]

    def last_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._blocks[1][-1][-1], self._blocks[2][-1][-1]

    def arrays(self) -> list[np.ndarray]:
        return [np.concatenate(block) for block in self._blocks]


#: ``SimResult.support`` codes: how a control period was integrated.
SUPPORT_CODES = {Support.SINGLE: 0, Support.DOUBLE: 1, Support.FREE: 2}

#: Slack of the time comparisons [s] (the step grid drifts off 1 ms after a located touchdown).
TIME_EPS_S = 1e-12


class Rollout:
    """One rollout of ``controller`` in ``sim`` from ``initial`` (built by ``HybridSimulator.start``).

    Attributes:
        state: the current hybrid state.
        done: the rollout has ended (``termination`` says how).
        termination: ``"time_limit"`` until something else ends it.
    """

    def __init__(self, sim, controller, initial: HybridState, n_steps: int | None, progress: bool) -> None:
        self.sim, self.controller, self.n_steps = sim, controller, n_steps
        cfg = sim.config
        self._dt = cfg.control_dt_s
        self._mu, self._f_min = cfg.friction_mu, cfg.min_normal_force_n
        self._frictional = cfg.contact_model == "frictional"
        # The pinned model stops (or records) where the stance foot's force leaves its cone or a joint
        # overspeeds; the frictional one changes the contact modes there instead, a run ends only by a
        # fall, and the metrics count a joint over its speed limit.
        self._stop_on_physics = cfg.physics_checks == "stop" and not self._frictional
        self._stop_on_speed = self._stop_on_physics
        self._support = Support.SINGLE
        self._modes = single_support_modes(initial.stance)
        self._foot_v = np.zeros(2)
        self._anchors: np.ndarray | None = None
        self._feet = None
        self._said_unconverged = False
        self._lowest = sim.terrain.lowest_support_m
        self.state = initial.copy()
        controller.reset(self.state, sim)
        self._bar = None
        if progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=n_steps, desc="steps", unit="step", disable=None)
        self.samples = _Samples()
        self.impacts: list[ImpactRecord] = []
        self.events: list[Event] = []
        self._compiled = sim._compiled_ticks(controller)
        self._armed = False
        self._last_tau_p: np.ndarray | None = None
        self.termination = EventKind.TIME_LIMIT
        self.done = False
        self.wall_time_s = 0.0
        self.samples.add(self.state, np.zeros(4))
        self._fail(self._speed_event(self.state))

    # -- the loop -------------------------------------------------------------------------------------------
    def advance(
        self, until_t_s: float | None = None, stop_before: Callable[[HybridState], bool] | None = None
    ) -> bool:
        """Run control periods until the rollout ends, its time reaches ``until_t_s`` [s] (None: the
        time limit), or ``stop_before(state)`` is true before a period; returns ``done``.

        The last period may end past ``until_t_s`` by less than one. ``stop_before`` is checked before
        every period but the first of the call (so a rollout paused there moves on when advanced again):
        a learner's decision points (:mod:`crane_rl.closed_loop.residual_env`). A compiled controller
        stops before such a period itself (its compiled form hands the decision tick to Python).
        """
        t0 = time.perf_counter()
        max_time = self.sim.config.max_time_s
        limit = max_time if until_t_s is None else min(float(until_t_s), max_time)
        first = True
        while not self.done and self.state.t_s < limit - TIME_EPS_S:
            if stop_before is not None and not first and stop_before(self.state):
                break
            if (
                self._compiled is not None
                and self._support is Support.SINGLE
                # At the pause the compiled code goes on only if it can take the decision there itself.
                and (not first or stop_before is None or self._compiled.resumes_at_pause())
            ):
                t_start = self.state.t_s
                self._compiled_periods(limit)
                if self.state.t_s > t_start:
                    first = False
                if not self.state.t_s < limit - TIME_EPS_S:
                    break
                if self._compiled.chunk_was_full:
                    continue  # the next period is quiet as far as anyone knows
                if stop_before is not None and not first and stop_before(self.state):
                    break
            first = False
            self._period()
        if not self.done and not self.state.t_s < max_time - TIME_EPS_S:
            self.done = True  # the time limit
        self.wall_time_s += time.perf_counter() - t0
        return self.done

    def finish(self) -> SimResult:
        """The rollout as a :class:`SimResult` (the time-limit event added if it ended there)."""
        sim, state, samples = self.sim, self.state, self.samples
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        post_impact_last = bool(self.impacts) and self.impacts[-1].sample_index == len(samples) - 1
        if (
            self._last_tau_p is not None
            and not post_impact_last
            and not np.isfinite(samples.last_force()).all()
            and self._support is Support.SINGLE  # elsewhere the pinned force is not the foot's
        ):
            # The last sample ends a period and starts none: its force under the torque held over it.
            samples.set_last_force(sim._pinned_force(*samples.last_state(), self._last_tau_p))
        events = list(self.events)
        if self.termination == EventKind.TIME_LIMIT:
            events.append(Event(EventKind.TIME_LIMIT, state.t_s, float(sim.hip_xz(state)[0][0]), ""))
        t, qp, vp, stance, feet, taus, grfs, modes, foot_forces, foot_v, support = samples.arrays()
        # Record mode checks nothing while it runs: the end of every period is computed here, so the
        # metrics see a force that leaves the cone within a held period (stop mode ends the run there).
        record = not self._stop_on_physics and not self._frictional
        grf_end = sim.end_of_period_forces(t, qp, vp, stance, taus) if record else None
        # Single-support samples: the stance foot carries the stance force, the swing foot none.
        unknown = ~np.isfinite(foot_forces).all(axis=(1, 2))
        rows = np.flatnonzero(unknown)
        foot_forces[rows] = 0.0
        foot_forces[rows, stance[rows]] = grfs[rows]
        return SimResult(
            t=t,
            qp=qp,
            vp=vp,
            stance=stance,
            stance_foot_xz=feet,
            tau=taus,
            grf=grfs,
            impacts=list(self.impacts),
            events=events,
            termination=self.termination,
            wall_time_s=self.wall_time_s,
            crane=sim.crane,
            friction_mu=sim.config.friction_mu,
            grf_end=grf_end,
            contact_mode=modes,
            foot_force=foot_forces,
            stance_foot_v=foot_v,
            support=support,
        )

    # -- named steps ---------------------------------------------------------------------------------------
    def _compiled_periods(self, limit_t_s: float) -> None:
        """The quiet periods compiled, up to ``limit_t_s`` [s]; the first one where something can happen is
        left for :meth:`_period`."""
        compiled, state = self._compiled, self.state
        compiled.set_time_limit(limit_t_s)
        n = compiled.run(state, self._armed, 1 << 30)
        if n:
            self.samples.extend_compiled(compiled, n, state.stance, state.stance_foot_xz)
            self._armed = compiled.armed
            self._last_tau_p = TORQUE_MAP[state.stance] @ compiled.tau[n - 1]

    def _torque(self, state: HybridState) -> tuple[np.ndarray, np.ndarray]:
        """The controller's joint torque for this period (within the limits) and its pinned form."""
        sim = self.sim
        tau = np.asarray(self.controller.torque(state, sim), dtype=float)
        if sim.config.enforce_torque_limits:
            tau = np.minimum(np.maximum(tau, sim._tau_min), sim._tau_max)
        return tau, TORQUE_MAP[state.stance] @ tau

    def _period(self) -> None:
        """One control period in Python (the reference code)."""
        sim, cfg, dt = self.sim, self.sim.config, self._dt
        state = self.state
        tau, tau_p = self._torque(state)
        if self._support is Support.DOUBLE:
            self._double_period(tau)
            return
        if self._support is Support.FREE:
            self._free_period(tau)
            return
        # Ground force at the start of the period, under the torque about to be held over it; the
        # accelerations are the integrator's first stage, computed once.
        ap_start, force_start = sim._acceleration_and_force(state.qp, state.vp, tau_p)
        if self._fail(
            self._record_force(state.t_s, state.qp, state.vp, tau_p, "start of a control period", force_start)
        ):
            return
        if self._frictional and (not inside_cone(force_start, self._mu) or force_start[1] < self._f_min):
            self._free_period(tau)  # the stance foot would pull or slip: it lifts or slides
            return
        self._last_tau_p = tau_p
        qp, vp = sim.integrate(state.qp, state.vp, tau_p, dt, ap_start)
        if not math.isfinite(vp.sum() + qp.sum()):
            self._fail(Event(EventKind.NON_FINITE, state.t_s, float("nan"), "state became NaN/inf"))
            return
        gap, swing = sim.clearance(qp, state.stance_foot_xz)
        if self._frictional and not (self._armed and gap <= 0.0):
            force_end = sim._pinned_force(qp, vp, tau_p)
            if not inside_cone(force_end, self._mu) or force_end[1] < self._f_min:
                self._free_period(tau)  # within the period the force left the cone: integrate it so
                return
        if not self._armed:
            if gap < 0.0 and self._frictional:
                self._free_period(tau)  # the swing foot meets the ground before it has lifted: a contact
                return
            if gap < -cfg.scuff_depth_m:
                self.state = HybridState(
                    qp,
                    vp,
                    state.stance,
                    state.stance_foot_xz,
                    state.t_s + dt,
                    state.step_start_s,
                    state.step_index,
                )
                self.samples.add(self.state, tau)
                self._fail(
                    Event(
                        EventKind.TOE_SCUFF,
                        state.t_s + dt,
                        float(swing[0]),
                        f"swing foot {(-gap):.4f} m into the ground before lifting off",
                    )
                )
                return
            self._armed = gap > cfg.arm_height_m
        if self._armed and gap <= 0.0:
            self._touchdown(tau, tau_p, ap_start)
            return
        # In place: the recorded arrays are fresh from integrate(), so earlier samples stay intact.
        state.qp, state.vp, state.t_s = qp, vp, state.t_s + dt
        self.samples.add(state, tau)
        # Ground force at the end of the period, under the torque held over it (only to check it: the
        # sample's recorded force is the next period's start force).
        self._fail(
            (
                self._record_force(state.t_s, qp, vp, tau_p, "end of a control period")
                if self._stop_on_physics
                else None
            )
            or self._speed_event(state)
            or sim._check_failure(state, swing, self._lowest)
        )

    def _touchdown(self, tau: np.ndarray, tau_p: np.ndarray, ap_start: np.ndarray) -> None:
        """The period that touches down: locate the touchdown, check the landing, apply the impact and
        swap the legs."""
        sim, cfg, state = self.sim, self.sim.config, self.state
        if self._compiled is None:
            h, qp, vp = sim._locate_touchdown(state, tau_p, self._dt, ap_start)
        else:
            h, qp, vp = self._compiled.locate_touchdown(state, tau_p, ap_start)
        if self._frictional:
            force_end = sim._pinned_force(qp, vp, tau_p)
            if not inside_cone(force_end, self._mu) or force_end[1] < self._f_min:
                self._free_period(tau)  # the stance foot slips or lifts before the landing
                return
        _, swing = sim.clearance(qp, state.stance_foot_xz)
        ground = sim.terrain.height(swing[0])
        state = HybridState(
            qp, vp, state.stance, state.stance_foot_xz, state.t_s + h, state.step_start_s, state.step_index
        )
        self.state = state
        self.samples.add(state, tau)
        if self._fail(self._record_force(state.t_s, qp, vp, tau_p, "end of a control period, at touchdown")):
            return
        if abs(swing[1] - ground) > 1e-6:
            kind = sim.terrain.face_hit_event  # the terrain names its vertical faces
            self._fail(
                Event(
                    kind,
                    state.t_s,
                    float(swing[0]),
                    f"swing foot hit a vertical face at z={swing[1]:.4f} m (surface at {ground:.4f} m)",
                )
            )
            return
        if swing[0] < state.stance_foot_xz[0] and not self._frictional:
            self._fail(
                Event(
                    EventKind.TOE_SCUFF,
                    state.t_s,
                    float(swing[0]),
                    "swing foot touched down behind the stance foot",
                )
            )
            return
        q_f, v_f = sim.floating_state(state)
        new_stance = 1 - state.stance
        imp = rigid_impact(sim.crane.floating, sim.impact_data, q_f, v_f, new_stance, cfg.friction_mu)
        if self._frictional and not imp.valid:
            self._frictional_impact(q_f, v_f, new_stance, swing, ground, imp.problems)
            return
        qp_new, vp_new = pinned_from_floating(q_f, imp.v_plus, new_stance)
        state = HybridState(
            qp_new, vp_new, new_stance, swing.copy(), state.t_s, state.t_s, state.step_index + 1
        )
        self.state = state
        self.samples.add(state, np.zeros(4))
        self.impacts.append(
            ImpactRecord(state.t_s, len(self.samples) - 1, swing.copy(), ground, new_stance, imp)
        )
        speed = self._speed_event(state)
        self.events.append(
            Event(
                EventKind.TOUCHDOWN,
                state.t_s,
                float(swing[0]),
                "valid" if imp.valid else ",".join(imp.problems),
            )
        )
        self._set_modes(single_support_modes(new_stance), state, None)
        if self._bar is not None:
            self._bar.update(1)
        if not imp.valid and cfg.stop_on_invalid_impact:
            self._fail(Event(EventKind.INVALID_IMPACT, state.t_s, float(swing[0]), ",".join(imp.problems)))
            return
        if self._fail(speed):
            return
        self._after_touchdown(state)

    def _after_touchdown(self, state: HybridState) -> None:
        self.controller.on_touchdown(state, self.sim)
        self._armed = False
        if self.n_steps is not None and state.step_index >= self.n_steps:
            self.termination = EventKind.STEPS_DONE
            self.done = True

    # -- the frictional contact model ----------------------------------------------------------------------
    def _point_feet(self):
        if self._feet is None:
            from crane_dynamics.frictional import PointFeet
            from crane_dynamics.model import FOOT_FRAMES

            self._feet = PointFeet(self.sim.crane.floating, FOOT_FRAMES, self._mu)
        return self._feet

    def _set_modes(self, modes: tuple[int, ...], state: HybridState, forces: np.ndarray | None) -> None:
        """Record a change of the feet's contact modes as an event (the frictional model's; the pinned
        model's only change is the swap at a touchdown, which its touchdown event says)."""
        if tuple(modes) == tuple(self._modes) or not self._frictional:
            self._modes = tuple(modes)
            return
        changed = next(k for k in range(2) if modes[k] != self._modes[k])
        force = None if forces is None else (float(forces[changed][0]), float(forces[changed][1]))
        x = float(self.sim.hip_xz(state)[0][0])
        self.events.append(
            Event(EventKind.CONTACT_MODE, state.t_s, x, describe_change(self._modes, modes), force)
        )
        self._modes = tuple(modes)

    def _floating_now(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.sim.floating_state(self.state)
        v = v.copy()
        v[:2] += self._foot_v
        return q, v

    def _frictional_impact(
        self,
        q: np.ndarray,
        v_minus: np.ndarray,
        new_stance: int,
        swing: np.ndarray,
        ground: float,
        rigid_problems: list[str],
    ) -> None:
        """A landing the rigid single-foot impact cannot take: a frictional impulse over both feet (the
        landing foot and the trailing one, on the ground); the modes follow from it."""
        sim, feet, state = self.sim, self._point_feet(), self.state
        trailing = 1 - new_stance
        heights = feet.foot_positions(q)[:, 1] - np.array(
            [sim.terrain.height(x) for x in feet.foot_positions(q)[:, 0]]
        )
        involved = [new_stance] + ([trailing] if heights[trailing] <= feet.settings.activation_m else [])
        solution = feet.impulse(q, v_minus, involved)
        modes = modes_from_solution(solution)
        data = sim.floating_data
        loss = float(
            pin.computeKineticEnergy(sim.crane.floating, data, q, v_minus)
            - pin.computeKineticEnergy(sim.crane.floating, data, q, solution.v)
        )
        imp = ImpactResult(
            v_plus=solution.v,
            impulse_ns=solution.impulses_ns[new_stance].copy(),
            kinetic_energy_loss_j=loss,
            trailing_foot_velocity_mps=solution.foot_velocities_mps[trailing].copy(),
            valid=True,
            problems=[],
        )
        self._check_converged(solution, state.t_s)
        self._commit_floating(
            q, solution.v, new_stance, state.t_s, state.t_s, state.step_index + 1, np.zeros(4), modes
        )
        post = self.state
        self.impacts.append(
            ImpactRecord(post.t_s, len(self.samples) - 1, swing.copy(), ground, new_stance, imp)
        )
        self.events.append(
            Event(
                EventKind.TOUCHDOWN,
                post.t_s,
                float(swing[0]),
                "frictional impact over both feet (the rigid one-foot impact: "
                + ",".join(rigid_problems)
                + ")",
            )
        )
        self._next_support(modes, solution.impulses_ns / self._dt, feet.foot_positions(q))
        self._set_modes(modes, post, None)  # an impulse, not a force: it is in the impact record
        if self._bar is not None:
            self._bar.update(1)
        if self._fail(self._speed_event(post)):
            return
        self._after_touchdown(post)

    def _check_converged(self, solution, t_s: float) -> None:
        """Say once per rollout when the contact solver stopped at its iteration cap (its answer is used)."""
        if not solution.converged and not self._said_unconverged:
            self._said_unconverged = True
            import warnings

            warnings.warn(
                f"the contact solver reached its {self._point_feet().settings.max_iterations} iterations "
                f"without converging at t = {t_s:.4f} s; its last iterate is used",
                RuntimeWarning,
                stacklevel=2,
            )

    def _next_support(self, modes: tuple[int, ...], forces: np.ndarray, foot_xz: np.ndarray) -> None:
        """The support the next period runs in, and what it keeps (anchors, the stance foot's velocity)."""
        support = support_of(modes, self.state.stance, forces, self._mu)
        self._support = support
        if support is not Support.FREE:
            # The stance foot sticks: its velocity (tangential below the stick speed, normal the solve's
            # gap closing) is zero from here on, in the state and in the sample just recorded.
            self._foot_v = np.zeros(2)
            self.samples.set_last_foot_v(self._foot_v)
        if support is Support.DOUBLE:
            self._anchors = np.asarray(foot_xz, dtype=float).copy()

    def _commit_floating(
        self,
        q: np.ndarray,
        v: np.ndarray,
        stance: int,
        t_s: float,
        step_start_s: float,
        step_index: int,
        tau: np.ndarray,
        modes: tuple[int, ...] | None = None,
    ) -> HybridState:
        """Make the floating ``(q, v)`` the rollout's state on ``stance`` and record it as a sample."""
        feet = self._point_feet()
        foot_xz = feet.foot_positions(q)[stance].copy()
        qp, vp = pinned_from_floating(q, v, stance)
        self._foot_v = feet.foot_velocities(q, v)[stance].copy()
        self.state = HybridState(qp, vp, stance, foot_xz, t_s, step_start_s, step_index)
        self.samples.add(self.state, tau, modes, self._foot_v)
        return self.state

    def _double_period(self, tau: np.ndarray) -> None:
        """Both feet sticking: RK4 on the constrained floating dynamics; a force leaving its cone at either
        end of the period hands the period to the time-stepper."""
        from crane_dynamics.frictional import double_support_acceleration, double_support_rk4

        sim, feet, state, dt = self.sim, self._point_feet(), self.state, self._dt
        q, v = self._floating_now()
        generalized = np.concatenate([np.zeros(3), tau])
        h = dt / sim.config.substeps
        forces_start = None
        for _ in range(sim.config.substeps):
            q, v, forces = double_support_rk4(feet, q, v, generalized, h, self._anchors)
            forces_start = forces if forces_start is None else forces_start
        _, forces_end = double_support_acceleration(feet, q, v, generalized, self._anchors)
        if not all(inside_cone(f, self._mu) and f[1] >= self._f_min for f in (*forces_start, *forces_end)):
            self._free_period(tau)
            return
        self.samples.set_last_force(forces_start[state.stance])
        self.samples.set_last_foot_forces(forces_start)
        self.samples.set_last_modes((STICK, STICK))
        self.samples.set_last_support(Support.DOUBLE)
        qp, vp = pinned_from_floating(q, v, state.stance)
        self.state = HybridState(
            qp,
            vp,
            state.stance,
            self._anchors[state.stance].copy(),
            state.t_s + dt,
            state.step_start_s,
            state.step_index,
        )
        self._last_tau_p = TORQUE_MAP[state.stance] @ tau
        self.samples.add(self.state, tau, (STICK, STICK))
        swing = self._anchors[1 - state.stance]
        self._fail(self._speed_event(self.state) or sim._check_failure(self.state, swing, self._lowest))

    def _free_period(self, tau: np.ndarray) -> None:
        """One control period on the frictional time-stepper (steps of ``free_step_s``) from the current
        state; the modes, a touchdown of the swing foot and the next support follow from its solves."""
        sim, cfg, feet, state, dt = self.sim, self.sim.config, self._point_feet(), self.state, self._dt
        q, v = self._floating_now()
        generalized = np.concatenate([np.zeros(3), tau])
        n = max(1, round(dt / cfg.free_step_s))
        h = dt / n
        impulses = np.zeros((2, 2))
        terrain = sim.terrain
        solution = None
        for step in range(n):
            feet_xz = feet.foot_positions(q)
            heights = np.array([terrain.height(float(x)) for x in feet_xz[:, 0]])
            gaps = feet_xz[:, 1] - heights
            if np.any(gaps < -cfg.scuff_depth_m):
                k = int(np.argmin(gaps))
                t_hit = state.t_s + step * h
                self._commit_floating(q, v, state.stance, t_hit, state.step_start_s, state.step_index, tau)
                self._fail(
                    Event(
                        terrain.face_hit_event,
                        t_hit,
                        float(feet_xz[k][0]),
                        f"{('left', 'right')[k]} foot met a vertical face at z={feet_xz[k][1]:.4f} m "
                        f"(surface at {heights[k]:.4f} m)",
                    )
                )
                return
            solution = feet.step(q, v, generalized, h, heights)
            self._check_converged(solution, state.t_s + step * h)
            q, v = solution.q, solution.v
            impulses += solution.impulses_ns
            if not math.isfinite(float(np.sum(q) + np.sum(v))):
                self._fail(Event(EventKind.NON_FINITE, state.t_s, float("nan"), "state became NaN/inf"))
                return
        forces = impulses / dt  # the mean force over the period, of the period that starts at the last sample
        self.samples.set_last_force(forces[state.stance])
        self.samples.set_last_foot_forces(forces)
        self._last_tau_p = TORQUE_MAP[state.stance] @ tau
        modes = modes_from_solution(solution)
        self.samples.set_last_modes(modes)
        self.samples.set_last_support(Support.FREE)
        swing_leg = 1 - state.stance
        feet_xz = feet.foot_positions(q)
        if not self._armed:
            self._armed = (
                feet_xz[swing_leg][1] - terrain.height(float(feet_xz[swing_leg][0])) > cfg.arm_height_m
            )
        touchdown = self._armed and modes[swing_leg] != AIR
        t_next = state.t_s + dt
        if touchdown:
            stance = swing_leg
            post = self._commit_floating(q, v, stance, t_next, t_next, state.step_index + 1, tau, modes)
            imp = ImpactResult(
                v_plus=v.copy(),
                impulse_ns=impulses[stance].copy(),
                kinetic_energy_loss_j=float("nan"),
                trailing_foot_velocity_mps=feet.foot_velocities(q, v)[1 - stance].copy(),
                valid=True,
                problems=[],
            )
            ground = terrain.height(float(feet_xz[stance][0]))
            self.impacts.append(
                ImpactRecord(t_next, len(self.samples) - 1, feet_xz[stance].copy(), ground, stance, imp)
            )
            self.events.append(
                Event(EventKind.TOUCHDOWN, t_next, float(feet_xz[stance][0]), "landed on the time-stepper")
            )
        else:
            post = self._commit_floating(
                q, v, state.stance, t_next, state.step_start_s, state.step_index, tau, modes
            )
        self._next_support(modes, forces, feet_xz)
        self._set_modes(modes, post, forces)
        swing_xz = feet_xz[1 - post.stance]
        if self._fail(self._speed_event(post) or sim._check_failure(post, swing_xz, self._lowest)):
            return
        if touchdown:
            if self._bar is not None:
                self._bar.update(1)
            self._after_touchdown(post)

    # -- checks --------------------------------------------------------------------------------------------
    def _fail(self, event: Event | None) -> bool:
        """End the rollout with ``event`` (if any); True when it ended."""
        if event is None:
            return False
        self.events.append(event)
        self.termination = event.kind
        self.done = True
        return True

    def _record_force(self, t_s: float, qp, vp, tau_p, where: str, force=None) -> Event | None:
        """The last sample's ground force (stored with it) and its contact event, if any; ``force``: the
        force under ``tau_p`` if already known."""
        if force is None:
            force = self.sim._pinned_force(qp, vp, tau_p)
        self.samples.set_last_force(force)
        kind = contact_violation(force, self._mu, self._f_min) if self._stop_on_physics else None
        if kind is None:
            return None
        text = (
            f"stance foot would pull on the ground: f_z = {force[1]:.2f} N < {self._f_min:g} N"
            if kind == EventKind.LIFT_OFF
            else f"stance foot outside the friction cone: |f_x| = {abs(force[0]):.2f} N > "
            f"mu f_z = {self._mu * force[1]:.2f} N"
        )
        return Event(
            kind,
            t_s,
            float(self.state.stance_foot_xz[0]),
            f"{text} ({where})",
            (float(force[0]), float(force[1])),
        )

    def _speed_event(self, st: HybridState) -> Event | None:
        if not self._stop_on_speed:
            return None
        limits = self.sim._speed_limits
        rates = np.abs((RELABEL_INV[st.stance] @ st.vp)[1:])
        if not (rates > limits).any():
            return None
        j = int(np.argmax(rates - limits))
        return Event(
            EventKind.JOINT_SPEED,
            st.t_s,
            float(st.stance_foot_xz[0]),
            f"joint q{j + 1} at {rates[j]:.2f} rad/s, over its limit {limits[j]:g} rad/s",
        )


__all__ = ["Rollout", "TIME_EPS_S"]
