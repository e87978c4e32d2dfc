"""``crane reproduce``: every experiment of the paper, side by side with the paper's numbers.

Each experiment writes ``DIR/results/<name>.json`` atomically when it finishes; a rerun skips the
experiments whose result file exists for the same mode (quick or full), so an interrupted run resumes
without redoing finished work. ``DIR/REPORT.md`` and ``DIR/results.json`` are rebuilt from those files at
the end of every run.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np  # noqa: E402

from crane_dynamics.io import write_json  # noqa: E402
from crane_rl.experiments.executors import Executor
from crane_rl.report.paper import (
    PAPER_JOINT_ERRORS,
    PAPER_RATIOS,
    PAPER_SAME,
    RANDOM_STONE_SEEDS,
    STAIR_HEIGHTS_M,
    STONE_SPACINGS_M,
)

RESULT_VERSION = 5  # 4: walking cells carry the ground-force figures; 5: the walker that only pushes


@dataclass
class Context:
    """What an experiment gets: output folder, mode, executor, seeds, and the HFCDDPG-CL policy file
    (None: the shipped one)."""

    out: Path
    quick: bool
    executor: Executor
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    residual_policy: str | None = None

    @property
    def training_dir(self) -> Path:
        """The training runs' folders (policy, curve, summary; checkpoints only while unfinished)."""
        return self.out / "training"

    @property
    def figures(self) -> Path:
        path = self.out / "figures"
        path.mkdir(exist_ok=True)
        return path

    def save_figure(self, fig, name: str) -> str:
        """Save a figure as PNG under ``figures/``; returns the path relative to the report."""
        fig.savefig(self.figures / f"{name}.png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        return f"figures/{name}.png"


@dataclass
class Experiment:
    """A named experiment: ``run(ctx) -> results dict``; ``report(results) -> markdown``."""

    name: str
    title: str
    run: Callable[[Context], dict]
    report: Callable[[dict], str]


def md_table(header: list[str], rows: list[list]) -> str:
    """A markdown table."""

    def fmt(v) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "—" if v is None else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


# -- §4.1 IK -----------------------------------------------------------------------------------------
def run_ik_singularity(ctx: Context) -> dict:
    from crane_ik.experiments import plot_joint_velocities, singularity_experiment

    exp = singularity_experiment()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5), sharey=True)
    plot_joint_velocities(exp.direct, axes[0])
    axes[0].set_title("Fig. 3: direct (undamped) inverse")
    plot_joint_velocities(exp.dls, axes[1])
    axes[1].set_title(f"Fig. 4: DLS, λ = {exp.damping}")
    return {
        "damping": exp.damping,
        "direct_max_speed_radps": exp.direct.max_speed_radps.tolist(),
        "dls_max_speed_radps": exp.dls.max_speed_radps.tolist(),
        "direct_final_error_m": float(exp.direct.error_m[-1]),
        "dls_final_error_m": float(exp.dls.error_m[-1]),
        "figure": ctx.save_figure(fig, "fig3_4_singularity"),
    }


def report_ik_singularity(r: dict) -> str:
    rows = [
        ["direct inverse", *[round(v, 2) for v in r["direct_max_speed_radps"]], r["direct_final_error_m"]],
        [
            f"DLS (λ = {r['damping']})",
            *[round(v, 2) for v in r["dls_max_speed_radps"]],
            r["dls_final_error_m"],
        ],
    ]
    return (
        "Paper (Fig. 3–4): driving the swing knee to 0° (straight) makes the direct inverse's joint "
        "velocities jump and shake; DLS keeps them bounded and smooth.\n\n"
        + md_table(
            ["method", "max abs hip rate [rad/s]", "max abs knee rate [rad/s]", "final foot error [m]"], rows
        )
        + f"\n\n![singularity]({r['figure']})\n"
    )


