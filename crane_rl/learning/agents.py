"""Actor and critic for the deviation task: CDDPG (with the constraint layer) and the conventional DDPG.

Both methods share the same networks:

* actor ``μ(s) = Δq_max · tanh(MLP(s / e_scale))`` — the raw increment [rad];
* critic ``Q(s, a) = MLP([s / e_scale, a / Δq_max])``.

CDDPG appends the :class:`~crane_rl.learning.constraint_layer.ConstraintLayer` (eq. 16–17) to the actor,
so the
output ``action`` is always executable; exploration noise is added to ``raw_action`` *before* the layer.
The conventional baseline's ``action`` is the raw increment plus noise (projected onto ±Δq_max only).

Keys: ``observation`` → ``raw_action`` → (noise) → ``action``; the critic writes ``state_action_value``.
During a warm-up, :class:`RandomWarmup` replaces ``raw_action`` by uniform draws in ±Δq_max — upstream of
the layer, so CDDPG's warm-up actions obey the limits too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, AdditiveGaussianModule, ValueOperator

from crane_rl.learning.choices import METHODS
from crane_rl.learning.constraint_layer import ConstraintLayer
from crane_rl.learning.deviation_env import DeviationEnvConfig


class DeviationActorNet(nn.Module):
    """``raw increment [rad] = Δq_max · tanh(MLP(s / obs_scale))``.

    Args:
        obs_scale_rad: per-input scale, shape (n_obs,) (the deviation task: (2,) [rad]); sets the input
            width.
        dq_max_rad: largest increment [rad], shape (2,).
        hidden: hidden layer widths.
        zero_init_last: zero the last layer, so the untrained actor outputs 0 (residual use).
    """

    def __init__(
        self, obs_scale_rad, dq_max_rad, hidden: Sequence[int] = (64, 64), zero_init_last: bool = False
    ):
        super().__init__()
        self.register_buffer("obs_scale", torch.as_tensor(obs_scale_rad, dtype=torch.float32))
        self.register_buffer("dq_max", torch.as_tensor(dq_max_rad, dtype=torch.float32))
        n_obs = self.obs_scale.numel()  # 2 for the deviation task, more for the closed-loop residual
        self.mlp = MLP(in_features=n_obs, out_features=2, num_cells=list(hidden), activation_class=nn.ReLU)
        if zero_init_last:
            last = [m for m in self.mlp.modules() if isinstance(m, nn.Linear)][-1]
            nn.init.zeros_(last.weight)
            nn.init.zeros_(last.bias)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.dq_max * torch.tanh(self.mlp(observation / self.obs_scale))


class DeviationCriticNet(nn.Module):
    """``Q(s, a) = MLP([s / obs_scale, a / Δq_max])`` [-]."""

    def __init__(self, obs_scale_rad, dq_max_rad, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.register_buffer("obs_scale", torch.as_tensor(obs_scale_rad, dtype=torch.float32))
        self.register_buffer("dq_max", torch.as_tensor(dq_max_rad, dtype=torch.float32))
        n_in = self.obs_scale.numel() + self.dq_max.numel()
        self.mlp = MLP(in_features=n_in, out_features=1, num_cells=list(hidden), activation_class=nn.ReLU)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([observation / self.obs_scale, action / self.dq_max], -1))


class RandomWarmup(nn.Module):
    """While ``active``, replace ``raw_action`` by uniform samples in ±Δq_max (global torch RNG)."""

    def __init__(self, dq_max_rad) -> None:
        super().__init__()
        self.register_buffer("dq_max", torch.as_tensor(dq_max_rad, dtype=torch.float32))
        self.active = False

    def forward(self, raw_action: torch.Tensor) -> torch.Tensor:
        if not self.active:
            return raw_action
        return (2.0 * torch.rand(raw_action.shape) - 1.0) * self.dq_max


class _LayerAdapter(nn.Module):
    def __init__(self, layer: ConstraintLayer) -> None:
        super().__init__()
        self.layer = layer

    def forward(self, observation: torch.Tensor, raw_action: torch.Tensor) -> torch.Tensor:
        return self.layer(observation, raw_action)


class _Identity(nn.Module):
    def forward(self, raw_action: torch.Tensor) -> torch.Tensor:
        return raw_action


@dataclass
class Agent:
    """The modules of one method.

    Attributes:
        method: ``"cddpg"`` or ``"ddpg"``.
        actor: deterministic actor (``observation`` → ``action``), used by the loss and for evaluation.
        exploration_policy: actor with warm-up and Gaussian noise before the (optional) layer.
        critic: ``(observation, action)`` → ``state_action_value``.
        actor_net: the bare network, for export.
        warmup: the warm-up switch (set ``warmup.active``).
        noise: the Gaussian noise module.
    """

    method: str
    actor: TensorDictSequential
    exploration_policy: TensorDictSequential
    critic: ValueOperator
    actor_net: DeviationActorNet
    warmup: RandomWarmup
    noise: AdditiveGaussianModule


def make_agent(
    method: str,
    env_config: DeviationEnvConfig,
    hidden: Sequence[int] = (64, 64),
    noise_std_fraction: float = 0.3,
    zero_init_last: bool = False,
) -> Agent:
    """Build actor, exploration policy and critic for ``method``.

    Args:
        method: ``"cddpg"`` (constraint layer at the actor output) or ``"ddpg"`` (no layer).
        env_config: the task (bounds, Δq_max, e_max).
        hidden: hidden widths of actor and critic.
        noise_std_fraction: exploration noise std as a fraction of Δq_max [-] (absolute std, per joint).
        zero_init_last: zero-initialise the actor's last layer.

    Returns:
        The :class:`Agent`.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    low, high = env_config.bounds()
    scale = env_config.reward_scale()
    dq = torch.as_tensor(env_config.dq_max_rad, dtype=torch.float32)
    net = DeviationActorNet(scale, dq, hidden, zero_init_last)
    raw = TensorDictModule(net, in_keys=["observation"], out_keys=["raw_action"])
    warmup = RandomWarmup(dq)
    warm = TensorDictModule(warmup, in_keys=["raw_action"], out_keys=["raw_action"])
    noise = AdditiveGaussianModule(
        spec=Bounded(-dq, dq, shape=(2,)),
        sigma_init=1.0,
        sigma_end=1.0,
        std=1.0,
        action_key="raw_action",
    )
    noise.std = (dq * noise_std_fraction).clone()  # absolute std [rad], per joint
    if method == "cddpg":
        out = TensorDictModule(
            _LayerAdapter(ConstraintLayer(dq, low, high)),
            in_keys=["observation", "raw_action"],
            out_keys=["action"],
        )
    else:
        out = TensorDictModule(_Identity(), in_keys=["raw_action"], out_keys=["action"])
    actor = TensorDictSequential(raw, out)
    exploration = TensorDictSequential(raw, warm, noise, out)
    critic = ValueOperator(DeviationCriticNet(scale, dq, hidden), in_keys=["observation", "action"])
    return Agent(method, actor, exploration, critic, net, warmup, noise)
