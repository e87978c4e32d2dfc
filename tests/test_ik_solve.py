"""crane_ik.solve: the registry, input errors, and property tests of the iterated solve against the
closed-form oracle (QP methods: inside the limits to 1e-9 rad, reachable targets to 1e-6 m, and all
backends agree)."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS
from crane_ik.analytic import TwoLinkLeg
from crane_ik.exceptions import (
    InvalidConfigurationError,
    InvalidTargetError,
    StartOutsideLimitsError,
    UnknownMethodError,
)
from crane_ik.kinematics import crane_swing_foot_from_hip, crane_swing_foot_from_stance_foot
from crane_ik.methods.base import StepStatus
from crane_ik.solve import IKSolver, SolveStatus, ik_step, make_method, method_names, solve_ik

LIMITS = PAPER_SWING_LEG_LIMITS
LEG = TwoLinkLeg(0.401, 0.300)
KIN = crane_swing_foot_from_hip()
QP_METHODS = ["qp-daqp", "qp-proxsuite", "qp-osqp", "qp-quadprog"]
#: QP answers inside the limits to 1e-9 rad, reachable targets reached to 1e-6 m.
LIMIT_TOLERANCE_RAD = 1e-9
REACH_TOLERANCE_M = 1e-6
#: Persistent methods, one per name, reused across examples (as the walking controller does).
METHODS = {name: make_method(name, limits=LIMITS) for name in QP_METHODS}

joint = st.tuples(
    st.floats(float(LIMITS.lower_rad[0]), float(LIMITS.upper_rad[0])),
    st.one_of(st.just(0.0), st.floats(float(LIMITS.lower_rad[1]), float(LIMITS.upper_rad[1]))),
).map(np.array)  # the straight knee (singular, and the knee's lower limit) is drawn on purpose


def test_every_method_name_is_selectable():
    names = method_names()
    for required in [
        "dls",
        "dls-phi",
        "dls-barrier",
        "dls-clip",
        "qp-daqp",
        "qp-proxsuite",
        "qp-osqp",
        "qp-quadprog",
    ]:
        assert required in names
        method = make_method(required, limits=LIMITS)
        assert method.name == required
    assert make_method("qpsolvers-daqp", limits=LIMITS).name == "qpsolvers-daqp"


def test_unknown_method_names_the_valid_ones():
    with pytest.raises(UnknownMethodError, match=r"unknown IK method 'qp-gurobi'.*valid names: dls, dls-phi"):
        make_method("qp-gurobi", limits=LIMITS)


@pytest.mark.parametrize("target", [[np.nan, -0.5], [0.1, np.inf], [0.1, -np.inf]])
def test_non_finite_targets_are_rejected_with_the_value(target):
    with pytest.raises(InvalidTargetError, match="must be finite"):
        solve_ik(KIN, METHODS["qp-daqp"], [-0.3, 0.4], target)
    with pytest.raises(InvalidTargetError, match="must be finite"):
        ik_step(KIN, METHODS["qp-daqp"], [-0.3, 0.4], target)


def test_target_shape_and_start_errors_are_clear():
    with pytest.raises(InvalidTargetError, match=r"\(x, z\).*shape \(3,\)"):
        solve_ik(KIN, METHODS["qp-daqp"], [-0.3, 0.4], [0.1, 0.0, -0.5])
    with pytest.raises(StartOutsideLimitsError, match=r"right_knee = 1\.9 rad not in \[0, 1\.74533\]"):
        solve_ik(KIN, METHODS["qp-daqp"], [-0.3, 1.9], [0.1, -0.5])
    with pytest.raises(InvalidConfigurationError, match="2 joint values"):
        solve_ik(KIN, METHODS["qp-daqp"], [-0.3], [0.1, -0.5])
    with pytest.raises(InvalidConfigurationError, match="finite"):
        solve_ik(KIN, METHODS["qp-daqp"], [np.nan, 0.3], [0.1, -0.5])
    # dls has no limits to check: a start outside the paper's box is fine for it.
    assert solve_ik(KIN, make_method("dls"), [-0.3, 1.9], [0.1, -0.5]).converged


def test_ik_step_returns_increment_status_and_error():
    q = np.array([-0.3, 0.4])
    target = LEG.forward([-0.35, 0.5])
    result = ik_step(KIN, METHODS["qp-daqp"], q, target)
    assert result.status is StepStatus.OK
    assert result.error_m == pytest.approx(np.hypot(*(target - LEG.forward(q))), abs=1e-15)
    # Inside the box the QP step is the DLS step with λ_eff² = λ² + μ‖e‖² (defaults 1e-4, 0.1).
    jac, e = LEG.jacobian(q), target - LEG.forward(q)
    expected = np.linalg.solve(jac.T @ jac + (1e-8 + 0.1 * e @ e) * np.eye(2), jac.T @ e)
    assert np.allclose(result.increment_rad, expected, atol=1e-12, rtol=0)


@settings(max_examples=40, deadline=None)
@given(q_start=joint, q_goal=joint)
# Found by hypothesis: from the straight leg to a knee of 0.1°, ProxQP's default proximal term (1e-6, far
# above the IK's 1e-8 damping) made every step inexact and the solve stalled at 1.6e-9 m.
@example(q_start=np.array([0.0, 0.0]), q_goal=np.array([-1.0, 0.001953125]))
def test_qp_methods_reach_reachable_targets_inside_the_limits_and_agree(q_start, q_goal):
    target = LEG.forward(q_goal)
    answers = []
    for name, method in METHODS.items():
        result = solve_ik(KIN, method, q_start, target)
        assert LIMITS.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD, name
        assert result.converged and result.reachable, (name, result)
        assert result.error_m <= REACH_TOLERANCE_M, name
        answers.append(result.q_rad)
    # The knee-flexion branch has one solution in the box: every backend lands on it (the goal itself).
    for q in answers:
        assert np.max(np.abs(q - q_goal)) <= 1e-5 or q_goal[1] < 1e-3  # near k = 0 the map is flat in k


@settings(max_examples=30, deadline=None)
@given(
    q_start=joint,
    hip=st.floats(float(LIMITS.lower_rad[0]), float(LIMITS.upper_rad[0])),
    beyond=st.floats(0.05, 0.5),
    family=st.sampled_from(["knee-beyond-limit", "beyond-reach"]),
)
def test_qp_methods_return_the_best_feasible_point_of_unreachable_targets_and_say_so(
    q_start, hip, beyond, family
):
    if family == "knee-beyond-limit":
        target = LEG.forward([hip, LIMITS.upper_rad[1] + beyond])
    else:
        target = -0.701 * (1.0 + beyond) * np.array([np.sin(hip), np.cos(hip)])
    oracle = LEG.closest_feasible(target, LIMITS)
    assert not oracle.reachable
    feet = []
    for name, method in METHODS.items():
        result = solve_ik(KIN, method, q_start, target)
        assert LIMITS.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD, name
        assert result.status is SolveStatus.UNREACHABLE and result.reachable is False, (name, result)
        assert not result.converged
        # The oracle's distance is the minimum: nobody beats it, and each solve ends at it.
        assert result.error_m >= oracle.distance_m - 1e-12
        assert np.hypot(*(result.foot_xz_m - oracle.foot_xz_m)) <= REACH_TOLERANCE_M, name
        feet.append(result.foot_xz_m)
    assert np.max(np.ptp(np.array(feet), axis=0)) <= REACH_TOLERANCE_M


def test_the_straight_knee_saddle_is_escaped():
    # Start with the knee straight (J singular, Jᵀe = 0 for a target straight below the hip but closer):
    # no first-order move helps; the null-space probe bends the knee and the solve then converges.
    q_start = np.array([-0.3, 0.0])
    target = 0.6 * LEG.forward(q_start) / np.hypot(*LEG.forward(q_start))
    for name, method in METHODS.items():
        result = solve_ik(KIN, method, q_start, target)
        assert result.converged and result.error_m <= REACH_TOLERANCE_M, name


def test_four_joint_stance_relative_problem_reaches_reachable_targets():
    kin = crane_swing_foot_from_stance_foot()
    limits = kin.joint_limits()
    method = make_method("qp-daqp", limits=limits)
    rng = np.random.default_rng(7)
    for _ in range(20):
        target = kin.position(rng.uniform(limits.lower_rad, limits.upper_rad))
        result = solve_ik(kin, method, rng.uniform(limits.lower_rad, limits.upper_rad), target)
        assert result.converged and result.error_m <= REACH_TOLERANCE_M
        assert limits.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD


def test_ik_solver_warm_starts_from_its_last_solution():
    ik = IKSolver(KIN, make_method("qp-daqp", limits=LIMITS), q_start_rad=[-0.3, 0.4])
    first = ik.solve(LEG.forward([-0.4, 0.6]))
    assert first.converged and np.allclose(ik.q_rad, first.q_rad)
    # A target 1 mm away (one 1 kHz tick of a 1 m/s swing) converges in at most 3 steps.
    nearby = ik.solve(LEG.forward([-0.4, 0.6]) + [1e-3, 0.0])
    assert nearby.converged and nearby.iterations <= 3


def test_paper_phi_iteration_crosses_the_limit_it_is_supposed_to_hold():
    # Target needs the knee at 115° (> 100°). With a small gain Φ is negligible and eq. 10 converges to
    # the unconstrained solution, outside the limits; the solve reports it reached the target.
    target = LEG.forward([-0.6, np.deg2rad(115.0)])
    result = solve_ik(
        KIN, make_method("dls-phi", limits=LIMITS, damping=0.01, phi_gain=1e-3), [-0.5, 0.9], target
    )
    assert result.converged
    assert np.rad2deg(result.q_rad[1]) == pytest.approx(115.0, abs=1e-4)
    assert LIMITS.violation_rad(result.q_rad) == pytest.approx(np.deg2rad(15.0), abs=1e-5)


def test_ik_solver_tracks_a_swing_at_1khz_and_flags_the_ticks_it_cannot_reach():
    # A swing whose lift-off lies behind the hip, out of reach with the paper's hip range [−90°, 0°]:
    # every tick must end at the closed-form best feasible point, with the right verdict.
    from crane_ik.swing_trajectory import SwingTrajectory

    traj = SwingTrajectory((-0.14, -0.68), (0.14, -0.65), 0.35, clearance_m=0.04, obstacle_height_m=-0.65)
    ik = IKSolver(KIN, make_method("qp-daqp", limits=LIMITS), q_start_rad=[-0.3, 0.6])
    verdicts = []
    for t in np.arange(0.0, 0.35, 1e-3):
        target = traj.position(t)
        result = ik.solve(target)
        oracle = LEG.closest_feasible(target, LIMITS)
        assert abs(result.error_m - oracle.distance_m) <= REACH_TOLERANCE_M
        assert LIMITS.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD
        assert result.reachable is oracle.reachable
        verdicts.append(oracle.reachable)
    assert 0 < verdicts.count(False) < len(verdicts)  # both kinds of tick occur


# --- an IK that recovers and tells the truth ---------------------------------------------------------------

FAR_TARGET_M = np.array([15_700.0, 0.0])  # 15.7 km: a badly scaled QP that exhausts ProxQP's iterations
ORDINARY_TARGET_M = 1.31 * np.array([np.cos(-1.2), np.sin(-1.2)])  # 1.31 m: out of reach, an ordinary QP


@pytest.mark.parametrize("name", [*QP_METHODS, "qp-proxqp", "dls", "dls-clip", "dls-barrier", "dls-phi"])
def test_a_persistent_solver_recovers_after_a_far_target(name):
    persistent = IKSolver(KIN, make_method(name, limits=LIMITS), q_start_rad=[-0.3, 0.6], max_iterations=100)
    far = persistent.solve(FAR_TARGET_M)  # a status, never an exception
    assert far.reachable is not True
    start = persistent.q_rad.copy()
    assert LIMITS.violation_rad(start) == 0.0  # the next warm start is inside the box (dls-phi leaves it)
    after = persistent.solve(ORDINARY_TARGET_M)
    fresh = solve_ik(KIN, make_method(name, limits=LIMITS), start, ORDINARY_TARGET_M, max_iterations=100)
    assert after.status is fresh.status, (name, after, fresh)
    np.testing.assert_allclose(after.foot_xz_m, fresh.foot_xz_m, atol=1e-6)


def test_a_backend_that_fails_twice_ends_with_a_status(monkeypatch):
    from crane_ik.exceptions import SolverFailedError
    from crane_ik.methods.qp import DaqpBoxQP

    method = make_method("qp-daqp", limits=LIMITS)
    calls = {"n": 0}

    def failing(self, *args):
        calls["n"] += 1
        raise SolverFailedError("DAQP failed")

    monkeypatch.setattr(DaqpBoxQP, "solve_box_qp", failing)
    result = solve_ik(KIN, method, [-0.3, 0.6], [0.1, -0.6])
    assert result.status is SolveStatus.SOLVER_FAILED and result.reachable is None
    assert calls["n"] == 2  # the step is retried once after a reset


#: Reachable targets on the boundary of the workspace: the straight knee (the singularity and the knee's
#: lower limit) and each hip limit; the verdict must be "reachable" for every limit-respecting method
#: (not dls-barrier: its barrier keeps the joints off the limits by design, 2e-5 m short there).
BOUNDARY_JOINTS_RAD = [
    (-0.6, 0.0),
    (-1.2, 0.0),
    (float(LIMITS.lower_rad[0]), 0.7),
    (float(LIMITS.upper_rad[0]), 0.7),
    (-0.4, float(LIMITS.upper_rad[1])),
    (float(LIMITS.lower_rad[0]), 0.0),
]


@pytest.mark.parametrize("name", [*QP_METHODS, "dls-clip"])
@pytest.mark.parametrize("q_target", BOUNDARY_JOINTS_RAD, ids=lambda q: f"q=({q[0]:.3f},{q[1]:.3f})")
def test_reachable_targets_on_the_boundary_get_the_reachable_verdict(name, q_target):
    target = LEG.forward(np.array(q_target))
    assert LEG.closest_feasible(target, LIMITS).reachable
    result = solve_ik(KIN, make_method(name, limits=LIMITS), [-0.3, 0.6], target, max_iterations=100)
    assert result.reachable is True, (name, q_target, result)
    assert result.error_m <= REACH_TOLERANCE_M
    assert LIMITS.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD


def test_verdicts_never_contradict_the_oracle_on_seeded_targets():
    # 1,000 seeded targets within 1.2 m of the hip from random starts (an audit of 10,000 ran the same check):
    # a reachable verdict only for reachable targets and vice versa, never closer than the true closest
    # feasible point, always inside the limits. An unreachable answer may be a local corner
    # (docs/ik.md, "Statuses").
    rng = np.random.default_rng(0)
    method = make_method("qp-daqp", limits=LIMITS)
    undecided = local = 0
    for _ in range(1000):
        q0 = rng.uniform(LIMITS.lower_rad, LIMITS.upper_rad)
        radius, angle = rng.uniform(0.0, 1.2), rng.uniform(-np.pi, np.pi)
        target = radius * np.array([np.cos(angle), np.sin(angle)])
        oracle = LEG.closest_feasible(target, LIMITS)
        result = solve_ik(KIN, method, q0, target, max_iterations=100)
        assert LIMITS.violation_rad(result.q_rad) <= LIMIT_TOLERANCE_RAD
        assert result.error_m >= oracle.distance_m - 1e-9
        if result.reachable is None:
            undecided += 1
            continue
        assert result.reachable is oracle.reachable, (target, q0, result, oracle)
        local += (not oracle.reachable) and result.error_m > oracle.distance_m + 1e-3
    assert undecided <= 50 and local <= 200  # measured: 2.1 % undecided, 13.6 % local corners
