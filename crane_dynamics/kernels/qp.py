"""A small dense strictly convex QP as a kernel (restricted style: :mod:`crane_dynamics.kernels`): the dual
active-set method of Goldfarb and Idnani (Math. Programming 27, 1983), for the contact filter's 4-variable
QP (:mod:`crane_dynamics.kernels.contact_filter`).

    minimise ½ xᵀ H x + gᵀ x   subject to   lo_i ≤ c_iᵀ x ≤ hi_i   (i < m),

``H`` positive definite (n × n), ``C`` (m × n) row by row; a side of ±1e30 or beyond is absent. The method
starts at the unconstrained minimum and adds the most violated constraint until none is violated, dropping
one whose multiplier would turn negative; it ends exact (up to rounding) or proves the rows infeasible.
Each iteration solves the small systems directly (n ≤ :data:`QP_MAX_N`): there is no factorisation to
update, which at this size costs less than it saves. DAQP, which the Python filter uses, is the reference
(the tests hold the two together on random problems and on every filter call of a walk).
"""

from __future__ import annotations

import math

import numpy as np

#: Variables and two-sided rows the kernel holds at most.
QP_MAX_N = 6
QP_MAX_M = 16
#: A side at or beyond this magnitude is absent.
QP_INFINITY = 1e29
#: Rows of ``dense_qp``'s float scratch.
WORK_ROWS = 8 + 2 * QP_MAX_N
#: A one-sided constraint is violated when its slack is below -QP_TOL · (1 + |b|).
QP_TOL = 1e-12


def spd_solve(a, b, n, x):
    """``x = a⁻¹ b`` for a symmetric positive definite ``a`` (its first ``n`` rows and columns), by
    Cholesky, into ``x``; ``a`` is overwritten by its factor. Returns 0, or 1 when ``a`` is not positive
    definite."""
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return 1
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= a[k, i] * x[k]
        x[i] = s / a[i, i]
    return 0


def _normal(c, k, m, n, out):
    """One-sided constraint ``k``'s normal: row ``k`` (its lower side) or minus row ``k - m`` (upper)."""
    if k < m:
        for i in range(n):
            out[i] = c[k, i]
    else:
        for i in range(n):
            out[i] = -c[k - m, i]


def _bound(lo, hi, k, m):
    return lo[k] if k < m else -hi[k - m]


