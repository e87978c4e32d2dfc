"""Rigid plastic impact at touchdown (momentum, energy, validity).

Pre-impact states come from the default gait walking 3 steps on flat ground from ``timed_gait_start``
(the sample recorded just before each located touchdown), plus random states built in pinned
coordinates. The checks use quantities computed independently of :func:`rigid_impact`: Pinocchio's
centroidal momentum, a sum over the bodies of the hand-written reference chain, and a numpy KKT solve
with the reference mass matrix and foot Jacobian.

Tolerances: the impact map is a linear solve with a well-conditioned 9x9 KKT system (M ~ 0.01-8 kg,
|v| ~ 1 m/s), so everything is exact up to rounding, ~1e-15 relative; 1e-12 (absolute, in SI units of
the compared quantity) leaves 3 orders of margin. The reference-vs-Pinocchio comparisons get 1e-10,
since they also absorb rounding in two different M(q) evaluations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.coordinates import floating_from_pinned
from crane_dynamics.gait import TimedGait, timed_gait_start
from crane_dynamics.impact import foot_jacobian_xz, rigid_impact
from crane_dynamics.model import FOOT_FRAMES, default_crane
from crane_dynamics.simulator import HybridSimulator
from crane_dynamics.terrain import flat

try:  # rootdir-relative package import, or tests/ on sys.path (pytest's default "prepend" mode)
    from tests import lagrangian_reference as ref
except ImportError:  # pragma: no cover - depends on how pytest was started
    import lagrangian_reference as ref

#: Rounding-level tolerance (see module docstring).
ATOL = 1e-12
#: Pinocchio vs hand-written reference (two independent M(q), J(q) evaluations).
REF_ATOL = 1e-10
MU = 0.8


@pytest.fixture(scope="module")
def walk(crane):
    """3 steps of the default gait on flat ground: (result, floating q, floating v)."""
    sim = HybridSimulator(crane, flat())
    result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=3)
    assert result.termination == "steps_done", result.events
    q, v = result.floating()
    return result, q, v


def _pre_impact(walk) -> list[tuple[np.ndarray, np.ndarray, int, np.ndarray]]:
    """(q, v_minus, new_stance, foot_xz) of each touchdown of the walk."""
    result, q, v = walk
    return [(q[i.sample_index - 1], v[i.sample_index - 1], i.new_stance, i.foot_xz) for i in result.impacts]


def _sym_mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def _angular_momentum_pin(model, data, q, v, point_xz) -> tuple[float, np.ndarray]:
    """Angular momentum about +y at ``point_xz`` [kg m^2/s] and linear momentum (x, z) from Pinocchio."""
    pin.computeCentroidalMomentum(model, data, q, v)
    com = np.array(data.com[0])
    h = data.hg
    p = np.array([point_xz[0], 0.0, point_xz[1]])
    L = np.array(h.angular) + np.cross(com - p, np.array(h.linear))
    return float(L[1]), np.array(h.linear)[[0, 2]]


def _angular_momentum_ref(chain: ref.PlanarChain, q, v, point_xz) -> tuple[float, np.ndarray]:
    """The same, summed by hand over the reference bodies: (r x m rdot)_y + I theta_dot."""
    L, P = 0.0, np.zeros(2)
    for b in chain.bodies:
        r = chain.position(b.com, q) - point_xz
        rdot = chain.jacobian(b.com, q) @ v
        L += b.mass * (r[1] * rdot[0] - r[0] * rdot[1]) + b.inertia * float(chain.A[b.angle] @ v)
        P += b.mass * rdot
    return L, P


def test_walk_has_touchdowns_with_the_swing_foot_moving_down(walk) -> None:
    """Sanity of the pre-impact states used below: the landing foot approaches the ground (v_z < 0)."""
    crane = default_crane()
    data = crane.floating.createData()
    for q, vm, new, _ in _pre_impact(walk):
        vel = foot_jacobian_xz(crane.floating, data, q, FOOT_FRAMES[new]) @ vm
        assert vel[1] < -0.05, f"landing foot not moving down: {vel}"


def test_new_stance_foot_at_rest_after_impact(walk, crane) -> None:
    """J_new v+ = 0 to 1e-12 m/s (rounding on |v| ~ 1 m/s)."""
    model, data = crane.floating, crane.floating.createData()
    for q, vm, new, _ in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, vm, new, MU)
        J = foot_jacobian_xz(model, data, q, FOOT_FRAMES[new])
        np.testing.assert_allclose(J @ res.v_plus, 0.0, rtol=0, atol=ATOL)
        assert res.valid, res.problems


def test_angular_momentum_about_impact_point_conserved(walk, crane) -> None:
    """The impulse acts at the contact point, so L about it is unchanged (1e-12 kg m^2/s; L ~ 3).
    Computed twice: Pinocchio's centroidal momentum, and a hand sum over the reference bodies."""
    model, data = crane.floating, crane.floating.createData()
    chain = ref.floating_chain()
    for q, vm, new, foot in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, vm, new, MU)
        l_minus, _ = _angular_momentum_pin(model, data, q, vm, foot)
        l_plus, _ = _angular_momentum_pin(model, data, q, res.v_plus, foot)
        assert abs(l_plus - l_minus) < ATOL, f"L about impact point changed by {l_plus - l_minus:.3e}"
        lr_minus, _ = _angular_momentum_ref(chain, q, vm, foot)
        lr_plus, _ = _angular_momentum_ref(chain, q, res.v_plus, foot)
        assert lr_minus == pytest.approx(l_minus, abs=REF_ATOL)
        assert abs(lr_plus - lr_minus) < REF_ATOL
        # Sensitivity: about a point 10 cm above the foot, L is NOT conserved (the impulse has a moment).
        l_off_m, _ = _angular_momentum_pin(model, data, q, vm, foot + [0.0, 0.1])
        l_off_p, _ = _angular_momentum_pin(model, data, q, res.v_plus, foot + [0.0, 0.1])
        assert abs(l_off_p - l_off_m) > 1e-3


