"""The state transitions of a trained deviation corrector: what the paper's Fig. 8–9 plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crane_rl.learning.corrector import load_corrector
from crane_rl.learning.deviation_env import QUADRANT_SIGNS, DeviationEnvConfig


def state_transitions(policy_path: str | Path, method: str, steps: int | None = None) -> dict:
    """The (hip, knee) deviation a trained policy drives from its training state's corner (the largest
    initial deviation, ``sign · e_max``) over one episode [rad], as in training: CDDPG's increment passes
    its constraint layer; DDPG's actor output is only saturated (eq. 16), and a step that would leave the
    deviation box is a violation (the environment clips the state to the box).

    Args:
        policy_path: an exported ``policy.pt`` (:func:`crane_rl.learning.corrector.load_corrector`).
        method: ``"cddpg"`` or ``"ddpg"``.
        steps: steps to roll out (None: the training episode's ``max_steps``).

    Returns:
        ``{"states": (steps + 1, 2) [rad], "violations": (steps,) bool, "low", "high": (2,) [rad]}``.
    """
    corrector = load_corrector(policy_path)
    cfg = DeviationEnvConfig.from_dict(corrector.metadata["env_config"])
    low, high = cfg.bounds()
    sign = np.array(QUADRANT_SIGNS[int(corrector.metadata["state"] or 1)])
    s = np.clip(sign * np.asarray(cfg.e_max_rad, dtype=float), low, high)
    out, violations = [s.copy()], []
    for _ in range(steps or cfg.max_steps):
        if method == "cddpg":
            increment = corrector(s)
        else:
            increment = corrector.raw(s)  # the actor's output, dq_max tanh(.): saturated, not constrained
        proposed = s + increment
        tol = cfg.violation_tol_rad
        violations.append(bool(np.any((proposed < low - tol) | (proposed > high + tol))))
        s = np.clip(proposed, low, high)
        out.append(s.copy())
    return {"states": np.asarray(out), "violations": np.asarray(violations), "low": low, "high": high}


def grid_transitions(runs, method: str, training_dir: str | Path) -> dict[tuple[int, int], dict]:
    """:func:`state_transitions` of every ``method`` run of a training grid whose
    ``{method}_s{state}_seed{seed}/policy.pt`` is in ``training_dir``, keyed by ``(state, seed)``."""
    out = {}
    for r in runs:
        summary = r["summary"]
        if summary["method"] != method:
            continue
        state, seed = int(summary["state"]), int(summary["seed"])
        policy = Path(training_dir) / f"{method}_s{state}_seed{seed}" / "policy.pt"
        if policy.is_file():
            out[(state, seed)] = state_transitions(policy, method)
    return out


__all__ = ["grid_transitions", "state_transitions"]
