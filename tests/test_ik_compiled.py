"""IKSolver's compiled path (crane_ik.compiled) against its Python iteration, on the same problems."""

from __future__ import annotations

import numpy as np
import pytest

from crane_ik.benchmark import bolt_robot, crane_robot, draw_problems
from crane_ik.exceptions import InvalidOptionError
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.solve import IKSolver, SolveStatus, make_method


def _solvers(robot, **kw):
    method = lambda: make_method("qp-daqp", limits=robot.limits)  # noqa: E731
    start = np.array([0.0, 0.3])
    return (
        IKSolver(robot.kinematics, method(), start, compiled=True, **kw),
        IKSolver(robot.kinematics, method(), start, compiled=False, **kw),
    )


def test_compiled_solves_equal_the_python_iteration_on_seeded_targets():
    """1000 seeded targets (reachable and not) from seeded starts: same joints to 1e-9 rad, same status,
    same iteration count; the solves that need the saddle probe go to Python and agree too."""
    robot = crane_robot()
    problems = draw_problems(robot, 1000, seed=7)
    fast, python = _solvers(robot, tolerance_m=1e-9, max_iterations=100)
    assert fast.is_compiled and not python.is_compiled
    statuses = set()
    for q0, target in zip(problems.starts_rad, problems.targets_m, strict=True):
        a, b = fast.solve(target, q0), python.solve(target, q0)
        np.testing.assert_allclose(a.q_rad, b.q_rad, rtol=0, atol=1e-9)
        assert a.status is b.status, (target, a.status, b.status)
        assert a.iterations == b.iterations
        assert a.error_m == pytest.approx(b.error_m, abs=1e-12)
        np.testing.assert_allclose(a.foot_xz_m, b.foot_xz_m, rtol=0, atol=1e-12)
        statuses.add(a.status)
    assert SolveStatus.CONVERGED in statuses and SolveStatus.UNREACHABLE in statuses  # both paths ran


def test_warm_started_swing_equals_python():
    """A swing path solved call after call from each solver's own warm start, at a changing pitch."""
    fast_kin, python_kin = crane_swing_foot_from_hip("right"), crane_swing_foot_from_hip("right")
    limits = fast_kin.joint_limits()
    fast = IKSolver(fast_kin, make_method("qp-daqp", limits=limits), np.array([0.0, 0.3]), compiled=True)
    python = IKSolver(python_kin, make_method("qp-daqp", limits=limits), np.array([0.0, 0.3]), compiled=False)
    reference = np.zeros(7)
    for s in np.linspace(0.0, 1.0, 350):
        reference[2] = 0.2 * np.sin(3 * s)
        fast_kin.set_reference_configuration(reference)
        python_kin.set_reference_configuration(reference)
        target = np.array([-0.2 + 0.45 * s, -0.64 + 0.06 * np.sin(np.pi * s)])
        a, b = fast.solve(target), python.solve(target)
        np.testing.assert_allclose(a.q_rad, b.q_rad, rtol=0, atol=1e-9)
        assert a.status is b.status
    np.testing.assert_allclose(fast.q_rad, python.q_rad, rtol=0, atol=1e-9)


def test_a_leg_without_compiled_form_is_said_so():
    robot = bolt_robot()
    method = make_method("qp-daqp", limits=robot.limits)
    assert not IKSolver(robot.kinematics, method, np.zeros(2)).is_compiled  # auto: Python
    with pytest.raises(InvalidOptionError, match="no compiled IK for this solver"):
        IKSolver(robot.kinematics, method, np.zeros(2), compiled=True)
    crane = crane_robot()
    with pytest.raises(InvalidOptionError, match="qp-daqp"):
        IKSolver(crane.kinematics, make_method("qp-osqp", limits=crane.limits), np.zeros(2), compiled=True)


def test_compiled_solver_still_checks_its_inputs():
    from crane_ik.exceptions import InvalidTargetError, StartOutsideLimitsError

    robot = crane_robot()
    fast, _ = _solvers(robot)
    with pytest.raises(InvalidTargetError):
        fast.solve(np.array([np.nan, 0.1]))
    with pytest.raises(StartOutsideLimitsError):
        fast.solve(np.array([0.0, -0.5]), np.array([0.0, -1.0]))
