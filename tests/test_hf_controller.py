"""Tests of the HF controller (paper Table 1): library cross-check, continuity at |e| = e1, properties.

Tolerances are absolute torques [N m] unless stated otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import skfuzzy as fuzz
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_dynamics.controllers import HFController, JointController, PDController
from crane_dynamics.controllers.hf import LEVELS, HFConfig, bilinear_cell_coefficients

#: Agreement of the fast path with the scikit-fuzzy Sugeno evaluation [N m].
LIB_TOL_NM = 1e-9
#: Rounding slack of the branch-free PD continuation [N m] (torques are O(10-100) N m, eps ~ 2e-16).
ROUND_TOL_NM = 1e-9

ZERO4 = np.zeros(4)
HYP = settings(max_examples=200, deadline=None)


def random_config(rng: np.random.Generator) -> HFConfig:
    """A valid HF configuration with different parameters on every joint."""
    return HFConfig(
        kp=rng.uniform(20.0, 400.0, 4),
        kd=rng.uniform(0.5, 20.0, 4),
        e1=rng.uniform(0.02, 0.4, 4),
        de_range=rng.uniform(0.5, 5.0, 4),
        hold_gain=rng.uniform(0.0, 2.0, 4),
        diverging_gain=rng.uniform(0.0, 2.0, 4),
        converging_gain=rng.uniform(0.0, 2.0, 4),
        converging_damping=rng.uniform(0.0, 3.0, 4),
        zero_damping=rng.uniform(0.0, 3.0, 4),
        torque_limits_nm=rng.uniform(5.0, 80.0, 4),
    )


def skfuzzy_sugeno(cfg: HFConfig, joint: int, e: float, de: float) -> float:
    """Zero-order Sugeno output of one joint's rule base, fuzzified with scikit-fuzzy.

    Triangular sets (shoulders at the ends) are sampled by ``skfuzzy.trimf`` on a 401-point universe and
    evaluated with ``skfuzzy.interp_membership``; product AND; weighted-average defuzzification
    ``sum(w c) / sum(w)``. Inputs must lie in the universes.
    """
    table = cfg.rule_table()[joint]

    def memberships(half_width: float, x: float) -> np.ndarray:
        universe = np.linspace(-half_width, half_width, 401)
        peaks = half_width * LEVELS
        mu = []
        for k, p in enumerate(peaks):
            a = peaks[k - 1] if k > 0 else p
            c = peaks[k + 1] if k < len(peaks) - 1 else p
            mu.append(fuzz.interp_membership(universe, fuzz.trimf(universe, [a, p, c]), x))
        return np.array(mu)

    mu_e = memberships(float(cfg.e1[joint]), e)
    mu_de = memberships(float(cfg.de_range[joint]), de)
    w = np.outer(mu_e, mu_de)
    return float((w * table).sum() / w.sum())


def reference_torque(cfg: HFConfig, e: np.ndarray, de: np.ndarray) -> np.ndarray:
    """Table 1 written out branch by branch: PD for |e| >= e1, library Sugeno inside (K_d beyond de_range)."""
    tau = np.empty(4)
    for j in range(4):
        if abs(e[j]) >= cfg.e1[j]:
            tau[j] = cfg.kp[j] * e[j] + cfg.kd[j] * de[j]
        else:
            de_c = float(np.clip(de[j], -cfg.de_range[j], cfg.de_range[j]))
            tau[j] = skfuzzy_sugeno(cfg, j, float(e[j]), de_c) + cfg.kd[j] * (de[j] - de_c)
    return np.clip(tau, -cfg.torque_limits_nm, cfg.torque_limits_nm)


def lipschitz_constants(hf: HFController) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint bounds of |d tau/d e| [N m/rad] and |d tau/d de| [N m s/rad] of a bilinear table + PD.

    A bilinear cell's partial derivative is a convex combination of its edge slopes, so the largest node
    difference over the node spacing bounds it; outside the universes the slopes are K_p and K_d.
    """
    cfg, table = hf.config, hf.rule_table
    h_e = cfg.e1 / 2.0
    h_de = cfg.de_range / 2.0
    l_e = np.abs(np.diff(table, axis=1)).max(axis=(1, 2)) / h_e
    l_de = np.abs(np.diff(table, axis=2)).max(axis=(1, 2)) / h_de
    return np.maximum(l_e, cfg.kp), np.maximum(l_de, cfg.kd)


