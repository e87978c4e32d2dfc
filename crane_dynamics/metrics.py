"""Walking metrics computed from a :class:`~crane_dynamics.simulator.SimResult`."""

from __future__ import annotations

import numpy as np

from crane_dynamics.events import reason_text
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


#: A torque reversal: a joint's torque change over one control period reverses the sign of the previous
#: period's change and is larger than this [N m] (500 Hz chatter at 1 kHz control).
TORQUE_REVERSAL_NM = 20.0


def torque_reversal_share(result: SimResult, threshold_nm: float = TORQUE_REVERSAL_NM) -> float:
    """Share of control periods in which some joint's torque reverses by more than ``threshold_nm``.

    With ``d_k = tau_k - tau_(k-1)`` over consecutive control periods of one single-support phase (the
    zero-length post-impact samples and the change across an impact are left out), a period ``k`` counts
    when ``d_k d_(k-1) < 0`` and ``|d_k| > threshold_nm`` for some joint.
    """
    t = result.t
    if t.size < 4:
        return 0.0
    # Samples that end a control period of positive length, labelled by the support phase they are in.
    ends = np.flatnonzero(np.diff(t) > 0) + 1
    phase = np.searchsorted(result.impact_index, ends, side="right")
    tau = result.tau[ends]
    d = np.diff(tau, axis=0)
    same = (phase[2:] == phase[1:-1]) & (phase[1:-1] == phase[:-2])
    flips = ((d[1:] * d[:-1] < 0) & (np.abs(d[1:]) > threshold_nm)).any(axis=1) & same
    return float(flips.sum() / max(int(same.sum()), 1))


#: Slack of the cone checks of the metrics [N]: a sliding foot's force is on the cone's boundary, to the
#: contact solver's tolerance (1e-12 relative).
FORCE_TOLERANCE_N = 1e-6


def physics_metrics(result: SimResult) -> dict:
    """Ground-force, joint-limit, joint-speed and torque-smoothness figures of a rollout
    (``docs/simulator.md``: "Contact models" and "metrics.json").

    A sample's forces are its ``grf`` (under the torque of the period it starts) and, where recorded, its
    ``grf_end`` (under the torque of the period it ends), so a force that leaves the cone within a held
    period counts. Keys: ``min_normal_force_n`` (smallest f_z [N]), ``max_friction_ratio`` (largest
    |f_x| / f_z over the forces with f_z > 0 [-]), ``lift_off_samples`` (a force with f_z < 0),
    ``slip_samples`` (a force with f_z >= 0 and |f_x| > mu f_z), ``force_samples``,
    ``joint_limit_samples`` (a joint outside its URDF position limits), ``max_joint_speed_rad_s``,
    ``joint_speed_samples`` (a joint over its URDF velocity limit), ``torque_reversal_share``
    (:func:`torque_reversal_share`), ``physical`` (no lift-off, slip, joint-limit or over-speed sample).
    """
    from crane_dynamics.coordinates import RELABEL_INV

    friction_mu = result.friction_mu
    n = result.t.size
    ends = [result.grf.reshape(n, 2)]
    if result.grf_end is not None:
        ends.append(result.grf_end.reshape(n, 2))
    forces = np.stack(ends, axis=1)  # (N, 1 or 2, 2)
    known = np.all(np.isfinite(forces), axis=2)
    fx, fz = forces[..., 0], forces[..., 1]
    with np.errstate(invalid="ignore"):
        pulls = known & (fz < -FORCE_TOLERANCE_N)
        slips = known & ~pulls & (np.abs(fx) > friction_mu * fz + FORCE_TOLERANCE_N)
    fz_known, fx_known = fz[known], fx[known]
    pushing = fz_known > 0
    ratio = np.abs(fx_known[pushing]) / fz_known[pushing]
    lift = int(np.sum(pulls.any(axis=1)))
    slip = int(np.sum(slips.any(axis=1) & ~pulls.any(axis=1)))
    params = result.crane.params
    relabel = np.asarray(RELABEL_INV)[result.stance]
    joints = np.einsum("nij,nj->ni", relabel, result.qp)[:, 1:]
    outside = (joints < np.asarray(params.lower_limits_rad)) | (joints > np.asarray(params.upper_limits_rad))
    beyond_limits = int(np.sum(outside.any(axis=1)))
    limits = np.asarray(params.velocity_limits_radps, dtype=float)
    rates = np.abs(np.einsum("nij,nj->ni", relabel, result.vp)[:, 1:])
    over = int(np.sum(np.any(rates > limits, axis=1)))
    return {
        "min_normal_force_n": float(fz_known.min()) if fz_known.size else None,
        "max_friction_ratio": float(ratio.max()) if ratio.size else None,
        "lift_off_samples": lift,
        "slip_samples": slip,
        "force_samples": int(known.any(axis=1).sum()),
        "joint_limit_samples": beyond_limits,
        "max_joint_speed_rad_s": float(rates.max()) if rates.size else 0.0,
        "joint_speed_samples": over,
        "torque_reversal_share": torque_reversal_share(result),
        "physical": lift == 0 and slip == 0 and beyond_limits == 0 and over == 0,
    }