def test_momentum_jump_equals_impulse(walk, crane) -> None:
    """M (v+ - v-) = J^T impulse (1e-12 N s) and total linear momentum change = impulse (1e-12 N s)."""
    model, data = crane.floating, crane.floating.createData()
    chain = ref.floating_chain()
    for q, vm, new, foot in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, vm, new, MU)
        M = _sym_mass_matrix(model, data, q)
        J = foot_jacobian_xz(model, data, q, FOOT_FRAMES[new])
        np.testing.assert_allclose(M @ (res.v_plus - vm), J.T @ res.impulse_ns, rtol=0, atol=ATOL)
        _, p_minus = _angular_momentum_pin(model, data, q, vm, foot)
        _, p_plus = _angular_momentum_pin(model, data, q, res.v_plus, foot)
        np.testing.assert_allclose(p_plus - p_minus, res.impulse_ns, rtol=0, atol=ATOL)
        _, pr_minus = _angular_momentum_ref(chain, q, vm, foot)
        _, pr_plus = _angular_momentum_ref(chain, q, res.v_plus, foot)
        np.testing.assert_allclose(pr_plus - pr_minus, res.impulse_ns, rtol=0, atol=REF_ATOL)


def test_kinetic_energy_loss_is_half_dv_M_dv(walk, crane) -> None:
    """T(v-) - T(v+) = 1/2 dv^T M dv >= 0 for a plastic impact (1e-12 J; losses ~0.07-0.2 J)."""
    model, data = crane.floating, crane.floating.createData()
    for q, vm, new, _ in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, vm, new, MU)
        M = _sym_mass_matrix(model, data, q)
        dv = res.v_plus - vm
        loss = 0.5 * vm @ M @ vm - 0.5 * res.v_plus @ M @ res.v_plus
        assert loss > 0.0
        assert loss == pytest.approx(0.5 * dv @ M @ dv, abs=ATOL)
        assert res.kinetic_energy_loss_j == pytest.approx(loss, abs=ATOL)


def test_simulator_impact_is_continuous_in_q_and_matches_direct_impact(walk, crane) -> None:
    """At each touchdown: q is continuous (1e-12 m/rad), both samples share the time exactly, the
    recorded post-impact v equals rigid_impact of the pre-impact state (1e-12), and the new stance foot
    is where the swing foot landed (1e-12 m)."""
    result, q, v = walk
    model, data = crane.floating, crane.floating.createData()
    for imp in result.impacts:
        k = imp.sample_index
        assert result.t[k] == result.t[k - 1] == imp.t_s
        np.testing.assert_allclose(q[k], q[k - 1], rtol=0, atol=ATOL, err_msg="q jumps at impact")
        direct = rigid_impact(model, model.createData(), q[k - 1], v[k - 1], imp.new_stance, MU)
        np.testing.assert_allclose(v[k], direct.v_plus, rtol=0, atol=ATOL)
        assert result.stance[k] == imp.new_stance == 1 - result.stance[k - 1]
        pin.framesForwardKinematics(model, data, q[k])
        foot = data.oMf[model.getFrameId(FOOT_FRAMES[imp.new_stance])].translation[[0, 2]]
        np.testing.assert_allclose(result.stance_foot_xz[k], foot, rtol=0, atol=ATOL)
        np.testing.assert_allclose(imp.foot_xz, foot, rtol=0, atol=ATOL)


