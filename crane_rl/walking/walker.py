"""The paper's control chain (Fig. 2) as a walking controller for the hybrid simulator.

    terrain ─► foothold p_d ─► swing-foot trajectory ─► IK ─► joint reference q_r ─► joint controller ─► τ

:class:`FootholdGait` implements :class:`crane_dynamics.simulator.GaitController`. Each step:

1. **Foothold.** :class:`crane_ik.footholds.FootholdPlanner` gives the next foothold: the terrain's own
   footholds (mid-tread on stairs, stone centres on stones) in order; before the first of them, free steps
   on the start platform whose lengths ramp linearly from the last step (the start-up's ≈ 0.3 m) to the
   terrain's spacing and land exactly on the first fixed foothold, so the gait already walks at the stones'
   step length when it reaches the first stone; after the last one, free steps of the last spacing. On flat
   ground the footholds are spaced ``flat_step_length_m``.
2. **Swing-foot trajectory** (:func:`crane_ik.swing_trajectory.swing_point` with the walker's
   :meth:`WalkerConfig.swing_shape`). The trajectory is parametrised by a monotonic phase, the hip's forward
   travel since lift-off, ``s = (x_hip − x_hip,0) / D`` with ``D = x_hip,td − x_hip,0`` and the planned
   touchdown hip position ``x_hip,td`` midway between the stance foot and the foothold (plus
   ``touchdown_hip_offset_m``; stepping down, plus the forward shift the leg geometry needs, see
   ``touchdown_leg_fraction``). The foot x follows a minimum-jerk blend from the lift-off point to the
   foothold, reached at ``s = xfrac``; z rises from rest to an apex ``clearance_m`` above the highest
   terrain between lift-off and foothold at ``s = apex_phase`` and descends to the foothold height at
   ``s = 1`` with the slope of the descent past it (``smooth_swing``; the legacy path is a cubic x blend,
   a sine rise and a cubic descent); past ``s = 1`` it continues downward at ``descent_m_per_phase`` so
   the touchdown always happens. A timed lift ``s_z = max(s, lift_phase · min(t / lift_time_s, 1))``
   raises the foot even before the hip moves (no toe scuff at a slow start). A phase variable instead of
   a clock is the classic robust choice for point-foot walkers (HZD, RABBIT; DESIGN.md §5): the swing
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
   lean)``, i.e. the error is the pitch error) and the stance knee at ``stance_knee_rad``; on a step
   down the stance knee bends further during the step (``step_down_knee_*``: the hip lowers so the foot
   reaches the lower foothold, and the knee absorbs the step's potential energy, which would otherwise
   accelerate the robot on every step down), then partly re-extends before touchdown (a push-off that
   keeps the trailing foot lifting off at the impact).
5. **Joint controller** (PD or HF, any :class:`~crane_dynamics.controllers.base.JointController`) plus
   gravity compensation of the actuated joints. The gains are scheduled by support phase (stance leg and
   swing leg gains; one controller instance per stance leg). A post-impact transition starts each step's
   reference at the measured joints, and the contact-consistent torque filter
   (:mod:`crane_dynamics.controllers.contact_filter`) keeps the stance foot pushing inside its friction
   cone (README, "Ground force on the stance foot").

Speed regulation: the stance ankle of a point foot is unactuated, so speed is set by the torso lean (the
reaction of the torque that holds a forward-leaning torso pushes the stance leg forward). At each
touchdown the lean is a feedforward of the next step's length (longer steps lose more energy at impact
and need more lean for the same speed) plus an integral of the speed error:
``lean = clip(lean_ref + lean_per_step (ℓ_next − ℓ_ref) + b, lean_min, lean_max)``,
``b ← b + lean_gain (v_des − v_last)``, with ``v_des = speed_mps`` (or ``ℓ / step_time_s``).

Start-up: the walker starts from :func:`crane_dynamics.gait.standing_start` (both feet on the ground, at
rest). The foothold chain does not start well from rest (the hip barely moves, the phase stalls), so the
first ``startup_steps`` steps use the time-based :class:`crane_dynamics.gait.TimedGait` (same joint
controller), which walks from rest; then the foothold gait takes over. Start-up steps are not foothold
steps: they are not counted in the foothold errors.

Everything is configured by one :class:`WalkerConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.contact_filter import ContactFilterConfig, ContactTorqueFilter
from crane_dynamics.controllers.pd import PDController
from crane_dynamics.gait import LEG_JOINTS, TIMED_START_POSE, GaitConfig, TimedGait, gravity_compensation
from crane_dynamics.simulator import HybridSimulator, HybridState
from crane_dynamics.terrain import Terrain
from crane_ik.analytic import TwoLinkLeg
from crane_ik.footholds import FootholdPlanner, touchdown_hip_x
from crane_ik.swing_trajectory import SwingPlan, SwingShape, swing_point

#: IK back-ends of the walker: the closed form, or any crane_ik method name (``qp-daqp`` is exact).
IK_METHODS = ("closed-form", "qp-daqp", "qp-proxsuite", "qp-osqp", "dls-clip", "dls-barrier")
#: Joint controllers the walker can build from its config.
JOINT_CONTROLLERS = ("pd", "hf")


@dataclass(frozen=True)
class WalkerConfig:
    """Gait parameters of :class:`FootholdGait` (SI units, angles in the code convention).

    Defaults were chosen on the simulator (seeded runs of every terrain of issue 4, PD and HF) and are
    explained per field.

    Attributes:
        speed_mps: desired walking speed v [m/s], the same for every step length (the step time is then
            ``ℓ / v``; the paper's foothold ``p_d = T_s v / 2`` ahead of the hip at mid-step). 0.7 m/s is
            what this walker reaches with moderate leans for 0.2–0.4 m steps; slower walking with point feet
            stalls and falls backwards. None: a constant step time instead, ``v = ℓ / step_time_s``.
        step_time_s: step time T [s] used when ``speed_mps`` is None.
        min_speed_mps: lower clip of ``ℓ / step_time_s`` [m/s].
        max_speed_mps: upper clip of ``ℓ / step_time_s`` [m/s].
        flat_step_length_m: step length on free ground (flat terrain, run-out) [m].
        max_step_ratio: longest platform step relative to the terrain's foothold spacing (or the last
            step, if longer) [-]; a platform step as long as ``flat_step_length_m`` is always allowed.
        lean_ref_rad: feedforward torso lean [rad] (forward positive) for a step of ``lean_ref_step_m``.
        lean_ref_step_m: step length of ``lean_ref_rad`` [m].
        lean_per_step_rad_per_m: feedforward lean slope with the step length [rad/m]: longer steps lose
            more energy at impact and need more lean for the same speed. Measured on flat ground at fixed
            leans: 0.7 m/s needs ≈ 0.05 rad at 0.2 m steps, ≈ 0.22 rad at 0.3 m, ≈ 0.39 rad at 0.4 m.
        lean_gain_rad_per_mps: integral speed feedback: the lean bias changes by this per m/s of the last
            step's speed error [rad s/m].
        lean_min_rad: smallest torso lean [rad].
        lean_max_rad: largest torso lean [rad].
        stance_knee_rad: stance-knee flexion [rad].
        step_down_knee_rad_per_m: extra stance-knee flexion per metre of step-down height [rad/m],
            blended in over the step (phase 0 → 1): the hip lowers so the swing foot reaches the lower
            foothold without the hip running far ahead of the midpoint (which would also let the robot
            gain speed on every step down; the knee absorbs the step's potential energy instead). 12 rad/m
            bends the knee by 0.36 rad for a 3 cm step down (the leg shortens by ≈ 2 cm).
        step_down_knee_max_rad: cap of that extra flexion [rad].
        step_down_knee_end_phase: phase by which the extra flexion is complete [-], in (0, 1].
        step_down_knee_release: fraction of the extra flexion given back (knee re-extending, a push-off)
            between ``step_down_knee_end_phase`` and touchdown [-], in [0, 1].
        clearance_m: swing apex above the highest terrain between lift-off and foothold [m].
        xfrac: phase at which the foot x reaches the foothold [-], in (0, 1].
        apex_phase: phase of the swing apex [-], in (0, 1).
        lift_time_s: time over which the timed lift reaches ``lift_phase`` [s].
        lift_phase: phase the timed lift raises z to (the z-phase is at least this after lift_time_s) [-].
        descent_m_per_phase: downward foot-reference slope past s = 1 [m per unit phase].
        touchdown_hip_offset_m: planned hip position at touchdown ahead of the midpoint between the feet
            [m].
        touchdown_leg_fraction: swing-leg length (hip to foot) planned at touchdown, as a fraction of the
            straight leg [-]. With a height change Δz between the stance foot and the foothold, the planned
            touchdown hip position moves from the midpoint by ``x(Δz) − x(0)``, ``x`` the hip x where a
            circle of the stance-leg length about the stance foot meets a circle of this length about the
            foothold, when that is ahead of the midpoint: stepping down, the hip must travel further before
            the foot can reach (the stance leg is nearly straight, so the hip cannot drop). Stepping up
            the plan keeps the midpoint (the swing knee is simply more bent at touchdown).
        touchdown_speed_gain_s: per-step touchdown-offset feedback [m per m/s]: the hip's planned touchdown
            position moves by ``gain (v_des − v)`` (too fast: touch down earlier, with the hip further
            behind the new stance foot, which brakes the next stance like Raibert's foot placement).
        touchdown_offset_max_m: clip of that feedback [m].
        min_hip_travel_m: smallest hip travel D used to normalise the phase [m].
        start_stance_knee_rad: stance-knee flexion of the standing start pose
            (:func:`crane_dynamics.gait.standing_start`) [rad].
        start_hip_ahead_m: hip ahead of the stance foot in the standing start pose [m].
        start_rear_foot_m: rear foot behind the stance foot in the standing start pose [m]. 0.06: with
            the hip above the stance foot and a 0.3 rad knee, a rear foot 0.1 m back is 0.6 mm short of
            the straight leg's reach, and a start-pose perturbation (``init_noise_rad``) puts it out of
            reach.
        startup_steps: number of start-up steps with :class:`TimedGait` before the foothold gait [-].
        controller: joint controller, ``"pd"`` or ``"hf"``
            (:class:`~crane_dynamics.controllers.hf.HFController`
            with its documented fuzzy defaults and the gains below).
        stance_kp: joint-controller stiffness (hip, knee) of the stance leg during foothold steps
            [N m/rad]. The gains are scheduled by support phase: two joint controllers, one per stance leg,
            each with the per-joint gains of its legs' roles.
        stance_kd: damping (hip, knee) of the stance leg [N m s/rad]. The stance knee carries the body:
            150 / 12 (the legacy 200 / 5 compressed and rebounded after every impact, f_z 234 N then 13 N).
            ``dt kd`` times a joint's mobility must stay below 1 for the 1 kHz zero-order hold (see
            ``feedforward_filter_s``).
        swing_kp: stiffness (hip, knee) of the swing leg [N m/rad].
        swing_kd: damping (hip, knee) of the swing leg [N m s/rad]; (8, 0.8), inside the zero-order hold's
            limit at the light swing knee.
        startup_kp: stiffness during the timed start-up steps [N m/rad] (those :class:`TimedGait` was tuned
            with, :func:`crane_dynamics.gait.default_walking_pd`).
        startup_kd: damping during the start-up steps [N m s/rad].
        gravity_compensation: add the actuated rows of the gravity vector to the torque.
        ik_method: ``"qp-daqp"`` (default, exact box QP through crane_ik), another crane_ik method name,
            or ``"closed-form"`` (:data:`IK_METHODS`).
        ik_damping: λ of the QP / DLS methods [m/rad].
        jacobian_damping: damping of the velocity feedforward's pseudo-inverse [m²]; keeps the
            feedforward bounded near the straight knee (singular Jacobian).
        feedforward_filter_s: time constant of the first-order low-pass filter on the hip velocity used in
            the swing leg's reference velocity (phase rate and foot velocity relative to the hip) [s]; 0
            uses the measured velocity. The feedforward passes the hip velocity through the inverse leg
            Jacobian into the swing joints' damping term; unfiltered, that is a velocity feedback of up
            to 140 N m s/rad (swing hip) and 18 N m s/rad (swing knee) on the body's motion, and with
            the 1 kHz zero-order hold the closed loop's velocity map had eigenvalues down to −1.28:
            torque reversing sign every tick (500 Hz chatter). A filter alone does not remove it: the
            walker's damping is also past the zero-order hold's limit (``dt kd`` times the joint's
            mobility, up to 600 rad/s² per N m at the light swing knee, must stay below 1; kd 30 / 2.5 at
            the hips / swing knee gives 2.3 / 1.5). 20 ms with kd (8, 5) stance and (8, 0.8) swing
            lowers the ticks with a > 20 N m torque reversal from 34 % to 0.3 % (README, "Ground
            force"). Default 0.02; 0 (off) in :func:`legacy_walker_config`.
        smooth_swing: swing-foot path from rest: x by a minimum-jerk blend, z rising as ``(1 − cos πw)/2``
            (zero velocity at lift-off) and descending by a Hermite curve that ends with the slope of the
            descent past s = 1 (a continuous reference velocity into touchdown). Off: the cubic x blend,
            the sine rise (full speed at lift-off) and a cubic descent whose slope jumps at s = 1.
        max_reach_fraction: the swing-foot point is pulled toward the hip to at most this fraction of the
            leg length (thigh + shank) before the IK, so the reference never asks for a straight,
            singular knee [-].
        foothold_tolerance_m: a foothold error above this is counted as misplaced [m].
        transition_time_s: duration of the post-impact transition [s] (0: none). At the first tick of a
            foothold step the joints' offset from the reference, position δ and rate ε, is recorded and
            the reference is shifted by a cubic Hermite offset that starts at (δ, ε) and reaches (0, 0)
            at this time. The joint controller then starts each step with zero error instead of the
            impact's error step (which, with the stance-knee and swing-hip torques saturating, pulled
            the stance foot down with up to 10x body weight). Post-impact corrections of this kind are
            standard in phase-based walking control (HZD, Westervelt et al. 2007). Default 0.12 s;
            0 (off) in :func:`legacy_walker_config`.
        contact_filter: pass the torque (joint controller + gravity compensation) through the
            contact-consistent torque filter (:mod:`crane_dynamics.controllers.contact_filter`): the
            closest torque that keeps the stance foot pushing, inside the friction cone, and the joints
            under their velocity limits. Default on; off in :func:`legacy_walker_config`. With the
            legacy references it must change the command in ≈ 25 % of the ticks and the walks then fail;
            with the default ones in 0.04–2.5 % (``metrics.json`` ``contact_filter``; README).
        contact_min_normal_force_n: the filter's normal-force floor [N].
        contact_friction_mu: the filter's friction coefficient [-] (below the simulator's 0.8).
        contact_speed_fraction: fraction of the URDF velocity limits the filter allows [-].
        contact_acceleration_weighted: the filter keeps the joint accelerations of the command as far as
            it can (objective ‖q̈(τ) − q̈(τ_c)‖²) instead of the torques (‖τ − τ_c‖²).
    """

    speed_mps: float | None = 0.7
    step_time_s: float = 0.45
    min_speed_mps: float = 0.4
    max_speed_mps: float = 1.0
    flat_step_length_m: float = 0.34
    max_step_ratio: float = 1.1
    lean_ref_rad: float = 0.22
    lean_ref_step_m: float = 0.3
    lean_per_step_rad_per_m: float = 1.7
    lean_gain_rad_per_mps: float = 0.1
    lean_min_rad: float = 0.0
    lean_max_rad: float = 0.5
    stance_knee_rad: float = 0.3
    step_down_knee_rad_per_m: float = 12.0
    step_down_knee_max_rad: float = 0.6
    step_down_knee_end_phase: float = 0.6
    step_down_knee_release: float = 0.3
    clearance_m: float = 0.06
    xfrac: float = 0.85
    apex_phase: float = 0.5
    lift_time_s: float = 0.125
    lift_phase: float = 0.5
    descent_m_per_phase: float = 0.3
    touchdown_hip_offset_m: float = 0.0
    touchdown_leg_fraction: float = 0.98
    touchdown_speed_gain_s: float = 0.0
    touchdown_offset_max_m: float = 0.05
    min_hip_travel_m: float = 0.05
    start_stance_knee_rad: float = TIMED_START_POSE["stance_knee_rad"]
    start_hip_ahead_m: float = TIMED_START_POSE["hip_ahead_m"]
    start_rear_foot_m: float = 0.06
    startup_steps: int = 2
    controller: str = "pd"
    stance_kp: tuple[float, float] = (300.0, 150.0)
    stance_kd: tuple[float, float] = (10.0, 12.0)
    swing_kp: tuple[float, float] = (400.0, 80.0)
    swing_kd: tuple[float, float] = (8.0, 0.8)
    startup_kp: tuple[float, float, float, float] = (150.0, 60.0, 150.0, 60.0)
    startup_kd: tuple[float, float, float, float] = (8.0, 2.0, 8.0, 2.0)
    gravity_compensation: bool = True
    ik_method: str = "qp-daqp"
    ik_damping: float = 1e-4
    jacobian_damping: float = 1e-3
    feedforward_filter_s: float = 0.02
    max_reach_fraction: float = 0.995
    foothold_tolerance_m: float = 0.02
    transition_time_s: float = 0.12
    smooth_swing: bool = True
    contact_filter: bool = True
    contact_min_normal_force_n: float = 5.0
    contact_friction_mu: float = 0.7
    contact_speed_fraction: float = 0.9
    contact_acceleration_weighted: bool = True

    def __post_init__(self) -> None:
        positive = (
            "step_time_s",
            "min_speed_mps",
            "max_speed_mps",
            "flat_step_length_m",
            "max_step_ratio",
            "lift_time_s",
            "min_hip_travel_m",
            "ik_damping",
            "foothold_tolerance_m",
            "start_rear_foot_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"walker config: {name} must be a positive number, got {value!r}")
        if self.speed_mps is not None and not (math.isfinite(self.speed_mps) and self.speed_mps > 0):
            raise ValueError(
                f"walker config: speed_mps must be a positive number or None, got {self.speed_mps!r}"
            )
        finite = (
            "lean_ref_rad",
            "lean_ref_step_m",
            "lean_per_step_rad_per_m",
            "lean_gain_rad_per_mps",
            "lean_min_rad",
            "lean_max_rad",
            "stance_knee_rad",
            "clearance_m",
            "descent_m_per_phase",
            "touchdown_hip_offset_m",
            "jacobian_damping",
            "transition_time_s",
            "start_stance_knee_rad",
            "start_hip_ahead_m",
        )
        for name in finite:
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"walker config: {name} must be finite, got {getattr(self, name)!r}")
        if not 0.0 < self.step_down_knee_end_phase <= 1.0:
            raise ValueError(
                "walker config: step_down_knee_end_phase must be in (0, 1], "
                f"got {self.step_down_knee_end_phase}"
            )
        if not 0.0 < self.max_reach_fraction <= 1.0 or not 0.0 < self.touchdown_leg_fraction <= 1.0:
            raise ValueError("walker config: max_reach_fraction and touchdown_leg_fraction must be in (0, 1]")
        if not 0.0 < self.xfrac <= 1.0:
            raise ValueError(f"walker config: xfrac must be in (0, 1], got {self.xfrac}")
        if not 0.0 < self.apex_phase < 1.0:
            raise ValueError(f"walker config: apex_phase must be in (0, 1), got {self.apex_phase}")
        if not 0.0 <= self.lift_phase < 1.0:
            raise ValueError(f"walker config: lift_phase must be in [0, 1), got {self.lift_phase}")
        if self.min_speed_mps > self.max_speed_mps or self.lean_min_rad > self.lean_max_rad:
            raise ValueError("walker config: need min_speed <= max_speed and lean_min <= lean_max")
        if not (math.isfinite(self.feedforward_filter_s) and self.feedforward_filter_s >= 0):
            raise ValueError(
                f"walker config: feedforward_filter_s must be >= 0 [s], got {self.feedforward_filter_s!r}"
            )
        if self.clearance_m < 0 or self.descent_m_per_phase <= 0 or self.jacobian_damping < 0:
            raise ValueError("walker config: need clearance >= 0, descent > 0, jacobian_damping >= 0")
        if not isinstance(self.startup_steps, int) or self.startup_steps < 0:
            raise ValueError(
                f"walker config: startup_steps must be an integer >= 0, got {self.startup_steps!r}"
            )
        if self.controller not in JOINT_CONTROLLERS:
            raise ValueError(
                f"walker config: unknown controller {self.controller!r}; "
                f"valid: {', '.join(JOINT_CONTROLLERS)}"
            )
        for name, size in (
            ("stance_kp", 2),
            ("stance_kd", 2),
            ("swing_kp", 2),
            ("swing_kd", 2),
            ("startup_kp", 4),
            ("startup_kd", 4),
        ):
            gains = np.asarray(getattr(self, name), dtype=float)
            if gains.shape != (size,) or not np.all(np.isfinite(gains)) or np.any(gains < 0):
                raise ValueError(
                    f"walker config: {name} must be {size} finite gains >= 0, got {getattr(self, name)!r}"
                )
        ContactFilterConfig(  # validates the filter's margins even while the filter is off
            self.contact_min_normal_force_n, self.contact_friction_mu, self.contact_speed_fraction
        )
        if self.ik_method not in IK_METHODS:
            raise ValueError(
                f"walker config: unknown ik_method {self.ik_method!r}; valid: {', '.join(IK_METHODS)}"
            )

    def swing_shape(self) -> SwingShape:
        """The swing's shape in phase (:func:`crane_ik.swing_trajectory.swing_point`)."""
        return SwingShape(self.xfrac, self.apex_phase, self.descent_m_per_phase, self.smooth_swing)

    def as_dict(self) -> dict:
        """The configuration as plain JSON-able values."""
        return asdict(self)


