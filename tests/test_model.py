"""Model-level physics tests of CRANE (mass matrix, gravity, Coriolis against a hand Lagrangian).

Pinocchio's floating (URDF, PX-PZ-RY root) and pinned (stance-rooted) models are checked against the
hand-written planar Lagrangian in :mod:`tests.lagrangian_reference`, which uses Table 2 typed in
directly and no Pinocchio: kinematics (COM, frames), M(q), G(q) = dV/dq, C(q, v) v, the skew symmetry
of M_dot - 2C, and the equivalence of the two coordinate sets. Bad URDFs must raise ModelError with a
message naming the problem.

Random states are drawn from a seeded generator over the whole circle (the identities hold everywhere,
not only inside the joint limits), plus a few special poses (all zero = straight legs, the knee
singularity; the joint limits).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.exceptions import ModelError
from crane_dynamics.model import (
    FOOT_FRAMES,
    JOINT_NAMES,
    build_pinned_model,
    default_crane,
    default_urdf_path,
    load_crane,
    load_floating_model,
)

try:  # rootdir-relative package import, or tests/ on sys.path (pytest's default "prepend" mode)
    from tests import lagrangian_reference as ref
except ImportError:  # pragma: no cover - depends on how pytest was started
    import lagrangian_reference as ref

N_SAMPLES = 40
# Rounding scale: entries of M are sums of ~20 products of O(1) numbers; double rounding gives ~1e-15
# absolute, so 1e-12 relative to the largest entry leaves three orders of margin and still catches any
# parameter error above 1e-12 relative (a 1 % mass error shows up at 1e-3).
REL_TOL = 1e-12
# Central differences with step H: truncation ~ H^2 * |f'''| ~ 1e-12, rounding ~ eps * |f| / H ~ 1e-9
# (|f| ~ 10); 1e-7 relative to the scale of the differentiated quantity is safe and still tight.
FD_STEP = 1e-6
FD_TOL = 1e-7

Model = pin.Model


# --- fixtures and helpers -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pinned_ref() -> ref.PlanarChain:
    """Hand reference of the pinned chain (Table 2)."""
    return ref.pinned_chain()


@pytest.fixture(scope="module")
def floating_ref() -> ref.PlanarChain:
    """Hand reference of the floating chain (Table 2)."""
    return ref.floating_chain()


def _states(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded random (q, v) pairs plus special poses (zero = straight legs, joint limits)."""
    rng = np.random.default_rng(seed)
    out = [(np.zeros(n), rng.uniform(-3.0, 3.0, n))]
    limits = default_crane().params
    if n == 7:
        lo = np.r_[0.0, 0.0, 0.0, limits.lower_limits_rad]
        hi = np.r_[0.3, 0.9, 0.2, limits.upper_limits_rad]
        out += [(lo, rng.uniform(-3.0, 3.0, n)), (hi, rng.uniform(-3.0, 3.0, n))]
    for _ in range(N_SAMPLES):
        q = rng.uniform(-np.pi, np.pi, n)
        if n == 7:
            q[:2] = rng.uniform(-2.0, 2.0, 2)
        out.append((q, rng.uniform(-5.0, 5.0, n)))
    return out


def _crba(model: Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Pinocchio's mass matrix, symmetrised from its upper triangle (the part CRBA guarantees)."""
    upper = np.triu(pin.crba(model, data, q))
    return upper + np.triu(upper, 1).T


def _max_rel_err(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want)) / max(1.0, float(np.max(np.abs(want)))))


MODELS = ["pinned", "floating"]


def _pair(name: str, crane, pinned_ref, floating_ref) -> tuple[Model, ref.PlanarChain]:
    return (crane.pinned, pinned_ref) if name == "pinned" else (crane.floating, floating_ref)


