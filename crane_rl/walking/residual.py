"""A swing-leg residual policy trained in the closed-loop walking simulator.

The paper's corrector (:mod:`crane_rl.walking.hfcddpg`) is trained offline on a task that knows nothing of
walking: move a 2-D deviation to 0. This module's policy instead sees the walking tick and is trained on
the walk itself (:mod:`crane_rl.closed_loop.residual_training`):

* **observation** (7,): swing-leg deviation ``d = q − q_r`` (hip, knee) [rad], its rate ``ḋ = v − v_r``
  [rad/s], the swing phase ``s`` [-] (clipped to [0, 1.5]), the hip's speed error ``v_x − v_des``
  [m/s] and the torso pitch error ``pitch − lean`` [rad]; each divided by :attr:`ResidualConfig.obs_scale`
  before the network;
* **action**: a swing-leg reference increment Δ (hip, knee) [rad], ``Δ = Δq_max tanh(MLP(obs))``, chosen
  every ``decision_period_ticks`` control ticks and held in between;
* **the same constraint layer** as the offline corrector (eq. 16–17,
  :func:`crane_rl.learning.constraint_layer.constrain_increment_np`) at every tick: ``|Δ| <= Δq_max`` and the
  corrected reference ``q_r + Δ`` inside the joint limits; HF then tracks ``q_r + Δ``.

:class:`ResidualCorrection` is the ``reference_correction`` hook of
:class:`crane_rl.walking.walker.FootholdGait`
(``crane walk --controller hfcddpg-cl``). A trained policy ships as ``crane_rl/data/residual_policy.pt``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import ClassVar

import numpy as np

from crane_dynamics.config_paths import Range, check_ranges
from crane_dynamics.gait import LEG_JOINTS
from crane_rl.learning.checkpoint import POLICY_FORMAT, CheckpointError, load_checked
from crane_rl.learning.constraint_layer import constrain_increment_np
from crane_rl.learning.corrector import Corrector, checked_actor

DEFAULT_RESIDUAL_POLICY = Path(__file__).resolve().parent.parent / "data" / "residual_policy.pt"
#: ``kind`` of a residual policy file (the offline correctors have none).
RESIDUAL_KIND = "closed-loop-residual"
OBSERVATION_NAMES = (
    "hip_deviation_rad",
    "knee_deviation_rad",
    "hip_deviation_rate_rad_s",
    "knee_deviation_rate_rad_s",
    "swing_phase",
    "speed_error_mps",
    "pitch_error_rad",
)


@dataclass(frozen=True)
class ResidualConfig:
    """The residual policy's interface (stored in every policy file).

    Attributes:
        dq_max_rad: largest increment Δq_max (hip, knee) [rad] (eq. 16), the offline corrector's.
        decision_period_ticks: control ticks between two decisions (the action is held) [-]; 10 at
            1 kHz = 100 Hz decisions.
        obs_scale: divisors of the observation entries (:data:`OBSERVATION_NAMES`), in their units; the
            first two are HF's measured |e_max| (hip, knee) [rad], also the tracking reward's scale.
        max_phase: the phase observation is clipped to [0, max_phase] [-].
    """

    dq_max_rad: tuple[float, float] = (0.05, 0.05)
    decision_period_ticks: int = 10
    obs_scale: tuple[float, ...] = (0.045, 0.123, 3.0, 3.0, 1.0, 0.3, 0.2)
    max_phase: float = 1.5

    #: The valid range of every numeric setting (:func:`crane_dynamics.config_paths.check_ranges`).
    RANGES: ClassVar[dict[str, Range]] = {
        "dq_max_rad": Range(0.0, 0.5, lo_open=True, why="rad per decision"),
        "decision_period_ticks": Range(1, 1000, why="control ticks; 1000 at 1 kHz is one decision a second"),
        "obs_scale": Range(
            0.0, 1000.0, lo_open=True, max_items=len(OBSERVATION_NAMES), why="in the entries' units"
        ),
        "max_phase": Range(1.0, 10.0, why="the swing phase reaches 1 at the planned touchdown"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if len(self.dq_max_rad) != 2 or not all(math.isfinite(v) and v > 0 for v in self.dq_max_rad):
            raise ValueError(f"dq_max_rad must be two positive numbers, got {self.dq_max_rad!r}")
        if not (isinstance(self.decision_period_ticks, int) and self.decision_period_ticks >= 1):
            raise ValueError(
                f"decision_period_ticks must be a positive integer, got {self.decision_period_ticks!r}"
            )
        if len(self.obs_scale) != len(OBSERVATION_NAMES) or not all(
            math.isfinite(v) and v > 0 for v in self.obs_scale
        ):
            raise ValueError(
                f"obs_scale must be {len(OBSERVATION_NAMES)} positive numbers "
                f"({', '.join(OBSERVATION_NAMES)}), got {self.obs_scale!r}"
            )

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> ResidualConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown residual config keys {unknown}; valid: {sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def residual_observation(
    q_ref: np.ndarray, q: np.ndarray, stance: int, context, max_phase: float
) -> np.ndarray:
    """The policy's observation (:data:`OBSERVATION_NAMES`, unscaled) at one tick.

    Args:
        q_ref: planned joint references q1..q4 [rad].
        q: measured joints q1..q4 [rad].
        stance: stance leg (0 left, 1 right).
        context: the tick's :class:`crane_rl.walking.walker.CorrectionContext`.
        max_phase: upper clip of the phase [-].
    """
    idx = list(LEG_JOINTS[1 - stance])
    gait, state = context.gait, context.state
    deviation = q[idx] - q_ref[idx]
    rate = context.v[idx] - context.v_ref[idx]
    phase = min(max(context.phase, 0.0), max_phase)
    v_des = gait.steps[-1].desired_speed_mps if gait.steps else 0.0
    speed_error = context.sim.hip_velocity_x(state) - v_des
    pitch_error = float(state.joint_positions()[0]) - gait.lean_rad
    return np.array([deviation[0], deviation[1], rate[0], rate[1], phase, speed_error, pitch_error])


class ResidualCorrection:
    """``(q_ref, q, stance, context) -> q_ref'``: the residual policy in the walking loop.

    Args:
        policy: ``scaled observation (7,) -> raw increment (2,)`` [rad] (a :class:`ResidualPolicy`, or the
            learner's exploring actor during training).
        lower_rad, upper_rad: joint limits q1..q4 [rad] that the corrected reference must respect.
        config: the interface (decision period, Δq_max, scales).
        on_tick: optional ``(deviation (2,) [rad], stance, context)`` callback, called every tick before
            the decision (a per-tick hook, e.g. a log; it keeps the walker on the Python loop).
    """

    def __init__(
        self,
        policy: Callable[[np.ndarray], np.ndarray],
        lower_rad: np.ndarray,
        upper_rad: np.ndarray,
        config: ResidualConfig | None = None,
        on_tick: Callable[[np.ndarray, int, object], None] | None = None,
    ) -> None:
        self.policy = policy
        self.lower_rad = np.asarray(lower_rad, dtype=float)
        self.upper_rad = np.asarray(upper_rad, dtype=float)
        self.config = config or ResidualConfig()
        self.on_tick = on_tick
        self._scale = np.asarray(self.config.obs_scale, dtype=float)
        self._dq_max = np.asarray(self.config.dq_max_rad, dtype=float)
        self.reset()

    def reset(self) -> None:
        self._ticks = 0
        self._stance: int | None = None
        self.raw_increment_rad = np.zeros(2)
        self.last_increment_rad = np.zeros(2)
        #: ``((t_s, step_index, stance), observation)`` of the decision tick the compiled walker stopped at
        #: (it computes the observation there), or None.
        self.compiled_observation: tuple | None = None

    def decision_due(self, stance: int) -> bool:
        """Whether the next foothold tick with ``stance`` starts a new decision: every
        ``decision_period_ticks`` ticks, and at once when the swing leg changes (the held action
        belonged to the other leg)."""
        return stance != self._stance or self._ticks % self.config.decision_period_ticks == 0

    def observation(self, q_ref: np.ndarray, q: np.ndarray, stance: int, context) -> np.ndarray:
        """The scaled observation the policy sees at this tick (:func:`residual_observation` divided by
        ``obs_scale``)."""
        return residual_observation(q_ref, q, stance, context, self.config.max_phase) / self._scale

    def __call__(self, q_ref: np.ndarray, q: np.ndarray, stance: int, context) -> np.ndarray:
        idx = list(LEG_JOINTS[1 - stance])
        ref = q_ref[idx]
        deviation = q[idx] - ref
        if self.on_tick is not None:
            self.on_tick(deviation, stance, context)
        if self.decision_due(stance):
            self._ticks = 0
            self._stance = stance
            observation = self.observation(q_ref, q, stance, context)
            self.raw_increment_rad = np.asarray(self.policy(observation), dtype=float)
        self._ticks += 1
        low = self.lower_rad[idx] - ref + deviation
        high = self.upper_rad[idx] - ref + deviation
        increment = constrain_increment_np(deviation, self.raw_increment_rad, self._dq_max, low, high)
        self.last_increment_rad = increment
        out = np.array(q_ref, dtype=float)
        out[idx] = ref + increment
        return out


class ExternalDecisions:
    """A residual policy whose decisions come from outside the walking loop (the actions of a TorchRL
    environment, :mod:`crane_rl.closed_loop.residual_env`): :meth:`set` gives the observation handed out
    and the action
    chosen for it; the call at the decision tick returns that action, once.

    The walker's compiled form hands every decision tick of such a policy to Python and runs the held
    ticks compiled.
    """

    def __init__(self) -> None:
        self.observation: np.ndarray | None = None
        self.action: np.ndarray | None = None

    def set(self, observation: np.ndarray, action: np.ndarray) -> None:
        self.observation, self.action = observation, np.asarray(action, dtype=float)

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        # The compiled walker computes the observation it hands out; the Python tick may compute it again,
        # equal to rounding.
        if self.action is None or not np.allclose(observation, self.observation, rtol=0.0, atol=1e-9):
            raise RuntimeError("the residual was asked for a decision whose observation was not handed out")
        action, self.action = self.action, None
        return action


class ResidualPolicy:
    """A trained residual actor as a numpy function ``scaled observation -> raw increment`` [rad].

    Attributes:
        config: the interface it was trained with.
        metadata: training settings and counters stored with it.
    """

    def __init__(self, mlp: Corrector, config: ResidualConfig, metadata: dict | None = None) -> None:
        self._mlp = mlp
        self.config = config
        self.metadata = metadata or {}

    def __call__(self, scaled_observation: np.ndarray) -> np.ndarray:
        # Corrector.raw divides by its obs_scale (ones here: the observation arrives scaled).
        return self._mlp.raw(scaled_observation)


def load_residual_policy(path: str | os.PathLike | None = None) -> ResidualPolicy:
    """Load a residual ``policy.pt`` (written by
    :func:`crane_rl.closed_loop.residual_training.train_residual`).

    Args:
        path: the file; None for the shipped default.

    Raises:
        CheckpointError: missing, corrupt, foreign, an offline corrector, malformed weights
            (:func:`crane_rl.learning.corrector.checked_actor`) or settings out of range; the message names
            the file.
    """
    path = DEFAULT_RESIDUAL_POLICY if path is None else Path(path)
    payload = load_checked(path, POLICY_FORMAT)
    if payload.get("kind") != RESIDUAL_KIND:
        raise CheckpointError(
            f"{path}: is an offline deviation corrector, not a closed-loop residual policy "
            "(use it with --controller hfcddpg; train a residual with `crane train-residual`)"
        )
    try:
        config = ResidualConfig.from_dict(payload["residual_config"])
        train_config = payload.get("train_config")
        hidden = train_config.get("hidden") if isinstance(train_config, dict) else None
        n_obs = len(OBSERVATION_NAMES)
        weights, obs_scale, dq_max = checked_actor(payload["actor_state_dict"], n_obs, hidden)
        if not np.array_equal(obs_scale, np.ones(n_obs)):  # the policy sees the observation scaled
            raise ValueError(
                f"the network's obs_scale must be ones (residual_config scales the observation), got "
                f"{obs_scale.tolist()}"
            )
        if not np.allclose(dq_max, config.dq_max_rad, rtol=1e-6, atol=0.0):
            raise ValueError("the network's Δq_max does not match its residual_config")
        decisions = payload.get("decisions")
        if decisions is not None and not (isinstance(decisions, int) and decisions >= 0):
            raise ValueError(f"decisions must be an integer >= 0, got {decisions!r}")
    except (KeyError, ValueError, TypeError, AttributeError, IndexError) as err:
        raise CheckpointError(f"{path}: residual policy file is incomplete or malformed: {err}") from err
    ones = np.ones(len(OBSERVATION_NAMES))
    # The config's float64 Δq_max (the network stores it in float32): the raw output is then <= Δq_max.
    dq_max = np.asarray(config.dq_max_rad, dtype=float)
    mlp = Corrector(weights, ones, dq_max, -np.inf * np.ones(2), np.inf * np.ones(2))
    meta = {k: v for k, v in payload.items() if k not in ("actor_state_dict", "format", "version")}
    return ResidualPolicy(mlp, config, meta)


__all__ = [
    "DEFAULT_RESIDUAL_POLICY",
    "ExternalDecisions",
    "OBSERVATION_NAMES",
    "RESIDUAL_KIND",
    "ResidualConfig",
    "ResidualCorrection",
    "ResidualPolicy",
    "load_residual_policy",
    "residual_observation",
]
