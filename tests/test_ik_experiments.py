"""crane_ik.experiments: the paper's §4.1 results as checked facts (Fig. 3–6), and what Φ does."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from crane_ik.experiments import (  # noqa: E402
    constraint_experiment,
    phi_iterations,
    plot_joint_velocities,
    plot_knee_references,
    plot_phi_iterations,
    plot_phi_profile,
    singularity_experiment,
)

LIMIT_TOLERANCE_RAD = 1e-9


@pytest.fixture(scope="module")
def singularity():
    return singularity_experiment()


@pytest.fixture(scope="module")
def singularity_past_reach():
    return singularity_experiment(beyond_reach_m=0.002)


@pytest.fixture(scope="module")
def constraints():
    return constraint_experiment()


def test_dls_bounds_the_joint_velocities_the_direct_inverse_lets_grow(singularity):
    # Fig. 3 vs Fig. 4: driving the knee to 0, DLS (λ = 0.05) keeps q̇ several times lower.
    assert np.max(singularity.direct.max_speed_radps) > 3.0 * np.max(singularity.dls.max_speed_radps)
    assert np.min(singularity.direct.q_rad[:, 1]) < 1e-3  # the direct inverse does reach the straight knee
    # DLS pays with a tracking lag near the singularity but still ends close (≤ 1 mm).
    assert singularity.dls.error_m[-1] < 1e-3


def test_a_target_just_past_full_extension_makes_the_direct_inverse_chatter(singularity_past_reach):
    direct, dls = singularity_past_reach.direct, singularity_past_reach.dls
    held = direct.time_s > 0.7  # the target has arrived and is held
    # The undamped Newton map has no fixed point on a target it cannot reach: its knee reference keeps
    # jumping ("severe shaking"; chaotic, so only its size is checked): a median jump above 0.05 rad per
    # 1 ms tick (50 rad/s) while the target is held, where DLS moves below 1 rad/s.
    assert np.median(np.abs(np.diff(direct.q_rad[held, 1]))) > 0.05
    assert np.max(direct.max_speed_radps) > 100.0 * np.max(dls.max_speed_radps)
    assert np.max(np.abs(dls.qdot_radps[held])) < 1.0


def test_limit_enforcing_methods_hold_q4_at_100_degrees_and_the_others_do_not(constraints):
    for name in ("dls-barrier", "dls-clip", "qp-daqp", "qp-proxsuite", "qp-osqp", "qp-quadprog"):
        assert constraints.max_violation_rad(name) <= LIMIT_TOLERANCE_RAD, name
    # Plain DLS follows the target to the unconstrained 115°; the paper's Φ form also crosses the limit.
    assert np.rad2deg(np.max(constraints.runs["dls"].q_rad[:, 1])) == pytest.approx(115.0, abs=1e-3)
    assert np.rad2deg(constraints.max_violation_rad("dls-phi")) > 10.0
    # The exact QPs agree and end at the closest feasible point, with the knee on its limit.
    finals = np.array(
        [constraints.runs[n].q_rad[-1] for n in ("qp-daqp", "qp-proxsuite", "qp-osqp", "qp-quadprog")]
    )
    assert np.ptp(finals, axis=0).max() < 1e-6
    assert finals[0, 1] == pytest.approx(constraints.limits.upper_rad[1], abs=1e-12)


def test_phi_gain_sweep_small_gains_cross_mid_gains_diverge_large_gains_crawl():
    result = phi_iterations(gains=(1e-3, 1.0, 10.0), iterations=200)
    limit = result.limits.upper_rad[1]
    small, mid, large = result.q_rad
    assert small[-1, 1] == pytest.approx(np.deg2rad(115.0), abs=1e-6)  # converged beyond the limit
    assert np.any(result.indefinite[1]) and result.error_m[1][-1] > 0.1  # indefinite matrix, divergence
    assert np.max(large[:, 1]) > limit  # crawls, but still crosses
    assert np.any(result.indefinite[2])


def test_plots_return_their_figures(singularity, constraints):
    fig, axes = plt.subplots(1, 4)
    assert plot_joint_velocities(singularity.direct, axes[0]) is fig
    assert plot_knee_references(constraints, axes[1]) is fig
    assert plot_phi_profile(axes[2]) is fig
    assert plot_phi_iterations(phi_iterations(gains=(0.1,), iterations=5), axes[3]) is fig
    plt.close(fig)