# --- loading and parameters -----------------------------------------------------------------------
def test_models_load_with_expected_dimensions(crane) -> None:
    """URDF gives nq = nv = 7 floating, the pinned chain 5; both with gravity 9.81 along -z."""
    assert (crane.floating.nq, crane.floating.nv) == (7, 7)
    assert (crane.pinned.nq, crane.pinned.nv) == (5, 5)
    for model in (crane.floating, crane.pinned):
        np.testing.assert_array_equal(model.gravity.linear, [0.0, 0.0, -9.81])
    for name in JOINT_NAMES:
        assert crane.floating.existJointName(name), name
    for name in FOOT_FRAMES:
        assert crane.floating.existFrame(name), name
    for name in ("hip", "stance_knee", "swing_knee", "swing_foot", "torso_top"):
        assert crane.pinned.existFrame(name), name


def test_table2_values_read_back_exactly(crane) -> None:
    """Masses, lengths and inertias equal Table 2 bit for bit; COMs at mid-length."""
    p, t = crane.params, ref.TABLE2
    for got, want in ((p.torso, t.torso), (p.thigh, t.thigh), (p.shank, t.shank)):
        assert (got.mass_kg, got.length_m, got.inertia_kgm2) == (want.mass, want.length, want.inertia)
        # 1e-15 m: Pinocchio merges the massless foot link into the shank, re-rounding its lever in
        # the last bit (0.15 reads back as 0.14999999999999988).
        assert got.com_m == pytest.approx(want.com, abs=1e-15)
    # The same numbers straight from the floating model's body inertias.
    fl = crane.floating
    for joint, link in (("root_joint", t.torso), ("left_hip", t.thigh), ("right_knee", t.shank)):
        inertia = fl.inertias[fl.getJointId(joint)]
        assert inertia.mass == link.mass
        assert inertia.inertia[1, 1] == link.inertia


def test_total_mass(crane) -> None:
    """Total mass 8.302 kg in the parameters and in both Pinocchio models."""
    # 1e-12 kg: sums of five doubles in a different order differ by a few ulps at most.
    assert crane.params.total_mass_kg == pytest.approx(8.302, abs=1e-12)
    assert pin.computeTotalMass(crane.floating) == pytest.approx(8.302, abs=1e-12)
    assert pin.computeTotalMass(crane.pinned) == pytest.approx(8.302, abs=1e-12)
    assert ref.TABLE2.total_mass == pytest.approx(8.302, abs=1e-12)


# --- kinematics -----------------------------------------------------------------------------------
@pytest.mark.parametrize("which", MODELS)
def test_center_of_mass_matches_hand_formula(which, crane, pinned_ref, floating_ref) -> None:
    """pin.centerOfMass equals the mass-weighted hand COM; it stays in the sagittal plane."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    for q, _ in _states(model.nq, seed=1):
        com = pin.centerOfMass(model, data, q)
        # 1e-12 m: positions are sums of <= 5 terms of size <= 2 m, rounding ~1e-15 m.
        np.testing.assert_allclose(com[[0, 2]], chain.center_of_mass(q), rtol=0, atol=1e-12)
        assert com[1] == 0.0


@pytest.mark.parametrize("which", MODELS)
def test_frames_match_hand_forward_kinematics(which, crane, pinned_ref, floating_ref) -> None:
    """Foot, knee, hip and torso-top frames from pin.framesForwardKinematics equal the hand FK."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    if which == "pinned":
        frames = ["hip", "stance_knee", "swing_knee", "swing_foot", "torso_top"]
    else:
        frames = ["left_foot", "right_foot"]
    for q, _ in _states(model.nq, seed=2):
        pin.framesForwardKinematics(model, data, q)
        for name in frames:
            xyz = data.oMf[model.getFrameId(name)].translation
            # 1e-12 m: same rounding argument as for the COM.
            np.testing.assert_allclose(xyz[[0, 2]], chain.frame(name, q), rtol=0, atol=1e-12, err_msg=name)
            assert xyz[1] == 0.0, name
        if which == "floating":
            for joint in ("left_knee", "right_knee"):
                xyz = data.oMi[model.getJointId(joint)].translation
                np.testing.assert_allclose(xyz[[0, 2]], chain.frame(joint, q), rtol=0, atol=1e-12)


