"""Experiment grids over walking runs (terrain x parameter x controller x seed) on any executor."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from crane_rl.experiments.executors import Executor, LocalProcessExecutor
from crane_rl.walking.walks import WalkSpec, simulate_walk


def walk_task(spec: WalkSpec) -> dict:
    """One walking run as a grid task: its metrics (JSON-ready, no trajectory), with the foothold gait's
    planned and achieved footholds under ``footholds`` (``target_xz`` / ``achieved_xz`` [m]; an
    unlanded foothold is a null row)."""
    run = simulate_walk(spec)
    metrics = dict(run.metrics)
    table = getattr(run.controller, "foothold_table", None)
    if table is not None:
        tab = table()
        metrics["footholds"] = {
            key: [[None if not np.isfinite(v) else float(v) for v in row] for row in tab[key]]
            for key in ("target_xz", "achieved_xz")
        }
    return metrics


def walk_grid_specs(
    base: WalkSpec,
    terrains: Sequence[tuple[str, dict]],
    controllers: Sequence[str],
    seeds: Sequence[int],
) -> list[WalkSpec]:
    """The grid's specs in a fixed order: for each (terrain, parameters), controller, seed.

    Args:
        base: defaults for every run (steps, dt, ...).
        terrains: ``(name, {"height_m": ..., "step_length_m": ...})`` pairs.
        controllers: controller names.
        seeds: seeds.
    """
    return [
        replace(base, terrain=name, controller=ctrl, seed=seed, **params)
        for (name, params), ctrl, seed in itertools.product(terrains, controllers, seeds)
    ]


def walk_label(spec: WalkSpec) -> str:
    """A run's name in progress reports, e.g. ``stairs height 0.02 m hf seed 3``."""
    params = [
        f"{name[:-2].replace('_', ' ')} {value:g} m"
        for name, value in (("height_m", spec.height_m), ("step_length_m", spec.step_length_m))
        if value is not None
    ]
    return " ".join([spec.terrain, *params, spec.controller, f"seed {spec.seed}"])


def run_walk_grid(
    specs: Sequence[WalkSpec], executor: Executor | None = None, desc: str | None = None
) -> list[dict]:
    """Run every spec; results in spec order whatever the executor (``desc``: report each finished run)."""
    for spec in specs:
        spec.validate()
    return (executor or LocalProcessExecutor()).map(walk_task, list(specs), desc=desc, label=walk_label)