# --- the library cross-check ------------------------------------------------------------------------


def test_skfuzzy_memberships_are_a_partition_of_unity() -> None:
    cfg = HFConfig()
    for x in np.linspace(-cfg.e1[0], cfg.e1[0], 37):
        universe = np.linspace(-cfg.e1[0], cfg.e1[0], 401)
        peaks = cfg.e1[0] * LEVELS
        total = 0.0
        for k, p in enumerate(peaks):
            abc = [peaks[max(k - 1, 0)], p, peaks[min(k + 1, 4)]]
            total += fuzz.interp_membership(universe, fuzz.trimf(universe, abc), x)
        assert abs(total - 1.0) < 1e-12


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_path_matches_skfuzzy_sugeno_inside_the_band(seed: int) -> None:
    """Inside |e| < e1, |de| <= de_range the fast path is the library's Sugeno output (to 1e-9 N m)."""
    rng = np.random.default_rng(seed)
    cfg = HFConfig() if seed == 0 else random_config(rng)
    hf = HFController(cfg)
    for _ in range(150):
        e = rng.uniform(-1.0, 1.0, 4) * cfg.e1
        de = rng.uniform(-1.0, 1.0, 4) * cfg.de_range
        lib = np.array([skfuzzy_sugeno(cfg, j, e[j], de[j]) for j in range(4)])
        lib = np.clip(lib, -cfg.torque_limits_nm, cfg.torque_limits_nm)
        q = rng.normal(size=4)
        v = rng.normal(size=4)
        np.testing.assert_allclose(hf.torque(q, v, q + e, v + de), lib, rtol=0, atol=LIB_TOL_NM)
        np.testing.assert_allclose(hf.evaluate(e, de), lib, rtol=0, atol=LIB_TOL_NM)


@pytest.mark.parametrize("seed", [3, 4])
def test_fast_path_matches_table1_everywhere(seed: int) -> None:
    """Whole input space (PD band, fuzzy band, beyond de_range, saturation) vs the branch-wise reference."""
    rng = np.random.default_rng(seed)
    cfg = random_config(rng)
    hf = HFController(cfg)
    for _ in range(200):
        e = rng.uniform(-3.0, 3.0, 4) * cfg.e1
        de = rng.uniform(-3.0, 3.0, 4) * cfg.de_range
        expected = reference_torque(cfg, e, de)
        np.testing.assert_allclose(hf.torque(ZERO4, ZERO4, e, de), expected, rtol=0, atol=LIB_TOL_NM)
        np.testing.assert_allclose(hf.evaluate(e, de), expected, rtol=0, atol=LIB_TOL_NM)


def test_rule_nodes_are_reproduced_exactly() -> None:
    """At the rule peaks only one rule fires: the output is that rule's consequent."""
    cfg = HFConfig()
    hf = HFController(cfg)
    table = hf.rule_table
    for i, x in enumerate(LEVELS[1:-1], start=1):  # |e| < e1 rows (edge rows are PD, checked elsewhere)
        for k, y in enumerate(LEVELS):
            tau = hf.evaluate(x * cfg.e1, y * cfg.de_range, saturate=False)
            np.testing.assert_allclose(tau, table[:, i, k], rtol=0, atol=1e-12)


def test_bilinear_cell_coefficients_reproduce_corners() -> None:
    rng = np.random.default_rng(5)
    table = rng.normal(size=(3, 4))
    coef = bilinear_cell_coefficients(table)
    a, b = 1, 2
    c0, c1, c2, c3 = coef[a, b]
    assert abs(c0 - table[a, b]) < 1e-15
    assert abs(c0 + c1 - table[a + 1, b]) < 1e-15
    assert abs(c0 + c2 - table[a, b + 1]) < 1e-15
    assert abs(c0 + c1 + c2 + c3 - table[a + 1, b + 1]) < 1e-14


