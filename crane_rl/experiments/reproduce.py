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
from crane_rl.report.paper import RANDOM_STONE_SEEDS, STAIR_HEIGHTS_M, STONE_SPACINGS_M, TABLE_CONTROLLERS
from crane_rl.report.sections import SECTIONS, write_report

RESULT_VERSION = 8  # 4: ground-force figures; 5: the walker that only pushes; 6: foothold-step errors;
# 7: specs store the walker config by group (the numbers are those of 6); 8: the frictional contact model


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
        """Save a figure as PNG under ``figures/`` (atomically); returns the path relative to the report."""
        import io

        from crane_dynamics.io import atomic_write_bytes

        buffer = io.BytesIO()
        try:
            fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
        finally:
            plt.close(fig)
        atomic_write_bytes(self.figures / f"{name}.png", buffer.getvalue())
        return f"figures/{name}.png"


@dataclass
class Experiment:
    """A named experiment: ``run(ctx) -> results dict`` (its report section:
    :data:`crane_rl.report.sections.SECTIONS`)."""

    name: str
    run: Callable[[Context], dict]
    #: A module the experiment needs (None: none beyond crane's own): without it, ``run`` returns
    #: ``{"skipped": why}`` and the report says so in one line; a skipped result is run again once the
    #: module is there.
    needs: str | None = None

    @property
    def title(self) -> str:
        return SECTIONS[self.name].title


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


def run_ik_constraints(ctx: Context) -> dict:
    from crane_ik.experiments import constraint_experiment

    exp = constraint_experiment()
    limit_deg = float(np.rad2deg(exp.limits.upper_rad[1]))
    holding = [m for m in exp.runs if exp.max_violation_rad(m) <= 1e-6]
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4), gridspec_kw={"width_ratios": [1.0, 1.2]})
    # Fig. 5: dls-phi chatters across a band the width of the limit's neighbourhood; drawn first, thin and
    # translucent, with plain DLS on top as a thick dashed line, so both can be seen where they overlap.
    styles = {
        "dls-phi": {"color": "tab:orange", "lw": 0.6, "alpha": 0.55, "zorder": 2},
        "dls": {"color": "tab:blue", "lw": 2.4, "ls": (0, (5, 2)), "zorder": 3},
    }
    for name in [m for m in ("dls-phi", "dls") if m in exp.runs]:
        run = exp.runs[name]
        knee = np.rad2deg(run.q_rad[:, 1])
        left.plot(
            run.time_s,
            knee,
            label=f"{name}: peak {knee.max():.1f}°, ends at {knee[-1]:.1f}°",
            **styles[name],
        )
    left.axhline(limit_deg, color="k", ls="--", lw=1, label=f"limit {limit_deg:.0f}°")
    left.axhline(
        np.rad2deg(exp.required_knee_rad),
        color="0.4",
        ls=":",
        lw=1.2,
        label=f"unconstrained solution {np.rad2deg(exp.required_knee_rad):.1f}°",
    )
    left.set_xlabel("time [s]")
    left.set_ylabel("knee reference q4 [deg]")
    left.legend(fontsize="x-small", loc="lower right")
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
        "peak_knee_deg": {name: float(np.rad2deg(run.q_rad[:, 1].max())) for name, run in exp.runs.items()},
        "final_knee_deg": {name: float(np.rad2deg(run.q_rad[-1, 1])) for name, run in exp.runs.items()},
        "figure": ctx.save_figure(fig, "fig5_6_constraints"),
    }


def run_ik_benchmark(ctx: Context) -> dict:
    from crane_ik.benchmark import run_benchmark

    report = run_benchmark(n_targets=50 if ctx.quick else 500, seed=0)
    return {"robots": report}