def _reference_impact(chain: ref.PlanarChain, q, vm, new: int) -> tuple[np.ndarray, np.ndarray]:
    """Plastic impact by a numpy KKT solve with the hand-written M and foot Jacobian: (v+, impulse)."""
    M = chain.mass_matrix(q)
    J = chain.jacobian(chain.points[("left_foot", "right_foot")[new]], q)
    kkt = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([M @ vm, np.zeros(2)]))
    return sol[:7], sol[7:]


def _random_impacts(crane, n: int, seed: int):
    """Random pre-impact states (old stance foot at rest), any sign of the landing foot's velocity."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qp = rng.uniform([-0.5, -0.6, -0.6, -0.9, 0.0], [0.5, 0.0, 0.6, 0.9, 0.8])
        vp = rng.uniform(-3.0, 3.0, 5)
        stance = int(rng.integers(2))
        q, v = floating_from_pinned(qp, vp, stance, np.zeros(2), crane.params)
        yield q, v, 1 - stance


def test_validity_flags_match_an_independent_kkt_solve(crane) -> None:
    """Over random states the impulse and post-impact velocity agree with a numpy KKT solve on the
    reference model (1e-10), and the problem flags follow the documented rules: ``pulling_impulse`` when
    the vertical impulse <= 0, ``slip`` when |horizontal| > mu vertical (only for a pushing impulse),
    ``no_liftoff`` when the old stance foot's vertical velocity after impact <= 0. Every flag must occur
    in the sample, so each rule is exercised."""
    model = crane.floating
    chain = ref.floating_chain()
    seen = {"pulling_impulse": 0, "slip": 0, "no_liftoff": 0, "valid": 0}
    for q, vm, new in _random_impacts(crane, 200, seed=11):
        res = rigid_impact(model, model.createData(), q, vm, new, MU)
        v_ref, imp_ref = _reference_impact(chain, q, vm, new)
        np.testing.assert_allclose(res.v_plus, v_ref, rtol=0, atol=REF_ATOL)
        np.testing.assert_allclose(res.impulse_ns, imp_ref, rtol=0, atol=REF_ATOL)
        trailing = chain.jacobian(chain.points[("left_foot", "right_foot")[1 - new]], q) @ v_ref
        np.testing.assert_allclose(res.trailing_foot_velocity_mps, trailing, rtol=0, atol=REF_ATOL)
        expected = []
        if imp_ref[1] <= 0.0:
            expected.append("pulling_impulse")
        elif abs(imp_ref[0]) > MU * imp_ref[1]:
            expected.append("slip")
        if trailing[1] <= 0.0:
            expected.append("no_liftoff")
        assert res.problems == expected, (res.problems, imp_ref, trailing)
        assert res.valid == (not expected)
        for flag in expected or ["valid"]:
            seen[flag] += 1
    assert all(count > 0 for count in seen.values()), f"not every validity rule was exercised: {seen}"


def test_foot_moving_up_through_ground_is_a_pulling_impulse(walk, crane) -> None:
    """Reversing a real pre-impact velocity (the foot now moves up) needs a pulling impulse, and the old
    stance foot is pushed into the ground instead of lifting off: both reported, not raised."""
    model = crane.floating
    for q, vm, new, _ in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, -vm, new, MU)
        assert not res.valid
        assert res.problems == ["pulling_impulse", "no_liftoff"]
        assert res.impulse_ns[1] < 0.0


def test_tiny_friction_reports_slip(walk, crane) -> None:
    """With mu = 1e-6 the horizontal impulse of a real touchdown (~0.1-0.3 N s) exceeds the cone: slip."""
    model = crane.floating
    for q, vm, new, _ in _pre_impact(walk):
        res = rigid_impact(model, model.createData(), q, vm, new, 1e-6)
        assert res.problems == ["slip"]
        assert not res.valid
        ok = rigid_impact(model, model.createData(), q, vm, new, MU)
        assert ok.valid and abs(ok.impulse_ns[0]) < MU * ok.impulse_ns[1]
