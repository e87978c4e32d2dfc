"""Executors give identical, ordered results for identical seeds (serial, process pool, local Ray)."""

from __future__ import annotations

import pytest

from crane_rl.experiments.executors import LocalProcessExecutor, SerialExecutor, make_executor
from crane_rl.experiments.sweeps import run_walk_grid, walk_grid_specs
from crane_rl.walking.walks import WalkSpec

# A tiny real grid: flat ground x PD x 3 seeds, 2 steps each, with a seeded initial perturbation.
SPECS = walk_grid_specs(WalkSpec(steps=2, init_noise_rad=0.02), [("flat", {})], ["pd"], [0, 1, 2])


def distances(results: list[dict]) -> list[float]:
    return [r["distance_m"] for r in results]


@pytest.fixture(scope="module")
def serial_results() -> list[dict]:
    return run_walk_grid(SPECS, SerialExecutor())


def test_seeds_matter(serial_results):
    assert len(set(distances(serial_results))) == len(SPECS), "different seeds should give different rollouts"


def test_process_pool_matches_serial(serial_results):
    assert distances(run_walk_grid(SPECS, LocalProcessExecutor(2))) == distances(serial_results)


@pytest.mark.slow
def test_ray_matches_serial(serial_results):
    pytest.importorskip("ray")
    # Exact equality: each task is deterministic; only where it runs changes.
    assert distances(run_walk_grid(SPECS, make_executor("ray", workers=2))) == distances(serial_results)


def test_unknown_executor():
    with pytest.raises(ValueError, match="valid executors: serial, local, ray"):
        make_executor("dask")