def default_walker_config(**overrides) -> WalkerConfig:
    """The default :class:`WalkerConfig` (a stance foot that only pushes) with keyword overrides."""
    return replace(WalkerConfig(), **overrides)


def legacy_walker_config(**overrides) -> WalkerConfig:
    """The walker every table was measured with before the ground force was checked (README, "Ground
    force on the stance foot"), kept to reproduce those numbers: its stance foot pulls on the ground
    in every foothold walk (631–1840 samples with f_z < 0 per 20-step walk, down to −1010 N).

    What the defaults changed against it, each for a measured reason: damping inside the 1 kHz
    zero-order hold's stability limit (stance kd (10, 12), swing kd (8, 0.8) instead of (30, 5) and
    (30, 2.5): no 500 Hz chatter) and a softer stance knee (kp 150 instead of 200: the stiff knee bounced
    the body after each impact, f_z 234 N then 13 N); the hip velocity low-passed in the feedforward
    (20 ms); a 120 ms post-impact transition; a swing-foot path that starts from rest and runs into the
    final descent with a continuous velocity (``smooth_swing``: the old path's velocity step 3 ms before
    touchdown pulled with −260 N) and reaches the foothold's x at 85 % of the phase instead of 70 %; a
    lower hip (stance knee 0.3 rad instead of 0.15: the swing leg reached the foothold only with a
    straight knee at its speed limit); the acceleration-weighted contact filter (f_z ≥ 5 N,
    |f_x| ≤ 0.7 f_z, joints under 90 % of their speed limit); and the standing start of
    :data:`crane_dynamics.gait.TIMED_START_POSE` instead of a 0.5 rad stance knee with the hip 3 cm ahead
    (its extending knee launched the body and then unloaded the foot).
    """
    legacy = replace(
        WalkerConfig(),
        stance_kp=(400.0, 200.0),
        stance_kd=(30.0, 5.0),
        stance_knee_rad=0.15,
        swing_kd=(30.0, 2.5),
        feedforward_filter_s=0.0,
        transition_time_s=0.0,
        smooth_swing=False,
        xfrac=0.7,
        contact_filter=False,
        contact_acceleration_weighted=False,
        contact_friction_mu=0.6,
        contact_min_normal_force_n=8.0,
        start_stance_knee_rad=0.5,
        start_hip_ahead_m=0.03,
        start_rear_foot_m=0.1,
    )
    return replace(legacy, **overrides)