# --- continuity across the switch -------------------------------------------------------------------


@pytest.mark.parametrize(
    "cfg", [HFConfig(), random_config(np.random.default_rng(6))], ids=["default", "random"]
)
def test_torque_is_continuous_across_e1(cfg: HFConfig) -> None:
    """Jump |tau(+-(e1 + d)) - tau(+-(e1 - d))| <= 2 d L_e + 1e-9 N m for 401 de values, d -> 0."""
    hf = HFController(cfg)
    l_e, _ = lipschitz_constants(hf)
    des = np.linspace(-3.0, 3.0, 401)[:, None] * cfg.de_range  # (401, 4), beyond the universe too
    for sign in (1.0, -1.0):
        for d in (1e-2, 1e-4, 1e-6, 1e-9):
            outside = hf.evaluate(sign * (cfg.e1 + d) * np.ones_like(des), des, saturate=False)
            inside = hf.evaluate(sign * (cfg.e1 - d) * np.ones_like(des), des, saturate=False)
            jump = np.abs(outside - inside)
            assert np.all(jump <= 2 * d * l_e + ROUND_TOL_NM), (sign, d, jump.max())
    # At the threshold itself the fuzzy table and PD agree: no jump at all, saturated or not.
    for sign in (1.0, -1.0):
        e = sign * cfg.e1 * np.ones_like(des)
        np.testing.assert_allclose(
            hf.evaluate(e, des, saturate=False), cfg.kp * e + cfg.kd * des, rtol=0, atol=ROUND_TOL_NM
        )
        below = hf.evaluate(sign * np.nextafter(cfg.e1, 0) * np.ones_like(des), des)
        above = hf.evaluate(e, des)
        assert np.abs(below - above).max() < 1e-9


def test_discontinuity_detector_is_sensitive() -> None:
    """The continuity bound above does fail for a law with a jump (a 1 N m offset inside the band)."""
    hf = HFController()
    l_e, _ = lipschitz_constants(hf)
    d = 1e-6
    e_in = (hf.e1 - d) * np.ones(4)
    jumped = hf.evaluate(e_in, 0.3 * np.ones(4), saturate=False) + 1.0
    outside = hf.evaluate((hf.e1 + d) * np.ones(4), 0.3 * np.ones(4), saturate=False)
    assert np.all(np.abs(outside - jumped) > 2 * d * l_e + ROUND_TOL_NM)


finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
small = st.floats(min_value=-0.5, max_value=0.5, allow_nan=False)
vec4 = st.lists(finite, min_size=4, max_size=4).map(np.array)


@HYP
@given(
    e=st.lists(small, min_size=4, max_size=4),
    de=st.lists(finite, min_size=4, max_size=4),
    de_e=st.lists(small, min_size=4, max_size=4),
    de_de=st.lists(small, min_size=4, max_size=4),
)
def test_lipschitz(e, de, de_e, de_de) -> None:
    """|tau(a) - tau(b)| <= L_e |de| + L_de |d de| + 1e-9 N m (unsaturated law)."""
    hf = HFController()
    l_e, l_de = lipschitz_constants(hf)
    e, de, de_e, de_de = map(np.array, (e, de, de_e, de_de))
    a = hf.evaluate(e, de, saturate=False)
    b = hf.evaluate(e + de_e, de + de_de, saturate=False)
    assert np.all(np.abs(a - b) <= l_e * np.abs(de_e) + l_de * np.abs(de_de) + ROUND_TOL_NM)


# --- properties -------------------------------------------------------------------------------------


@HYP
@given(q=vec4, v=vec4, qr=vec4, vr=vec4, big=st.floats(min_value=1.0, max_value=1e6))
def test_torque_is_bounded(q, v, qr, vr, big) -> None:
    hf = HFController.default_config(torque_limits_nm=[50.0, 40.0, 30.0, 20.0])
    tau = hf.torque(q * big, v, qr, vr * big)
    assert tau.shape == (4,)
    assert np.all(np.abs(tau) <= hf.torque_limits_nm)