def test_straight_standing_pose_geometry(crane, floating_ref) -> None:
    """Spot check by hand: at q = 0 the feet hang 0.701 m below the hip, the COM is above the hip."""
    data = crane.floating.createData()
    pin.framesForwardKinematics(crane.floating, data, np.zeros(7))
    for name in FOOT_FRAMES:
        np.testing.assert_allclose(
            data.oMf[crane.floating.getFrameId(name)].translation, [0.0, 0.0, -0.701], atol=1e-15
        )
    # COM height: (5.58*0.1285 - 2*(0.548*0.2005 + 0.813*(0.401+0.15))) / 8.302, written out.
    want = (5.58 * 0.1285 - 2 * (0.548 * 0.2005 + 0.813 * 0.551)) / 8.302
    com = pin.centerOfMass(crane.floating, data, np.zeros(7))
    assert com[2] == pytest.approx(want, abs=1e-12)  # 1e-12 m: rounding only


# --- dynamics against the hand Lagrangian ---------------------------------------------------------
@pytest.mark.parametrize("which", MODELS)
def test_mass_matrix_matches_hand_lagrangian(which, crane, pinned_ref, floating_ref) -> None:
    """pin.crba equals sum m J^T J + I a^T a, to REL_TOL of the largest entry."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    worst = 0.0
    for q, _ in _states(model.nq, seed=3):
        worst = max(worst, _max_rel_err(_crba(model, data, q), chain.mass_matrix(q)))
    assert worst < REL_TOL, f"{which}: max relative error of M {worst:.3e} >= {REL_TOL}"


@pytest.mark.parametrize("which", MODELS)
def test_mass_matrix_symmetric_positive_definite(which, crane) -> None:
    """CRBA's full matrix is symmetric and M is positive definite everywhere sampled."""
    model = crane.floating if which == "floating" else crane.pinned
    data = model.createData()
    for q, _ in _states(model.nq, seed=4):
        raw = pin.crba(model, data, q).copy()
        M = _crba(model, data, q)
        # 1e-14 relative: if Pinocchio fills the lower triangle it must agree with the upper to rounding.
        lower_ok = np.allclose(np.tril(raw, -1), 0.0) or _max_rel_err(raw, M) < 1e-14
        assert lower_ok, "CRBA lower triangle disagrees with the upper one"
        eig = np.linalg.eigvalsh(M)
        # Smallest eigenvalue ~1.3e-3 over 2000 random poses; ask for 1e-6 of the largest, i.e. far
        # from any rounding-level singularity.
        assert eig.min() > 1e-6 * eig.max(), f"M not positive definite at q={q}: eig {eig}"
        np.linalg.cholesky(M)


