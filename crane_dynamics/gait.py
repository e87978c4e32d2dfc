"""A baseline walking controller: time-parametrised joint references, reset at touchdown, tracked by a
joint-level controller (PD by default) with gravity compensation of the actuated joints.

Outputs controlled (the usual choice for a point-foot biped with a torso, cf. RABBIT):

* torso pitch held at a forward lean, through the stance hip;
* stance knee held at a small flexion;
* swing thigh *absolute* angle driven by a minimum-jerk curve from its lift-off value to a step angle
  in front of the body, corrected by a speed feedback (step further when too fast: Raibert-style);
* swing knee flexed mid-swing for clearance and nearly straight at touchdown.

The reference clock restarts at each touchdown; after ``step_time_s`` the references hold their final
values until the swing foot lands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from crane_dynamics.controllers.base import JointController
from crane_dynamics.controllers.pd import PDController
from crane_dynamics.coordinates import JOINT_FROM_PINNED_TORQUE, LEFT
from crane_dynamics.exceptions import StateError
from crane_dynamics.simulator import HybridSimulator, HybridState

# Index of (hip, knee) of each leg in q1..q4.
LEG_JOINTS = ((0, 1), (2, 3))


@dataclass
class GaitConfig:
    """Gait parameters (angles in the code convention, README "Conventions").

    Attributes:
        step_time_s: nominal single-support duration T [s].
        torso_lean_rad: torso pitch held during walking (forward positive) [rad].
        stance_knee_rad: stance-knee flexion [rad].
        step_angle_rad: swing-thigh absolute angle in front of vertical at the end of swing [rad].
        swing_knee_peak_rad: extra swing-knee flexion at mid-swing [rad].
        swing_knee_end_rad: swing-knee flexion at touchdown [rad].
        target_speed_mps: forward speed the placement feedback aims for [m/s].
        speed_gain_rad_per_mps: step-angle increase per m/s of excess hip speed [rad s/m].
        gravity_compensation: add the actuated rows of the pinned gravity vector.
    """

    step_time_s: float = 0.35
    torso_lean_rad: float = 0.25
    stance_knee_rad: float = 0.15
    step_angle_rad: float = 0.32
    swing_knee_peak_rad: float = 0.6
    swing_knee_end_rad: float = 0.1
    target_speed_mps: float = 0.8
    speed_gain_rad_per_mps: float = 0.15
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        if not (self.step_time_s > 0 and math.isfinite(self.step_time_s)):
            raise ValueError(f"step_time_s must be > 0, got {self.step_time_s}")
        for name in (
            "torso_lean_rad",
            "stance_knee_rad",
            "step_angle_rad",
            "swing_knee_peak_rad",
            "swing_knee_end_rad",
            "target_speed_mps",
            "speed_gain_rad_per_mps",
        ):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")


def default_gait_config(**overrides) -> GaitConfig:
    """The default gait, with keyword overrides."""
    return replace(GaitConfig(), **overrides)


def default_walking_pd() -> PDController:
    """PD gains for walking, per joint (q1..q4).

    Chosen from the effective inertias: about the hip ~0.27 kg m^2 (swing leg) to ~0.14 kg m^2 (torso),
    about the knee ~0.018 kg m^2 (shank). kp = 150 / 60 N m/rad and kd = 8 / 2 N m s/rad give natural
    frequencies of 23-58 rad/s with damping ratios 0.6-1 and keep ``dt kd / I`` well below 1 at 1 kHz
    (larger knee damping chatters with a zero-order hold).
    """
    return PDController(kp=np.array([150.0, 60.0, 150.0, 60.0]), kd=np.array([8.0, 2.0, 8.0, 2.0]))


def minimum_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk blend ``b(s) = 10 s^3 - 15 s^4 + 6 s^5`` on [0, 1] and its derivative db/ds."""
    if s >= 1.0:
        return 1.0, 0.0
    if s <= 0.0:
        return 0.0, 0.0
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - s) ** 2


