"""The paper's control chain (Fig. 2) as a walking controller for the hybrid simulator.

    terrain ─► foothold p_d ─► swing-foot trajectory ─► IK ─► joint reference q_r ─► joint controller ─► τ

:class:`FootholdGait` implements :class:`crane_dynamics.simulator.GaitController`. Each step:

1. **Foothold.** :class:`crane_ik.footholds.FootholdPlanner` gives the next foothold: the terrain's own
   footholds (mid-tread on stairs, stone centres on stones) in order; before the first of them, free steps
   on the start platform whose lengths ramp linearly from the last step (the start-up's ≈ 0.3 m) to the
   terrain's spacing and land exactly on the first fixed foothold, so the gait already walks at the stones'
   step length when it reaches the first stone; after the last one, free steps of the last spacing. On flat
   ground the footholds are spaced ``footholds.flat_step_length_m``.
2. **Swing-foot trajectory** (:func:`crane_ik.swing_trajectory.swing_point` with the walker's
   :meth:`SwingConfig.shape`). The trajectory is parametrised by a monotonic phase, the hip's forward
   travel since lift-off, ``s = (x_hip − x_hip,0) / D`` with ``D = x_hip,td − x_hip,0`` and the planned
   touchdown hip position ``x_hip,td`` midway between the stance foot and the foothold (plus
   ``touchdown.hip_offset_m``; stepping down, plus the forward shift the leg geometry needs, see
   ``touchdown.leg_fraction``). The foot x follows a minimum-jerk blend from the lift-off point to the
   foothold, reached at ``s = swing.xfrac``; z rises from rest to an apex ``swing.clearance_m`` above the
   highest terrain between lift-off and foothold at ``s = swing.apex_phase`` and descends to the foothold
   height at ``s = 1`` with the slope of the descent past it (``swing.smooth``; the legacy path is a cubic
   x blend, a sine rise and a cubic descent); past ``s = 1`` it continues downward at
   ``swing.descent_m_per_phase`` so the touchdown always happens. A timed lift
   ``s_z = max(s, swing.lift_phase · min(t / swing.lift_time_s, 1))``
   raises the foot even before the hip moves (no toe scuff at a slow start). A phase variable instead of
   a clock is the classic robust choice for point-foot walkers (HZD, RABBIT): the swing
   keeps step with the body whatever its speed.
3. **IK.** The swing-foot point relative to the hip (world axes) is turned into the swing hip and knee
   references by :data:`IK_METHODS`: by default the exact box QP of the paper's constrained damped least
   squares through :class:`crane_ik.solve.IKSolver` (``"qp-daqp"``: one persistent DAQP workspace per leg,
   warm-started from the measured joints at lift-off and from the last solution after that; it holds the
   URDF joint limits), or the closed form (``"closed-form"``, :meth:`crane_ik.analytic.TwoLinkLeg.inverse`;
   ≈ 40 % faster runs). Both agree to 1e-7 rad on reachable targets inside the limits (tested), and so do
   the walks they produce. The reference velocity is the foot-trajectory velocity mapped through the damped
   inverse of the leg Jacobian (:meth:`crane_ik.analytic.TwoLinkLeg.jacobian`; feedforward for the joint
   controller's D term).
4. **Stance leg.** The stance hip holds the torso pitch at a forward lean (``q_ref = q + (pitch −
   lean)``, i.e. the error is the pitch error) and the stance knee at ``stance.knee_rad``; on a step
   down the stance knee bends further during the step (``stance.step_down_knee_*``: the hip lowers so the foot
   reaches the lower foothold, and the knee absorbs the step's potential energy, which would otherwise
   accelerate the robot on every step down), then partly re-extends before touchdown (a push-off that
   keeps the trailing foot lifting off at the impact).
5. **Joint controller** (PD or HF, any :class:`~crane_dynamics.controllers.base.JointController`) plus
   gravity compensation of the actuated joints. The gains are scheduled by support phase (stance leg and
   swing leg gains; one controller instance per stance leg). A post-impact transition starts each step's
   reference at the measured joints, and the contact-consistent torque filter
   (:mod:`crane_dynamics.controllers.contact_filter`) keeps the stance foot pushing inside its friction
   cone (``docs/walker.md``, step 5 of the chain; the ground force itself: ``docs/simulator.md``,
   "Contact models").

Speed regulation: the stance ankle of a point foot is unactuated, so speed is set by the torso lean (the
reaction of the torque that holds a forward-leaning torso pushes the stance leg forward). At each
touchdown the lean is a feedforward of the next step's length (longer steps lose more energy at impact
and need more lean for the same speed) plus an integral of the speed error:
``lean = clip(ref + per_step (ℓ_next − ℓ_ref) + b, min, max)``,
``b ← b + gain (v_des − v_last)`` (the ``lean`` group), with ``v_des = speed.desired_mps`` (or
``ℓ / speed.step_time_s``).

Start-up: the walker starts from :func:`crane_dynamics.gait.standing_start` (both feet on the ground, at
rest). The foothold chain does not start well from rest (the hip barely moves, the phase stalls), so the
first ``start.steps`` steps use the time-based :class:`crane_dynamics.gait.TimedGait` (same joint
controller), which walks from rest; then the foothold gait takes over. Start-up steps are not foothold
steps: they are not counted in the foothold errors.

Everything is configured by one :class:`WalkerConfig` (groups by concern; a setting by its dotted path).

The per-tick maths of steps 2-5's references (the phase, the swing point, the reach clamp, the velocity
feedforward, the step-down knee, the hip-velocity filter, the post-impact transition) is written once, as
kernels in :mod:`crane_rl.walking.kernels.reference` (the swing point and the leg's closed form in
:mod:`crane_ik.kernels`), which :meth:`FootholdGait.reference` runs as plain Python and numba compiles
(:func:`crane_rl.walking.kernels.kernels`); the simulator's fast backend runs the whole control period
compiled from the same kernels (:mod:`crane_rl.walking.kernels.foothold`, :meth:`FootholdGait.compiled`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.contact_filter import ContactTorqueFilter
from crane_dynamics.gait import LEG_JOINTS, GaitConfig, TimedGait, gravity_compensation
from crane_dynamics.simulator import HybridSimulator, HybridState
from crane_dynamics.terrain import Terrain
from crane_ik.analytic import TwoLinkLeg
from crane_ik.footholds import FootholdPlanner, touchdown_hip_x
from crane_ik.swing_trajectory import SwingPlan
from crane_rl.walking.kernels.reference import (
    joint_references,
    low_pass_hip_velocity,
    swing_target,
    transition_offset,
)
from crane_rl.walking.leg_ik import make_leg_ik
from crane_rl.walking.walker_config import WalkerConfig, make_joint_controller, stance_gains


# -- the walker ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CorrectionContext:
    """What a reference correction may look at besides ``(q_ref, q, stance)`` at one control tick.

    Attributes:
        state: the simulator state.
        sim: the simulator.
        gait: the walker (its current step, lean, plan).
        v_ref: planned joint velocities q1..q4 [rad/s].
        v: measured joint velocities q1..q4 [rad/s].
        phase: swing phase s [-].
    """

    state: HybridState
    sim: HybridSimulator
    gait: FootholdGait
    v_ref: np.ndarray
    v: np.ndarray
    phase: float


@dataclass
class FootholdStep:
    """One foothold step of the walker: its plan and outcome.

    Attributes:
        step_index: touchdown count at lift-off [-].
        liftoff_t_s: time of lift-off [s].
        stance_x_m: stance foot x [m].
        target_xz: planned foothold (x, z) [m].
        fixed: the foothold is one of the terrain's (stair tread, stone), not a free platform step.
        lean_rad: torso lean used during the step [rad].
        desired_speed_mps: v_des of the step [m/s].
        achieved_xz: touchdown point [m] (None until it lands).
        speed_mps: the hip's mean forward speed over the step [m/s] (None until it lands).
    """

    step_index: int
    liftoff_t_s: float
    stance_x_m: float
    target_xz: np.ndarray
    fixed: bool
    lean_rad: float
    desired_speed_mps: float
    achieved_xz: np.ndarray | None = None
    speed_mps: float | None = None


@dataclass
class FootholdGait:
    """Foothold → swing trajectory → IK → q_r → joint controller (+ gravity compensation) → τ.

    Args:
        terrain: the ground (footholds come from it).
        config: gait parameters.
        joint_controllers: the foothold steps' joint controllers for left and right stance (any
            :class:`~crane_dynamics.controllers.base.JointController`); built from
            ``config.control.controller`` and the stance/swing gains when None.
        startup_controller: the start-up steps' joint controller; ``config.control.controller`` with
            ``config.start.kp/kd`` when None.
        startup_config: :class:`GaitConfig` of the timed start-up steps.
        reference_correction: optional ``(q_ref, q, stance, context) -> q_ref'`` applied to the foothold
            steps' joint references before the joint controller (HFCDDPG's deviation corrector,
            :mod:`crane_rl.walking.hfcddpg`; the closed-loop residual, :mod:`crane_rl.walking.residual`);
            ``q`` [rad] is
            q1..q4 and ``context`` a :class:`CorrectionContext` with the rest of the tick. Joint errors
            are still measured against the planned ``q_ref``.
    """

    terrain: Terrain
    config: WalkerConfig = field(default_factory=WalkerConfig)
    joint_controllers: tuple[JointController, JointController] | None = None
    startup_controller: JointController | None = None
    startup_config: GaitConfig = field(default_factory=GaitConfig)
    reference_correction: Callable[..., np.ndarray] | None = None

    def __post_init__(self) -> None:
        cfg = self.config
        if self.joint_controllers is None:
            self.joint_controllers = tuple(
                make_joint_controller(cfg.control.controller, *stance_gains(cfg, stance)) for stance in (0, 1)
            )
        if self.startup_controller is None:
            self.startup_controller = make_joint_controller(
                cfg.control.controller, cfg.start.kp, cfg.start.kd
            )
        self.planner = FootholdPlanner(
            self.terrain, cfg.footholds.flat_step_length_m, cfg.footholds.max_step_ratio
        )
        self.swing_shape = cfg.swing.shape()
        self.contact_filter = ContactTorqueFilter(cfg.contact.filter_config()) if cfg.contact.filter else None
        self._startup = TimedGait(self.startup_config, self.startup_controller)
        self._ik = None
        self._clear()

    def _clear(self) -> None:
        self.steps: list[FootholdStep] = []
        self.log_t: list[float] = []
        self.log_q_ref: list[np.ndarray] = []
        self.log_q: list[np.ndarray] = []
        self.log_phase: list[float] = []
        self.log_stance: list[int] = []
        self.lean_rad = self.config.lean.ref_rad
        self.lean_bias_rad = 0.0
        self._knee_extra = 0.0
        self._hip_velocity_lp: tuple[float, float] | None = None  # low-passed hip velocity [m/s]
        self._offset: tuple[np.ndarray, np.ndarray] | None = None  # post-impact (δ, ε) [rad, rad/s]
        self._plan: SwingPlan | None = None
        self._prepared: tuple | None = None  # ((t, step, stance), q_ref, context) of tick_reference
        self._last_td: tuple[float, float] | None = None  # (t, hip x) at the last touchdown
        self._speeds: list[float] = []
        self._stance_xs: list[float] = []  # stance-foot x at the start and after every touchdown [m]

    # -- protocol ----------------------------------------------------------------------------------------
    def reset(self, state: HybridState, sim: HybridSimulator) -> None:
        self._clear()
        for controller in self.joint_controllers:
            controller.reset()
        self.startup_controller.reset()
        reset_correction = getattr(self.reference_correction, "reset", None)
        if reset_correction is not None:  # a stateful correction (the residual's held decision)
            reset_correction()
        # The reference backend is Python throughout, its IK included.
        compiled_ik = None if sim.config.backend == "fast" else False
        if self._ik is None or getattr(self, "_ik_compiled", None) != compiled_ik:
            self._ik = make_leg_ik(
                self.config.ik.method,
                sim.params.thigh.length_m,
                sim.params.shank.length_m,
                self.config.ik.damping,
                compiled_ik,
            )
            self._ik_compiled = compiled_ik
        self._leg = TwoLinkLeg(sim.thigh_length_m, sim.shank_length_m)
        if hasattr(self._ik, "outcomes"):
            self._ik.outcomes = {}
        self._startup.reset(state, sim)
        if self.contact_filter is not None:
            self.contact_filter.reset()
        self._stance_xs.append(float(state.stance_foot_xz[0]))
        self._last_td = (state.t_s, float(sim.hip_xz(state)[0][0]))
        if self.config.start.steps == 0:
            self._start_step(state, sim)

    def on_touchdown(self, state: HybridState, sim: HybridSimulator) -> None:
        hip_x = float(sim.hip_xz(state)[0][0])
        landed = self.steps[-1] if self.steps and self.steps[-1].achieved_xz is None else None
        if landed is not None:
            landed.achieved_xz = state.stance_foot_xz.copy()
        if self._last_td is not None and state.t_s > self._last_td[0]:
            self._speeds.append((hip_x - self._last_td[1]) / (state.t_s - self._last_td[0]))
            if landed is not None:
                landed.speed_mps = self._speeds[-1]
        self._last_td = (state.t_s, hip_x)
        self._stance_xs.append(float(state.stance_foot_xz[0]))
        if state.step_index < self.config.start.steps:
            self._startup.on_touchdown(state, sim)
        else:
            self._start_step(state, sim)

    def compiled(self, sim: HybridSimulator):
        """This walker's compiled form for the simulator's fast backend
        (:class:`crane_rl.walking.walker_compiled.CompiledFootholdGait`), or None when it has none."""
        from crane_rl.walking.walker_compiled import compile_foothold_gait

        return compile_foothold_gait(self, sim)

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        if state.step_index < self.config.start.steps:
            tau = self._startup.torque(state, sim)
            q_ref = self._startup.last_reference[0]
            self._log(state, q_ref, float("nan"))
            return tau if self.contact_filter is None else self.contact_filter(state, sim, tau)
        q_ref, context = self.tick_reference(state, sim)
        self._prepared = None
        joints = state.joint_positions()
        command = q_ref
        if self.reference_correction is not None:
            command = self.reference_correction(q_ref, joints[1:], state.stance, context)
        tau = self.joint_controllers[state.stance].torque(joints[1:], context.v, command, context.v_ref)
        if self.config.control.gravity_compensation:
            tau = tau + gravity_compensation(state, sim)
        self._log(state, q_ref, context.phase)
        return tau if self.contact_filter is None else self.contact_filter(state, sim, tau)

    def tick_reference(
        self, state: HybridState, sim: HybridSimulator
    ) -> tuple[np.ndarray, CorrectionContext]:
        """A foothold step's planned reference ``q_r`` q1..q4 [rad] at this tick (after the post-impact
        transition) and the tick's :class:`CorrectionContext`.

        Computed once per tick: the next :meth:`torque` at the same state uses it, so a learner can
        observe the tick before it picks its action (the reference's filters and warm starts advance
        once either way).
        """
        key = (state.t_s, state.step_index, state.stance)
        if self._prepared is not None and self._prepared[0] == key:
            return self._prepared[1], self._prepared[2]
        if state.step_index < self.config.start.steps:
            raise ValueError(f"step {state.step_index} is a start-up step: it has no foothold reference")
        q_ref, v_ref, phase = self.reference(state, sim)
        joints = state.joint_positions()
        rates = state.joint_velocities()
        q_ref, v_ref = self._transition(state, joints[1:], rates[1:], q_ref, v_ref)
        context = CorrectionContext(state, sim, self, v_ref, rates[1:], phase)
        self._prepared = (key, q_ref, context)
        return q_ref, context

    # -- internals -----------------------------------------------------------------------------------------
    def _log(self, state: HybridState, q_ref: np.ndarray, phase: float) -> None:
        self.log_t.append(state.t_s)
        self.log_q_ref.append(np.array(q_ref, dtype=float))
        self.log_q.append(state.joint_positions()[1:])
        self.log_phase.append(phase)
        self.log_stance.append(state.stance)

    def desired_speed(self, step_length_m: float) -> float:
        """v_des [m/s] of a step of length ``step_length_m`` [m]."""
        cfg = self.config
        if cfg.speed.desired_mps is not None:
            return cfg.speed.desired_mps
        return min(max(step_length_m / cfg.speed.step_time_s, cfg.speed.min_mps), cfg.speed.max_mps)

    def _start_step(self, state: HybridState, sim: HybridSimulator) -> None:
        cfg = self.config
        stance_x = float(state.stance_foot_xz[0])
        history = self._stance_xs
        previous_step = history[-1] - history[-2] if len(history) >= 2 else None
        target, fixed = self.planner.next_foothold(stance_x, previous_step)
        length = float(target[0] - stance_x)
        v_des = self.desired_speed(length)
        previous = self.steps[-1] if self.steps else None
        if previous is not None and self._speeds:
            self.lean_bias_rad += cfg.lean.gain_rad_per_mps * (previous.desired_speed_mps - self._speeds[-1])
        lean = (
            cfg.lean.ref_rad
            + cfg.lean.per_step_rad_per_m * (length - cfg.lean.ref_step_m)
            + self.lean_bias_rad
        )
        self.lean_rad = min(max(lean, cfg.lean.min_rad), cfg.lean.max_rad)
        swing = sim.swing_foot_xz(state).copy()
        hip_x = float(sim.hip_xz(state)[0][0])
        offset = cfg.touchdown.hip_offset_m
        if previous is not None and self._speeds:
            feedback = cfg.touchdown.speed_gain_s * (previous.desired_speed_mps - self._speeds[-1])
            offset += min(max(feedback, -cfg.touchdown.offset_max_m), cfg.touchdown.offset_max_m)
        lt, ls = sim.thigh_length_m, sim.shank_length_m
        dz = float(target[1]) - float(state.stance_foot_xz[1])
        self._knee_extra = min(
            cfg.stance.step_down_knee_rad_per_m * max(-dz, 0.0), cfg.stance.step_down_knee_max_rad
        )
        knee_td = cfg.stance.knee_rad + self._knee_extra
        stance_leg = math.sqrt(lt * lt + ls * ls + 2.0 * lt * ls * math.cos(cfg.stance.knee_rad))
        stance_leg_td = math.sqrt(lt * lt + ls * ls + 2.0 * lt * ls * math.cos(knee_td))
        swing_leg = cfg.touchdown.leg_fraction * (lt + ls)
        shift = touchdown_hip_x(length, dz, stance_leg_td, swing_leg) - touchdown_hip_x(
            length, 0.0, stance_leg, swing_leg
        )
        hip_td = (
            0.5 * (stance_x + float(target[0])) + offset + (max(shift, 0.0) if math.isfinite(shift) else 0.0)
        )
        travel = max(hip_td - hip_x, cfg.touchdown.min_hip_travel_m)
        top = (
            max(
                float(swing[1]),
                float(target[1]),
                self.terrain.max_height_between(float(swing[0]), float(target[0])),
            )
            + cfg.swing.clearance_m
        )
        self._plan = SwingPlan(swing, target, top, hip_x, travel)
        self._hip_velocity_lp = None
        self._offset = None
        self.steps.append(
            FootholdStep(state.step_index, state.t_s, stance_x, target.copy(), fixed, self.lean_rad, v_des)
        )
        joints = state.joint_positions()
        hip_w, knee_w = LEG_JOINTS[1 - state.stance]
        self._ik.reset(1 - state.stance, np.array([joints[1 + hip_w], joints[1 + knee_w]]))

    def reference_state(self, sim: HybridSimulator) -> dict[str, float]:
        """The current step's plan and the reference's settings by name
        (:data:`crane_rl.walking.kernels.reference.REFERENCE_STATE`), as the reference kernels read them:
        :meth:`reference` passes this mapping, the compiled walker the same values in a record."""
        cfg, plan, shape, leg = self.config, self._plan, self.swing_shape, self._leg
        return {
            "x0": float(plan.start_xz[0]), "z0": float(plan.start_xz[1]),
            "xt": float(plan.target_xz[0]), "zt": float(plan.target_xz[1]), "top": plan.apex_z_m,
            "hip_x0": plan.hip_x0_m, "hip_travel": plan.hip_travel_m,
            "xfrac": shape.xfrac, "apex_phase": shape.apex_phase, "descent": shape.descent_m_per_phase,
            "smooth": float(shape.smooth), "cubic": float(shape.rise == "cubic"),
            "lift_phase": cfg.swing.lift_phase, "lift_time": cfg.swing.lift_time_s,
            "reach": cfg.swing.max_reach_fraction * (sim.thigh_length_m + sim.shank_length_m),
            "thigh": leg.thigh_m, "shank": leg.shank_m, "jacobian_damping": cfg.ik.jacobian_damping,
            "lean": self.lean_rad, "knee_rad": cfg.stance.knee_rad, "knee_extra": self._knee_extra,
            "knee_end": cfg.stance.step_down_knee_end_phase,
            "knee_release": cfg.stance.step_down_knee_release,
        }  # fmt: skip

    def reference(self, state: HybridState, sim: HybridSimulator) -> tuple[np.ndarray, np.ndarray, float]:
        """Joint references ``(q_ref, v_ref)`` for q1..q4 [rad, rad/s] and the swing phase s [-]."""
        joints = state.joint_positions()
        rates = state.joint_velocities()
        pitch = float(joints[0])
        (hx, hz), (vx_measured, vz_measured) = sim.hip_xz(state)
        vx, vz = self._filtered_hip_velocity(float(vx_measured), float(vz_measured), sim)
        w = [self.reference_state(sim)]
        # The maths on each side of the IK call: crane_rl.walking.kernels.reference (one source with the
        # compiled form).
        out = [0.0] * 6
        swing_target(w, hx, hz, vx, vz, state.time_in_step_s, out)
        s, s_dot, rx, rz, ex, ez = out
        hip_rel, knee = self._ik.solve(1 - state.stance, (rx, rz), pitch)
        q_ref = np.empty(4)
        v_ref = np.empty(4)
        joint_references(
            w, state.stance, joints, rates, hip_rel, knee, s, s_dot, ex, ez, [0.0] * 4, q_ref, v_ref
        )
        return q_ref, v_ref, s

    def _transition(
        self, state: HybridState, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The reference plus the post-impact offset (``control.transition_time_s``)."""
        duration = self.config.control.transition_time_s
        if duration <= 0.0:
            return q_ref, v_ref
        if self._offset is None:
            self._offset = (q - q_ref, v - v_ref)
        u = state.time_in_step_s / duration
        if u >= 1.0:
            return q_ref, v_ref
        delta, eps = self._offset
        q_out, v_out = np.empty(4), np.empty(4)
        transition_offset(u, duration, delta, eps, q_ref, v_ref, q_out, v_out)
        return q_out, v_out

    def _filtered_hip_velocity(self, vx: float, vz: float, sim: HybridSimulator) -> tuple[float, float]:
        """The hip velocity [m/s] low-passed with ``ik.feedforward_filter_s`` (reset at each step start)."""
        tau_s = self.config.ik.feedforward_filter_s
        previous = self._hip_velocity_lp
        if tau_s == 0.0 or previous is None:
            self._hip_velocity_lp = (vx, vz)
            return vx, vz
        alpha = min(sim.config.control_dt_s / tau_s, 1.0)
        out = [0.0, 0.0]
        low_pass_hip_velocity(alpha, previous, vx, vz, out)
        fx, fz = out
        self._hip_velocity_lp = (fx, fz)
        return fx, fz

    # -- results -------------------------------------------------------------------------------------------
    def reference_log(self) -> dict[str, np.ndarray]:
        """What the joint controller tracked at each control call: ``t`` [s] (M,), ``q_ref`` and ``q``
        [rad] (M, 4), ``phase`` [-] (M,; NaN during start-up), ``stance`` (M,; 0 left, 1 right)."""
        return {
            "t": np.asarray(self.log_t, dtype=float),
            "q_ref": np.asarray(self.log_q_ref, dtype=float).reshape(-1, 4),
            "q": np.asarray(self.log_q, dtype=float).reshape(-1, 4),
            "phase": np.asarray(self.log_phase, dtype=float),
            "stance": np.asarray(self.log_stance, dtype=int),
        }

    def foothold_table(self) -> dict[str, np.ndarray]:
        """Per foothold step: target and achieved (x, z) [m] (NaN if it never landed), stance x [m],
        fixed flag, lean [rad], desired and achieved hip speed [m/s] (NaN if it never landed)."""
        n = len(self.steps)
        achieved = np.full((n, 2), np.nan)
        for i, st in enumerate(self.steps):
            if st.achieved_xz is not None:
                achieved[i] = st.achieved_xz
        return {
            "step_index": np.array([st.step_index for st in self.steps], dtype=int),
            "target_xz": np.array([st.target_xz for st in self.steps], dtype=float).reshape(-1, 2),
            "achieved_xz": achieved,
            "stance_x_m": np.array([st.stance_x_m for st in self.steps], dtype=float),
            "fixed": np.array([st.fixed for st in self.steps], dtype=bool),
            "lean_rad": np.array([st.lean_rad for st in self.steps], dtype=float),
            "desired_speed_mps": np.array([st.desired_speed_mps for st in self.steps], dtype=float),
            "speed_mps": np.array(
                [np.nan if st.speed_mps is None else st.speed_mps for st in self.steps], dtype=float
            ),
        }


__all__ = ["CorrectionContext", "FootholdGait", "FootholdStep"]
