"""The walker's configuration: one :class:`WalkerConfig` (each field documents itself, validated on
construction), its presets (``default``: a stance foot that only pushes; ``legacy``: the walker of the
tables measured before the ground force was checked) and the joint controllers it builds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.contact_filter import ContactFilterConfig
from crane_dynamics.controllers.pd import PDController
from crane_dynamics.gait import LEG_JOINTS, TIMED_START_POSE
from crane_ik.swing_trajectory import SwingShape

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


__all__ = [
    "IK_METHODS",
    "JOINT_CONTROLLERS",
    "WALKER_PRESETS",
    "WalkerConfig",
    "default_walker_config",
    "legacy_walker_config",
    "make_joint_controller",
    "stance_gains",
    "walker_pd",
]
