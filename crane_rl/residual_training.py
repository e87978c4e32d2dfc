"""Train the swing-leg residual in the closed-loop walking simulator — one file, top to bottom.

The paper trains its corrector offline on a 2-D deviation task (:mod:`crane_rl.training`). Here the same
DDPG machinery of TorchRL (``DDPGLoss``, ``SoftUpdate``, a ``TensorDictReplayBuffer``) trains a residual
policy (:mod:`crane_rl.residual`) on the walk itself: every episode is one seeded HF walk of
``episode_steps`` touchdowns on a terrain cell drawn from ``cells`` (the cells of Tables 3 and 4 and flat
ground), with the learner riding in the walker's ``reference_correction`` hook. The simulator drives;
the policy is queried every ``decision_period_ticks`` control ticks, as it would be on the robot, so
there is no TorchRL collector (an ``EnvBase`` would need the hybrid simulator's loop turned inside out).

Reward of a decision interval (each term documented in :class:`ResidualTrainConfig`):

* tracking: the mean over its ticks of ``1 − min((|d_hip|/e_hip + |d_knee|/e_knee)/2, 1)``, in [0, 1],
  with ``d = q − q_r`` the swing leg's deviation from the *planned* reference (what the tables measure);
* foothold: at each touchdown, ``− foothold_weight · min(|error| / tolerance, foothold_cap)``;
* fall: ``− fall_penalty`` on the last transition of a walk that did not finish, which is terminal.

Exploration: Gaussian noise on the raw increment (before the constraint layer, clipped to ±Δq_max); the
actor's last layer starts at zero, so training starts from plain HF. Files in ``out`` (all written
atomically after every episode; rerunning the same call resumes from ``checkpoint.pt``):
``policy.pt`` (weights only, :func:`crane_rl.residual.load_residual_policy`), ``checkpoint.pt``,
``curve.csv`` (one row per training walk) and ``summary.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.modules import ValueOperator
from tqdm.auto import tqdm

from crane_dynamics.io import write_csv, write_json
from crane_dynamics.model import default_crane
from crane_rl.agents import DeviationActorNet, DeviationCriticNet
from crane_rl.checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    POLICY_FORMAT,
    CheckpointError,
    load_checked,
    save_atomic,
)
from crane_rl.paper import STAIR_HEIGHTS_M, STONE_SPACINGS_M
from crane_rl.residual import OBSERVATION_NAMES, RESIDUAL_KIND, ResidualConfig, ResidualCorrection
from crane_rl.training import (
    config_mismatch,
    ddpg_update,
    learner_state,
    make_ddpg_learner,
    quiet_torchrl,
    restore_learner,
    seed_everything,
)

#: The training cells: (terrain, WalkSpec parameter, value); Tables 3 and 4 plus flat ground.
DEFAULT_CELLS: tuple[tuple[str, str | None, float | None], ...] = (
    *(("stairs", "height_m", h) for h in STAIR_HEIGHTS_M),
    *(("stones", "step_length_m", s) for s in STONE_SPACINGS_M),
    ("flat", None, None),
)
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
)


#: What a residual training checkpoint must hold to be resumed.
RESIDUAL_CHECKPOINT_KEYS = (
    "config",
    "decisions",
    "updates",
    "wall_time_s",
    "loss",
    "optimizer",
    "replay",
    "torch_rng",
    "generator",
    "curve_json",
)


@dataclass
class ResidualTrainConfig:
    """Every setting of one closed-loop residual training run.

    Attributes:
        seed: seeds torch, numpy, python, the cell draws and the exploration noise.
        total_decisions: policy decisions (env steps) to train for; the walk in progress finishes [-].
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

    def __post_init__(self) -> None:
        for name in ("total_decisions", "episode_steps", "batch_size", "buffer_size"):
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
        d["residual"] = ResidualConfig.from_dict(d["residual"])
        d["cells"] = tuple(tuple(c) for c in d["cells"])
        d["hidden"] = tuple(d["hidden"])
        return cls(**d)


@dataclass
class ResidualTrainResult:
    """What :func:`train_residual` returns."""

    out: Path
    summary: dict
    curve: list[dict]


