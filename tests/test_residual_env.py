"""The batched residual environment: TorchRL specs, the walk it steps, rewards, resets, resume.

The central check: a walk stepped through the environment with a policy's actions is the walk that
policy makes inside the simulator's loop (``crane walk --controller hfcddpg-cl``), sample by sample.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from crane_dynamics.gait import LEG_JOINTS
from crane_rl.closed_loop.residual_env import REWARD_TERMS, ResidualWalkEnv, default_config
from crane_rl.learning.episode_stats import LENGTH_KEY, RETURN_KEY, with_episode_statistics
from crane_rl.walking.residual import ResidualCorrection, load_residual_policy
from crane_rl.walking.walks import WalkSpec, simulate_walk

STONES = (("stones", "step_length_m", 0.3),)


def _policy_actions(env: ResidualWalkEnv, policy, td):
    obs = td["observation"].double().numpy()
    return torch.as_tensor(np.stack([policy(o) for o in obs]), dtype=torch.float32)


def _step_with(env: ResidualWalkEnv, policy, td):
    td["action"] = _policy_actions(env, policy, td)
    return env.step(td)


def test_specs_pass_torchrl_checks() -> None:
    env = ResidualWalkEnv(default_config(episode_steps=3), num_walkers=2, seed=0)
    check_env_specs(env, seed=0)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_walk_stepped_here_is_the_policy_walk(backend) -> None:
    """Step one walker with the shipped policy's actions and compare with the same policy run in the loop
    (both on float32-rounded observations and actions, as the TorchRL tensors carry them)."""
    policy = load_residual_policy()

    def rounded(obs: np.ndarray) -> np.ndarray:
        return policy(obs.astype(np.float32).astype(float)).astype(np.float32).astype(float)

    walks = ResidualWalkEnv(
        default_config(episode_steps=5, cells=STONES, backend=backend), num_walkers=1, seed=3
    )
    env = with_episode_statistics(walks)  # the walk's return and length, TorchRL's RewardSum / StepCounter
    td = env.reset()
    walk = walks.walks[0]
    returns, steps = 0.0, 0
    while True:
        td = _step_with(env, rounded, td)["next"]
        returns += float(td["reward"])
        steps += 1
        if bool(td["done"]):
            break
    row = walks.pop_finished()[-1]
    assert row["walk_decisions"] == steps == int(td[LENGTH_KEY])
    assert float(td[RETURN_KEY]) == pytest.approx(returns, abs=1e-4)
    crane = walks.crane
    params = crane.params
    correction = ResidualCorrection(rounded, params.lower_limits_rad, params.upper_limits_rad)
    spec = WalkSpec(
        terrain="stones", step_length_m=0.3, steps=5, controller="hf", seed=walk.walk_seed,
        init_noise_rad=0.01, backend=backend,
    )  # fmt: skip
    direct = simulate_walk(spec, crane, correction=correction)
    here = walk.run.result
    assert here.termination == direct.result.termination
    # The reference backend runs the same Python either way; on the fast one the env's held ticks run
    # compiled (the policy walk with a Python policy in Python): the backends' agreement, 1e-9.
    tol = 0.0 if backend == "reference" else 1e-9
    assert here.t.shape == direct.result.t.shape
    for name in ("t", "qp", "vp", "tau"):
        np.testing.assert_allclose(getattr(here, name), getattr(direct.result, name), rtol=0, atol=tol)
    assert walk.run.metrics["same_deg"] == pytest.approx(direct.metrics["same_deg"], rel=0, abs=tol)
    assert row["walked"] == bool(direct.metrics["success"])


def test_both_backends_step_the_same_walks() -> None:
    policy = load_residual_policy()
    runs = {}
    for backend in ("fast", "reference"):
        env = ResidualWalkEnv(default_config(episode_steps=4, backend=backend), num_walkers=2, seed=1)
        td = env.reset()
        rewards = []
        for _ in range(40):
            td = env.step_and_maybe_reset(td.set("action", _policy_actions(env, policy, td)))[1]
            rewards.append(td["observation"].clone())
        runs[backend] = (torch.stack(rewards), [r["walk_seed"] for r in env.pop_finished()])
    np.testing.assert_allclose(runs["fast"][0].numpy(), runs["reference"][0].numpy(), atol=1e-5)
    assert runs["fast"][1] == runs["reference"][1]


def test_rewards_are_the_documented_terms() -> None:
    """Recompute the tracking term of every step from the walker's own reference log."""
    cfg = default_config(episode_steps=4, cells=STONES)
    env = ResidualWalkEnv(cfg, num_walkers=1, seed=0)
    td = env.reset()
    walk = env.walks[0]
    gait = walk.gait
    zero = torch.zeros(1, 2)
    start = len(gait.log_t)
    tracked, foothold_total = 0.0, 0.0
    for _ in range(300):
        out = env.step(td.set("action", zero))["next"]
        tracked += float(out["reward_terms", "tracking"])
        foothold_total += float(out["reward_terms", "foothold"])
        assert float(out["reward"]) == pytest.approx(sum(float(out["reward_terms", k]) for k in REWARD_TERMS))
        td = out
        if bool(out["done"]):
            break
    scale = cfg.residual.obs_scale
    ticks = []
    # Each step earns the states its action led to: every logged tick but the first decision tick (the
    # state before any action); the others are earned by the step before them, as the state it paused at.
    for k in range(start + 1, len(gait.log_t)):
        idx = list(LEG_JOINTS[1 - gait.log_stance[k]])
        d = gait.log_q[k][idx] - gait.log_q_ref[k][idx]
        ticks.append(1.0 - min(0.5 * (abs(d[0]) / scale[0] + abs(d[1]) / scale[1]), 1.0))
    assert tracked == pytest.approx(sum(ticks) / cfg.residual.decision_period_ticks, rel=1e-6)
    errors = [np.linalg.norm(s.achieved_xz - s.target_xz) for s in gait.steps if s.achieved_xz is not None]
    tol = gait.config.footholds.tolerance_m
    expected = -sum(cfg.foothold_weight * min(e / tol, cfg.foothold_cap) for e in errors)
    assert foothold_total == pytest.approx(expected, rel=1e-6, abs=1e-6)
    assert len(errors) >= 1


