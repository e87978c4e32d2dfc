"""What ``crane ik-bench`` measures: every IK method, pink, and the FK + Jacobian floor, on two robots.

For each robot a seeded set of targets and starts is drawn once: most targets are reachable (the foot
position of random joints inside the limits), the rest need the knee beyond its upper limit or lie beyond
the leg's reach; a fifth of the starts have the knee straight (the singularity and the knee's lower
limit). Every method then solves the same problems.

Columns (one row per method):

* ``median_step_us``: median time of one step ``p, J = FK(q); Δq = method(q, J, e)`` [µs] over the starts;
* ``median_solve_us``: median time of a full :func:`crane_ik.solve.solve_ik` [µs];
* ``max_limit_violation_rad``: largest excursion of a final answer outside the limits [rad];
* ``max_error_m``: largest distance between the final foot position and the oracle's [m] (the closed-form
  :meth:`~crane_ik.analytic.TwoLinkLeg.closest_feasible`, exact also for unreachable targets);
* ``converged_fraction``: share of problems whose solve ended with the right verdict at the oracle's point
  (within 1e-6 m): reached, or flagged unreachable at the best feasible point;
* ``solver_failures``: steps or solves on which the QP backend failed (counted, never raised);
* ``outcomes``: how the solves ended, per :class:`~crane_ik.solve.SolveStatus` value (``max-iterations`` and
  ``stalled`` are undecided; pink's are ``converged`` or ``max-iterations``).

pink (``pin-pink``) solves the same problems on a Pinocchio model reduced to the same two joints, with the
same limits (its ``ConfigurationLimit``, gain 0.5), a position-only ``FrameTask`` and DAQP; one pink step
is ``solve_ik`` + ``integrate_inplace`` (which includes its FK and Jacobians). The floor is
``FootKinematics.position_and_jacobian`` alone.

Timings are wall-clock medians on whatever machine runs this; nothing here asserts on them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS, JointLimits
from crane_dynamics.model import default_crane
from crane_ik.analytic import TwoLinkLeg
from crane_ik.exceptions import SolverFailedError
from crane_ik.kinematics import FootKinematics, crane_swing_foot_from_hip
from crane_ik.solve import (
    COMPARED_METHODS,
    IKSolver,
    SolveStatus,
    available_compared_methods,
    make_method,
    solve_ik,
)

#: Methods of the table, in order (pink is added as the external peer).
BENCHMARK_METHODS = COMPARED_METHODS
#: Convergence threshold of every solve [m].
TOLERANCE_M = 1e-9
#: Most iterations of every solve.
MAX_ITERATIONS = 100
#: A final foot within this distance of the oracle's counts as the right answer [m].
AGREEMENT_M = 1e-6

#: Limits set for Bolt's sagittal leg (its URDF says ±10 rad): hip HFE, knee KFE [rad].
BOLT_LIMITS = JointLimits(lower_rad=np.array([-1.2, 0.0]), upper_rad=np.array([1.2, 2.2]))


@dataclass
class BenchmarkRobot:
    """A sagittal 2-link leg to benchmark on.

    Attributes:
        name: label in the table and the JSON.
        kinematics: foot relative to the hip, 2 joints.
        limits: joint box [rad].
        leg: the closed-form oracle with the same link lengths.
        pink_model: Pinocchio model reduced to the two joints (for pink), world = hip frame offset.
        pink_foot_frame: foot frame name in ``pink_model``.
        hip_offset_m: hip position in ``pink_model``'s world frame (x, y, z) [m].
    """

    name: str
    kinematics: FootKinematics
    limits: JointLimits
    leg: TwoLinkLeg
    pink_model: pin.Model
    pink_foot_frame: str
    hip_offset_m: np.ndarray


def example_robot_data_dir() -> Path:
    """``cmeel.prefix/share`` of the example-robot-data wheel (data only, no Python module)."""
    import importlib.metadata

    return Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))


def _leg_lengths(kin: FootKinematics) -> TwoLinkLeg:
    """Thigh and shank lengths measured from the kinematics (straight leg and a 90° knee) [m]."""
    straight = float(np.hypot(*kin.position(np.zeros(2))))
    bent = float(np.hypot(*kin.position(np.array((0.0, np.pi / 2)))))
    # r(90°)² = l1² + l2², r(0) = l1 + l2  =>  l1 l2 = (r0² − r90²) / 2.
    product = 0.5 * (straight**2 - bent**2)
    disc = np.sqrt(max(straight**2 - 4.0 * product, 0.0))
    thigh = 0.5 * (straight + disc)
    return TwoLinkLeg(thigh, straight - thigh)


def crane_robot() -> BenchmarkRobot:
    """CRANE's right swing leg relative to the hip, with the paper's §4.1 limits."""
    model = default_crane().floating
    kin = crane_swing_foot_from_hip("right", model=model)
    params = default_crane().params
    leg = TwoLinkLeg(params.thigh.length_m, params.shank.length_m)
    lock = [model.getJointId(n) for n in ("root_joint", "left_hip", "left_knee")]
    reduced = pin.buildReducedModel(model, lock, np.zeros(model.nq))
    return BenchmarkRobot("crane", kin, PAPER_SWING_LEG_LIMITS, leg, reduced, "right_foot", np.zeros(3))


def bolt_robot() -> BenchmarkRobot:
    """Bolt's front-left leg (example-robot-data), hip abduction locked at 0: a sagittal 2-link leg."""
    urdf = (
        example_robot_data_dir()
        / "example-robot-data"
        / "robots"
        / "bolt_description"
        / "robots"
        / "bolt.urdf"
    )
    model = pin.buildModelFromUrdf(str(urdf))
    model.name = "bolt"
    kin = FootKinematics(model, "FL_FOOT", ("FL_HFE", "FL_KFE"), base_frame="FL_HFE")
    lock = [model.getJointId(n) for n in ("FL_HAA", "FR_HAA", "FR_HFE", "FR_KFE")]
    reduced = pin.buildReducedModel(model, lock, pin.neutral(model))
    data = reduced.createData()
    pin.framesForwardKinematics(reduced, data, pin.neutral(reduced))
    hip = data.oMf[reduced.getFrameId("FL_HFE")].translation.copy()
    return BenchmarkRobot("bolt", kin, BOLT_LIMITS, _leg_lengths(kin), reduced, "FL_FOOT", hip)


