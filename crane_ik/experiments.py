"""The paper's §4.1 experiments as library functions (data first, plots separate).

(a) **Singularity** (Fig. 3–4): the swing-foot target moves on a straight line to the point where the
knee is straight (0, the singularity) and stays there; at 1 kHz one IK step per tick turns it into joint
references, ``q̇ = Δq / dt``. The direct inverse ``Δq = J⁻¹ e`` is compared with DLS (eq. 6).

(b) **Constraints** (Fig. 5–6): the target moves to a point whose only solution on the knee-flexion branch
has the knee (q4) beyond its 100° safety limit; every method tracks it the same way.

(c) **What Φ does**: the paper's Φ(q) (eq. 13–14) along the knee range, and iterating eq. 10 for several
gains k on the target of (b).

Plot functions take an ``ax`` and return its figure; nothing calls ``plt.show()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS, JointLimits
from crane_ik.kinematics import FootKinematics, crane_swing_foot_from_hip
from crane_ik.methods.base import IKMethod, StepStatus
from crane_ik.methods.phi import PaperPhiDampedLeastSquares, paper_phi_diagonal
from crane_ik.solve import COMPARED_METHODS, available_compared_methods, check_target, make_method

#: Control period of the experiments [s] (1 kHz).
CONTROL_PERIOD_S = 1e-3


@dataclass
class Tracking:
    """Joint references produced by one method while tracking a moving foot target.

    Attributes:
        method: method name.
        time_s: tick times [s], shape (N,).
        q_rad: joint references after each tick [rad], shape (N, n).
        qdot_radps: ``Δq / dt`` [rad/s], shape (N, n).
        error_m: ‖p_d(t) − p(q)‖ after each tick [m], shape (N,).
        statuses: step status of each tick.
    """

    method: str
    time_s: np.ndarray
    q_rad: np.ndarray
    qdot_radps: np.ndarray
    error_m: np.ndarray
    statuses: list[StepStatus] = field(default_factory=list)

    @property
    def max_speed_radps(self) -> np.ndarray:
        """Largest |q̇| per joint [rad/s]."""
        return np.max(np.abs(self.qdot_radps), axis=0)


def linear_target_path(start_xz: np.ndarray, end_xz: np.ndarray, reach_time_s: float, duration_s: float):
    """Times [s] (1 kHz) and targets [m]: a straight line from start to end in ``reach_time_s``, then held."""
    time = np.arange(1, int(round(duration_s / CONTROL_PERIOD_S)) + 1) * CONTROL_PERIOD_S
    s = np.clip(time / reach_time_s, 0.0, 1.0)[:, None]
    return time, (1.0 - s) * np.asarray(start_xz) + s * np.asarray(end_xz)


def track(
    kinematics: FootKinematics,
    method: IKMethod,
    q_start_rad: np.ndarray,
    time_s: np.ndarray,
    targets_xz_m: np.ndarray,
    name: str | None = None,
) -> Tracking:
    """One IK step per tick (eq. 15): ``q ← q + Δq(q, p_d(t))``; joint velocity ``Δq / dt``.

    The loop calls the method directly (no start check), so a method that leaves its limits keeps going
    and shows what it does outside them.
    """
    q = np.array(q_start_rad, dtype=float)
    qs, qdots, errors, statuses = [], [], [], []
    dt = float(time_s[1] - time_s[0]) if len(time_s) > 1 else CONTROL_PERIOD_S
    for target in targets_xz_m:
        foot, jac = kinematics.position_and_jacobian(q)
        step, status = method.increment(q, jac, target - foot)
        q = q + step
        qs.append(q.copy())
        qdots.append(step / dt)
        errors.append(float(np.hypot(*(target - kinematics.position(q)))))
        statuses.append(status)
    return Tracking(
        name or method.name, np.asarray(time_s), np.array(qs), np.array(qdots), np.array(errors), statuses
    )


@dataclass
class SingularityExperiment:
    """Result of experiment (a).

    Attributes:
        direct: the undamped inverse (DLS with λ = μ = 0).
        dls: DLS with damping λ.
        damping: λ used [m/rad].
        target_xz_m: final (straight-knee) target [m].
    """

    direct: Tracking
    dls: Tracking
    damping: float
    target_xz_m: np.ndarray


def singularity_experiment(
    damping: float = 0.05,
    q_start_rad: Sequence[float] = (-0.4, 0.8),
    q_straight_rad: Sequence[float] = (-0.3, 0.0),
    reach_time_s: float = 0.6,
    duration_s: float = 1.0,
    beyond_reach_m: float = 0.0,
    kinematics: FootKinematics | None = None,
) -> SingularityExperiment:
    """Experiment (a): drive the swing knee to 0 (straight) under the direct inverse and under DLS.

    Args:
        damping: DLS damping λ [m/rad].
        q_start_rad: start (hip, knee) [rad].
        q_straight_rad: (hip, knee = 0) whose foot position is the final target [rad].
        reach_time_s: when the moving target arrives [s].
        duration_s: experiment length [s].
        beyond_reach_m: push the final target this far past full extension, along the leg [m] (0: the
            straight-knee point itself; a few mm model a foothold just out of reach).
        kinematics: swing foot relative to the hip; CRANE's right leg when None.
    """
    kin = kinematics or crane_swing_foot_from_hip()
    start = kin.position(np.asarray(q_start_rad, dtype=float))
    end = kin.position(np.asarray(q_straight_rad, dtype=float))
    end = end * (1.0 + beyond_reach_m / float(np.hypot(*end)))
    time, targets = linear_target_path(start, end, reach_time_s, duration_s)
    direct = track(
        kin, make_method("dls", damping=0.0, lm_damping=0.0), q_start_rad, time, targets, "direct inverse"
    )
    dls = track(kin, make_method("dls", damping=damping, lm_damping=0.0), q_start_rad, time, targets, "dls")
    return SingularityExperiment(direct, dls, damping, end)


@dataclass
class ConstraintExperiment:
    """Result of experiment (b).

    Attributes:
        runs: one tracking per method.
        limits: the swing-leg limits [rad].
        target_xz_m: final target [m] (needs the knee at ``required_knee_rad``).
        required_knee_rad: knee angle the target needs without limits [rad].
    """

    runs: dict[str, Tracking]
    limits: JointLimits
    target_xz_m: np.ndarray
    required_knee_rad: float

    def max_violation_rad(self, name: str) -> float:
        """Largest excursion [rad] of method ``name``'s references outside the limits."""
        return max(self.limits.violation_rad(q) for q in self.runs[name].q_rad)


