"""Crane against MuJoCo: the reproduction's walking runs driven in both engines, and where they part.

Each task (:func:`cross_engine_task`) walks one :class:`~crane_rl.walking.walks.WalkSpec` twice, in crane's
hybrid simulator and in MuJoCo (:mod:`crane_rl.walking.mujoco_engine`: the same walker, terrain and
standing start), and keeps from each run what a comparison needs (:func:`engine_record`): its outcome and
gait figures, every touchdown's foot position, and per stance phase the stance foot's smallest normal
force, its largest friction ratio (and the normal force there), how far it moved along the ground and how
long it was in the air. :func:`compare_runs` then says whether the outcomes agree, at which touchdown the
two runs' footholds first part by more than :data:`DIVERGENCE_M`, and, for a run that stopped, the stance
phase it stopped in as both engines saw it. Everything here is computed from the two runs' data; the
report (:func:`crane_rl.report.sections.report_cross_engine`) only formats it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace

import numpy as np

from crane_dynamics.contact_modes import AIR
from crane_rl.walking.walks import WalkRun, WalkSpec, failure_reason, simulate_walk

#: Two runs' footholds have diverged at the first touchdown where their foot x differ by more than this
#: [m] (or where one run landed and the other did not).
DIVERGENCE_M = 0.01


def _finite(value) -> float | None:
    """A float, or None for a missing or non-finite value (JSON has no NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def stance_phases(run: WalkRun) -> list[dict]:
    """The stance foot over each stance phase of a run (phase ``k``: from touchdown ``k`` to the next,
    phase 0 from the start).

    Returns:
        One dict per phase: ``after_touchdown`` (k), ``t0_s`` / ``t1_s`` (its first and last sample
        [s]), ``min_normal_force_n`` (smallest f_z of the stance foot [N]), ``max_friction_ratio``
        (largest |f_x| / f_z over its samples with f_z > 0 [-]) and ``ratio_force_n`` (the f_z there
        [N]), ``slid_mm`` (how far the stance foot moved along x while in contact [mm]) and ``air_ms``
        (time the stance foot had no contact [ms]; None without contact modes: then ``slid_mm`` counts
        every sample).
    """
    result = run.result
    n = len(result.t)
    starts = [0, *[imp.sample_index for imp in result.impacts]]
    ends = [*[imp.sample_index for imp in result.impacts], n]
    grf = np.asarray(result.grf, dtype=float).reshape(n, 2)
    foot_x = np.asarray(result.stance_foot_xz, dtype=float).reshape(n, 2)[:, 0]
    dt = float(run.spec.control_dt_s)
    modes = result.contact_mode
    phases = []
    for k, (i0, i1) in enumerate(zip(starts, ends, strict=True)):
        if i1 <= i0:
            continue
        fx, fz = grf[i0:i1, 0], grf[i0:i1, 1]
        known = np.isfinite(fx) & np.isfinite(fz)
        pushing = known & (fz > 0)
        ratio = np.abs(fx[pushing]) / fz[pushing]
        at = int(np.argmax(ratio)) if ratio.size else None
        air, touching = None, np.ones(i1 - i0, dtype=bool)
        if modes is not None:
            stance = np.asarray(result.stance[i0:i1], dtype=int)
            touching = np.asarray(modes)[i0:i1][np.arange(i1 - i0), stance] != AIR
            air = 1e3 * dt * float(np.sum(~touching))
        # contact_mode[i] is the mode over the period that starts at sample i: its move is x[i+1] - x[i].
        moves = np.abs(np.diff(foot_x[i0:i1]))[touching[:-1]] if i1 - i0 > 1 else np.zeros(0)
        phases.append(
            {
                "after_touchdown": k,
                "t0_s": float(result.t[i0]),
                "t1_s": float(result.t[i1 - 1]),
                "min_normal_force_n": _finite(fz[known].min()) if known.any() else None,
                "max_friction_ratio": _finite(ratio[at]) if at is not None else None,
                "ratio_force_n": _finite(fz[pushing][at]) if at is not None else None,
                "slid_mm": 1e3 * float(moves.sum()),
                "air_ms": air,
            }
        )
    return phases


def engine_record(run: WalkRun) -> dict:
    """What the comparison keeps of one engine's run (JSON-ready): outcome, gait figures, every
    touchdown's foot x [m], the ground-force figures and :func:`stance_phases`."""
    m = run.metrics
    step = m.get("step_length_m") or {}
    return {
        "success": bool(m["success"]),
        "steps": int(m["steps"]),
        "termination": str(m["termination"]),
        "reason": None if m["success"] else failure_reason(m),
        "physical": bool(m["physical"]),
        "mean_speed_mps": _finite(m.get("mean_speed_mps")),
        "step_length_m": _finite(step.get("mean")),
        "foothold_mean_abs_error_m": _finite(m.get("foothold_mean_abs_error_m")),
        "misplaced_fraction": _finite(m.get("misplaced_fraction")),
        "min_normal_force_n": _finite(m.get("min_normal_force_n")),
        "max_friction_ratio": _finite(m.get("max_friction_ratio")),
        "torque_reversal_share": _finite(m.get("torque_reversal_share")),
        "touchdown_x_m": [float(imp.foot_xz[0]) for imp in run.result.impacts],
        "stances": stance_phases(run),
    }


def _outcome(crane: dict, mujoco: dict) -> str:
    if crane["success"] and mujoco["success"]:
        return "both walk"
    if crane["success"]:
        return "crane only"
    if mujoco["success"]:
        return "MuJoCo only"
    return "neither"


def divergence(crane: dict, mujoco: dict, tolerance_m: float = DIVERGENCE_M) -> dict:
    """Where two runs' touchdowns part: the first touchdown (1-based) whose foot x differ by more than
    ``tolerance_m`` [m], or that one run made and the other did not.

    Returns:
        ``touchdown`` (None: they never part), ``difference_m`` (the gap there, crane − MuJoCo [m];
        None where one run did not land), ``compared`` (touchdowns both runs made) and ``largest_m``
        (the largest |gap| over those [m]).
    """
    a, b = crane["touchdown_x_m"], mujoco["touchdown_x_m"]
    both = min(len(a), len(b))
    gaps = [a[k] - b[k] for k in range(both)]
    largest = max((abs(g) for g in gaps), default=0.0)
    for k, gap in enumerate(gaps):
        if abs(gap) > tolerance_m:
            return {"touchdown": k + 1, "difference_m": gap, "compared": both, "largest_m": largest}
    if len(a) != len(b):
        return {"touchdown": both + 1, "difference_m": None, "compared": both, "largest_m": largest}
    return {"touchdown": None, "difference_m": None, "compared": both, "largest_m": largest}


def _phase(record: dict, k: int) -> dict | None:
    return next((p for p in record["stances"] if p["after_touchdown"] == k), None)


def compare_runs(crane: dict, mujoco: dict) -> dict:
    """Two engines' records of one walk (:func:`engine_record`) side by side.

    Returns:
        ``outcome`` (``both walk``, ``crane only``, ``MuJoCo only`` or ``neither``: which engines walked
        all the steps), ``divergence`` (:func:`divergence`), ``speed_difference`` (MuJoCo's mean speed
        relative to crane's − 1 [-]), ``step_difference_m`` and ``foothold_error_difference_m`` (MuJoCo
        − crane [m]), ``stops`` (per engine that stopped: the stance phase it stopped in, its figures in
        both engines) and ``floor_n`` (per engine: the smallest and largest per-phase minimum of the
        stance foot's normal force [N] over the phases both runs had, the first left out: it starts in
        double support) and ``separations`` (per engine whose stance foot ever left the ground: the first
        such phase, its time in the air [ms], how many phases had one, and the other engine's smallest
        normal force in that phase [N]).
    """

    def rel(a, b):
        return None if a is None or b is None or a == 0 else b / a - 1.0

    def diff(a, b):
        return None if a is None or b is None else b - a

    stops = {}
    for name, record in (("crane", crane), ("mujoco", mujoco)):
        if record["success"]:
            continue
        k = record["steps"]
        stops[name] = {
            "after_touchdown": k,
            "crane": _phase(crane, k),
            "mujoco": _phase(mujoco, k),
        }
    shared = min(len(crane["stances"]), len(mujoco["stances"]))
    floor = {}
    for name, record in (("crane", crane), ("mujoco", mujoco)):
        minima = [
            p["min_normal_force_n"]
            for p in record["stances"][1:shared]
            if p["min_normal_force_n"] is not None
        ]
        floor[name] = [min(minima), max(minima)] if minima else None
    separations = {}
    for name, record, other in (("crane", crane, mujoco), ("mujoco", mujoco, crane)):
        lifted = [p for p in record["stances"] if p["air_ms"]]
        if lifted:
            k = lifted[0]["after_touchdown"]
            seen = _phase(other, k)
            separations[name] = {
                "after_touchdown": k,
                "air_ms": lifted[0]["air_ms"],
                "phases": len(lifted),
                "other_min_normal_force_n": None if seen is None else seen["min_normal_force_n"],
            }
    return {
        "outcome": _outcome(crane, mujoco),
        "divergence": divergence(crane, mujoco),
        "speed_difference": rel(crane["mean_speed_mps"], mujoco["mean_speed_mps"]),
        "step_difference_m": diff(crane["step_length_m"], mujoco["step_length_m"]),
        "foothold_error_difference_m": diff(
            crane["foothold_mean_abs_error_m"], mujoco["foothold_mean_abs_error_m"]
        ),
        "stops": stops,
        "floor_n": floor,
        "separations": separations,
    }


def cross_engine_task(spec: WalkSpec) -> dict:
    """One walk in crane and in MuJoCo (a grid task): ``{"crane": record, "mujoco": record,
    "comparison": compare_runs(...)}`` (:func:`engine_record`)."""
    crane = engine_record(simulate_walk(replace(spec, engine="crane", mujoco={})))
    mujoco = engine_record(simulate_walk(replace(spec, engine="mujoco")))
    return {"crane": crane, "mujoco": mujoco, "comparison": compare_runs(crane, mujoco)}


def mujoco_missing() -> str | None:
    """Why the MuJoCo engine cannot run here (one line), or None when it can."""
    from crane_rl.walking.mujoco_engine import MujocoUnavailableError, require_mujoco

    try:
        require_mujoco()
    except MujocoUnavailableError as err:
        return str(err)
    return None


def mujoco_settings(spec: WalkSpec) -> dict:
    """The MuJoCo settings a spec's walk runs with (every field of ``MujocoConfig``)."""
    return asdict(spec.mujoco_config())


__all__ = [
    "DIVERGENCE_M",
    "compare_runs",
    "cross_engine_task",
    "divergence",
    "engine_record",
    "mujoco_missing",
    "mujoco_settings",
    "stance_phases",
]