# -- baseline walking --------------------------------------------------------------------------------
def run_walk_flat(ctx: Context) -> dict:
    from crane_rl.walking.walks import (
        RANDOM_STONE_HEIGHT_M,
        WalkSpec,
        failure_reason,
        run_walk,
        simulate_walk,
        write_walk,
    )

    # The simulator's periodic baseline (time-based references, PD).
    spec = WalkSpec(terrain="flat", steps=20, controller="pd", seed=0, gait="timed")
    result, metrics = run_walk(spec)
    write_walk(ctx.out / "walk_flat_pd", result, metrics)
    keys = ("success", "steps", "distance_m", "mean_speed_mps", "step_length_m", "period_s", "convergence")
    out = {k: metrics[k] for k in keys} | {"folder": "walk_flat_pd"}
    # One 3-D replay per terrain kind, with the paper's chain (HF and HFCDDPG), and its stick-figure
    # picture: the paper's "walking" figures (Fig. 10 stairs, per its text; Fig. 13 uniform and Fig. 15
    # non-uniform stones).
    replays = []
    for name, terrain, params, controller, paper in (
        ("replay_stairs_hf", "stairs", {"height_m": 0.03}, "hf", "Fig. 10"),
        ("replay_stones_hfcddpg", "stones", {"step_length_m": 0.3}, "hfcddpg", "Fig. 13"),
        (
            "replay_random_stones_hfcddpg",
            "random-stones",
            {"height_m": RANDOM_STONE_HEIGHT_M},
            "hfcddpg",
            "Fig. 15",
        ),
    ):
        spec = WalkSpec(terrain=terrain, steps=12, controller=controller, seed=0, **params)
        run = simulate_walk(spec)
        write_walk(ctx.out / name, run.result, run.metrics, run=run)
        m = run.metrics
        replays.append(
            {
                "name": name,
                "paper_figure": paper,
                "terrain": terrain,
                "parameters": params,
                "controller": controller,
                "seed": spec.seed,
                "steps_requested": spec.steps,
                "steps": m["steps"],
                "success": m["success"],
                "termination": m["termination"],
                "outcome": "walked all its steps" if m["success"] else failure_reason(m),
                "html": f"{name}/replay.html",
                "footholds": f"{name}/footholds.png",
                "joint_errors": f"{name}/joint_errors.png",
                "snapshots": walk_snapshots(ctx, name, run, paper),
            }
        )
    return out | {"replays": replays}


def walk_snapshots(ctx: Context, name: str, run, paper: str) -> str:
    """A walk's stick figures over its terrain (``figures/<name>_snapshots.png``)."""
    from crane_rl.report.plots import plot_walk_snapshots

    q, _ = run.result.floating()
    table = getattr(run.controller, "foothold_table", None)
    fig, ax = plt.subplots(figsize=(13, 3.4))
    plot_walk_snapshots(
        ax,
        run.result.t,
        q,
        run.result.crane.params,
        run.terrain,
        table()["target_xz"] if table is not None else None,
        title=f"{paper}: {walk_title(run.spec)} — the robot every {run.result.t[-1] / 13:.2f} s "
        "(later darker; left leg dark, right leg light)",
    )
    return ctx.save_figure(fig, f"{name}_snapshots")


def walk_title(spec) -> str:
    """A walk in words: terrain, its parameter, controller, seed (``stairs, riser 0.03 m, HF, seed 0``)."""
    terrain = {
        "stairs": f"stairs, riser {spec.height_m} m",
        "stones": f"uniform stones, spacing {spec.step_length_m} m",
        "random-stones": f"non-uniform stones, height amplitude {spec.height_m} m (layout seed {spec.seed})",
    }.get(spec.terrain, spec.terrain)
    return f"{terrain}, {spec.controller.upper()}, seed {spec.seed}"


# -- §4.2 CDDPG training (Fig. 7–9) ----------------------------------------------------------------------


