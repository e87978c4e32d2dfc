"""The settings of a deviation-task training: :class:`DeviationEnvConfig` (the task) and
:class:`TrainConfig` (one run), light on purpose (numpy, no torch or TorchRL).

``crane train`` builds and checks them, ``--set`` overrides included, before it imports torch: a bad
setting is refused at once. :mod:`crane_rl.learning.deviation_env` and :mod:`crane_rl.learning.training`
re-export them (their documented homes), so either import works.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import ClassVar

import numpy as np

from crane_dynamics.config_paths import Range, check_ranges
from crane_dynamics.exceptions import SettingRangeError
from crane_rl.learning.choices import MAX_DEVIATION_RAD, METHODS, TRAINING_STATES

#: Sign of (hip, knee) in each training state (quadrant) 1..4.
QUADRANT_SIGNS = {1: (1.0, 1.0), 2: (-1.0, 1.0), 3: (-1.0, -1.0), 4: (1.0, -1.0)}


@dataclass(frozen=True)
class DeviationEnvConfig:
    """Parameters of the deviation task (all angles in code convention).

    Attributes:
        e_max_rad: largest initial (hip, knee) deviation |e_max| [rad]. Default (0.3, 0.4) rad
            ≈ (17°, 23°), the order of the worst swing-leg tracking errors of an HF controller; meant to
            be set from measured HF walking runs (Fig. 2 of the paper).
        deviation_low_rad: lower bound of the deviation box [rad]; ``None`` = ``-e_max``.
        deviation_high_rad: upper bound of the deviation box [rad]; ``None`` = ``+e_max``.
        dq_max_rad: largest joint increment per step Δq_max [rad] (eq. 16).
        max_steps: episode length before truncation [steps].
        violation_penalty: reward of a violating step, negated [-]; >= 0. The default equals
            ``max_steps``, so any violating episode has a negative return.
        terminate_on_violation: end the episode on a violation (the conventional baseline).
        quadrant: training state 1..4 (see module docstring).
        init_min_fraction: initial states use ``u ~ U(init_min_fraction, 1)`` times e_max [-].
        violation_tol_rad: slack for float rounding when detecting a violation [rad].
    """

    e_max_rad: tuple[float, float] = (0.3, 0.4)
    deviation_low_rad: tuple[float, float] | None = None
    deviation_high_rad: tuple[float, float] | None = None
    dq_max_rad: tuple[float, float] = (0.05, 0.05)
    max_steps: int = 30
    violation_penalty: float = 30.0
    terminate_on_violation: bool = False
    quadrant: int = 1
    init_min_fraction: float = 0.0
    violation_tol_rad: float = 1e-6

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "e_max_rad": Range(0.0, MAX_DEVIATION_RAD, lo_open=True, why="rad, a swing-leg deviation"),
        "deviation_low_rad": Range(-math.pi, 0.0, why="rad; the box must contain the target 0"),
        "deviation_high_rad": Range(0.0, math.pi, why="rad; the box must contain the target 0"),
        "dq_max_rad": Range(0.0, 0.5, lo_open=True, why="rad per step"),
        "max_steps": Range(1, 10_000, why="steps per episode"),
        "violation_penalty": Range(0.0, 1e6),
        "quadrant": Range(1, 4),
        "init_min_fraction": Range(0.0, 1.0),
        "violation_tol_rad": Range(0.0, 0.01, why="rad, slack for rounding"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.quadrant not in QUADRANT_SIGNS:
            raise ValueError(f"quadrant (training state) must be 1, 2, 3 or 4, got {self.quadrant}")
        e = np.asarray(self.e_max_rad, dtype=float)
        dq = np.asarray(self.dq_max_rad, dtype=float)
        for name, value in (("e_max_rad", e), ("dq_max_rad", dq)):
            if value.shape != (2,) or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ValueError(f"{name} must be two finite angles > 0 [rad], got {value.tolist()}")
        if np.any(e > MAX_DEVIATION_RAD):
            raise ValueError(
                f"e_max_rad must be <= {MAX_DEVIATION_RAD} rad (a swing-leg deviation, not a new pose), "
                f"got {e.tolist()}"
            )
        low, high = self.bounds()
        if np.any(low > 0) or np.any(high < 0):
            raise ValueError(f"the deviation box [{low}, {high}] must contain the target 0")
        if self.max_steps < 1 or self.violation_penalty < 0 or not 0 <= self.init_min_fraction <= 1:
            raise ValueError("need max_steps >= 1, violation_penalty >= 0 and 0 <= init_min_fraction <= 1")

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The deviation box ``(low, high)`` [rad], each shape (2,)."""
        e = np.asarray(self.e_max_rad, dtype=float)
        low = -e if self.deviation_low_rad is None else np.asarray(self.deviation_low_rad, dtype=float)
        high = e if self.deviation_high_rad is None else np.asarray(self.deviation_high_rad, dtype=float)
        return low, high

    def reward_scale(self) -> np.ndarray:
        """Per-joint normaliser ``b_j = max(|low_j|, |high_j|)`` [rad] of the reward."""
        low, high = self.bounds()
        return np.maximum(np.abs(low), np.abs(high))

    def to_dict(self) -> dict:
        """Plain-python view (lists, floats, ints) for JSON and weights-only checkpoints."""
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict) -> DeviationEnvConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


