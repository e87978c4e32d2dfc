"""LeanDDPGLoss and LeanSoftUpdate against TorchRL's DDPGLoss and SoftUpdate: the same losses, gradients
and target parameters, through target updates and a state-dict round trip."""

from __future__ import annotations

import copy

import pytest
import torch
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from crane_rl.learning.agents import make_agent
from crane_rl.learning.ddpg_loss import LeanDDPGLoss, LeanSoftUpdate
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig


def _batch(cfg: DeviationEnvConfig):
    env = DeviationEnv(cfg, batch_size=64, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    batch = env.step(td)
    batch["next", "terminated"][:7] = True  # some terminal transitions: the target drops Q'
    return batch


@pytest.mark.parametrize("method", ["cddpg", "ddpg"])
def test_same_losses_and_gradients_as_ddpg_loss(method) -> None:
    torch.manual_seed(0)
    cfg = DeviationEnvConfig(terminate_on_violation=True)
    agent = make_agent(method, cfg, hidden=(16, 16))
    twin = copy.deepcopy(agent)
    reference = DDPGLoss(agent.actor, agent.critic, delay_actor=True, delay_value=True)
    reference.make_value_estimator(ValueEstimators.TD0, gamma=0.9)
    lean = LeanDDPGLoss(twin.actor, twin.critic, gamma=0.9)
    lean.load_state_dict(reference.state_dict())
    updaters = SoftUpdate(reference, tau=0.3), LeanSoftUpdate(lean, tau=0.3)
    batch = _batch(cfg)
    for _ in range(4):  # online and target networks drift apart: the target networks matter
        out_ref, out_lean = reference(batch.clone(False)), lean(batch.clone(False))
        for key in ("loss_actor", "loss_value", "target_value_max", "pred_value_max"):
            torch.testing.assert_close(out_lean[key], out_ref[key], rtol=0, atol=0)
        for loss, out in ((reference, out_ref), (lean, out_lean)):
            loss.zero_grad(set_to_none=True)
            (out["loss_actor"] + out["loss_value"]).backward()
        params_ref, params_lean = dict(reference.named_parameters()), dict(lean.named_parameters())
        assert params_ref.keys() == params_lean.keys()
        for name, p in params_ref.items():
            torch.testing.assert_close(params_lean[name].grad, p.grad, rtol=0, atol=0, msg=name)
        with torch.no_grad():
            for name, p in params_ref.items():
                p.sub_(0.5 * p.grad)
                params_lean[name].sub_(0.5 * params_lean[name].grad)
        for updater in updaters:
            updater.step()
        for name, target in reference.target_value_network_params.flatten_keys().items():
            torch.testing.assert_close(lean.target_value_network_params.flatten_keys()[name], target)
    # a reloaded loss goes on with the same numbers (the target copies hold the loaded tensors), and so
    # does its updater after the load
    again = LeanDDPGLoss(copy.deepcopy(twin.actor), copy.deepcopy(twin.critic), gamma=0.9)
    again_updater = LeanSoftUpdate(again, tau=0.3)
    again_updater.step()  # its fused lists built before the load
    again.load_state_dict(lean.state_dict())
    again_updater.step()
    updaters[1].step()
    reloaded, original = again(batch.clone(False)), lean(batch.clone(False))
    torch.testing.assert_close(reloaded["loss_value"], original["loss_value"], rtol=0, atol=0)


def test_the_actor_loss_leaves_the_critic_alone() -> None:
    cfg = DeviationEnvConfig()
    agent = make_agent("cddpg", cfg, hidden=(16, 16))
    lean = LeanDDPGLoss(agent.actor, agent.critic, gamma=0.9)
    lean(_batch(cfg))["loss_actor"].backward()
    assert all(p.grad is None for p in agent.critic.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())
    assert all(p.requires_grad for p in agent.critic.parameters())  # unfrozen again


def test_tensor_function_matches_the_module_on_both_paths() -> None:
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule

    from crane_rl.learning.ddpg_loss import tensor_function

    class Wrapped(TensorDictModule):  # not an exact TensorDictModule: the general path
        pass

    agent = make_agent("cddpg", DeviationEnvConfig(), hidden=(8, 8))
    obs = torch.randn(5, 2)
    expected = agent.actor(TensorDict(observation=obs, batch_size=[5]))["action"]
    fast = tensor_function(agent.actor)({"observation": obs})["action"]
    general_module = Wrapped(agent.actor_net, in_keys=["observation"], out_keys=["raw_action"])
    general = tensor_function(general_module)({"observation": obs})["raw_action"]
    torch.testing.assert_close(fast, expected, rtol=0, atol=0)
    torch.testing.assert_close(general, agent.actor_net(obs), rtol=0, atol=0)