def run_ik_constraints(ctx: Context) -> dict:
    from crane_ik.experiments import constraint_experiment, plot_knee_references

    exp = constraint_experiment()
    limit_deg = float(np.rad2deg(exp.limits.upper_rad[1]))
    holding = [m for m in exp.runs if exp.max_violation_rad(m) <= 1e-6]
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4), gridspec_kw={"width_ratios": [1.0, 1.2]})
    plot_knee_references(exp, left, [m for m in ("dls", "dls-phi") if m in exp.runs])
    left.set_title("Fig. 5: without a real constraint (DLS; eq. 10's Φ(q) as written)")
    # Fig. 6: the methods that hold the limit lie on top of each other at 100°: a zoom, one marker each.
    markers = "osD^v<>pXh"
    for k, name in enumerate(holding):
        run = exp.runs[name]
        left_k = max(1, len(run.time_s) // 12)
        right.plot(
            run.time_s,
            np.rad2deg(run.q_rad[:, 1]),
            marker=markers[k % len(markers)],
            markevery=(k * left_k // max(len(holding), 1), left_k),
            ms=5,
            lw=1,
            label=f"{name}: ends at {np.rad2deg(run.q_rad[-1, 1]):.5f}°",
        )
    right.axhline(limit_deg, color="k", ls="--", lw=1, label="limit")
    right.set_ylim(limit_deg - 4.0, limit_deg + 1.0)
    right.set_xlim(0.25, None)
    right.set_xlabel("time [s]")
    right.set_ylabel("knee reference q4 [deg]")
    right.set_title("Fig. 6: the methods that hold 100° (zoom on the limit)")
    right.legend(fontsize="x-small", loc="lower right", ncol=2)
    fig.tight_layout()
    return {
        "required_knee_deg": float(np.rad2deg(exp.required_knee_rad)),
        "limit_deg": float(np.rad2deg(exp.limits.upper_rad[1])),
        "max_violation_rad": {name: exp.max_violation_rad(name) for name in exp.runs},
        "final_knee_deg": {name: float(np.rad2deg(run.q_rad[-1, 1])) for name, run in exp.runs.items()},
        "figure": ctx.save_figure(fig, "fig5_6_constraints"),
    }


def report_ik_constraints(r: dict) -> str:
    rows = [
        [
            name,
            r["final_knee_deg"][name],
            r["max_violation_rad"][name],
            "yes" if r["max_violation_rad"][name] <= 1e-9 else "**no**",
        ]
        for name in r["max_violation_rad"]
    ]
    return (
        f"Paper (Fig. 5–6): unconstrained, the target knee angle exceeds the 100° safety limit; with its "
        f"Φ(q) constraint it stays inside. Here the target needs {r['required_knee_deg']:.1f}°.\n\n"
        + md_table(["method", "final knee [deg]", "max violation [rad]", "holds the limit"], rows)
        + f"\n\n![constraints]({r['figure']})\n"
    )


def run_ik_benchmark(ctx: Context) -> dict:
    from crane_ik.benchmark import run_benchmark

    report = run_benchmark(n_targets=50 if ctx.quick else 500, seed=0)
    return {"robots": report}


def report_ik_benchmark(r: dict) -> str:
    parts = []
    for robot in r["robots"]:
        rows = [
            [
                row["method"],
                row["median_step_us"],
                row["median_solve_us"],
                row["max_limit_violation_rad"],
                row["max_error_m"],
                row["converged_fraction"],
                row.get("solver_failures", 0),
            ]
            for row in robot["rows"]
        ]
        parts.append(
            f"**{robot['robot']}** (Pinocchio FK + Jacobian floor: "
            f"{robot['floor_fk_jacobian_us']:.2f} µs)\n\n"
            + md_table(
                [
                    "method",
                    "median step [µs]",
                    "median solve [µs]",
                    "max violation [rad]",
                    "max error vs oracle [m]",
                    "converged",
                    "solver failures",
                ],
                rows,
            )
        )
    return (
        "Not in the paper: the same targets for every method, and pink as the external peer.\n\n"
        + "\n\n".join(parts)
    )


# -- baseline walking --------------------------------------------------------------------------------
def run_walk_flat(ctx: Context) -> dict:
    from crane_rl.walking.walks import WalkSpec, run_walk, simulate_walk, write_walk

    # The simulator's periodic baseline (time-based references, PD).
    spec = WalkSpec(terrain="flat", steps=20, controller="pd", seed=0, gait="timed")
    result, metrics = run_walk(spec)
    write_walk(ctx.out / "walk_flat_pd", result, metrics)
    keys = ("success", "steps", "distance_m", "mean_speed_mps", "step_length_m", "period_s", "convergence")
    out = {k: metrics[k] for k in keys} | {"folder": "walk_flat_pd"}
    # One 3-D replay per terrain kind, with the paper's chain (HF and HFCDDPG).
    replays = []
    for name, terrain, params, controller in (
        ("replay_stairs_hf", "stairs", {"height_m": 0.03}, "hf"),
        ("replay_stones_hfcddpg", "stones", {"step_length_m": 0.3}, "hfcddpg"),
    ):
        run = simulate_walk(WalkSpec(terrain=terrain, steps=12, controller=controller, seed=0, **params))
        write_walk(ctx.out / name, run.result, run.metrics, run=run)
        replays.append(
            {
                "name": name,
                "success": run.metrics["success"],
                "html": f"{name}/replay.html",
                "footholds": f"{name}/footholds.png",
            }
        )
    return out | {"replays": replays}


def report_walk_flat(r: dict) -> str:
    periodic = r["convergence"]["last"] is not None and r["convergence"]["last"] < 1e-3
    lines = (
        f"Baseline PD gait (time-based references) from a standing start: success {r['success']}, "
        f"{r['steps']} steps, {r['distance_m']:.2f} m at {r['mean_speed_mps']:.2f} m/s; last 10 steps: step "
        f"{r['step_length_m']['last10_mean']:.3f} ± {r['step_length_m']['last10_std']:.4f} m, period "
        f"{r['period_s']['last10_mean']:.3f} s; step-to-step change of the post-impact state at the last "
        f"step {r['convergence']['last']:.1e} ({'a periodic gait' if periodic else 'not yet periodic'}). "
        f"Files: `{r['folder']}/`.\n\n### 3-D replays\n\nSelf-contained meshcat pages (open in any browser; "
        "no server): the paper's chain on the terrains of Tables 3 and 4.\n"
    )
    for rep in r.get("replays", []):
        lines += (
            f"\n- [{rep['name']}]({rep['html']}) (walked all steps: {rep['success']}), "
            f"footholds: ![]({rep['footholds']})"
        )
    return lines + "\n"


# -- §4.2 CDDPG training (Fig. 7–9) ----------------------------------------------------------------------


def run_training(ctx: Context) -> dict:
    from crane_rl.experiments.training_experiment import plot_ratios, plot_reward_curves, run_grid

    seeds = ctx.seeds[:3] if ctx.quick else ctx.seeds
    steps = 3000 if ctx.quick else 5000
    grid = run_grid(
        seeds=seeds, total_steps=steps, out_dir=ctx.training_dir, executor=ctx.executor, desc="training"
    )
    # Checkpoints (≈ 3 MB each, replay buffers) only serve an interrupted grid's resume: the finished
    # report keeps each run's policy, curve and summary.
    for checkpoint in ctx.training_dir.glob("*/checkpoint.pt"):
        checkpoint.unlink()
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.5), sharey=True)
    for state, ax in zip((1, 2, 3, 4), axes, strict=True):
        plot_reward_curves(ax, [r for r in grid.runs if r["summary"]["state"] == state], state)
    # One legend below the panels, off the data; Fig. 8 of the paper is the DDPG curves, Fig. 9 CDDPG's.
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, frameon=False)
    fig.suptitle(
        "Fig. 7–9: episode reward during training per state — DDPG (Fig. 8) and CDDPG with the constraint "
        "layer (Fig. 9); mean and min–max over seeds",
        y=1.02,
    )
    curves = ctx.save_figure(fig, "fig7_rewards")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    plot_ratios(ax, grid.aggregate)
    ratios = ctx.save_figure(fig, "fig7_ratios")
    return {
        "seeds": list(seeds),
        "env_steps_per_run": steps,
        "convergence_definition": grid.runs[0]["summary"]["convergence_definition"],
        "aggregate": {str(k): v for k, v in grid.aggregate.items()},
        "figures": [curves, ratios],
    }