def run_training(ctx: Context) -> dict:
    from crane_rl.experiments.training_experiment import run_grid
    from crane_rl.learning.transitions import grid_transitions
    from crane_rl.report import training_plots
    from crane_rl.report.paper import PAPER_RATIOS

    seeds = ctx.seeds[:3] if ctx.quick else ctx.seeds
    steps = 3000 if ctx.quick else 5000
    grid = run_grid(
        seeds=seeds, total_steps=steps, out_dir=ctx.training_dir, executor=ctx.executor, desc="training"
    )
    # Checkpoints (≈ 3 MB each, replay buffers) only serve an interrupted grid's resume: the finished
    # report keeps each run's policy, curve and summary.
    for checkpoint in ctx.training_dir.glob("*/checkpoint.pt"):
        checkpoint.unlink()
    figures = {
        "fig7_rewards": ctx.save_figure(training_plots.fig7_rewards(grid.runs), "fig7_rewards"),
        "fig7_convergence": ctx.save_figure(
            training_plots.fig7_convergence(grid.runs, grid.aggregate, PAPER_RATIOS), "fig7_convergence"
        ),
        "fig8_ddpg": ctx.save_figure(
            training_plots.fig8_9_states(
                grid.runs, "ddpg", grid_transitions(grid.runs, "ddpg", ctx.training_dir)
            ),
            "fig8_ddpg_training",
        ),
        "fig9_cddpg": ctx.save_figure(
            training_plots.fig8_9_states(
                grid.runs, "cddpg", grid_transitions(grid.runs, "cddpg", ctx.training_dir)
            ),
            "fig9_cddpg_training",
        ),
        "c4_violations": ctx.save_figure(training_plots.c4_violations(grid.runs), "c4_violations"),
    }
    keys = ("method", "state", "seed", "env_steps", "converged", "steps_to_converge", "steps_to_plateau")
    return {
        "seeds": list(seeds),
        "env_steps_per_run": steps,
        "convergence_definition": grid.runs[0]["summary"]["convergence_definition"],
        "plateau_definition": grid.runs[0]["summary"].get("plateau_definition"),
        "aggregate": {str(k): v for k, v in grid.aggregate.items()},
        # Per run, what the convergence figure draws (which seed never converged, the ratio's bound).
        "runs": [
            {k: r["summary"].get(k) for k in keys}
            | {
                "max_reward": r["summary"].get("max_reward"),
                "violations": r["summary"].get("violations_during_training"),
            }
            for r in grid.runs
        ],
        "figures": figures,
    }


# -- §4.3 / §4.4 walking tables (HF vs HFCDDPG) -------------------------------------------------------------
WALK_INIT_NOISE_RAD = 0.01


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
                "same_foothold_deg": m.get("same_foothold_deg"),
                "mae_foothold_deg": m.get("mae_foothold_deg"),
                "misplaced_fraction": m["misplaced_fraction"],
                "foothold_mean_abs_error_m": m["foothold_mean_abs_error_m"],
                "joint_error": m["joint_error"],
                "termination": m["termination"],
                "termination_text": m.get("termination_text"),
                "physical": m["physical"],
                "min_normal_force_n": m["min_normal_force_n"],
                "lift_off_samples": m["lift_off_samples"],
                "double_support_time_s": m.get("double_support_time_s"),
                "slip_distance_m": m.get("slip_distance_m"),
                # Every seed's (a few dozen numbers): the per-step foothold error figures draw them all.
                "footholds": m.get("footholds"),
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
                "same_foothold_deg": mean([r.get("same_foothold_deg") for r in runs]),
                "mae_foothold_deg": mean([r.get("mae_foothold_deg") for r in runs]),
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
        "contact_model": base.contact_model,
        "runs": cells,
        "summary": summary,
        **walk_figures(ctx, terrain, key, cells, seeds[0]),
    }


def walk_figures(ctx: Context, terrain: str, key: str, cells: dict, seed: int) -> dict:
    """A walking table's figures: ``foothold_figures`` (paths, the paper's Fig. 11 / 12 / 14 / 16 style on
    ``seed``), ``step_error_figure`` (every seed's per-step foothold error) and ``figures`` (each with
    its paper figure and caption)."""
    placed = foothold_figures(ctx, terrain, key, cells, seed, captions=True)
    errors = foothold_step_error_figure(ctx, terrain, key, cells)
    return {
        "foothold_figures": [f["file"] for f in placed],
        "step_error_figure": errors["file"] if errors else None,
        "figures": placed + ([errors] if errors else []),
    }


#: The paper's figure of each walking table's foot placements, per terrain.
PAPER_FOOTHOLD_FIGURES = {
    "stairs": {"hf": "Fig. 11", "hfcddpg": "Fig. 12"},
    "stones": "Fig. 14",
    "random-stones": "Fig. 16",
}


def _parameter_name(terrain: str, key: str) -> str:
    """``riser`` / ``spacing`` / ``height amplitude``: what a table's parameter is on its terrain."""
    return {"stairs": "riser", "stones": "spacing", "random-stones": "height amplitude"}.get(
        terrain, key.removesuffix("_m").replace("_", " ")
    )


def _parameter_text(terrain: str, key: str, value) -> str:
    """``riser 0.02 m`` / ``spacing 0.3 m`` / ``height amplitude 0.02 m``."""
    return f"{_parameter_name(terrain, key)} {value} m"