def test_ended_walkers_reset_alone_and_seeds_repeat() -> None:
    def run(seed):
        env = ResidualWalkEnv(default_config(episode_steps=3), num_walkers=3, seed=seed)
        td = env.reset()
        dones, rows = [], []
        for _ in range(150):
            action = torch.full((3, 2), 0.05)
            td_step, td = env.step_and_maybe_reset(td.set("action", action))
            dones.append(td_step["next", "done"].squeeze(-1).clone())
            rows += env.pop_finished()
        return torch.stack(dones), rows

    dones, rows = run(0)
    assert (dones.any(1) & ~dones.all(1)).any()  # walkers end on their own steps
    assert len(rows) >= int(dones.sum())
    again, rows_again = run(0)
    assert torch.equal(dones, again) and rows == rows_again
    _, rows_other = run(1)
    assert [r["walk_seed"] for r in rows_other] != [r["walk_seed"] for r in rows]


def test_snapshot_and_resume_continue_exactly() -> None:
    policy = load_residual_policy()
    cfg = default_config(episode_steps=4)
    env = ResidualWalkEnv(cfg, num_walkers=2, seed=5)
    td = env.reset()
    for _ in range(25):
        td = env.step_and_maybe_reset(td.set("action", _policy_actions(env, policy, td)))[1]
    snap = env.snapshot()
    later = []
    for _ in range(25):
        td = env.step_and_maybe_reset(td.set("action", _policy_actions(env, policy, td)))[1]
        later.append(td["observation"].clone())
    fresh = ResidualWalkEnv(cfg, num_walkers=2, seed=99)
    fresh.resume_from(snap)
    td2 = fresh.reset()
    resumed = []
    for _ in range(25):
        td2 = fresh.step_and_maybe_reset(td2.set("action", _policy_actions(fresh, policy, td2)))[1]
        resumed.append(td2["observation"].clone())
    assert torch.equal(torch.stack(later), torch.stack(resumed))
    with pytest.raises(ValueError, match="walkers"):
        ResidualWalkEnv(cfg, num_walkers=3).resume_from(snap)


def test_bad_arguments_are_clear_errors() -> None:
    with pytest.raises(ValueError, match="num_walkers"):
        ResidualWalkEnv(num_walkers=0)
    with pytest.raises(ValueError, match="episode_steps"):
        default_config(episode_steps=2)
    with pytest.raises(ValueError, match="cells"):
        default_config(cells=())


def test_the_fast_backend_runs_the_held_ticks_compiled() -> None:
    """On the fast backend the environment's walks have a compiled form (decision ticks handed to Python):
    without it the env would still be right, ten times slower."""
    env = ResidualWalkEnv(default_config(episode_steps=3), num_walkers=1, seed=0)
    env.reset()
    assert env.walks[0].walk.rollout._compiled is not None
    slow = ResidualWalkEnv(default_config(episode_steps=3, backend="reference"), num_walkers=1, seed=0)
    slow.reset()
    assert slow.walks[0].walk.rollout._compiled is None


def test_external_decisions_are_used_once_and_only_for_their_observation() -> None:
    from crane_rl.walking.residual import ExternalDecisions

    decisions = ExternalDecisions()
    with pytest.raises(RuntimeError, match="not handed out"):
        decisions(np.zeros(7))
    decisions.set(np.ones(7), np.array([0.01, -0.02]))
    with pytest.raises(RuntimeError, match="not handed out"):
        decisions(np.zeros(7))  # another tick's observation
    np.testing.assert_array_equal(decisions(np.ones(7)), [0.01, -0.02])
    with pytest.raises(RuntimeError, match="not handed out"):
        decisions(np.ones(7))  # used once