def report_training(r: dict) -> str:
    rows = []
    for state, row in sorted(r["aggregate"].items()):
        c, d = row["cddpg_steps_to_converge"], row["ddpg_steps_to_converge"]
        rows.append(
            [
                state,
                PAPER_RATIOS[int(state)],
                f"{row['ratio'][0]:.2f} ± {row['ratio'][1]:.2f}",
                f"{c[0]:.0f} ± {c[1]:.0f}",
                f"{d[0]:.0f} ± {d[1]:.0f} ({row['ddpg_censored']} never)",
                f"{row['cddpg_max_reward'][0]:.2f} / {row['ddpg_max_reward'][0]:.2f}",
                sum(row["cddpg_violations"]),
                sum(row["ddpg_violations"]),
            ]
        )
    return (
        f"{len(r['seeds'])} seeds per state and method, {r['env_steps_per_run']} env steps per run. "
        f"Converged: {r['convergence_definition']}. A run that never converges counts with its whole budget, "
        "so the ratio is a lower bound whenever DDPG runs are censored.\n\n"
        + md_table(
            [
                "state",
                "paper ratio",
                "ratio DDPG/CDDPG (mean ± SD)",
                "CDDPG steps",
                "DDPG steps",
                "max reward C / D",
                "violations C",
                "violations D",
            ],
            rows,
        )
        + "".join(f"\n\n![training]({f})" for f in r["figures"])
        + "\n"
    )


