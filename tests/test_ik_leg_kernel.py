"""The swing leg's box-QP IK iteration as a kernel (crane_ik.kernels.leg_ik): compiled by numba it is bit
for bit the same function run as plain Python, it is what IKSolver's compiled path (crane_ik.compiled)
returns, and it equals the Python iteration (IKSolver without its compiled path, DAQP for the QP) to
1e-9 rad; its 2-variable box QP is DAQP's answer."""

from __future__ import annotations

import numpy as np
import pytest

from crane_ik.benchmark import crane_robot, draw_problems
from crane_ik.compiled import leg_ik_record, measured_leg_lengths
from crane_ik.kernels.leg_ik import LEG_IK
from crane_ik.kinematics import CRANE_PITCH_INDEX
from crane_ik.solve import IKSolver, SolveStatus, make_method

pytest.importorskip("numba")

STATUSES = (SolveStatus.CONVERGED, SolveStatus.MAX_ITERATIONS, SolveStatus.REACHED)


@pytest.fixture(scope="module")
def k():
    from crane_ik.kernels import kernels

    return kernels()


@pytest.fixture(scope="module")
def py():
    from crane_ik.kernels import kernels

    return kernels(compiled=False)


@pytest.mark.parametrize("max_iterations", [100, 2])
def test_leg_ik_kernel_equals_the_uncompiled_kernel_and_the_python_iteration(k, py, max_iterations):
    robot = crane_robot()
    problems = draw_problems(robot, 1000, seed=7)
    method = lambda: make_method("qp-daqp", limits=robot.limits)  # noqa: E731
    start = np.array([0.0, 0.3])
    fast = IKSolver(robot.kinematics, method(), start, compiled=True, max_iterations=max_iterations)
    python = IKSolver(robot.kinematics, method(), start, compiled=False, max_iterations=max_iterations)
    compiled_leg = fast._compiled
    assert compiled_leg is not None and not python.is_compiled
    thigh, shank = measured_leg_lengths(robot.kinematics)
    rec = leg_ik_record(fast, thigh, shank)
    assert rec.dtype == LEG_IK and rec.tobytes() == compiled_leg.record.tobytes()
    assert int(rec[0]["max_iterations"]) == max_iterations
    dicts = [{name: rec[0][name].tolist() for name in LEG_IK.names}]
    q_full = robot.kinematics._q_full
    origin, pitch = np.array((q_full[0], q_full[1])), float(q_full[CRANE_PITCH_INDEX])
    decided, handed_back, statuses = 0, 0, set()
    for q0, target in zip(problems.starts_rad, problems.targets_m, strict=True):
        rel = np.asarray(target, dtype=float) - origin
        q_fast, q_slow = np.array(q0, dtype=float), [float(v) for v in q0]
        out_fast, out_slow = np.zeros(5), [0.0] * 5
        code = k.leg_ik_solve(rec, pitch, rel, q_fast, out_fast, np.zeros(12))
        assert py.leg_ik_solve(dicts, pitch, rel.tolist(), q_slow, out_slow, [0.0] * 12) == code
        wrapped = compiled_leg.solve(np.asarray(target, dtype=float), np.asarray(q0, dtype=float))
        if code:
            handed_back += 1
            assert wrapped is None
            continue
        decided += 1
        # Compiled and uncompiled, bit for bit.
        assert np.array_equal(q_fast, q_slow) and np.array_equal(out_fast, out_slow)
        # IKSolver's compiled path returns the kernel's answer, bit for bit.
        assert np.array_equal(q_fast, wrapped.q_rad)
        assert STATUSES[int(out_fast[0])] is wrapped.status and int(out_fast[1]) == wrapped.iterations
        assert out_fast[2] == wrapped.error_m
        assert np.array_equal(out_fast[3:] + origin, wrapped.foot_xz_m)
        # The Python iteration (DAQP), to 1e-9 rad.
        b = python.solve(target, q0)
        np.testing.assert_allclose(q_fast, b.q_rad, rtol=0, atol=1e-9)
        assert STATUSES[int(out_fast[0])] is b.status and int(out_fast[1]) == b.iterations
        statuses.add(int(out_fast[0]))
    if max_iterations == 100:  # the unreachable targets end in the saddle probe: handed back
        assert decided > 500 and handed_back > 0 and statuses == {0}
    else:  # two steps: converged, max-iterations and reached, all decided by the kernel
        assert decided == 1000 and statuses == {0, 1, 2}


def test_box_qp2_compiled_equals_uncompiled(k, py):
    """Bit for bit on random strictly convex boxes (DAQP's answer: the next test)."""
    rng = np.random.default_rng(5)
    for _ in range(2000):
        a = rng.normal(size=(2, 2))
        h = a @ a.T + 1e-3 * np.eye(2)
        f, lo = rng.normal(size=2), rng.uniform(-1.0, 0.0, 2)
        hi = lo + rng.uniform(0.0, 1.5, 2)
        args = (*h.ravel().tolist(), *f.tolist(), *lo.tolist(), *hi.tolist())
        assert k.box_qp2(*args) == py.box_qp2(*args)


def test_box_qp2_is_daqps_answer(k, py):
    """The compiled (and uncompiled) box QP against DAQP on badly and well scaled problems: inside the box,
    DAQP's minimiser to 1e-9 (relative)."""
    daqp = pytest.importorskip("daqp")

    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3000):
        jac = rng.normal(size=(2, 2)) * rng.choice([1e-3, 1.0, 10.0])
        hessian = np.ascontiguousarray(jac.T @ jac + rng.uniform(1e-8, 1e-2) * np.eye(2))
        linear = rng.normal(size=2) * rng.choice([1e-3, 1.0])
        lower = -rng.uniform(0.0, 1.0, 2) * rng.choice([1e-3, 1.0])
        upper = rng.uniform(0.0, 1.0, 2) * rng.choice([1e-3, 1.0])
        args = (*hessian.ravel().tolist(), *linear.tolist(), *lower.tolist(), *upper.tolist())
        x = np.array(k.box_qp2(*args))
        assert tuple(x.tolist()) == tuple(py.box_qp2(*args))
        ref, _, flag, _ = daqp.solve(
            hessian, linear, np.zeros((0, 2)), upper, lower, np.zeros(2, dtype=np.int32)
        )
        assert flag > 0
        assert np.all(x >= lower) and np.all(x <= upper)
        worst = max(worst, float(np.max(np.abs(x - ref))) / max(1.0, float(np.max(np.abs(ref)))))
    assert worst <= 1e-9, worst
