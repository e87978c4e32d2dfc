"""Throughput of the deviation task (pytest-benchmark; never a timed assert).

Run with ``pytest tests/benchmarks/test_rl_benchmark.py --benchmark-enable``; in the normal test run
(``--benchmark-disable``) each body runs once as a smoke test.
"""

from __future__ import annotations

import pytest
import torch

from crane_rl.learning.agents import make_agent
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig

torch.set_num_threads(1)

STEPS = 200


@pytest.mark.parametrize("batch", [1, 16, 256])
def test_env_steps_per_second(benchmark, batch: int) -> None:
    """Env steps (random actions, auto-reset); steps/s = batch * STEPS / time."""
    benchmark.group = "rl-env-steps"
    benchmark.extra_info["env_steps_per_round"] = batch * STEPS
    env = DeviationEnv(DeviationEnvConfig(terminate_on_violation=True), batch_size=batch, seed=0)

    def run() -> None:
        td = env.reset()
        for _ in range(STEPS):
            td["action"] = env.action_spec.rand()
            _, td = env.step_and_maybe_reset(td)

    benchmark(run)


@pytest.mark.parametrize("loss_class", ["DDPGLoss", "LeanDDPGLoss"])
@pytest.mark.parametrize("hidden", [(64, 64), (256, 256)])
def test_gradient_updates_per_second(benchmark, hidden: tuple[int, int], loss_class: str) -> None:
    """One DDPG update (loss_actor + loss_value, one backward, grouped Adam, soft update), batch 128:
    TorchRL's DDPGLoss + SoftUpdate and the trainers' LeanDDPGLoss + LeanSoftUpdate (the same numbers)."""
    from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators, group_optimizers

    from crane_rl.learning.ddpg_loss import LeanDDPGLoss, LeanSoftUpdate

    benchmark.group = "rl-gradient-updates"
    cfg = DeviationEnvConfig()
    agent = make_agent("cddpg", cfg, hidden=hidden)
    if loss_class == "DDPGLoss":
        loss = DDPGLoss(agent.actor, agent.critic, delay_actor=True, delay_value=True)
        loss.make_value_estimator(ValueEstimators.TD0, gamma=0.9)
        upd = SoftUpdate(loss, tau=0.01)
    else:
        loss = LeanDDPGLoss(agent.actor, agent.critic, gamma=0.9)
        upd = LeanSoftUpdate(loss, tau=0.01)
    opt = group_optimizers(
        torch.optim.Adam([p for p in loss.actor_network_params.flatten_keys().values() if p.requires_grad]),
        torch.optim.Adam([p for p in loss.value_network_params.flatten_keys().values() if p.requires_grad]),
    )
    env = DeviationEnv(cfg, batch_size=128, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    batch = env.step(td)

    def update() -> None:
        out = loss(batch.clone(False))
        opt.zero_grad(set_to_none=True)
        (out["loss_actor"] + out["loss_value"]).backward()
        opt.step()
        upd.step()

    benchmark(update)


@pytest.mark.parametrize("hidden", [(64, 64), (256, 256)])
def test_plain_pytorch_gradient_updates_per_second(benchmark, hidden: tuple[int, int]) -> None:
    """The same update written in plain PyTorch on the same networks (TD(0) target from target copies,
    the actor's loss through a frozen critic, Adam, soft update): the anchor of the TorchRL row above
    (TorchRL within 1.1x)."""
    import copy

    benchmark.group = "rl-gradient-updates"
    cfg = DeviationEnvConfig()
    agent = make_agent("cddpg", cfg, hidden=hidden)
    actor, critic = agent.actor, agent.critic
    actor_target, critic_target = copy.deepcopy(actor), copy.deepcopy(critic)
    actor_opt = torch.optim.Adam(actor.parameters())
    critic_opt = torch.optim.Adam(critic.parameters())
    env = DeviationEnv(cfg, batch_size=128, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    batch = env.step(td)
    obs, action = batch["observation"], batch["action"]
    next_obs, reward = batch["next", "observation"], batch["next", "reward"]
    not_done = 1.0 - batch["next", "terminated"].float()
    actor_net, critic_net = actor.module[0].module, critic.module
    layer = actor.module[1].module
    actor_target_net, layer_target = actor_target.module[0].module, actor_target.module[1].module
    critic_target_net = critic_target.module
    pairs = list(
        zip(
            list(actor_target.parameters()) + list(critic_target.parameters()),
            list(actor.parameters()) + list(critic.parameters()),
            strict=True,
        )
    )

    def update() -> None:
        with torch.no_grad():
            next_action = layer_target(next_obs, actor_target_net(next_obs))
            target = reward + 0.9 * not_done * critic_target_net(next_obs, next_action)
        loss_value = (critic_net(obs, action) - target).pow(2).mean()
        critic_opt.zero_grad(set_to_none=True)
        loss_value.backward()
        critic_opt.step()
        for p in critic_net.parameters():
            p.requires_grad_(False)
        loss_actor = -critic_net(obs, layer(obs, actor_net(obs))).mean()
        actor_opt.zero_grad(set_to_none=True)
        loss_actor.backward()
        actor_opt.step()
        for p in critic_net.parameters():
            p.requires_grad_(True)
        with torch.no_grad():
            for target_p, p in pairs:
                target_p.lerp_(p, 0.01)

    benchmark(update)


def test_training_run_1k_steps(benchmark) -> None:
    """A whole short training run, default settings (collector + buffer + updates)."""
    from crane_rl.learning.training import TrainConfig, train

    benchmark.group = "rl-training-run"
    config = TrainConfig(total_steps=1000)
    benchmark.pedantic(lambda: train(config, None, progress=False), rounds=1, iterations=1)


def test_corrector_call(benchmark, tmp_path) -> None:
    """One numpy corrector call for a single (hip, knee) deviation (the 1 kHz walking-loop budget)."""
    import numpy as np

    from crane_rl.learning.checkpoint import save_atomic
    from crane_rl.learning.corrector import load_corrector
    from crane_rl.learning.training import TrainConfig, _policy_payload

    benchmark.group = "rl-corrector"
    config = TrainConfig()
    agent = make_agent("cddpg", config.env, hidden=config.hidden)
    save_atomic(_policy_payload(config, agent, 0), tmp_path / "policy.pt")
    corrector = load_corrector(tmp_path / "policy.pt")
    deviation = np.array([0.12, -0.05])
    benchmark(corrector, deviation)
