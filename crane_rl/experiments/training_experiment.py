"""Paper Fig. 7–9: CDDPG vs the conventional-constraint DDPG over training states × seeds.

:func:`run_grid` trains every (method, state, seed) with :func:`crane_rl.learning.training.train` through an
:class:`Executor` — :class:`SerialExecutor` or :class:`LocalProcessExecutor` (default, 2 processes); a
later backend (e.g. Ray) only has to implement ``map``. Each run seeds itself and uses one torch thread,
so identical seeds give identical numbers whatever the executor.

:func:`aggregate` turns the per-run summaries into, per training state,

* the convergence-speed ratio CDDPG : DDPG = ``steps_to_converge(DDPG) / steps_to_converge(CDDPG)``,
  paired by seed, mean ± SD over seeds (the paper reports 1.5, 2.5, 2, 2). A run that never converged
  counts with the whole budget — a lower bound on its true time — and is counted in ``*_censored``;
* the same ratio for ``steps_to_plateau`` (each run reaching its *own* final level, closer to reading
  "reaches the maximum reward faster" off the paper's Fig. 7);
* max episode reward per method (mean ± SD), and
* constraint violations during training per method (CDDPG must be exactly 0).

The default task binds the limits: the deviation box equals ±e_max, so initial states reach the limit
(measured: with loose limits the two methods look the same).

Measured on this 2-core machine (5 seeds, defaults, 5000 steps): CDDPG converges in 2280–2568 steps
(mean per state) with 0 violations; the conventional DDPG reaches the criterion in only 4 of 20 runs
(25–226 violations per run, all early in training) and plateaus lower (normalised return 0.52–0.92 vs
0.94–0.96), so the ratio is a censored lower bound (2.1–2.35 at 5000 steps, 3.3–4.0 at 8000) rather
than the paper's 1.5 / 2.5 / 2 / 2.

Command line (prints the table; ``--out`` keeps per-run folders, and rerunning resumes / reuses them)::

    python -m crane_rl.experiments.training_experiment --steps 5000 --seeds 5 --workers 2 --out runs/fig7
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crane_dynamics.io import atomic_write_bytes
from crane_rl.experiments.executors import Executor, LocalProcessExecutor, SerialExecutor  # noqa: F401
from crane_rl.learning.training import TrainConfig, train
from crane_rl.report.paper import PAPER_RATIOS

#: The paper's convergence-rate ratios CDDPG : DDPG for states 1..4 (§4.2).


@dataclass(frozen=True)
class RunSpec:
    """One training run of the grid.

    Attributes:
        method: ``"cddpg"`` or ``"ddpg"``.
        state: training state 1..4.
        seed: random seed.
        total_steps: env steps [steps].
        out_dir: run folder (files + resume) or ``None`` (in memory).
        overrides: extra :class:`~crane_rl.learning.training.TrainConfig` fields (e.g. ``{"hidden": [32,
        32]}``).
    """

    method: str
    state: int
    seed: int
    total_steps: int
    out_dir: str | None = None
    overrides: dict = field(default_factory=dict)


def run_label(spec: RunSpec) -> str:
    """A run's name in progress reports, e.g. ``cddpg state 2 seed 1``."""
    return f"{spec.method} state {spec.state} seed {spec.seed}"


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Train one run; returns ``{"summary": dict, "curve": ndarray}`` (picklable, top-level)."""
    config = TrainConfig(
        method=spec.method, state=spec.state, seed=spec.seed, total_steps=spec.total_steps, **spec.overrides
    )
    result = train(config, spec.out_dir, progress=False)
    return {"summary": result.summary, "curve": result.curve}


@dataclass
class GridResult:
    """Per-run results and the per-state aggregate of :func:`run_grid`."""

    runs: list[dict[str, Any]]
    aggregate: dict[int, dict[str, Any]]

    def table(self) -> str:
        """The aggregate as a printable text table."""
        return format_table(self.aggregate)


def run_grid(
    methods: Iterable[str] = ("cddpg", "ddpg"),
    states: Iterable[int] = (1, 2, 3, 4),
    seeds: Iterable[int] = range(5),
    total_steps: int = 5000,
    out_dir: str | Path | None = None,
    executor: Executor | None = None,
    overrides: dict | None = None,
    desc: str | None = None,
) -> GridResult:
    """Train methods × states × seeds and aggregate (module docstring).

    Args:
        methods: subset of ``("cddpg", "ddpg")``.
        states: training states.
        seeds: seeds (>= 5 for the paper comparison).
        total_steps: env steps per run [steps].
        out_dir: folder for ``{method}_s{state}_seed{seed}/`` run folders, ``runs.json`` and
            ``aggregate.json``; ``None`` keeps everything in memory.
        executor: default :class:`LocalProcessExecutor` (2 workers).
        overrides: extra TrainConfig fields for every run.

    Returns:
        The :class:`GridResult`.
    """
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    specs = [
        RunSpec(
            m,
            int(s),
            int(seed),
            int(total_steps),
            None if out is None else str(out / f"{m}_s{s}_seed{seed}"),
            dict(overrides or {}),
        )
        for s in states
        for m in methods
        for seed in seeds
    ]
    runs = (executor or LocalProcessExecutor()).map(run_one, specs, desc=desc, label=run_label)
    agg = aggregate([r["summary"] for r in runs])
    if out is not None:
        # Atomic: a full disk or an interrupt leaves the old file or the new one, never half of one.
        runs_text = json.dumps([r["summary"] for r in runs], indent=1) + "\n"
        atomic_write_bytes(out / "runs.json", runs_text.encode())
        agg_text = json.dumps({str(k): v for k, v in agg.items()}, indent=1) + "\n"
        atomic_write_bytes(out / "aggregate.json", agg_text.encode())
    return GridResult(runs=runs, aggregate=agg)


def _mean_sd(x: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(x, dtype=float)
    return (
        (float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0)
        if a.size
        else (float("nan"), float("nan"))
    )


def aggregate(summaries: Sequence[dict]) -> dict[int, dict[str, Any]]:
    """Per-state convergence ratio, max reward and violations (module docstring)."""
    by = {(s["method"], s["state"], s["seed"]): s for s in summaries}
    out: dict[int, dict[str, Any]] = {}
    for state in sorted({s["state"] for s in summaries}):
        row: dict[str, Any] = {"paper_ratio": PAPER_RATIOS.get(state)}
        steps: dict[str, dict[int, float]] = {}
        plateau: dict[str, dict[int, float]] = {}
        for method in ("cddpg", "ddpg"):
            runs = [s for (m, st, _), s in by.items() if m == method and st == state]
            if not runs:
                continue
            steps[method] = {
                s["seed"]: float(s["steps_to_converge"] if s["converged"] else s["env_steps"]) for s in runs
            }
            row[f"{method}_steps_to_converge"] = _mean_sd(list(steps[method].values()))
            row[f"{method}_censored"] = sum(not s["converged"] for s in runs)
            plateau[method] = {s["seed"]: float(s["steps_to_plateau"] or s["env_steps"]) for s in runs}
            row[f"{method}_steps_to_plateau"] = _mean_sd(list(plateau[method].values()))
            row[f"{method}_max_reward"] = _mean_sd([s["max_reward"] for s in runs])
            row[f"{method}_violations"] = [s["violations_during_training"] for s in runs]
            row[f"{method}_final_normalized_reward"] = _mean_sd([s["final_normalized_reward"] for s in runs])
            row["n_seeds"] = len(runs)
        if "cddpg" in steps and "ddpg" in steps:
            common = sorted(set(steps["cddpg"]) & set(steps["ddpg"]))
            ratios = [steps["ddpg"][k] / steps["cddpg"][k] for k in common]
            row["ratio_per_seed"] = ratios
            row["ratio"] = _mean_sd(ratios)
            row["plateau_ratio"] = _mean_sd([plateau["ddpg"][k] / plateau["cddpg"][k] for k in common])
            row["ratio_of_means"] = float(
                np.mean([steps["ddpg"][k] for k in common]) / np.mean([steps["cddpg"][k] for k in common])
            )
        out[state] = row
    return out


def _formatter(row: dict[str, Any]) -> Callable[..., str]:
    def ms(key: str, fmt: str = ".0f") -> str:
        m, s = row.get(key, (float("nan"), float("nan")))
        return f"{m:{fmt}}±{s:{fmt}}"

    return ms


def format_table(agg: dict[int, dict[str, Any]]) -> str:
    """Text table of :func:`aggregate` (ratio mean ± SD, steps, max reward, violations)."""
    head = (
        f"{'state':>5} {'ratio D/C':>14} {'plateau D/C':>12} {'paper':>5} {'CDDPG steps':>15} "
        f"{'DDPG steps':>15} {'cens C/D':>8} {'max R CDDPG':>13} {'max R DDPG':>13} {'viol CDDPG':>10} "
        f"{'viol DDPG (per seed)':>22}"
    )
    lines = [head]
    for state, r in agg.items():
        ms = _formatter(r)
        lines.append(
            f"{state:>5} {ms('ratio', '.2f'):>14} {ms('plateau_ratio', '.2f'):>12} {r['paper_ratio']:>5} "
            f"{ms('cddpg_steps_to_converge'):>15} {ms('ddpg_steps_to_converge'):>15} "
            f"{r.get('cddpg_censored', 0)}/{r.get('ddpg_censored', 0):<6} "
            f"{ms('cddpg_max_reward', '.2f'):>13} {ms('ddpg_max_reward', '.2f'):>13} "
            f"{sum(r.get('cddpg_violations', [])):>10} {str(r.get('ddpg_violations', [])):>22}"
        )
    return "\n".join(lines)


# -- plots (functions take an ``ax`` and return its figure) -----------------------------------------------
def _moving_average(x: np.ndarray, window: int) -> np.ndarray:
    if len(x) < window:
        return np.asarray(x, dtype=float)
    return np.convolve(x, np.ones(window) / window, mode="valid")


def plot_reward_curves(ax, runs: Sequence[dict], state: int, window: int = 10, grid_steps: int = 100):
    """Fig. 7: moving-average episode reward vs env step for both methods, mean and min–max over seeds."""
    for method, color in (("cddpg", "C0"), ("ddpg", "C3")):
        sel = [r for r in runs if r["summary"]["method"] == method and r["summary"]["state"] == state]
        if not sel:
            continue
        end = max(r["summary"]["env_steps"] for r in sel)
        grid = np.linspace(0, end, grid_steps)
        ys = []
        for r in sel:
            c = r["curve"]
            ma = _moving_average(c[:, 1], window)
            xs = c[len(c) - len(ma) :, 0]
            ys.append(np.interp(grid, xs, ma, left=np.nan))
        ys = np.asarray(ys)
        with warnings.catch_warnings():  # grid points before a seed's first full window are NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, lo, hi = np.nanmean(ys, 0), np.nanmin(ys, 0), np.nanmax(ys, 0)
        label = "CDDPG (constraint layer)" if method == "cddpg" else "DDPG (terminate on violation)"
        ax.plot(grid, mean, color=color, label=f"{label}, {len(sel)} seeds")
        ax.fill_between(grid, lo, hi, color=color, alpha=0.2)
    ax.set_xlabel("environment step [-]")
    ax.set_ylabel(f"episode reward, {window}-episode moving average [-]")
    ax.set_title(f"training state {state}")
    return ax.figure


def plot_ratios(ax, agg: dict[int, dict[str, Any]]):
    """Convergence-speed ratio CDDPG : DDPG per state (mean ± SD, seeds as dots) vs the paper's values."""
    states = sorted(agg)
    for k, s in enumerate(states):
        r = agg[s]
        if "ratio" not in r:
            continue
        ax.bar(
            k,
            r["ratio"][0],
            yerr=r["ratio"][1],
            color="C0",
            alpha=0.6,
            capsize=4,
            label="measured" if k == 0 else None,
        )
        ax.plot(np.full(len(r["ratio_per_seed"]), k), r["ratio_per_seed"], "k.", ms=4)
        ax.plot(k, r["paper_ratio"], "r*", ms=12, label="paper" if k == 0 else None)
    ax.axhline(1.0, color="gray", lw=0.8)
    ax.set_xticks(range(len(states)), [f"state {s}" for s in states])
    ax.set_ylabel("steps to converge DDPG / CDDPG [-]")
    ax.set_title(
        "How many times faster CDDPG converges\n(DDPG steps / CDDPG steps: bar mean ± SD, dots seeds)",
        fontsize="medium",
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return ax.figure


def plot_state_transitions(
    ax,
    corrector: Callable[[np.ndarray], np.ndarray],
    initial_state_rad,
    steps: int = 30,
    label: str = "",
    low=None,
    high=None,
):
    """Fig. 8–9: (hip, knee) deviation [deg] vs step under a corrector, from ``initial_state_rad``."""
    s = np.asarray(initial_state_rad, dtype=float)
    traj = [s]
    for _ in range(steps):
        inc = corrector(s)
        s = s + inc
        if low is not None:
            s = np.clip(s, low, high)
        traj.append(s)
    traj = np.rad2deg(np.asarray(traj))
    ax.plot(traj[:, 0], label=f"hip {label}")
    ax.plot(traj[:, 1], "--", label=f"knee {label}")
    ax.axhline(0.0, color="gray", lw=0.8)
    ax.set_xlabel("step [-]")
    ax.set_ylabel("joint-angle deviation [deg]")
    ax.legend(fontsize="small")
    return ax.figure


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m crane_rl.experiments.training_experiment ARGS`` is ``crane train-grid ARGS``."""
    import sys

    from crane_rl.cli import main as cli_main

    return cli_main(["train-grid", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