# -- §4.3 / §4.4 walking tables (HF vs HFCDDPG) -------------------------------------------------------------
WALK_INIT_NOISE_RAD = 0.01
#: Controllers of Tables 3 and 4: HF, HF + the paper's offline corrector, HF + the closed-loop residual.
TABLE_CONTROLLERS = ("hf", "hfcddpg", "hfcddpg-cl")


def walk_comparison(
    ctx: Context, terrain: str, values: list[float], key: str, seeds: list[int] | None = None
) -> dict:
    from crane_rl.experiments.sweeps import run_walk_grid, walk_grid_specs
    from crane_rl.walking.walks import WalkSpec

    seeds = list(ctx.seeds if seeds is None else seeds)
    seeds = seeds[:2] if ctx.quick else seeds
    steps = 12 if ctx.quick else 20
    base = WalkSpec(steps=steps, init_noise_rad=WALK_INIT_NOISE_RAD)
    specs = [
        replace(spec, policy=ctx.residual_policy) if spec.controller == "hfcddpg-cl" else spec
        for spec in walk_grid_specs(
            base, [(terrain, {key: v}) for v in values], list(TABLE_CONTROLLERS), seeds
        )
    ]
    metrics = run_walk_grid(specs, ctx.executor, desc=terrain)
    cells: dict = {}
    for spec, m in zip(specs, metrics, strict=True):
        cell = cells.setdefault(f"{getattr(spec, key)}", {}).setdefault(spec.controller, [])
        cell.append(
            {
                "seed": spec.seed,
                "success": m["success"],
                "steps": m["steps"],
                "same_deg": m["same_deg"],
                "same_rad": m["same_rad"],
                "misplaced_fraction": m["misplaced_fraction"],
                "foothold_mean_abs_error_m": m["foothold_mean_abs_error_m"],
                "joint_error": m["joint_error"],
                "termination": m["termination"],
                "physical": m["physical"],
                "min_normal_force_n": m["min_normal_force_n"],
                "lift_off_samples": m["lift_off_samples"],
                "footholds": m.get("footholds") if spec.seed == seeds[0] else None,
            }
        )

    def mean(values: list) -> float | None:
        """Mean over the runs that have the value (a run that fell before its first foothold has none)."""
        present = [v for v in values if v is not None]
        return float(np.mean(present)) if present else None

    summary: dict = {}
    for value, by_ctrl in cells.items():
        for ctrl, runs in by_ctrl.items():
            same = np.array([r["same_deg"] for r in runs if r["same_deg"] is not None])
            summary.setdefault(value, {})[ctrl] = {
                "n_runs": len(runs),
                "all_walked": all(r["success"] for r in runs),
                "same_deg": [float(same.mean()), float(same.std())] if same.size else [None, None],
                "same_rad": mean([r["same_rad"] for r in runs]),
                "misplaced_fraction": mean([r["misplaced_fraction"] for r in runs]),
                "foothold_mean_abs_error_m": mean([r["foothold_mean_abs_error_m"] for r in runs]),
                "physical_runs": sum(bool(r.get("physical")) for r in runs),
                "walked_runs": sum(bool(r["success"]) for r in runs),
                "terminations": dict(
                    Counter(
                        r["termination"] for r in runs if r.get("termination", "steps_done") != "steps_done"
                    )
                ),
                "min_normal_force_n": min(
                    (r["min_normal_force_n"] for r in runs if r.get("min_normal_force_n") is not None),
                    default=None,
                ),
                "joint_mean_deg": {
                    j: [
                        mean([r["joint_error"][j]["mean_deg"] for r in runs]),
                        mean([r["joint_error"][j]["std_deg"] for r in runs]),
                    ]
                    for j in ("q1", "q2", "q3", "q4")
                },
            }
    from crane_rl.walking.residual import load_residual_policy

    residual = load_residual_policy(ctx.residual_policy).metadata
    return {
        "terrain": terrain,
        "parameter": key,
        "residual_policy": {
            "path": ctx.residual_policy,
            "seed": residual.get("seed"),
            "total_decisions": (residual.get("train_config") or {}).get("total_decisions"),
            "decisions": residual.get("decisions"),
        },
        "seeds": list(seeds),
        "steps": steps,
        "init_noise_rad": WALK_INIT_NOISE_RAD,
        "physics_checks": base.physics_checks,
        "runs": cells,
        "summary": summary,
        "foothold_figures": foothold_figures(ctx, terrain, key, cells, seeds[0]),
    }


