"""A trained CDDPG actor as a pure numpy function for the 1 kHz walking loop.

>>> corrector = load_corrector("runs/cddpg/policy.pt")          # doctest: +SKIP
>>> increment = corrector(np.array([0.12, -0.05]))              # doctest: +SKIP  # (2,) [rad]

``corrector(deviation)`` maps the swing leg's (hip, knee) joint-angle deviation [rad] (actual minus
reference, code convention) to a joint-angle increment [rad], shape (2,), behind the same constraint
layer as in training (eq. 16–17): ``|increment| <= Δq_max`` and ``low <= deviation + increment <= high``.
The bounds default to the training box stored in ``policy.pt``; in the walking loop pass the box the
joint limits allow around the current reference, ``low = q_min − q_r`` and ``high = q_max − q_r``
(:func:`crane_rl.learning.deviation_env.deviation_bounds_from_joint_limits`), per call.

Loading is weights-only (``torch.load(weights_only=True)``; a corrupt or foreign file raises
:class:`~crane_rl.learning.checkpoint.CheckpointError`). After loading, torch is not used: the MLP is
evaluated
with numpy float64 matmuls, a few microseconds per call.
"""

from __future__ import annotations

import os

import numpy as np

from crane_rl.learning.checkpoint import POLICY_FORMAT, CheckpointError, load_checked
from crane_rl.learning.constraint_layer import constrain_increment_np
from crane_rl.learning.deviation_env import DeviationEnvConfig


class Corrector:
    """``increment [rad] = corrector(deviation [rad], low=None, high=None)`` (see module docstring).

    Attributes:
        weights: per-layer ``(W, b)`` numpy arrays, ReLU between layers, tanh at the end.
        obs_scale: input scale [rad], (2,).
        dq_max: largest increment Δq_max [rad], (2,).
        low: default lower deviation bound [rad], (2,).
        high: default upper deviation bound [rad], (2,).
        metadata: method, state, seed, env_step and env config of the training run.
    """

    def __init__(self, weights, obs_scale, dq_max, low, high, metadata: dict | None = None) -> None:
        self.weights = [(np.asarray(w, dtype=float), np.asarray(b, dtype=float)) for w, b in weights]
        self.obs_scale = np.asarray(obs_scale, dtype=float)
        self.dq_max = np.asarray(dq_max, dtype=float)
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        self.metadata = metadata or {}

    def raw(self, deviation: np.ndarray) -> np.ndarray:
        """Actor output before the constraint layer [rad]."""
        x = np.asarray(deviation, dtype=float) / self.obs_scale
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(self.weights):
            x = w @ x + b if x.ndim == 1 else x @ w.T + b
            if k < last:
                x = np.maximum(x, 0.0)
        return self.dq_max * np.tanh(x)

    def __call__(
        self, deviation: np.ndarray, low: np.ndarray | None = None, high: np.ndarray | None = None
    ) -> np.ndarray:
        """Constrained increment [rad] for a (2,) (or (B, 2)) deviation [rad]."""
        s = np.asarray(deviation, dtype=float)
        return constrain_increment_np(
            s, self.raw(s), self.dq_max, self.low if low is None else low, self.high if high is None else high
        )


def mlp_weights(state_dict: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(W, b)`` float64 arrays of the ``mlp.<i>`` linear layers of an actor's state dict, in order."""
    names = sorted(
        {k.rsplit(".", 1)[0] for k in state_dict if k.startswith("mlp.") and k.endswith(".weight")},
        key=lambda n: int(n.split(".")[-1]),
    )
    return [
        (state_dict[f"{n}.weight"].double().numpy(), state_dict[f"{n}.bias"].double().numpy()) for n in names
    ]


def load_corrector(path: str | os.PathLike) -> Corrector:
    """Load ``policy.pt`` (written by :func:`crane_rl.learning.training.train`) as a numpy :class:`Corrector`.

    Raises:
        CheckpointError: the file is missing, corrupt, foreign, or its weights do not form the actor.
    """
    payload = load_checked(path, POLICY_FORMAT)
    if payload.get("kind") == "closed-loop-residual":  # crane_rl.walking.residual.RESIDUAL_KIND
        raise CheckpointError(
            f"{path}: is a closed-loop residual policy, not an offline deviation corrector "
            "(use it with --controller hfcddpg-cl)"
        )
    try:
        sd = payload["actor_state_dict"]
        cfg = DeviationEnvConfig.from_dict(payload["env_config"])
        weights = mlp_weights(sd)
        if not weights or weights[0][0].shape[1] != 2 or weights[-1][0].shape[0] != 2:
            raise ValueError("the network does not map 2 inputs to 2 outputs")
        obs_scale = sd["obs_scale"].double().numpy()
        dq_max = sd["dq_max"].double().numpy()
    except (KeyError, ValueError, TypeError, AttributeError, IndexError) as err:
        raise CheckpointError(f"{path}: policy file is incomplete or malformed: {err}") from err
    low, high = cfg.bounds()
    meta = {k: payload.get(k) for k in ("method", "state", "seed", "env_step")} | {
        "env_config": cfg.to_dict()
    }
    return Corrector(weights, obs_scale, dq_max, low, high, meta)