class _Learner:
    """The DDPG learner riding in the walk: acts, turns ticks into transitions, updates."""

    def __init__(self, config: ResidualTrainConfig, generator: torch.Generator) -> None:
        self.config = config
        res = config.residual
        n_obs = len(OBSERVATION_NAMES)
        ones = torch.ones(n_obs)
        dq = torch.as_tensor(res.dq_max_rad, dtype=torch.float32)
        self.dq_max = dq.numpy().astype(float)
        self.actor_net = DeviationActorNet(ones, dq, config.hidden, zero_init_last=True)
        actor = TensorDictModule(self.actor_net, in_keys=["observation"], out_keys=["action"])
        critic = ValueOperator(DeviationCriticNet(ones, dq, config.hidden), in_keys=["observation", "action"])
        self.loss, self.target, self.optimizer, self.buffer = make_ddpg_learner(
            actor,
            critic,
            config.gamma,
            config.tau,
            config.actor_lr,
            config.critic_lr,
            config.buffer_size,
            config.batch_size,
        )
        self.generator = generator
        self.noise_std = torch.as_tensor(self.dq_max * config.noise_std_fraction, dtype=torch.float32)
        self.decisions = 0
        self.updates = 0
        self._credit = 0.0
        self.begin_episode()

    # -- one walk -----------------------------------------------------------------------------------------
    def begin_episode(self) -> None:
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._reward = 0.0
        self._ticks = 0
        self._stance: int | None = None
        self.episode_return = 0.0
        self.tracking_sum = 0.0
        self.tracking_ticks = 0

    def on_tick(self, deviation: np.ndarray, stance: int, context) -> None:
        scale = self.config.residual.obs_scale
        err = 0.5 * (abs(deviation[0]) / scale[0] + abs(deviation[1]) / scale[1])
        tick_reward = 1.0 - min(err, 1.0)
        self.tracking_sum += tick_reward
        self.tracking_ticks += 1
        self._reward += tick_reward / self.config.residual.decision_period_ticks
        if self._stance is not None and stance != self._stance:
            steps = context.gait.steps
            landed = steps[-2] if len(steps) >= 2 else None
            if landed is not None and landed.achieved_xz is not None:
                error = float(np.linalg.norm(landed.achieved_xz - landed.target_xz))
                tolerance = context.gait.config.foothold_tolerance_m
                self._reward -= self.config.foothold_weight * min(error / tolerance, self.config.foothold_cap)
        self._stance = stance

    def act(self, observation: np.ndarray) -> np.ndarray:
        obs = torch.as_tensor(observation, dtype=torch.float32)
        with torch.no_grad():
            raw = self.actor_net(obs)
        noise = torch.randn(2, generator=self.generator) * self.noise_std
        action = torch.clamp(raw + noise, -torch.as_tensor(self.dq_max), torch.as_tensor(self.dq_max))
        if self._prev is not None:
            self._push(self._prev[0], self._prev[1], self._reward, obs, terminated=False, truncated=False)
        self._prev = (obs, action.float())
        self._reward = 0.0
        self.decisions += 1
        self._update()
        return action.double().numpy()

    def end_episode(self, fell: bool) -> None:
        if self._prev is None:
            return
        obs, action = self._prev
        reward = self._reward - (self.config.fall_penalty if fell else 0.0)
        # A walk that finished is truncated, not terminal: the next observation of its last transition is
        # not observed, so the decision's own observation stands in (one transition per walk).
        self._push(obs, action, reward, obs, terminated=fell, truncated=not fell)
        self._prev = None

    def _push(self, obs, action, reward: float, next_obs, terminated: bool, truncated: bool) -> None:
        self.episode_return += reward
        done = terminated or truncated
        td = TensorDict(
            {
                "observation": obs,
                "action": action,
                "next": {
                    "observation": next_obs,
                    "reward": torch.tensor([reward], dtype=torch.float32),
                    "done": torch.tensor([done]),
                    "terminated": torch.tensor([terminated]),
                    "truncated": torch.tensor([truncated]),
                },
            },
            batch_size=[],
        )
        self.buffer.add(td)

    def _update(self) -> None:
        cfg = self.config
        if len(self.buffer) < max(cfg.learning_starts, cfg.batch_size):
            return
        self._credit += cfg.updates_per_decision
        while self._credit >= 1.0:
            self._credit -= 1.0
            update_actor = len(self.buffer) >= cfg.actor_starts
            ddpg_update(self.loss, self.optimizer, self.target, self.buffer.sample(), update_actor)
            self.updates += 1

    # -- files ------------------------------------------------------------------------------------------
    def policy_payload(self, config: ResidualTrainConfig) -> dict:
        return {
            "format": POLICY_FORMAT,
            "version": FORMAT_VERSION,
            "kind": RESIDUAL_KIND,
            "residual_config": config.residual.to_dict(),
            "train_config": config.to_dict(),
            "seed": config.seed,
            "decisions": self.decisions,
            "actor_state_dict": {k: v.detach().clone() for k, v in self.actor_net.state_dict().items()},
        }


