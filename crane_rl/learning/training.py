"""Train CDDPG or the conventional-constraint DDPG on the deviation task — one file, top to bottom.

CleanRL-style: :class:`TrainConfig` holds every knob (each field documents itself); :func:`train` seeds
everything up front, builds env / agent / learner (:mod:`crane_rl.learning.ddpg_run`, shared with the residual
trainer) / collector, runs the loop, and writes

* ``checkpoint.pt`` — full training state (networks, target networks, optimizer, replay buffer, env step,
  torch and environment RNG states, the episodes in progress, the curve so far), written atomically every
  ``checkpoint_every_steps`` and at the end. Running the same call again resumes from it, bit for bit
  (the episodes in progress continue). A finished run is not retrained; a larger ``total_steps``
  continues it.
* ``policy.pt`` — the deterministic actor alone, for :func:`crane_rl.learning.corrector.load_corrector`.
* ``curve.csv`` — one row per finished training episode: its return and length from TorchRL's
  ``RewardSum`` / ``StepCounter`` (:mod:`crane_rl.learning.episode_stats`), its violations, its
  normalised return.
* ``summary.json`` — steps to converge (definition included), max reward, violations, wall time.

Convergence (:data:`CONVERGENCE_DEFINITION`): each episode's return is normalised by the return of the
optimal policy from the same initial state (:func:`crane_rl.learning.deviation_env.oracle_return`), so 1 is
perfect and a violation (−penalty) pulls it below 0. The run has converged at the env step that ends the
first episode from which on the trailing moving average (``convergence_window`` episodes) of the
normalised return stays >= ``convergence_threshold`` until the end of training. Because a violating
episode scores < 0, a run that still violates cannot count as converged.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType
from tqdm.auto import tqdm

from crane_rl.learning.agents import Agent, make_agent
from crane_rl.learning.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, POLICY_FORMAT, POLICY_VERSION
from crane_rl.learning.configs import TrainConfig
from crane_rl.learning.ddpg_run import (
    LEARNER_CHECKPOINT_KEYS,
    DDPGLearner,
    RunFolder,
    make_collector,
    quiet_torchrl,
    seed_everything,
)
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig, oracle_return
from crane_rl.learning.episode_stats import (
    LENGTH_KEY,
    finished_episodes,
    resume_statistics,
    running_statistics,
    with_episode_statistics,
    zero_statistics,
)

CURVE_COLUMNS = (
    "env_step",
    "episode_reward",
    "violations",
    "episode_length",
    "normalized_reward",
    "violations_cumulative",
)

CONVERGENCE_DEFINITION = (
    "first env step (end of an episode) from which the trailing {window}-episode moving average of the "
    "normalised episode return (return / return of the optimal policy from the same initial state; a "
    "violation scores -penalty) stays >= {threshold} until the end of training; null if never"
)

PLATEAU_DEFINITION = (
    "first env step from which the trailing {window}-episode moving average of the normalised episode return "
    "stays within ±{tol} of the run's own final plateau (mean normalised return of its last {pct}% of "
    "episodes); null if never"
)


@dataclass
class TrainResult:
    """What :func:`train` returns (also written to ``summary.json`` and ``curve.csv``)."""

    summary: dict
    curve: np.ndarray  # (episodes, len(CURVE_COLUMNS))
    out_dir: Path | None = None
    resumed_from_step: int = 0


#: Episodes :attr:`TrainProgress.recent_return` averages over.
RECENT_EPISODES = 20


@dataclass(frozen=True)
class TrainProgress:
    """Where a training run stands after a batch of environment steps (:func:`train`'s ``on_progress``).

    Attributes:
        env_step: environment steps so far (a resumed run's earlier steps included).
        total_steps: the run's budget of environment steps.
        episodes: episodes finished so far.
        recent_return: mean episode return [-] of the last :data:`RECENT_EPISODES` finished episodes (fewer
            early on); None before the first one ends.
        violations: constraint violations so far (finished episodes).
        wall_time_s: wall-clock time of the run so far [s] (a resumed run's earlier time included).
    """

    env_step: int
    total_steps: int
    episodes: int
    recent_return: float | None
    violations: int
    wall_time_s: float


def steps_to_converge(
    env_steps: np.ndarray, normalized: np.ndarray, window: int, threshold: float
) -> int | None:
    """Convergence step per :data:`CONVERGENCE_DEFINITION` (``None`` if the run never converged)."""
    x = np.asarray(normalized, dtype=float)
    if x.size < window:
        return None
    ma = np.convolve(x, np.ones(window) / window, mode="valid")  # ma[k] ends at episode k + window - 1
    bad = np.flatnonzero(ma < threshold)
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    if k >= ma.size:
        return None
    return int(np.asarray(env_steps)[k + window - 1])


def steps_to_plateau(
    env_steps: np.ndarray, normalized: np.ndarray, window: int, tolerance: float, fraction: float
) -> int | None:
    """First env step after which the moving average stays within ``tolerance`` of the final plateau."""
    x = np.asarray(normalized, dtype=float)
    tail = max(window, int(round(fraction * x.size)))
    if x.size < window + tail:
        return None
    plateau = float(np.mean(x[-tail:]))
    return _stays_within(env_steps, x, window, plateau, tolerance)


def _stays_within(
    env_steps: np.ndarray, x: np.ndarray, window: int, level: float, tolerance: float
) -> int | None:
    ma = np.convolve(x, np.ones(window) / window, mode="valid")
    bad = np.flatnonzero(np.abs(ma - level) > tolerance)
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    return None if k >= ma.size else int(np.asarray(env_steps)[k + window - 1])


def _policy_payload(config: TrainConfig, agent: Agent, env_step: int) -> dict:
    return {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "method": config.method,
        "state": config.state,
        "seed": config.seed,
        "env_step": env_step,
        "hidden": list(config.hidden),
        "env_config": config.env.to_dict(),
        "actor_state_dict": {k: v.detach().clone() for k, v in agent.actor_net.state_dict().items()},
    }


#: What a training checkpoint must hold to be resumed.
TRAIN_CHECKPOINT_KEYS = (*LEARNER_CHECKPOINT_KEYS, "env_step", "torch_rng", "env", "episodes", "curve")


def train(
    config: TrainConfig,
    out_dir: str | Path | None = None,
    progress: bool | None = None,
    on_progress: Callable[[TrainProgress], None] | None = None,
) -> TrainResult:
    """Run (or resume) one training run and write its files to ``out_dir``.

    Args:
        config: all settings.
        out_dir: output folder (created; its parent must exist). ``None`` = in memory only, no files.
        progress: tqdm bar; ``None`` = only when writing to a terminal.
        on_progress: called with a :class:`TrainProgress` after every batch of environment steps (e.g. to
            log a line now and then where there is no terminal for the bar).

    Returns:
        The :class:`TrainResult`.

    Raises:
        CheckpointError: ``out_dir`` holds a checkpoint that is corrupt, foreign or from another config.
    """
    quiet_torchrl()
    run = RunFolder(out_dir)

    # --- 1. seeding, up front -----------------------------------------------------------------------
    seed_everything(config.seed, config.num_threads)

    # --- 2. environment, agent and learner (loss, optimizers, replay buffer) ----------------------------
    base_env = DeviationEnv(config.env, batch_size=config.num_envs, seed=config.seed)
    env = with_episode_statistics(base_env)  # each episode's return and length, by TorchRL's transforms
    agent = make_agent(
        config.method, config.env, config.hidden, config.noise_std_fraction, config.zero_init_last
    )
    learner = DDPGLearner(
        agent.actor,
        agent.critic,
        gamma=config.gamma,
        tau=config.tau,
        actor_lr=config.actor_lr,
        critic_lr=config.critic_lr,
        buffer_size=config.buffer_size,
        batch_size=config.batch_size,
    )

    # --- 3. resume from the last checkpoint, if any ----------------------------------------------------
    env_step, wall_prev, curve_rows = 0, 0.0, []
    ck = run.resume(config.to_dict(), TRAIN_CHECKPOINT_KEYS, ("total_steps", "checkpoint_every_steps"))
    if ck is not None:
        learner.load_state_dict(ck, run.checkpoint_path)
        env_step, wall_prev = int(ck["env_step"]), float(ck["wall_time_s"])
        curve_rows = [list(map(float, r)) for r in ck["curve"].tolist()]
        base_env.resume_from(ck["env"])  # the episodes in progress continue (the collector's first reset)
        resume_statistics(env, ck["episodes"]["statistics"])
    resumed_from = env_step

    # --- 4. training loop ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    violations_total = int(sum(r[2] for r in curve_rows))
    # The task's own statistics of the episodes in progress (return and length are TorchRL's): the
    # violations so far and the start state the return is normalised by.
    ep_viol = np.zeros(config.num_envs, dtype=int)
    ep_start = np.zeros((config.num_envs, 2))
    statistics = zero_statistics(env)  # the running return and length after the last batch
    updates_per_batch = config.frames_per_batch * config.updates_per_step
    if ck is not None:
        episodes = ck["episodes"]
        ep_viol = episodes["violations"].long().numpy().copy()
        ep_start = episodes["start"].double().numpy().copy()
        statistics = episodes["statistics"]
    pending_violations = int(ep_viol.sum())  # violations in episodes still running (added when they end)
    last_ckpt = env_step

    def write_checkpoint() -> None:
        run.write(
            checkpoint={
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "config": config.to_dict(),
                "env_step": env_step,
                "wall_time_s": wall_prev + time.perf_counter() - t0,
                **learner.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "env": env.snapshot(),
                "episodes": {
                    "statistics": statistics,
                    "violations": torch.from_numpy(ep_viol.copy()),
                    "start": torch.from_numpy(ep_start.copy()),
                },
                "curve": torch.tensor(curve_rows, dtype=torch.float64).reshape(-1, len(CURVE_COLUMNS)),
            },
            policy=_policy_payload(config, agent, env_step),
        )

    collector = None
    if env_step < config.total_steps:
        agent.warmup.active = env_step < config.warmup_steps
        resumed_rng = None if ck is None else ck["torch_rng"]
        collector = make_collector(env, agent.exploration_policy, config.frames_per_batch, resumed_rng)
    bar = tqdm(
        total=config.total_steps,
        initial=env_step,
        disable=None if progress is None else not progress,
        desc=f"{config.method} state {config.state} seed {config.seed}",
        unit="step",
    )
    try:
        for data in collector if collector is not None else ():
            # data: [num_envs, frames_per_batch // num_envs]
            learner.add(data)
            obs = data["observation"].double().numpy()
            starts = (data[LENGTH_KEY].squeeze(-1) == 0).numpy()  # the first step of an episode
            viol = data["next", "violation"].squeeze(-1).numpy()
            ended = {}  # step -> [(env, return, length)] of the episodes that ended at it
            for t, i, episode_return, length in finished_episodes(data):
                ended.setdefault(t, []).append((i, episode_return, length))
            for t in range(data.shape[1]):
                env_step += config.num_envs
                ep_start[starts[:, t]] = obs[starts[:, t], t]
                ep_viol = np.where(starts[:, t], 0, ep_viol) + viol[:, t]
                for i, episode_return, length in ended.get(t, ()):
                    violations_total += int(ep_viol[i])
                    norm = episode_return / max(oracle_return(ep_start[i], config.env), 1e-9)
                    curve_rows.append([env_step, episode_return, ep_viol[i], length, norm, violations_total])
                    ep_viol[i] = 0  # counted; no longer pending
            pending_violations = int(ep_viol.sum())
            statistics = running_statistics(data)

            # gradient updates: one backward on loss_actor + loss_value, grouped optimizers (stepping the
            # critic first fails with an in-place modification error)
            if env_step >= config.learning_starts and len(learner.buffer) >= config.batch_size:
                learner.pay(updates_per_batch)
            agent.warmup.active = env_step < config.warmup_steps
            bar.update(data.numel())
            if on_progress is not None:
                recent = [row[1] for row in curve_rows[-RECENT_EPISODES:]]
                on_progress(
                    TrainProgress(
                        env_step=env_step,
                        total_steps=config.total_steps,
                        episodes=len(curve_rows),
                        recent_return=float(np.mean(recent)) if recent else None,
                        violations=violations_total,
                        wall_time_s=wall_prev + time.perf_counter() - t0,
                    )
                )
            if env_step - last_ckpt >= config.checkpoint_every_steps:
                write_checkpoint()
                last_ckpt = env_step
            if env_step >= config.total_steps:
                break
    finally:
        bar.close()
        if collector is not None:
            collector.shutdown()
    write_checkpoint()  # at the end (also reached when resuming a finished run)

    # --- 5. summary ---------------------------------------------------------------------------------
    curve = np.asarray(curve_rows, dtype=float).reshape(-1, len(CURVE_COLUMNS))
    wall = wall_prev + time.perf_counter() - t0
    summary = summarize(config, curve, wall, env_step, learner.updates, pending_violations)
    rows = [[int(r[0]), f"{r[1]:.6g}", int(r[2]), int(r[3]), f"{r[4]:.6g}", int(r[5])] for r in curve]
    run.write(curve=(CURVE_COLUMNS, rows), summary=summary)
    return TrainResult(summary=summary, curve=curve, out_dir=run.out, resumed_from_step=resumed_from)


def summarize(
    config: TrainConfig,
    curve: np.ndarray,
    wall_time_s: float,
    env_step: int,
    n_updates: int,
    open_violations: int = 0,
) -> dict:
    """The ``summary.json`` dict of a run from its curve."""
    window, threshold = config.convergence_window, config.convergence_threshold
    conv = steps_to_converge(curve[:, 0], curve[:, 4], window, threshold) if len(curve) else None
    tail = curve[-window:, 4] if len(curve) else np.array([math.nan])
    return {
        "method": config.method,
        "state": config.state,
        "seed": config.seed,
        "env_steps": int(env_step),
        "gradient_updates": int(n_updates),
        "episodes": int(len(curve)),
        "steps_to_converge": conv,
        "converged": conv is not None,
        "convergence_definition": CONVERGENCE_DEFINITION.format(window=window, threshold=threshold),
        "steps_to_plateau": (
            steps_to_plateau(
                curve[:, 0], curve[:, 4], window, config.plateau_tolerance, config.plateau_fraction
            )
            if len(curve)
            else None
        ),
        "plateau_definition": PLATEAU_DEFINITION.format(
            window=window, tol=config.plateau_tolerance, pct=round(100 * config.plateau_fraction)
        ),
        "max_reward": float(curve[:, 1].max()) if len(curve) else None,
        "max_moving_average_reward": (
            float(np.convolve(curve[:, 1], np.ones(window) / window, "valid").max())
            if len(curve) >= window
            else None
        ),
        "final_normalized_reward": float(np.mean(tail)),
        "violations_during_training": int(curve[:, 2].sum() + open_violations)
        if len(curve)
        else int(open_violations),
        "wall_time_s": float(wall_time_s),
        "config": config.to_dict(),
    }


def evaluate(actor, env_config: DeviationEnvConfig, episodes: int = 16, seed: int = 1234) -> dict:
    """Deterministic-actor evaluation: mean normalised return and violations over ``episodes`` [-]."""
    env = DeviationEnv(env_config, batch_size=episodes, seed=seed)
    from torchrl.envs.utils import set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        start = td["observation"].numpy().copy()
        roll = env.rollout(
            env_config.max_steps, actor, auto_reset=False, tensordict=td, break_when_all_done=True
        )
    rew = roll["next", "reward"].squeeze(-1)
    done = roll["next", "done"].squeeze(-1)
    alive = torch.cat([torch.ones_like(done[:, :1]), ~done[:, :-1]], 1).cumprod(1).bool()
    returns = (rew * alive).sum(1).numpy()
    oracle = np.array([oracle_return(s, env_config) for s in start])
    return {
        "normalized_return": float(np.mean(returns / oracle)),
        "violations": int((roll["next", "violation"].squeeze(-1) & alive).sum()),
    }


__all__ = [
    "CONVERGENCE_DEFINITION",
    "CURVE_COLUMNS",
    "PLATEAU_DEFINITION",
    "steps_to_plateau",
    "RECENT_EPISODES",
    "TrainConfig",
    "TrainProgress",
    "TrainResult",
    "evaluate",
    "steps_to_converge",
    "summarize",
    "train",
]