def _run_outcome(run: dict) -> str:
    """A run's outcome in words with its code (a table's runs, :func:`walk_comparison`)."""
    from crane_dynamics.events import reason_text

    if run["success"]:
        return f"walked all {run['steps']} steps"
    text = run.get("termination_text") or reason_text(run["termination"])
    if run["termination"] == "steps_done":
        text = "ran out of steps before the end of the terrain"
    return f"stopped after {run['steps']} steps: {text}"


def _footholds(run: dict) -> tuple[np.ndarray, np.ndarray]:
    """A run's planned and achieved footholds [m]; a run that walked all its steps leaves out the target
    its swing foot was still flying to when they ran out (not a foothold it missed)."""
    target = np.array(run["footholds"]["target_xz"], dtype=float).reshape(-1, 2)
    achieved = np.array(run["footholds"]["achieved_xz"], dtype=float).reshape(-1, 2)
    if run.get("success") and len(achieved) and not np.isfinite(achieved[-1, 0]):
        target, achieved = target[:-1], achieved[:-1]
    return target, achieved


def foothold_figures(
    ctx: Context, terrain: str, key: str, cells: dict, seed: int, captions: bool = False
) -> list:
    """The paper's foot-placement figures on one seed, planned vs achieved footholds over the terrain
    (stones and treads as filled boxes) above each step's foothold error [cm], every panel of a table on
    the same x range: on stairs one figure per controller with a panel per riser (Fig. 11: HF, Fig. 12:
    HFCDDPG); on stones one figure per cell with every controller in it (Fig. 14 / 16: targets blue, HF
    green, HFCDDPG red).

    Returns:
        The figure paths; with ``captions``, ``{"file", "paper_figure", "caption"}`` dicts.
    """
    from crane_rl.report.plots import foothold_x_range, plot_foothold_comparison, plot_footholds
    from crane_rl.walking.walks import WalkSpec, build_terrain

    tolerance = 0.02
    chosen = {
        value: {
            c: r
            for c in TABLE_CONTROLLERS
            if (r := next((r for r in by_ctrl.get(c, []) if r["seed"] == seed), None)) is not None
            and r.get("footholds")
        }
        for value, by_ctrl in cells.items()
    }
    chosen = {v: runs for v, runs in chosen.items() if runs}
    if not chosen:
        return []
    xlim = foothold_x_range(*[a for runs in chosen.values() for r in runs.values() for a in _footholds(r)])
    grounds = {v: build_terrain(WalkSpec(terrain=terrain, seed=seed, **{key: float(v)})) for v in chosen}
    out = []
    if terrain == "stairs":
        for ctrl in TABLE_CONTROLLERS:
            panels = {v: runs[ctrl] for v, runs in chosen.items() if ctrl in runs}
            if not panels:
                continue
            fig, axes = plt.subplots(
                2,
                len(panels),
                figsize=(5.2 * len(panels) + 1.2, 4.6),
                squeeze=False,
                sharex=True,
                gridspec_kw={"height_ratios": [2.0, 1.0]},
            )
            for col, (value, run) in enumerate(panels.items()):
                target, achieved = _footholds(run)
                plot_footholds(
                    axes[0, col],
                    grounds[value],
                    target,
                    achieved,
                    tolerance,
                    title=f"({'abcdef'[col]}) {_parameter_text(terrain, key, value)}: {_short_outcome(run)}",
                    xlim=xlim,
                    error_ax=axes[1, col],
                    error_legend=col == len(panels) - 1,
                )
            paper = PAPER_FOOTHOLD_FIGURES["stairs"].get(ctrl, "Not in the paper")
            fig.suptitle(
                f"{paper if paper.startswith('Fig') else 'Ours'}: foot placement up and down stairs with "
                f"{ctrl.upper()} (seed {seed})"
            )
            fig.tight_layout()
            path = ctx.save_figure(fig, f"footholds_{terrain}_{ctrl}")
            outcomes = "; ".join(
                f"{_parameter_text(terrain, key, v)}: {_run_outcome(r)}, misplaced "
                f"{100 * (r['misplaced_fraction'] or 0):.0f}%"
                for v, r in panels.items()
            )
            out.append(
                {
                    "file": path,
                    "paper_figure": paper,
                    "caption": f"{paper} — foot placement up and down stairs with {ctrl.upper()}, seed {seed}"
                    f", one panel per riser height. Top: target footholds (blue circles, numbered), "
                    f"touchdowns (green; red if more than {tolerance * 100:.0f} cm off or on another tread). "
                    f"Bottom: each step's error achieved − target x [cm], the ±{tolerance * 100:.0f} cm "
                    "band shaded, a hollow triangle for a target never landed on. "
                    f"{outcomes}.",
                }
            )
    else:
        paper = PAPER_FOOTHOLD_FIGURES.get(terrain, "Not in the paper")
        for value, runs in chosen.items():
            fig, (top, bottom) = plt.subplots(
                2, 1, figsize=(12, 5.0), sharex=True, gridspec_kw={"height_ratios": [2.0, 1.0]}
            )
            plot_foothold_comparison(
                top,
                bottom,
                grounds[value],
                {c: _footholds(r) for c, r in runs.items()},
                tolerance,
                title=f"{paper}: {_parameter_text(terrain, key, value)}, seed {seed} — "
                + "; ".join(f"{c.upper()} {_short_outcome(r)}" for c, r in runs.items()),
                xlim=xlim,
            )
            fig.tight_layout()
            path = ctx.save_figure(fig, f"footholds_{terrain}_{value}")
            outcomes = "; ".join(
                f"{c.upper()} {_run_outcome(r)}, misplaced {100 * (r['misplaced_fraction'] or 0):.0f}%"
                for c, r in runs.items()
            )
            kind = "uniform" if terrain == "stones" else "non-uniform"
            out.append(
                {
                    "file": path,
                    "paper_figure": paper,
                    "caption": f"{paper} — foot placement on {kind} stepping stones, "
                    f"{_parameter_text(terrain, key, value)}, seed {seed}: target footholds (blue circles), "
                    "HF (green ×), HFCDDPG (red +), HFCDDPG-CL (purple, ours) on the stones (grey boxes); "
                    f"below, each step's error [cm] with the ±{tolerance * 100:.0f} cm band, a hollow "
                    f"triangle for a target never landed on. {outcomes}.",
                }
            )
    return out if captions else [f["file"] for f in out]