@HYP
@given(e=vec4, de=vec4)
def test_odd_symmetry(e, de) -> None:
    """tau(-e, -de) = -tau(e, de) to 1e-12 relative to the PD scale."""
    hf = HFController()
    scale = np.abs(hf.kp * e) + np.abs(hf.kd * de) + 1.0
    assert np.all(np.abs(hf.evaluate(-e, -de) + hf.evaluate(e, de)) <= 1e-12 * scale)
    assert np.all(np.abs(hf.torque(e, de, ZERO4, ZERO4) + hf.torque(ZERO4, ZERO4, e, de)) <= 1e-12 * scale)


@HYP
@given(
    mag=st.lists(st.floats(min_value=0.0, max_value=5.0), min_size=4, max_size=4),
    sign=st.lists(st.sampled_from([-1.0, 1.0]), min_size=4, max_size=4),
    de=vec4,
)
def test_reduces_to_pd_outside_e1(mag, sign, de) -> None:
    """|e| >= e1: HF equals the saturated PD controller with the same gains (to 1e-9 N m)."""
    hf = HFController()
    pd = PDController(kp=hf.kp, kd=hf.kd, torque_limits_nm=hf.torque_limits_nm)
    e = np.array(sign) * (hf.e1 + np.array(mag))
    np.testing.assert_allclose(
        hf.torque(ZERO4, ZERO4, e, de), pd.torque(ZERO4, ZERO4, e, de), rtol=0, atol=ROUND_TOL_NM
    )


@HYP
@given(e=st.lists(small, min_size=4, max_size=4), de=vec4, step=st.floats(min_value=1e-6, max_value=0.5))
def test_default_law_is_restoring(e, de, step) -> None:
    """Defaults: torque non-decreasing in e and in de (a stiffer error never gets a weaker push)."""
    hf = HFController()
    e, de = np.array(e), np.array(de)
    base = hf.evaluate(e, de, saturate=False)
    assert np.all(hf.evaluate(e + step, de, saturate=False) >= base - 1e-12)
    assert np.all(hf.evaluate(e, de + step, saturate=False) >= base - 1e-12)


def test_default_rate_slope_is_the_pd_damping() -> None:
    """Defaults: |d tau / d de| <= K_d everywhere (no extra damping to chatter at 1 kHz), = K_d at e = 0."""
    hf = HFController()
    _, l_de = lipschitz_constants(hf)
    np.testing.assert_allclose(l_de, hf.kd, rtol=1e-12)
    cfg = hf.config
    expected = 1.0 - (cfg.hold_gain - cfg.converging_gain) * cfg.kp * cfg.e1 / (cfg.kd * cfg.de_range)
    np.testing.assert_allclose(cfg.converging_damping, expected, rtol=1e-15)
    np.testing.assert_allclose(cfg.converging_damping, [0.765625, 0.625, 0.765625, 0.625], rtol=1e-15)
    explicit = HFConfig(converging_damping=0.9)
    np.testing.assert_array_equal(explicit.converging_damping, np.full(4, 0.9))
    # Auto damping never goes negative, even for a large stiffness step.
    steep = HFConfig(hold_gain=2.0, converging_gain=0.0, de_range=0.1)
    assert np.all(steep.converging_damping == 0.0)


def test_equilibrium_and_stiffening_near_zero() -> None:
    hf = HFController()
    np.testing.assert_array_equal(hf.torque(ZERO4, ZERO4, ZERO4, ZERO4), ZERO4)
    # Local stiffness near e = 0 at de = 0 is hold_gain * kp; at the band edge it is (2 - hold_gain) kp.
    d = 1e-4
    slope0 = hf.evaluate(d * np.ones(4), ZERO4) / d
    slope1 = (hf.evaluate(hf.e1, ZERO4) - hf.evaluate(hf.e1 - d, ZERO4)) / d
    np.testing.assert_allclose(slope0, hf.config.hold_gain * hf.kp, rtol=1e-9)
    np.testing.assert_allclose(slope1, (2 - hf.config.hold_gain) * hf.kp, rtol=1e-6)