@dataclass
class Problems:
    """The seeded problem set: starts [rad] (N, 2) and targets [m] (N, 2), with the oracle's answers."""

    starts_rad: np.ndarray
    targets_m: np.ndarray
    oracle_feet_m: np.ndarray
    reachable: np.ndarray


#: How far past its upper limit the knee of a "knee beyond its limit" target is [rad] (uniform in).
KNEE_PAST_LIMIT_RAD = (0.05, 0.4)
#: The distance of a "beyond reach" target from the hip, in leg lengths (uniform in).
BEYOND_REACH = (1.02, 1.2)


def draw_problems(robot: BenchmarkRobot, n_targets: int, seed: int) -> Problems:
    """``n_targets`` problems: 80 % reachable, 10 % knee beyond its limit, 10 % beyond reach."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.lower_rad, robot.limits.upper_rad
    starts = rng.uniform(lo, hi, size=(n_targets, 2))
    starts[rng.random(n_targets) < 0.2, 1] = lo[1]
    targets = np.empty((n_targets, 2))
    reach = robot.leg.thigh_m + robot.leg.shank_m
    for i in range(n_targets):
        kind = i % 10
        if kind == 8:  # needs the knee beyond its upper limit
            q = np.array((rng.uniform(lo[0], hi[0]), hi[1] + rng.uniform(*KNEE_PAST_LIMIT_RAD)))
            targets[i] = robot.leg.forward(q)
        elif kind == 9:  # beyond the leg's reach, in the sector the hip range covers
            direction = rng.uniform(lo[0], hi[0])
            targets[i] = (
                -reach * rng.uniform(*BEYOND_REACH) * np.array((np.sin(direction), np.cos(direction)))
            )
        else:
            targets[i] = robot.leg.forward(rng.uniform(lo, hi))
    oracle = [robot.leg.closest_feasible(t, robot.limits) for t in targets]
    return Problems(
        starts,
        targets,
        np.array([o.foot_xz_m for o in oracle]),
        np.array([o.reachable for o in oracle]),
    )


def _median_us(samples_ns: Sequence[int]) -> float:
    return float(np.median(samples_ns)) / 1e3


def time_floor_us(robot: BenchmarkRobot, problems: Problems, repeats: int = 3) -> float:
    """Median cost of ``FootKinematics.position_and_jacobian`` [µs]."""
    kin = robot.kinematics
    samples = []
    for _ in range(repeats):
        for q in problems.starts_rad:
            t0 = time.perf_counter_ns()
            kin.position_and_jacobian(q)
            samples.append(time.perf_counter_ns() - t0)
    return _median_us(samples)


def _row(
    method: str,
    step_ns,
    solve_ns,
    finals,
    feet,
    verdict_ok,
    limits: JointLimits,
    oracle,
    failures: int = 0,
    outcomes: dict[str, int] | None = None,
) -> dict:
    return {
        "method": method,
        "median_step_us": _median_us(step_ns),
        "median_solve_us": _median_us(solve_ns),
        "max_limit_violation_rad": float(max(limits.violation_rad(q) for q in finals)),
        "max_error_m": float(np.max(np.hypot(*(np.asarray(feet) - oracle).T))),
        "converged_fraction": float(np.mean(verdict_ok)),
        "solver_failures": int(failures),
        # How each solve ended (SolveStatus values): "max-iterations" and "stalled" are the undecided ones.
        "outcomes": dict(sorted((outcomes or {}).items())),
    }


def _timed_solves(
    robot: BenchmarkRobot,
    problems: Problems,
    name: str,
    solve,
    step_ns: list,
    failures: int = 0,
    per_iteration_steps: bool = False,
) -> dict:
    """A table row from ``solve(q_start, target) -> IKResult`` over every problem (timed per solve);
    ``per_iteration_steps``: the step column is each solve's time per iteration."""
    solve_ns, finals, feet, verdict_ok = [], [], [], []
    outcomes: dict[str, int] = {}
    for q, target, oracle_foot, reachable in zip(
        problems.starts_rad, problems.targets_m, problems.oracle_feet_m, problems.reachable, strict=True
    ):
        t0 = time.perf_counter_ns()
        result = solve(q, target)
        elapsed = time.perf_counter_ns() - t0
        solve_ns.append(elapsed)
        if per_iteration_steps:
            step_ns.append(elapsed / max(result.iterations, 1))
        outcomes[result.status.value] = outcomes.get(result.status.value, 0) + 1
        failures += result.status is SolveStatus.SOLVER_FAILED
        finals.append(result.q_rad)
        feet.append(result.foot_xz_m)
        at_oracle = float(np.hypot(*(result.foot_xz_m - oracle_foot))) <= AGREEMENT_M
        verdict_ok.append(at_oracle and result.reachable is bool(reachable))
    return _row(
        name,
        step_ns,
        solve_ns,
        finals,
        feet,
        verdict_ok,
        robot.limits,
        problems.oracle_feet_m,
        failures,
        outcomes,
    )


