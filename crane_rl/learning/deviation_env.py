"""The deviation environment of paper §3.3 as a batched TorchRL ``EnvBase``.

State ``s`` = the swing leg's (hip, knee) joint-angle deviation [rad] (actual minus reference, code
convention of :mod:`crane_dynamics.limits`). Action ``Δq`` = joint-angle increment [rad]. Dynamics are
those of eq. 17: ``s' = s + Δq``; the target is ``s = 0``.

Reset: ``s0 = |e_max| (2·rand − 1)`` restricted to one quadrant of the (hip, knee) plane — training
state 1..4 of the paper's Fig. 7 are the four quadrants, numbered counter-clockwise:

====== ========= ==========
state  hip sign  knee sign
====== ========= ==========
1      \\+        \\+
2      −         \\+
3      −         −
4      \\+        −
====== ========= ==========

so ``s0_j = sign_j · e_max_j · u_j`` with ``u_j ~ U(init_min_fraction, 1)``.

Bounds. The state box ``[low, high]`` is the deviation the joint limits allow: with a reference posture
``q_r`` and joint limits ``[q_min, q_max]``, ``low = q_min − q_r`` and ``high = q_max − q_r``
(:func:`deviation_bounds_from_joint_limits`). Without a reference, the default box is ``±e_max``: the
initial states then reach the limit itself, which is where the constraint matters (measured: with
loose limits CDDPG and the conventional baseline behave the same).

Reward (chosen so that violating is never rewarding):

* inside the box, ``r = 1 − mean_j |s'_j| / b_j`` with ``b_j = max(|low_j|, |high_j|)``, so ``r ∈ [0, 1]``
  and the perfect step scores 1;
* a *violation* — the received increment, after the eq. 16 saturation, would put the state outside the
  box — scores ``r = −violation_penalty`` (default 30 = ``max_steps`` × the best step reward).

Every in-box step is worth ``>= 0``, and a violation ``< 0`` ends the episode in the conventional
baseline (``terminate_on_violation=True``). Hence (a) from any state, violating scores less than any
in-box continuation, and (b) with ``violation_penalty >= max_steps`` every violating episode scores
``< 0 <=`` every non-violating one — early termination can never look good (the trap
arises with negative per-step rewards, where ending early avoids further losses).

The executed state is always clipped to the box (the environment keeps its own clip: the collector's
random actions bypass the actor), and the step reports ``violation`` so training can count them.
CDDPG's actor output never triggers one (its constraint layer).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS, JointLimits
from crane_rl.learning.configs import QUADRANT_SIGNS, DeviationEnvConfig
from crane_rl.learning.env_specs import done_spec


def deviation_bounds_from_joint_limits(
    q_ref_rad: np.ndarray, limits: JointLimits = PAPER_SWING_LEG_LIMITS
) -> tuple[np.ndarray, np.ndarray]:
    """Deviation box ``(q_min − q_r, q_max − q_r)`` [rad] for a swing-leg reference ``q_r``.

    Args:
        q_ref_rad: reference (hip, knee) angles [rad], code convention, inside the limits.
        limits: joint limits of (hip, knee) [rad]; default the paper's §4.1 safety range.

    Returns:
        ``(low, high)`` [rad], each shape (2,).
    """
    q = np.asarray(q_ref_rad, dtype=float)
    if limits.violation_rad(q) > 0:
        raise ValueError(f"reference {q} rad lies outside the joint limits")
    return limits.lower_rad - q, limits.upper_rad - q


def oracle_return(initial_state_rad: np.ndarray, config: DeviationEnvConfig) -> float:
    """Undiscounted return of the optimal policy ``Δq = clip(−s, ±Δq_max)`` from ``s0`` [-].

    Reward is separable and monotone in ``|s'_j|``; moving each joint straight to 0 at full speed is
    optimal. Used to normalise episode returns (convergence criterion).
    """
    s = np.asarray(initial_state_rad, dtype=float).copy()
    dq = np.asarray(config.dq_max_rad, dtype=float)
    b = config.reward_scale()
    total = 0.0
    for _ in range(config.max_steps):
        s = s + np.clip(-s, -dq, dq)
        total += 1.0 - float(np.mean(np.abs(s) / b))
    return total


class DeviationEnv(EnvBase):
    """Batched deviation environment (see module docstring).

    Args:
        config: task parameters.
        batch_size: number of independent environments stepped together.
        seed: seed of the environment's own generator (initial states); ``None`` leaves it unseeded.

    Keys: ``observation`` (2,) [rad]; ``action`` (2,) [rad]; ``reward`` (1,);
    ``violation`` (1,) bool; ``done`` / ``terminated`` / ``truncated`` (1,) bool.
    """

    def __init__(
        self, config: DeviationEnvConfig | None = None, batch_size: int = 1, seed: int | None = None
    ):
        super().__init__(device="cpu", batch_size=torch.Size([int(batch_size)]))
        self.config = config or DeviationEnvConfig()
        low, high = self.config.bounds()
        f32 = torch.float32
        self.low = torch.as_tensor(low, dtype=f32)
        self.high = torch.as_tensor(high, dtype=f32)
        self.dq_max = torch.as_tensor(self.config.dq_max_rad, dtype=f32)
        self.e_max = torch.as_tensor(self.config.e_max_rad, dtype=f32)
        self.signs = torch.as_tensor(QUADRANT_SIGNS[self.config.quadrant], dtype=f32)
        self.scale = torch.as_tensor(self.config.reward_scale(), dtype=f32)
        bs = self.batch_size
        self.observation_spec = Composite(
            observation=Bounded(self.low.expand(*bs, 2), self.high.expand(*bs, 2), shape=(*bs, 2), dtype=f32),
            violation=Categorical(2, shape=(*bs, 1), dtype=torch.bool),
            shape=bs,
        )
        self.action_spec = Bounded(
            -self.dq_max.expand(*bs, 2), self.dq_max.expand(*bs, 2), shape=(*bs, 2), dtype=f32
        )
        self.reward_spec = Unbounded(shape=(*bs, 1), dtype=f32)
        self.done_spec = done_spec(bs)
        self._count = torch.zeros(*bs, 1, dtype=torch.int64)
        self._state = torch.zeros(*bs, 2)
        self._rng = torch.Generator()
        self._resume: dict[str, torch.Tensor] | None = None
        if seed is not None:
            self.set_seed(seed)

    # -- TorchRL hooks -------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(int(seed) if seed is not None else torch.seed())

    def _initial_states(self, n: int) -> torch.Tensor:
        lo = self.config.init_min_fraction
        u = lo + (1.0 - lo) * torch.rand(n, 2, generator=self._rng)
        s0 = self.signs * self.e_max * u
        return torch.maximum(self.low, torch.minimum(self.high, s0))

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        bs = self.batch_size
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(*bs)
        resume, self._resume = self._resume, None  # only the very next reset may continue the episodes
        if mask is None and resume is not None:
            # The first reset after :meth:`resume_from`: the episodes in progress continue.
            obs, self._count = resume["state"].clone(), resume["count"].clone()
            self._rng.set_state(resume["rng"])
        elif mask is None:
            obs = self._initial_states(bs.numel()).reshape(*bs, 2)
            self._count.zero_()
        else:  # partial reset: only the masked environments start a new episode
            obs = self._state.clone()
            obs[mask] = self._initial_states(int(mask.sum()))
            self._count[mask] = 0
        self._state = obs
        zeros = torch.zeros(*bs, 1, dtype=torch.bool)
        return TensorDict(
            observation=obs,
            violation=zeros,
            done=zeros.clone(),
            terminated=zeros.clone(),
            truncated=zeros.clone(),
            batch_size=bs,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("observation")
        action = tensordict.get("action")
        tol = self.config.violation_tol_rad
        increment = torch.maximum(-self.dq_max, torch.minimum(self.dq_max, action))  # eq. 16 (actuator)
        proposed = state + increment
        violation = ((proposed < self.low - tol) | (proposed > self.high + tol)).any(-1, keepdim=True)
        next_state = torch.maximum(self.low, torch.minimum(self.high, proposed))  # the env's own clip
        reward = 1.0 - (next_state.abs() / self.scale).mean(-1, keepdim=True)
        reward = torch.where(violation, torch.full_like(reward, -self.config.violation_penalty), reward)
        self._count += 1
        self._state = next_state
        terminated = violation if self.config.terminate_on_violation else torch.zeros_like(violation)
        truncated = self._count >= self.config.max_steps
        return TensorDict(
            observation=next_state,
            reward=reward,
            violation=violation,
            done=terminated | truncated,
            terminated=terminated,
            truncated=truncated,
            batch_size=self.batch_size,
        )

    # -- checkpointing ---------------------------------------------------------------------------------
    def snapshot(self) -> dict[str, torch.Tensor]:
        """Everything the episodes in progress need to continue: states [rad], step counts, generator."""
        return {"state": self._state.clone(), "count": self._count.clone(), "rng": self._rng.get_state()}

    def resume_from(self, snapshot: dict[str, torch.Tensor]) -> None:
        """Make the next full reset continue the episodes of :meth:`snapshot` instead of starting new
        ones (a collector built on this env then carries on exactly where the snapshot was taken)."""
        state, count = snapshot["state"], snapshot["count"]
        if state.shape != self._state.shape or count.shape != self._count.shape:
            raise ValueError(
                f"snapshot of {tuple(state.shape[:-1])} environments, this env has {tuple(self.batch_size)}"
            )
        self._resume = {
            "state": state.to(torch.float32),
            "count": count.to(torch.int64),
            "rng": snapshot["rng"],
        }