#: The methods of experiment (b), in plotting order: every method of the comparison (those installed).
CONSTRAINT_METHODS = COMPARED_METHODS


def constraint_experiment(
    methods: Sequence[str] | None = None,
    limits: JointLimits = PAPER_SWING_LEG_LIMITS,
    q_start_rad: Sequence[float] = (-0.5, 0.9),
    q_target_rad: Sequence[float] = (-0.6, np.deg2rad(115.0)),
    reach_time_s: float = 0.5,
    duration_s: float = 1.0,
    damping: float = 0.01,
    options: dict[str, dict] | None = None,
    kinematics: FootKinematics | None = None,
) -> ConstraintExperiment:
    """Experiment (b): track a target that needs the knee (q4) beyond its 100° limit, for every method.

    Args:
        methods: method names (see :func:`crane_ik.solve.make_method`); None: every compared method installed.
        limits: swing (hip, knee) limits [rad].
        q_start_rad: start (hip, knee) [rad].
        q_target_rad: (hip, knee) whose foot position is the final target; knee beyond ``limits`` [rad].
        reach_time_s: when the moving target arrives [s].
        duration_s: experiment length [s].
        damping: λ for every method [m/rad].
        options: extra options per method name.
        kinematics: swing foot relative to the hip; CRANE's right leg when None.
    """
    kin = kinematics or crane_swing_foot_from_hip()
    start = kin.position(np.asarray(q_start_rad, dtype=float))
    end = check_target(kin.position(np.asarray(q_target_rad, dtype=float)))
    time, targets = linear_target_path(start, end, reach_time_s, duration_s)
    runs = {}
    methods = list(methods) if methods is not None else available_compared_methods()
    for name in methods:
        method = make_method(name, limits=limits, damping=damping, **(options or {}).get(name, {}))
        runs[name] = track(kin, method, q_start_rad, time, targets, name)
    return ConstraintExperiment(runs, limits, end, float(q_target_rad[1]))


@dataclass
class PhiIterations:
    """Eq. 10 iterated as written (full steps) for several Φ gains k on one target.

    Attributes:
        gains: the k values [m²/rad⁴].
        q_rad: per gain, the iterates (iterations+1, 2) [rad].
        error_m: per gain, ‖p_d − p(q)‖ per iterate [m].
        indefinite: per gain, whether ``JᵀJ + λ²I + Φ`` was indefinite at each step.
        limits: the limits of Φ [rad].
    """

    gains: list[float]
    q_rad: list[np.ndarray]
    error_m: list[np.ndarray]
    indefinite: list[np.ndarray]
    limits: JointLimits