def test_smaller_static_error_than_pd_under_a_constant_load() -> None:
    """1-DOF joint (I = 0.135 kg m^2) holding q_ref = 0 against 5 N m at 1 kHz: HF settles closer."""

    def settle(ctrl: JointController) -> float:
        q = np.zeros(4)
        v = np.zeros(4)
        for _ in range(3000):
            tau = ctrl.torque(q, v, ZERO4, ZERO4)
            v = v + 1e-3 * (tau - 5.0) / 0.135
            q = q + 1e-3 * v
        return float(abs(q[0]))

    pd_err, hf_err = settle(PDController()), settle(HFController())
    assert pd_err == pytest.approx(5.0 / 150.0, rel=1e-3)
    assert hf_err < 0.75 * pd_err


# --- interface and validation -----------------------------------------------------------------------


def test_interface_and_defaults() -> None:
    hf = HFController.default_config()
    assert isinstance(hf, JointController)
    # The walking PD's gains (hips, knees) and the URDF effort limit.
    np.testing.assert_array_equal(hf.kp, [150.0, 60.0, 150.0, 60.0])
    np.testing.assert_array_equal(hf.kd, [8.0, 2.0, 8.0, 2.0])
    np.testing.assert_array_equal(hf.torque_limits_nm, np.full(4, 50.0))
    out1 = hf.torque(ZERO4, ZERO4, np.full(4, 0.01), ZERO4)
    out2 = hf.torque(ZERO4, ZERO4, np.full(4, 0.02), ZERO4)
    assert not np.shares_memory(out1, out2)  # a fresh array every call
    assert hf.torque([0, 0, 0, 0], [0, 0, 0, 0], [0.01] * 4, [0, 0, 0, 0]).tolist() == out1.tolist()
    per_joint = HFController.default_config(kp=[100.0, 150.0, 200.0, 250.0], e1=[0.05, 0.1, 0.1, 0.2])
    np.testing.assert_allclose(
        per_joint.torque(ZERO4, ZERO4, np.full(4, 0.3), ZERO4), [30.0, 45.0, 50.0, 50.0], atol=1e-12
    )
    assert "PS" in hf.describe_rules(2)
    hf.reset()
    with pytest.raises(ValueError, match="read-only"):
        hf.torque_limits_nm[0] = 10.0  # cached by the fast path: must not be silently ignored
    variant = HFController(dataclasses.replace(hf.config, e1=0.05))
    np.testing.assert_array_equal(variant.e1, np.full(4, 0.05))
    np.testing.assert_array_equal(variant.kp, hf.kp)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"kp": -1.0}, "kp"),
        ({"kd": [8.0, 8.0, -0.1, 8.0]}, "kd"),
        ({"e1": 0.0}, "e1"),
        ({"e1": -0.1}, "e1"),
        ({"de_range": 0.0}, "de_range"),
        ({"torque_limits_nm": 0.0}, "torque_limits_nm"),
        ({"kp": np.nan}, "kp"),
        ({"e1": np.inf}, "e1"),
        ({"hold_gain": 2.5}, "hold_gain"),
        ({"diverging_gain": -0.5}, "diverging_gain"),
        ({"converging_damping": -1.0}, "converging_damping"),
        ({"kp": [1.0, 2.0, 3.0]}, "kp"),
    ],
)
def test_invalid_config_is_rejected(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        HFConfig(**overrides)


def test_invalid_inputs_are_rejected() -> None:
    hf = HFController()
    bad = np.array([0.0, np.nan, 0.0, 0.0])
    for args in [(bad, ZERO4, ZERO4, ZERO4), (ZERO4, ZERO4, ZERO4, np.array([np.inf, 0, 0, 0]))]:
        with pytest.raises(ValueError, match="non-finite"):
            hf.torque(*args)
    with pytest.raises(ValueError, match="length 4"):
        hf.torque(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        hf.evaluate(np.full(4, np.nan), ZERO4)
    with pytest.raises(ValueError, match="config"):
        HFController(config={"kp": 1.0})  # type: ignore[arg-type]
