"""Golden-trajectory regression of two short seeded rollouts, in the loco-mujoco manner.

``flat_pd``: the simulator's baseline timed gait (PD), 3 steps, on the default (fast) backend and on the
reference backend (``flat_pd_reference``), against the same file; ``stairs_hf_walker``: the product walker
(the paper's chain with HF) over the first 0.02 m riser, 6 steps, also on both backends. Every 20th
sample (20 ms apart within a step) of ``t``, floating ``q`` and ``v`` (and the walker's ``tau``), plus every
touchdown's time and foot x, are compared with ``tests/data/golden_<name>.npz``.

Tolerance 1e-8 (absolute, SI units): the run is deterministic, so on one machine it reproduces bit for
bit. Across machines, BLAS/libm/compiler differences change results at rounding level; a probe that
perturbed the initial state by 1e-13 moved q by 1.1e-12 and v by 4.5e-12 after 3 steps (amplification
~50), so rounding-level differences stay below ~1e-10, while a real change (a gain, a mass, the impact
map, the event location) moves the trajectory by far more than 1e-8.

Regenerate (only after an intended change of the dynamics or the gait, and say so in the commit):

    python tests/test_regression.py --regenerate [NAME ...]

The test itself never writes the file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data"
STRIDE = 20
STEPS = 3
#: See the module docstring (the timed gait: rounding-level differences stay below ~1e-10).
ATOL = 1e-8
#: The product walker's rollout also goes through DAQP solves and the contact filter's QP; the same probe
#: (1e-13 on the start pitch) moved its q by 3.3e-13, v by 1.3e-11 and tau by 2.6e-11 N m after 6 steps
#: (amplification ~100): the same tolerance holds.
WALKER_ATOL = ATOL


def _subsample(result) -> dict[str, np.ndarray]:
    q, v = result.floating()
    idx = np.arange(0, len(result.t), STRIDE)
    return {
        "t": result.t[idx],
        "q": q[idx],
        "v": v[idx],
        "tau": result.tau[idx],
        "sample_index": idx,
        "n_samples": np.array(len(result.t)),
        "impact_t": np.array([imp.t_s for imp in result.impacts]),
        "impact_foot_x": np.array([imp.foot_xz[0] for imp in result.impacts]),
    }


def timed_rollout(backend: str = "fast") -> dict[str, np.ndarray]:
    """The simulator's own baseline gait (PD, time-based references): a stable reference."""
    from crane_dynamics.gait import TimedGait, timed_gait_start
    from crane_dynamics.model import default_crane
    from crane_dynamics.simulator import HybridSimulator, SimConfig
    from crane_dynamics.terrain import flat

    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=2.0 * STEPS + 5.0, backend=backend))
    result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=STEPS)
    assert result.termination == "steps_done", result.termination
    return _subsample(result)


def walker_rollout(backend: str = "fast") -> dict[str, np.ndarray]:
    """The product walker: ``crane walk --terrain stairs --height 0.02 --steps 6 --controller hf`` (the
    paper's chain: footholds, swing path, QP IK, HF, contact filter, start-up and the first riser)."""
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    spec = WalkSpec(terrain="stairs", height_m=0.02, steps=6, controller="hf", seed=0, backend=backend)
    run = simulate_walk(spec)
    assert run.result.termination == "steps_done", run.result.termination
    return _subsample(run.result)


#: name -> (rollout, golden file, tolerance, keys compared)
GOLDENS = {
    "flat_pd": (
        timed_rollout,
        DATA / "golden_flat_pd.npz",
        ATOL,
        ("impact_t", "impact_foot_x", "t", "q", "v"),
    ),
    "flat_pd_reference": (
        lambda: timed_rollout("reference"),
        DATA / "golden_flat_pd.npz",
        ATOL,
        ("impact_t", "impact_foot_x", "t", "q", "v"),
    ),
    "stairs_hf_walker": (
        walker_rollout,
        DATA / "golden_stairs_hf_walker.npz",
        WALKER_ATOL,
        ("impact_t", "impact_foot_x", "t", "q", "v", "tau"),
    ),
    "stairs_hf_walker_reference": (
        lambda: walker_rollout("reference"),
        DATA / "golden_stairs_hf_walker.npz",
        WALKER_ATOL,
        ("impact_t", "impact_foot_x", "t", "q", "v", "tau"),
    ),
}


@pytest.mark.parametrize("name", list(GOLDENS))
def test_golden_trajectory(name: str) -> None:
    rollout, golden_path, atol, keys = GOLDENS[name]
    if not golden_path.is_file():
        pytest.fail(f"{golden_path} is missing; create it with: python tests/test_regression.py --regenerate")
    with np.load(golden_path) as data:
        golden = {k: data[k] for k in data.files}
    got = rollout()
    assert int(got["n_samples"]) == int(golden["n_samples"]), "number of samples changed"
    np.testing.assert_array_equal(got["sample_index"], golden["sample_index"])
    for key in keys:
        # The torque is compared to the tolerance times its scale (N m, up to 50).
        tol = atol * (50.0 if key == "tau" else 1.0)
        np.testing.assert_allclose(got[key], golden[key], rtol=0, atol=tol, err_msg=key)


def _regenerate(names: list[str]) -> None:
    for name in names:
        rollout, golden_path, _, _ = GOLDENS[name]
        arrays = rollout()
        golden_path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(golden_path, **arrays)
        print(f"wrote {golden_path} ({golden_path.stat().st_size} bytes, {len(arrays['t'])} samples)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--regenerate"]:
        _regenerate(sys.argv[2:] or ["flat_pd", "stairs_hf_walker"])
    else:
        print(__doc__)
        sys.exit(2)
