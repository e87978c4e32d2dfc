"""TorchRL's DDPG loss with its losses and gradients, at the cost of a plain-PyTorch update.

:class:`LeanDDPGLoss` is a :class:`torchrl.objectives.DDPGLoss` (same parameters, target parameters,
``SoftUpdate``, state dict and output keys) whose ``forward`` computes the same two losses,

* ``loss_value = mean((Q(s, a) − y)²)`` with the TD(0) target ``y = r + γ (1 − terminated) Q'(s', π'(s'))``
  from the target networks ``π'``, ``Q'``;
* ``loss_actor = − mean(Q(s, π(s)))`` through a frozen critic (no gradient reaches Q's parameters),

without swapping parameter sets into the modules at every call: the online networks already hold the
online parameters, the target networks are copies of the modules that hold the target parameters
themselves (``SoftUpdate`` and ``load_state_dict`` update those tensors in place), and the critic is
frozen for the actor's forward by switching its parameters' ``requires_grad`` off. DDPGLoss spends about
as long swapping parameters as the networks take to compute (measured in
``tests/benchmarks/test_rl_benchmark.py``); ``tests/test_ddpg_loss.py`` checks the losses and every
gradient against DDPGLoss.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from copy import deepcopy

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.modules import ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

Values = dict[str, torch.Tensor]


def tensor_function(module: TensorDictModuleBase) -> Callable[[Values], Values]:
    """``module``'s computation on a dict of tensors, ``{in_key: tensor} -> {…, out_key: tensor}``.

    A ``TensorDictModule`` (or ``ValueOperator``) of plain string keys calls its ``nn.Module`` on the
    inputs; a ``TensorDictSequential`` of such chains them; anything else runs as itself on a
    ``TensorDict`` (the general path). The dict skips the tensordict bookkeeping of each call (about a
    third of a small network's cost; tests compare the loss built on it with DDPGLoss).
    """
    kind = type(module)
    if kind is TensorDictSequential:
        steps = [tensor_function(m) for m in module.module]

        def chained(values: Values) -> Values:
            for step in steps:
                values = step(values)
            return values

        return chained
    plain_keys = all(isinstance(k, str) for k in (*module.in_keys, *module.out_keys))
    if kind in (TensorDictModule, ValueOperator) and plain_keys and isinstance(module.in_keys, list):
        net, in_keys, out_keys = module.module, list(module.in_keys), list(module.out_keys)

        def call(values: Values) -> Values:
            out = net(*[values[k] for k in in_keys])
            outputs = (out,) if len(out_keys) == 1 else out
            return {**values, **dict(zip(out_keys, outputs, strict=True))}

        return call

    def general(values: Values) -> Values:
        batch = next(iter(values.values())).shape[:-1]
        out = module(TensorDict(dict(values), batch_size=batch))
        return {k: out.get(k) for k in out.keys()}

    return general


class LeanDDPGLoss(DDPGLoss):
    """DDPG's losses (TD(0) critic target from delayed actor and critic) for ``actor`` and ``critic``.

    Args:
        actor: ``observation`` → ``action`` (any TensorDict module, a constraint layer included).
        critic: ``(observation, action)`` → ``state_action_value``.
        gamma: discount [-].
    """

    def __init__(self, actor: TensorDictModuleBase, critic: TensorDictModuleBase, gamma: float) -> None:
        super().__init__(actor_network=actor, value_network=critic, delay_actor=True, delay_value=True)
        self.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
        self.gamma = float(gamma)
        # Plain attributes (not submodules): the loss's state dict stays DDPGLoss's.
        target_actor, target_critic = deepcopy(self.actor_network), deepcopy(self.value_network)
        with warnings.catch_warnings():  # "no target updater associated yet": the caller makes one
            warnings.simplefilter("ignore", UserWarning)
            self.target_actor_network_params.to_module(target_actor, return_swap=False)
            self.target_value_network_params.to_module(target_critic, return_swap=False)
        self.__dict__["_target_actor"] = target_actor
        self.__dict__["_target_critic"] = target_critic
        self.__dict__["_critic_parameters"] = [p for p in self.value_network.parameters() if p.requires_grad]
        self._actor_keys = list(self.actor_network.in_keys)
        self._critic_keys = list(self.value_network.in_keys)
        self.__dict__["_functions"] = tuple(
            tensor_function(m) for m in (self.actor_network, self.value_network, target_actor, target_critic)
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        value_key = self.tensor_keys.state_action_value
        actor, critic, target_actor, target_critic = self._functions
        nxt = tensordict.get("next")
        with torch.no_grad():
            next_values = target_actor({k: nxt.get(k) for k in self._actor_keys})
            next_value = target_critic(next_values)[value_key].squeeze(-1)
            not_terminated = (~nxt.get(self.tensor_keys.terminated)).squeeze(-1).to(next_value.dtype)
            target = nxt.get(self.tensor_keys.reward).squeeze(-1) + self.gamma * not_terminated * next_value
        pred = critic({k: tensordict.get(k) for k in self._critic_keys})[value_key].squeeze(-1)
        loss_value = (pred - target).pow(2).mean()
        frozen = self._critic_parameters
        for p in frozen:
            p.requires_grad_(False)
        try:
            acted = actor({k: tensordict.get(k) for k in self._actor_keys})
            loss_actor = -critic(acted)[value_key].squeeze(-1).mean()
        finally:
            for p in frozen:
                p.requires_grad_(True)
        with torch.no_grad():
            td_error = (pred - target).pow(2)
        return TensorDict(
            {
                "loss_actor": loss_actor,
                "loss_value": loss_value,
                "td_error": td_error.detach(),
                "pred_value": pred.detach(),
                "target_value": target,
                "pred_value_max": pred.detach().max(),
                "target_value_max": target.max(),
            },
            batch_size=[],
        )


class LeanSoftUpdate(SoftUpdate):
    """TorchRL's ``SoftUpdate`` (``θ' ← θ' + (1 − eps)(θ − θ')``, ``eps = 1 − tau``) as one fused
    ``lerp`` over all target tensors: the same numbers, without walking the parameter tensordicts at every
    step."""

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(f"{type(self).__name__} must be initialized (init_()) before step()")
        pairs = getattr(self, "_flat_pairs", None)
        if pairs is None:
            sources, targets = [], []
            for key, source in self._sources.items():
                target = self._targets.get(f"target_{key}")
                if target.requires_grad:
                    raise RuntimeError("the target parameter is part of a graph.")
                for name, tensor in source.flatten_keys().items():
                    sources.append(tensor.data)
                    targets.append(target.flatten_keys()[name].data)
            pairs = self._flat_pairs = (targets, sources)
        torch._foreach_lerp_(pairs[0], pairs[1], 1.0 - self.eps)


__all__ = ["LeanDDPGLoss", "LeanSoftUpdate", "tensor_function"]
