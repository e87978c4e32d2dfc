"""Episode statistics by TorchRL's own transforms — each episode's return (``RewardSum``) and length
(``StepCounter``) — carried across a checkpoint.

TorchRL keeps the running return and length of the episodes in progress in the tensordict a collector
carries from step to step, not in the environment. A resumed trainer continues its episodes (the
environment's ``resume_from``), and the collector's first reset would start those sums from zero:
:class:`ResumeEpisodeStatistics`, the last transform of :func:`with_episode_statistics`, sets them at
that one reset to the values a checkpoint held (:func:`running_statistics` of the last batch), so a run
resumed from a checkpoint logs the same returns and lengths as one never interrupted.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, RewardSum, StepCounter, Transform, TransformedEnv

#: RewardSum's out key: the episode's return so far (the sum of its rewards) [-].
RETURN_KEY = "episode_reward"
#: StepCounter's out key: the episode's steps so far [-].
LENGTH_KEY = "step_count"
#: The entries these transforms add to a tensordict (and to its ``next``).
EPISODE_KEYS = (RETURN_KEY, LENGTH_KEY)


class ResumeEpisodeStatistics(Transform):
    """Hands RewardSum / StepCounter, at the first reset after :meth:`hold`, the running values of the
    episodes a resumed environment continues (placed after them, it overwrites their zeros).

    Like the environments' own ``resume_from``, only a *full* reset continues the episodes: the held
    values are used by the next reset if it is a full one (a collector's first) and dropped otherwise
    (a partial reset starts new episodes, whose statistics start at zero).
    """

    def __init__(self) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self._held: dict[str, torch.Tensor] | None = None

    def hold(self, statistics: Mapping[str, torch.Tensor]) -> None:
        """Set ``statistics`` (:func:`running_statistics`) at the next reset, once."""
        self._held = {key: torch.as_tensor(value).clone() for key, value in statistics.items()}

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        held, self._held = self._held, None
        if held is None or "_reset" in tensordict.keys():  # nothing held, or a partial reset
            return tensordict_reset
        for key, value in held.items():
            current = tensordict_reset.get(key)
            if value.shape != current.shape:
                raise ValueError(
                    f"episode statistics {key!r} of shape {tuple(value.shape)}; the environment's are "
                    f"{tuple(current.shape)} (a checkpoint of another batch size?)"
                )
            tensordict_reset.set(key, value.to(current.dtype))
        return tensordict_reset


def with_episode_statistics(env: EnvBase) -> TransformedEnv:
    """``env`` with each episode's return (:data:`RETURN_KEY`) and length (:data:`LENGTH_KEY`) in its
    tensordicts, resumable (:func:`resume_statistics`)."""
    return TransformedEnv(env, Compose(RewardSum(), StepCounter(), ResumeEpisodeStatistics()))


def resume_statistics(env: TransformedEnv, statistics: Mapping[str, torch.Tensor]) -> None:
    """Continue the episodes' returns and lengths from ``statistics`` at ``env``'s next reset (call it
    with the base environment's ``resume_from``, before the collector is built)."""
    transform = getattr(env, "transform", None)
    parts = list(transform) if isinstance(transform, Compose) else [transform]
    resume = next((t for t in parts if isinstance(t, ResumeEpisodeStatistics)), None)
    if resume is None:
        raise TypeError("resume_statistics needs an environment built by with_episode_statistics")
    resume.hold(statistics)


def running_statistics(batch: TensorDictBase) -> dict[str, torch.Tensor]:
    """What the episodes in progress carry past a collector batch (``[envs, steps]``): their return and
    length after its last step, zero where that step ended an episode (the collector resets it)."""
    last = batch[..., -1].get("next")
    ended = last.get("done")
    return {key: torch.where(ended, 0, last.get(key)) for key in EPISODE_KEYS}


def zero_statistics(env: TransformedEnv) -> dict[str, torch.Tensor]:
    """The running values of episodes that have not started (what a run holds before its first batch)."""
    return {key: env.observation_spec[key].zero() for key in EPISODE_KEYS}


def finished_episodes(batch: TensorDictBase) -> list[tuple[int, int, float, int]]:
    """``(step, env, return, length)`` of every episode that ended in a collector batch
    (``[envs, steps]``), in the order the environment ended them (by step, then env)."""
    nxt = batch.get("next")
    done = nxt.get("done").squeeze(-1)
    returns = nxt.get(RETURN_KEY).squeeze(-1)
    lengths = nxt.get(LENGTH_KEY).squeeze(-1)
    ended = torch.nonzero(done.T)  # (step, env) pairs, step-major
    return [(int(t), int(i), float(returns[i, t]), int(lengths[i, t])) for t, i in ended.tolist()]


__all__ = [
    "EPISODE_KEYS",
    "LENGTH_KEY",
    "RETURN_KEY",
    "ResumeEpisodeStatistics",
    "finished_episodes",
    "resume_statistics",
    "running_statistics",
    "with_episode_statistics",
    "zero_statistics",
]
