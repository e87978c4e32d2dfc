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
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from crane_rl.learning.checkpoint import POLICY_FORMAT, CheckpointError, load_checked
from crane_rl.learning.constraint_layer import constrain_increment_np
from crane_rl.learning.deviation_env import QUADRANT_SIGNS, DeviationEnvConfig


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


def pack_networks(networks):
    """The packed form :func:`crane_rl.learning.kernels.mlp.mlp_raw` evaluates: ``(weights, layout,
    obs_scale, dq_max)`` of ``networks`` (each a :class:`Corrector` with two outputs, or None for an empty
    slot), or None when one does not fit (not exactly a ``Corrector``, more inputs, layers or units than
    the kernel holds, inconsistent shapes)."""
    from crane_rl.learning.kernels.mlp import MAX_INPUTS, MAX_LAYERS, MAX_WIDTH

    n = max(len(networks), 1)
    flat: list[np.ndarray] = []
    offset = 0
    layout = np.zeros((n, MAX_LAYERS, 4), dtype=np.int64)
    scale = np.ones((n, MAX_INPUTS))
    dq_max = np.zeros((n, 2))
    for i, net in enumerate(networks):
        if net is None:
            continue
        if type(net) is not Corrector or not 1 <= len(net.weights) <= MAX_LAYERS:
            return None
        width = net.weights[0][0].shape[-1]
        if width > MAX_INPUTS:
            return None
        for k, (w, b) in enumerate(net.weights):
            if w.ndim != 2 or w.shape[1] != width or w.shape[0] > MAX_WIDTH or b.shape != (w.shape[0],):
                return None
            layout[i, k] = (w.shape[0], w.shape[1], offset, offset + w.size)
            flat += [w.ravel(), b]
            offset += w.size + b.size
            width = w.shape[0]
        if width != 2:
            return None
        n_in = layout[i, 0, 1]
        scale[i, :n_in] = np.broadcast_to(np.asarray(net.obs_scale, dtype=float), (n_in,))
        dq_max[i] = np.broadcast_to(np.asarray(net.dq_max, dtype=float), (2,))
    weights = np.concatenate(flat) if flat else np.zeros(1)
    return np.ascontiguousarray(weights, dtype=float), layout, scale, dq_max