@dataclass
class TimedGait:
    """Walking controller: references from :class:`GaitConfig`, tracked by ``joint_controller``."""

    config: GaitConfig = field(default_factory=GaitConfig)
    joint_controller: JointController = field(default_factory=lambda: default_walking_pd())

    def __post_init__(self) -> None:
        self._swing_thigh_start = 0.0
        self._swing_knee_start = 0.0
        self.last_reference: tuple[np.ndarray, np.ndarray] | None = None

    # -- GaitController protocol --------------------------------------------------------------------
    def reset(self, state: HybridState, sim: HybridSimulator) -> None:
        self.joint_controller.reset()
        self._start_step(state)

    def on_touchdown(self, state: HybridState, sim: HybridSimulator) -> None:
        self._start_step(state)

    def _start_step(self, state: HybridState) -> None:
        joints = state.joint_positions()
        hip_w, knee_w = LEG_JOINTS[1 - state.stance]
        self._swing_thigh_start = joints[0] + joints[1 + hip_w]
        self._swing_knee_start = joints[1 + knee_w]

    def compiled(self, sim: HybridSimulator):
        """This gait's compiled form for the fast backend
        (:class:`~crane_dynamics.fast.kernel.CompiledTimedGait`), or None when its joint controller has
        none (PD and HF have one) or the gait is a subclass (the C mirrors this class's code only)."""
        from crane_dynamics.fast.kernel import CompiledTimedGait, timed_gait_params

        params = timed_gait_params(self, sim)
        return None if params is None else CompiledTimedGait(self, params)

    def reference(self, state: HybridState, sim: HybridSimulator) -> tuple[np.ndarray, np.ndarray]:
        """Joint references ``(q_ref, v_ref)`` for q1..q4 [rad, rad/s]."""
        cfg = self.config
        joints = state.joint_positions()
        rates = state.joint_velocities()
        pitch, pitch_rate = joints[0], rates[0]
        hip_s, knee_s = LEG_JOINTS[state.stance]
        hip_w, knee_w = LEG_JOINTS[1 - state.stance]
        T = cfg.step_time_s
        s = state.time_in_step_s / T
        blend, dblend = minimum_jerk(s)
        hip_velocity_x = sim.hip_velocity_x(state)
        end_angle = -(
            cfg.step_angle_rad + cfg.speed_gain_rad_per_mps * (hip_velocity_x - cfg.target_speed_mps)
        )
        thigh_ref = self._swing_thigh_start + (end_angle - self._swing_thigh_start) * blend
        thigh_rate_ref = (end_angle - self._swing_thigh_start) * dblend / T
        if s < 1.0:
            bump = math.sin(math.pi * s) ** 2
            dbump = math.pi * math.sin(2 * math.pi * s)
        else:
            bump, dbump = 0.0, 0.0
        k0, k1 = self._swing_knee_start, cfg.swing_knee_end_rad
        knee_ref = k0 + (k1 - k0) * blend + cfg.swing_knee_peak_rad * bump
        knee_rate_ref = ((k1 - k0) * dblend + cfg.swing_knee_peak_rad * dbump) / T

        q_ref = np.empty(4)
        v_ref = np.empty(4)
        # Stance hip: holding the torso at the lean means hip_ref = hip + (pitch - lean).
        q_ref[hip_s] = joints[1 + hip_s] + (pitch - cfg.torso_lean_rad)
        v_ref[hip_s] = rates[1 + hip_s] + pitch_rate
        q_ref[knee_s] = cfg.stance_knee_rad
        v_ref[knee_s] = 0.0
        q_ref[hip_w] = thigh_ref - pitch
        v_ref[hip_w] = thigh_rate_ref - pitch_rate
        q_ref[knee_w] = knee_ref
        v_ref[knee_w] = knee_rate_ref
        self.last_reference = (q_ref, v_ref)
        return q_ref, v_ref

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        q_ref, v_ref = self.reference(state, sim)
        q = state.joint_positions()[1:]
        v = state.joint_velocities()[1:]
        tau = self.joint_controller.torque(q, v, q_ref, v_ref)
        if self.config.gravity_compensation:
            tau = tau + gravity_compensation(state, sim)
        return tau