def foothold_figures(ctx: Context, terrain: str, key: str, cells: dict, seed: int) -> list[str]:
    """Fig. 11–14 / 16 style: per cell, HF beside HFCDDPG (and HFCDDPG-CL) on the same terrain and seed,
    planned vs achieved footholds; returns the figure paths."""
    from crane_rl.report.plots import plot_footholds
    from crane_rl.walking.walks import WalkSpec, build_terrain

    paths = []
    for value, by_ctrl in cells.items():
        runs = {
            c: next((r for r in by_ctrl.get(c, []) if r["seed"] == seed), None) for c in TABLE_CONTROLLERS
        }
        runs = {c: r for c, r in runs.items() if r is not None and r.get("footholds")}
        if not runs:
            continue
        ground = build_terrain(WalkSpec(terrain=terrain, seed=seed, **{key: float(value)}))
        fig, axes = plt.subplots(1, len(runs), figsize=(5.5 * len(runs), 3.2), squeeze=False)
        for ax, (ctrl, run) in zip(axes[0], runs.items(), strict=True):
            target = np.array(run["footholds"]["target_xz"], dtype=float).reshape(-1, 2)
            achieved = np.array(run["footholds"]["achieved_xz"], dtype=float).reshape(-1, 2)
            outcome = (
                "walked" if run["success"] else f"ended: {run['termination']} after {run['steps']} steps"
            )
            unlanded = int(np.sum(~np.isfinite(achieved[:, 0])))
            plot_footholds(
                ax,
                ground,
                target,
                achieved,
                0.02,
                title=f"{terrain} {key.removesuffix('_m').replace('_', ' ')} {value} m, {ctrl.upper()}, seed "
                f"{seed}\n{outcome}; misplaced {100 * (run['misplaced_fraction'] or 0):.0f}%"
                + (
                    ""
                    if not unlanded
                    else "; the last target in flight at the end"
                    if run["success"] and unlanded == 1
                    else f"; {unlanded} target(s) never landed"
                ),
            )
        fig.tight_layout()
        paths.append(ctx.save_figure(fig, f"footholds_{terrain}_{value}"))
    return paths


def pct(value: float | None, fmt: str, suffix: str) -> str:
    """``100 * value`` formatted, or a dash when the value is missing."""
    return "—" if value is None else f"{100 * value:{fmt}}{suffix}"


def walked_text(cell: dict) -> str:
    """ "all", or how many runs walked and how the others ended (e.g. "**no** (3/5; invalid_impact 2)")."""
    if cell["all_walked"]:
        return "all"
    if "walked_runs" not in cell:
        return "**no**"
    ends = ", ".join(f"{kind} {n}" for kind, n in sorted(cell.get("terminations", {}).items()))
    return f"**no** ({cell['walked_runs']}/{cell['n_runs']}" + (f"; {ends})" if ends else ")")