def _short_outcome(run: dict) -> str:
    """``walked``, or ``stopped at step 5 (fall)`` (a panel title)."""
    return "walked" if run["success"] else f"stopped at step {run['steps']} ({run['termination']})"


def foothold_step_error_figure(ctx: Context, terrain: str, key: str, cells: dict) -> dict | None:
    """Every seed's per-step foothold error [cm], one panel per cell (rows) and controller (columns), the
    error C6 counts (misplaced: outside the ±2 cm band); None when no run has footholds."""
    from crane_rl.report.plots import (
        CONTROLLER_STYLE,
        foothold_errors_cm,
        plot_foothold_step_errors,
    )

    tolerance = 0.02
    grid = {
        value: {
            c: [
                {"seed": r["seed"], "target_xz": _footholds(r)[0], "achieved_xz": _footholds(r)[1]}
                for r in by_ctrl.get(c, [])
                if r.get("footholds")
            ]
            for c in TABLE_CONTROLLERS
        }
        for value, by_ctrl in cells.items()
    }
    controllers = [c for c in TABLE_CONTROLLERS if any(row[c] for row in grid.values())]
    if not controllers:
        return None
    errors = [
        foothold_errors_cm(r["target_xz"], r["achieved_xz"])
        for row in grid.values()
        for c in controllers
        for r in row[c]
    ]
    finite = np.concatenate([e[np.isfinite(e)] for e in errors] + [np.zeros(1)])
    limit = float(np.clip(1.2 * np.max(np.abs(finite)), 5.0, 25.0))  # one y range for every panel
    fig, axes = plt.subplots(
        len(grid),
        len(controllers),
        figsize=(4.6 * len(controllers), 2.3 * len(grid) + 0.6),
        squeeze=False,
        sharey=True,
    )
    for row, (value, by_ctrl) in enumerate(grid.items()):
        for col, ctrl in enumerate(controllers):
            ax = axes[row, col]
            runs = by_ctrl[ctrl]
            misplaced = [
                r["misplaced_fraction"]
                for r in cells[value].get(ctrl, [])
                if r["misplaced_fraction"] is not None
            ]
            share = f", misplaced {100 * np.mean(misplaced):.0f}%" if misplaced else ""
            plot_foothold_step_errors(
                ax,
                runs,
                ctrl,
                tolerance,
                title=f"{_parameter_text(terrain, key, value)}, {CONTROLLER_STYLE[ctrl]['label']}{share}",
                limit_cm=limit,
            )
            if row < len(grid) - 1:
                ax.set_xlabel("")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig.legend(
        handles=[
            Patch(color="tab:blue", alpha=0.12, label=f"within ±{tolerance * 100:.0f} cm (not misplaced)"),
            Line2D([], [], marker="v", mfc="none", mec="0.3", ls="none", label="target never landed on"),
            Line2D([], [], marker="^", color="0.3", ls="none", label=f"error beyond ±{limit:.0f} cm"),
        ],
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=3,
        frameon=False,
    )
    name = {"stairs": "stairs", "stones": "uniform stones", "random-stones": "non-uniform stones"}[terrain]
    paper = {"stairs": "Fig. 11–12", "stones": "Fig. 14", "random-stones": "Fig. 16"}.get(terrain, "")
    behind = f"C6 and {paper}" if terrain != "stairs" else paper  # C6 is about stepping stones
    fig.suptitle(f"Per-step foothold error on {name}, every seed (the error behind {behind})")
    fig.tight_layout()
    path = ctx.save_figure(fig, f"foothold_errors_{terrain}")
    seeds = sorted({r["seed"] for row in grid.values() for runs in row.values() for r in runs})
    return {
        "file": path,
        "paper_figure": f"{paper} (every seed)",
        "caption": f"Per-step foothold error achieved − target x [cm] on {name}, one panel per "
        f"{_parameter_name(terrain, key)} (rows) and controller (columns), one "
        f"line per seed ({', '.join(map(str, seeds))}"
        + ("; each seed its own stone layout" if terrain == "random-stones" else "")
        + f"). A step outside the ±{tolerance * 100:.0f} cm band (or on another support) is misplaced"
        + (": the share C6 compares" if terrain != "stairs" else "")
        + "; a hollow triangle at the bottom is a target the robot never landed on (it fell or stopped "
        "first); the target a walk was still swinging to when its steps ran out is left out.",
    }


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