def gravity_compensation(state: HybridState, sim: HybridSimulator) -> np.ndarray:
    """Joint torques q1..q4 [N m] cancelling gravity on the actuated rows of the pinned chain.

    The point-foot pivot is unactuated, so its row is dropped (gravity about the foot is not compensated).
    """
    g = pin.computeGeneralizedGravity(sim.pinned, sim.pinned_data, state.qp).copy()
    g[0] = 0.0
    return JOINT_FROM_PINNED_TORQUE[state.stance] @ g


#: Standing pose the timed gait starts from: with the stance knee at 0.3 rad and the hip above the stance
#: foot, the first torques neither launch the body (the default pose's 0.5 rad knee extending to the
#: gait's 0.15 rad pushed with 275 N, then the foot unloaded to 2 N and slipped at 45 ms) nor pull: on flat
#: ground its 20 steps keep f_z >= 55 N and inside the friction cone at every sample (tested).
TIMED_START_POSE = {"stance_knee_rad": 0.3, "hip_ahead_m": 0.0}


def timed_gait_start(sim: HybridSimulator) -> HybridState:
    """:func:`standing_start` in :data:`TIMED_START_POSE`, the start of the timed baseline gait."""
    return standing_start(sim, **TIMED_START_POSE)


def standing_start(
    sim: HybridSimulator,
    stance: int = LEFT,
    rear_foot_offset_m: float = 0.1,
    hip_ahead_m: float = 0.03,
    torso_lean_rad: float = 0.25,
    stance_knee_rad: float = 0.5,
) -> HybridState:
    """A standing start at rest: both feet on the ground, the rear foot ``rear_foot_offset_m`` behind
    the stance foot at x = 0, the hip ``hip_ahead_m`` ahead of the stance foot.

    Raises:
        StateError: the pose cannot be reached (offsets too large for the legs).
    """
    p = sim.params
    ls, lt = p.shank.length_m, p.thigh.length_m
    ground = sim.terrain.height(0.0)
    if not math.isfinite(ground):
        raise StateError("the stance foot at x = 0 is over a gap; move the terrain's start platform")

    def hip_x(shank_angle: float) -> float:
        return ls * math.sin(shank_angle) + lt * math.sin(shank_angle - stance_knee_rad)

    a = brentq(lambda ang: hip_x(ang) - hip_ahead_m, -1.0, 1.5)
    thigh_abs = a - stance_knee_rad
    hip = np.array([hip_x(a), ground + ls * math.cos(a) + lt * math.cos(thigh_abs)])
    rear = np.array([-rear_foot_offset_m, sim.terrain.height(-rear_foot_offset_m)])
    # Closed-form placement of the rear foot: law of cosines for the knee, then the thigh angle.
    d = hip - rear
    dist = float(np.hypot(*d))
    if dist >= ls + lt or dist <= abs(lt - ls):
        raise StateError(
            f"rear foot at {rear_foot_offset_m} m is out of reach (hip-foot distance {dist:.3f} m)"
        )
    knee = math.pi - math.acos((lt * lt + ls * ls - dist * dist) / (2 * lt * ls))
    # Foot = hip + lt*(-sin phi, -cos phi) + ls*(-sin(phi+knee), -cos(phi+knee)); solve for phi.
    phi = brentq(lambda ph: hip[0] - lt * math.sin(ph) - ls * math.sin(ph + knee) - rear[0], -1.0, 1.5)
    pitch = torso_lean_rad
    # Relative angles: hip = thigh_abs - pitch; knee = shank_abs - thigh_abs.
    joints = np.zeros(4)
    hs, ks = LEG_JOINTS[stance]
    hw, kw = LEG_JOINTS[1 - stance]
    joints[hs] = thigh_abs - pitch
    joints[ks] = a - thigh_abs
    joints[hw] = phi - pitch
    joints[kw] = knee
    q = np.concatenate([hip, [pitch], joints])
    state = sim.state_from_floating(q, np.zeros(7), stance)
    return state