def benchmark_method(robot: BenchmarkRobot, problems: Problems, name: str, repeats: int = 3) -> dict:
    """One table row for IK method ``name``.

    A solver failure on a problem (e.g. ProxQP reaching its iteration limit) is counted in
    ``solver_failures`` and that problem as not converged, at its start configuration; it does not stop
    the benchmark.
    """
    kin = robot.kinematics
    method = make_method(name, limits=robot.limits)
    step_ns: list[int] = []
    failures = 0
    for _ in range(repeats):
        for q, target in zip(problems.starts_rad, problems.targets_m, strict=True):
            t0 = time.perf_counter_ns()
            foot, jac = kin.position_and_jacobian(q)
            try:
                method.increment(q, jac, target - foot)
            except SolverFailedError:
                failures += 1
            step_ns.append(time.perf_counter_ns() - t0)
    return _timed_solves(
        robot,
        problems,
        name,
        lambda q, target: solve_ik(kin, method, q, target, TOLERANCE_M, MAX_ITERATIONS),
        step_ns,
        failures,
    )


#: Row name of the compiled IKSolver path (``qp-daqp`` iterated by a numba kernel, :mod:`crane_ik.compiled`).
COMPILED_ROW = "qp-daqp-c"


def benchmark_compiled(robot: BenchmarkRobot, problems: Problems) -> dict | None:
    """The row of :class:`~crane_ik.solve.IKSolver`'s compiled ``qp-daqp`` path from the same starts
    (its step column: solve time per iteration); None when the robot's leg has no compiled path."""
    solver = IKSolver(
        robot.kinematics,
        make_method("qp-daqp", limits=robot.limits),
        problems.starts_rad[0],
        tolerance_m=TOLERANCE_M,
        max_iterations=MAX_ITERATIONS,
    )
    if not solver.is_compiled:
        return None
    return _timed_solves(
        robot, problems, COMPILED_ROW, lambda q, target: solver.solve(target, q), [], 0, True
    )


