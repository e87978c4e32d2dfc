"""The walker's configuration: one :class:`WalkerConfig` of small groups by concern (speed, lean,
footholds, touchdown, swing, stance, start, joint control, IK, contact; each field documents itself,
each group validates itself), its presets (``default``: a stance foot that only pushes; ``legacy``: the
walker of the tables measured before the ground force was checked) and the joint controllers it builds.

A setting is named by its dotted path, in Python (``config.with_overrides({"swing.clearance_m": 0.07})``)
and on the command line (``crane walk --set swing.clearance_m=0.07``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from crane_dynamics.config_paths import Range, check_ranges, from_plain, replace_paths
from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.contact_filter import ContactFilterConfig
from crane_dynamics.controllers.pd import PDController
from crane_dynamics.gait import LEG_JOINTS, TIMED_START_POSE
from crane_ik.swing_trajectory import SwingShape
from crane_rl.walking.choices import WALKER_PRESET_NAMES

#: IK back-ends of the walker: the closed form, or any crane_ik method name (``qp-daqp`` is exact).
IK_METHODS = ("closed-form", "qp-daqp", "qp-proxsuite", "qp-osqp", "dls-clip", "dls-barrier")
#: Joint controllers the walker can build from its config.
JOINT_CONTROLLERS = ("pd", "hf")


def _fail(group: str, name: str, rule: str, value: Any) -> None:
    raise ValueError(f"walker config: {group}.{name} must be {rule}, got {value!r}")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _positive(group: str, config: Any, *names: str) -> None:
    for name in names:
        value = getattr(config, name)
        if not (_number(value) and value > 0):
            _fail(group, name, "a positive number", value)


def _finite(group: str, config: Any, *names: str) -> None:
    for name in names:
        if not _number(getattr(config, name)):
            _fail(group, name, "a finite number", getattr(config, name))


def _within(group: str, config: Any, name: str, interval: str) -> None:
    """``name`` inside ``interval``, written as ``"(0, 1]"``, ``"[0, 1)"``, ..."""
    value = getattr(config, name)
    lo, hi = (float(x) for x in interval[1:-1].split(","))
    inside = _number(value) and (lo < value if interval[0] == "(" else lo <= value)
    inside = inside and (value < hi if interval[-1] == ")" else value <= hi)
    if not inside:
        _fail(group, name, f"in {interval}", value)


def _non_negative(group: str, config: Any, *names: str) -> None:
    for name in names:
        value = getattr(config, name)
        if not (_number(value) and value >= 0):
            _fail(group, name, "a finite number >= 0", value)


def _flags(group: str, config: Any, *names: str) -> None:
    for name in names:
        if not isinstance(getattr(config, name), bool):
            _fail(group, name, "true or false (a bool)", getattr(config, name))


def _gains(group: str, config: Any, name: str, size: int) -> None:
    """``size`` finite gains >= 0, stored as a tuple of floats (a list or array given is converted)."""
    value = getattr(config, name)
    try:
        gains = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        gains = np.empty(0)
    if gains.shape != (size,) or not np.all(np.isfinite(gains)) or np.any(gains < 0):
        _fail(group, name, f"{size} finite gains >= 0", value)
    object.__setattr__(config, name, tuple(float(g) for g in gains))


@dataclass(frozen=True)
class SpeedConfig:
    """The walking speed (``speed``).

    Attributes:
        desired_mps: desired walking speed v [m/s], the same for every step length (the step time is
            then ``ℓ / v``; the paper's foothold ``p_d = T_s v / 2`` ahead of the hip at mid-step).
            0.6 m/s: chosen on random-stone layouts 7–26 (HF walked 11 of 20 at 0.7, 19 at 0.6, 15 with
            0.7 and a foot-placement gain instead) and checked on layouts it was not chosen on (27–46: HF
            13 → 20 of 20; in MuJoCo 7 → 16 of 20) and on the tables' cells (HF 55 → 56 of 56, HFCDDPG
            47 → 55); 0.55 and 0.65 walk 19 and 18 of the 20 unseen layouts. Much slower walking with
            point feet stalls and falls backwards. None: a constant step time instead,
            ``v = ℓ / step_time_s``.
        step_time_s: step time T [s] used when ``desired_mps`` is None.
        min_mps: lower clip of ``ℓ / step_time_s`` [m/s].
        max_mps: upper clip of ``ℓ / step_time_s`` [m/s].
    """

    desired_mps: float | None = 0.6
    step_time_s: float = 0.45
    min_mps: float = 0.4
    max_mps: float = 1.0

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "desired_mps": Range(0.0, 2.0, lo_open=True, why="m/s; the walker reaches ≈ 0.4–1"),
        "step_time_s": Range(0.1, 2.0, why="s"),
        "min_mps": Range(0.0, 2.0, lo_open=True, why="m/s"),
        "max_mps": Range(0.0, 2.0, lo_open=True, why="m/s"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _positive("speed", self, "step_time_s", "min_mps", "max_mps")
        if self.desired_mps is not None and not (_number(self.desired_mps) and self.desired_mps > 0):
            _fail("speed", "desired_mps", "a positive number or None", self.desired_mps)
        if self.min_mps > self.max_mps:
            _fail("speed", "min_mps", f"<= max_mps ({self.max_mps})", self.min_mps)


@dataclass(frozen=True)
class LeanConfig:
    """The torso lean that drives the speed (``lean``; forward positive).

    Attributes:
        ref_rad: feedforward torso lean [rad] for a step of ``ref_step_m``.
        ref_step_m: step length of ``ref_rad`` [m].
        per_step_rad_per_m: feedforward lean slope with the step length [rad/m]: longer steps lose more
            energy at impact and need more lean for the same speed. Measured on flat ground at fixed
            leans: 0.7 m/s needs ≈ 0.05 rad at 0.2 m steps, ≈ 0.22 rad at 0.3 m, ≈ 0.39 rad at 0.4 m.
        gain_rad_per_mps: integral speed feedback: the lean bias changes by this per m/s of the last
            step's speed error [rad s/m].
        min_rad: smallest torso lean [rad].
        max_rad: largest torso lean [rad].
    """

    ref_rad: float = 0.22
    ref_step_m: float = 0.3
    per_step_rad_per_m: float = 1.7
    gain_rad_per_mps: float = 0.1
    min_rad: float = 0.0
    max_rad: float = 0.5

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "ref_rad": Range(-1.0, 1.0, why="rad; the torso falls past sim.max_pitch_rad 1.2"),
        "ref_step_m": Range(0.05, 0.6, why="m, a step length"),
        "per_step_rad_per_m": Range(-10.0, 10.0, why="rad/m"),
        "gain_rad_per_mps": Range(-2.0, 2.0, why="rad s/m"),
        "min_rad": Range(-1.0, 1.0, why="rad"),
        "max_rad": Range(-1.0, 1.0, why="rad"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _finite("lean", self, *(f.name for f in fields(self)))
        if self.min_rad > self.max_rad:
            _fail("lean", "min_rad", f"<= max_rad ({self.max_rad})", self.min_rad)


@dataclass(frozen=True)
class FootholdConfig:
    """Where the feet go (``footholds``; :class:`crane_ik.footholds.FootholdPlanner`).

    Attributes:
        flat_step_length_m: step length on free ground (flat terrain, run-out) [m].
        max_step_ratio: longest platform step relative to the terrain's foothold spacing (or the last
            step, if longer) [-]; a platform step as long as ``flat_step_length_m`` is always allowed.
        tolerance_m: a foothold error above this is counted as misplaced [m].
    """

    flat_step_length_m: float = 0.34
    max_step_ratio: float = 1.1
    tolerance_m: float = 0.02

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "flat_step_length_m": Range(0.1, 0.6, why="m, as walk's --step-length"),
        "max_step_ratio": Range(0.0, 3.0, lo_open=True),
        "tolerance_m": Range(0.0, 0.2, lo_open=True, why="m"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _positive("footholds", self, "flat_step_length_m", "max_step_ratio", "tolerance_m")


@dataclass(frozen=True)
class TouchdownConfig:
    """Where the hip is planned to be at touchdown, which normalises the swing phase (``touchdown``).

    Attributes:
        hip_offset_m: planned hip position at touchdown ahead of the midpoint between the feet [m].
        leg_fraction: swing-leg length (hip to foot) planned at touchdown, as a fraction of the straight
            leg [-], in (0, 1]. With a height change Δz between the stance foot and the foothold, the
            planned touchdown hip position moves from the midpoint by ``x(Δz) − x(0)``, ``x`` the hip x
            where a circle of the stance-leg length about the stance foot meets a circle of this length
            about the foothold, when that is ahead of the midpoint: stepping down, the hip must travel
            further before the foot can reach (the stance leg is nearly straight, so the hip cannot
            drop). Stepping up the plan keeps the midpoint (the swing knee is simply more bent at
            touchdown).
        speed_gain_s: per-step touchdown-offset feedback [m per m/s]: the hip's planned touchdown
            position moves by ``gain (v_des − v)`` (too fast: touch down earlier, with the hip further
            behind the new stance foot, which brakes the next stance like Raibert's foot placement).
        offset_max_m: clip of that feedback [m].
        min_hip_travel_m: smallest hip travel D used to normalise the phase [m].
    """

    hip_offset_m: float = 0.0
    leg_fraction: float = 0.98
    speed_gain_s: float = 0.0
    offset_max_m: float = 0.05
    min_hip_travel_m: float = 0.05

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "hip_offset_m": Range(-0.2, 0.2, why="m"),
        "leg_fraction": Range(0.0, 1.0, lo_open=True),
        "speed_gain_s": Range(-1.0, 1.0, why="m per m/s"),
        "offset_max_m": Range(0.0, 0.2, why="m"),
        "min_hip_travel_m": Range(0.0, 0.5, lo_open=True, why="m"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _finite("touchdown", self, "hip_offset_m", "speed_gain_s")
        _non_negative("touchdown", self, "offset_max_m")
        _within("touchdown", self, "leg_fraction", "(0, 1]")
        _positive("touchdown", self, "min_hip_travel_m")


@dataclass(frozen=True)
class SwingConfig:
    """The swing foot's path in phase (``swing``; :func:`crane_ik.swing_trajectory.swing_point`).

    Attributes:
        clearance_m: swing apex above the highest terrain between lift-off and foothold [m].
        xfrac: phase at which the foot x reaches the foothold [-], in (0, 1].
        apex_phase: phase of the swing apex [-], in (0, 1).
        lift_time_s: time over which the timed lift reaches ``lift_phase`` [s].
        lift_phase: phase the timed lift raises z to (the z-phase is at least this after lift_time_s)
            [-], in [0, 1).
        descent_m_per_phase: downward foot-reference slope past s = 1 [m per unit phase].
        smooth: swing-foot path from rest: x by a minimum-jerk blend, z rising as ``(1 − cos πw)/2``
            (zero velocity at lift-off) and descending by a Hermite curve that ends with the slope of the
            descent past s = 1 (a continuous reference velocity into touchdown). Off: the cubic x blend,
            the sine rise (full speed at lift-off) and a cubic descent whose slope jumps at s = 1.
        max_reach_fraction: the swing-foot point is pulled toward the hip to at most this fraction of the
            leg length (thigh + shank) before the IK, so the reference never asks for a straight,
            singular knee [-], in (0, 1].
    """

    clearance_m: float = 0.06
    xfrac: float = 0.85
    apex_phase: float = 0.5
    lift_time_s: float = 0.125
    lift_phase: float = 0.5
    descent_m_per_phase: float = 0.3
    smooth: bool = True
    max_reach_fraction: float = 0.995

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "clearance_m": Range(0.0, 0.3, why="m; the leg is 0.7 m long"),
        "xfrac": Range(0.0, 1.0, lo_open=True),
        "apex_phase": Range(0.0, 1.0, lo_open=True, hi_open=True),
        "lift_time_s": Range(0.0, 1.0, lo_open=True, why="s"),
        "lift_phase": Range(0.0, 1.0, hi_open=True),
        "descent_m_per_phase": Range(0.0, 2.0, lo_open=True, why="m per unit phase"),
        "max_reach_fraction": Range(0.0, 1.0, lo_open=True),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _non_negative("swing", self, "clearance_m")
        _within("swing", self, "xfrac", "(0, 1]")
        _within("swing", self, "apex_phase", "(0, 1)")
        _within("swing", self, "lift_phase", "[0, 1)")
        _within("swing", self, "max_reach_fraction", "(0, 1]")
        _positive("swing", self, "lift_time_s", "descent_m_per_phase")
        _flags("swing", self, "smooth")

    def shape(self) -> SwingShape:
        """The swing's shape in phase (:func:`crane_ik.swing_trajectory.swing_point`)."""
        return SwingShape(self.xfrac, self.apex_phase, self.descent_m_per_phase, self.smooth)


@dataclass(frozen=True)
class StanceConfig:
    """The stance leg's knee (``stance``).

    Attributes:
        knee_rad: stance-knee flexion [rad].
        step_down_knee_rad_per_m: extra stance-knee flexion per metre of step-down height [rad/m],
            blended in over the step (phase 0 → 1): the hip lowers so the swing foot reaches the lower
            foothold without the hip running far ahead of the midpoint (which would also let the robot
            gain speed on every step down; the knee absorbs the step's potential energy instead). 12 rad/m
            bends the knee by 0.36 rad for a 3 cm step down (the leg shortens by ≈ 2 cm).
        step_down_knee_max_rad: cap of that extra flexion [rad].
        step_down_knee_end_phase: phase by which the extra flexion is complete [-], in (0, 1].
        step_down_knee_release: fraction of the extra flexion given back (knee re-extending, a push-off)
            between ``step_down_knee_end_phase`` and touchdown [-], in [0, 1].
    """

    knee_rad: float = 0.3
    step_down_knee_rad_per_m: float = 12.0
    step_down_knee_max_rad: float = 0.6
    step_down_knee_end_phase: float = 0.6
    step_down_knee_release: float = 0.3

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "knee_rad": Range(-0.5, 1.7, why="rad; the knee's range is 0–100°"),
        "step_down_knee_rad_per_m": Range(0.0, 50.0, why="rad/m"),
        "step_down_knee_max_rad": Range(0.0, 1.7, why="rad"),
        "step_down_knee_end_phase": Range(0.0, 1.0, lo_open=True),
        "step_down_knee_release": Range(0.0, 1.0),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _finite("stance", self, "knee_rad")
        _non_negative("stance", self, "step_down_knee_rad_per_m", "step_down_knee_max_rad")
        _within("stance", self, "step_down_knee_end_phase", "(0, 1]")
        _within("stance", self, "step_down_knee_release", "[0, 1]")


@dataclass(frozen=True)
class StartConfig:
    """How a walk begins: the standing start pose (:func:`crane_dynamics.gait.standing_start`) and the
    timed start-up steps (``start``).

    Attributes:
        stance_knee_rad: stance-knee flexion of the standing start pose [rad].
        hip_ahead_m: hip ahead of the stance foot in the standing start pose [m].
        rear_foot_m: rear foot behind the stance foot in the standing start pose [m]. 0.06: with the
            hip above the stance foot and a 0.3 rad knee, a rear foot 0.1 m back is 0.6 mm short of the
            straight leg's reach, and a start-pose perturbation (``init_noise_rad``) puts it out of reach.
        steps: number of start-up steps with :class:`TimedGait` before the foothold gait [-].
        kp: joint stiffness (q1..q4) during the start-up steps [N m/rad] (those :class:`TimedGait` was
            tuned with, :func:`crane_dynamics.gait.default_walking_pd`).
        kd: joint damping during the start-up steps [N m s/rad].
    """

    stance_knee_rad: float = TIMED_START_POSE["stance_knee_rad"]
    hip_ahead_m: float = TIMED_START_POSE["hip_ahead_m"]
    rear_foot_m: float = 0.06
    steps: int = 2
    kp: tuple[float, float, float, float] = (150.0, 60.0, 150.0, 60.0)
    kd: tuple[float, float, float, float] = (8.0, 2.0, 8.0, 2.0)

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "stance_knee_rad": Range(-0.5, 1.7, why="rad; the knee's range is 0–100°"),
        "hip_ahead_m": Range(-0.2, 0.2, why="m"),
        "rear_foot_m": Range(0.0, 0.4, lo_open=True, why="m"),
        "steps": Range(0, 20, why="start-up steps"),
        "kp": Range(0.0, 2000.0, why="N m/rad"),
        "kd": Range(0.0, 200.0, why="N m s/rad; dt kd times the joint's mobility must stay below 1"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _finite("start", self, "stance_knee_rad", "hip_ahead_m")
        _positive("start", self, "rear_foot_m")
        if not isinstance(self.steps, int) or isinstance(self.steps, bool) or self.steps < 0:
            _fail("start", "steps", "an integer >= 0", self.steps)
        _gains("start", self, "kp", 4)
        _gains("start", self, "kd", 4)


@dataclass(frozen=True)
class JointControlConfig:
    """The joint controller of the foothold steps and what it tracks (``control``).

    Attributes:
        controller: joint controller, ``"pd"`` or ``"hf"``
            (:class:`~crane_dynamics.controllers.hf.HFController` with its documented fuzzy defaults and
            the gains below).
        stance_kp: stiffness (hip, knee) of the stance leg [N m/rad]. The gains are scheduled by support
            phase: two joint controllers, one per stance leg, each with the per-joint gains of its legs'
            roles.
        stance_kd: damping (hip, knee) of the stance leg [N m s/rad]. The stance knee carries the body:
            150 / 12 (the legacy 200 / 5 compressed and rebounded after every impact, f_z 234 N then
            13 N). ``dt kd`` times a joint's mobility must stay below 1 for the 1 kHz zero-order hold
            (see ``ik.feedforward_filter_s``).
        swing_kp: stiffness (hip, knee) of the swing leg [N m/rad].
        swing_kd: damping (hip, knee) of the swing leg [N m s/rad]; (8, 0.8), inside the zero-order
            hold's limit at the light swing knee.
        gravity_compensation: add the actuated rows of the gravity vector to the torque.
        transition_time_s: duration of the post-impact transition [s] (0: none). At the first tick of a
            foothold step the joints' offset from the reference, position δ and rate ε, is recorded and
            the reference is shifted by a cubic Hermite offset that starts at (δ, ε) and reaches (0, 0)
            at this time. The joint controller then starts each step with zero error instead of the
            impact's error step (which, with the stance-knee and swing-hip torques saturating, pulled
            the stance foot down with up to 10x body weight). Post-impact corrections of this kind are
            standard in phase-based walking control (HZD, Westervelt et al. 2007). Default 0.12 s;
            0 (off) in :func:`legacy_walker_config`.
    """

    controller: str = "pd"
    stance_kp: tuple[float, float] = (300.0, 150.0)
    stance_kd: tuple[float, float] = (10.0, 12.0)
    swing_kp: tuple[float, float] = (400.0, 80.0)
    swing_kd: tuple[float, float] = (8.0, 0.8)
    gravity_compensation: bool = True
    transition_time_s: float = 0.12

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "stance_kp": Range(0.0, 2000.0, why="N m/rad"),
        "stance_kd": Range(0.0, 200.0, why="N m s/rad"),
        "swing_kp": Range(0.0, 2000.0, why="N m/rad"),
        "swing_kd": Range(0.0, 200.0, why="N m s/rad"),
        "transition_time_s": Range(0.0, 1.0, why="s; a step lasts ≈ 0.5 s"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.controller not in JOINT_CONTROLLERS:
            _fail("control", "controller", f"one of {', '.join(JOINT_CONTROLLERS)}", self.controller)
        for name in ("stance_kp", "stance_kd", "swing_kp", "swing_kd"):
            _gains("control", self, name, 2)
        _non_negative("control", self, "transition_time_s")
        _flags("control", self, "gravity_compensation")


@dataclass(frozen=True)
class IKConfig:
    """The swing leg's inverse kinematics, position and velocity (``ik``).

    Attributes:
        method: ``"qp-daqp"`` (default, exact box QP through crane_ik), another crane_ik method name, or
            ``"closed-form"`` (:data:`IK_METHODS`).
        damping: λ of the QP / DLS methods [m/rad].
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
            lowers the ticks with a > 20 N m torque reversal from 34 % to 0.3 % (``metrics.json``
            ``torque_reversal_share``). Default 0.02; 0 (off) in :func:`legacy_walker_config`.
    """

    method: str = "qp-daqp"
    damping: float = 1e-4
    jacobian_damping: float = 1e-3
    feedforward_filter_s: float = 0.02

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "damping": Range(0.0, 1.0, lo_open=True, why="m/rad"),
        "jacobian_damping": Range(0.0, 1.0, why="m²"),
        "feedforward_filter_s": Range(0.0, 1.0, why="s"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.method not in IK_METHODS:
            _fail("ik", "method", f"one of {', '.join(IK_METHODS)}", self.method)
        _positive("ik", self, "damping")
        _non_negative("ik", self, "jacobian_damping", "feedforward_filter_s")


@dataclass(frozen=True)
class ContactConfig:
    """The contact-consistent torque filter (``contact``;
    :mod:`crane_dynamics.controllers.contact_filter`): the closest torque (joint controller + gravity
    compensation) that keeps the stance foot pushing, inside the friction cone, and the joints under
    their velocity limits.

    Attributes:
        filter: pass the torque through the filter. Default on; off in :func:`legacy_walker_config`.
            With the legacy references it must change the command in ≈ 25 % of the ticks and the walks
            then fail; with the default ones in 0.04–2.5 % (``metrics.json`` ``contact_filter``).
        min_normal_force_n: the filter's normal-force floor [N].
        friction_mu: the filter's friction coefficient [-] (below the simulator's 0.8).
        speed_fraction: fraction of the URDF velocity limits the filter allows [-].
        acceleration_weighted: the filter keeps the joint accelerations of the command as far as it can
            (objective ‖q̈(τ) − q̈(τ_c)‖²) instead of the torques (‖τ − τ_c‖²).
    """

    filter: bool = True
    min_normal_force_n: float = 5.0
    friction_mu: float = 0.7
    speed_fraction: float = 0.9
    acceleration_weighted: bool = True

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "min_normal_force_n": Range(0.0, 200.0, why="N; the robot weighs ≈ 81 N"),
        "friction_mu": Range(0.0, 2.0, lo_open=True),
        "speed_fraction": Range(0.0, 1.0, lo_open=True, why="of the URDF velocity limits"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        _flags("contact", self, "filter", "acceleration_weighted")
        _finite("contact", self, "min_normal_force_n", "friction_mu", "speed_fraction")
        try:  # validates the filter's margins even while the filter is off
            self.filter_config()
        except ValueError as err:
            raise ValueError(f"walker config: contact.{err}") from None

    def filter_config(self) -> ContactFilterConfig:
        """The margins as the filter's own config."""
        return ContactFilterConfig(
            self.min_normal_force_n, self.friction_mu, self.speed_fraction, self.acceleration_weighted
        )


#: The groups of :class:`WalkerConfig`, by field name.
GROUPS: dict[str, type] = {
    "speed": SpeedConfig,
    "lean": LeanConfig,
    "footholds": FootholdConfig,
    "touchdown": TouchdownConfig,
    "swing": SwingConfig,
    "stance": StanceConfig,
    "start": StartConfig,
    "control": JointControlConfig,
    "ik": IKConfig,
    "contact": ContactConfig,
}


@dataclass(frozen=True)
class WalkerConfig:
    """Gait parameters of :class:`~crane_rl.walking.walker.FootholdGait`, grouped by concern (SI units,
    angles in the code convention). Defaults were chosen on the simulator (seeded runs of every terrain
    of the paper, PD and HF) and are explained per field in each group.

    Attributes:
        speed: the walking speed (:class:`SpeedConfig`).
        lean: the torso lean (:class:`LeanConfig`).
        footholds: where the feet go (:class:`FootholdConfig`).
        touchdown: the planned touchdown hip position (:class:`TouchdownConfig`).
        swing: the swing foot's path (:class:`SwingConfig`).
        stance: the stance knee (:class:`StanceConfig`).
        start: the standing start and the timed start-up steps (:class:`StartConfig`).
        control: the joint controller (:class:`JointControlConfig`).
        ik: the swing leg's IK and velocity feedforward (:class:`IKConfig`).
        contact: the contact-consistent torque filter (:class:`ContactConfig`).
    """

    speed: SpeedConfig = field(default_factory=SpeedConfig)
    lean: LeanConfig = field(default_factory=LeanConfig)
    footholds: FootholdConfig = field(default_factory=FootholdConfig)
    touchdown: TouchdownConfig = field(default_factory=TouchdownConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    stance: StanceConfig = field(default_factory=StanceConfig)
    start: StartConfig = field(default_factory=StartConfig)
    control: JointControlConfig = field(default_factory=JointControlConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)

    #: The flat names of the configuration before it was grouped (results version <= 6), and their
    #: paths: an old name in ``--set`` or ``with_overrides`` is answered with its path, and
    #: :meth:`from_dict` reads an old flat dict.
    RENAMED_SETTINGS: ClassVar[dict[str, str]] = {
        "speed_mps": "speed.desired_mps",
        "step_time_s": "speed.step_time_s",
        "min_speed_mps": "speed.min_mps",
        "max_speed_mps": "speed.max_mps",
        "flat_step_length_m": "footholds.flat_step_length_m",
        "max_step_ratio": "footholds.max_step_ratio",
        "foothold_tolerance_m": "footholds.tolerance_m",
        "lean_ref_rad": "lean.ref_rad",
        "lean_ref_step_m": "lean.ref_step_m",
        "lean_per_step_rad_per_m": "lean.per_step_rad_per_m",
        "lean_gain_rad_per_mps": "lean.gain_rad_per_mps",
        "lean_min_rad": "lean.min_rad",
        "lean_max_rad": "lean.max_rad",
        "stance_knee_rad": "stance.knee_rad",
        "step_down_knee_rad_per_m": "stance.step_down_knee_rad_per_m",
        "step_down_knee_max_rad": "stance.step_down_knee_max_rad",
        "step_down_knee_end_phase": "stance.step_down_knee_end_phase",
        "step_down_knee_release": "stance.step_down_knee_release",
        "clearance_m": "swing.clearance_m",
        "xfrac": "swing.xfrac",
        "apex_phase": "swing.apex_phase",
        "lift_time_s": "swing.lift_time_s",
        "lift_phase": "swing.lift_phase",
        "descent_m_per_phase": "swing.descent_m_per_phase",
        "smooth_swing": "swing.smooth",
        "max_reach_fraction": "swing.max_reach_fraction",
        "touchdown_hip_offset_m": "touchdown.hip_offset_m",
        "touchdown_leg_fraction": "touchdown.leg_fraction",
        "touchdown_speed_gain_s": "touchdown.speed_gain_s",
        "touchdown_offset_max_m": "touchdown.offset_max_m",
        "min_hip_travel_m": "touchdown.min_hip_travel_m",
        "start_stance_knee_rad": "start.stance_knee_rad",
        "start_hip_ahead_m": "start.hip_ahead_m",
        "start_rear_foot_m": "start.rear_foot_m",
        "startup_steps": "start.steps",
        "startup_kp": "start.kp",
        "startup_kd": "start.kd",
        "controller": "control.controller",
        "stance_kp": "control.stance_kp",
        "stance_kd": "control.stance_kd",
        "swing_kp": "control.swing_kp",
        "swing_kd": "control.swing_kd",
        "gravity_compensation": "control.gravity_compensation",
        "transition_time_s": "control.transition_time_s",
        "ik_method": "ik.method",
        "ik_damping": "ik.damping",
        "jacobian_damping": "ik.jacobian_damping",
        "feedforward_filter_s": "ik.feedforward_filter_s",
        "contact_filter": "contact.filter",
        "contact_min_normal_force_n": "contact.min_normal_force_n",
        "contact_friction_mu": "contact.friction_mu",
        "contact_speed_fraction": "contact.speed_fraction",
        "contact_acceleration_weighted": "contact.acceleration_weighted",
    }

    def __post_init__(self) -> None:
        for name, cls in GROUPS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(
                    f"walker config: {name} must be a {cls.__name__}, got {type(value).__name__} "
                    "(set single fields with with_overrides({'" + name + ".FIELD': value}))"
                )

    def with_overrides(self, overrides: Mapping[str, Any]) -> WalkerConfig:
        """A copy with settings replaced by dotted path, e.g. ``{"swing.clearance_m": 0.07,
        "control.controller": "hf"}`` (each group validates its new values).

        Raises:
            ValueError: an unknown path (the message names the valid ones) or a rejected value.
        """
        return replace_paths(self, overrides)

    def as_dict(self) -> dict:
        """The configuration as plain JSON-able values, one dict per group."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> WalkerConfig:
        """The configuration from :meth:`as_dict`'s form (e.g. ``metrics.json``'s ``spec.walker``), or
        from the flat dict of the results before the groups (:attr:`RENAMED_SETTINGS`).

        Raises:
            ValueError: an unknown group or field (named), or a rejected value.
        """
        if isinstance(data, Mapping) and data and not set(data) & set(GROUPS):
            unknown = sorted(set(data) - set(cls.RENAMED_SETTINGS))
            if unknown:
                raise ValueError(f"walker config: unknown flat setting(s) {', '.join(unknown)}")
            grouped: dict[str, dict[str, Any]] = {}
            for name, value in data.items():
                group, leaf = cls.RENAMED_SETTINGS[name].split(".")
                grouped.setdefault(group, {})[leaf] = value
            data = grouped
        return from_plain(cls, data)


def _no_keywords(preset: str, keywords: dict) -> None:
    if keywords:
        paths = {WalkerConfig.RENAMED_SETTINGS.get(k, k): v for k, v in keywords.items()}
        raise TypeError(f"{preset} takes its overrides as one dict of dotted paths, e.g. {preset}({paths!r})")


def default_walker_config(overrides: Mapping[str, Any] | None = None, **keywords: Any) -> WalkerConfig:
    """The default :class:`WalkerConfig` (a stance foot that only pushes) with dotted-path overrides
    (:meth:`WalkerConfig.with_overrides`)."""
    _no_keywords("default_walker_config", keywords)
    return WalkerConfig().with_overrides(overrides or {})


def legacy_walker_config(overrides: Mapping[str, Any] | None = None, **keywords: Any) -> WalkerConfig:
    """The walker every table was measured with before the ground force was checked (``docs/walker.md``,
    "Presets"), kept to reproduce those numbers: its stance foot pulls on the ground
    in every foothold walk (631–1840 samples with f_z < 0 per 20-step walk, down to −1010 N).

    What the defaults changed against it, each for a measured reason: damping inside the 1 kHz
    zero-order hold's stability limit (stance kd (10, 12), swing kd (8, 0.8) instead of (30, 5) and
    (30, 2.5): no 500 Hz chatter) and a softer stance knee (kp 150 instead of 200: the stiff knee bounced
    the body after each impact, f_z 234 N then 13 N); the hip velocity low-passed in the feedforward
    (20 ms); a 120 ms post-impact transition; a swing-foot path that starts from rest and runs into the
    final descent with a continuous velocity (``swing.smooth``: the old path's velocity step 3 ms before
    touchdown pulled with −260 N) and reaches the foothold's x at 85 % of the phase instead of 70 %; a
    lower hip (stance knee 0.3 rad instead of 0.15: the swing leg reached the foothold only with a
    straight knee at its speed limit); the acceleration-weighted contact filter (f_z ≥ 5 N,
    |f_x| ≤ 0.7 f_z, joints under 90 % of their speed limit); and the standing start of
    :data:`crane_dynamics.gait.TIMED_START_POSE` instead of a 0.5 rad stance knee with the hip 3 cm ahead
    (its extending knee launched the body and then unloaded the foot).
    """
    _no_keywords("legacy_walker_config", keywords)
    legacy = WalkerConfig().with_overrides(
        {
            "control.stance_kp": (400.0, 200.0),
            "control.stance_kd": (30.0, 5.0),
            "control.swing_kd": (30.0, 2.5),
            "control.transition_time_s": 0.0,
            "stance.knee_rad": 0.15,
            "ik.feedforward_filter_s": 0.0,
            "swing.smooth": False,
            "swing.xfrac": 0.7,
            "contact.filter": False,
            "contact.acceleration_weighted": False,
            "contact.friction_mu": 0.6,
            "contact.min_normal_force_n": 8.0,
            "start.stance_knee_rad": 0.5,
            "start.hip_ahead_m": 0.03,
            "start.rear_foot_m": 0.1,
        }
    )
    return legacy.with_overrides(overrides or {})


#: Named walker configurations: the default (contact-respecting) walker, and the legacy one whose stance
#: foot pulls on the ground (kept to reproduce the tables measured before the ground force was checked).
#: The names, in this order, are :data:`crane_rl.walking.choices.WALKER_PRESET_NAMES`.
WALKER_PRESETS: dict[str, Callable[..., WalkerConfig]] = dict(
    zip(WALKER_PRESET_NAMES, (default_walker_config, legacy_walker_config), strict=True)
)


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
    control = config.control
    kp, kd = np.empty(4), np.empty(4)
    hs, ks = LEG_JOINTS[stance]
    hw, kw = LEG_JOINTS[1 - stance]
    kp[[hs, ks]], kd[[hs, ks]] = control.stance_kp, control.stance_kd
    kp[[hw, kw]], kd[[hw, kw]] = control.swing_kp, control.swing_kd
    return kp, kd


def walker_pd(config: WalkerConfig, stance: int = 0) -> PDController:
    """The PD joint controller of the foothold steps with ``stance`` as support leg."""
    return make_joint_controller("pd", *stance_gains(config, stance))


__all__ = [
    "GROUPS",
    "IK_METHODS",
    "JOINT_CONTROLLERS",
    "WALKER_PRESETS",
    "ContactConfig",
    "FootholdConfig",
    "IKConfig",
    "JointControlConfig",
    "LeanConfig",
    "SpeedConfig",
    "StanceConfig",
    "StartConfig",
    "SwingConfig",
    "TouchdownConfig",
    "WalkerConfig",
    "default_walker_config",
    "legacy_walker_config",
    "make_joint_controller",
    "stance_gains",
    "walker_pd",
]