def report_walk_table(r: dict, paper: dict, unit: str) -> str:
    header = [
        f"{unit}",
        "controller",
        "walked",
        "q1 ME ± SD [deg]",
        "q2",
        "q3",
        "q4",
        "SAME [deg] (± over seeds)",
        "SAME [rad]",
        "paper SAME",
        "foothold mean abs error [cm]",
        "misplaced",
        "paper misplaced",
    ]
    rows = []
    for value, by_ctrl in r["summary"].items():
        for ctrl in [c for c in TABLE_CONTROLLERS if c in by_ctrl]:
            c = by_ctrl[ctrl]
            paper_same = paper[ctrl].get(float(value)) if ctrl in paper else None
            rows.append(
                [
                    value,
                    ctrl.upper(),
                    walked_text(c),
                    *[
                        "—"
                        if c["joint_mean_deg"][j][0] is None
                        else f"{c['joint_mean_deg'][j][0]:.2f} ± {c['joint_mean_deg'][j][1]:.2f}"
                        for j in ("q1", "q2", "q3", "q4")
                    ],
                    "—" if c["same_deg"][0] is None else f"{c['same_deg'][0]:.3f} ± {c['same_deg'][1]:.3f}",
                    c["same_rad"],
                    paper_same,
                    pct(c["foothold_mean_abs_error_m"], ".2f", ""),
                    pct(c["misplaced_fraction"], ".0f", "%"),
                    {"hf": "≈ 30%", "hfcddpg": "≈ 0%"}.get(ctrl, "—")
                    if r["terrain"] in ("stones", "random-stones")
                    else "—",
                ]
            )

    def lower_same(ctrl: str) -> str:
        cells = [c for c in r["summary"].values() if ctrl in c]
        better = sum(
            None not in (c[ctrl]["same_deg"][0], c["hf"]["same_deg"][0])
            and c[ctrl]["same_deg"][0] < c["hf"]["same_deg"][0]
            for c in cells
        )
        walked = sum(c[ctrl]["all_walked"] for c in cells)
        return f"{ctrl.upper()}: lower SAME than HF in {better} of {len(cells)} cells, walked {walked}"

    verdicts = "; ".join(lower_same(c) for c in TABLE_CONTROLLERS[1:])
    all_cells = [c for by_ctrl in r["summary"].values() for c in by_ctrl.values()]
    if all("physical_runs" in c for c in all_cells):
        physical = sum(c["physical_runs"] for c in all_cells)
        total = sum(c["n_runs"] for c in all_cells)
        forces = [c["min_normal_force_n"] for c in all_cells if c["min_normal_force_n"] is not None]
        stopped = r.get("physics_checks") == "stop"
        contact = (
            f" **Contact: {physical} of {total} runs physical** (the stance foot never pulls, slips or "
            f"overspeeds); smallest normal force {min(forces):.0f} N"
            + (
                ". The simulator ended each run at its first pull, slip or over-speed (counted as a fall)."
                if stopped
                else (
                    ': these walks are measured on a stance foot that pulls on the ground (README, "Ground '
                    'force on the stance foot").'
                    if physical < total
                    else "."
                )
            )
            if forces
            else ""
        )
    else:
        contact = " Contact not measured in these (older) results."
    policy = r.get("residual_policy") or {}
    where = f"`{policy['path']}`" if policy.get("path") else "the shipped `crane_rl/data/residual_policy.pt`"
    provenance = (
        f"{where}, `crane train-residual --seed {policy.get('seed')} "
        f"--decisions {policy.get('total_decisions')}`, trained on the terrains of Tables 3 and 4 "
        "and flat ground with other start seeds"
    )
    return (
        f"{len(r['seeds'])} seeds × {r['steps']} steps per cell (seeded start-pose perturbation, std "
        f"{r['init_noise_rad']} rad). ME ± SD: mean and SD of the tracking error q_ref − q over a run, "
        "averaged over seeds; SAME = sum over joints of |ME|. The paper does not state its unit: our SAME "
        "is given in degrees and radians; its numbers are printed as they are. Misplaced: foothold error "
        "above 2 cm or off the intended support. HFCDDPG: the paper's offline deviation corrector; "
        "HFCDDPG-CL: the residual trained in the closed-loop walk (not in the paper; "
        f"{provenance}). "
        f"{verdicts}.{contact}\n\n"
        + md_table(header, rows)
        + paper_joint_table(r)
        + "".join(f"\n\n![footholds]({f})" for f in r.get("foothold_figures", []))
        + "\n"
    )


