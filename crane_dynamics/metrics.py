"""Walking metrics computed from a :class:`~crane_dynamics.simulator.SimResult`."""

from __future__ import annotations

import numpy as np

from crane_dynamics.simulator import SimResult


def joint_limit_violation_rad(q_joints: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest excursion [rad] of any joint outside ``[lower, upper]`` over the samples (0 if none)."""
    below = np.max(lower - q_joints, initial=0.0)
    above = np.max(q_joints - upper, initial=0.0)
    return float(max(below, above, 0.0))


def step_table(result: SimResult) -> dict[str, np.ndarray]:
    """Per-step quantities: touchdown times [s], foot x [m], step lengths [m], periods [s]."""
    t = np.array([imp.t_s for imp in result.impacts])
    x = np.array([imp.foot_xz[0] for imp in result.impacts])
    return {
        "touchdown_t_s": t,
        "foot_x_m": x,
        "step_length_m": np.diff(x) if x.size > 1 else np.zeros(0),
        "period_s": np.diff(t) if t.size > 1 else np.zeros(0),
    }


def step_to_step_convergence(result: SimResult) -> np.ndarray:
    """Norm of the change of the post-impact pinned state between consecutive steps.

    A periodic gait is a fixed point of the step-to-step (Poincare) map: this sequence goes to 0.
    The state compared is ``(qp, vp)`` right after each impact (legs relabelled, so comparable).
    """
    idx = result.impact_index
    if idx.size < 2:
        return np.zeros(0)
    post = np.hstack([result.qp[idx], result.vp[idx]])
    return np.linalg.norm(np.diff(post, axis=0), axis=1)


def walk_metrics(result: SimResult, requested_steps: int | None = None) -> dict:
    """The metrics of ``metrics.json`` (simulator issue fields).

    Keys: ``success``, ``fell``, ``termination``, ``steps``, ``distance_m``, ``mean_speed_mps``,
    ``impacts``, ``invalid_impacts``, ``max_joint_limit_violation_rad``, ``sim_time_s``, ``wall_time_s``,
    ``realtime_factor``, ``step_length_m`` / ``period_s`` (mean, std, last), ``convergence``, ``events``.
    """
    q, _ = result.floating()
    params = result.crane.params
    sim_time = float(result.t[-1] - result.t[0]) if result.t.size else 0.0
    distance = float(q[-1, 0] - q[0, 0])
    steps = step_table(result)
    conv = step_to_step_convergence(result)
    lengths, periods = steps["step_length_m"], steps["period_s"]
    tail = slice(-10, None)

    def stats(arr: np.ndarray) -> dict:
        if arr.size == 0:
            return {"mean": None, "std": None, "last": None, "last10_mean": None, "last10_std": None}
        return {
            "mean": float(arr.mean()),
            "std": float(arr.std()),
            "last": float(arr[-1]),
            "last10_mean": float(arr[tail].mean()),
            "last10_std": float(arr[tail].std()),
        }

    success = result.termination == "steps_done" and (
        requested_steps is None or result.steps >= requested_steps
    )
    return {
        "success": bool(success),
        "fell": bool(result.fell),
        "termination": result.termination,
        "steps": int(result.steps),
        "distance_m": distance,
        "mean_speed_mps": distance / sim_time if sim_time > 0 else 0.0,
        "impacts": len(result.impacts),
        "invalid_impacts": int(sum(not imp.result.valid for imp in result.impacts)),
        "max_joint_limit_violation_rad": joint_limit_violation_rad(
            q[:, 3:], params.lower_limits_rad, params.upper_limits_rad
        ),
        "peak_torque_nm": np.abs(result.tau).max(axis=0).tolist() if result.tau.size else [0.0] * 4,
        "sim_time_s": sim_time,
        "wall_time_s": float(result.wall_time_s),
        "realtime_factor": sim_time / result.wall_time_s if result.wall_time_s > 0 else None,
        "step_length_m": stats(lengths),
        "period_s": stats(periods),
        "convergence": {
            "definition": "norm of the change of the post-impact pinned state (qp, vp) between steps",
            "per_step": conv.tolist(),
            "last": float(conv[-1]) if conv.size else None,
        },
        "events": [
            {"kind": e.kind, "t_s": e.t_s, "x_m": e.x_m, "detail": e.detail}
            for e in result.events
            if e.kind != "touchdown"
        ],
    }


def trajectory_arrays(result: SimResult) -> dict[str, np.ndarray]:
    """Arrays of ``trajectory.npz``: floating-base ``q``/``v`` [N, 7] in the URDF's PX-PZ-RY coordinates."""
    q, v = result.floating()
    return {
        "t": result.t,
        "q": q,
        "v": v,
        "tau": result.tau,
        "stance": result.stance.astype(np.int8),
        "impact_index": result.impact_index,
    }