def dense_qp(h, g, c, lo, hi, m, x, hinv, work, active):
    """Solve the QP (module docstring) into ``x`` (its length is the number of variables n); returns the
    iterations (≥ 0), or -1 when the rows are infeasible, -2 when ``h`` is not positive definite, -3 when
    the iterations run out.

    Args:
        h: (≥n, ≥n) Hessian; g: (≥n) linear term; c: (≥m, ≥n) rows; lo, hi: (≥m) their sides.
        hinv: (QP_MAX_N, QP_MAX_N) scratch (the inverse Hessian).
        work: (WORK_ROWS, QP_MAX_N + QP_MAX_M) scratch.
        active: (QP_MAX_N + 1) ints of scratch (the active one-sided constraints).
    """
    # Sizes from the arrays, not arguments: a constant argument would compile a specialisation of its own.
    n = len(x)
    mat = work[8 : 8 + QP_MAX_N]  # the small systems, overwritten by their factors
    nmat = work[8 + QP_MAX_N :]  # the active normals, one per row
    col = work[1]
    z = work[2]
    r = work[3]
    u = work[4]
    np_ = work[5]
    t_vec = work[6]
    rhs = work[7]
    # The inverse Hessian, column by column.
    for j in range(n):
        for i in range(n):
            for k in range(n):
                mat[i, k] = h[i, k]
            rhs[i] = 1.0 if i == j else 0.0
        if spd_solve(mat, rhs, n, col) != 0:
            return -2
        for i in range(n):
            hinv[i, j] = col[i]
    for i in range(n):
        s = 0.0
        for k in range(n):
            s -= hinv[i, k] * g[k]
        x[i] = s
    q = np.int64(0)  # not the literal 0: numba would compile the callees once more for it
    iterations = 0
    for _outer in range(4 * (m + n) + 8):
        # The most violated one-sided constraint.
        p = -1
        worst = 0.0
        for k in range(2 * m):
            b = _bound(lo, hi, k, m)
            if abs(b) >= QP_INFINITY:
                continue
            is_active = False
            for j in range(q):
                if active[j] == k:
                    is_active = True
            if is_active:
                continue
            _normal(c, k, m, n, np_)
            s = -b
            for i in range(n):
                s += np_[i] * x[i]
            if s < -QP_TOL * (1.0 + abs(b)) and s < worst:
                worst = s
                p = k
        if p < 0:
            if q > 0:
                _polish(h, hinv, g, c, lo, hi, n, m, x, active, q, nmat, mat, rhs, col, r)
            return iterations
        _normal(c, p, m, n, np_)
        bp = _bound(lo, hi, p, m)
        up = 0.0
        for _inner in range(4 * (m + n) + 8):
            iterations += 1
            # r = (Nᵀ H⁻¹ N)⁻¹ Nᵀ H⁻¹ n_p and z = H⁻¹ (n_p − N r).
            for i in range(n):
                s = 0.0
                for k in range(n):
                    s += hinv[i, k] * np_[k]
                t_vec[i] = s  # H⁻¹ n_p
            if q > 0:
                for j in range(q):
                    s = 0.0
                    for i in range(n):
                        s += nmat[j, i] * t_vec[i]
                    rhs[j] = s
                _active_gram(hinv, nmat, q, n, mat)
                if spd_solve(mat, rhs, q, r) != 0:
                    return -2
                for i in range(n):
                    col[i] = np_[i]
                    for j in range(q):
                        col[i] -= nmat[j, i] * r[j]
                for i in range(n):
                    s = 0.0
                    for k in range(n):
                        s += hinv[i, k] * col[k]
                    z[i] = s
            else:
                for i in range(n):
                    z[i] = t_vec[i]
            # The largest dual step that keeps the active multipliers ≥ 0.
            t1 = math.inf
            drop = -1
            for j in range(q):
                if r[j] > 1e-14 and u[j] / r[j] < t1:
                    t1 = u[j] / r[j]
                    drop = j
            zn = 0.0
            zz = 0.0
            tt = 0.0
            for i in range(n):
                zn += z[i] * np_[i]
                zz += z[i] * z[i]
                tt += t_vec[i] * t_vec[i]
            if q >= n or zz <= 1e-24 * tt:  # no primal step: the new row depends on the active ones
                if drop < 0:
                    return -1  # infeasible
                for j in range(q):
                    u[j] -= t1 * r[j]
                up += t1
                q = _drop(active, nmat, u, q, drop, n)
                continue
            s = -bp
            for i in range(n):
                s += np_[i] * x[i]
            t2 = -s / zn
            t = t2 if t2 < t1 else t1
            for i in range(n):
                x[i] += t * z[i]
            for j in range(q):
                u[j] -= t * r[j]
            up += t
            if t2 <= t1:
                active[q] = p
                u[q] = up
                for i in range(n):
                    nmat[q, i] = np_[i]
                q += 1
                break
            q = _drop(active, nmat, u, q, drop, n)
        else:
            return -3
    return -3


def _polish(h, hinv, g, c, lo, hi, n, m, x, active, q, nmat, mat, rhs, col, lam):
    """``x`` recomputed in one solve from the final active set (the steps' rounding does not add up):
    ``λ = (Nᵀ H⁻¹ N)⁻¹ (b + Nᵀ H⁻¹ g)``, ``x = H⁻¹ (N λ − g)``."""
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += hinv[i, k] * g[k]
        col[i] = s  # H⁻¹ g
    for j in range(q):
        s = _bound(lo, hi, active[j], m)
        for i in range(n):
            s += nmat[j, i] * col[i]
        rhs[j] = s
    _active_gram(hinv, nmat, q, n, mat)
    if spd_solve(mat, rhs, q, lam) != 0:
        return 1
    for i in range(n):
        s = -g[i]
        for j in range(q):
            s += nmat[j, i] * lam[j]
        col[i] = s
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += hinv[i, k] * col[k]
        x[i] = s
    return 0


def _active_gram(hinv, nmat, q, n, mat):
    """``mat = Nᵀ H⁻¹ N`` of the ``q`` active normals (rows of ``nmat``)."""
    for j in range(q):
        for l in range(q):
            s = 0.0
            for i in range(n):
                hn = 0.0
                for k in range(n):
                    hn += hinv[i, k] * nmat[l, k]
                s += nmat[j, i] * hn
            mat[j, l] = s


def _drop(active, nmat, u, q, j, n):
    """Remove active constraint ``j``; the new count."""
    for l in range(j, q - 1):
        active[l] = active[l + 1]
        u[l] = u[l + 1]
        for i in range(n):
            nmat[l, i] = nmat[l + 1, i]
    return q - 1
