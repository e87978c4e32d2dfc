"""Cost of one joint-controller call for all four joints [µs]: HF fast path vs numpy vs scikit-fuzzy vs PD.

Run with ``pytest tests/benchmarks/test_controller_benchmark.py --benchmark-enable`` (the project's default
``--benchmark-disable`` runs each case once, as a smoke test). No timing is asserted.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import skfuzzy as fuzz

from crane_dynamics.controllers import HFConfig, HFController, PDController
from crane_dynamics.controllers.hf import LEVELS

Torque = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def skfuzzy_torque(cfg: HFConfig) -> Torque:
    """The HF law evaluated by scikit-fuzzy memberships + explicit Sugeno inference (library baseline).

    Membership functions are sampled once (``skfuzzy.trimf`` on 401-point universes); each call fuzzifies
    with ``skfuzzy.interp_membership``, applies product AND and the weighted average, per joint.
    """
    table = cfg.rule_table()
    sets = []
    for j in range(4):
        per_input = []
        for half in (float(cfg.e1[j]), float(cfg.de_range[j])):
            universe = np.linspace(-half, half, 401)
            peaks = half * LEVELS
            mfs = [
                fuzz.trimf(universe, [peaks[max(k - 1, 0)], p, peaks[min(k + 1, 4)]])
                for k, p in enumerate(peaks)
            ]
            per_input.append((universe, mfs))
        sets.append(per_input)

    def torque(q, v, q_ref, v_ref):
        e = q_ref - q
        de = v_ref - v
        tau = np.empty(4)
        for j in range(4):
            if abs(e[j]) >= cfg.e1[j]:
                tau[j] = cfg.kp[j] * e[j] + cfg.kd[j] * de[j]
                continue
            de_c = min(max(de[j], -cfg.de_range[j]), cfg.de_range[j])
            (ue, mfe), (ud, mfd) = sets[j]
            mu_e = np.array([fuzz.interp_membership(ue, mf, e[j]) for mf in mfe])
            mu_d = np.array([fuzz.interp_membership(ud, mf, de_c) for mf in mfd])
            w = np.outer(mu_e, mu_d)
            tau[j] = (w * table[j]).sum() / w.sum() + cfg.kd[j] * (de[j] - de_c)
        return np.clip(tau, -cfg.torque_limits_nm, cfg.torque_limits_nm)

    return torque


def _implementations() -> dict[str, Torque]:
    hf = HFController.default_config()
    return {
        "hf_fast": hf.torque,
        "hf_skfuzzy": skfuzzy_torque(hf.config),
        "pd": PDController().torque,
    }


IMPLEMENTATIONS = _implementations()

#: Inputs with every joint inside the fuzzy band (the usual tracking case) or every joint in the PD band.
CASES = {
    "fuzzy_band": (np.array([0.02, -0.03, 0.05, -0.07]), np.array([0.3, -1.2, 0.8, 2.5])),
    "pd_band": (np.array([0.2, -0.3, 0.15, -0.4]), np.array([0.3, -1.2, 0.8, 2.5])),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", sorted(IMPLEMENTATIONS))
def test_controller_call(benchmark, name: str, case: str) -> None:
    benchmark.group = f"joint controller, 4 joints, {case}"
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, 4)
    v = rng.uniform(-2.0, 2.0, 4)
    e, de = CASES[case]
    tau = benchmark(IMPLEMENTATIONS[name], q, v, q + e, v + de)
    assert tau.shape == (4,)
    if name.startswith("hf"):  # all HF implementations compute the same law (to 1e-9 N m)
        np.testing.assert_allclose(tau, IMPLEMENTATIONS["hf_fast"](q, v, q + e, v + de), rtol=0, atol=1e-9)
