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
in C (:meth:`Rollout._compiled_periods`), and the period where anything can happen runs here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from crane_dynamics.contact import contact_violation
from crane_dynamics.coordinates import RELABEL_INV, TORQUE_MAP, pinned_from_floating
from crane_dynamics.events import EventKind
from crane_dynamics.impact import rigid_impact
from crane_dynamics.simulator import Event, HybridState, ImpactRecord, SimResult


class _Samples:
    """A rollout's samples, kept in blocks: one per period run in Python, one per compiled chunk."""

    def __init__(self) -> None:
        self._blocks: list[list[np.ndarray]] = [[] for _ in range(7)]  # t qp vp stance foot tau grf
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def add(self, st: HybridState, tau: np.ndarray) -> None:
        """One sample; its ground force is unknown (NaN) until :meth:`set_last_force`."""
        values = (
            np.array([st.t_s]),
            st.qp.reshape(1, -1),
            st.vp.reshape(1, -1),
            np.array([st.stance], dtype=np.int8),
            np.asarray(st.stance_foot_xz, dtype=float).reshape(1, 2),
            np.asarray(tau, dtype=float).reshape(1, 4),
            np.full((1, 2), np.nan),
        )
        for block, value in zip(self._blocks, values, strict=True):
            block.append(value)
        self._n += 1

    def extend_compiled(self, ticks, n: int, stance: int, foot_xz: np.ndarray) -> None:
        """``n`` samples committed by compiled ticks; the first tick's start force is the force of the
        sample before them."""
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
        )
        for block, value in zip(self._blocks, values, strict=True):
            block.append(value)
        self._n += n

    def set_last_force(self, force: np.ndarray) -> None:
        self._blocks[6][-1][-1] = force

    def last_force(self) -> np.ndarray:
        return self._blocks[6][-1][-1]

    def last_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._blocks[1][-1][-1], self._blocks[2][-1][-1]

    def arrays(self) -> list[np.ndarray]:
        return [np.concatenate(block) for block in self._blocks]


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
        self._stop_on_physics = cfg.physics_checks == "stop"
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
            if self._compiled is not None and not (first and stop_before is not None):
                self._compiled_periods(limit)
                if not self.state.t_s < limit - TIME_EPS_S:
                    break
                if self._compiled.chunk_was_full:
                    continue  # the next period is quiet as far as anyone knows
                if stop_before is not None and stop_before(self.state):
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
        ):
            # The last sample ends a period and starts none: its force under the torque held over it.
            samples.set_last_force(sim._pinned_force(*samples.last_state(), self._last_tau_p))
        events = list(self.events)
        if self.termination == EventKind.TIME_LIMIT:
            events.append(Event(EventKind.TIME_LIMIT, state.t_s, float(sim.hip_xz(state)[0][0]), ""))
        t, qp, vp, stance, feet, taus, grfs = samples.arrays()
        # Record mode checks nothing while it runs: the end of every period is computed here, so the
        # metrics see a force that leaves the cone within a held period (stop mode ends the run there).
        grf_end = sim.end_of_period_forces(t, qp, vp, stance, taus) if not self._stop_on_physics else None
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
        )

    # -- named steps ---------------------------------------------------------------------------------------
    def _compiled_periods(self, limit_t_s: float) -> None:
        """The quiet periods in C, up to ``limit_t_s`` [s]; the first one where something can happen is
        left for :meth:`_period`."""
        compiled, state = self._compiled, self.state
        compiled.params.max_time_s = limit_t_s
        n = compiled.run(state, self._armed, 1 << 30)
        if n:
            self.samples.extend_compiled(compiled, n, state.stance, state.stance_foot_xz)
            self._armed = bool(compiled.state.armed)
            self._last_tau_p = TORQUE_MAP[state.stance] @ compiled.tau[n - 1]

    def _period(self) -> None:
        """One control period in Python (the reference code)."""
        sim, cfg, dt = self.sim, self.sim.config, self._dt
        state = self.state
        tau = np.asarray(self.controller.torque(state, sim), dtype=float)
        if cfg.enforce_torque_limits:
            tau = np.minimum(np.maximum(tau, sim._tau_min), sim._tau_max)
        tau_p = TORQUE_MAP[state.stance] @ tau
        # Ground force at the start of the period, under the torque about to be held over it; the
        # accelerations are the integrator's first stage, computed once.
        ap_start, force_start = sim._acceleration_and_force(state.qp, state.vp, tau_p)
        if self._fail(
            self._record_force(state.t_s, state.qp, state.vp, tau_p, "start of a control period", force_start)
        ):
            return
        self._last_tau_p = tau_p
        qp, vp = sim.integrate(state.qp, state.vp, tau_p, dt, ap_start)
        if not math.isfinite(vp.sum() + qp.sum()):
            self._fail(Event(EventKind.NON_FINITE, state.t_s, float("nan"), "state became NaN/inf"))
            return
        gap, swing = sim.clearance(qp, state.stance_foot_xz)
        if not self._armed:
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
        if swing[0] < state.stance_foot_xz[0]:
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
        if self._bar is not None:
            self._bar.update(1)
        if not imp.valid and cfg.stop_on_invalid_impact:
            self._fail(Event(EventKind.INVALID_IMPACT, state.t_s, float(swing[0]), ",".join(imp.problems)))
            return
        if self._fail(speed):
            return
        self.controller.on_touchdown(state, sim)
        self._armed = False
        if self.n_steps is not None and state.step_index >= self.n_steps:
            self.termination = EventKind.STEPS_DONE
            self.done = True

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
        if not self._stop_on_physics:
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
