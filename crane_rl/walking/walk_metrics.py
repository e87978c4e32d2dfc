"""Metrics of a foothold-gait walking run, on top of
:func:`crane_dynamics.metrics.walk_metrics`.

* **Joint tracking error** ``e = q_ref − q`` [rad] per joint, sampled at every control call of the run (the
  error the joint controller saw, start-up steps included): mean and standard deviation, in degrees and in
  radians. ``same_deg`` / ``same_rad`` is the paper's SAME, the sum over the four joints of |mean error|.
  The same over the foothold steps alone, and the sum of the mean |error| there (no sign cancellation):
  :func:`foothold_step_errors` (``same_foothold_deg``, ``mae_foothold_deg``).
  For the stance hip the reference holds the torso pitch, so its error is the torso-pitch error.
* **Foothold error** per foothold step: achieved touchdown x minus planned foothold x [m] (start-up steps
  have no planned foothold and are not included; a step that never landed is not included either).
* **Misplaced fraction**: share of the landed foothold steps whose |foothold error| exceeds
  :data:`DEFAULT_FOOTHOLD_TOLERANCE_M` (the walker config's ``footholds.tolerance_m``), or that landed on a
  different support segment than the target (off the stone, on the wrong tread).
* **Impact height**: the largest |z_foot − h(x_foot)| over the impacts [m] (impacts happen on the surface).
* **Joint limits**: per joint, the number of samples outside the URDF limits and the largest excursion.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.metrics import walk_metrics
from crane_dynamics.simulator import SimResult
from crane_dynamics.terrain import Terrain

#: Default misplacement tolerance [m]: 2 cm, a quarter of the default 0.08 m stone (stated before the runs).
DEFAULT_FOOTHOLD_TOLERANCE_M = 0.02
JOINTS = ("q1", "q2", "q3", "q4")


def joint_error_stats(q_ref: np.ndarray, q: np.ndarray) -> dict:
    """Per-joint tracking error statistics of ``e = q_ref − q``.

    Args:
        q_ref: references [rad], shape (M, 4).
        q: joint angles [rad], shape (M, 4).

    Returns:
        ``{"joint_error": {q1..q4: {mean_deg, std_deg, mean_rad, std_rad}}, "same_deg", "same_rad"}``
        (None values when there are no samples).
    """
    q_ref = np.asarray(q_ref, dtype=float).reshape(-1, 4)
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    if q_ref.shape != q.shape:
        raise ValueError(f"q_ref and q must have the same shape, got {q_ref.shape} and {q.shape}")
    if q.shape[0] == 0:
        empty = {"mean_deg": None, "std_deg": None, "mean_rad": None, "std_rad": None}
        return {"joint_error": {j: dict(empty) for j in JOINTS}, "same_deg": None, "same_rad": None}
    err = q_ref - q
    mean = err.mean(axis=0)
    std = err.std(axis=0)
    table = {
        j: {
            "mean_deg": float(np.degrees(mean[i])),
            "std_deg": float(np.degrees(std[i])),
            "mean_rad": float(mean[i]),
            "std_rad": float(std[i]),
        }
        for i, j in enumerate(JOINTS)
    }
    same = float(np.abs(mean).sum())
    return {"joint_error": table, "same_deg": float(np.degrees(same)), "same_rad": same}


def foothold_metrics(
    terrain: Terrain,
    target_xz: np.ndarray,
    achieved_xz: np.ndarray,
    tolerance_m: float = DEFAULT_FOOTHOLD_TOLERANCE_M,
) -> dict:
    """Foothold errors and the misplaced fraction.

    Args:
        terrain: the ground (for "landed on the intended support").
        target_xz: planned footholds (K, 2) [m].
        achieved_xz: touchdown points (K, 2) [m], NaN rows for steps that never landed.
        tolerance_m: |error| above this counts as misplaced [m].
    """
    target = np.asarray(target_xz, dtype=float).reshape(-1, 2)
    achieved = np.asarray(achieved_xz, dtype=float).reshape(-1, 2)
    landed = np.all(np.isfinite(achieved), axis=1)
    errors = achieved[landed, 0] - target[landed, 0]
    wrong_support = np.array(
        [
            terrain.segment_index(float(a)) != terrain.segment_index(float(t))
            for a, t in zip(achieved[landed, 0], target[landed, 0], strict=True)
        ],
        dtype=bool,
    )
    misplaced = (np.abs(errors) > tolerance_m) | wrong_support
    n = int(errors.size)
    return {
        "foothold_errors_m": errors.tolist(),
        "foothold_targets_x_m": target[landed, 0].tolist(),
        "foothold_planned": int(target.shape[0]),
        "foothold_landed": n,
        "foothold_mean_abs_error_m": float(np.abs(errors).mean()) if n else None,
        "foothold_mean_error_m": float(errors.mean()) if n else None,
        "foothold_max_abs_error_m": float(np.abs(errors).max()) if n else None,
        "misplaced_fraction": float(misplaced.mean()) if n else None,
        "misplaced_steps": int(misplaced.sum()),
        "off_support_steps": int(wrong_support.sum()),
        "misplaced_definition": (
            f"|achieved x - target x| > {tolerance_m} m, or the touchdown is on another support segment "
            "(off the stone / another tread) than the target"
        ),
        "foothold_tolerance_m": float(tolerance_m),
    }


def impact_height_error_m(result: SimResult, terrain: Terrain) -> float:
    """Largest |z − h(x)| [m] of the touchdown points (0 with no impacts)."""
    errs = [abs(float(imp.foot_xz[1]) - terrain.height(float(imp.foot_xz[0]))) for imp in result.impacts]
    return float(max(errs, default=0.0))


def joint_limit_report(result: SimResult) -> dict:
    """Per joint: samples outside the URDF limits and the largest excursion [rad]."""
    q, _ = result.floating()
    joints = q[:, 3:]
    params = result.crane.params
    lower, upper = np.asarray(params.lower_limits_rad), np.asarray(params.upper_limits_rad)
    below = np.maximum(lower - joints, 0.0)
    above = np.maximum(joints - upper, 0.0)
    excursion = np.maximum(below, above)
    return {
        j: {
            "samples_outside": int(np.count_nonzero(excursion[:, i] > 0.0)),
            "max_excursion_rad": float(excursion[:, i].max(initial=0.0)),
            "lower_rad": float(lower[i]),
            "upper_rad": float(upper[i]),
        }
        for i, j in enumerate(JOINTS)
    }


def foothold_step_errors(reference_log: dict[str, np.ndarray]) -> dict:
    """The tracking error over the foothold steps alone (the ticks whose swing phase is defined: where
    the foothold chain, and any correction of it, acts; the start-up steps are left out).

    ``same_foothold_deg`` is SAME over those ticks (Σ_j |mean e_j|, whose signed means can cancel between
    parts of a run), ``mae_foothold_deg`` the sum over joints of the mean |e_j| (no cancellation) [deg];
    None without a foothold tick.
    """
    foothold = np.isfinite(np.asarray(reference_log["phase"], dtype=float))
    if not foothold.any():
        return {"same_foothold_deg": None, "mae_foothold_deg": None}
    e = np.degrees(np.asarray(reference_log["q_ref"])[foothold] - np.asarray(reference_log["q"])[foothold])
    return {
        "same_foothold_deg": float(np.abs(e.mean(axis=0)).sum()),
        "mae_foothold_deg": float(np.abs(e).mean(axis=0).sum()),
    }


def foothold_walk_metrics(
    result: SimResult,
    terrain: Terrain,
    reference_log: dict[str, np.ndarray] | None,
    footholds: dict[str, np.ndarray] | None,
    requested_steps: int | None = None,
    tolerance_m: float = DEFAULT_FOOTHOLD_TOLERANCE_M,
) -> dict:
    """All metrics of ``metrics.json``: the simulator's fields plus tracking, foothold and limit metrics.

    Args:
        result: the rollout.
        terrain: its terrain.
        reference_log: the walker's :meth:`~crane_rl.walking.walker.FootholdGait.reference_log` (None: no
            tracking metrics).
        footholds: the walker's :meth:`~crane_rl.walking.walker.FootholdGait.foothold_table` (None: none).
        requested_steps: steps asked for (for ``success``).
        tolerance_m: misplacement tolerance [m].
    """
    metrics = walk_metrics(result, requested_steps)
    if reference_log is not None:
        metrics.update(joint_error_stats(reference_log["q_ref"], reference_log["q"]))
        metrics["joint_error_definition"] = (
            "e = q_ref - q at every control call of the run (start-up steps included); mean and std per "
            "joint; SAME = sum over joints of |mean error|"
        )
        metrics.update(foothold_step_errors(reference_log))
    if footholds is not None:
        metrics.update(
            foothold_metrics(terrain, footholds["target_xz"], footholds["achieved_xz"], tolerance_m)
        )
        # Per foothold step, for diagnosing a gait that speeds up or stalls (null: never landed).
        metrics["foothold_step_speed_mps"] = [
            None if not np.isfinite(v) else float(v) for v in footholds.get("speed_mps", [])
        ]
        metrics["foothold_step_lean_rad"] = [float(v) for v in footholds.get("lean_rad", [])]
    metrics["impact_height_error_max_m"] = impact_height_error_m(result, terrain)
    metrics["joint_limit_violations"] = joint_limit_report(result)
    return metrics


__all__ = [
    "DEFAULT_FOOTHOLD_TOLERANCE_M",
    "foothold_metrics",
    "foothold_step_errors",
    "foothold_walk_metrics",
    "impact_height_error_m",
    "joint_error_stats",
    "joint_limit_report",
]
