"""crane_ik.methods: each step rule against its formula, the box QP against an independent bounded
least-squares solver, and what the paper's Φ really does."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS, JointLimits
from crane_ik.exceptions import InvalidOptionError
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.methods.barrier import chan_dubey_gradient
from crane_ik.methods.base import StepStatus
from crane_ik.methods.phi import paper_phi_diagonal
from crane_ik.solve import make_method

LIMITS = PAPER_SWING_LEG_LIMITS
QP_METHODS = ["qp-daqp", "qp-proxsuite", "qp-osqp", "qp-quadprog", "qp-proxqp"]
#: The box must hold to this [rad] (the QP methods' guarantee).
LIMIT_TOLERANCE_RAD = 1e-9


def random_problems(n, seed=0):
    rng = np.random.default_rng(seed)
    for i in range(n):
        q = rng.uniform(LIMITS.lower_rad, LIMITS.upper_rad)
        if i % 4 == 0:
            q[1] = 0.0  # straight knee: on the lower limit and singular
        _, jac = crane_swing_foot_from_hip().position_and_jacobian(q)
        yield q, jac, rng.normal(size=2) * rng.choice([1e-3, 0.05, 0.5])


def test_dls_is_eq6():
    q = np.array([-0.4, 0.8])
    _, jac = crane_swing_foot_from_hip().position_and_jacobian(q)
    e = np.array([0.02, -0.01])
    method = make_method("dls", damping=0.05, lm_damping=0.0)
    step, status = method.increment(q, jac, e)
    expected = np.linalg.inv(jac.T @ jac + 0.05**2 * np.eye(2)) @ jac.T @ e
    assert status is StepStatus.OK
    assert np.allclose(step, expected, atol=1e-15, rtol=1e-12)


def test_undamped_dls_is_the_direct_inverse_and_reports_a_singular_matrix():
    q = np.array([-0.4, 0.8])
    _, jac = crane_swing_foot_from_hip().position_and_jacobian(q)
    e = np.array([0.02, -0.01])
    direct = make_method("dls", damping=0.0, lm_damping=0.0)
    assert np.allclose(direct.increment(q, jac, e)[0], np.linalg.solve(jac, e), rtol=1e-10, atol=0)
    singular = np.array([[1.0, 2.0], [0.5, 1.0]])  # rank 1, exactly representable
    step, status = direct.increment(q, singular, e)
    assert status is StepStatus.SINGULAR
    assert np.allclose(step, np.linalg.pinv(singular) @ e, atol=1e-14)


def test_lm_damping_adds_mu_times_squared_error():
    jac = np.array([[0.3, 0.1], [0.2, 0.4]])
    e = np.array([0.1, 0.2])
    method = make_method("dls", damping=0.01, lm_damping=2.0)
    expected = np.linalg.solve(jac.T @ jac + (0.01**2 + 2.0 * 0.05) * np.eye(2), jac.T @ e)
    assert np.allclose(method.increment(np.zeros(2), jac, e)[0], expected, rtol=1e-12, atol=0)
    assert np.allclose(
        method.increment(np.zeros(2), jac, e, damping_scale=3.0)[0],
        np.linalg.solve(jac.T @ jac + 3 * (0.01**2 + 0.1) * np.eye(2), jac.T @ e),
        rtol=1e-12,
        atol=0,
    )


# --- the paper's Φ (eq. 10, 13, 14) -------------------------------------------------------------------

HAND_LIMITS = JointLimits(np.array([0.0, -1.0]), np.array([2.0, 1.0]))


@pytest.mark.parametrize(
    ("q", "gain", "phi"),
    [
        # φ = k (q − qmin)(qmax − q), worked by hand:
        ((1.0, 0.0), 1.0, (1.0 * 1.0, 1.0 * 1.0)),  # mid-range of both: (1)(1), (1)(1)
        ((0.5, 0.5), 2.0, (2 * 0.5 * 1.5, 2 * 1.5 * 0.5)),  # 1.5, 1.5
        ((0.0, 1.0), 3.0, (0.0, 0.0)),  # on a limit: zero
        ((2.5, -1.5), 1.0, (2.5 * -0.5, -0.5 * 2.5)),  # outside: negative
    ],
)
def test_phi_diagonal_matches_hand_computed_values(q, gain, phi):
    assert np.allclose(paper_phi_diagonal(np.array(q), HAND_LIMITS, gain), phi, atol=1e-15)


def test_dls_phi_step_matches_eq10_on_a_hand_computed_case():
    # J = I, e = (1, 1), λ = 0.5 (λ² = 0.25), k = 1, q = (1, 0) at mid-range → Φ = diag(1, 1):
    # Δq = (I + 0.25 I + I)⁻¹ e = e / 2.25.
    method = make_method("dls-phi", limits=HAND_LIMITS, damping=0.5, phi_gain=1.0)
    step, status = method.increment(np.array([1.0, 0.0]), np.eye(2), np.array([1.0, 1.0]))
    assert status is StepStatus.OK
    assert np.allclose(step, [1 / 2.25, 1 / 2.25], atol=1e-15)
    # At q = (2, 0.5): φ = (0, 1·1.5·0.5 = 0.75) → Δq = (1/1.25, 1/2.0).
    step, _ = method.increment(np.array([2.0, 0.5]), np.eye(2), np.array([1.0, 1.0]))
    assert np.allclose(step, [1 / 1.25, 1 / 2.0], atol=1e-15)
    # Outside, q = (3, 0): φ_1 = 1·3·(−1) = −3 → matrix diag(1 + 0.25 − 3, 2.25): indefinite, step −1/1.75.
    step, status = method.increment(np.array([3.0, 0.0]), np.eye(2), np.array([1.0, 1.0]))
    assert status is StepStatus.INDEFINITE
    assert np.allclose(step, [1 / -1.75, 1 / 2.25], atol=1e-15)


def test_phi_is_largest_mid_range_zero_at_the_limits_and_negative_outside():
    lo, hi = LIMITS.lower_rad[1], LIMITS.upper_rad[1]
    knees = np.linspace(lo - 0.5, hi + 0.5, 2001)
    phi = np.array([paper_phi_diagonal(np.array([-0.5, k]), LIMITS, 1.0)[1] for k in knees])
    assert knees[np.argmax(phi)] == pytest.approx(0.5 * (lo + hi), abs=2e-3)
    assert np.max(phi) == pytest.approx((hi - lo) ** 2 / 4, rel=1e-6)
    assert paper_phi_diagonal(np.array([-0.5, hi]), LIMITS, 1.0)[1] == 0.0
    assert np.all(phi[knees > hi] < 0) and np.all(phi[knees < lo] < 0)
    # So it is *not* a barrier: a barrier grows towards the limit; Φ shrinks there.
    near = paper_phi_diagonal(np.array([-0.5, hi - 0.01]), LIMITS, 1.0)[1]
    mid = paper_phi_diagonal(np.array([-0.5, 0.5 * (lo + hi)]), LIMITS, 1.0)[1]
    span = hi - lo
    assert near / mid == pytest.approx(4 * 0.01 * (span - 0.01) / span**2, rel=1e-12)  # ≈ 0.023
    assert near < 0.03 * mid


def test_phi_never_changes_the_fixed_point():
    # Damping scales the step but Δq = 0 only where Jᵀe = 0, for every gain: at the unconstrained
    # solution beyond the knee limit the Φ step is exactly zero, so the iteration can rest there.
    kin = crane_swing_foot_from_hip()
    q_beyond = np.array([-0.6, np.deg2rad(115.0)])
    target = kin.position(q_beyond)
    _, jac = kin.position_and_jacobian(q_beyond)
    for gain in (1e-3, 0.1, 1.0, 10.0):
        method = make_method("dls-phi", limits=LIMITS, damping=0.01, phi_gain=gain)
        step, _ = method.increment(q_beyond, jac, target - kin.position(q_beyond))
        assert np.max(np.abs(step)) < 1e-15


# --- barrier and clip ---------------------------------------------------------------------------------


def test_chan_dubey_gradient_sign_and_blow_up():
    grad = chan_dubey_gradient(np.array([-0.01, 1.7]), LIMITS)
    assert grad[0] > 0 and grad[1] > 0  # both near their upper limits
    assert chan_dubey_gradient(np.array([-np.pi / 4, np.deg2rad(50)]), LIMITS) == pytest.approx(
        [0.0, 0.0], abs=1e-12
    )
    assert np.isinf(chan_dubey_gradient(np.array([0.0, 0.0]), LIMITS)).all()


@pytest.mark.parametrize("name", ["dls-barrier", "dls-clip"])
def test_barrier_and_clip_keep_every_step_inside(name):
    method = make_method(name, limits=LIMITS, damping=1e-3)
    for q, jac, e in random_problems(200, seed=4):
        step, _ = method.increment(q, jac, e)
        q_new = q + step
        assert LIMITS.violation_rad(q_new) == 0.0
        if name == "dls-barrier":
            # strictly inside for every joint that started strictly inside
            inside = (q > LIMITS.lower_rad) & (q < LIMITS.upper_rad)
            assert np.all(
                (q_new[inside] > LIMITS.lower_rad[inside]) & (q_new[inside] < LIMITS.upper_rad[inside])
            )


def test_barrier_lets_a_joint_leave_its_limit_but_not_push_into_it():
    method = make_method("dls-barrier", limits=LIMITS, damping=1e-3)
    kin = crane_swing_foot_from_hip()
    q = np.array([-0.5, 0.0])  # knee on its lower limit
    inward = kin.position(np.array([-0.5, 0.6]))  # needs the knee to bend: allowed
    step, _ = method.increment(q, kin.position_and_jacobian(q)[1], inward - kin.position(q))
    assert step[1] >= 0.0


# --- the box QP ---------------------------------------------------------------------------------------


def bounded_least_squares(q, jac, e, damping_squared):
    """Independent oracle: min ‖[J; λI] Δq − [e; 0]‖² s.t. box, by scipy's bounded least squares."""
    a = np.vstack((jac, np.sqrt(damping_squared) * np.eye(2)))
    b = np.concatenate((e, np.zeros(2)))
    lower, upper = LIMITS.lower_rad - q, LIMITS.upper_rad - q
    return lsq_linear(a, b, bounds=(lower, upper + 1e-300), method="bvls", tol=1e-15).x


