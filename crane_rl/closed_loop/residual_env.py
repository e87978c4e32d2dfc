"""HFCDDPG-CL's closed-loop walks as a batched, step-able TorchRL ``EnvBase``.

``N`` seeded HF foothold walks (:mod:`crane_rl.walking.walks`) behind one environment with
``batch_size=[N]``. A step is one decision of the swing-leg residual (:mod:`crane_rl.walking.residual`): the
action, a raw reference increment (hip, knee) [rad], is held for ``decision_period_ticks`` control ticks
(10 ms at 1 kHz) or until the touchdown, and the walk pauses before the tick of the next decision, where
the next observation is read. Each walk's rollout is advanced by
:meth:`Rollout.advance(stop_before=...) <crane_dynamics.rollout.Rollout.advance>`, so a step runs exactly
the ticks :class:`~crane_rl.walking.residual.ResidualCorrection` with a policy would run, and a walk stepped
here with the actions of a policy equals that policy's walk (a test checks it sample by sample).

Keys: ``observation`` (7,) scaled (:data:`crane_rl.walking.residual.OBSERVATION_NAMES`); ``action`` (2,)
[rad];
``reward`` (1,); ``reward_terms`` (``tracking``, ``foothold``, ``fall``; each (1,)); ``done`` /
``terminated`` / ``truncated`` (1,) bool. Reward of a step, the sum of its terms:

* tracking: ``Σ_ticks (1 − min((|d_hip|/e_hip + |d_knee|/e_knee)/2, 1)) / decision_period_ticks`` over the
  states the held action led to (the ticks after the decision tick, and the state of the next decision),
  with ``d = q − q_r`` the swing leg's deviation from the *planned* reference (what the tables measure),
  in [0, 1];
* foothold: for each touchdown in the step, ``− foothold_weight · min(|error| / tolerance, foothold_cap)``;
* fall: ``− fall_penalty`` when the walk ends without walking its ``episode_steps`` (terminated);
  a walk that did is truncated (its next observation is the next step's first decision).

Every walk that ends is reset on its own (TorchRL's ``_reset`` mask): a new terrain cell and start seed
are drawn from the environment's generator; the walk's metrics are kept in :attr:`ResidualWalkEnv.finished`
until read by :meth:`ResidualWalkEnv.pop_finished`. Each walk's return and length are TorchRL's
(``RewardSum``, ``StepCounter``: :func:`crane_rl.learning.episode_stats.with_episode_statistics`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from crane_dynamics.gait import LEG_JOINTS
from crane_dynamics.model import CraneModel, default_crane
from crane_rl.learning.env_specs import done_spec
from crane_rl.report.paper import STAIR_HEIGHTS_M, STONE_SPACINGS_M
from crane_rl.walking.residual import OBSERVATION_NAMES, ExternalDecisions, ResidualConfig, ResidualCorrection
from crane_rl.walking.walks import finish_walk

#: The training cells: (terrain, WalkSpec parameter, value); Tables 3 and 4 plus flat ground.
DEFAULT_CELLS: tuple[tuple[str, str | None, float | None], ...] = (
    *(("stairs", "height_m", h) for h in STAIR_HEIGHTS_M),
    *(("stones", "step_length_m", s) for s in STONE_SPACINGS_M),
    ("flat", None, None),
)
REWARD_TERMS = ("tracking", "foothold", "fall")


@dataclass(frozen=True)
class ResidualEnvConfig:
    """The walks and the reward of :class:`ResidualWalkEnv`.

    Attributes:
        episode_steps: touchdowns per walk (the start-up steps included) [-].
        cells: terrain cells drawn uniformly per walk: ``(terrain, WalkSpec parameter or None, value or
            None)``.
        init_noise_rad: seeded start-pose perturbation of each walk [rad] (as in the tables).
        residual: the policy's interface (observation scales, Δq_max, decision period).
        foothold_weight: touchdown penalty per foothold tolerance of error [-].
        foothold_cap: cap of ``|error| / tolerance`` in that penalty [-].
        fall_penalty: penalty of the last step of a walk that fell [-].
        backend: the simulator's backend (``"fast"`` or ``"reference"``; the same walks).
    """

    episode_steps: int = 10
    cells: tuple[tuple[str, str | None, float | None], ...] = DEFAULT_CELLS
    init_noise_rad: float = 0.01
    residual: ResidualConfig = field(default_factory=ResidualConfig)
    foothold_weight: float = 10.0
    foothold_cap: float = 5.0
    fall_penalty: float = 100.0
    backend: str = "fast"

    def __post_init__(self) -> None:
        if not (isinstance(self.episode_steps, int) and self.episode_steps >= 3):
            raise ValueError(
                f"episode_steps must be an integer >= 3 (2 start-up steps + 1), got {self.episode_steps!r}"
            )
        if not self.cells:
            raise ValueError("cells must name at least one terrain cell")
        for name in ("foothold_weight", "foothold_cap", "fall_penalty", "init_noise_rad"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


def default_config(**overrides) -> ResidualEnvConfig:
    """The default :class:`ResidualEnvConfig` with ``overrides`` applied."""
    return replace(ResidualEnvConfig(), **overrides)


class _Walk:
    """One walk of the batch: its spec, rollout and the reward terms of its steps."""

    def __init__(self, env: ResidualWalkEnv, cell_index: int, walk_seed: int) -> None:
        from crane_rl.walking.walks import WalkSpec, start_walk

        cfg = env.config
        self.cell = terrain, key, value = cfg.cells[cell_index]
        self.cell_index, self.walk_seed = cell_index, walk_seed
        self.run = None  # the WalkRun once the walk has ended
        spec = WalkSpec(
            terrain=terrain,
            steps=cfg.episode_steps,
            controller="hf",
            seed=walk_seed,
            init_noise_rad=cfg.init_noise_rad,
            backend=cfg.backend,
            **({} if key is None else {key: value}),
        )
        self.policy = ExternalDecisions()
        self.correction = ResidualCorrection(self.policy, env.lower_rad, env.upper_rad, cfg.residual)
        self.walk = start_walk(spec, env.crane, correction=self.correction)
        self.gait = self.walk.controller
        self.actions: list[np.ndarray] = []
        self.tracking_sum = 0.0
        self.tracking_ticks = 0
        self._landed = 0  # foothold steps already rewarded
        self.observation = np.zeros(len(OBSERVATION_NAMES))
        self._pause()
        self._logged = len(self.gait.log_t)  # log entries already rewarded (the start-up earns nothing)

    def _decision_due(self, state) -> bool:
        foothold_step = state.step_index >= self.gait.config.start.steps
        return foothold_step and self.correction.decision_due(state.stance)

    def _pause(self) -> None:
        """Advance to the next decision tick (or the end) and read its observation."""
        rollout = self.walk.rollout
        rollout.advance(stop_before=self._decision_due)
        if rollout.done:
            return  # the observation stays the last decision's: a finite stand-in, never bootstrapped
        state = rollout.state
        compiled = self.correction.compiled_observation  # the compiled walker computed it at this tick
        if compiled is not None and compiled[0] == (state.t_s, state.step_index, state.stance):
            self.observation = compiled[1]
            return
        q_ref, context = self.gait.tick_reference(state, self.walk.sim)
        joints = state.joint_positions()[1:]
        self.observation = self.correction.observation(q_ref, joints, state.stance, context)

    def step(self, action: np.ndarray, env: ResidualWalkEnv) -> dict[str, float]:
        """One decision: hold ``action`` [rad] until the next decision; the step's reward terms."""
        self.actions.append(np.array(action, dtype=np.float32))
        self.policy.set(self.observation, action)
        self._pause()
        cfg, gait = env.config, self.gait
        scale = cfg.residual.obs_scale
        # The states the held action led to: every tick after the decision tick (whose state precedes the
        # action) and the state the walk paused at (the next decision's; its deviation is the first two
        # entries of the observation just read, already divided by the scales).
        deviations = []
        for k in range(self._logged + 1, len(gait.log_t)):
            idx = list(LEG_JOINTS[1 - gait.log_stance[k]])
            d = gait.log_q[k][idx] - gait.log_q_ref[k][idx]
            deviations.append((abs(d[0]) / scale[0], abs(d[1]) / scale[1]))
        self._logged = len(gait.log_t)
        if not self.done:
            deviations.append((abs(self.observation[0]), abs(self.observation[1])))
        tracking = 0.0
        for hip, knee in deviations:
            tick = 1.0 - min(0.5 * (hip + knee), 1.0)
            tracking += tick
            self.tracking_sum += tick
            self.tracking_ticks += 1
        foothold = 0.0
        landed = [s for s in gait.steps if s.achieved_xz is not None]
        tolerance = gait.config.footholds.tolerance_m
        for s in landed[self._landed :]:
            error = float(np.linalg.norm(s.achieved_xz - s.target_xz))
            foothold -= cfg.foothold_weight * min(error / tolerance, cfg.foothold_cap)
        self._landed = len(landed)
        if self.done:
            self.run = finish_walk(self.walk)
        terms = {
            "tracking": tracking / cfg.residual.decision_period_ticks,
            "foothold": foothold,
            "fall": -cfg.fall_penalty if self.fell else 0.0,
        }
        return terms

    @property
    def done(self) -> bool:
        return self.walk.rollout.done

    @property
    def fell(self) -> bool:
        """The walk ended without walking (``metrics["success"]`` false: a fall, a contact or speed
        limit, the terrain not reached)."""
        return self.run is not None and not self.run.metrics["success"]

    def summary(self) -> dict:
        """The finished walk's row: its decisions, tracking, metrics and cell (its return is TorchRL's
        ``RewardSum``'s, :mod:`crane_rl.learning.episode_stats`)."""
        if self.run is None:
            self.run = finish_walk(self.walk)
        metrics = self.run.metrics
        terrain, _key, value = self.cell
        return {
            "walk_decisions": len(self.actions),
            "mean_tracking_reward": self.tracking_sum / max(self.tracking_ticks, 1),
            "steps_walked": int(metrics["steps"]),
            "walked": bool(metrics["success"]),
            "same_deg": metrics.get("same_deg"),
            "misplaced_fraction": metrics.get("misplaced_fraction"),
            "terrain": terrain,
            "parameter": value,
            "walk_seed": self.walk_seed,
        }