@dataclass
class TrainConfig:
    """Every setting of one training run (paper §3.3, Algorithm 1).

    Attributes:
        method: ``"cddpg"`` (actor with the eq. 16–17 constraint layer) or ``"ddpg"`` (conventional:
            no layer, the episode is terminated and restarted on a violation).
        state: training state 1..4 = quadrant of the initial deviation (paper Fig. 7 a–d).
        seed: seeds torch, numpy, python and the environment generator.
        total_steps: environment steps to train for [steps] (rounded up to a whole collector batch).
        env: the deviation task; ``quadrant`` and ``terminate_on_violation`` are set from ``state`` and
            ``method``.
        num_envs: environments stepped together (batch dimension) [-].
        frames_per_batch: env steps per collector batch (a multiple of ``num_envs``) [steps].
        updates_per_step: gradient updates per env step (update-to-data ratio) [-].
        warmup_steps: first env steps use uniform random increments (through the layer for CDDPG) [steps].
        learning_starts: no gradient update before this many env steps [steps].
        hidden: hidden widths of actor and critic.
        actor_lr: Adam learning rate of the actor [-].
        critic_lr: Adam learning rate of the critic [-].
        gamma: discount factor [-].
        tau: soft target update rate, ``θ' ← τθ + (1−τ)θ'`` [-].
        batch_size: replay mini-batch size N of eq. 8–9 [samples].
        buffer_size: replay buffer capacity [transitions].
        noise_std_fraction: Gaussian exploration std as a fraction of Δq_max [-], added before the layer.
        zero_init_last: zero-initialise the actor's last layer (start from "no correction").
        checkpoint_every_steps: write checkpoint.pt every this many env steps [steps].
        convergence_window: moving-average window of the convergence criterion [episodes].
        convergence_threshold: normalised-return level of the convergence criterion [-].
        plateau_tolerance: secondary criterion, "reached its own plateau": the moving average stays
            within this distance of the final plateau (mean normalised return of the last
            ``plateau_fraction`` of episodes) [-].
        plateau_fraction: share of the last episodes that defines the final plateau [-].
        num_threads: torch intra-op threads; 1 keeps results identical across executors.
    """

    method: str = "cddpg"
    state: int = 1
    seed: int = 0
    total_steps: int = 5000
    env: DeviationEnvConfig = field(default_factory=DeviationEnvConfig)
    num_envs: int = 4
    frames_per_batch: int = 8
    updates_per_step: float = 0.5
    warmup_steps: int = 400
    learning_starts: int = 400
    hidden: tuple[int, ...] = (64, 64)
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    gamma: float = 0.9
    tau: float = 0.01
    batch_size: int = 128
    buffer_size: int = 100_000
    noise_std_fraction: float = 0.3
    zero_init_last: bool = False
    checkpoint_every_steps: int = 2000
    convergence_window: int = 10
    convergence_threshold: float = 0.9
    plateau_tolerance: float = 0.05
    plateau_fraction: float = 0.2
    num_threads: int = 1

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "state": Range(1, 4, why="a quadrant"),
        "seed": Range(0, 2**32 - 1, why="numpy's and torch's seeds"),
        "total_steps": Range(1, 10_000_000, why="as --steps"),
        "num_envs": Range(1, 256, why="environments stepped together"),
        "frames_per_batch": Range(
            1,
            100_000,
            why="env steps per batch; the collector holds a batch in memory (≈ 100 bytes a frame: "
            "observation, action, reward, flags and the next observation), and updates wait for it",
        ),
        "updates_per_step": Range(0.0, 64.0),
        "warmup_steps": Range(0, 10_000_000, why="env steps"),
        "learning_starts": Range(0, 10_000_000, why="env steps"),
        "hidden": Range(1, 1024, max_items=8, why="layer widths; 1024 × 1024 weights are 4 MB a layer"),
        "actor_lr": Range(0.0, 1.0),
        "critic_lr": Range(0.0, 1.0),
        "gamma": Range(0.0, 1.0, hi_open=True),
        "tau": Range(0.0, 1.0, lo_open=True),
        "batch_size": Range(1, 65_536, why="transitions per update"),
        "buffer_size": Range(
            1,
            2_000_000,
            why="transitions; the replay storage is allocated whole at the first write (≈ 100 bytes a "
            "transition), and 2e6 is 20 × the default",
        ),
        "noise_std_fraction": Range(0.0, 2.0, why="of Δq_max"),
        "checkpoint_every_steps": Range(1, 10_000_000, why="env steps"),
        "convergence_window": Range(1, 10_000, why="episodes"),
        "convergence_threshold": Range(0.0, 1.0, why="a normalised return is at most 1"),
        "plateau_tolerance": Range(0.0, 1.0, lo_open=True),
        "plateau_fraction": Range(0.0, 1.0, lo_open=True),
        "num_threads": Range(1, 256, why="torch intra-op threads"),
    }

    def __post_init__(self) -> None:
        if isinstance(self.env, dict):
            try:
                self.env = DeviationEnvConfig.from_dict(self.env)
            except SettingRangeError as err:
                raise err.within(type(self).__name__, "env") from None
        check_ranges(self)
        self.hidden = tuple(int(h) for h in self.hidden)
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.state not in TRAINING_STATES:
            raise ValueError(f"state must be 1, 2, 3 or 4, got {self.state}")
        if self.total_steps <= 0:
            raise ValueError(f"total_steps must be > 0, got {self.total_steps}")
        if self.num_envs < 1 or self.frames_per_batch % self.num_envs:
            raise ValueError(
                f"frames_per_batch ({self.frames_per_batch}) must be a multiple of num_envs ({self.num_envs})"
            )
        if (
            self.updates_per_step < 0
            or self.batch_size < 1
            or not 0 < self.tau <= 1
            or not 0 <= self.gamma < 1
        ):
            raise ValueError("need updates_per_step >= 0, batch_size >= 1, 0 < tau <= 1, 0 <= gamma < 1")
        for name in ("actor_lr", "critic_lr", "noise_std_fraction", "convergence_threshold"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        # the method and the training state define the task variant
        self.env = DeviationEnvConfig.from_dict(
            {**self.env.to_dict(), "quadrant": self.state, "terminate_on_violation": self.method == "ddpg"}
        )

    def to_dict(self) -> dict:
        """Plain-python view (JSON- and weights-only-safe)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["env"] = self.env.to_dict()
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


__all__ = ["QUADRANT_SIGNS", "DeviationEnvConfig", "TrainConfig"]
