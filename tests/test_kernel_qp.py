"""The contact filter's QP kernel (Goldfarb–Idnani, :mod:`crane_dynamics.kernels.qp`) against DAQP, and the
filter kernel (:mod:`crane_dynamics.kernels.contact_filter`) against the Python filter."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from crane_dynamics.fast.jit import compile_modules

daqp = pytest.importorskip("daqp")


@pytest.fixture(scope="module", params=[True, False], ids=["compiled", "python"])
def k(request):
    return compile_modules([importlib.import_module("crane_dynamics.kernels.qp")], compiled=request.param)


def _scratch(k):
    return np.zeros((6, 6)), np.zeros((k.WORK_ROWS, k.QP_MAX_N + k.QP_MAX_M)), np.zeros(7, np.int64)


def _problem(rng, weighted: bool):
    """A random 4-variable problem of the filter's shape: the torque box and up to seven rows."""
    a = rng.normal(size=(4, 4)) * rng.choice([0.1, 1.0, 10.0])
    h = a.T @ a + 1e-6 * np.eye(4) if weighted else np.eye(4)
    tau_c = rng.normal(size=4) * 5.0
    m = int(rng.integers(1, 8))
    rows = rng.normal(size=(m, 4))
    lo = rng.normal(size=m) * 3.0 - 1.0
    hi = lo + rng.uniform(0.0, 5.0, m)
    lo[rng.random(m) < 0.3] = -1e30
    hi[rng.random(m) < 0.3] = 1e30
    box = rng.uniform(1.0, 10.0, 4)
    return h, -h @ tau_c, rows, np.concatenate([-box, lo]), np.concatenate([box, hi])


@pytest.mark.parametrize("weighted", [False, True])
def test_dense_qp_is_daqps_answer_or_proves_infeasibility(k, weighted):
    """On random problems: where DAQP solves, the same minimiser (to 1e-8 relative: the weighted Hessians
    reach condition numbers of 1e8); where DAQP finds the rows infeasible, so does the kernel."""
    rng = np.random.default_rng(1 + weighted)
    hinv, work, active = _scratch(k)
    x = np.zeros(4)
    solved = infeasible = 0
    worst = 0.0
    for _ in range(400 if k.__dict__.get("compiled", True) else 150):
        h, g, rows, lo, hi = _problem(rng, weighted)
        c = np.vstack([np.eye(4), rows])
        status = k.dense_qp(h, g, c, lo, hi, len(lo), x, hinv, work, active)
        ref, _, flag, _ = daqp.solve(h, g, np.ascontiguousarray(rows), hi, lo, np.zeros(len(lo), np.int32))
        if flag > 0:
            assert status >= 0, status
            worst = max(worst, float(np.max(np.abs(x - ref))) / max(1.0, float(np.max(np.abs(ref)))))
            assert np.all(c @ x >= lo - 1e-8) and np.all(c @ x <= hi + 1e-8)
            solved += 1
        else:
            assert status == -1, (status, flag)
            infeasible += 1
    assert worst <= 1e-8, worst
    assert solved > 50 and infeasible > 10, (solved, infeasible)


def test_an_unconstrained_minimum_inside_the_rows_is_returned_at_once(k):
    hinv, work, active = _scratch(k)
    x = np.zeros(4)
    h, tau_c = np.eye(4), np.array([0.5, -0.2, 0.1, 0.0])
    c, lo, hi = np.eye(4), -np.ones(4), np.ones(4)
    assert k.dense_qp(h, -tau_c, c, lo, hi, 4, x, hinv, work, active) == 0
    assert np.array_equal(x, tau_c)


def test_a_hessian_that_is_not_positive_definite_is_refused(k):
    hinv, work, active = _scratch(k)
    x = np.zeros(4)
    h = np.diag([1.0, 1.0, -1.0, 1.0])
    assert k.dense_qp(h, np.zeros(4), np.eye(4), -np.ones(4), np.ones(4), 4, x, hinv, work, active) == -2
