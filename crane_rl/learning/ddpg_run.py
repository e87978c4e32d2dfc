"""The DDPG run skeleton both trainers share: the learner and the run folder.

* :class:`DDPGLearner`: TorchRL's DDPG pieces (loss, target updater, grouped
  Adam, replay buffer), the collected transitions into the buffer, and gradient updates paid from an
  update credit (``updates per env step × env steps``, fractional credit carried over), with the state a
  checkpoint needs.
* :class:`RunFolder`: an output folder (its parent must exist) holding ``checkpoint.pt`` (resumed only
  by the same configuration, but for the settings allowed to change), ``policy.pt``, ``curve.csv`` and
  ``summary.json``, each written atomically; ``None`` for a run kept in memory.

The trainers (:mod:`crane_rl.learning.training`, :mod:`crane_rl.closed_loop.residual_training`) read top
to bottom: seeding,
environment and networks, ``DDPGLearner``, ``RunFolder.resume``, a TorchRL ``Collector`` loop, files.
"""

from __future__ import annotations

import logging
import random
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType
from torchrl.objectives import group_optimizers

from crane_dynamics.io import write_csv, write_json
from crane_rl.learning.checkpoint import (
    CHECKPOINT_FORMAT,
    RESUMABLE_VERSION,
    CheckpointError,
    load_checked,
    save_atomic,
)
from crane_rl.learning.ddpg_loss import LeanDDPGLoss, LeanSoftUpdate
from crane_rl.learning.episode_stats import EPISODE_KEYS