@pytest.mark.parametrize("which", MODELS)
def test_gravity_matches_hand_dV_dq(which, crane, pinned_ref, floating_ref) -> None:
    """computeGeneralizedGravity equals the hand G; hand G = dV/dq; Pinocchio's V equals hand V."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    # Scale of G and V: m_total * g * (leg + torso) ~ 8.3 * 9.81 * 1 ~ 80 N m; positions up to ~3 m.
    scale = ref.TABLE2.total_mass * 9.81 * 3.0
    for q, _ in _states(model.nq, seed=5):
        g_pin = pin.computeGeneralizedGravity(model, data, q)
        g_ref = chain.gravity_vector(q)
        # REL_TOL of the scale: rounding only.
        np.testing.assert_allclose(g_pin, g_ref, rtol=0, atol=REL_TOL * scale)
        v_pin = pin.computePotentialEnergy(model, data, q)
        assert v_pin == pytest.approx(chain.potential_energy(q), abs=REL_TOL * scale)
        # G = dV/dq by central differences of the hand V (FD_TOL: see its definition).
        eye = np.eye(model.nq)
        fd = np.array(
            [
                (chain.potential_energy(q + FD_STEP * e) - chain.potential_energy(q - FD_STEP * e))
                / (2 * FD_STEP)
                for e in eye
            ]
        )
        np.testing.assert_allclose(fd, g_ref, rtol=0, atol=FD_TOL * scale)


@pytest.mark.parametrize("which", MODELS)
def test_coriolis_vector_matches_christoffel(which, crane, pinned_ref, floating_ref) -> None:
    """nonLinearEffects - G equals C v from the hand Christoffel symbols (and from sum m J^T J_dot v)."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    for q, v in _states(model.nq, seed=6):
        cv_pin = pin.nonLinearEffects(model, data, q, v) - pin.computeGeneralizedGravity(model, data, q)
        cv_ref = chain.coriolis_vector(q, v)
        # Scale |M| |v|^2 (Cv is quadratic in v, entries of dM/dq are bounded by those of M ~ 8.3);
        # REL_TOL of it is rounding only. The subtraction of G (~80) adds ~1e-14 absolute.
        scale = max(1.0, float(np.max(np.abs(chain.mass_matrix(q))))) * max(1.0, float(v @ v))
        np.testing.assert_allclose(cv_pin, cv_ref, rtol=0, atol=REL_TOL * scale)
        np.testing.assert_allclose(chain.coriolis_vector_direct(q, v), cv_ref, rtol=0, atol=REL_TOL * scale)


@pytest.mark.parametrize("which", MODELS)
def test_rnea_and_aba_match_hand_equations_of_motion(which, crane, pinned_ref, floating_ref) -> None:
    """rnea(q, v, a) = M a + C v + G and aba(q, v, tau) = M^-1 (tau - C v - G) with the hand M, C, G."""
    model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    rng = np.random.default_rng(13)
    for q, v in _states(model.nq, seed=13):
        M, h = chain.mass_matrix(q), chain.coriolis_vector(q, v) + chain.gravity_vector(q)
        a = rng.uniform(-10.0, 10.0, model.nv)
        tau = M @ a + h
        # Inverse dynamics: REL_TOL of |tau| (+1 N m): rounding only.
        scale = 1.0 + float(np.max(np.abs(tau)))
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, rtol=0, atol=REL_TOL * scale)
        # Forward dynamics: cond(M) <= ~7e3 over 2000 random poses amplifies rounding;
        # 1e-8 relative to |a| + 1 is safe.
        acc = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(acc, a, rtol=0, atol=1e-8 * (1.0 + float(np.max(np.abs(a)))))


@pytest.mark.parametrize("which", MODELS)
def test_reference_dM_dq_matches_finite_differences(which, pinned_ref, floating_ref) -> None:
    """The reference's closed-form dM/dq (behind its Christoffel symbols) equals FD of its own M."""
    chain = pinned_ref if which == "pinned" else floating_ref
    for q, _ in _states(chain.n, seed=7)[:10]:
        dM = chain.mass_matrix_derivative(q)
        for r, e in enumerate(np.eye(chain.n)):
            fd = (chain.mass_matrix(q + FD_STEP * e) - chain.mass_matrix(q - FD_STEP * e)) / (2 * FD_STEP)
            # FD_TOL relative to |M| ~ 8.3 (see FD_TOL).
            np.testing.assert_allclose(fd, dM[:, :, r], rtol=0, atol=FD_TOL * 10.0)


