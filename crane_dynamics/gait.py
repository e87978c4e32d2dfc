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
from crane_dynamics.kernels import control
from crane_dynamics.kernels.control import minimum_jerk  # noqa: F401 - part of this module's API
from crane_dynamics.simulator import HybridSimulator, HybridState

# Index of (hip, knee) of each leg in q1..q4.
LEG_JOINTS = ((0, 1), (2, 3))


@dataclass
class GaitConfig:
    """Gait parameters (angles in the code convention: the documentation's simulator page, "Conventions").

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


#: The joint controller's law, the references and the gravity compensation below are the kernels of
#: :mod:`crane_dynamics.kernels.control` run as plain Python; the fast backend compiles the same functions.
_JOINT_FROM_PINNED = tuple(m.tolist() for m in JOINT_FROM_PINNED_TORQUE)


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
        thigh, knee = control.timed_step_start(state.stance, state.joint_positions().tolist())
        self._swing_thigh_start, self._swing_knee_start = float(thigh), float(knee)

    def compiled(self, sim: HybridSimulator):
        """This gait's compiled form for the fast backend
        (:class:`~crane_dynamics.fast.timed.CompiledTimedGait`: the same kernels compiled by numba), or None
        when its joint controller has none (PD and HF have one) or the gait is a subclass (the compiled
        form mirrors this class's code only)."""
        from crane_dynamics.fast.timed import compile_timed_gait

        return compile_timed_gait(self, sim)

    def reference(self, state: HybridState, sim: HybridSimulator) -> tuple[np.ndarray, np.ndarray]:
        """Joint references ``(q_ref, v_ref)`` for q1..q4 [rad, rad/s]."""
        q_ref = [0.0] * 4
        v_ref = [0.0] * 4
        control.timed_reference(
            vars(self.config),
            state.stance,
            state.time_in_step_s,
            self._swing_thigh_start,
            self._swing_knee_start,
            state.joint_positions().tolist(),
            state.joint_velocities().tolist(),
            sim.hip_velocity_x(state),
            q_ref,
            v_ref,
        )
        q_ref, v_ref = np.array(q_ref), np.array(v_ref)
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
    g = pin.computeGeneralizedGravity(sim.pinned, sim.pinned_data, state.qp)
    tau = [0.0] * 4
    control.add_gravity_compensation(g.tolist(), _JOINT_FROM_PINNED[state.stance], tau)
    return np.array(tau)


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
