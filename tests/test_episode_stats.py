"""Tests of :mod:`crane_rl.learning.episode_stats`: TorchRL's RewardSum / StepCounter as the trainers read
them, and their running values carried across a checkpoint."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from crane_rl.learning.ddpg_run import make_collector
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig
from crane_rl.learning.episode_stats import (
    LENGTH_KEY,
    RETURN_KEY,
    finished_episodes,
    resume_statistics,
    running_statistics,
    with_episode_statistics,
)

CONFIG = DeviationEnvConfig(max_steps=7)


def _policy() -> TensorDictModule:
    """A deterministic policy (a run and its resumed copy must take the same actions)."""
    return TensorDictModule(lambda obs: -0.3 * obs, in_keys=["observation"], out_keys=["action"])


def _env(seed: int = 0):
    base = DeviationEnv(CONFIG, batch_size=3, seed=seed)
    return base, with_episode_statistics(base)


def test_finished_episodes_are_the_sums_and_counts_of_their_steps() -> None:
    _, env = _env()
    batch = env.rollout(30, _policy(), break_when_any_done=False)  # [envs, steps]
    reward = batch["next", "reward"].squeeze(-1)
    done = batch["next", "done"].squeeze(-1)
    expected, running, steps = [], torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.long)
    for t in range(batch.shape[1]):
        running += reward[:, t].double()
        steps += 1
        for i in range(3):
            if done[i, t]:
                expected.append((t, i, float(running[i]), int(steps[i])))
                running[i], steps[i] = 0.0, 0
    found = finished_episodes(batch)
    assert len(found) == len(expected) == 12  # 30 steps of 7-step episodes: 4 per env
    for (t, i, ret, n), (t2, i2, ret2, n2) in zip(found, expected, strict=True):
        assert (t, i, n) == (t2, i2, n2) and ret == pytest.approx(ret2, rel=1e-6)
    stats = running_statistics(batch)
    assert stats[LENGTH_KEY].squeeze(-1).tolist() == steps.tolist()  # 30 = 4 x 7 + 2 steps in progress
    torch.testing.assert_close(stats[RETURN_KEY].squeeze(-1).double(), running, rtol=1e-6, atol=1e-6)


def test_a_resumed_collector_continues_the_episode_statistics_exactly() -> None:
    base, env = _env()
    collector = make_collector(env, _policy(), frames_per_batch=15)
    first, second = (b.clone() for b, _ in zip(collector, range(2), strict=False))
    collector.shutdown()

    base, env = _env()
    collector = make_collector(env, _policy(), frames_per_batch=15)
    head = next(iter(collector)).clone()
    snapshot, stats = base.snapshot(), running_statistics(head)
    collector.shutdown()
    assert stats[LENGTH_KEY].min() > 0  # episodes in progress at the checkpoint

    base, env = _env(seed=99)  # another seed: everything must come from the snapshot
    base.resume_from(snapshot)
    resume_statistics(env, stats)
    collector = make_collector(env, _policy(), frames_per_batch=15)
    resumed = next(iter(collector))
    collector.shutdown()
    torch.testing.assert_close(head["next", RETURN_KEY], first["next", RETURN_KEY], rtol=0, atol=0)
    for key in (RETURN_KEY, LENGTH_KEY):
        torch.testing.assert_close(resumed["next", key], second["next", key], rtol=0, atol=0)
    assert finished_episodes(resumed) == finished_episodes(second)


def test_without_the_held_statistics_a_resumed_run_would_restart_them() -> None:
    """The failure the transform prevents: the collector's first reset zeroes the running sums."""
    base, env = _env()
    collector = make_collector(env, _policy(), frames_per_batch=15)
    head = next(iter(collector)).clone()
    collector.shutdown()
    base2, env2 = _env()
    base2.resume_from(base.snapshot())
    collector = make_collector(env2, _policy(), frames_per_batch=15)
    restarted = next(iter(collector))
    collector.shutdown()
    assert restarted["step_count"][:, 0].max() == 0 < running_statistics(head)[LENGTH_KEY].min()


def test_statistics_of_another_batch_size_are_refused() -> None:
    _, env = _env()
    resume_statistics(env, {LENGTH_KEY: torch.zeros(5, 1, dtype=torch.long)})
    with pytest.raises(ValueError, match="a checkpoint of another batch size"):
        env.reset()
    with pytest.raises(TypeError, match="with_episode_statistics"):
        resume_statistics(DeviationEnv(CONFIG, batch_size=3).append_transform(lambda td: td), {})


def test_only_a_full_reset_continues_the_held_statistics() -> None:
    """A partial reset starts new episodes (the env drops its resume too): their counts start at zero."""
    from tensordict import TensorDict

    _, env = _env()
    env.reset()
    resume_statistics(env, {LENGTH_KEY: torch.full((3, 1), 50), RETURN_KEY: torch.full((3, 1), -9.0)})
    partial = TensorDict({"_reset": torch.tensor([[True], [False], [False]])}, batch_size=[3])
    out = env.reset(partial)
    assert out[LENGTH_KEY][0].item() == 0 and out[RETURN_KEY][0].item() == 0.0
    assert env.reset()[LENGTH_KEY].max() == 0  # dropped, not kept for a later reset


def test_the_replay_buffer_keeps_no_episode_statistics() -> None:
    from crane_rl.learning.agents import make_agent
    from crane_rl.learning.ddpg_run import DDPGLearner

    _, env = _env()
    agent = make_agent("cddpg", CONFIG, hidden=(8, 8))
    learner = DDPGLearner(
        agent.actor, agent.critic, gamma=0.9, tau=0.1, actor_lr=1e-3, critic_lr=1e-3, buffer_size=64,
        batch_size=4,
    )  # fmt: skip
    batch = env.rollout(5, _policy(), break_when_any_done=False)
    assert RETURN_KEY in batch["next"].keys()
    learner.add(batch)
    stored = learner.buffer.sample(4)
    keys = set(stored.keys(True, True))
    assert not keys & {RETURN_KEY, LENGTH_KEY, ("next", RETURN_KEY), ("next", LENGTH_KEY)}
    assert {"observation", "action", ("next", "reward")} <= keys