def phi_iterations(
    gains: Sequence[float] = (1e-3, 0.1, 1.0, 10.0),
    iterations: int = 200,
    limits: JointLimits = PAPER_SWING_LEG_LIMITS,
    q_start_rad: Sequence[float] = (-0.5, 0.9),
    q_target_rad: Sequence[float] = (-0.6, np.deg2rad(115.0)),
    damping: float = 0.01,
    kinematics: FootKinematics | None = None,
) -> PhiIterations:
    """Iterate the paper's eq. 10 (``q ← q + Δq``) from a fixed start on a target beyond the knee limit."""
    kin = kinematics or crane_swing_foot_from_hip()
    target = kin.position(np.asarray(q_target_rad, dtype=float))
    qs, errors, indefinite = [], [], []
    for gain in gains:
        method = PaperPhiDampedLeastSquares(limits=limits, damping=damping, phi_gain=gain)
        q = np.array(q_start_rad, dtype=float)
        q_hist, e_hist, flags = [q.copy()], [], []
        for _ in range(iterations):
            foot, jac = kin.position_and_jacobian(q)
            e_hist.append(float(np.hypot(*(target - foot))))
            step, status = method.increment(q, jac, target - foot)
            flags.append(status is StepStatus.INDEFINITE)
            if not np.all(np.isfinite(step)) or np.max(np.abs(step)) > 1e3:
                break
            q = q + step
            q_hist.append(q.copy())
        e_hist.append(float(np.hypot(*(target - kin.position(q)))))
        qs.append(np.array(q_hist))
        errors.append(np.array(e_hist))
        indefinite.append(np.array(flags))
    return PhiIterations(list(gains), qs, errors, indefinite, limits)


def plot_joint_velocities(tracking: Tracking, ax, joint_labels: Sequence[str] = ("q3 hip", "q4 knee")):
    """Joint velocities [rad/s] over time (the paper's Fig. 3 / Fig. 4)."""
    for j, label in enumerate(joint_labels):
        ax.plot(tracking.time_s, tracking.qdot_radps[:, j], label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint velocity [rad/s]")
    ax.set_title(f"{tracking.method}: max |q̇| = {np.max(tracking.max_speed_radps):.3g} rad/s")
    ax.legend()
    return ax.figure


def plot_knee_references(experiment: ConstraintExperiment, ax, methods: Sequence[str] | None = None):
    """Knee reference q4 [deg] over time per method, with the 100° limit (the paper's Fig. 5 / Fig. 6)."""
    for name in methods or experiment.runs:
        run = experiment.runs[name]
        ax.plot(run.time_s, np.rad2deg(run.q_rad[:, 1]), label=name)
    ax.axhline(np.rad2deg(experiment.limits.upper_rad[1]), color="k", ls="--", lw=1, label="limit")
    ax.axhline(
        np.rad2deg(experiment.required_knee_rad), color="grey", ls=":", lw=1, label="unconstrained solution"
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("knee reference q4 [deg]")
    ax.legend(fontsize="small", ncol=2)
    return ax.figure


def plot_phi_profile(ax, limits: JointLimits = PAPER_SWING_LEG_LIMITS, gain: float = 1.0, joint: int = 1):
    """φ(q) = k (q − q_min)(q_max − q) of eq. 14 over and beyond the range of one joint."""
    lo, hi = limits.lower_rad[joint], limits.upper_rad[joint]
    span = hi - lo
    q = np.linspace(lo - 0.3 * span, hi + 0.3 * span, 400)
    full = np.tile(limits.lower_rad, (q.size, 1))
    full[:, joint] = q
    phi = np.array([paper_phi_diagonal(row, limits, gain)[joint] for row in full])
    ax.plot(np.rad2deg(q), phi, label=f"φ(q), k = {gain:g}")
    ax.axvspan(np.rad2deg(lo), np.rad2deg(hi), color="green", alpha=0.1, label="allowed range")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("joint angle [deg]")
    ax.set_ylabel("φ(q) [m²/rad²]")
    ax.set_title("Φ is largest mid-range, zero at the limits, negative outside")
    ax.legend()
    return ax.figure


def plot_phi_iterations(result: PhiIterations, ax):
    """Knee iterate [deg] of eq. 10 per Φ gain, with the limit."""
    for gain, q in zip(result.gains, result.q_rad, strict=True):
        ax.plot(np.rad2deg(np.clip(q[:, 1], -10, 10)), label=f"k = {gain:g}")
    ax.axhline(np.rad2deg(result.limits.upper_rad[1]), color="k", ls="--", lw=1, label="limit")
    ax.set_xlabel("iteration")
    ax.set_ylabel("knee q4 [deg]")
    ax.legend()
    return ax.figure
