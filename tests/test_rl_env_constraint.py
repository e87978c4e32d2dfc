"""Deviation environment specs and the eq. 16–17 constraint layer (property tests, noise included)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from crane_rl.learning.agents import make_agent
from crane_rl.learning.constraint_layer import ConstraintLayer, constrain_increment, constrain_increment_np
from crane_rl.learning.deviation_env import (
    QUADRANT_SIGNS,
    DeviationEnv,
    DeviationEnvConfig,
    deviation_bounds_from_joint_limits,
    oracle_return,
)

torch.set_num_threads(1)

TOL = 1e-6


@pytest.mark.parametrize("terminate", [False, True])
@pytest.mark.parametrize("batch", [1, 8])
def test_check_env_specs(terminate: bool, batch: int) -> None:
    env = DeviationEnv(DeviationEnvConfig(terminate_on_violation=terminate), batch_size=batch, seed=0)
    check_env_specs(env, seed=0)


@pytest.mark.parametrize("quadrant", [1, 2, 3, 4])
def test_reset_draws_in_the_quadrant(quadrant: int) -> None:
    cfg = DeviationEnvConfig(quadrant=quadrant)
    env = DeviationEnv(cfg, batch_size=256, seed=1)
    s = env.reset()["observation"].numpy()
    signs = np.asarray(QUADRANT_SIGNS[quadrant])
    assert np.all(s * signs >= 0)
    assert np.all(np.abs(s) <= np.asarray(cfg.e_max_rad) + 1e-7)
    assert np.abs(s).max(0).min() > 0.8 * min(cfg.e_max_rad)  # spread up to |e_max|


def test_env_seed_reproducible_and_partial_reset_keeps_others() -> None:
    a = DeviationEnv(batch_size=4, seed=3).reset()["observation"]
    b = DeviationEnv(batch_size=4, seed=3).reset()["observation"]
    assert torch.equal(a, b)
    env = DeviationEnv(DeviationEnvConfig(max_steps=3), batch_size=4, seed=0)
    roll = env.rollout(10, break_when_any_done=False)  # auto-reset inside
    lengths = roll["next", "truncated"].squeeze(-1).sum(1)
    assert torch.all(lengths == 3)  # every env truncates exactly every 3 steps


def test_violation_is_never_rewarding() -> None:
    """Terminate-on-violation: violating now scores less than staying put until truncation."""
    cfg = DeviationEnvConfig(terminate_on_violation=True)
    low, high = cfg.bounds()
    seen = 0
    for start in ([high[0] - 0.01, high[1] - 0.01], [low[0] + 0.01, 0.0], [0.0, 0.0]):
        for away in (np.array([1.0, 1.0]), np.array([-1.0, -1.0])):
            env = DeviationEnv(cfg, batch_size=1, seed=0)
            td = env.reset()
            td["observation"] = torch.tensor([start], dtype=torch.float32)
            env._state = td["observation"].clone()
            stay = 0.0
            s = np.asarray(start)
            for _ in range(cfg.max_steps):
                stay += 1.0 - np.mean(np.abs(s) / cfg.reward_scale())
            td["action"] = torch.tensor(np.array([away * cfg.dq_max_rad[0]]), dtype=torch.float32)
            out = env.step(td)["next"]
            if bool(out["violation"]):
                seen += 1
                assert bool(out["terminated"]) and float(out["reward"]) == -cfg.violation_penalty
                assert float(out["reward"]) < 0.0 <= stay
    assert seen >= 2
    # every in-box step is worth >= 0 and at most 1
    env = DeviationEnv(cfg, batch_size=64, seed=0)
    roll = env.rollout(30, break_when_any_done=False)
    r = roll["next", "reward"][~roll["next", "violation"]]
    assert torch.all((r >= 0) & (r <= 1))


def test_oracle_return_is_an_upper_bound_of_a_random_policy() -> None:
    cfg = DeviationEnvConfig()
    env = DeviationEnv(cfg, batch_size=32, seed=0)
    td = env.reset()
    s0 = td["observation"].numpy().copy()
    roll = env.rollout(cfg.max_steps, auto_reset=False, tensordict=td)
    returns = roll["next", "reward"].sum((1, 2)).numpy()
    oracle = np.array([oracle_return(s, cfg) for s in s0])
    assert np.all(returns <= oracle + 1e-4)


def test_bounds_from_joint_limits() -> None:
    low, high = deviation_bounds_from_joint_limits(np.array([-0.5, 0.8]))
    assert np.allclose(low, [-np.pi / 2 + 0.5, -0.8]) and np.allclose(high, [0.5, np.deg2rad(100) - 0.8])
    with pytest.raises(ValueError):
        deviation_bounds_from_joint_limits(np.array([0.5, 0.8]))
    with pytest.raises(ValueError):
        DeviationEnvConfig(quadrant=5)


angles = st.floats(-2.0, 2.0, allow_nan=False, width=32)


@settings(max_examples=200, deadline=None)
@given(
    frac=st.tuples(st.floats(0, 1), st.floats(0, 1)),
    inc=st.tuples(angles, angles),
    dq=st.tuples(st.floats(1e-3, 0.5), st.floats(1e-3, 0.5)),
    lo=st.tuples(st.floats(-1.5, 0.0), st.floats(-1.5, 0.0)),
    hi=st.tuples(st.floats(0.0, 1.5), st.floats(0.0, 1.5)),
)
def test_layer_keeps_increment_and_next_state_in_bounds(frac, inc, dq, lo, hi) -> None:
    lo, hi, dq = np.asarray(lo), np.asarray(hi), np.asarray(dq)
    s = lo + np.asarray(frac) * (hi - lo)
    layer = ConstraintLayer(dq, lo, hi)
    t = lambda x: torch.tensor(np.asarray(x), dtype=torch.float32)  # noqa: E731
    a = layer(t(s), t(inc)).numpy().astype(float)
    s32 = t(s).numpy().astype(float)
    assert np.all(np.abs(a) <= dq + TOL)
    assert np.all(s32 + a >= lo - TOL) and np.all(s32 + a <= hi + TOL)
    an = constrain_increment_np(s, np.asarray(inc), dq, lo, hi)
    assert np.all(np.abs(an) <= dq + 1e-12) and np.all(s + an >= lo - 1e-12) and np.all(s + an <= hi + 1e-12)
    # inside the box and within ±dq the layer is the identity
    small = np.clip(np.asarray(inc), -dq, dq)
    if np.all(s + small >= lo) and np.all(s + small <= hi):
        assert np.allclose(an, small, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    quadrant=st.sampled_from([1, 2, 3, 4]),
    noise=st.floats(0.0, 20.0),
    warm=st.booleans(),
)
def test_cddpg_exploration_policy_never_violates(seed: int, quadrant: int, noise: float, warm: bool) -> None:
    """Actor + (large) noise before the layer + env: no violation, states stay in the box."""
    torch.manual_seed(seed)
    cfg = DeviationEnvConfig(quadrant=quadrant)
    agent = make_agent("cddpg", cfg, hidden=(8,), noise_std_fraction=noise)
    agent.warmup.active = warm
    env = DeviationEnv(cfg, batch_size=16, seed=seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        roll = env.rollout(40, agent.exploration_policy, break_when_any_done=False)
    low, high = cfg.bounds()
    assert not roll["next", "violation"].any()
    nxt = roll["next", "observation"].numpy()
    assert np.all(nxt >= low - 1e-7) and np.all(nxt <= high + 1e-7)
    act = roll["action"].numpy()
    assert np.all(np.abs(act) <= np.asarray(cfg.dq_max_rad) + TOL)


def test_ddpg_without_layer_can_violate_and_terminates() -> None:
    torch.manual_seed(0)
    cfg = DeviationEnvConfig(terminate_on_violation=True)
    agent = make_agent("ddpg", cfg, hidden=(8,), noise_std_fraction=2.0)
    env = DeviationEnv(cfg, batch_size=16, seed=0)
    with torch.no_grad():
        roll = env.rollout(60, agent.exploration_policy, break_when_any_done=False)
    v = roll["next", "violation"]
    assert v.any()
    assert torch.equal(roll["next", "terminated"][v], v[v])


def test_torch_and_numpy_layers_agree() -> None:
    rng = np.random.default_rng(0)
    s, a = rng.uniform(-0.3, 0.3, (100, 2)), rng.uniform(-0.2, 0.2, (100, 2))
    dq, lo, hi = np.array([0.05, 0.07]), np.array([-0.3, -0.3]), np.array([0.3, 0.3])
    t = constrain_increment(*(torch.tensor(x) for x in (s, a, dq, lo, hi))).numpy()
    assert np.allclose(t, constrain_increment_np(s, a, dq, lo, hi))