#: Named walker configurations: the default (contact-respecting) walker, and the legacy one whose stance
#: foot pulls on the ground (kept to reproduce the tables measured before the ground force was checked).
WALKER_PRESETS: dict[str, Callable[..., WalkerConfig]] = {
    "default": default_walker_config,
    "legacy": legacy_walker_config,
}


def make_joint_controller(name: str, kp, kd) -> JointController:
    """A joint controller by name (``pd`` or ``hf``) with stiffness ``kp`` [N m/rad] and damping ``kd``
    [N m s/rad] per joint; HF keeps its other (fuzzy) parameters at their documented defaults."""
    kp = np.asarray(kp, dtype=float)
    kd = np.asarray(kd, dtype=float)
    if name == "pd":
        return PDController(kp=kp, kd=kd)
    if name == "hf":
        from crane_dynamics.controllers.hf import HFController

        return HFController.default_config(kp=kp, kd=kd)
    raise ValueError(f"unknown joint controller {name!r}; valid: {', '.join(JOINT_CONTROLLERS)}")


def stance_gains(config: WalkerConfig, stance: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint ``(kp, kd)`` (q1..q4) of the foothold steps with leg ``stance`` (0 left, 1 right) in
    support."""
    kp, kd = np.empty(4), np.empty(4)
    hs, ks = LEG_JOINTS[stance]
    hw, kw = LEG_JOINTS[1 - stance]
    kp[[hs, ks]], kd[[hs, ks]] = config.stance_kp, config.stance_kd
    kp[[hw, kw]], kd[[hw, kw]] = config.swing_kp, config.swing_kd
    return kp, kd


def walker_pd(config: WalkerConfig, stance: int = 0) -> PDController:
    """The PD joint controller of the foothold steps with ``stance`` as support leg."""
    return make_joint_controller("pd", *stance_gains(config, stance))


# -- footholds -----------------------------------------------------------------------------------------
# -- IK back-ends ------------------------------------------------------------------------------------------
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
            :class:`~crane_dynamics.controllers.base.JointController`); built from ``config.controller``
            and the stance/swing gains when None.
        startup_controller: the start-up steps' joint controller; ``config.controller`` with
            ``config.startup_kp/kd`` when None.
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
                make_joint_controller(cfg.controller, *stance_gains(cfg, stance)) for stance in (0, 1)
            )
        if self.startup_controller is None:
            self.startup_controller = make_joint_controller(cfg.controller, cfg.startup_kp, cfg.startup_kd)
        self.planner = FootholdPlanner(self.terrain, cfg.flat_step_length_m, cfg.max_step_ratio)
        self.swing_shape = cfg.swing_shape()
        self.contact_filter = (
            ContactTorqueFilter(
                ContactFilterConfig(
                    cfg.contact_min_normal_force_n,
                    cfg.contact_friction_mu,
                    cfg.contact_speed_fraction,
                    cfg.contact_acceleration_weighted,
                )
            )
            if cfg.contact_filter
            else None
        )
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
        self.lean_rad = self.config.lean_ref_rad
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
                self.config.ik_method,
                sim.params.thigh.length_m,
                sim.params.shank.length_m,
                self.config.ik_damping,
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
        if self.config.startup_steps == 0:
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
        if state.step_index < self.config.startup_steps:
            self._startup.on_touchdown(state, sim)
        else:
            self._start_step(state, sim)

    def compiled(self, sim: HybridSimulator):
        """This walker's compiled form for the simulator's fast backend
        (:class:`crane_rl.walking.walker_compiled.CompiledFootholdGait`), or None when it has none."""
        from crane_rl.walking.walker_compiled import compile_foothold_gait

        return compile_foothold_gait(self, sim)

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        if state.step_index < self.config.startup_steps:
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
        if self.config.gravity_compensation:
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
        if state.step_index < self.config.startup_steps:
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
        if cfg.speed_mps is not None:
            return cfg.speed_mps
        return min(max(step_length_m / cfg.step_time_s, cfg.min_speed_mps), cfg.max_speed_mps)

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
            self.lean_bias_rad += cfg.lean_gain_rad_per_mps * (previous.desired_speed_mps - self._speeds[-1])
        lean = (
            cfg.lean_ref_rad
            + cfg.lean_per_step_rad_per_m * (length - cfg.lean_ref_step_m)
            + self.lean_bias_rad
        )
        self.lean_rad = min(max(lean, cfg.lean_min_rad), cfg.lean_max_rad)
        swing = sim.swing_foot_xz(state).copy()
        hip_x = float(sim.hip_xz(state)[0][0])
        offset = cfg.touchdown_hip_offset_m
        if previous is not None and self._speeds:
            feedback = cfg.touchdown_speed_gain_s * (previous.desired_speed_mps - self._speeds[-1])
            offset += min(max(feedback, -cfg.touchdown_offset_max_m), cfg.touchdown_offset_max_m)
        lt, ls = sim.thigh_length_m, sim.shank_length_m
        dz = float(target[1]) - float(state.stance_foot_xz[1])
        self._knee_extra = min(cfg.step_down_knee_rad_per_m * max(-dz, 0.0), cfg.step_down_knee_max_rad)
        knee_td = cfg.stance_knee_rad + self._knee_extra
        stance_leg = math.sqrt(lt * lt + ls * ls + 2.0 * lt * ls * math.cos(cfg.stance_knee_rad))
        stance_leg_td = math.sqrt(lt * lt + ls * ls + 2.0 * lt * ls * math.cos(knee_td))
        swing_leg = cfg.touchdown_leg_fraction * (lt + ls)
        shift = touchdown_hip_x(length, dz, stance_leg_td, swing_leg) - touchdown_hip_x(
            length, 0.0, stance_leg, swing_leg
        )
        hip_td = (
            0.5 * (stance_x + float(target[0])) + offset + (max(shift, 0.0) if math.isfinite(shift) else 0.0)
        )
        travel = max(hip_td - hip_x, cfg.min_hip_travel_m)
        top = (
            max(
                float(swing[1]),
                float(target[1]),
                self.terrain.max_height_between(float(swing[0]), float(target[0])),
            )
            + cfg.clearance_m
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

    def reference(self, state: HybridState, sim: HybridSimulator) -> tuple[np.ndarray, np.ndarray, float]:
        """Joint references ``(q_ref, v_ref)`` for q1..q4 [rad, rad/s] and the swing phase s [-]."""
        cfg = self.config
        plan = self._plan
        joints = state.joint_positions()
        rates = state.joint_velocities()
        pitch, pitch_rate = float(joints[0]), float(rates[0])
        hip_s, knee_s = LEG_JOINTS[state.stance]
        hip_w, knee_w = LEG_JOINTS[1 - state.stance]
        (hx, hz), (vx_measured, vz_measured) = sim.hip_xz(state)
        vx, vz = self._filtered_hip_velocity(float(vx_measured), float(vz_measured), sim)
        s = (hx - plan.hip_x0_m) / plan.hip_travel_m
        s_dot = vx / plan.hip_travel_m
        t_in = state.time_in_step_s
        timed = cfg.lift_phase * min(t_in / cfg.lift_time_s, 1.0)
        s_z = max(s, timed)
        x, z, dx, dz = swing_point(plan, self.swing_shape, s, s_z)
        foot_vx = dx * s_dot
        if s_z > s:
            foot_vz = dz * (cfg.lift_phase / cfg.lift_time_s if t_in < cfg.lift_time_s else 0.0)
        else:
            foot_vz = dz * s_dot
        rx, rz = x - hx, z - hz
        reach = cfg.max_reach_fraction * (sim.thigh_length_m + sim.shank_length_m)
        dist = math.hypot(rx, rz)
        if dist > reach:
            rx, rz = rx * reach / dist, rz * reach / dist
        rel = (rx, rz)
        hip_rel, knee = self._ik.solve(1 - state.stance, rel, pitch)
        # Velocity feedforward: foot velocity relative to the hip through the damped leg-Jacobian inverse
        # (the leg's Jacobian at the thigh's world angle).
        (j11, j12), (j21, j22) = self._leg.jacobian((hip_rel + pitch, knee)).tolist()
        ex, ez = foot_vx - vx, foot_vz - vz
        lam = cfg.jacobian_damping
        a11 = j11 * j11 + j21 * j21 + lam
        a12 = j11 * j12 + j21 * j22
        a22 = j12 * j12 + j22 * j22 + lam
        b1 = j11 * ex + j21 * ez
        b2 = j12 * ex + j22 * ez
        det = a11 * a22 - a12 * a12
        dphi = (a22 * b1 - a12 * b2) / det
        dknee = (a11 * b2 - a12 * b1) / det
        q_ref = np.empty(4)
        v_ref = np.empty(4)
        q_ref[hip_s] = joints[1 + hip_s] + (pitch - self.lean_rad)
        v_ref[hip_s] = rates[1 + hip_s] + pitch_rate
        end = cfg.step_down_knee_end_phase
        extra = self._knee_extra
        if s < end or cfg.step_down_knee_release == 0.0:
            blend = min(max(s / end, 0.0), 1.0)
            knee_bend = extra * blend * blend * (3.0 - 2.0 * blend)
            knee_rate = extra * 6.0 * blend * (1.0 - blend) * s_dot / end if 0.0 < s < end else 0.0
        else:
            span = max(1.0 - end, 1e-9)
            blend = min((s - end) / span, 1.0)
            drop = extra * cfg.step_down_knee_release
            knee_bend = extra - drop * blend * blend * (3.0 - 2.0 * blend)
            knee_rate = -drop * 6.0 * blend * (1.0 - blend) * s_dot / span if s < 1.0 else 0.0
        q_ref[knee_s] = cfg.stance_knee_rad + knee_bend
        v_ref[knee_s] = knee_rate
        q_ref[hip_w] = hip_rel
        v_ref[hip_w] = dphi - pitch_rate
        q_ref[knee_w] = knee
        v_ref[knee_w] = dknee
        return q_ref, v_ref, s

    def _transition(
        self, state: HybridState, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The reference plus the post-impact offset (``transition_time_s``)."""
        duration = self.config.transition_time_s
        if duration <= 0.0:
            return q_ref, v_ref
        if self._offset is None:
            self._offset = (q - q_ref, v - v_ref)
        u = state.time_in_step_s / duration
        if u >= 1.0:
            return q_ref, v_ref
        delta, eps = self._offset
        u2, u3 = u * u, u * u * u
        h00, h10 = 2.0 * u3 - 3.0 * u2 + 1.0, (u3 - 2.0 * u2 + u) * duration
        d00, d10 = (6.0 * u2 - 6.0 * u) / duration, 3.0 * u2 - 4.0 * u + 1.0
        return q_ref + h00 * delta + h10 * eps, v_ref + d00 * delta + d10 * eps

    def _filtered_hip_velocity(self, vx: float, vz: float, sim: HybridSimulator) -> tuple[float, float]:
        """The hip velocity [m/s] low-passed with ``feedforward_filter_s`` (reset at each step start)."""
        tau_s = self.config.feedforward_filter_s
        previous = self._hip_velocity_lp
        if tau_s == 0.0 or previous is None:
            self._hip_velocity_lp = (vx, vz)
            return vx, vz
        alpha = min(sim.config.control_dt_s / tau_s, 1.0)
        fx = previous[0] + alpha * (vx - previous[0])
        fz = previous[1] + alpha * (vz - previous[1])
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


__all__ = [
    "IK_METHODS",
    "JOINT_CONTROLLERS",
    "ClosedFormLegIK",
    "CorrectionContext",
    "CraneIKLegIK",
    "FootholdGait",
    "FootholdStep",
    "WALKER_PRESETS",
    "WalkerConfig",
    "default_walker_config",
    "legacy_walker_config",
    "make_joint_controller",
    "stance_gains",
    "make_leg_ik",
    "walker_pd",
]
