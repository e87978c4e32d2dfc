"""HFCDDPG: the trained CDDPG deviation corrector plugged into the HF walking loop (paper Fig. 2, §3.3).

The paper trains one corrector per quadrant of the swing leg's (hip, knee) deviation (its four training
states) offline, then combines them with the HF controller. Here:

* :class:`QuadrantCorrector` picks, at each control tick, the corrector trained on the quadrant of the
  current deviation ``d = q - q_r`` [rad] (actual minus reference, the training convention);
* :class:`SwingLegCorrection` turns its increment ``Δ = corrector(d)`` — the step that moves the deviation
  toward 0 in the training task, ``d' = d + Δ`` — into a corrected swing-leg reference
  ``q_r' = q_r + Δ``, which HF then tracks. A joint lagging behind its reference (``d < 0``) gets its
  reference pushed further ahead (``Δ > 0``). The same constraint layer as in training (eq. 16-17) bounds
  ``|Δ| <= Δq_max`` and keeps ``q_r'`` inside the joint limits: the layer's box on ``d + Δ`` is
  ``[q_min - q_r + d, q_max - q_r + d]``.

The default correctors ship with the package (``crane_rl/data/corrector_state{1..4}.pt``, CDDPG, 5000 env
steps, seed 0, |e_max| = (0.045, 0.123) rad measured as the largest swing-leg deviations of HF walking on
stairs 0.03 m, stones 0.2/0.4 m and flat ground with the walker of that time: 0.7 m/s, the pinned stance
foot; ``python -m crane_rl.walking.hfcddpg`` prints today's walker's, which the tests hold inside that
range under the pinned model); ``crane walk --controller hfcddpg --policy PATH`` takes a ``policy.pt``
(used for every quadrant) or a folder holding ``state1..4/policy.pt`` instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from crane_dynamics.gait import LEG_JOINTS
from crane_rl.learning.checkpoint import CheckpointError
from crane_rl.learning.corrector import Corrector, load_corrector
from crane_rl.learning.deviation_env import QUADRANT_SIGNS

DATA_DIR = Path(__file__).resolve().parent.parent / "data"


def quadrant_of(deviation: np.ndarray) -> int:
    """Training state 1..4 of a (hip, knee) deviation (a zero component counts as positive)."""
    signs = (1.0 if deviation[0] >= 0 else -1.0, 1.0 if deviation[1] >= 0 else -1.0)
    for state, quadrant in QUADRANT_SIGNS.items():
        if quadrant == signs:
            return state
    raise AssertionError("unreachable")  # pragma: no cover


class QuadrantCorrector:
    """One corrector per quadrant of the deviation (the paper's four training states)."""

    def __init__(self, correctors: Mapping[int, Corrector]) -> None:
        missing = sorted(set(QUADRANT_SIGNS) - set(correctors))
        if missing:
            raise ValueError(f"need a corrector for every training state 1..4; missing {missing}")
        self.correctors = dict(correctors)

    def __call__(self, deviation: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return self.correctors[quadrant_of(deviation)](deviation, low, high)


def load_quadrant_corrector(path: str | Path | None = None) -> QuadrantCorrector:
    """Load the four correctors.

    Args:
        path: None for the shipped defaults; a ``policy.pt`` (used for all quadrants); or a folder with
            ``state1/policy.pt`` .. ``state4/policy.pt`` (the layout of ``crane train --out DIR/stateK``)
            or ``corrector_state1.pt`` .. ``corrector_state4.pt``.

    Raises:
        CheckpointError: a file is missing, corrupt or foreign.
    """
    if path is not None and Path(path).is_file():
        corrector = load_corrector(path)
        return QuadrantCorrector({s: corrector for s in QUADRANT_SIGNS})
    folder = DATA_DIR if path is None else Path(path)
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: no such policy file or folder")
    correctors = {}
    for state in QUADRANT_SIGNS:
        for candidate in (folder / f"state{state}" / "policy.pt", folder / f"corrector_state{state}.pt"):
            if candidate.is_file():
                correctors[state] = load_corrector(candidate)
                break
        else:
            raise CheckpointError(
                f"{folder}: no corrector for training state {state} (expected state{state}/policy.pt or "
                f"corrector_state{state}.pt)"
            )
    return QuadrantCorrector(correctors)


class SwingLegCorrection:
    """``(q_ref, q, stance) -> q_ref'``: the corrected swing-leg reference (see module docstring).

    Args:
        corrector: ``(deviation, low, high) -> increment`` [rad], e.g. a :class:`QuadrantCorrector`.
        lower_rad, upper_rad: joint limits q1..q4 [rad] that the corrected reference must respect.
    """

    def __init__(self, corrector, lower_rad: np.ndarray, upper_rad: np.ndarray) -> None:
        self.corrector = corrector
        self.lower_rad = np.asarray(lower_rad, dtype=float)
        self.upper_rad = np.asarray(upper_rad, dtype=float)
        self.last_increment_rad = np.zeros(2)

    def __call__(self, q_ref: np.ndarray, q: np.ndarray, stance: int, context=None) -> np.ndarray:
        idx = list(LEG_JOINTS[1 - stance])
        ref = q_ref[idx]
        deviation = q[idx] - ref
        low = self.lower_rad[idx] - ref + deviation
        high = self.upper_rad[idx] - ref + deviation
        increment = self.corrector(deviation, low, high)
        self.last_increment_rad = increment
        out = np.array(q_ref, dtype=float)
        out[idx] = ref + increment
        return out


#: HF walks whose largest swing-leg deviations set the shipped correctors' |e_max| (module docstring).
E_MAX_CELLS: tuple[tuple[str, dict], ...] = (
    ("stairs", {"height_m": 0.03}),
    ("stones", {"step_length_m": 0.2}),
    ("stones", {"step_length_m": 0.4}),
    ("flat", {}),
)


def swing_leg_deviations(reference_log: Mapping[str, np.ndarray]) -> np.ndarray:
    """The swing leg's (hip, knee) deviation ``d = q − q_r`` [rad] at every foothold-step control tick of
    a walk, shape (M, 2), from :meth:`crane_rl.walking.walker.FootholdGait.reference_log` (start-up
    ticks, whose
    phase is NaN, are left out)."""
    foothold = np.isfinite(reference_log["phase"])
    stance = reference_log["stance"][foothold]
    q, q_ref = reference_log["q"][foothold], reference_log["q_ref"][foothold]
    rows = np.arange(q.shape[0])
    out = np.empty((q.shape[0], 2))
    for k in range(2):  # hip, knee of the swing leg (the leg that is not the stance leg)
        cols = np.array([LEG_JOINTS[1 - int(s)][k] for s in stance], dtype=int)
        out[:, k] = q[rows, cols] - q_ref[rows, cols]
    return out


def measure_e_max(steps: int = 20, seed: int = 0) -> dict:
    """|e_max| [rad] as the shipped correctors were trained with: the largest |d| of the swing hip and knee
    over HF walks of :data:`E_MAX_CELLS` with the default walker. Returns per-cell maxima, terminations and
    the overall maximum (``"e_max_rad"``)."""
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    cells = []
    for terrain, params in E_MAX_CELLS:
        run = simulate_walk(WalkSpec(terrain=terrain, steps=steps, controller="hf", seed=seed, **params))
        d = swing_leg_deviations(run.controller.reference_log())
        cells.append(
            {
                "terrain": terrain,
                **params,
                "termination": run.metrics["termination"],
                "steps": run.metrics["steps"],
                "max_abs_rad": np.abs(d).max(axis=0).tolist(),
            }
        )
    overall = np.max([c["max_abs_rad"] for c in cells], axis=0)
    return {"cells": cells, "e_max_rad": [float(v) for v in overall]}


if __name__ == "__main__":
    result = measure_e_max()
    for c in result["cells"]:
        hip, knee = c["max_abs_rad"]
        print(
            f"{c['terrain']:7s} {c.get('height_m') or c.get('step_length_m') or '':<5} "
            f"{c['termination']:15s} steps {c['steps']:2d}  max |d| hip {hip:.3f} knee {knee:.3f} rad"
        )
    print("e_max [rad] (hip, knee):", ", ".join(f"{v:.3f}" for v in result["e_max_rad"]))
