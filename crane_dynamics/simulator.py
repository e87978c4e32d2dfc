"""Hybrid simulator of CRANE: single support on the pinned chain, located touchdown, rigid impact, relabel.

Single support is the exact ODE ``M(qp) a + h(qp, vp) = tau_p`` of the stance-rooted chain, integrated by
``pin.aba`` with fixed-step RK4 (or semi-implicit Euler) and zero-order-hold torques at the control
rate. Touchdown is located by bisection on the step length to ~1e-15 s, not taken as the first sample
past it. At touchdown the floating model takes the rigid impact (:mod:`crane_dynamics.impact`), the legs
swap roles, and integration continues on the pinned chain rooted at the new stance foot.

Failures (falls, missed stones, toe scuffs, stair-riser or stone-edge hits, invalid impacts) end the
rollout and are reported in :class:`SimResult`; they are never raised. So do the violations of what the
pinned pivot cannot see by itself (:mod:`crane_dynamics.contact`): at every control period the ground force
on the stance foot is computed at both ends of the period (the state at its start and at its end, under the
torque held over it); a foot that would pull on the ground is a ``lift_off``, one outside the friction
cone a ``slip``, and a joint faster than its URDF velocity limit a ``joint_speed`` event.

:meth:`HybridSimulator.run` is :meth:`HybridSimulator.start` (a :class:`crane_dynamics.rollout.Rollout`,
the loop as named steps), one ``advance`` and ``finish``; ``advance(until_t_s)`` runs a rollout in pieces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np
import pinocchio as pin

# The option names live in a light module (the command line lists them); still importable from here.
from crane_dynamics.choices import BACKENDS, CONTACT_MODELS, INTEGRATORS, PHYSICS_CHECKS
from crane_dynamics.config_paths import Range, check_ranges
from crane_dynamics.contact import stance_force, stance_force_from_acceleration
from crane_dynamics.coordinates import (
    RELABEL_INV,
    TORQUE_MAP,
    floating_from_pinned,
    hip_from_pinned,
    pinned_from_floating,
    swing_foot_from_pinned,
)
from crane_dynamics.events import SUCCESSFUL_ENDS, EventKind
from crane_dynamics.exceptions import StateError
from crane_dynamics.impact import ImpactResult
from crane_dynamics.kernels.control import hip_velocity_x
from crane_dynamics.model import CraneModel
from crane_dynamics.terrain import Terrain


@dataclass
class SimConfig:
    """Simulator settings.

    Attributes:
        control_dt_s: control period [s]; torques are held constant over it (1 kHz default).
        substeps: integration steps per control period.
        integrator: ``"rk4"`` or ``"semi-implicit-euler"``.
        friction_mu: Coulomb friction coefficient for the impact slip check.
        max_time_s: simulated time limit [s].
        arm_height_m: the swing foot must rise this far above the terrain before a touchdown counts.
        min_hip_height_m: hip height above the stance foot below which the robot has fallen [m].
        max_pitch_rad: torso pitch magnitude beyond which the robot has fallen [rad].
        miss_depth_m: a swing foot this far below the lowest support, over a gap, has missed [m].
        scuff_depth_m: penetration of a not-yet-lifted swing foot that counts as a toe scuff [m].
        stop_on_invalid_impact: end the rollout on slip / pulling impulse / no lift-off.
        enforce_torque_limits: clip commanded torques to the URDF effort limits.
        physics_checks: ``"stop"`` (default) ends the rollout with a ``lift_off`` or ``slip`` event when
            the stance foot's ground force leaves ``f_z >= min_normal_force_n``, ``|f_x| <= friction_mu
            f_z`` (checked at both ends of every control period), and with a ``joint_speed`` event when
            a joint is faster than its URDF velocity limit (every sample, impacts included).
            ``"record"`` computes and records the same force (``SimResult.grf``) without stopping: the
            pinned foot then acts as a glued pivot, and the metrics count the violating samples.
        min_normal_force_n: smallest normal force the stance foot may carry [N] (0: it may not pull).
        contact_model: ``"frictional"`` (default): the feet are frictional point contacts whose modes
            change as the forces ask (:mod:`crane_dynamics.contact_modes`): single support with the
            stance foot sticking is the pinned ODE above; both feet sticking is RK4 on the floating
            model's constrained dynamics; a sliding, lifting or re-landing foot runs a frictional
            time-stepper (Pinocchio's ADMM contact solver, steps of ``free_step_s``); an impact the
            rigid single-foot model cannot take (a pulling, slipping impulse, a trailing foot that does
            not lift) is a frictional impulse over both feet. A run ends only by a fall; a joint over its
            speed limit is counted by the metrics (``physical``), not stopped. ``"pinned"``: the paper's
            model, where ``physics_checks`` decides what a force outside the cone or a joint over its
            speed limit does and an invalid impact ends the run (``stop_on_invalid_impact``).
        free_step_s: time step of the frictional time-stepper [s] (at most ``control_dt_s``; the period
            is split into ``round(control_dt_s / free_step_s)`` equal steps).
        backend: ``"reference"`` runs every control period in Python on ``pin.aba``; ``"fast"`` runs
            the quiet periods of a controller that has a compiled form (``controller.compiled(sim)``: the
            timed gait, the foothold walker with PD / HF, HFCDDPG and HFCDDPG-CL) compiled (numba-compiled
            copies of the kernels their Python runs) on dynamics generated from the same Pinocchio model
            (:mod:`crane_dynamics.fast`), and hands every period where a guard could fire (touchdown,
            force, speed, fall, time limit, an IK probe, a contact-filter command on a row's tolerance) to
            the Python loop, which decides (the same results to 1e-9). A controller without a compiled
            form runs the Python loop on either backend.
    """

    control_dt_s: float = 1e-3
    substeps: int = 1
    integrator: str = "rk4"
    friction_mu: float = 0.8
    max_time_s: float = 60.0
    arm_height_m: float = 0.005
    min_hip_height_m: float = 0.35
    max_pitch_rad: float = 1.2
    miss_depth_m: float = 0.05
    scuff_depth_m: float = 1e-4
    stop_on_invalid_impact: bool = True
    enforce_torque_limits: bool = True
    physics_checks: str = "stop"
    min_normal_force_n: float = 0.0
    contact_model: str = "frictional"
    free_step_s: float = 2.5e-4
    backend: str = "fast"

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "control_dt_s": Range(1e-5, 0.02, why="s; 10 µs to 20 ms, the rates of real joint controllers"),
        "substeps": Range(
            1,
            20,
            why="integration steps per control period; RK4's energy error over 3 steps is already 5e-9 J "
            "at 4, and more than 20 would only add cost",
        ),
        "friction_mu": Range(0.0, 2.0, why="Coulomb coefficient; rubber on concrete is ≈ 1"),
        "max_time_s": Range(
            0.0,
            3600.0,
            lo_open=True,
            why="s of simulated time; above the longest walk (2 s × 1000 steps + 5 s), and every "
            "sample is recorded in memory",
        ),
        "arm_height_m": Range(0.0, 0.05, why="m; the swing apex is a few cm"),
        "min_hip_height_m": Range(
            -10.0, 1.0, off=-math.inf, why="m; the straight leg is 0.7 m; < 0 turns the check off"
        ),
        "max_pitch_rad": Range(0.0, math.pi, lo_open=True, off=math.inf, why="rad"),
        "miss_depth_m": Range(0.0, 0.5, lo_open=True, why="m"),
        "scuff_depth_m": Range(0.0, 0.01, why="m"),
        "min_normal_force_n": Range(0.0, 200.0, why="N; the robot weighs ≈ 81 N"),
        "free_step_s": Range(
            1e-5,
            0.02,
            why="s; the frictional time-stepper's step, at most control_dt_s (first order: 0.25 ms keeps "
            "a slide's mode sequence and is within 1e-3 rad of a 1/32 ms step)",
        ),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; valid: {', '.join(BACKENDS)}")
        if not (math.isfinite(self.control_dt_s) and self.control_dt_s > 0):
            raise ValueError(f"control_dt_s must be > 0, got {self.control_dt_s}")
        if self.substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {self.substeps}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {self.integrator!r}; valid: {', '.join(INTEGRATORS)}")
        if self.physics_checks not in PHYSICS_CHECKS:
            raise ValueError(
                f"unknown physics_checks {self.physics_checks!r}; valid: {', '.join(PHYSICS_CHECKS)}"
            )
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(
                f"unknown contact_model {self.contact_model!r}; valid: {', '.join(CONTACT_MODELS)}"
            )
        if not (math.isfinite(self.free_step_s) and 0 < self.free_step_s <= self.control_dt_s):
            raise ValueError(
                f"free_step_s must be in (0, control_dt_s = {self.control_dt_s:g}] [s], "
                f"got {self.free_step_s}"
            )
        if not (math.isfinite(self.friction_mu) and self.friction_mu >= 0):
            raise ValueError(f"friction_mu must be a finite number >= 0, got {self.friction_mu}")
        if not (math.isfinite(self.min_normal_force_n) and self.min_normal_force_n >= 0):
            raise ValueError(
                f"min_normal_force_n must be a finite number >= 0 [N], got {self.min_normal_force_n}"
            )
        if not (math.isfinite(self.max_time_s) and self.max_time_s > 0):
            raise ValueError(f"max_time_s must be a finite number > 0 [s], got {self.max_time_s}")


@dataclass
class HybridState:
    """State of the hybrid system.

    Attributes:
        qp, vp: pinned coordinates and velocities (5,).
        stance: 0 left, 1 right.
        stance_foot_xz: stance foot position [m].
        t_s: time [s].
        step_start_s: time of the last touchdown (or the start) [s].
        step_index: number of touchdowns so far.
    """

    qp: np.ndarray
    vp: np.ndarray
    stance: int
    stance_foot_xz: np.ndarray
    t_s: float = 0.0
    step_start_s: float = 0.0
    step_index: int = 0

    @property
    def time_in_step_s(self) -> float:
        return self.t_s - self.step_start_s

    def joint_positions(self) -> np.ndarray:
        """``(pitch, q1, q2, q3, q4)`` [rad]."""
        return RELABEL_INV[self.stance] @ self.qp

    def joint_velocities(self) -> np.ndarray:
        """``(pitch rate, dq1..dq4)`` [rad/s]."""
        return RELABEL_INV[self.stance] @ self.vp

    def copy(self) -> HybridState:
        return HybridState(
            self.qp.copy(),
            self.vp.copy(),
            self.stance,
            self.stance_foot_xz.copy(),
            self.t_s,
            self.step_start_s,
            self.step_index,
        )


class GaitController(Protocol):
    """What the simulator asks of a walking controller."""

    def reset(self, state: HybridState, sim: HybridSimulator) -> None:
        """Called once before the rollout."""

    def on_touchdown(self, state: HybridState, sim: HybridSimulator) -> None:
        """Called after each impact, with the post-impact state (legs already swapped)."""

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        """Joint torques (4,) [N m] for q1..q4, held over the next control period."""


@dataclass
class Event:
    """Something that happened: ``kind`` is an :class:`~crane_dynamics.events.EventKind` (a string:
    ``touchdown``, ``fall``, ``missed_stone``, ``toe_scuff``, ``riser_hit``, ``edge_hit``,
    ``invalid_impact``, ``lift_off``, ``slip``, ``joint_speed``, ``non_finite``, ``time_limit``). Contact
    events carry the force in ``force_xz_n`` [N]."""

    kind: str
    t_s: float
    x_m: float
    detail: str = ""
    force_xz_n: tuple[float, float] | None = None


@dataclass
class ImpactRecord:
    """One touchdown: where and how it happened."""

    t_s: float
    sample_index: int  # index of the first post-impact sample
    foot_xz: np.ndarray
    terrain_height_m: float
    new_stance: int
    result: ImpactResult


@dataclass
class SimResult:
    """A rollout: the sampled trajectory, impacts and events.

    Samples are taken after every control period; at an impact two samples share the same time, the
    pre-impact one and the post-impact one (``ImpactRecord.sample_index``).

    ``tau[i]`` is the joint torque held over the control period ending at ``t[i]``, ``(t[i-1], t[i]]``;
    sample 0 and post-impact samples end no period and carry zeros. ``grf[i]`` is the ground force
    ``(f_x, f_z)`` [N] on the stance foot at sample ``i`` under the torque applied from ``t[i]`` on
    (``tau[i+1]``); for a pre-impact sample and the last sample, under ``tau[i]``. ``grf_end[i]`` is the
    force at sample ``i`` under the torque held over the period that ends there (``tau[i]``): the end of
    that period, NaN for samples that end no period; with ``physics_checks="record"`` it is computed for
    every period (the metrics count a violation at either end), with ``"stop"`` it is left to the checks
    that stop the rollout and is None.

    Per foot (index 0 left, 1 right): ``contact_mode[i, k]`` is the foot's mode over the period that
    starts at sample ``i`` (0 air, 1 stick, 2 slide: :data:`crane_dynamics.contact_modes.MODE_NAMES`) and
    ``foot_force[i, k]`` its ground force ``(f_x, f_z)`` [N] there (with ``grf``'s alignment; over a
    time-stepper period, the period's mean force); ``stance_foot_v[i]`` is the stance foot's velocity
    [m/s] (zero unless it slides or is in the air; :meth:`floating` adds it to the hip velocity);
    ``support[i]`` says how the period that starts at sample ``i`` was integrated (0 single support on the
    pinned ODE, 1 double support, 2 the frictional time-stepper: ``crane_dynamics.rollout.SUPPORT_CODES``).
    The modes of a time-stepper period are those at its end.
    """

    t: np.ndarray
    qp: np.ndarray
    vp: np.ndarray
    stance: np.ndarray
    stance_foot_xz: np.ndarray
    tau: np.ndarray
    grf: np.ndarray
    impacts: list[ImpactRecord]
    events: list[Event]
    termination: str
    wall_time_s: float
    crane: CraneModel = field(repr=False)
    friction_mu: float = 0.8
    grf_end: np.ndarray | None = None
    contact_mode: np.ndarray | None = None
    foot_force: np.ndarray | None = None
    stance_foot_v: np.ndarray | None = None
    support: np.ndarray | None = None

    @property
    def fell(self) -> bool:
        return self.termination not in SUCCESSFUL_ENDS

    @property
    def steps(self) -> int:
        return len(self.impacts)

    def floating(self) -> tuple[np.ndarray, np.ndarray]:
        """Floating-base ``q``, ``v`` of every sample, shape (N, 7) each."""
        q, v = floating_from_pinned(self.qp, self.vp, self.stance, self.stance_foot_xz, self.crane.params)
        if self.stance_foot_v is not None:
            v = v.copy()
            v[:, :2] += self.stance_foot_v
        return q, v

    @property
    def impact_index(self) -> np.ndarray:
        return np.array([imp.sample_index for imp in self.impacts], dtype=int)


class HybridSimulator:
    """Integrates single support, locates touchdowns, applies impacts and relabels the legs.

    Args:
        crane: loaded model (floating + pinned + parameters).
        terrain: the ground.
        config: simulator settings.
    """

    def __init__(self, crane: CraneModel, terrain: Terrain, config: SimConfig | None = None):
        self.crane = crane
        self.terrain = terrain
        self.config = config or SimConfig()
        self.params = crane.params
        self.pinned = crane.pinned
        self.pinned_data = crane.pinned.createData()
        self.floating_data = crane.floating.createData()
        self.impact_data = crane.floating.createData()
        self.torque_limits_nm = np.asarray(self.params.effort_limits_nm, dtype=float)
        self._h = self.config.control_dt_s / self.config.substeps
        self._ls, self._lt = self.params.shank.length_m, self.params.thigh.length_m
        self._tau_max = self.torque_limits_nm
        self._tau_min = -self.torque_limits_nm
        self._speed_limits = np.asarray(self.params.velocity_limits_radps, dtype=float)
        self._mass_kg = float(self.params.total_mass_kg)
        self.contact_data = crane.pinned.createData()

    @property
    def thigh_length_m(self) -> float:
        """Thigh length [m] (hip to knee)."""
        return self._lt

    @property
    def shank_length_m(self) -> float:
        """Shank length [m] (knee to foot)."""
        return self._ls

    def stance_force(self, qp: np.ndarray, vp: np.ndarray, tau: np.ndarray, stance: int) -> np.ndarray:
        """Ground force ``(f_x, f_z)`` [N] on the stance foot under joint torques ``tau`` (q1..q4) [N m]."""
        return self._pinned_force(qp, vp, TORQUE_MAP[stance] @ tau)

    def _pinned_force(self, qp: np.ndarray, vp: np.ndarray, tau_p: np.ndarray) -> np.ndarray:
        return stance_force(self.pinned, self.contact_data, qp, vp, tau_p, self._mass_kg)

    def end_of_period_forces(
        self, t: np.ndarray, qp: np.ndarray, vp: np.ndarray, stance: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """Ground force ``(f_x, f_z)`` [N] on the stance foot at the end of every control period, under
        the joint torque ``tau[i]`` [N m] held over it, from recorded samples (N, 2); NaN for the samples
        that end no period (sample 0 and post-impact samples, which share the time of the sample before).
        """
        forces = np.full((t.size, 2), np.nan)
        for i in np.flatnonzero(np.diff(t) > 0) + 1:
            forces[i] = self._pinned_force(qp[i], vp[i], TORQUE_MAP[int(stance[i])] @ tau[i])
        return forces

    def _acceleration_and_force(self, qp, vp, tau_p) -> tuple[np.ndarray, np.ndarray]:
        """Pinned accelerations and the stance foot's ground force under ``tau_p``."""
        ap = pin.aba(self.pinned, self.pinned_data, qp, vp, tau_p)
        return ap, stance_force_from_acceleration(self.pinned, self.contact_data, qp, vp, ap, self._mass_kg)

    # -- continuous dynamics --------------------------------------------------------------------
    def acceleration(self, qp: np.ndarray, vp: np.ndarray, tau_p: np.ndarray) -> np.ndarray:
        """Pinned joint accelerations from ABA."""
        return pin.aba(self.pinned, self.pinned_data, qp, vp, tau_p)

    def integrate(
        self,
        qp: np.ndarray,
        vp: np.ndarray,
        tau_p: np.ndarray,
        duration_s: float,
        ap_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate single support for ``duration_s`` with constant pinned torques ``tau_p``.

        ``ap_start``: the accelerations at ``(qp, vp)`` under ``tau_p`` if already known (``pin.aba``),
        so the first step does not compute them again.
        """
        n = max(1, int(math.ceil(duration_s / self._h - 1e-9)))
        h = duration_s / n
        step = self._rk4 if self.config.integrator == "rk4" else self._symplectic_euler
        for _ in range(n):
            qp, vp = step(qp, vp, tau_p, h, ap_start)
            ap_start = None
        return qp, vp

    def _rk4(self, q, v, tau, h, a1=None):
        aba, model, data = pin.aba, self.pinned, self.pinned_data
        if a1 is None:
            a1 = aba(model, data, q, v, tau)
        hh = 0.5 * h
        v2 = v + hh * a1
        a2 = aba(model, data, q + hh * v, v2, tau)
        v3 = v + hh * a2
        a3 = aba(model, data, q + hh * v2, v3, tau)
        v4 = v + h * a3
        a4 = aba(model, data, q + h * v3, v4, tau)
        h6 = h / 6.0
        return q + h6 * (v + 2.0 * (v2 + v3) + v4), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)

    def _symplectic_euler(self, q, v, tau, h, a=None):
        v_next = v + h * (pin.aba(self.pinned, self.pinned_data, q, v, tau) if a is None else a)
        return q + h * v_next, v_next

    # -- geometry -----------------------------------------------------------------------------------
    def swing_foot_xz(self, state: HybridState) -> np.ndarray:
        return swing_foot_from_pinned(state.qp, state.stance_foot_xz, self.params)

    def hip_xz(self, state: HybridState) -> tuple[np.ndarray, np.ndarray]:
        """Hip position [m] and velocity [m/s]."""
        return hip_from_pinned(state.qp, state.vp, state.stance_foot_xz, self.params)

    def hip_velocity_x(self, state: HybridState) -> float:
        """Forward hip velocity [m/s] (scalar fast path of :meth:`hip_xz`)."""
        return hip_velocity_x(self._ls, self._lt, state.qp, state.vp)

    def knee_positions(self, qp: np.ndarray, foot_xz: np.ndarray) -> tuple[tuple, tuple, tuple]:
        """Stance knee, hip and swing knee positions ``(x, z)`` [m] (scalar fast path)."""
        ls, lt = self._ls, self._lt
        a, b = qp[0], qp[0] + qp[1]
        phi = b + qp[2] + qp[3]
        kx, kz = foot_xz[0] + ls * math.sin(a), foot_xz[1] + ls * math.cos(a)
        hx, hz = kx + lt * math.sin(b), kz + lt * math.cos(b)
        return (kx, kz), (hx, hz), (hx - lt * math.sin(phi), hz - lt * math.cos(phi))

    def floating_state(self, state: HybridState) -> tuple[np.ndarray, np.ndarray]:
        return floating_from_pinned(state.qp, state.vp, state.stance, state.stance_foot_xz, self.params)

    def mechanical_energy(self, state: HybridState) -> float:
        """Kinetic + potential energy [J] with z = 0 as the potential's zero."""
        q, v = self.floating_state(state)
        return float(pin.computeMechanicalEnergy(self.crane.floating, self.floating_data, q, v))

    # -- state construction -----------------------------------------------------------------------
    def state_from_floating(self, q: np.ndarray, v: np.ndarray, stance: int, t_s: float = 0.0) -> HybridState:
        """Hybrid state from floating coordinates; the stance foot is taken where the model puts it.

        ``v`` is projected so that the stance foot is at rest (its velocity rows are dropped).

        Raises:
            StateError: wrong shapes or non-finite values.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (7,) or v.shape != (7,):
            raise StateError(f"floating q and v must have shape (7,), got {q.shape} and {v.shape}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise StateError("floating state contains NaN or inf")
        model, data = self.crane.floating, self.floating_data
        pin.framesForwardKinematics(model, data, q)
        foot = np.array(data.oMf[model.getFrameId(("left_foot", "right_foot")[stance])].translation[[0, 2]])
        qp, vp = pinned_from_floating(q, v, stance)
        return HybridState(qp, vp, stance, foot, t_s, t_s, 0)

    # -- rollout ------------------------------------------------------------------------------------
    def clearance(self, qp: np.ndarray, foot_xz: np.ndarray) -> tuple[float, np.ndarray]:
        """Swing-foot height above the terrain under it [m] (+inf over a gap) and its position."""
        swing = swing_foot_from_pinned(qp, foot_xz, self.params)
        return float(swing[1]) - self.terrain.height(float(swing[0])), swing

    def _locate_touchdown(self, state: HybridState, tau_p: np.ndarray, dt: float, ap_start=None):
        """Bisection on the step length: the smallest h in (0, dt] with clearance <= 0."""
        lo, hi = 0.0, dt
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            qp, vp = self.integrate(state.qp, state.vp, tau_p, mid, ap_start)
            if self.clearance(qp, state.stance_foot_xz)[0] > 0.0:
                lo = mid
            else:
                hi = mid
        qp, vp = self.integrate(state.qp, state.vp, tau_p, hi, ap_start)
        return hi, qp, vp

    def start(
        self,
        controller: GaitController,
        initial: HybridState,
        n_steps: int | None = None,
        progress: bool = False,
    ):
        """A :class:`~crane_dynamics.rollout.Rollout` of ``controller`` from ``initial``, not yet advanced:
        ``advance(until_t_s)`` runs it in pieces (a learner can act between two calls), ``finish()``
        returns the :class:`SimResult`.

        Args:
            controller: the walking controller (reset here).
            initial: start state (not modified).
            n_steps: touchdowns to simulate (None: until the time limit).
            progress: show a tqdm bar over steps.

        Raises:
            StateError: a non-finite or off-shape start, a stance other than 0 / 1, a bad ``n_steps``.
        """
        if not (np.all(np.isfinite(initial.qp)) and np.all(np.isfinite(initial.vp))):
            raise StateError("initial state contains NaN or inf")
        if np.shape(initial.qp) != (5,) or np.shape(initial.vp) != (5,):
            raise StateError(
                f"initial qp and vp must have shape (5,), got {np.shape(initial.qp)}, {np.shape(initial.vp)}"
            )
        if initial.stance not in (0, 1):
            raise StateError(f"initial stance must be 0 (left) or 1 (right), got {initial.stance!r}")
        foot = np.asarray(initial.stance_foot_xz, dtype=float)
        if foot.shape != (2,) or not np.all(np.isfinite(foot)):
            raise StateError(
                f"initial stance_foot_xz must be two finite numbers [m], got {initial.stance_foot_xz!r}"
            )
        if n_steps is not None and (
            isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1
        ):
            raise StateError(f"n_steps must be a positive integer or None, got {n_steps!r}")
        from crane_dynamics.rollout import Rollout

        return Rollout(self, controller, initial, n_steps, progress)

    def run(
        self,
        controller: GaitController,
        initial: HybridState,
        n_steps: int | None = None,
        progress: bool = False,
    ) -> SimResult:
        """Simulate until ``n_steps`` touchdowns, a failure, or ``config.max_time_s``: :meth:`start`, one
        :meth:`Rollout.advance <crane_dynamics.rollout.Rollout.advance>`, ``finish``.

        Args:
            controller: the walking controller.
            initial: start state (not modified).
            n_steps: touchdowns to simulate (None: until the time limit).
            progress: show a tqdm bar over steps.
        """
        rollout = self.start(controller, initial, n_steps, progress)
        rollout.advance()
        return rollout.finish()

    def _compiled_ticks(self, controller: GaitController):
        """The runner of ``controller``'s quiet periods on the fast backend when it has a compiled form
        (``compiled(sim)``, whose ``ticks(sim)`` is a :class:`~crane_dynamics.fast.timed.ChunkedTicks`: the
        timed gait's, the foothold walker's); else None.

        Without numba the rollout runs the reference loop (same results, slower) and says so once.
        """
        if self.config.backend != "fast":
            return None
        compiled = getattr(controller, "compiled", None)
        spec = compiled(self) if compiled is not None else None
        if spec is None:
            return None
        from crane_dynamics.fast.build import FastBackendError, warn_unavailable

        try:
            return spec.ticks(self)
        except FastBackendError as exc:
            warn_unavailable(exc)
            return None

    def check_failure(self, state: HybridState, swing_xz: np.ndarray) -> Event | None:
        """The fall ``state`` shows, if any, by the rollout's own criteria: the torso pitch past
        ``max_pitch_rad``, the hip less than ``min_hip_height_m`` above the stance foot, a knee below the
        terrain (``fall``), or the swing foot at ``swing_xz`` [m] ``miss_depth_m`` below the lowest
        support over a gap (``missed_stone``); None when none. For a host that steps the walker in
        another engine (:mod:`crane_rl.walking.mujoco_engine`)."""
        return self._check_failure(state, np.asarray(swing_xz, dtype=float), self.terrain.lowest_support_m)

    def _check_failure(self, state: HybridState, swing: np.ndarray, lowest: float) -> Event | None:
        cfg = self.config
        qp, foot = state.qp, state.stance_foot_xz
        pitch = qp[0] + qp[1] + qp[2]
        stance_knee, hip, swing_knee = self.knee_positions(qp, foot)
        if abs(pitch) > cfg.max_pitch_rad:
            return Event(EventKind.FALL, state.t_s, float(swing[0]), f"torso pitch {pitch:.3f} rad")
        if hip[1] - foot[1] < cfg.min_hip_height_m:
            return Event(
                EventKind.FALL,
                state.t_s,
                float(swing[0]),
                f"hip {hip[1] - foot[1]:.3f} m above the stance foot",
            )
        height = self.terrain.height
        for name, knee in (("stance", stance_knee), ("swing", swing_knee)):
            if knee[1] < height(knee[0]):
                return Event(EventKind.FALL, state.t_s, float(knee[0]), f"{name} knee on the ground")
        if not self.terrain.is_support(swing[0]) and swing[1] < lowest - cfg.miss_depth_m:
            return Event(EventKind.MISSED_STONE, state.t_s, float(swing[0]), "swing foot fell into a gap")
        return None


__all__ = [
    "Event",
    "GaitController",
    "HybridSimulator",
    "HybridState",
    "ImpactRecord",
    "PHYSICS_CHECKS",
    "SimConfig",
    "SimResult",
]