# -- crane against MuJoCo --------------------------------------------------------------------------------
#: The quick mode's cross-engine walks, HF on seed 0 for :data:`CROSS_ENGINE_QUICK_STEPS` steps: the
#: highest stairs (where the engines' stance contacts part) and the paper's middle stone spacing; two
#: walks, one per core of a small machine. The full mode walks every run of the walking tables.
CROSS_ENGINE_QUICK_CELLS = (
    ("stairs", {"height_m": 0.03}),
    ("stones", {"step_length_m": 0.3}),
)
CROSS_ENGINE_QUICK_STEPS = 12


def cross_engine_specs(ctx: Context) -> list:
    """The walks the cross-engine check runs in both engines: in the full mode every run of the walking
    tables (their cells, controllers, seeds, steps and start perturbation, the same HFCDDPG-CL policy);
    in the quick mode :data:`CROSS_ENGINE_QUICK_CELLS` with HF."""
    from crane_rl.experiments.sweeps import walk_grid_specs
    from crane_rl.walking.walks import RANDOM_STONE_HEIGHT_M, WalkSpec

    if ctx.quick:
        base = WalkSpec(steps=CROSS_ENGINE_QUICK_STEPS, init_noise_rad=WALK_INIT_NOISE_RAD)
        return walk_grid_specs(base, list(CROSS_ENGINE_QUICK_CELLS), ["hf"], [0])
    base = WalkSpec(steps=20, init_noise_rad=WALK_INIT_NOISE_RAD)
    tables = [
        ([("stairs", {"height_m": h}) for h in STAIR_HEIGHTS_M], ctx.seeds),
        ([("stones", {"step_length_m": s}) for s in STONE_SPACINGS_M], ctx.seeds),
        ([("random-stones", {"height_m": RANDOM_STONE_HEIGHT_M})], list(RANDOM_STONE_SEEDS)),
    ]
    return [
        replace(spec, policy=ctx.residual_policy) if spec.controller == "hfcddpg-cl" else spec
        for cells, seeds in tables
        for spec in walk_grid_specs(base, cells, list(TABLE_CONTROLLERS), list(seeds))
    ]


def _cell_parameter(spec) -> tuple[str | None, float | None]:
    """A walk's terrain parameter: ``("height_m", 0.02)``, ``("step_length_m", 0.3)`` or no parameter."""
    for key in ("height_m", "step_length_m"):
        if getattr(spec, key) is not None:
            return key, getattr(spec, key)
    return None, None


