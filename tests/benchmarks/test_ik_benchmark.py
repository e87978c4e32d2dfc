"""pytest-benchmark timings of one IK step and one full solve per method (never asserted).

Run: ``pytest tests/benchmarks/test_ik_benchmark.py --benchmark-enable``.
"""

import numpy as np
import pytest

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS
from crane_ik.analytic import TwoLinkLeg
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.solve import COMPARED_METHODS, make_method, solve_ik

METHODS = list(COMPARED_METHODS)
KIN = crane_swing_foot_from_hip()
LEG = TwoLinkLeg(0.401, 0.300)
Q_START = np.array([-0.3, 0.4])
TARGET = LEG.forward([-0.45, 0.7])


@pytest.mark.parametrize("name", METHODS)
def test_ik_step(benchmark, name):
    benchmark.group = "ik step (FK + Jacobian + Δq), CRANE swing leg"
    method = make_method(name, limits=PAPER_SWING_LEG_LIMITS)

    def step():
        foot, jac = KIN.position_and_jacobian(Q_START)
        return method.increment(Q_START, jac, TARGET - foot)

    benchmark(step)


@pytest.mark.parametrize("name", [m for m in METHODS if m != "dls-phi"])
def test_ik_solve(benchmark, name):
    benchmark.group = "ik solve to 1e-9 m, CRANE swing leg"
    method = make_method(name, limits=PAPER_SWING_LEG_LIMITS)
    result = benchmark(solve_ik, KIN, method, Q_START, TARGET)
    assert result.converged  # correctness only; no timing is asserted


def test_fk_jacobian_floor(benchmark):
    benchmark.group = "ik step (FK + Jacobian + Δq), CRANE swing leg"
    benchmark(KIN.position_and_jacobian, Q_START)


def test_pink_step(benchmark):
    benchmark.group = "ik step (FK + Jacobian + Δq), CRANE swing leg"
    pink = pytest.importorskip("pink")
    from pink.tasks import FrameTask

    from crane_ik.benchmark import crane_robot

    model = crane_robot().pink_model.copy()
    model.lowerPositionLimit = PAPER_SWING_LEG_LIMITS.lower_rad.copy()
    model.upperPositionLimit = PAPER_SWING_LEG_LIMITS.upper_rad.copy()
    configuration = pink.Configuration(model, model.createData(), Q_START.copy())
    task = FrameTask("right_foot", position_cost=[1.0, 0.0, 1.0], orientation_cost=0.0)
    pose = configuration.get_transform_frame_to_world("right_foot").copy()
    pose.translation = np.array([TARGET[0], 0.0, TARGET[1]])
    task.set_target(pose)

    def step():
        configuration.update(Q_START)
        velocity = pink.solve_ik(configuration, [task], dt=1.0, solver="daqp", safety_break=False)
        configuration.integrate_inplace(velocity, 1.0)

    benchmark(step)


#: A warm-started 350-tick swing (one solve per 1 kHz tick, the walker's use of IKSolver).
SWING_S = np.linspace(0.0, 1.0, 350)
SWING_PATH = np.stack([-0.15 + 0.3 * SWING_S, -0.62 + 0.05 * np.sin(np.pi * SWING_S)], axis=1)


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_iksolver_swing(benchmark, compiled):
    """``IKSolver.solve`` along a swing, Python iteration against the compiled one (mean / 350 = µs per
    solve)."""
    from crane_ik.solve import IKSolver

    benchmark.group = "IKSolver, 350-tick warm-started swing"
    limits = KIN.joint_limits()
    start = np.array([0.0, 0.3])
    solver = IKSolver(KIN, make_method("qp-daqp", limits=limits), start, compiled=compiled)

    def swing():
        solver.q_rad = start.copy()
        for target in SWING_PATH:
            result = solver.solve(target)
        return result

    result = benchmark(swing)
    assert result.converged