def mlp_weights(state_dict: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(W, b)`` float64 arrays of the ``mlp.<i>`` linear layers of an actor's state dict, in order."""
    names = sorted(
        {k.rsplit(".", 1)[0] for k in state_dict if k.startswith("mlp.") and k.endswith(".weight")},
        key=lambda n: int(n.split(".")[-1]),
    )
    return [
        (state_dict[f"{n}.weight"].double().numpy(), state_dict[f"{n}.bias"].double().numpy()) for n in names
    ]


def checked_actor(
    state_dict: Any, n_inputs: int, hidden: Any = None
) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray, np.ndarray]:
    """The actor of a policy file (:class:`~crane_rl.learning.agents.DeviationActorNet`'s state dict) as
    ``(weights, obs_scale, dq_max)``, float64, once every tensor is what the network declares.

    Checked: only ``obs_scale``, ``dq_max`` and ``mlp.<i>.weight`` / ``.bias`` tensors, floating point
    and finite; ``obs_scale`` of ``n_inputs`` positive scales, ``dq_max`` of 2 positive limits; each layer
    a 2-D weight and a bias of its output size, chained (a layer's inputs are the previous one's outputs)
    from ``n_inputs`` inputs to 2 outputs, the hidden widths those of ``hidden`` when the file states
    them. A file that passes walks the same on the compiled and the reference backend (the compiled MLP
    reads the sizes the weights give).

    Raises:
        ValueError: naming the tensor and what is wrong with it.
    """
    if not isinstance(state_dict, Mapping):
        raise ValueError(f"actor_state_dict must be a dict of tensors, got {type(state_dict).__name__}")
    layers: dict[int, dict[str, torch.Tensor]] = {}
    for key, tensor in state_dict.items():
        if not isinstance(tensor, torch.Tensor) or not tensor.is_floating_point():
            raise ValueError(f"actor_state_dict[{key!r}] must be a floating-point tensor")
        if not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"actor_state_dict[{key!r}] holds NaN or infinite values")
        if key in ("obs_scale", "dq_max"):
            continue
        parts = str(key).split(".")
        layer_key = len(parts) == 3 and parts[0] == "mlp" and parts[1].isdigit()
        if not layer_key or parts[2] not in ("weight", "bias"):
            raise ValueError(f"actor_state_dict holds {key!r}, not a tensor of the actor network")
        layers.setdefault(int(parts[1]), {})[parts[2]] = tensor
    for key, size in (("obs_scale", n_inputs), ("dq_max", 2)):
        if key not in state_dict:
            raise ValueError(f"actor_state_dict has no {key!r}")
        tensor = state_dict[key]
        if tuple(tensor.shape) != (size,):
            raise ValueError(f"actor_state_dict[{key!r}] has shape {tuple(tensor.shape)}, expected ({size},)")
        if not bool((tensor > 0).all()):
            raise ValueError(f"actor_state_dict[{key!r}] must be positive, got {tensor.tolist()}")
    if not layers:
        raise ValueError("actor_state_dict has no mlp layers")
    weights = []
    width = n_inputs
    for index in sorted(layers):
        layer = layers[index]
        missing = [part for part in ("weight", "bias") if part not in layer]
        if missing:
            raise ValueError(f"layer mlp.{index} has no {' or '.join(missing)}")
        w, b = layer["weight"], layer["bias"]
        if w.ndim != 2 or w.shape[1] != width:
            raise ValueError(f"mlp.{index}.weight has shape {tuple(w.shape)}, expected (outputs, {width})")
        if tuple(b.shape) != (w.shape[0],):
            raise ValueError(f"mlp.{index}.bias has shape {tuple(b.shape)}, expected ({w.shape[0]},)")
        weights.append((w.double().numpy(), b.double().numpy()))
        width = w.shape[0]
    if width != 2:
        raise ValueError(f"the network has {width} outputs, expected 2 (hip, knee)")
    widths = [w.shape[0] for w, _ in weights[:-1]]
    if hidden is not None and list(hidden) != widths:
        raise ValueError(f"the network's hidden widths {widths} are not the {list(hidden)} the file states")
    obs_scale = state_dict["obs_scale"].double().numpy()
    dq_max = state_dict["dq_max"].double().numpy()
    return weights, obs_scale, dq_max


def load_corrector(path: str | os.PathLike) -> Corrector:
    """Load ``policy.pt`` (written by :func:`crane_rl.learning.training.train`) as a numpy :class:`Corrector`.

    Raises:
        CheckpointError: the file is missing, corrupt, foreign, or its weights do not form the actor
            (:func:`checked_actor`), or its settings are out of range; the message names the file.
    """
    payload = load_checked(path, POLICY_FORMAT)
    if payload.get("kind") == "closed-loop-residual":  # crane_rl.walking.residual.RESIDUAL_KIND
        raise CheckpointError(
            f"{path}: is a closed-loop residual policy, not an offline deviation corrector "
            "(use it with --controller hfcddpg-cl)"
        )
    try:
        cfg = DeviationEnvConfig.from_dict(payload["env_config"])
        weights, obs_scale, dq_max = checked_actor(payload["actor_state_dict"], 2, payload.get("hidden"))
        if not np.allclose(dq_max, cfg.dq_max_rad, rtol=1e-6, atol=0.0):
            raise ValueError(
                f"the network's Δq_max {dq_max.tolist()} is not its env_config's {list(cfg.dq_max_rad)}"
            )
        state = payload.get("state")
        if state is not None and state not in QUADRANT_SIGNS:
            raise ValueError(f"state must be 1, 2, 3 or 4, got {state!r}")
        env_step = payload.get("env_step")
        if env_step is not None and not (isinstance(env_step, int) and env_step >= 0):
            raise ValueError(f"env_step must be an integer >= 0, got {env_step!r}")
    except (KeyError, ValueError, TypeError, AttributeError, IndexError) as err:
        raise CheckpointError(f"{path}: policy file is incomplete or malformed: {err}") from err
    low, high = cfg.bounds()
    meta = {k: payload.get(k) for k in ("method", "state", "seed", "env_step")} | {
        "env_config": cfg.to_dict()
    }
    return Corrector(weights, obs_scale, dq_max, low, high, meta)