def paper_joint_table(r: dict) -> str:
    """Our per-joint ME ± SD beside the paper's (Tables 3 / 4) where the paper has the cell, with the
    reading of its unit and the gap."""
    paper = PAPER_JOINT_ERRORS.get(r["terrain"])
    if paper is None:
        return ""
    rows, ratios = [], []
    for value, by_ctrl in r["summary"].items():
        for ctrl in ("hf", "hfcddpg"):
            theirs = paper[ctrl].get(float(value))
            ours = by_ctrl.get(ctrl)
            if theirs is None or ours is None:
                continue
            cells = []
            for j in ("q1", "q2", "q3", "q4"):
                me, sd = ours["joint_mean_deg"][j]
                mine = "—" if me is None else f"{me:+.3f} ± {sd:.3f}"
                cells.append(f"{mine} / {theirs[j][0]:+.4f} ± {theirs[j][1]:.4f}")
            paper_same = sum(abs(theirs[j][0]) for j in theirs)
            same = ours["same_deg"][0]
            if same is not None:
                ratios.append(paper_same / same)
            rows.append(
                [value, ctrl.upper(), *cells, f"{'—' if same is None else f'{same:.3f}'} / {paper_same:.4f}"]
            )
    sd_ratios = [
        ours["joint_mean_deg"][j][1] / theirs[j][1]
        for value, by_ctrl in r["summary"].items()
        for ctrl in ("hf", "hfcddpg")
        if (theirs := paper[ctrl].get(float(value))) is not None and (ours := by_ctrl.get(ctrl)) is not None
        for j in ("q1", "q2", "q3", "q4")
        if ours["joint_mean_deg"][j][1] is not None
    ]
    gap = (
        f" Read so, the paper's SAME is {min(ratios):.2f}–{max(ratios):.2f}× ours in these cells and our SDs "
        f"are {min(sd_ratios):.0f}–{max(sd_ratios):.0f}× the paper's."
        if ratios and sd_ratios
        else ""
    )
    return (
        "\n\nPer joint, ours [deg] / the paper's (Table 3 / 4, as printed). **Reading of the paper's unit:** "
        "degrees: in radians its mean errors would reach 27° and its SDs 20°, not the tracking of a robot "
        "that walks the terrain, while in degrees its mean errors are of the size of ours (hundredths to "
        f"tenths of a degree).{gap} Its controller gains, reference trajectories and simulator are not "
        "given, so the gap cannot be put down to one cause.\n\n"
        + md_table(
            [
                r.get("parameter", "parameter"),
                "controller",
                "q1 ours / paper",
                "q2",
                "q3",
                "q4",
                "SAME ours / paper",
            ],
            rows,
        )
        + "\n"
    )


def run_stairs(ctx: Context) -> dict:
    return walk_comparison(ctx, "stairs", list(STAIR_HEIGHTS_M), "height_m")


def run_stones(ctx: Context) -> dict:
    return walk_comparison(ctx, "stones", list(STONE_SPACINGS_M), "step_length_m")


#: Terrain seeds of the non-uniform stones (each seed is its own layout of spacings and heights).


def run_random_stones(ctx: Context) -> dict:
    from crane_rl.walking.walks import RANDOM_STONE_HEIGHT_M

    return walk_comparison(
        ctx, "random-stones", [RANDOM_STONE_HEIGHT_M], "height_m", seeds=list(RANDOM_STONE_SEEDS)
    )


EXPERIMENTS: list[Experiment] = [
    Experiment("walk_flat", "Baseline walking on flat ground", run_walk_flat, report_walk_flat),
    Experiment(
        "ik_singularity",
        "§4.1 (1) IK near the singularity (Fig. 3–4)",
        run_ik_singularity,
        report_ik_singularity,
    ),
    Experiment(
        "ik_constraints",
        "§4.1 (2) IK with joint-angle constraints (Fig. 5–6)",
        run_ik_constraints,
        report_ik_constraints,
    ),
    Experiment("ik_benchmark", "IK solver comparison", run_ik_benchmark, report_ik_benchmark),
    Experiment("training", "§4.2 Constrained DDPG training (Fig. 7–9)", run_training, report_training),
    Experiment(
        "stairs",
        "§4.3 Up and down stairs (Table 3)",
        run_stairs,
        lambda r: report_walk_table(r, PAPER_SAME["stairs"], "stair height [m]"),
    ),
    Experiment(
        "stones",
        "§4.4 Uniform stepping stones (Table 4)",
        run_stones,
        lambda r: report_walk_table(r, PAPER_SAME["stones"], "step length [m]"),
    ),
    Experiment(
        "random_stones",
        "§4.4 Non-uniform stepping stones (Fig. 15–16)",
        run_random_stones,
        lambda r: (
            "Seeded spacings 0.2–0.32 m and heights within ± the amplitude; one layout per seed "
            "(the paper gives no SAME for this terrain). "
            + report_walk_table(r, {}, "stone height amplitude [m]")
        ),
    ),
]