def cross_engine_summary(runs: list[dict]) -> dict:
    """How the runs' outcomes split between the engines, and how close the runs both engines walked are:
    the median and largest |relative speed difference| [-], the largest |step length difference| and
    |mean foothold error difference| [m], and how many of them kept their touchdowns within
    :data:`~crane_rl.experiments.cross_engine.DIVERGENCE_M` of each other at every step."""
    outcomes = Counter(r["comparison"]["outcome"] for r in runs)
    both = [r["comparison"] for r in runs if r["comparison"]["outcome"] == "both walk"]

    def spread(key: str) -> list[float]:
        return [abs(c[key]) for c in both if c[key] is not None]

    speed = spread("speed_difference")
    return {
        "runs": len(runs),
        "outcomes": {k: outcomes.get(k, 0) for k in ("both walk", "crane only", "MuJoCo only", "neither")},
        "both_walk": {
            "runs": len(both),
            "speed_difference_median": float(np.median(speed)) if speed else None,
            "speed_difference_max": max(speed, default=None),
            "step_difference_max_m": max(spread("step_difference_m"), default=None),
            "foothold_error_difference_max_m": max(spread("foothold_error_difference_m"), default=None),
            "footholds_within": sum(c["divergence"]["touchdown"] is None for c in both),
        },
    }


def cross_engine_cells(runs: list[dict]) -> list[dict]:
    """Per terrain cell and controller (in run order): runs, how many walked all the steps in each engine,
    how many kept their touchdowns together, and each engine's mean speed [m/s], step length [m] and
    mean foothold error [m] over the cell's runs (a run that stopped counts up to its stop)."""

    def mean(values: list) -> float | None:
        present = [v for v in values if v is not None]
        return float(np.mean(present)) if present else None

    cells: dict[tuple, list[dict]] = {}
    for r in runs:
        cells.setdefault((r["terrain"], r["parameter"], r["value"], r["controller"]), []).append(r)
    out = []
    for (terrain, parameter, value, controller), group in cells.items():
        row = {
            "terrain": terrain,
            "parameter": parameter,
            "value": value,
            "controller": controller,
            "runs": len(group),
            "seeds": [r["seed"] for r in group],
            "footholds_within": sum(r["comparison"]["divergence"]["touchdown"] is None for r in group),
        }
        for engine in ("crane", "mujoco"):
            records = [r[engine] for r in group]
            row[engine] = {
                "walked": sum(rec["success"] for rec in records),
                "mean_speed_mps": mean([rec["mean_speed_mps"] for rec in records]),
                "step_length_m": mean([rec["step_length_m"] for rec in records]),
                "foothold_mean_abs_error_m": mean([rec["foothold_mean_abs_error_m"] for rec in records]),
            }
        out.append(row)
    return out


def run_cross_engine(ctx: Context) -> dict:
    """The walking runs in crane and in MuJoCo (:mod:`crane_rl.experiments.cross_engine`); skipped, with
    the reason, when the ``mujoco`` package is not installed."""
    from crane_rl.experiments.cross_engine import (
        DIVERGENCE_M,
        cross_engine_task,
        mujoco_missing,
        mujoco_settings,
    )
    from crane_rl.experiments.sweeps import walk_label

    missing = mujoco_missing()
    if missing is not None:
        return {"skipped": missing}
    specs = cross_engine_specs(ctx)
    for spec in specs:
        spec.validate()
    pairs = ctx.executor.map(cross_engine_task, specs, desc="cross_engine", label=walk_label)
    runs = []
    for spec, pair in zip(specs, pairs, strict=True):
        parameter, value = _cell_parameter(spec)
        runs.append(
            {
                "terrain": spec.terrain,
                "parameter": parameter,
                "value": value,
                "controller": spec.controller,
                "seed": spec.seed,
                **pair,
            }
        )
    return {
        "quick": ctx.quick,
        "steps": sorted({spec.steps for spec in specs}),
        "controllers": list(dict.fromkeys(spec.controller for spec in specs)),
        "init_noise_rad": WALK_INIT_NOISE_RAD,
        "friction_mu": specs[0].sim_config().friction_mu,
        "contact_model": specs[0].contact_model,
        "mujoco": mujoco_settings(specs[0]),
        "divergence_m": DIVERGENCE_M,
        "summary": cross_engine_summary(runs),
        "cells": cross_engine_cells(runs),
        "runs": runs,
    }