def _floating_with_separate_root_joints(urdf: Path) -> Model:
    """The floating model with PX, PZ, RY as three chained joints instead of one composite joint.

    Same coordinates (x, z, pitch, q1..q4) and the same M(q) as the composite-root model; used to show
    that the composite joint, not the robot description, is what computeCoriolisMatrix gets wrong.
    """
    root = pin.Model()
    parent = 0
    for name, joint in (("px", pin.JointModelPX()), ("pz", pin.JointModelPZ()), ("ry", pin.JointModelRY())):
        parent = root.addJoint(parent, joint, pin.SE3.Identity(), name)
    tip = root.addFrame(pin.Frame("hip", parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model = pin.appendModel(root, pin.buildModelFromUrdf(str(urdf)), tip, pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model


PINOCCHIO_2053 = (
    "pinocchio 4.1.0 computeCoriolisMatrix is wrong for a JointModelComposite root (here PX-PZ-RY): "
    "C v != nonLinearEffects - G and M_dot != C + C^T in the base rows/columns; known upstream, "
    "https://github.com/stack-of-tasks/pinocchio/issues/2053. nonLinearEffects, rnea, aba and crba "
    "agree with the hand Lagrangian (tested above). Use C from the pinned model or from separate "
    "PX, PZ, RY joints."
)


@pytest.mark.parametrize(
    "which",
    [
        "pinned",
        "floating_separate_root",
        pytest.param("floating", marks=pytest.mark.xfail(reason=PINOCCHIO_2053, strict=True)),
    ],
)
def test_pinocchio_coriolis_matrix_makes_Mdot_minus_2C_skew(which, crane, pinned_ref, floating_ref) -> None:
    """computeCoriolisMatrix: x^T (M_dot - 2C) x = 0 with M_dot by central differences of CRBA."""
    if which == "floating_separate_root":
        model, chain = _floating_with_separate_root_joints(crane.urdf_path), floating_ref
    else:
        model, chain = _pair(which, crane, pinned_ref, floating_ref)
    data = model.createData()
    rng = np.random.default_rng(8)
    for q, v in _states(model.nq, seed=8):
        C = pin.computeCoriolisMatrix(model, data, q, v).copy()
        m_dot = (_crba(model, data, q + FD_STEP * v) - _crba(model, data, q - FD_STEP * v)) / (2 * FD_STEP)
        # FD error of M_dot: ~eps |M| / H ~ 2e-9 plus H^2 |v|^3 |M'''| ~ 1e-10; scale |M| (1 + |v|)^3.
        tol = FD_TOL * 10.0 * (1.0 + np.linalg.norm(v)) ** 3
        np.testing.assert_allclose(m_dot, chain.mass_matrix_derivative(q) @ v, rtol=0, atol=tol)
        for _ in range(5):
            x = rng.normal(size=model.nv)
            skew = x @ (m_dot - 2 * C) @ x
            assert abs(skew) < tol * (x @ x), f"{which}: x^T (M_dot - 2C) x = {skew:.3e} at q={q}, v={v}"
        # Equivalently M_dot = C + C^T, and C v is the Coriolis vector (REL_TOL of |M| |v|^2: rounding).
        np.testing.assert_allclose(m_dot, C + C.T, rtol=0, atol=tol)
        scale = 10.0 * max(1.0, float(v @ v))
        np.testing.assert_allclose(C @ v, chain.coriolis_vector(q, v), rtol=0, atol=REL_TOL * scale)
        # The hand Christoffel C satisfies it exactly (closed-form M_dot): rounding only.
        c_ref = chain.coriolis_matrix(q, v)
        m_dot_ref = chain.mass_matrix_derivative(q) @ v
        np.testing.assert_allclose(m_dot_ref, c_ref + c_ref.T, rtol=0, atol=REL_TOL * scale)


# --- the pinned and floating models describe the same physics -------------------------------------
@pytest.mark.parametrize("stance", ["left", "right"])
def test_pinned_and_floating_agree(stance, crane) -> None:
    """Mapping pinned (q, v) to floating by hand: same feet, energies, COM; M_p = T^T M_f T."""
    pinned, floating = crane.pinned, crane.floating
    dp, df = pinned.createData(), floating.createData()
    swing = "right" if stance == "left" else "left"
    rng = np.random.default_rng(9)
    m_g = ref.TABLE2.total_mass * 9.81
    for qp, vp in _states(5, seed=10):
        foot = tuple(rng.uniform(-1.0, 1.0, 2))
        q, v = ref.pinned_to_floating(qp, vp, stance, foot)
        pin.framesForwardKinematics(pinned, dp, qp)
        pin.framesForwardKinematics(floating, df, q)
        # Positions: 1e-12 m (rounding, see COM test).
        np.testing.assert_allclose(
            df.oMf[floating.getFrameId(f"{stance}_foot")].translation, [foot[0], 0.0, foot[1]], atol=1e-12
        )
        off = np.array([foot[0], 0.0, foot[1]])
        for pf, ff in (("swing_foot", f"{swing}_foot"), ("hip", "torso")):
            np.testing.assert_allclose(
                df.oMf[floating.getFrameId(ff)].translation,
                dp.oMf[pinned.getFrameId(pf)].translation + off,
                atol=1e-12,
                err_msg=pf,
            )
        np.testing.assert_allclose(
            pin.centerOfMass(floating, df, q), pin.centerOfMass(pinned, dp, qp) + off, atol=1e-12
        )
        # The stance foot is at rest in the mapped floating motion: 1e-12 m/s, rounding on |v| ~ 10.
        pin.computeJointJacobians(floating, df, q)
        j_foot = pin.getFrameJacobian(
            floating, df, floating.getFrameId(f"{stance}_foot"), pin.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_allclose(j_foot[:3] @ v, 0.0, atol=1e-11)
        # Kinetic energy of the same motion: REL_TOL relative (T ~ 1-100 J).
        t_p = 0.5 * vp @ _crba(pinned, dp, qp) @ vp
        t_f = 0.5 * v @ _crba(floating, df, q) @ v
        assert t_f == pytest.approx(t_p, rel=REL_TOL, abs=1e-12)
        # Potential energy: floating = pinned + m g z_foot (the pinned foot is at the origin).
        v_p = pin.computePotentialEnergy(pinned, dp, qp)
        v_f = pin.computePotentialEnergy(floating, df, q)
        assert v_f == pytest.approx(v_p + m_g * foot[1], abs=REL_TOL * m_g * 3.0)
        # v = T vp is linear in vp: build T column by column and compare the metrics.
        T = np.column_stack([ref.pinned_to_floating(qp, e, stance, foot)[1] for e in np.eye(5)])
        m_p = _crba(pinned, dp, qp)
        assert _max_rel_err(T.T @ _crba(floating, df, q) @ T, m_p) < REL_TOL


def test_pinned_floating_equivalence_detects_a_wrong_pinned_com(crane) -> None:
    """Sensitivity of the check above: a pinned chain built with the stance shank COM 1 cm off fails it."""
    sh = crane.params.shank
    bad = build_pinned_model(
        dataclasses.replace(crane.params, shank=dataclasses.replace(sh, com_m=sh.com_m + 0.01))
    )
    dp, df = bad.createData(), crane.floating.createData()
    worst = 0.0
    for qp, vp in _states(5, seed=12):
        q, v = ref.pinned_to_floating(qp, vp, "left")
        t_p = 0.5 * vp @ _crba(bad, dp, qp) @ vp
        t_f = 0.5 * v @ _crba(crane.floating, df, q) @ v
        worst = max(worst, abs(t_p - t_f) / max(1.0, t_f))
    assert worst > 1e6 * REL_TOL, f"equivalence check not sensitive to a 1 cm COM error ({worst:.2e})"


# --- the tests can fail: perturbed references are rejected ----------------------------------------
def _perturbations() -> dict[str, Callable[[], ref.Params]]:
    t = ref.TABLE2

    def link(obj: ref.Link, **kw: float) -> ref.Link:
        return ref.Link(**{**obj.__dict__, **kw})

    return {
        "thigh mass +1 %": lambda: ref.Params(t.torso, link(t.thigh, mass=t.thigh.mass * 1.01), t.shank),
        "shank COM +1 mm": lambda: ref.Params(t.torso, t.thigh, link(t.shank, com=t.shank.com + 1e-3)),
        "torso inertia +1 %": lambda: ref.Params(
            link(t.torso, inertia=t.torso.inertia * 1.01), t.thigh, t.shank
        ),
        "thigh length +1 mm": lambda: ref.Params(
            t.torso, link(t.thigh, length=t.thigh.length + 1e-3), t.shank
        ),
    }


@pytest.mark.parametrize("which", MODELS)
@pytest.mark.parametrize("perturbation", list(_perturbations()))
def test_perturbed_reference_breaks_mass_matrix_check(which, perturbation, crane) -> None:
    """Sanity check of the oracle: a small parameter change is detected far above REL_TOL."""
    params = _perturbations()[perturbation]()
    model = crane.pinned if which == "pinned" else crane.floating
    chain = ref.pinned_chain(params) if which == "pinned" else ref.floating_chain(params)
    data = model.createData()
    worst = max(_max_rel_err(_crba(model, data, q), chain.mass_matrix(q)) for q, _ in _states(model.nq, 11))
    # Any of these perturbations moves M by > 1e-6 relative (a 1 % inertia change alone ~4e-4/8.3).
    assert worst > 1e6 * REL_TOL, f"{perturbation}: M comparison not sensitive ({worst:.2e})"


def test_sign_error_in_reference_is_detected(crane) -> None:
    """A mirrored swing leg (thigh COM up instead of down) fails the pinned M and G comparisons."""
    chain = ref.pinned_chain()
    good = chain.bodies[3]
    bad_com = ref.Point(good.com.linear, good.com.weights * np.array([1, 1, 1, -1, 1]))
    chain.bodies[3] = ref.Body(good.name, bad_com, good.mass, good.inertia, good.angle)
    data = crane.pinned.createData()
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5])
    assert _max_rel_err(_crba(crane.pinned, data, q), chain.mass_matrix(q)) > 1e-4
    assert _max_rel_err(pin.computeGeneralizedGravity(crane.pinned, data, q), chain.gravity_vector(q)) > 1e-4


# --- bad input ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def urdf_text() -> str:
    """The shipped URDF's text."""
    return default_urdf_path().read_text()


def _write(tmp_path: Path, text: str, name: str = "broken.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("loader", [load_floating_model, load_crane])
def test_missing_urdf_file(loader, tmp_path: Path) -> None:
    """A path that does not exist: ModelError naming 'not found' and the path."""
    path = tmp_path / "nope" / "crane.urdf"
    with pytest.raises(ModelError, match="not found") as info:
        loader(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("loader", [load_floating_model, load_crane])
def test_invalid_xml(loader, tmp_path: Path, urdf_text: str) -> None:
    """A truncated file: ModelError saying it is not valid XML, naming the file."""
    path = _write(tmp_path, urdf_text[: len(urdf_text) // 2])
    with pytest.raises(ModelError, match="not valid XML") as info:
        loader(path)
    assert path.name in str(info.value)


def test_wrong_root_element(tmp_path: Path, urdf_text: str) -> None:
    """Well-formed XML that is not a <robot>: ModelError naming the expected root."""
    text = urdf_text.replace('<robot name="crane">', "<robt>").replace("</robot>", "</robt>")
    with pytest.raises(ModelError, match=re.escape("expected <robot>")):
        load_crane(_write(tmp_path, text))


@pytest.mark.parametrize("joint", ["left_knee", "right_knee"])
def test_urdf_with_knee_joint_renamed(joint: str, tmp_path: Path, urdf_text: str) -> None:
    """A URDF without the knee joint (renamed away): ModelError that names the missing joint."""
    text = urdf_text.replace(f'name="{joint}"', f'name="{joint}_renamed"')
    with pytest.raises(ModelError, match=rf"lacks {joint}\b"):
        load_crane(_write(tmp_path, text))


def test_urdf_with_knee_joint_deleted(tmp_path: Path, urdf_text: str) -> None:
    """A URDF whose left_knee <joint> element is gone: ModelError naming the knee or the loose shank."""
    text, count = re.subn(r'<joint name="left_knee".*?</joint>', "", urdf_text, flags=re.S)
    assert count == 1
    with pytest.raises(ModelError) as info:
        load_crane(_write(tmp_path, text))
    message = str(info.value)
    assert any(word in message for word in ("left_knee", "left_shank", "root link")), (
        "MODEL BUG (crane_dynamics/model.py, load_floating_model): deleting the left_knee joint leaves "
        "left_shank as a second root link; urdfdom rejects the file and the ModelError only says "
        f"'does not contain a valid URDF model', naming neither the knee nor the loose link: {message!r}"
    )


@pytest.mark.parametrize("foot", FOOT_FRAMES)
def test_urdf_missing_foot_frame(foot: str, tmp_path: Path, urdf_text: str) -> None:
    """A URDF without a foot link (and its fixed joint): ModelError naming the missing foot frame."""
    text, count = re.subn(
        rf'<joint name="{foot}_joint".*?</joint>\s*<link name="{foot}"/>', "", urdf_text, flags=re.S
    )
    assert count == 1
    with pytest.raises(ModelError, match=rf"lacks {foot}\b"):
        load_crane(_write(tmp_path, text))


def _edit_joint(text: str, joint: str, old: str, new: str) -> str:
    """``text`` with ``old`` replaced by ``new`` inside the <joint name="joint"> element only."""
    match = re.search(rf'<joint name="{joint}".*?</joint>', text, flags=re.S)
    assert match is not None and old in match.group(0), (joint, old)
    return text[: match.start()] + match.group(0).replace(old, new, 1) + text[match.end() :]


@pytest.mark.parametrize(
    ("joint", "old", "new", "expected"),
    [
        ("left_knee", '<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', r"left_knee is a RX joint.*about \+y"),
        ("right_knee", 'type="revolute"', 'type="prismatic"', r"right_knee is a .*joint.*about \+y"),
        ("left_hip", '<axis xyz="0 1 0"/>', '<axis xyz="0 -1 0"/>', r"left_hip is a .*joint.*about \+y"),
        ("right_hip", '<axis xyz="0 1 0"/>', '<axis xyz="0 0.6 0.8"/>', r"right_hip is a .*about \+y"),
        ("left_knee", 'xyz="0 0 -0.401"', 'xyz="0.05 0 -0.401"', r"joint left_knee is placed at .*-z"),
        ("left_hip", 'xyz="0 0 0"', 'xyz="0 0 -0.02"', r"joint left_hip is placed at .*root's origin"),
        ("right_knee", 'rpy="0 0 0"', 'rpy="0 0.3 0"', r"joint right_knee .*with a rotation"),
        ("right_foot_joint", 'xyz="0 0 -0.300"', 'xyz="0 0.01 -0.300"', r"frame right_foot is placed"),
    ],
)
def test_urdf_the_planar_model_cannot_represent_is_refused(
    joint: str, old: str, new: str, expected: str, tmp_path: Path, urdf_text: str
) -> None:
    """A joint that is not revolute about +y, or a joint / foot off its link's axis, loads in Pinocchio but
    is not the chain the simulator integrates: ModelError naming the joint and what would be valid."""
    text = _edit_joint(urdf_text, joint, old, new)
    with pytest.raises(ModelError, match=expected):
        load_crane(_write(tmp_path, text))


def test_urdf_with_an_off_axis_centre_of_mass_is_refused(tmp_path: Path, urdf_text: str) -> None:
    match = re.search(r'<link name="left_thigh">.*?</link>', urdf_text, flags=re.S)
    assert match is not None
    link = match.group(0).replace('xyz="0 0 -0.2005"', 'xyz="0.03 0 -0.2005"', 1)
    text = urdf_text[: match.start()] + link + urdf_text[match.end() :]
    with pytest.raises(ModelError, match=r"left_hip has its centre of mass .*z axis"):
        load_crane(_write(tmp_path, text))