def seed_everything(seed: int, num_threads: int = 1) -> None:
    """Seed python, numpy and torch, and fix torch's thread count (same seed -> same numbers)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 - seeds legacy global numpy users, if any
    torch.manual_seed(seed)
    torch.set_num_threads(num_threads)


def quiet_torchrl() -> None:
    """TorchRL logs every storage initialisation at INFO: a training run keeps its output to the progress
    bar (called by the trainers, not at import)."""
    logger = logging.getLogger("torchrl")
    if logger.getEffectiveLevel() < logging.WARNING:
        logger.setLevel(logging.WARNING)


class DDPGLearner:
    """A DDPG learner for ``actor`` and ``critic`` (TensorDict modules, ``observation`` → ``action`` and
    ``(observation, action)`` → ``state_action_value``).

    Attributes:
        loss: TD(0) critic loss and actor loss with target networks
            (:class:`crane_rl.learning.ddpg_loss.LeanDDPGLoss`: DDPGLoss's losses and gradients).
        target: the soft target updater (SoftUpdate's numbers in one fused lerp).
        optimizer: grouped Adam, actor and critic (one backward on both losses).
        buffer: the replay buffer.
        updates: gradient updates made [-].
        update_credit: updates paid for but not made yet (< 1) [-].
    """

    def __init__(
        self,
        actor,
        critic,
        *,
        gamma: float,
        tau: float,
        actor_lr: float,
        critic_lr: float,
        buffer_size: int,
        batch_size: int,
    ) -> None:
        self.loss = LeanDDPGLoss(actor, critic, gamma)
        self.target = LeanSoftUpdate(self.loss, tau=tau)
        actor_params = [p for p in self.loss.actor_network_params.flatten_keys().values() if p.requires_grad]
        critic_params = [p for p in self.loss.value_network_params.flatten_keys().values() if p.requires_grad]
        self.optimizer = group_optimizers(
            torch.optim.Adam(actor_params, lr=actor_lr), torch.optim.Adam(critic_params, lr=critic_lr)
        )
        self.buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(buffer_size), batch_size=batch_size)
        self.updates = 0
        self.update_credit = 0.0

    def add(self, batch: TensorDictBase) -> None:
        """A collector batch ``[envs, steps]`` into the replay buffer (without the collector's and the
        episode statistics' entries: the loss needs neither)."""
        logged = ("collector", *EPISODE_KEYS, *(("next", key) for key in EPISODE_KEYS))
        self.buffer.extend(batch.reshape(-1).exclude(*logged).detach())

    def pay(self, credit: float, update_actor: bool = True) -> None:
        """Add ``credit`` updates and make the whole ones (``update_actor=False``: critic only)."""
        self.update_credit += credit
        while self.update_credit >= 1.0:
            self.update_credit -= 1.0
            self.update(self.buffer.sample(), update_actor)

    def update(self, batch: TensorDictBase, update_actor: bool = True) -> None:
        """One gradient step on ``batch``: loss_value (+ loss_actor), one backward, then the soft target
        update. ``update_actor=False``: a critic-only step (the actor's gradient is not computed)."""
        losses = self.loss(batch)
        self.optimizer.zero_grad(set_to_none=True)
        total = losses["loss_value"] + losses["loss_actor"] if update_actor else losses["loss_value"]
        total.backward()
        self.optimizer.step()
        self.target.step()
        self.updates += 1

    def state_dict(self) -> dict:
        """The checkpoint entries: networks with targets, optimiser, replay buffer, update counters."""
        return {
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.buffer.state_dict(),
            "updates": self.updates,
            "update_credit": self.update_credit,
        }

    def load_state_dict(self, checkpoint: dict, path: Path) -> None:
        """:meth:`state_dict` entries back; a state that does not fit raises CheckpointError."""
        try:
            self.loss.load_state_dict(checkpoint["loss"])
            self.optimizer.load_state_dict(checkpoint["optimizer"])
            self.buffer.load_state_dict(checkpoint["replay"])
            self.updates = int(checkpoint["updates"])
            self.update_credit = float(checkpoint["update_credit"])
        except (KeyError, RuntimeError, ValueError) as err:
            raise CheckpointError(f"{path}: training state does not fit this model: {err}") from err


def make_collector(env, policy, frames_per_batch: int, resumed_rng: torch.Tensor | None = None) -> Collector:
    """A TorchRL ``Collector`` of ``frames_per_batch`` env steps per batch, without end, exploring.

    Args:
        env: the environment (a resumed one continues its episodes at the collector's first reset).
        policy: the exploration policy.
        frames_per_batch: env steps per batch (all environments together).
        resumed_rng: the checkpoint's torch RNG state: set back after the collector's set-up (its first
            reset and policy probe draw numbers), so a resumed run goes on bit for bit.
    """
    collector = Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        exploration_type=ExplorationType.RANDOM,
        auto_register_policy_transforms=False,
    )
    if resumed_rng is not None:
        torch.set_rng_state(resumed_rng)
    return collector


#: What every training checkpoint holds besides the trainer's own entries.
LEARNER_CHECKPOINT_KEYS = ("config", "wall_time_s", "loss", "optimizer", "replay", "updates", "update_credit")


def config_mismatch(saved: dict, current: dict, may_change: tuple[str, ...]) -> str | None:
    """The first setting (other than ``may_change``) a checkpoint's config and this run's disagree on."""
    for key in sorted(set(saved) | set(current)):
        if key in may_change:
            continue
        if saved.get(key) != current.get(key):
            return f"{key}: checkpoint has {saved.get(key)!r}, this run asks for {current.get(key)!r}"
    return None


class RunFolder:
    """A training run's output folder, or none (``out=None``: nothing is written).

    Args:
        out: the folder, created if missing; its parent must exist.

    Raises:
        FileNotFoundError: the parent folder does not exist.
    """

    def __init__(self, out: str | Path | None) -> None:
        self.out = None if out is None else Path(out)
        if self.out is not None:
            if not self.out.parent.is_dir():
                raise FileNotFoundError(f"parent folder of {self.out} does not exist")
            self.out.mkdir(exist_ok=True)

    @property
    def checkpoint_path(self) -> Path | None:
        return None if self.out is None else self.out / "checkpoint.pt"

    def resume(
        self, config: dict, keys: tuple[str, ...], may_change: tuple[str, ...], kind: str | None = None
    ) -> dict | None:
        """The checkpoint to resume from, None when there is none.

        Args:
            config: this run's configuration (``to_dict()``).
            keys: the entries the checkpoint must hold.
            may_change: settings a resumed run may change (a longer budget).
            kind: the checkpoint's ``kind`` entry, when the trainer writes one.

        Raises:
            CheckpointError: corrupt, foreign, of another kind, or from another configuration.
        """
        path = self.checkpoint_path
        if path is None or not path.exists():
            return None
        checkpoint = load_checked(path, CHECKPOINT_FORMAT, keys, min_version=RESUMABLE_VERSION)
        if checkpoint.get("kind") != kind:
            raise CheckpointError(
                f"{path}: a checkpoint of another trainer ({checkpoint.get('kind')!r}); use another --out"
            )
        mismatch = config_mismatch(checkpoint["config"], config, may_change)
        if mismatch:
            raise CheckpointError(
                f"{path}: written by a different configuration ({mismatch}; only {', '.join(may_change)} may "
                "change on resume); use another --out"
            )
        return checkpoint

    def write(
        self,
        checkpoint: dict | None = None,
        policy: dict | None = None,
        curve: tuple[tuple[str, ...], list] | None = None,
        summary: dict | None = None,
    ) -> None:
        """Write what is given, each file atomically: ``checkpoint.pt``, ``policy.pt``, ``curve.csv``
        (``(columns, rows)``) and ``summary.json``."""
        if self.out is None:
            return
        if checkpoint is not None:
            save_atomic(checkpoint, self.out / "checkpoint.pt")
        if policy is not None:
            save_atomic(policy, self.out / "policy.pt")
        if curve is not None:
            write_csv(self.out / "curve.csv", *curve)
        if summary is not None:
            write_json(self.out / "summary.json", summary)


__all__ = [
    "DDPGLearner",
    "LEARNER_CHECKPOINT_KEYS",
    "RunFolder",
    "config_mismatch",
    "make_collector",
    "quiet_torchrl",
    "seed_everything",
]