class ResidualWalkEnv(EnvBase):
    """``N`` closed-loop HF walks stepped together, one residual decision per step.

    Args:
        config: walks and reward (:func:`default_config`).
        num_walkers: ``N``, the batch size [-].
        seed: seeds the generator that draws each walk's terrain cell and start seed.
        crane: the robot model (the default CRANE when None).
    """

    def __init__(
        self,
        config: ResidualEnvConfig | None = None,
        num_walkers: int = 8,
        seed: int | None = None,
        crane: CraneModel | None = None,
    ) -> None:
        if not (isinstance(num_walkers, int) and not isinstance(num_walkers, bool) and num_walkers >= 1):
            raise ValueError(f"num_walkers must be a positive integer, got {num_walkers!r}")
        super().__init__(device="cpu", batch_size=torch.Size([num_walkers]))
        self.config = config or ResidualEnvConfig()
        self.crane = crane or default_crane()
        self.lower_rad = self.crane.params.lower_limits_rad
        self.upper_rad = self.crane.params.upper_limits_rad
        f32, bs = torch.float32, self.batch_size
        n_obs = len(OBSERVATION_NAMES)
        dq = torch.as_tensor(self.config.residual.dq_max_rad, dtype=f32)
        self.dq_max = dq
        self.observation_spec = Composite(
            observation=Unbounded(shape=(*bs, n_obs), dtype=f32),
            reward_terms=Composite(
                {name: Unbounded(shape=(*bs, 1), dtype=f32) for name in REWARD_TERMS}, shape=bs
            ),
            shape=bs,
        )
        self.action_spec = Bounded(-dq.expand(*bs, 2), dq.expand(*bs, 2), shape=(*bs, 2), dtype=f32)
        self.reward_spec = Unbounded(shape=(*bs, 1), dtype=f32)
        self.done_spec = done_spec(bs)
        self._rng = torch.Generator()
        self._rng.manual_seed(0 if seed is None else int(seed))
        self.walks: list[_Walk | None] = [None] * num_walkers
        #: Rows of the walks that ended (:meth:`_Walk.summary`), oldest first.
        self.finished: list[dict] = []
        self._resume = False

    # -- TorchRL hooks -------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(int(seed) if seed is not None else torch.seed())

    def _new_walk(self) -> _Walk:
        """A walk of a freshly drawn cell and seed, paused at its first decision (walks that end before
        one are counted in :attr:`finished` and drawn again)."""
        while True:
            cell = int(torch.randint(len(self.config.cells), (1,), generator=self._rng).item())
            seed = int(torch.randint(2**31 - 1, (1,), generator=self._rng).item())
            walk = _Walk(self, cell, seed)
            if not walk.done:
                return walk
            self.finished.append(walk.summary())

    def _observations(self) -> torch.Tensor:
        return torch.as_tensor(np.stack([w.observation for w in self.walks]), dtype=torch.float32)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        bs = self.batch_size
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1)
        resume, self._resume = self._resume, False  # only the very next reset may continue the walks
        if mask is None and resume:
            pass  # the first reset after resume_from: the walks in progress go on
        else:
            for i in range(bs.numel()):
                if mask is None or bool(mask[i]):
                    self.walks[i] = self._new_walk()
        zeros = torch.zeros(*bs, 1, dtype=torch.bool)
        return TensorDict(
            observation=self._observations(),
            reward_terms=TensorDict({name: torch.zeros(*bs, 1) for name in REWARD_TERMS}, batch_size=bs),
            done=zeros,
            terminated=zeros.clone(),
            truncated=zeros.clone(),
            batch_size=bs,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        bs = self.batch_size
        actions = tensordict.get("action").detach().to(torch.float64).numpy().reshape(-1, 2)
        terms = {name: torch.zeros(*bs, 1) for name in REWARD_TERMS}
        terminated = torch.zeros(*bs, 1, dtype=torch.bool)
        truncated = torch.zeros(*bs, 1, dtype=torch.bool)
        for i, walk in enumerate(self.walks):
            if walk is None or walk.done:
                raise RuntimeError(f"walker {i} has ended; reset it before stepping (TorchRL's _reset)")
            walk_terms = walk.step(actions[i], self)
            for name, value in walk_terms.items():
                terms[name][i] = value
            if walk.done:
                terminated[i] = walk.fell
                truncated[i] = not walk.fell
                self.finished.append(walk.summary())
        reward = sum(terms.values())
        return TensorDict(
            observation=self._observations(),
            reward=reward,
            reward_terms=TensorDict(terms, batch_size=bs),
            done=terminated | truncated,
            terminated=terminated,
            truncated=truncated,
            batch_size=bs,
        )

    # -- results and checkpoints -------------------------------------------------------------------
    def pop_finished(self) -> list[dict]:
        """The rows of the walks that ended since the last call."""
        rows, self.finished = self.finished, []
        return rows

    def snapshot(self) -> dict:
        """What the walks in progress need to go on: each walk's cell, start seed and actions so far, and
        the generator (a walk is deterministic in those)."""
        return {
            "rng": self._rng.get_state(),
            "walks": [
                None
                if w is None
                else {
                    "cell": w.cell_index,
                    "seed": w.walk_seed,
                    "actions": torch.from_numpy(np.array(w.actions, dtype=np.float32).reshape(-1, 2)),
                }
                for w in self.walks
            ],
        }

    def resume_from(self, snapshot: dict) -> None:
        """Rebuild the walks of :meth:`snapshot` by replaying their actions; the next full reset then
        continues them instead of starting new ones (a collector built on this env carries on exactly
        where the snapshot was taken)."""
        walks = snapshot["walks"]
        if len(walks) != self.batch_size.numel():
            raise ValueError(f"snapshot of {len(walks)} walkers, this env has {self.batch_size.numel()}")
        for i, saved in enumerate(walks):
            if saved is None:
                self.walks[i] = None
                continue
            walk = _Walk(self, int(saved["cell"]), int(saved["seed"]))
            for action in np.asarray(saved["actions"].numpy(), dtype=np.float32).reshape(-1, 2):
                if walk.done:
                    raise ValueError(f"snapshot's walk {i} ends before its recorded actions do")
                walk.step(action.astype(float), self)
            self.walks[i] = walk
        self._rng.set_state(snapshot["rng"])
        self._resume = all(w is not None for w in self.walks)


__all__ = [
    "DEFAULT_CELLS",
    "REWARD_TERMS",
    "ResidualEnvConfig",
    "ResidualWalkEnv",
    "default_config",
]
