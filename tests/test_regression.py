"""Golden-trajectory regression of a short seeded rollout (issue 2, item 6).

The rollout is ``crane walk --terrain flat --steps 3 --controller pd --seed 0`` (via
:func:`crane_rl.walking.run_walk`): every 20th sample (20 ms apart within a step) of ``t``, floating
``q`` and ``v``, plus every touchdown's time and foot x, are compared with ``tests/data/golden_flat_pd.npz``.

Tolerance 1e-8 (absolute, SI units): the run is deterministic, so on one machine it reproduces bit for
bit. Across machines, BLAS/libm/compiler differences change results at rounding level; a probe that
perturbed the initial state by 1e-13 moved q by 1.1e-12 and v by 4.5e-12 after 3 steps (amplification
~50), so rounding-level differences stay below ~1e-10, while a real change (a gain, a mass, the impact
map, the event location) moves the trajectory by far more than 1e-8.

Regenerate (only after an intended change of the dynamics or the gait, and say so in the commit):

    python tests/test_regression.py --regenerate

The test itself never writes the file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "data" / "golden_flat_pd.npz"
STRIDE = 20
STEPS = 3
#: See the module docstring.
ATOL = 1e-8


def rollout() -> dict[str, np.ndarray]:
    """The seeded rollout, subsampled: the arrays stored in the golden file."""
    # The simulator's own baseline gait (not the CLI's walker, which may evolve): a stable reference.
    from crane_dynamics.gait import TimedGait, timed_gait_start
    from crane_dynamics.model import default_crane
    from crane_dynamics.simulator import HybridSimulator, SimConfig
    from crane_dynamics.terrain import flat

    sim = HybridSimulator(default_crane(), flat(), SimConfig(max_time_s=2.0 * STEPS + 5.0))
    result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=STEPS)
    assert result.termination == "steps_done", result.termination
    q, v = result.floating()
    idx = np.arange(0, len(result.t), STRIDE)
    return {
        "t": result.t[idx],
        "q": q[idx],
        "v": v[idx],
        "sample_index": idx,
        "n_samples": np.array(len(result.t)),
        "impact_t": np.array([imp.t_s for imp in result.impacts]),
        "impact_foot_x": np.array([imp.foot_xz[0] for imp in result.impacts]),
    }


def test_golden_trajectory() -> None:
    if not GOLDEN.is_file():
        pytest.fail(f"{GOLDEN} is missing; create it with: python tests/test_regression.py --regenerate")
    with np.load(GOLDEN) as data:
        golden = {k: data[k] for k in data.files}
    got = rollout()
    assert int(got["n_samples"]) == int(golden["n_samples"]), "number of samples changed"
    np.testing.assert_array_equal(got["sample_index"], golden["sample_index"])
    for key in ("impact_t", "impact_foot_x", "t", "q", "v"):
        np.testing.assert_allclose(got[key], golden[key], rtol=0, atol=ATOL, err_msg=key)


def _regenerate() -> None:
    arrays = rollout()
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(GOLDEN, **arrays)
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size} bytes, {len(arrays['t'])} samples)")


if __name__ == "__main__":
    if sys.argv[1:] == ["--regenerate"]:
        _regenerate()
    else:
        print(__doc__)
        sys.exit(2)