def benchmark_pink(robot: BenchmarkRobot, problems: Problems, repeats: int = 3) -> dict:
    """The pink row: same problems, same limits, position-only FrameTask, DAQP through qpsolvers."""
    import pink
    from pink.tasks import FrameTask

    model = robot.pink_model.copy()
    model.lowerPositionLimit = robot.limits.lower_rad.copy()
    model.upperPositionLimit = robot.limits.upper_rad.copy()
    data = model.createData()
    task = FrameTask(robot.pink_foot_frame, position_cost=[1.0, 0.0, 1.0], orientation_cost=0.0)
    foot_id = model.getFrameId(robot.pink_foot_frame)

    def foot_xz(configuration) -> np.ndarray:
        p = configuration.data.oMf[foot_id].translation - robot.hip_offset_m
        return np.array((p[0], p[2]))

    def set_target(configuration, target: np.ndarray) -> None:
        pose = configuration.get_transform_frame_to_world(robot.pink_foot_frame).copy()
        pose.translation = np.array(
            (target[0] + robot.hip_offset_m[0], pose.translation[1], target[1] + robot.hip_offset_m[2])
        )
        task.set_target(pose)

    def step(configuration) -> None:
        velocity = pink.solve_ik(configuration, [task], dt=1.0, solver="daqp", safety_break=False)
        configuration.integrate_inplace(velocity, 1.0)

    step_ns, solve_ns, finals, feet, verdict_ok = [], [], [], [], []
    outcomes: dict[str, int] = {}
    for _ in range(repeats):
        for q, target in zip(problems.starts_rad, problems.targets_m, strict=True):
            configuration = pink.Configuration(model, data, q.copy())
            set_target(configuration, target)
            t0 = time.perf_counter_ns()
            step(configuration)
            step_ns.append(time.perf_counter_ns() - t0)
    for q, target, oracle_foot, reachable in zip(
        problems.starts_rad, problems.targets_m, problems.oracle_feet_m, problems.reachable, strict=True
    ):
        configuration = pink.Configuration(model, data, q.copy())
        set_target(configuration, target)
        t0 = time.perf_counter_ns()
        converged = False
        for _ in range(MAX_ITERATIONS):
            if float(np.hypot(*(target - foot_xz(configuration)))) <= TOLERANCE_M:
                converged = True
                break
            step(configuration)
        solve_ns.append(time.perf_counter_ns() - t0)
        foot = foot_xz(configuration)
        finals.append(configuration.q.copy())
        feet.append(foot)
        at_oracle = float(np.hypot(*(foot - oracle_foot))) <= AGREEMENT_M
        # pink has no unreachable verdict: an unreachable problem counts when it ends at the oracle's point.
        verdict_ok.append(at_oracle and (converged or not reachable))
        outcome = "converged" if converged else "max-iterations"  # pink has no other verdict
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
    return _row(
        "pink", step_ns, solve_ns, finals, feet, verdict_ok, robot.limits, problems.oracle_feet_m, 0, outcomes
    )


def run_benchmark(
    seed: int = 0,
    n_targets: int = 200,
    methods: Sequence[str] | None = None,
    robots: Sequence[Callable[[], BenchmarkRobot]] = (crane_robot, bolt_robot),
    include_pink: bool = True,
    repeats: int = 3,
) -> list[dict]:
    """The full table: one ``{"robot", "floor_fk_jacobian_us", "rows"}`` object per robot."""
    if n_targets < 1:
        raise ValueError(f"need at least 1 target, got {n_targets}")
    chosen = list(methods) if methods is not None else available_compared_methods()
    report = []
    for make_robot in robots:
        robot = make_robot()
        problems = draw_problems(robot, n_targets, seed)
        rows = [benchmark_method(robot, problems, name, repeats) for name in chosen]
        if "qp-daqp" in chosen:
            compiled = benchmark_compiled(robot, problems)
            if compiled is not None:
                rows.append(compiled)
        if include_pink:
            rows.append(benchmark_pink(robot, problems, repeats))
        report.append(
            {
                "robot": robot.name,
                "floor_fk_jacobian_us": time_floor_us(robot, problems, repeats),
                "n_targets": n_targets,
                "reachable_targets": int(np.count_nonzero(problems.reachable)),
                "seed": seed,
                "rows": rows,
            }
        )
    return report