def contact_mode_metrics(result: SimResult) -> dict:
    """Time in each support and the feet's sliding, from ``contact_mode`` (0 air, 1 stick, 2 slide).

    A control period ``(t[i], t[i+1]]`` is in the modes of sample ``i``. Keys: ``double_support_time_s``
    (both feet on the ground, sticking or sliding [s]), ``airborne_time_s`` (both feet in the air [s]),
    ``slide_time_s`` (per foot, left and right [s]), ``slip_distance_m`` (per foot, the distance it
    travelled along the ground while sliding [m]), ``contact_mode_changes`` (the events).
    """
    from crane_dynamics.contact_modes import AIR, SLIDE
    from crane_dynamics.coordinates import swing_foot_from_pinned

    modes = result.contact_mode
    n = result.t.size
    if modes is None or n < 2:
        return {
            "double_support_time_s": 0.0,
            "airborne_time_s": 0.0,
            "slide_time_s": [0.0, 0.0],
            "slip_distance_m": [0.0, 0.0],
            "contact_mode_changes": 0,
        }
    dt = np.diff(result.t)
    start = modes[:-1]
    both_down = (start != AIR).all(axis=1)
    both_up = (start == AIR).all(axis=1)
    sliding = start == SLIDE
    distance = [0.0, 0.0]
    params = result.crane.params
    for k in (0, 1):
        for i in np.flatnonzero(sliding[:, k]):
            x = []
            for j in (i, i + 1):
                if result.stance[j] == k:
                    x.append(result.stance_foot_xz[j][0])
                else:
                    x.append(swing_foot_from_pinned(result.qp[j], result.stance_foot_xz[j], params)[0])
            distance[k] += abs(float(x[1] - x[0]))
    return {
        "double_support_time_s": float(dt[both_down].sum()),
        "airborne_time_s": float(dt[both_up].sum()),
        "slide_time_s": [float(dt[sliding[:, k]].sum()) for k in (0, 1)],
        "slip_distance_m": distance,
        "contact_mode_changes": int(sum(e.kind == "contact_mode" for e in result.events)),
    }


def termination_text(result: SimResult) -> str:
    """How the run ended, in words with the code beside it (``"the robot fell: torso pitch 0.912 rad
    (fall)"``): the ending event's detail when the run ended by one."""
    ending = next((e for e in reversed(result.events) if e.kind == result.termination), None)
    return reason_text(result.termination, ending.detail if ending is not None else None)


def walk_metrics(result: SimResult, requested_steps: int | None = None) -> dict:
    """The metrics of ``metrics.json`` (simulator issue fields).

    Keys: ``success``, ``fell``, ``termination``, ``termination_text`` (the termination in words, with the
    ending event's detail and the code: :func:`crane_dynamics.events.reason_text`), ``steps``,
    ``distance_m``, ``mean_speed_mps``, ``impacts``, ``invalid_impacts``, ``max_joint_limit_violation_rad``,
    ``sim_time_s``, ``wall_time_s``, ``realtime_factor``, ``step_length_m`` / ``period_s`` (mean, std,
    last), ``convergence``, ``events``, and the :func:`physics_metrics` keys.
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
        "termination_text": termination_text(result),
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
            | ({"force_xz_n": list(e.force_xz_n)} if e.force_xz_n is not None else {})
            for e in result.events
            if e.kind != "touchdown"
        ],
        **physics_metrics(result),
        **contact_mode_metrics(result),
    }


def trajectory_arrays(result: SimResult) -> dict[str, np.ndarray]:
    """Arrays of ``trajectory.npz``: floating-base ``q``/``v`` [N, 7] in the URDF's PX-PZ-RY coordinates."""
    q, v = result.floating()
    return {
        "t": result.t,
        "q": q,
        "v": v,
        "tau": result.tau,
        "grf": result.grf,
        **({"grf_end": result.grf_end} if result.grf_end is not None else {}),
        **({"contact_mode": result.contact_mode} if result.contact_mode is not None else {}),
        **({"foot_force": result.foot_force} if result.foot_force is not None else {}),
        **({"support": result.support} if result.support is not None else {}),
        "stance": result.stance.astype(np.int8),
        "impact_index": result.impact_index,
    }