def _summary(config: ResidualTrainConfig, learner: _Learner, curve: list[dict], wall_s: float) -> dict:
    def mean(rows: list[dict], key: str) -> float | None:
        vals = [r[key] for r in rows if r[key] is not None]
        return float(np.mean(vals)) if vals else None

    n = max(1, len(curve) // 5)
    return {
        "seed": config.seed,
        "decisions": learner.decisions,
        "episodes": len(curve),
        "gradient_updates": learner.updates,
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
    from crane_rl.walking import WalkSpec, simulate_walk

    out = Path(out)
    if not out.parent.is_dir():
        raise FileNotFoundError(f"output folder's parent {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    ckpt_path = out / "checkpoint.pt"

    # --- 1. seeding, up front ---------------------------------------------------------------------------
    seed_everything(config.seed, config.num_threads)
    generator = torch.Generator().manual_seed(config.seed)
    learner = _Learner(config, generator)
    crane = default_crane()
    lower, upper = crane.params.lower_limits_rad, crane.params.upper_limits_rad

    # --- 2. resume -------------------------------------------------------------------------------------
    curve: list[dict] = []
    wall_prev = 0.0
    if ckpt_path.exists():
        ck = load_checked(ckpt_path, CHECKPOINT_FORMAT, RESIDUAL_CHECKPOINT_KEYS)
        if ck.get("kind") != RESIDUAL_KIND:
            raise CheckpointError(f"{ckpt_path}: not a residual training checkpoint; use another --out")
        mismatch = config_mismatch(ck["config"], config.to_dict(), ("total_decisions",))
        if mismatch:
            raise CheckpointError(
                f"{ckpt_path}: written by a different configuration ({mismatch}; only total_decisions "
                "may change on resume); use another --out"
            )
        restore_learner(ck, ckpt_path, learner.loss, learner.optimizer, learner.buffer)
        learner.decisions, learner.updates = int(ck["decisions"]), int(ck["updates"])
        curve = json.loads(ck["curve_json"])
        wall_prev = float(ck["wall_time_s"])
        torch.set_rng_state(ck["torch_rng"])
        generator.set_state(ck["generator"])

    # --- 3. training walks ------------------------------------------------------------------------------
    t0 = time.perf_counter()

    def write_files() -> dict:
        wall = wall_prev + time.perf_counter() - t0
        save_atomic(
            {
                "format": CHECKPOINT_FORMAT,
                "version": FORMAT_VERSION,
                "kind": RESIDUAL_KIND,
                "config": config.to_dict(),
                "decisions": learner.decisions,
                "updates": learner.updates,
                "wall_time_s": wall,
                **learner_state(learner.loss, learner.optimizer, learner.buffer),
                "torch_rng": torch.get_rng_state(),
                "generator": generator.get_state(),
                "curve_json": json.dumps(curve),
            },
            ckpt_path,
        )
        save_atomic(learner.policy_payload(config), out / "policy.pt")
        write_csv(out / "curve.csv", CURVE_COLUMNS, curve)
        summary = _summary(config, learner, curve, wall)
        write_json(out / "summary.json", summary)
        return summary

    bar = tqdm(
        total=config.total_decisions,
        initial=min(learner.decisions, config.total_decisions),
        disable=None if progress is None else not progress,
        desc=f"residual seed {config.seed}",
        unit="decision",
    )
    summary = None
    try:
        while learner.decisions < config.total_decisions:
            draw = torch.randint(len(config.cells), (1,), generator=generator).item()
            walk_seed = int(torch.randint(2**31 - 1, (1,), generator=generator).item())
            terrain, key, value = config.cells[draw]
            params = {} if key is None else {key: value}
            spec = WalkSpec(
                terrain=terrain,
                steps=config.episode_steps,
                controller="hf",
                seed=walk_seed,
                init_noise_rad=config.init_noise_rad,
                **params,
            )
            correction = ResidualCorrection(
                learner.act, lower, upper, config.residual, on_tick=learner.on_tick
            )
            learner.begin_episode()
            before = learner.decisions
            run = simulate_walk(spec, crane, correction=correction)
            walked = bool(run.metrics["success"])
            learner.end_episode(fell=not walked)
            curve.append(
                {
                    "episode": len(curve),
                    "decisions": learner.decisions,
                    "episode_return": learner.episode_return,
                    "mean_tracking_reward": learner.tracking_sum / max(learner.tracking_ticks, 1),
                    "steps_walked": int(run.metrics["steps"]),
                    "walked": walked,
                    "same_deg": run.metrics.get("same_deg"),
                    "misplaced_fraction": run.metrics.get("misplaced_fraction"),
                    "terrain": terrain,
                    "parameter": value,
                }
            )
            bar.update(min(learner.decisions, config.total_decisions) - min(before, config.total_decisions))
            summary = write_files()
    finally:
        bar.close()
    if summary is None:
        summary = _summary(config, learner, curve, wall_prev)
    return ResidualTrainResult(out, summary, curve)


__all__ = ["CURVE_COLUMNS", "DEFAULT_CELLS", "ResidualTrainConfig", "ResidualTrainResult", "train_residual"]