@pytest.mark.parametrize("name", QP_METHODS)
def test_box_qp_matches_bounded_least_squares_and_holds_the_box(name):
    method = make_method(name, limits=LIMITS, damping=1e-2, lm_damping=0.0)
    worst_raw, worst_diff = 0.0, 0.0
    for q, jac, e in random_problems(150, seed=5):
        step, status = method.increment(q, jac, e)
        expected = bounded_least_squares(q, jac, e, 1e-4)
        worst_diff = max(worst_diff, float(np.max(np.abs(step - expected))))
        assert LIMITS.violation_rad(q + step) <= LIMIT_TOLERANCE_RAD
        worst_raw = max(worst_raw, method.last_raw_violation_rad)
        active = (step - (LIMITS.lower_rad - q) <= 1e-12) | ((LIMITS.upper_rad - q) - step <= 1e-12)
        assert (status is StepStatus.LIMITED) == bool(np.any(active))
    # Every backend, on its own (before the final projection), holds the box to 1e-9 rad.
    assert worst_raw <= LIMIT_TOLERANCE_RAD
    # DAQP and quadprog are exact active-set solvers (1e-12 rad). ProxQP (eps 1e-12) and OSQP (eps 1e-10)
    # stop at a residual; with the smallest Hessian eigenvalue ≥ λ² = 1e-4 (the straight knee is
    # singular) OSQP's bound is eps / λ² = 1e-6 rad; ProxQP's (1e-8) is eaten by its warm start from the
    # previous, unrelated problem, measured at 9e-8 rad: both are held to 1e-6 rad.
    tolerance = 1e-12 if name in ("qp-daqp", "qp-quadprog") else 1e-6
    assert worst_diff <= tolerance


def test_qp_needs_positive_damping_and_limits():
    with pytest.raises(InvalidOptionError, match="damping > 0"):
        make_method("qp-daqp", limits=LIMITS, damping=0.0)
    with pytest.raises(InvalidOptionError, match="needs joint limits"):
        make_method("qp-daqp")
    with pytest.raises(InvalidOptionError, match=">= 0"):
        make_method("dls", damping=-1.0)
    with pytest.raises(InvalidOptionError, match="boundary_fraction"):
        make_method("dls-barrier", limits=LIMITS, boundary_fraction=1.0)


def test_qp_backends_keep_a_persistent_workspace_and_reset_drops_it():
    method = make_method("qp-daqp", limits=LIMITS)
    q, jac, e = next(random_problems(1, seed=6))
    method.increment(q, jac, e)
    workspace = method._model
    method.increment(q, jac, e * 0.5)
    assert method._model is workspace
    method.reset()
    assert method._model is not workspace
    assert make_method("qp-daqp", limits=LIMITS).persistent
    assert not make_method("qp-quadprog", limits=LIMITS).persistent
