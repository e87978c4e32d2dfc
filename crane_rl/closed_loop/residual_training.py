"""Train the swing-leg residual in the closed-loop walking simulator — one file, top to bottom.

The paper trains its corrector offline on a 2-D deviation task (:mod:`crane_rl.learning.training`). Here
the same DDPG machinery of TorchRL (``DDPGLoss``, ``SoftUpdate``, a ``TensorDictReplayBuffer``) trains a
residual policy (:mod:`crane_rl.walking.residual`) on the walk itself: ``num_walkers`` seeded HF walks of
``episode_steps`` touchdowns on terrain cells drawn from ``cells`` (the cells of Tables 3 and 4 and flat
ground) are stepped together by a TorchRL ``Collector`` over
:class:`crane_rl.closed_loop.residual_env.ResidualWalkEnv`, one decision (10 ms) per step; each walk that
ends is reset on its own with a new cell. The reward terms (tracking, foothold, fall) are the
environment's; each walk's return is TorchRL's ``RewardSum`` and its decisions are checked against
``StepCounter`` (:mod:`crane_rl.learning.episode_stats`).

Exploration: TorchRL's ``AdditiveGaussianModule`` on the raw increment (before the constraint layer,
clipped to ±Δq_max); the actor's last layer starts at zero, so training starts from plain HF. Files in
``out`` (written atomically after every collector batch in which a walk ended, and at the end; rerunning
the same call resumes from ``checkpoint.pt``, bit for bit: the walks in progress are replayed from their
seeds and actions, their running returns and decisions set back): ``policy.pt`` (weights only,
:func:`crane_rl.walking.residual.load_residual_policy`), ``checkpoint.pt``, ``curve.csv`` (one row per
training walk) and ``summary.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule, ValueOperator
from tqdm.auto import tqdm

from crane_dynamics.config_paths import Range, check_ranges
from crane_dynamics.exceptions import SettingRangeError
from crane_dynamics.model import default_crane
from crane_rl.closed_loop.residual_env import DEFAULT_CELLS, ResidualEnvConfig, ResidualWalkEnv
from crane_rl.learning.agents import DeviationActorNet, DeviationCriticNet
from crane_rl.learning.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, POLICY_FORMAT, POLICY_VERSION
from crane_rl.learning.ddpg_run import (
    LEARNER_CHECKPOINT_KEYS,
    DDPGLearner,
    RunFolder,
    make_collector,
    quiet_torchrl,
    seed_everything,
)
from crane_rl.learning.episode_stats import (
    finished_episodes,
    resume_statistics,
    running_statistics,
    with_episode_statistics,
    zero_statistics,
)
from crane_rl.walking.residual import OBSERVATION_NAMES, RESIDUAL_KIND, ResidualConfig

CURVE_COLUMNS = (
    "episode",
    "decisions",
    "episode_return",
    "mean_tracking_reward",
    "steps_walked",
    "walked",
    "same_deg",
    "misplaced_fraction",
    "terrain",
    "parameter",
    "walk_seed",
    "walk_decisions",
)


#: What a residual training checkpoint must hold to be resumed.
RESIDUAL_CHECKPOINT_KEYS = (
    *LEARNER_CHECKPOINT_KEYS,
    "decisions",
    "torch_rng",
    "env",
    "episode_statistics",
    "curve_json",
)


@dataclass
class ResidualTrainConfig:
    """Every setting of one closed-loop residual training run.

    Attributes:
        seed: seeds torch, numpy, python, the cell draws and the exploration noise.
        total_decisions: policy decisions (env steps, all walkers) to train for; the collector batch in
            progress finishes [-].
        num_walkers: walks stepped together (the environment's batch size) [-].
        frames_per_batch: decisions per collector batch, a multiple of ``num_walkers`` [-].
        episode_steps: touchdowns per training walk (the 2 start-up steps included) [-].
        cells: terrain cells drawn uniformly per walk: ``(terrain, parameter or None, value or None)``.
        init_noise_rad: seeded start-pose perturbation of each walk [rad] (as in the tables).
        residual: the policy's interface (observation scales, Δq_max, decision period).
        hidden: hidden widths of actor and critic.
        actor_lr: Adam learning rate of the actor [-].
        critic_lr: Adam learning rate of the critic [-].
        gamma: discount per decision [-]; 0.98 at 100 Hz looks ≈ 0.5 s (one step) ahead.
        tau: soft target update rate [-].
        batch_size: replay mini-batch size [transitions].
        buffer_size: replay capacity [transitions].
        learning_starts: no update before this many transitions [-].
        actor_starts: critic-only updates before this many transitions [-]: the critic first learns the
            value of plain HF (the actor starts at zero), so the actor does not follow an untrained
            critic away from a controller that already walks (residual RL's burn-in).
        updates_per_decision: gradient updates per decision [-].
        noise_std_fraction: exploration std as a fraction of Δq_max [-], before the constraint layer.
        foothold_weight: touchdown penalty per foothold tolerance of error [-].
        foothold_cap: cap of ``|error| / tolerance`` in that penalty [-].
        fall_penalty: penalty of the terminal transition of a walk that fell [-]; ≈ two steps of perfect
            tracking reward, so falling never pays.
        num_threads: torch intra-op threads (1: identical numbers everywhere).
    """

    seed: int = 0
    total_decisions: int = 30_000
    num_walkers: int = 8
    frames_per_batch: int = 80
    episode_steps: int = 10
    cells: tuple[tuple[str, str | None, float | None], ...] = DEFAULT_CELLS
    init_noise_rad: float = 0.01
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    hidden: tuple[int, ...] = (64, 64)
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    gamma: float = 0.98
    tau: float = 0.005
    batch_size: int = 128
    buffer_size: int = 200_000
    learning_starts: int = 1000
    actor_starts: int = 4000
    updates_per_decision: float = 1.0
    noise_std_fraction: float = 0.2
    foothold_weight: float = 10.0
    foothold_cap: float = 5.0
    fall_penalty: float = 100.0
    num_threads: int = 1

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "seed": Range(0, 2**32 - 1, why="numpy's and torch's seeds"),
        "total_decisions": Range(1, 10_000_000, why="as --decisions"),
        "num_walkers": Range(1, 64, why="simulated walks stepped together, each a simulator in memory"),
        "frames_per_batch": Range(
            1,
            100_000,
            why="decisions per batch; the collector holds a batch in memory and every walker steps "
            "frames_per_batch / num_walkers decisions (10 ms each) before an update",
        ),
        "episode_steps": Range(3, 1000, why="touchdowns, as --episode-steps"),
        "init_noise_rad": Range(0.0, 0.1, why="rad, as walk's --init-noise"),
        "hidden": Range(1, 1024, max_items=8, why="layer widths; 1024 × 1024 weights are 4 MB a layer"),
        "actor_lr": Range(0.0, 1.0, lo_open=True),
        "critic_lr": Range(0.0, 1.0, lo_open=True),
        "gamma": Range(0.0, 1.0, lo_open=True, hi_open=True),
        "tau": Range(0.0, 1.0, lo_open=True),
        "batch_size": Range(1, 65_536, why="transitions per update"),
        "buffer_size": Range(
            1,
            2_000_000,
            why="transitions; the replay storage is allocated whole at the first write (≈ 100 bytes a "
            "transition), and 2e6 is 10 × the default",
        ),
        "learning_starts": Range(0, 10_000_000, why="transitions"),
        "actor_starts": Range(0, 10_000_000, why="transitions"),
        "updates_per_decision": Range(0.0, 64.0),
        "noise_std_fraction": Range(0.0, 2.0, lo_open=True, why="of Δq_max"),
        "foothold_weight": Range(0.0, 1000.0),
        "foothold_cap": Range(0.0, 100.0, lo_open=True, why="foothold tolerances"),
        "fall_penalty": Range(0.0, 1e5),
        "num_threads": Range(1, 256, why="torch intra-op threads"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        for name in (
            "total_decisions", "num_walkers", "frames_per_batch", "episode_steps", "batch_size", "buffer_size"
        ):  # fmt: skip
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value > 0):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.episode_steps < 3:
            raise ValueError(f"episode_steps must be >= 3 (2 start-up steps + 1), got {self.episode_steps}")
        if not self.cells:
            raise ValueError("cells must name at least one terrain cell")
        for name in ("actor_lr", "critic_lr", "tau", "noise_std_fraction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma!r}")
        if self.frames_per_batch % self.num_walkers:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_walkers "
                f"({self.num_walkers})"
            )

    def env_config(self) -> ResidualEnvConfig:
        """The walks and reward of this run."""
        return ResidualEnvConfig(
            episode_steps=self.episode_steps,
            cells=self.cells,
            init_noise_rad=self.init_noise_rad,
            residual=self.residual,
            foothold_weight=self.foothold_weight,
            foothold_cap=self.foothold_cap,
            fall_penalty=self.fall_penalty,
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["residual"] = self.residual.to_dict()
        d["cells"] = [list(c) for c in self.cells]
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ResidualTrainConfig:
        known = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if k in known}
        try:
            d["residual"] = ResidualConfig.from_dict(d["residual"])
        except SettingRangeError as err:
            raise err.within(cls.__name__, "residual") from None
        d["cells"] = tuple(tuple(c) for c in d["cells"])
        d["hidden"] = tuple(d["hidden"])
        return cls(**d)


@dataclass
class ResidualTrainResult:
    """What :func:`train_residual` returns."""

    out: Path
    summary: dict
    curve: list[dict]


def _policy_payload(config: ResidualTrainConfig, actor_net: DeviationActorNet, decisions: int) -> dict:
    return {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "kind": RESIDUAL_KIND,
        "residual_config": config.residual.to_dict(),
        "train_config": config.to_dict(),
        "seed": config.seed,
        "decisions": decisions,
        "actor_state_dict": {k: v.detach().clone() for k, v in actor_net.state_dict().items()},
    }


def with_returns(rows: list[dict], episodes: list[tuple[int, int, float, int]]) -> list[dict]:
    """The walks' rows (:meth:`ResidualWalkEnv.pop_finished`, in the order they ended) with each walk's
    ``episode_return`` from TorchRL's ``RewardSum`` (:func:`finished_episodes` of the same batch, in the
    same order; a walk that ended before its first decision was no episode: return 0).

    Raises:
        RuntimeError: rows and episodes disagree (a walk's decisions against StepCounter's count).
    """
    stepped = [row for row in rows if row["walk_decisions"] > 0]
    if len(stepped) != len(episodes) or any(
        row["walk_decisions"] != length for row, (*_, length) in zip(stepped, episodes, strict=False)
    ):
        raise RuntimeError(
            f"{len(stepped)} walks ended with decisions {[r['walk_decisions'] for r in stepped]}, "
            f"the collector saw {len(episodes)} episodes of lengths {[e[3] for e in episodes]}"
        )
    returns = iter(episode_return for _, _, episode_return, _ in episodes)
    return [{**row, "episode_return": next(returns) if row["walk_decisions"] > 0 else 0.0} for row in rows]


def _summary(
    config: ResidualTrainConfig, decisions: int, updates: int, curve: list[dict], wall_s: float
) -> dict:
    def mean(rows: list[dict], key: str) -> float | None:
        vals = [r[key] for r in rows if r[key] is not None]
        return float(np.mean(vals)) if vals else None

    n = max(1, len(curve) // 5)
    return {
        "seed": config.seed,
        "decisions": decisions,
        "episodes": len(curve),
        "gradient_updates": updates,
        "falls_during_training": sum(1 for r in curve if not r["walked"]),
        "first_fifth": {
            "episode_return": mean(curve[:n], "episode_return"),
            "mean_tracking_reward": mean(curve[:n], "mean_tracking_reward"),
            "same_deg": mean(curve[:n], "same_deg"),
        },
        "last_fifth": {
            "episode_return": mean(curve[-n:], "episode_return"),
            "mean_tracking_reward": mean(curve[-n:], "mean_tracking_reward"),
            "same_deg": mean(curve[-n:], "same_deg"),
        },
        "wall_time_s": wall_s,
        "config": config.to_dict(),
    }


def train_residual(
    config: ResidualTrainConfig, out: str | Path, progress: bool | None = None
) -> ResidualTrainResult:
    """Train (or resume) one closed-loop residual run into ``out`` (created; its parent must exist).

    Raises:
        CheckpointError: ``out/checkpoint.pt`` is corrupt, foreign, or from another configuration.
    """
    quiet_torchrl()
    run = RunFolder(out)

    # --- 1. seeding, up front ---------------------------------------------------------------------------
    seed_everything(config.seed, config.num_threads)

    # --- 2. environment, actor, critic and learner (loss, optimisers, replay buffer) ----------------------
    walks = ResidualWalkEnv(config.env_config(), config.num_walkers, seed=config.seed, crane=default_crane())
    env = with_episode_statistics(walks)  # each walk's return and decisions, by TorchRL's transforms
    n_obs = len(OBSERVATION_NAMES)
    dq = torch.as_tensor(config.residual.dq_max_rad, dtype=torch.float32)
    ones = torch.ones(n_obs)
    actor_net = DeviationActorNet(ones, dq, config.hidden, zero_init_last=True)
    actor = TensorDictModule(actor_net, in_keys=["observation"], out_keys=["action"])
    critic = ValueOperator(DeviationCriticNet(ones, dq, config.hidden), in_keys=["observation", "action"])
    noise = AdditiveGaussianModule(
        spec=Bounded(-dq, dq, shape=(2,)), sigma_init=1.0, sigma_end=1.0, std=1.0, action_key="action"
    )
    noise.std = (dq * config.noise_std_fraction).clone()  # absolute std [rad], per joint
    exploration = TensorDictSequential(actor, noise)
    learner = DDPGLearner(
        actor,
        critic,
        gamma=config.gamma,
        tau=config.tau,
        actor_lr=config.actor_lr,
        critic_lr=config.critic_lr,
        buffer_size=config.buffer_size,
        batch_size=config.batch_size,
    )

    # --- 3. resume -------------------------------------------------------------------------------------
    decisions, wall_prev = 0, 0.0
    curve: list[dict] = []
    statistics = zero_statistics(env)  # the walks' running return and decisions after the last batch
    ck = run.resume(config.to_dict(), RESIDUAL_CHECKPOINT_KEYS, ("total_decisions",), kind=RESIDUAL_KIND)
    if ck is not None:
        learner.load_state_dict(ck, run.checkpoint_path)
        decisions, wall_prev = int(ck["decisions"]), float(ck["wall_time_s"])
        curve = json.loads(ck["curve_json"])
        statistics = ck["episode_statistics"]
        walks.resume_from(ck["env"])  # replays the walks in progress; the collector's first reset goes on
        resume_statistics(env, ck["episode_statistics"])

    # --- 4. training loop: collect a batch of decisions, then the updates it pays for ----------------------
    t0 = time.perf_counter()

    def write_files() -> dict:
        wall = wall_prev + time.perf_counter() - t0
        summary = _summary(config, decisions, learner.updates, curve, wall)
        run.write(
            checkpoint={
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "kind": RESIDUAL_KIND,
                "config": config.to_dict(),
                "decisions": decisions,
                "wall_time_s": wall,
                **learner.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "env": walks.snapshot(),
                "episode_statistics": statistics,
                "curve_json": json.dumps(curve),
            },
            policy=_policy_payload(config, actor_net, decisions),
            curve=(CURVE_COLUMNS, curve),
            summary=summary,
        )
        return summary

    collector = None
    if decisions < config.total_decisions:
        resumed_rng = None if ck is None else ck["torch_rng"]
        collector = make_collector(env, exploration, config.frames_per_batch, resumed_rng)
    bar = tqdm(
        total=config.total_decisions,
        initial=min(decisions, config.total_decisions),
        disable=None if progress is None else not progress,
        desc=f"residual seed {config.seed}",
        unit="decision",
    )
    try:
        for data in collector if collector is not None else ():
            # data: [num_walkers, frames_per_batch // num_walkers]
            learner.add(data)
            decisions += data.numel()
            if len(learner.buffer) >= max(config.learning_starts, config.batch_size):
                learner.pay(
                    data.numel() * config.updates_per_decision, len(learner.buffer) >= config.actor_starts
                )
            ended = with_returns(walks.pop_finished(), finished_episodes(data))
            for row in ended:
                curve.append({"episode": len(curve), "decisions": decisions, **row})
            statistics = running_statistics(data)
            bar.update(min(decisions, config.total_decisions) - bar.n)
            if decisions >= config.total_decisions:
                break
            if ended:
                write_files()
    finally:
        bar.close()
        if collector is not None:
            collector.shutdown()
    summary = write_files()
    return ResidualTrainResult(run.out, summary, curve)


__all__ = ["CURVE_COLUMNS", "DEFAULT_CELLS", "ResidualTrainConfig", "ResidualTrainResult", "train_residual"]