#: The experiments, in the order they run and appear in the report.
EXPERIMENTS: list[Experiment] = [
    Experiment("walk_flat", run_walk_flat),
    Experiment("ik_singularity", run_ik_singularity),
    Experiment("ik_constraints", run_ik_constraints),
    Experiment("ik_benchmark", run_ik_benchmark),
    Experiment("training", run_training),
    Experiment("stairs", run_stairs),
    Experiment("stones", run_stones),
    Experiment("random_stones", run_random_stones),
    Experiment("cross_engine", run_cross_engine, needs="mujoco"),
]


#: Experiments whose results depend on the HFCDDPG-CL policy (recomputed when it changes).
POLICY_EXPERIMENTS = ("stairs", "stones", "random_stones", "cross_engine")


def policy_identity(residual_policy: str | None) -> dict:
    """The HFCDDPG-CL policy a walking table used: its path (None: the shipped one) and its file's SHA-256,
    so a cached table is recomputed when the policy file changes, the shipped one included."""
    import hashlib

    from crane_rl.walking.residual import DEFAULT_RESIDUAL_POLICY

    file = Path(residual_policy) if residual_policy is not None else DEFAULT_RESIDUAL_POLICY
    try:
        digest = hashlib.sha256(file.read_bytes()).hexdigest()
    except OSError:
        digest = None  # a missing file: the experiment itself reports it
    return {"path": residual_policy, "sha256": digest}


#: :func:`_load`'s ``residual_policy`` for a result kept whatever policy it was computed with.
ANY_POLICY = object()


def _load(path: Path, quick: bool, residual_policy: dict | None | object = None) -> dict | None:
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(payload, dict) or "results" not in payload:
        return None
    if payload.get("version") != RESULT_VERSION or payload.get("quick") != quick:
        return None
    if residual_policy is not ANY_POLICY and payload.get("residual_policy") != residual_policy:
        return None
    return payload


def _skipped_but_runnable(exp: Experiment, payload: dict) -> bool:
    """A result that says it was skipped for want of ``exp.needs``, which is installed now."""
    import importlib.util

    if not (isinstance(payload.get("results"), dict) and payload["results"].get("skipped")):
        return False
    return exp.needs is None or importlib.util.find_spec(exp.needs) is not None


def _read_any(path: Path):
    """A result file's payload whatever its version or mode (None if unreadable)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _figure_paths(value) -> set[str]:
    """The ``figures/NAME.png`` paths an experiment's results name (its figures under ``out/figures``)."""
    if isinstance(value, dict):
        return set().union(*(_figure_paths(v) for v in value.values())) if value else set()
    if isinstance(value, list):
        return set().union(*(_figure_paths(v) for v in value)) if value else set()
    if (
        isinstance(value, str)
        and value.startswith("figures/")
        and value.endswith(".png")
        and "/" not in value[8:]
    ):
        return {value}
    return set()


def _remove_figures(out: Path, names: set[str]) -> None:
    for name in names:
        (out / name).unlink(missing_ok=True)


def reproduce(
    out: Path,
    quick: bool,
    executor: Executor,
    only: list[str] | None = None,
    progress: bool = True,
    residual_policy: str | None = None,
) -> dict:
    """Run (or resume) every experiment (``only``: these) and write REPORT.md and results.json from
    every result of this mode in ``out/results`` — those of experiments ``only`` leaves out included. An
    experiment run again removes the figures its earlier result named and this run did not draw again.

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
        policy = policy_identity(residual_policy) if exp.name in POLICY_EXPERIMENTS else None
        payload = _load(path, quick, policy)
        if payload is not None and _skipped_but_runnable(exp, payload):
            payload = None
        if payload is None:
            t0 = time.perf_counter()
            if log:
                print(f"reproduce: {exp.name} started", file=sys.stderr, flush=True)
            earlier = _figure_paths(_read_any(path))
            results = exp.run(ctx)
            _remove_figures(out, earlier - _figure_paths(results))  # an earlier run's, not drawn again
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
    # The report covers every finished experiment in the folder, not only this call's (--only).
    on_disk = {e.name: _load(results_dir / f"{e.name}.json", quick, ANY_POLICY) for e in EXPERIMENTS}
    report = {
        name: collected[name] if name in collected else on_disk[name]
        for name in (e.name for e in EXPERIMENTS)
        if name in collected or on_disk[name] is not None
    }
    write_report(out, quick, report)
    return report