def _count(row: dict, outcome: str) -> str:
    """A row's count of one solve outcome."""
    return str(row.get("outcomes", {}).get(outcome, 0))


def _short(value: float) -> str:
    """``1e-9`` rather than Python's ``1e-09``."""
    return f"{value:g}".replace("e-0", "e-")


#: How the targets are drawn (:func:`draw_problems`), for a reader of the table.
TARGET_MIX = (
    "Targets, drawn once per robot from the seed (--seed; every method solves the same problems): "
    "8 in 10 are the foot position of random joint angles inside the limits (reachable), 1 in 10 needs "
    f"the knee {KNEE_PAST_LIMIT_RAD[0]:g}-{KNEE_PAST_LIMIT_RAD[1]:g} rad past its upper limit and 1 in 10 "
    f"lies {100 * (BEYOND_REACH[0] - 1):.0f}-{100 * (BEYOND_REACH[1] - 1):.0f} % beyond the leg's reach "
    "(both unreachable: the best answer is the closest feasible foot position); reachable / unreachable "
    "above is the closed-form oracle's verdict. A fifth of the starts have the knee straight (the "
    "singularity, the knee's lower limit)."
)
#: What each column of :func:`format_table` means, with its unit.
COLUMN_LEGEND = (
    ("step µs", "median wall time of one step: FK, Jacobian and the method's update [µs, this machine]"),
    (
        "solve µs",
        f"median wall time of a full solve, up to {MAX_ITERATIONS} steps to {_short(TOLERANCE_M)} m [µs]",
    ),
    (
        "max viol rad",
        "largest excursion of a final answer outside the joint limits [rad]: 0 (or ~1e-15, rounding) "
        "means inside, a few tenths that the method ignores the limits, tens of rad (e.g. 72.3, far "
        "beyond any joint's range) that it diverged",
    ),
    (
        "max err m",
        "largest distance between the final foot position and the oracle's [m] (for an unreachable "
        "target, the closest feasible point)",
    ),
    (
        "converged",
        f"fraction of the targets, in [0, 1], whose solve ended with the right verdict at the oracle's "
        f"point (within {_short(AGREEMENT_M)} m): reached, or flagged unreachable at the closest "
        "feasible point",
    ),
    ("max-iter", f"solves stopped undecided after {MAX_ITERATIONS} iterations [count]"),
    ("failed", "steps or solves on which the QP backend failed [count; counted, never raised]"),
)


def format_legend() -> str:
    """What the rows and columns of :func:`format_table` mean: the mix of targets and each column's unit."""
    import textwrap

    width = max(len(name) for name, _ in COLUMN_LEGEND) + 2
    lines = textwrap.wrap(TARGET_MIX, 100) + ["Columns:"]
    for name, text in COLUMN_LEGEND:
        wrapped = textwrap.wrap(text, 100 - width - 2)
        lines.append(f"  {name:<{width}}{wrapped[0]}")
        lines += [" " * (width + 2) + rest for rest in wrapped[1:]]
    return "\n".join(lines)


def format_table(report: list[dict]) -> str:
    """The report as fixed-width text tables, one per robot, each headed by its target mix."""
    lines = []
    header = (
        f"{'method':<14}{'step µs':>9}{'solve µs':>10}{'max viol rad':>14}{'max err m':>11}{'converged':>11}"
        f"{'max-iter':>10}{'failed':>8}"
    )
    for robot in report:
        n, reachable = robot["n_targets"], robot.get("reachable_targets")
        mix = "" if reachable is None else f" ({reachable} reachable, {n - reachable} unreachable)"
        lines.append(
            f"{robot['robot']}: {n} targets{mix}, seed {robot['seed']}, "
            f"FK + Jacobian floor {robot['floor_fk_jacobian_us']:.1f} µs"
        )
        lines.append(header)
        for row in robot["rows"]:
            lines.append(
                f"{row['method']:<14}{row['median_step_us']:>9.1f}{row['median_solve_us']:>10.1f}"
                f"{row['max_limit_violation_rad']:>14.2e}{row['max_error_m']:>11.2e}{row['converged_fraction']:>11.3f}"
                f"{_count(row, 'max-iterations'):>10}{row.get('solver_failures', 0):>8}"
            )
        lines.append("")
    return "\n".join(lines)
