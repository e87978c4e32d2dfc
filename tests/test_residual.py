"""The closed-loop residual policy: interface, constraint layer in the loop, policy files, ``hfcddpg-cl``.

Conventions (:mod:`crane_rl.walking.residual`): the policy maps the scaled 7-entry observation to a raw
swing-leg
reference increment; the constraint layer (eq. 16-17) bounds it to ``|Δ| <= Δq_max`` and keeps
``q_ref + Δ`` inside the joint limits at every tick.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from crane_dynamics.gait import LEG_JOINTS
from crane_rl.cli import main
from crane_rl.learning.checkpoint import POLICY_FORMAT, CheckpointError, save_atomic
from crane_rl.learning.corrector import load_corrector
from crane_rl.walking.hfcddpg import DATA_DIR
from crane_rl.walking.residual import (
    DEFAULT_RESIDUAL_POLICY,
    OBSERVATION_NAMES,
    ResidualConfig,
    ResidualCorrection,
    ResidualPolicy,
    load_residual_policy,
)
from crane_rl.walking.walks import WalkSpec, run_walk

LIMIT_TOL_RAD = 1e-12


def fake_context(v=None, v_ref=None, phase: float = 0.3) -> SimpleNamespace:
    """The parts of a CorrectionContext the observation reads."""
    step = SimpleNamespace(desired_speed_mps=0.7)
    state = SimpleNamespace(joint_positions=lambda: np.array([0.1, 0, 0, 0, 0]))
    return SimpleNamespace(
        gait=SimpleNamespace(steps=[step], lean_rad=0.2),
        state=state,
        sim=SimpleNamespace(hip_velocity_x=lambda _state: 0.75),
        v=np.zeros(4) if v is None else v,
        v_ref=np.zeros(4) if v_ref is None else v_ref,
        phase=phase,
    )


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="dq_max_rad"):
        ResidualConfig(dq_max_rad=(0.05, -1.0))
    with pytest.raises(ValueError, match="decision_period_ticks"):
        ResidualConfig(decision_period_ticks=0)
    with pytest.raises(ValueError, match="obs_scale must be 7"):
        ResidualConfig(obs_scale=(1.0, 1.0))
    with pytest.raises(ValueError, match="unknown residual config keys"):
        ResidualConfig.from_dict({"gain": 1.0})
    cfg = ResidualConfig(decision_period_ticks=5)
    assert ResidualConfig.from_dict(cfg.to_dict()) == cfg


@settings(max_examples=200, deadline=None)
@given(
    stance=st.sampled_from([0, 1]),
    q_ref=st.lists(st.floats(-1.8, 0.6), min_size=4, max_size=4),
    deviation=st.lists(st.floats(-0.5, 0.5), min_size=4, max_size=4),
    raw=st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2),
)
def test_layer_bounds_every_tick(limits, stance, q_ref, deviation, raw) -> None:
    """Whatever the policy proposes, |Δ| <= Δq_max and the corrected reference stays inside the limits."""
    lower, upper = limits
    q_ref = np.clip(np.array(q_ref), lower, upper)
    q = q_ref + np.array(deviation)
    cfg = ResidualConfig()
    correction = ResidualCorrection(lambda obs: np.array(raw), lower, upper, cfg)
    out = correction(q_ref, q, stance, fake_context())
    idx = list(LEG_JOINTS[1 - stance])
    other = list(LEG_JOINTS[stance])
    assert np.all(np.abs(out[idx] - q_ref[idx]) <= np.array(cfg.dq_max_rad) + LIMIT_TOL_RAD)
    assert np.all(out[idx] >= lower[idx] - LIMIT_TOL_RAD) and np.all(out[idx] <= upper[idx] + LIMIT_TOL_RAD)
    np.testing.assert_array_equal(out[other], q_ref[other])  # the stance leg is never touched


def test_decisions_are_held_and_restart_at_a_new_swing_leg(limits) -> None:
    lower, upper = limits
    seen: list[np.ndarray] = []

    def policy(obs: np.ndarray) -> np.ndarray:
        seen.append(obs)
        return np.array([0.01 * len(seen), 0.0])

    cfg = ResidualConfig(decision_period_ticks=4)
    correction = ResidualCorrection(policy, lower, upper, cfg)
    q_ref = np.array([-0.2, 0.3, -0.3, 0.4])
    for _ in range(9):
        correction(q_ref, q_ref, 0, fake_context())
    assert len(seen) == 3  # ticks 0, 4, 8
    correction(q_ref, q_ref, 1, fake_context())  # touchdown: the other leg swings
    assert len(seen) == 4


def test_a_reused_walker_resets_the_residual() -> None:
    """Running the same controller twice gives the same walk (the held decision is reset)."""
    from crane_dynamics.gait import standing_start
    from crane_dynamics.model import default_crane
    from crane_dynamics.simulator import HybridSimulator
    from crane_rl.walking.walks import build_controller, build_terrain

    spec = WalkSpec(terrain="stones", step_length_m=0.3, steps=4, controller="hfcddpg-cl")
    crane = default_crane()
    terrain = build_terrain(spec)
    sim = HybridSimulator(crane, terrain)
    controller = build_controller(spec, crane, terrain)
    first = sim.run(controller, standing_start(sim), n_steps=4)
    # As a finished run could leave it: mid-decision, on the leg the next run's first foothold step
    # swings (after the 2 start-up touchdowns the stance is the initial one again).
    controller.reference_correction._ticks = 7
    controller.reference_correction._stance = standing_start(sim).stance
    second = sim.run(controller, standing_start(sim), n_steps=4)
    np.testing.assert_array_equal(first.qp, second.qp)


def test_observation_entries(limits) -> None:
    lower, upper = limits
    got: list[np.ndarray] = []
    cfg = ResidualConfig()
    correction = ResidualCorrection(lambda obs: got.append(obs) or np.zeros(2), lower, upper, cfg)
    q_ref = np.array([-0.2, 0.3, -0.3, 0.4])
    q = q_ref + np.array([0.0, 0.0, 0.013, -0.019])  # stance 0: the right leg (q3, q4) swings
    v = np.array([0.0, 0.0, 0.3, 0.6])
    correction(q_ref, q, 0, fake_context(v=v, phase=2.0))
    expected = np.array([0.013, -0.019, 0.3, 0.6, cfg.max_phase, 0.05, -0.1]) / np.array(cfg.obs_scale)
    np.testing.assert_allclose(got[0], expected, atol=1e-12)
    assert len(OBSERVATION_NAMES) == got[0].size


def test_shipped_policy_loads_and_is_bounded() -> None:
    policy = load_residual_policy()
    assert isinstance(policy, ResidualPolicy)
    assert DEFAULT_RESIDUAL_POLICY.is_file()
    assert policy.metadata["decisions"] > 0
    out = policy(np.random.default_rng(0).normal(size=(len(OBSERVATION_NAMES),)) * 5)
    assert out.shape == (2,) and np.all(np.abs(out) <= np.array(policy.config.dq_max_rad))


def test_bad_policy_files_give_clear_errors(tmp_path) -> None:
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"\x00not a torch file")
    with pytest.raises(CheckpointError, match="not a readable"):
        load_residual_policy(corrupt)
    with pytest.raises(CheckpointError, match="offline deviation corrector"):
        load_residual_policy(DATA_DIR / "corrector_state1.pt")
    with pytest.raises(CheckpointError, match="closed-loop residual policy"):
        load_corrector(DEFAULT_RESIDUAL_POLICY)
    malformed = tmp_path / "malformed.pt"
    save_atomic(
        {
            "format": POLICY_FORMAT,
            "version": 1,
            "kind": "closed-loop-residual",
            "residual_config": ResidualConfig().to_dict(),
            "actor_state_dict": {"mlp.0.weight": torch.zeros(3, 2), "mlp.0.bias": torch.zeros(3)},
        },
        malformed,
    )
    with pytest.raises(CheckpointError, match="incomplete or malformed"):
        load_residual_policy(malformed)
    assert main(["walk", "--controller", "hfcddpg-cl", "--policy", str(corrupt), "--steps", "3"]) == 2


@pytest.mark.slow
def test_hfcddpg_cl_walks_out_of_the_box() -> None:
    spec = WalkSpec(terrain="stones", step_length_m=0.3, steps=6, controller="hfcddpg-cl")
    _, metrics = run_walk(spec)
    assert metrics["success"], metrics.get("termination")
    assert metrics["spec"]["controller"] == "hfcddpg-cl"
    _, plain = run_walk(WalkSpec(terrain="stones", step_length_m=0.3, steps=6, controller="hf"))
    assert metrics["same_deg"] != plain["same_deg"]  # the residual acts