#: Experiments whose results depend on the HFCDDPG-CL policy (recomputed when it changes).
POLICY_EXPERIMENTS = ("stairs", "stones", "random_stones")


def _load(path: Path, quick: bool, residual_policy: str | None = None) -> dict | None:
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if payload.get("version") != RESULT_VERSION or payload.get("quick") != quick:
        return None
    if payload.get("residual_policy") != residual_policy:
        return None
    return payload


def reproduce(
    out: Path,
    quick: bool,
    executor: Executor,
    only: list[str] | None = None,
    progress: bool = True,
    residual_policy: str | None = None,
) -> dict:
    """Run (or resume) every experiment and write REPORT.md and results.json.

    ``residual_policy``: the HFCDDPG-CL policy of the walking tables (None: the shipped one).
    """
    import matplotlib
    from tqdm.auto import tqdm

    matplotlib.use("Agg")  # a report draws to files only (set here, when it runs, not on import)
    out.mkdir(exist_ok=True)
    results_dir = out / "results"
    results_dir.mkdir(exist_ok=True)
    ctx = Context(out=out, quick=quick, executor=executor, residual_policy=residual_policy)
    chosen = [e for e in EXPERIMENTS if only is None or e.name in only]
    collected: dict[str, dict] = {}
    bar = tqdm(chosen, desc="experiments", unit="exp", disable=None if progress else True)
    log = not (progress and sys.stderr.isatty())  # a log file gets a line per experiment too
    for exp in bar:
        bar.set_postfix_str(exp.name)
        path = results_dir / f"{exp.name}.json"
        policy = residual_policy if exp.name in POLICY_EXPERIMENTS else None
        payload = _load(path, quick, policy)
        if payload is None:
            t0 = time.perf_counter()
            if log:
                print(f"reproduce: {exp.name} started", file=sys.stderr, flush=True)
            results = exp.run(ctx)
            payload = {
                "version": RESULT_VERSION,
                "quick": quick,
                "residual_policy": policy,
                "name": exp.name,
                "wall_time_s": time.perf_counter() - t0,
                "results": results,
            }
            write_json(path, payload)
            if log:
                print(
                    f"reproduce: {exp.name} finished in {payload['wall_time_s']:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
        elif log:
            print(f"reproduce: {exp.name} kept from {path}", file=sys.stderr, flush=True)
        collected[exp.name] = payload
    write_report(out, quick, collected)
    return collected


def write_report(out: Path, quick: bool, collected: dict[str, dict]) -> None:
    from crane_dynamics.io import atomic_write_bytes

    lines = [
        "# CRANE: reproduction of *DDPG with Constraints for Gait Optimisation of Biped Robots*",
        "",
        f"Mode: {'quick (small budgets)' if quick else 'full'}. Every number below is in `results.json`; "
        "each experiment's own file is under `results/`. Joint errors are reported in degrees and radians "
        "(the paper does not state its unit).",
        "",
    ]
    from crane_rl.report.claims import claims_markdown, judge_claims

    claims = judge_claims({name: p["results"] for name, p in collected.items()})
    lines += ["## Verdicts on the paper's claims", "", claims_markdown(claims, quick), ""]
    for exp in EXPERIMENTS:
        if exp.name not in collected:
            continue
        payload = collected[exp.name]
        lines += [
            f"## {exp.title}",
            "",
            exp.report(payload["results"]),
            "",
            f"*(wall time {payload['wall_time_s']:.1f} s)*",
            "",
        ]
    atomic_write_bytes(out / "REPORT.md", "\n".join(lines).encode())
    write_json(
        out / "results.json", {"claims": claims, **{name: p["results"] for name, p in collected.items()}}
    )
